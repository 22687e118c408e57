"""Where numba caches vvroll's compiled kernels: a folder per state of the sources, so an updated
checkout never runs a stale kernel.

numba keys a cached kernel to its own file's timestamp only: a kernel that calls an ``@njit`` function
of another module keeps the callee's old machine code when only that module changes (numba's
documented cache limitation). After a ``git pull`` into an editable install, that is a kernel mixing
two versions: wrong numbers, or "returned a result with an exception set" (seen in session 9 when
controller/numpy_lapack.py changed under controller/modes_kernel.py). So, unless the user set
``NUMBA_CACHE_DIR`` themselves, the cache goes to ``<user cache>/vvroll/numba/<digest>``, the digest of
every source file that holds or feeds a kernel (aircraft/, controller/, harness/record.py) and of the
numba and numpy versions. The 8 most recently used folders, and any used in the last hour, are kept.

Set before any kernel is decorated: ``aircraft/__init__.py`` calls :func:`configure`, and
``controller/__init__.py`` and harness/record.py import aircraft first.
"""

from __future__ import annotations

import hashlib
import importlib.util
import os
import shutil
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
SOURCES = ("aircraft", "controller", "harness/record.py")
KEEP = 8  # cache folders kept: the newest by last use (several checkouts and venvs in turn stay warm)
RECENT_S = 3600.0  # and any used within the last hour (a process may still be running from it)


def source_digest(root: Path = ROOT) -> str:
    """16 hex digits over the kernel sources' paths and bytes (sorted) and numba's and numpy's installed
    versions (their version files, and where they are installed)."""
    h = hashlib.sha256()
    for name, version_file in (("numba", "_version.py"), ("numpy", "version.py")):  # not imported: read
        spec = importlib.util.find_spec(name)
        try:
            h.update(spec.origin.encode() + Path(spec.origin).with_name(version_file).read_bytes())
        except (AttributeError, TypeError, OSError):  # no such package or file: its name only
            h.update(name.encode())
    for source in SOURCES:
        path = root / source
        files = sorted(path.rglob("*.py")) if path.is_dir() else [path]
        for file in files:
            h.update(file.relative_to(root).as_posix().encode() + b"\0")
            h.update(file.read_bytes() + b"\0")
    return h.hexdigest()[:16]


def cache_base() -> Path:
    """The user's cache folder for vvroll's kernels: $XDG_CACHE_HOME/vvroll/numba or ~/.cache/vvroll/numba."""
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "vvroll" / "numba"


def configure() -> str | None:
    """Point numba's cache at this source state's folder (NUMBA_CACHE_DIR; numba's config too if numba is
    already imported: kernels decorated after this use it), unless the user set NUMBA_CACHE_DIR; prune
    older folders. The folder set, or None when left as it was (a folder that cannot be made leaves
    numba's default: next to the sources)."""
    if "NUMBA_CACHE_DIR" in os.environ:
        return None
    try:
        folder = cache_base() / source_digest()
        folder.mkdir(parents=True, exist_ok=True)
        os.utime(folder)  # the newest: kept by the pruning below and by other checkouts' pruning
    except OSError:
        return None
    _prune(folder.parent)
    os.environ["NUMBA_CACHE_DIR"] = str(folder)
    if "numba" in sys.modules:
        sys.modules["numba"].config.CACHE_DIR = str(folder)
    return str(folder)


def _prune(base: Path, keep: int = KEEP, recent_s: float = RECENT_S) -> None:
    """Remove the cache folders beyond the ``keep`` most recently used, except those used within
    ``recent_s``. A folder removed under a running process only costs it its cache writes (numba
    makes the folder again)."""
    try:
        folders = sorted((p for p in base.iterdir() if p.is_dir()), key=lambda p: p.stat().st_mtime, reverse=True)
        now = time.time()
        old = [p for p in folders[keep:] if now - p.stat().st_mtime > recent_s]
    except OSError:
        return
    for folder in old:
        shutil.rmtree(folder, ignore_errors=True)
