"""Many runs, each in a fresh process of its own (``vvroll validate``).

* One process per run (multiprocessing "fork": it starts with everything imported), each with
  its own pipe: a worker killed
  (``kill -9``, a JSBSim abort) costs only its own run, which is flown once more in a fresh
  process and then, if it dies again, recorded as an error. The other runs go on. (A
  ``ProcessPoolExecutor`` breaks as a whole when one worker dies.)
* A worker's stdout and stderr (solver banners, tracebacks) go to its log file, never the terminal.
* Ctrl-C, SIGTERM or SIGHUP to the harness: no further run starts; the running ones get SIGTERM
  and end as "interrupted" (rows so far, metrics.json and run.json kept, see harness.interrupt);
  :func:`run_jobs` returns what finished and what was never started.
"""

from __future__ import annotations

import json
import multiprocessing
import multiprocessing.connection
import os
import signal
import time
import traceback
from collections import deque
from dataclasses import dataclass
from pathlib import Path

from controller.riccati import warm_up
from harness import interrupt
from harness.scenario import Scenario

STOP_GRACE_S = 60.0  # after a stop, a worker still running this long is killed
POLL_S = 0.2


@dataclass(frozen=True)
class Job:
    """One run: ``scenario`` on ``plant`` into ``out_dir``; the worker's output goes to ``log_path``."""

    scenario: Scenario
    plant: str
    out_dir: Path
    log_path: Path


@dataclass
class Outcome:
    """What :func:`run_jobs` did: ``results`` (one RunResult per job flown, in job order),
    ``not_started`` (jobs a stop kept from starting), ``interrupted`` (a stop was asked for)."""

    results: list
    not_started: list
    interrupted: bool


def _context():
    """fork where there is one: a run starts at once with everything imported, and no caller's
    ``__main__`` is re-imported (forkserver and spawn do that); spawn elsewhere."""
    try:
        return multiprocessing.get_context("fork")
    except ValueError:
        return multiprocessing.get_context("spawn")


def _status_on_disk(out_dir: Path, default: str) -> str:
    try:
        return json.loads((out_dir / "run.json").read_text()).get("status", default)
    except (OSError, ValueError, AttributeError):
        return default


def _worker(job: Job, conn, force: bool) -> None:
    """Child process: fly one job, send ("progress", t) messages and one ("done", RunResult)."""
    with open(job.log_path, "a", encoding="utf-8") as log:  # banners, tracebacks: into the log
        os.dup2(log.fileno(), 1)
        os.dup2(log.fileno(), 2)
    from harness.rundir import OutputError
    from harness.run import RunResult, run_scenario
    from harness.threads import pin_blas_threads
    pin_blas_threads()
    interrupt.install()

    def send(msg):
        with interrupt.deferred():  # a signal must not cut a message in half
            conn.send(msg)

    def progress(_plant, t_s, _total):
        send(("progress", t_s))

    name, plant, out = job.scenario.name, job.plant, str(job.out_dir)
    try:
        result = run_scenario(job.scenario, job.plant, job.out_dir, progress=progress, force=force)
    except KeyboardInterrupt as exc:
        status = _status_on_disk(job.out_dir, "interrupted")
        result = RunResult(name, plant, status, str(exc) or "interrupted", out, (), 0.0)
    except OutputError as exc:
        result = RunResult(name, plant, "error", str(exc), out, (), 0.0)
    except Exception as exc:  # a bug: say what, keep the traceback in the log
        traceback.print_exc()
        result = RunResult(name, plant, "error", f"{type(exc).__name__}: {exc}", out, (), 0.0)
    try:
        send(("done", result))
    except KeyboardInterrupt:
        send(("done", result))
    conn.close()


class _Running:
    def __init__(self, ctx, index: int, job: Job, attempt: int, force: bool):
        self.index, self.job, self.attempt = index, job, attempt
        self.result = None
        self.conn, child = ctx.Pipe(duplex=False)
        job.log_path.parent.mkdir(parents=True, exist_ok=True)
        self.proc = ctx.Process(target=_worker, args=(job, child, force), name=f"vvroll-{job.scenario.name}-{job.plant}")
        self.proc.start()
        child.close()  # so that the worker's death reads as EOF here
        self.open = True

    def receive(self, on_progress) -> None:
        """Read every message waiting on the pipe."""
        while self.open:
            try:
                if not self.conn.poll():
                    return
                kind, value = self.conn.recv()
            except (EOFError, OSError):
                self.open = False
                return
            if kind == "progress" and on_progress:
                on_progress(self.index, value, self.proc.pid)
            elif kind == "done":
                self.result = value


def _death(exitcode) -> str:
    if exitcode is not None and exitcode < 0:
        try:
            return f"killed by {signal.Signals(-exitcode).name}"
        except ValueError:
            return f"killed by signal {-exitcode}"
    return f"exited with status {exitcode} without a result"


def run_jobs(jobs: list[Job], workers: int, force: bool = False, on_start=None, on_progress=None,
             on_done=None) -> Outcome:
    """Fly ``jobs`` with at most ``workers`` processes at a time.

    Callbacks: ``on_start(i, attempt)``, ``on_progress(i, t_s, pid)``, ``on_done(i, RunResult)``.
    ``force`` is passed to run_scenario (a rerun after a worker died always replaces the dead run)."""
    from harness.run import RunResult
    if workers < 1:
        raise ValueError("workers must be >= 1")
    ctx = _context()
    warm_up()  # the controller's compiled kernels, once here: forked runs inherit them (no load, no compile)
    pending = deque((i, 0) for i in range(len(jobs)))
    running: list[_Running] = []
    results: dict[int, object] = {}
    stop = {"signal": None, "at": None}

    def on_signal(signum, _frame):
        if stop["signal"] is None:
            stop["signal"], stop["at"] = signal.Signals(signum).name, time.monotonic()

    previous = {sig: signal.getsignal(sig) for sig in interrupt.HANDLED}
    for sig in interrupt.HANDLED:
        signal.signal(sig, on_signal)
    forwarded = set()
    try:
        while pending or running:
            if stop["signal"]:
                pending.clear()
                for r in running:
                    if r.proc.pid not in forwarded and r.proc.is_alive():
                        forwarded.add(r.proc.pid)
                        try:
                            os.kill(r.proc.pid, signal.SIGTERM)  # ends its run as interrupted
                        except ProcessLookupError:
                            pass
                    if time.monotonic() - stop["at"] > STOP_GRACE_S and r.proc.is_alive():
                        r.proc.kill()
            while pending and len(running) < workers and not stop["signal"]:
                i, attempt = pending.popleft()
                if on_start:
                    on_start(i, attempt)
                running.append(_Running(ctx, i, jobs[i], attempt, force or attempt > 0))
            waitables = [r.conn for r in running if r.open] + [r.proc.sentinel for r in running]
            multiprocessing.connection.wait(waitables, timeout=POLL_S)
            for r in list(running):
                r.receive(on_progress)
                if r.proc.is_alive() and r.result is None:
                    continue
                r.proc.join(timeout=1)
                if r.proc.is_alive():  # sent its result but has not exited yet
                    continue
                r.receive(on_progress)
                running.remove(r)
                r.conn.close()
                job = r.job
                if r.result is not None:
                    result = r.result
                elif stop["signal"]:
                    result = RunResult(job.scenario.name, job.plant, _status_on_disk(job.out_dir, "interrupted"),
                                       f"interrupted ({stop['signal']}); worker {_death(r.proc.exitcode)}",
                                       str(job.out_dir), (), 0.0)
                elif r.attempt == 0:
                    with open(job.log_path, "a", encoding="utf-8") as log:
                        log.write(f"\n[vvroll] worker {_death(r.proc.exitcode)}; flying the run again in a "
                                  "fresh process\n")
                    pending.appendleft((r.index, 1))
                    continue
                else:
                    result = RunResult(job.scenario.name, job.plant, "error",
                                       f"worker process {_death(r.proc.exitcode)}, twice (log: {job.log_path})",
                                       str(job.out_dir), (), 0.0)
                results[r.index] = result
                if on_done:
                    on_done(r.index, result)
    finally:
        for r in running:  # only on an exception in here: leave no orphan behind
            if r.proc.is_alive():
                r.proc.kill()
                r.proc.join(timeout=5)
        for sig, handler in previous.items():
            signal.signal(sig, handler)
    not_started = [jobs[i] for i in range(len(jobs)) if i not in results]
    return Outcome([results[i] for i in sorted(results)], not_started, stop["signal"] is not None)
