"""Dask worker preload of the local cluster (harness.campaign.engine): a terminal's Ctrl-C reaches
every process of its process group, the worker processes included, where asyncio and
multiprocessing answer it with a library traceback (33 lines per worker) before the campaign can
say "interrupted". The campaign process alone handles the signal: it cancels the runs in flight and
closes the cluster, which ends the workers (harness.campaign.runner); so a worker ignores SIGINT.
"""

from __future__ import annotations

import signal
import threading


def dask_setup(worker=None) -> None:
    """Called by distributed in each worker process as it starts (its event loop runs in the main thread)."""
    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGINT, signal.SIG_IGN)
