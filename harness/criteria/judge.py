"""judge(): every general criterion on one run's tables; judge_info(): with the scenario and status from
its run.json dict (harness.judging); judge_run_dir(): on a run folder."""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import pandas as pd

from harness import clearance
from harness.criteria.bounds import _departure, _real_time, _surfaces
from harness.criteria.channels import command_criteria
from harness.criteria.choice import CriteriaChoice, choice_from_dict, disabled
from harness.criteria.hypothesis import _truth_hypothesis
from harness.criteria.roll import _roll_criteria
from harness.criteria.stability import _stability
from harness.criteria.verdict import _not_evaluated, _result
from harness.metrics import NOT_EVALUATED, ClaimResult


def judge(history: pd.DataFrame, modes: pd.DataFrame, timing: pd.DataFrame | None, *, status: str,
          message: str = "", choice: CriteriaChoice = CriteriaChoice(), failure_t_s: float | None = None,
          gating: bool = True) -> list[ClaimResult]:
    """Every general criterion on one run's tables. gating: whether FAILs count against the run
    (False for "beyond the paper" scenarios: findings). Criteria disabled by the scenario are
    returned NOT EVALUATED, saying so. An empty list when the scenario's groups omit "general"."""
    if "general" not in choice.groups:
        return []
    lim = choice.limits()
    out = [_result("run_completed", "run", "the run reached its end (not diverged, not crashed)",
                   1.0 if status == "completed" else 0.0, "-", ">=", 1.0, "" if status == "completed" else message,
                   gating)]
    out += _stability(modes, failure_t_s, lim, gating)
    out += clearance.judge(modes, failure_t_s, lim, gating, _result, _not_evaluated)
    out += clearance.judge_handling(history, modes, failure_t_s, lim, gating, _result, _not_evaluated)
    if not history.empty:
        out += _departure(history, lim, gating) + _surfaces(history, lim, gating)
    out.append(_real_time(timing, lim, gating))
    if not history.empty:
        out.append(_truth_hypothesis(history, lim, gating))
        given = choice.roll_legs or lim.target_bank_deg is not None
        out += _roll_criteria(history, lim, gating, choice.leg_targets(),
                              () if given else tuple("bank_capture" if leg else "" for leg in choice.implied_roll_legs))
        out += command_criteria(history, lim, gating)
    return [replace(c, verdict=NOT_EVALUATED, passed=False, value=float("nan"),
                    note="disabled in the scenario's [criteria]") if disabled(c.claim_id, choice.disable) else c
            for c in out]


def judge_info(history: pd.DataFrame, modes: pd.DataFrame, timing: pd.DataFrame | None, info: dict,
               status: str | None = None, message: str = "") -> list[ClaimResult]:
    """judge() on a run's tables, with the scenario (group, failures, [criteria]) and the end status
    taken from its run.json dict ``info`` (harness.judging: a live run and a folder alike)."""
    scen = info.get("scenario", {})
    failures = scen.get("failures") or []
    choice = choice_from_dict(scen.get("criteria"))
    # the surface position and rate bounds follow the scenario's actuators ([plant.actuators]
    # position_limits_deg, rate_limits_deg_s) unless its [criteria] sets them
    actuators = (scen.get("plant") or {}).get("actuators") or {}
    given = dict(choice.values)
    for key, names, scale in (("rate_limits_deg_s", ("elevator_rate_max_rad_s", "aileron_rate_max_rad_s",
                                                     "rudder_rate_max_rad_s"), math.radians),
                              ("position_limits_deg", ("elevator_limit_deg", "aileron_limit_deg",
                                                       "rudder_limit_deg"), float)):
        values = actuators.get(key)
        if values and len(values) == 3:
            for name, v in zip(names, values):
                given.setdefault(name, scale(float(v)))
    choice = replace(choice, values=tuple(sorted(given.items())))
    return judge(history, modes, timing if timing is not None and len(timing.columns) else None,
                 status=status or info.get("status", "unknown"), message=message or info.get("message", ""),
                 choice=choice,
                 failure_t_s=min(f["t_s"] for f in failures) if failures else None,
                 gating=scen.get("group", "custom") != "beyond the paper" and choice.gate)


def judge_run_dir(run_dir: str | Path, status: str | None = None, message: str = "") -> list[ClaimResult]:
    """judge_info() on a run folder (read by harness.reader)."""
    from harness.reader import read_record
    record = read_record(run_dir, verdicts=False)
    return judge_info(record.history.frame(), record.modes.frame(),
                      record.timing.frame() if record.timing is not None else None, record.info, status, message)
