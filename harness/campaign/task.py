"""One campaign run as a pure function: a small :class:`Case` in, a small row record out.

The run is the loop ``vvroll fly`` runs (harness.run), flown in memory (``harness.run.fly_record``:
no folder, no CSV, no JSON, nothing fsynced) and judged once on its record, as a run folder would
be; the row keeps what the campaign table needs (inputs, status, every criterion's value and
verdict, key metrics, wall and CPU time, worker). ``versions()`` (git, twice) is taken once per
worker process. With a history path the history is kept as Parquet there (the folder must be
reachable from the worker: a shared file system for workers on other machines).
"""

from __future__ import annotations

import math
import os
import socket
import time
from pathlib import Path

import numpy as np

from harness.campaign.cases import Case

CRITERION_FIELDS = ("claim_id", "group", "figure", "description", "value", "unit", "op", "threshold", "verdict",
                    "gating", "note")
_PINNED = False
_VERSIONS: dict | None = None


def _pin_once() -> None:
    global _PINNED
    if not _PINNED:
        from harness.threads import pin_blas_threads
        pin_blas_threads()
        _PINNED = True


def _versions() -> dict:
    """harness.run.versions() of this worker process, taken once."""
    global _VERSIONS
    if _VERSIONS is None:
        from harness.run import versions
        _VERSIONS = versions()
    return _VERSIONS


def worker_name() -> str:
    try:
        from distributed import get_worker
        return get_worker().address
    except (ImportError, ValueError):
        return f"{socket.gethostname()}:{os.getpid()}"


def _fields(result) -> dict:
    """The fields of a ClaimResult a row keeps (``asdict`` without copying its target: ~1 ms a run less)."""
    return {k: getattr(result, k) for k in CRITERION_FIELDS + ("passed",)}


def _criteria(metrics: dict) -> list[dict]:
    """Paper claims (group "paper") and, where the run has them, the general criteria."""
    from harness.criteria import MACHINE_DEPENDENT
    out = []
    for group_default, key in (("paper", "claims"), ("general", "criteria")):
        for c in metrics.get(key, []) or []:
            if c.get("claim_id") in MACHINE_DEPENDENT:  # timing: not a deterministic result of the case
                continue
            row = {k: c.get(k) for k in CRITERION_FIELDS}
            row["group"] = c.get("group") or group_default
            row["value"] = float(c["value"]) if c.get("value") is not None else float("nan")
            row["threshold"] = float(c["threshold"]) if c.get("threshold") is not None else float("nan")
            row["verdict"] = c.get("verdict") or ("PASS" if c.get("passed") else "FAIL")
            row["gating"] = bool(c.get("gating", True))
            for k in ("claim_id", "figure", "description", "unit", "op", "note"):
                row[k] = str(row[k] if row[k] is not None else "")
            out.append(row)
    return out


def _key_metrics(record) -> dict:
    """Least damping, largest pole real part and least disk margins over the modes, peak surface rate,
    end time and LP activity of a judged run record (the defaults when there is none)."""
    out = {"least_damping": math.nan, "max_real_s_1_s": math.nan, "peak_rate_rad_s": math.nan, "t_end_s": math.nan,
           "lp_active_steps": 0, "least_disk_margin_db": math.nan, "least_disk_phase_margin_deg": math.nan}
    if record is None:
        return out
    modes = record.modes
    if len(modes):
        # the table's columns as the written file reads back (LiveTable/FrameTable.column), no DataFrame built
        names = set(modes.names) if hasattr(modes, "names") else set(modes.frame().columns)

        def column(name: str) -> np.ndarray:
            return np.asarray(modes.column(name), dtype=float)

        vals = column("min_damping")
        out["least_damping"] = float(np.nanmin(vals)) if np.isfinite(vals).any() else math.nan
        out["max_real_s_1_s"] = float(np.nanmax(column("max_real_s_1_s")))
        # least over the run and the three loops broken one at a time (controller.margins)
        for key, cols in (("least_disk_margin_db", ("disk_gm_de_db", "disk_gm_da_db", "disk_gm_dr_db")),
                          ("least_disk_phase_margin_deg", ("disk_pm_de_deg", "disk_pm_da_deg", "disk_pm_dr_deg"))):
            vals = np.column_stack([column(c) for c in cols]) if set(cols) <= names else np.array([math.nan])
            if np.isfinite(vals).any():  # all NaN: not computed (margins = false)
                out[key] = float(np.nanmin(vals))
    summary = record.summary
    if "peak_rate_rad_s" in summary:
        out["peak_rate_rad_s"] = float(max(summary["peak_rate_rad_s"].values()))
    out["t_end_s"] = float(summary.get("t_end_s", math.nan))
    out["lp_active_steps"] = int(sum(v for k, v in summary.get("lp_steps", {}).items()
                                     if k not in ("inactive", "disabled")))
    return out


def verdict_of(status: str, criteria: list[dict]) -> str:
    """The status (in capitals) of a run that did not complete; else FAIL if a gating criterion
    failed (harness.criteria: a FAIL that counts against the run), PASS if at least one criterion
    passed and none that gates failed, NOT EVALUATED if none was judged."""
    if status != "completed":
        return status.upper()
    if any(c["verdict"] == "FAIL" and c.get("gating", True) for c in criteria):
        return "FAIL"
    return "PASS" if any(c["verdict"] == "PASS" for c in criteria) else "NOT EVALUATED"


def fly_case(case: Case) -> dict:
    """Fly one case; never raises for a run that goes wrong (the status says what happened)."""
    _pin_once()
    from aircraft.trim import TrimError
    from harness import scenario as scen
    from harness.run import fly_record
    wall0, cpu0 = time.perf_counter(), time.thread_time()
    criteria, message, history, record = [], "", "", None
    try:
        where = f"{case.scenario_file} (campaign row {case.row_id})" if case.scenario_file else \
            f"campaign row {case.row_id}"  # a python: law is found beside the base scenario's file
        s = scen.from_dict(case.scenario_raw, where)
        record = fly_record(s, case.plant, modes_every_steps=case.modes_every_steps, versions_info=_versions(),
                            margins=case.margins)
        status, message = record.status, record.message
        if status == "interrupted":  # as a run folder's run, which raises after writing: no verdicts kept
            message = "interrupted"
        else:
            criteria = _criteria({"claims": [_fields(c) for c in record.claims],
                                  "criteria": [_fields(c) for c in record.criteria]})
    except TrimError as exc:
        status, message = "untrimmable", str(exc)
    except KeyboardInterrupt:
        status, message = "interrupted", "interrupted"
    except Exception as exc:  # a crash: the row says so, the campaign goes on
        status, message = "error", f"{type(exc).__name__}: {exc}"
    key = _key_metrics(record)
    if case.history_path and record is not None:
        Path(case.history_path).parent.mkdir(parents=True, exist_ok=True)
        part = Path(case.history_path + ".tmp")
        record.history.frame().to_parquet(part, index=False)
        os.replace(part, case.history_path)
        history = case.history_path
    return row_record(case, status, message, criteria, key, time.perf_counter() - wall0,
                      time.thread_time() - cpu0, worker_name(), history)


def row_record(case: Case, status: str, message: str, criteria: list[dict], key: dict, wall_s: float,
               cpu_s: float, worker: str, history: str = "") -> dict:
    counts = {v: sum(c["verdict"] == v for c in criteria) for v in ("PASS", "FAIL", "NOT EVALUATED")}
    return {"row_id": case.row_id, "digest": case.digest, "kind": case.kind, "plant": case.plant,
            "seed": int(case.scenario_raw.get("seed", 0)), "params": case.params, "status": status,
            "message": message, "verdict": verdict_of(status, criteria), "n_pass": counts["PASS"],
            "n_fail": counts["FAIL"], "n_not_evaluated": counts["NOT EVALUATED"], "criteria": criteria, **key,
            "wall_s": float(wall_s), "cpu_s": float(cpu_s), "worker": worker, "history": history}


def lost_row(case: Case, message: str) -> dict:
    """The row of a case whose worker process died under it (JSBSim abort, worker killed)."""
    return row_record(case, "error", message, [], _key_metrics(None), math.nan, math.nan, "", "")
