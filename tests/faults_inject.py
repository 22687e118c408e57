"""Signal injection at every bytecode of the write path (tests/test_faults_write_path.py).

A Python signal handler runs between two bytecodes of the main thread, so the set of places a
signal can end a run is the set of opcodes it executes: :class:`Tracer` (``sys.settrace`` with
opcode events, in the files of :data:`FILES` only) records them, then delivers a handled signal
at any one of them by calling harness.interrupt's own handler there, exactly as Python would
(held back inside ``interrupt.deferred``, raised as ``Interrupted`` otherwise). Deterministic: the
same run executes the same opcodes.
"""

from __future__ import annotations

import contextlib
import dataclasses
import shutil
import signal
import sys
from pathlib import Path

from aircraft.truth_plant import TruthModelPlant
from harness import interrupt
from harness import run as run_module
from harness import scenario as scen

HARNESS = Path(run_module.__file__).resolve().parent
FILES = {str(HARNESS / f) for f in ("run.py", "run_end.py", "record.py", "writers.py", "rundir.py", "interrupt.py",
                                          "threads.py")} \
    | {contextlib.__file__}  # interrupt.deferred's and threads.frozen_heap's entry and exit
FLUSH_EVERY_STEPS = 10  # the tests' runs flush every 0.1 s simulated (the real runs: every 1 s)
DURATION_S = 0.25  # flushes at t = 0.09 and 0.19 s, the last 6 rows written at the end
SCENARIO = "alpha-pulse-elevator-failure-identified"  # all four tables, identification.csv included


def scenario():
    return dataclasses.replace(scen.resolve(SCENARIO), duration_s=DURATION_S, plants=("truth",))


class Tracer:
    """Opcode events in :data:`FILES` once armed: recorded as keys (no ``at``), or a signal delivered at
    the first event of the place ``at`` (a key). A key is the opcode's place (file, function, offset),
    the functions of FILES that called it, so the same statement reached from the loop's flush and
    from the final write are two places, and the loop's phase (:func:`key_of`). Places are matched by
    key, not by counting events: a garbage collection runs finalizers at moments that vary."""

    def __init__(self, at: tuple | None = None, signum: int = signal.SIGINT, files: set[str] = FILES):
        self.at, self.signum, self.files = at, signum, files
        self.armed = False
        self.keys: list[tuple] | None = [] if at is None else None
        self.delivered_at: tuple | None = None

    def _global(self, frame, event, arg):
        if frame.f_code.co_filename in self.files:
            frame.f_trace_opcodes = True
            frame.f_trace_lines = False
            return self._local
        return None

    def _local(self, frame, event, arg):
        if event != "opcode" or not self.armed:
            return self._local
        if self.keys is not None:
            self.keys.append(key_of(frame, self.files))
        elif frame.f_lasti == self.at[2] and frame.f_code.co_name == self.at[1] \
                and Path(frame.f_code.co_filename).name == self.at[0] and key_of(frame, self.files) == self.at:
            self.delivered_at = self.at
            self.armed = False
            interrupt._handler(self.signum, frame)  # raises here unless held back, as Python's would
        return self._local

    def __enter__(self):
        sys.settrace(self._global)
        return self

    def __exit__(self, *exc):
        sys.settrace(None)
        return False


def key_of(frame, files: set[str] = FILES) -> tuple:
    """(file, function, offset, callers, phase): phase, in the loop, is how many steps' rows wait for
    the next flush, 0 (the flush's step), 1 or 2 (two or more); None outside the loop."""
    code = frame.f_code
    callers = []
    phase = None
    f = frame
    while f is not None:
        if f.f_code.co_filename in files:
            if f is not frame:
                callers.append(f.f_code.co_name)
            if f.f_code.co_name == "_loop" and phase is None:
                phase = min((f.f_locals.get("k", 0) + 1) % FLUSH_EVERY_STEPS, 2)
        f = f.f_back
    return (Path(code.co_filename).name, code.co_name, frame.f_lasti, tuple(callers), phase)


def fly(out: Path, tracer: Tracer | None = None, arm_at_s: float = 0.1, first_at_step: int | None = None):
    """run_scenario into ``out`` with ``tracer`` armed at the progress call of ``arm_at_s`` (just
    after the first flush), or, with ``first_at_step``, a first SIGINT delivered inside the plant's
    step of that step and ``tracer`` armed then (its signal the second). Returns the exception
    run_scenario raised (KeyboardInterrupt expected) or None."""
    def progress(plant, t_s, total_s):
        if tracer is not None and first_at_step is None and t_s >= arm_at_s - 1e-9:
            tracer.armed = True

    real_step = TruthModelPlant.step
    steps = []

    def step(plant, command, dt_s):
        steps.append(1)
        if len(steps) == first_at_step + 1:
            if tracer is not None:
                tracer.armed = True
            interrupt._handler(signal.SIGINT, None)
        return real_step(plant, command, dt_s)

    if first_at_step is not None:
        TruthModelPlant.step = step
    try:
        if tracer is None:
            run_module.run_scenario(scenario(), "truth", out, progress=progress)
        else:
            with tracer:
                run_module.run_scenario(scenario(), "truth", out, progress=progress)
    except BaseException as exc:  # KeyboardInterrupt expected; anything else is a finding
        return exc
    finally:
        TruthModelPlant.step = real_step
    return None


def first_places(keys: list[tuple]) -> dict[tuple, int]:
    """Each distinct place and the index of its first event."""
    first = {}
    for i, k in enumerate(keys):
        first.setdefault(k, i)
    return first


def lines(path: Path) -> list[str]:
    return path.read_text().splitlines(keepends=True) if path.exists() else []


TABLES = ("history.csv", "timing.csv", "modes.csv", "identification.csv")


def problems(out: Path, ref: Path, raised) -> list[str]:
    """What is wrong with the interrupted run in ``out`` against the uninterrupted ``ref``: every
    deterministic table a prefix of the reference's, byte for byte, holding the rows of the same
    steps (history's), timing.csv the same steps, run.json and metrics.json one status, the
    signal raised (KeyboardInterrupt) and the message naming the step it ended at."""
    import json

    found = []
    if not isinstance(raised, KeyboardInterrupt):
        found.append(f"run_scenario raised {raised!r}, not KeyboardInterrupt")
    try:
        info = json.loads((out / "run.json").read_text())
        status = json.loads((out / "metrics.json").read_text())["status"]
    except (OSError, ValueError, KeyError) as exc:
        return found + [f"run.json/metrics.json: {exc!r}"]
    if info["status"] != status or info["status"] not in ("interrupted", "completed"):
        found.append(f"run.json {info['status']!r}, metrics.json {status!r}")
    got = {name: lines(out / name) for name in TABLES}
    want = {name: lines(ref / name) for name in TABLES}
    for name in ("history.csv", "modes.csv", "identification.csv"):
        if got[name] != want[name][:len(got[name])]:
            k = next(i for i, (a, b) in enumerate(zip(got[name], want[name])) if a != b) \
                if any(a != b for a, b in zip(got[name], want[name])) else len(want[name])
            found.append(f"{name}: {len(got[name]) - 1} rows, not the reference's first ones (line {k} differs"
                         f" or extra: {got[name][k][:40] if k < len(got[name]) else ''!r})")
    steps = [line.split(",", 1)[0] for line in got["history.csv"][1:]]
    if info["status"] == "completed" and got["history.csv"] != want["history.csv"]:
        found.append(f"completed with {len(steps)} of {len(want['history.csv']) - 1} rows")
    if [line.split(",", 1)[0] for line in got["timing.csv"][1:]] != steps:
        found.append(f"timing.csv {len(got['timing.csv']) - 1} rows, history.csv {len(steps)}")
    if len(got["identification.csv"]) != len(got["history.csv"]):
        found.append(f"identification.csv {len(got['identification.csv']) - 1} rows, history.csv {len(steps)}")
    last_t = float(steps[-1]) if steps else -1.0
    modes_want = [line for line in want["modes.csv"][1:] if float(line.split(",", 1)[0]) <= last_t + 1e-9]
    if got["modes.csv"][1:] != modes_want:
        found.append(f"modes.csv {len(got['modes.csv']) - 1} rows, {len(modes_want)} up to t = {last_t} s")
    if info["status"] == "interrupted":
        said = info["message"]
        if not any(f"t={t:.2f} s" in said for t in (last_t, last_t + 0.01)):
            found.append(f"message {said!r} for the last row t = {last_t} s")
    return found


FIRST_AT_STEP = 15  # a second signal's sweep: the first lands in the plant's step at t = 0.15 s


class handlers:
    """vvroll's signal handlers installed (as the CLI does), the flush every FLUSH_EVERY_STEPS, and the
    process's handlers put back after."""

    def __enter__(self):
        self.saved = {sig: signal.getsignal(sig) for sig in interrupt.HANDLED}
        self.hook = sys.unraisablehook
        self.flush = run_module.FLUSH_EVERY_STEPS
        run_module.FLUSH_EVERY_STEPS = FLUSH_EVERY_STEPS
        interrupt.install()
        return self

    def __exit__(self, *exc):
        run_module.FLUSH_EVERY_STEPS = self.flush
        for sig, handler in self.saved.items():
            signal.signal(sig, handler)
        sys.unraisablehook = self.hook
        return False


def places(root: Path, second: bool = False) -> dict[tuple, int]:
    """The reference run into root/ref (once) and the places of a recorded run (after the first flush,
    or with ``second`` after a first SIGINT at FIRST_AT_STEP)."""
    with handlers():
        if not (root / "ref" / "metrics.json").exists():
            assert fly(root / "ref") is None
        tracer = Tracer()
        raised = fly(root / ("record-second" if second else "record"), tracer,
                     first_at_step=FIRST_AT_STEP if second else None)
        assert isinstance(raised, KeyboardInterrupt) if second else raised is None, raised
    return first_places(tracer.keys)


def sweep(root: Path, chosen: list[tuple[tuple, int]], signum=signal.SIGINT, second: bool = False) -> list[str]:
    """Deliver ``signum`` at each chosen place (key, index of its first event when recorded), one run
    each; the problems found, one line per place (with ``second``: the run must end as the first
    SIGINT said)."""
    import json
    import tempfile

    bad = []
    with handlers():
        for key, i in chosen:
            out = Path(tempfile.mkdtemp(prefix=f"{'second-' if second else ''}{signal.Signals(signum).name}-{i}-",
                                        dir=root)) / "run"
            tracer = Tracer(at=key, signum=signum)
            raised = fly(out, tracer, first_at_step=FIRST_AT_STEP if second else None)
            found = problems(out, root / "ref", raised) if tracer.delivered_at == key else \
                ["the run went another way: the place was not reached"]
            if second and not found:  # the first's end; the second's only if it came in the first's handler
                said = json.loads((out / "run.json").read_text())["message"]
                first = f"interrupted (SIGINT) at t={FIRST_AT_STEP * 0.01:.2f} s"
                in_handler = key[1] in ("_handler", "_raise") and "_loop" in key[3]
                if said != first and not (in_handler and said == first.replace("SIGINT", "SIGTERM")):
                    found = [f"not the first signal's end: run.json {said!r}, raised {raised!r}"]
            if found:
                bad.append(f"{key}: {'; '.join(found)} ({out})")
            else:
                shutil.rmtree(out.parent)  # ~4,200 runs in the whole sweep
    return bad


if __name__ == "__main__":  # the whole sweep (tests run a part): python tests/faults_inject.py [SIGNAL] [--second]
    import tempfile
    import time

    second = "--second" in sys.argv
    names = [a for a in sys.argv[1:] if not a.startswith("--")]
    signum = getattr(signal, names[0]) if names else signal.SIGTERM if second else signal.SIGINT
    root = Path(tempfile.mkdtemp(prefix="vvroll-inject-"))
    t0 = time.monotonic()
    found = places(root, second)
    bad = sweep(root, list(found.items()), signum, second)
    for line in bad:
        print("BAD", line)
    print(f"{signal.Signals(signum).name}{' after a first SIGINT' if second else ''}: {len(bad)} bad of "
          f"{len(found)} places ({time.monotonic() - t0:.0f} s; runs in {root})")
