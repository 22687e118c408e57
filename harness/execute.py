"""Many runs on a few long-lived worker processes (``vvroll validate``).

* ``workers`` processes (multiprocessing "fork": each starts with everything imported), each
  flying one run after another, each with its own pipe. A process is reused for the next run
  (what a process warms up once -- imports, compiled kernels, caches of identical inputs -- is
  not paid per run; a run's bytes do not depend on what the process flew before: every run is a
  function of its scenario, and validate's 32 runs flown in one process give the same history.csv
  and metrics.json as each in a fresh one).
* A worker killed (``kill -9``, a JSBSim abort) costs only the run it was flying: a fresh process
  takes its place, flies that run once more and then, if it dies again, the run is recorded as an
  error. The other runs go on. (A ``ProcessPoolExecutor`` breaks as a whole when one worker dies.)
* A worker's stdout and stderr (solver banners, tracebacks) go to the log file of the run it is
  flying, never the terminal.
* Ctrl-C, SIGTERM or SIGHUP to the harness: no further run starts; the running ones get SIGTERM
  and end as "interrupted" (rows so far, metrics.json and run.json kept, see harness.interrupt);
  idle workers are told to exit; :func:`run_jobs` returns what finished and what was never started.
"""

from __future__ import annotations

import json
import multiprocessing
import multiprocessing.connection
import os
import signal
import sys
import time
import traceback
from collections import deque
from dataclasses import dataclass
from pathlib import Path

from aircraft.actuator_kernel import warm_up as warm_up_actuators
from aircraft.frames_kernel import warm_up as warm_up_frames
from aircraft.navigation_kernel import warm_up as warm_up_navigation
from aircraft.truth_kernel import warm_up as warm_up_truth
from controller.design_kernel import warm_up as warm_up_model
from controller.lp_kernels import warm_up as warm_up_limiter
from controller.margins_kernel import warm_up as warm_up_margins
from controller.riccati import warm_up
from controller.terminal import warm_up as warm_up_terminal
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
    """fork where there is one: a worker starts at once with everything imported, and no caller's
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


def _serve(conn, inherited: list) -> None:
    """Worker process: fly each ("job", index, Job, force) it is sent, answering with
    ("progress", index, t_s) messages and one ("done", index, RunResult); exit on None, on the end
    of the pipe, or on a signal between runs. ``inherited``: the harness's ends of the other
    workers' pipes, copied by the fork, closed here (so that each worker sees the end of its own
    pipe when the harness goes away)."""
    for other in inherited:
        other.close()
    from harness.threads import pin_blas_threads
    pin_blas_threads()
    interrupt.install()
    try:
        while True:
            msg = conn.recv()
            if msg is None:
                return
            _, index, job, force = msg
            if not _fly_one(conn, index, job, force):
                return
    except (EOFError, OSError, KeyboardInterrupt):  # the harness went away, or a signal while idle
        return
    finally:
        conn.close()


def _fly_one(conn, index: int, job: Job, force: bool) -> bool:
    """Fly one job (output into its log); False when a signal ended it (the worker then exits)."""
    from harness.rundir import OutputError
    from harness.run import RunResult, run_scenario
    sys.stdout.flush()
    sys.stderr.flush()
    with open(job.log_path, "a", encoding="utf-8") as log:  # banners, tracebacks: into this run's log
        os.dup2(log.fileno(), 1)
        os.dup2(log.fileno(), 2)

    def send(msg):
        with interrupt.deferred():  # a signal must not cut a message in half (it is raised after it)
            conn.send(msg)

    def progress(_plant, t_s, _total):
        send(("progress", index, t_s))

    name, plant, out = job.scenario.name, job.plant, str(job.out_dir)
    carry_on = True
    try:
        result = run_scenario(job.scenario, job.plant, job.out_dir, progress=progress, force=force)
    except KeyboardInterrupt as exc:
        status = _status_on_disk(job.out_dir, "interrupted")
        result = RunResult(name, plant, status, str(exc) or "interrupted", out, (), 0.0)
        carry_on = False
    except OutputError as exc:
        result = RunResult(name, plant, "error", str(exc), out, (), 0.0)
    except Exception as exc:  # a bug: say what, keep the traceback in the log
        traceback.print_exc()
        result = RunResult(name, plant, "error", f"{type(exc).__name__}: {exc}", out, (), 0.0)
    finally:
        sys.stdout.flush()
        sys.stderr.flush()
    try:
        send(("done", index, result))
    except KeyboardInterrupt:  # raised after the message went: the result is out, stop here
        carry_on = False
    return carry_on


class _Worker:
    """A worker process and its pipe; ``index`` is the job it is flying (None when idle)."""

    def __init__(self, ctx, others: list):
        self.conn, child = ctx.Pipe(duplex=True)
        self.proc = ctx.Process(target=_serve, args=(child, [w.conn for w in others]), name="vvroll-worker")
        self.proc.start()
        child.close()  # so that the worker's death reads as EOF here
        self.open = True
        self.index = self.attempt = self.result = None

    def assign(self, index: int, job: Job, attempt: int, force: bool) -> None:
        self.index, self.attempt, self.result = index, attempt, None
        job.log_path.parent.mkdir(parents=True, exist_ok=True)
        self.conn.send(("job", index, job, force))

    def receive(self, on_progress) -> None:
        """Read every message waiting on the pipe (those of an earlier job are dropped)."""
        while self.open:
            try:
                if not self.conn.poll():
                    return
                kind, index, value = self.conn.recv()
            except (EOFError, OSError):
                self.open = False
                return
            if index != self.index:
                continue
            if kind == "progress" and on_progress:
                on_progress(index, value, self.proc.pid)
            elif kind == "done":
                self.result = value

    def dismiss(self) -> None:
        """Tell an idle worker to exit (it also exits when the pipe closes)."""
        if self.open:
            try:
                self.conn.send(None)
            except (OSError, ValueError):
                pass


def _death(exitcode) -> str:
    if exitcode is not None and exitcode < 0:
        try:
            return f"killed by {signal.Signals(-exitcode).name}"
        except ValueError:
            return f"killed by signal {-exitcode}"
    return f"exited with status {exitcode} without a result"


def warm_up_all() -> None:
    """Compile (or load from numba's cache) every kernel a run calls: the controller's and the plants'."""
    warm_up()
    warm_up_model()
    warm_up_terminal()
    warm_up_limiter()
    warm_up_actuators()
    warm_up_truth()
    warm_up_frames()
    warm_up_navigation()
    warm_up_margins()


def run_jobs(jobs: list[Job], workers: int, force: bool = False, on_start=None, on_progress=None,
             on_done=None, order=None) -> Outcome:
    """Fly ``jobs`` on at most ``workers`` processes, each flying one job at a time, in job order
    (``order``: the job indices in the order they are to start; the results stay in job order).

    Callbacks: ``on_start(i, attempt)``, ``on_progress(i, t_s, pid)``, ``on_done(i, RunResult)``.
    ``force`` is passed to run_scenario (a rerun after a worker died always replaces the dead run)."""
    from harness.run import RunResult
    if workers < 1:
        raise ValueError("workers must be >= 1")
    ctx = _context()
    warm_up_all()  # once here: forked runs inherit them (no load, no compile)
    order = list(range(len(jobs))) if order is None else list(order)
    if sorted(order) != list(range(len(jobs))):
        raise ValueError(f"order must hold each job index 0..{len(jobs) - 1} once, got {order}")
    pending = deque((i, 0) for i in order)
    pool: list[_Worker] = []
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
        while pending or any(w.index is not None for w in pool):
            busy = [w for w in pool if w.index is not None]
            if stop["signal"]:
                pending.clear()
                for w in busy:
                    if w.proc.pid not in forwarded and w.proc.is_alive():
                        forwarded.add(w.proc.pid)
                        try:
                            os.kill(w.proc.pid, signal.SIGTERM)  # ends its run as interrupted
                        except ProcessLookupError:
                            pass
                    if time.monotonic() - stop["at"] > STOP_GRACE_S and w.proc.is_alive():
                        w.proc.kill()
            while pending and not stop["signal"]:
                i, attempt = pending[0]
                idle = next((w for w in pool if w.index is None and w.proc.is_alive() and w.open), None)
                if (idle is None or attempt > 0) and len(pool) < workers:  # a rerun: always a fresh process
                    idle = _Worker(ctx, pool)
                    pool.append(idle)
                if idle is None:
                    break
                pending.popleft()
                if on_start:
                    on_start(i, attempt)
                try:
                    idle.assign(i, jobs[i], attempt, force or attempt > 0)
                except (OSError, ValueError):  # died since is_alive(): its death is handled below
                    idle.index, idle.attempt = i, attempt
            busy = [w for w in pool if w.index is not None]
            waitables = [w.conn for w in busy if w.open] + [w.proc.sentinel for w in busy]
            if waitables:
                multiprocessing.connection.wait(waitables, timeout=POLL_S)
            for w in busy:
                w.receive(on_progress)
                if w.result is None and w.proc.is_alive():
                    continue
                if w.result is None:  # dead: read what it sent before it died
                    w.proc.join(timeout=1)
                    w.receive(on_progress)
                i, job, result = w.index, jobs[w.index], w.result
                if result is None:
                    pool.remove(w)
                    w.conn.close()
                    if stop["signal"]:
                        result = RunResult(job.scenario.name, job.plant,
                                           _status_on_disk(job.out_dir, "interrupted"),
                                           f"interrupted ({stop['signal']}); worker {_death(w.proc.exitcode)}",
                                           str(job.out_dir), (), 0.0)
                    elif w.attempt == 0:
                        with open(job.log_path, "a", encoding="utf-8") as log:
                            log.write(f"\n[vvroll] worker {_death(w.proc.exitcode)}; flying the run again in a "
                                      "fresh process\n")
                        pending.appendleft((i, 1))
                        continue
                    else:
                        result = RunResult(job.scenario.name, job.plant, "error",
                                           f"worker process {_death(w.proc.exitcode)}, twice (log: {job.log_path})",
                                           str(job.out_dir), (), 0.0)
                w.index = w.attempt = w.result = None
                results[i] = result
                if on_done:
                    on_done(i, result)
            for w in list(pool):  # a worker that died between runs: gone (a fresh one replaces it if needed)
                if w.index is None and not w.proc.is_alive():
                    pool.remove(w)
                    w.conn.close()
    finally:
        for w in pool:
            w.dismiss()
        deadline = time.monotonic() + 5.0
        for w in pool:
            w.proc.join(timeout=max(0.0, deadline - time.monotonic()))
            if w.proc.is_alive():  # only on an exception in here, or a worker stuck: leave no orphan
                w.proc.kill()
                w.proc.join(timeout=5)
            w.conn.close()
        for sig, handler in previous.items():
            signal.signal(sig, handler)
    not_started = [jobs[i] for i in range(len(jobs)) if i not in results]
    return Outcome([results[i] for i in sorted(results)], not_started, stop["signal"] is not None)
