"""BLAS thread pinning for every process that computes, and the heap frozen for the closed loop.

numpy/scipy on OpenBLAS start one thread per core in every process; with two processes
on two cores a 0.4-ms control step became 7.7 ms (the BLAS threads of one process
competing with the other's). The control law's matrices are small (11x11, 60x60), so one
BLAS thread per process is also the fastest choice when the machine is idle.
"""

from __future__ import annotations

import contextlib
import gc
import os

BLAS_THREADS = 1
_ENV_VARS = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")


def pin_blas_threads(n: int = BLAS_THREADS) -> None:
    """Limit BLAS/OpenMP pools of this process to ``n`` threads (now, via threadpoolctl, and for
    child processes, via the environment variables they read at start-up)."""
    from threadpoolctl import threadpool_limits
    for var in _ENV_VARS:
        os.environ[var] = str(n)
    threadpool_limits(limits=n)


@contextlib.contextmanager
def frozen_heap():
    """The closed loop's block: everything alive at its start (imports, trim, the compiled kernels,
    CVXPY's problems) moved out of the cyclic garbage collector's sight (gc.freeze), given back at
    the end. Without it a full collection over that heap landed inside one control step: a step of
    78-154 ms in every ``vvroll bench`` (worst step 0.5-1.6 ms with it, 2 runs)."""
    gc.freeze()  # no gc.collect() first: over this heap it costs ~0.1 s; frozen garbage is freed after
    try:
        yield
    finally:
        gc.unfreeze()
