"""numba's cache folder follows the kernel sources (aircraft.numba_cache): numba keys a cached kernel to
its own file only, so a callee changed in another file left a stale kernel (session 9)."""

import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

from aircraft import numba_cache

REPO = Path(__file__).resolve().parent.parent


def _tree(root: Path) -> Path:
    for source in numba_cache.SOURCES:
        src, dst = REPO / source, root / source
        if src.is_dir():
            shutil.copytree(src, dst, ignore=shutil.ignore_patterns("__pycache__"))
        else:
            dst.parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(src, dst)
    return root


def test_the_digest_follows_every_kernel_source_and_nothing_else(tmp_path):
    root = _tree(tmp_path / "a")
    digest = numba_cache.source_digest(root)
    assert digest == numba_cache.source_digest(_tree(tmp_path / "b"))  # the same sources, another place
    (root / "README.md").write_text("not a kernel source\n")
    (root / "harness" / "other.py").write_text("x = 1\n")
    assert numba_cache.source_digest(root) == digest
    callee = root / "controller" / "numpy_lapack.py"  # a callee of modes_kernel's compiled rows
    callee.write_text(callee.read_text() + "\n# changed\n")
    assert numba_cache.source_digest(root) != digest
    callee.write_text(callee.read_text().replace("\n# changed\n", ""))
    assert numba_cache.source_digest(root) == digest
    (root / "harness" / "record.py").write_text("# changed\n")
    assert numba_cache.source_digest(root) != digest


def _imported_cache_dir(env: dict) -> str:
    code = "import controller.riccati, numba; print(numba.config.CACHE_DIR)"
    out = subprocess.run([sys.executable, "-c", code], env=env, cwd=REPO, capture_output=True, text=True, check=True)
    return out.stdout.strip()


def test_numba_caches_under_the_digest_unless_the_user_chose(tmp_path):
    env = {**os.environ, "XDG_CACHE_HOME": str(tmp_path / "cache"), "PYTHONPATH": str(REPO)}
    env.pop("NUMBA_CACHE_DIR", None)
    expected = tmp_path / "cache" / "vvroll" / "numba" / numba_cache.source_digest()
    assert _imported_cache_dir(env) == str(expected) and expected.is_dir()
    assert _imported_cache_dir({**env, "NUMBA_CACHE_DIR": str(tmp_path / "mine")}) == str(tmp_path / "mine")


def test_pruning_keeps_the_recently_used(tmp_path):
    now = time.time()
    ages_s = {f"f{i}": i * 7200.0 for i in range(12)}  # f0 used now, f11 22 h ago
    ages_s["busy"] = 1800.0  # used half an hour ago: kept whatever its rank
    for name, age in ages_s.items():
        (tmp_path / name).mkdir()
        os.utime(tmp_path / name, (now - age, now - age))
    numba_cache._prune(tmp_path, keep=1, recent_s=3600.0)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["busy", "f0"]  # the newest, and one in use
    numba_cache._prune(tmp_path, keep=1, recent_s=0.0)
    assert [p.name for p in tmp_path.iterdir()] == ["f0"]
