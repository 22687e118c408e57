"""The end of a run that writes its folder (harness.run.run_scenario): the rows since the last flush
written and the files closed, the run judged, metrics.json, timing.json and the end status into
run.json; the result. A signal meanwhile waits until they are written (harness.interrupt)."""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path

from harness import criteria, interrupt, judging, rundir, writers

DT_S = 0.01  # the controller's step (s)


@dataclass(frozen=True)
class RunResult:
    """status: "completed", "diverged", "interrupted" or "error" (a limiter failure or a crash; the
    traceback of a crash is in run.json); message says what and when."""

    scenario: str
    plant: str
    status: str
    message: str
    out_dir: str
    claims: tuple
    wall_s: float
    criteria: tuple = ()
    label: str = ""


def write_rest(writer, k, write_error, status, message):
    """The rows since the last flush, and the files closed; a full disk: status error."""
    try:
        try:
            if write_error is None and writer is not None:
                writer.write()
        finally:
            if writer is not None:
                writer.close()
    except OSError as exc:
        write_error = write_error or exc
        status, message = "error", f"output not written at t={k * DT_S:.2f} s: {rundir.describe_os_error(exc)}"
    return write_error, status, message


def finish(flight, out: Path, status, message, write_error, started) -> RunResult:
    """Judge the claims and criteria; write metrics.json, timing.json and the end status into run.json.
    A signal arriving meanwhile waits until they are written (harness.interrupt.deferred)."""
    scenario, plant_name, record = flight.scenario, flight.plant_name, flight.record
    run_info = record.info
    with interrupt.deferred():
        run_info.update(status=status, message=message)
        status_written = True
        try:  # the end status first, in place if the disk is full
            writers.write_status(out, run_info)
        except OSError as exc:
            write_error, status_written = write_error or exc, False
        try:
            judging.judge(record)
        except Exception as exc:  # tables cut short by a write failure: no verdicts rather than a crash
            if write_error is None:
                raise
            record.claims, record.criteria = [], []
            record.summary = {"unreadable": f"{type(exc).__name__}: {exc}"}
            record.summary["verdicts"] = criteria.verdict_counts([], [])
        wall = time.perf_counter() - started
        try:
            rundir.write_atomic(out / "metrics.json", writers.metrics_json(record))
            rundir.write_atomic(out / "timing.json", writers.timing_json(record.controller_ms, wall))
        except OSError as exc:
            write_error = write_error or exc
        run_info.update(wall_s=wall)
        if status_written:
            try:
                writers.write_status(out, run_info)
            except OSError as exc:
                write_error = write_error or exc
    if write_error is not None:
        where = "" if status_written else "; run.json still says running"
        cause = rundir.describe_os_error(write_error)
        said = message.endswith(cause)  # "output not written at t=...: <cause>": not said twice
        raise rundir.OutputError(f"{scenario.name} on {plant_name}: {message}{where}"
                                 + ("" if said else f"; cannot write {cause}"))
    result = RunResult(scenario.name, plant_name, status, message, str(out), tuple(record.claims), wall,
                       tuple(record.criteria), run_info["label"])
    if status == "interrupted":
        raise KeyboardInterrupt(message)
    return result
