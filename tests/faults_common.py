"""Helpers shared by the fault-injection tests (test_faults*.py)."""

import dataclasses
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

from harness import interrupt
from harness import scenario as scen

REPO = Path(__file__).resolve().parents[1]


def short_run(builtin="alpha-pulse", duration_s=0.3, **kw):
    return dataclasses.replace(scen.resolve(builtin), duration_s=duration_s, plants=("truth",), **kw)


def default_signals():
    """The child starts as from a terminal: a suite run under nohup (SIGHUP ignored, inherited) must not
    make vvroll keep SIGHUP ignored in the signal tests (it does, rightly, under nohup itself)."""
    for sig in interrupt.HANDLED:
        signal.signal(sig, signal.SIG_DFL)


def vvroll_process(*argv, **kw):
    env = {**os.environ, "PYTHONPATH": str(REPO), "OPENBLAS_NUM_THREADS": "1"}
    kw.setdefault("preexec_fn", default_signals)
    return subprocess.Popen([sys.executable, "-m", "harness.cli", *argv], env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, **kw)



def wait_rows(history: Path, rows: int, proc, timeout_s=60.0) -> None:
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout_s:
        if history.exists() and history.read_text().count("\n") > rows:
            return
        assert proc.poll() is None, proc.communicate()
        time.sleep(0.05)
    raise AssertionError(f"{history}: fewer than {rows} rows after {timeout_s} s")


def one_line_error(err: str) -> None:
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err, err

