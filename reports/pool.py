"""The report's heavy parts (matplotlib figures) in parallel worker processes.

:func:`run_ordered` calls ``fn(state, key)`` for every key, ``workers`` at a time, in forked
processes: they inherit ``state`` (the loaded runs, their DataFrames) from the parent, so only the
keys go to a worker and only the results (base64 PNGs, Sections) come back. Results come back in
key order, whatever order the workers finish in, and a figure drawn in a worker is the same PNG
bytes as one drawn in the parent (Agg, no metadata), so the report's bytes do not depend on the
worker count. ``cost(key)`` orders the submissions longest first (the last task to start is a short
one, so neither process idles long at the end).

Where there is no fork (or ``workers`` is 1, or one task), everything runs in this process. A worker
that dies (killed, out of memory) breaks the pool: the keys without a result are then computed in
this process, so the report is still built. An exception raised by ``fn`` is raised here, as in a
serial run; it, Ctrl-C or SIGTERM end the workers at once. (fn must be a module-level function;
what it changes in ``state`` stays in the worker.)
"""

from __future__ import annotations

import multiprocessing
import os
import signal
import sys
from concurrent.futures import ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool

_JOB = None  # (fn, state) of the running run_ordered, inherited by the forked workers


def default_workers() -> int:
    """The CPUs this process may run on (os.cpu_count where affinity is unknown)."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:
        return max(1, os.cpu_count() or 1)


def _quiet_worker() -> None:
    """A figure worker leaves signals to the parent: Ctrl-C is the parent's to act on (it ends the
    workers), SIGTERM ends a worker at once, without a traceback on the terminal."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    for sig in (signal.SIGTERM, signal.SIGHUP):
        signal.signal(sig, signal.SIG_DFL)


def _call(key):
    fn, state = _JOB
    return fn(state, key)


def _fork_context():
    try:
        return multiprocessing.get_context("fork")
    except ValueError:
        return None


def run_ordered(fn, keys: list, state, workers: int, cost=None, meanwhile=None) -> list:
    """[fn(state, key) for key in keys], computed by up to ``workers`` forked processes.
    ``meanwhile(finished)``: work for this process while the workers compute (called once, after the
    keys are handed out; ``finished()`` says whether every key's call has ended); serially, it is
    called after the results."""
    global _JOB
    keys = list(keys)
    ctx = _fork_context()
    if workers <= 1 or len(keys) <= 1 or ctx is None:
        results = [fn(state, k) for k in keys]
        if meanwhile:
            meanwhile(lambda: True)
        return results
    order = sorted(range(len(keys)), key=lambda i: -cost(keys[i])) if cost else list(range(len(keys)))
    results: dict[int, object] = {}
    _JOB = (fn, state)
    before = set(multiprocessing.active_children())
    pool = ProcessPoolExecutor(max_workers=min(workers, len(keys)), mp_context=ctx, initializer=_quiet_worker)
    try:
        futures = {i: pool.submit(_call, keys[i]) for i in order}
        if meanwhile:
            meanwhile(lambda: all(f.done() for f in futures.values()))
        for i in order:
            try:
                results[i] = futures[i].result()
            except BrokenProcessPool:
                break
    except BaseException:  # Ctrl-C, SIGTERM, an exception in fn: stop the other parts at once
        for proc in set(multiprocessing.active_children()) - before:
            proc.terminate()
        raise
    finally:
        pool.shutdown(wait=True, cancel_futures=True)
        _JOB = None
    missing = [i for i in range(len(keys)) if i not in results]
    if missing:
        print(f"report: a figure worker process died; drawing {len(missing)} part(s) in this process",
              file=sys.stderr)
        for i in missing:
            results[i] = fn(state, keys[i])
    return [results[i] for i in range(len(keys))]
