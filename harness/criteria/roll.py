"""Roll criteria, per leg (runs with a roll command; direction-aware, derived from the command).

A leg is a run of the commanded roll rate (history p_pilot_rad_s) of one sign: a pulse, or a
segment between returns to zero or sign changes. Leg k is judged over its window, from its start
(the run's start for the first) to the next leg's start (the run's end for the last):
  roll_bank_capture   the time the bank enters, and stays in, target +/- bank_tol_deg up to the
                      window's end (run time, s), against the leg's deadline;
  roll_overshoot      bank past the target in the leg's direction, % of the leg's bank change;
  roll_residual_p     max |P| from the deadline to the window's end (rad/s);
  roll_beta_excursion max |beta - beta_HQ| from the leg's start to its deadline (deg).
The target is the scenario's (``[criteria] roll_legs``, or ``target_bank_deg`` for one leg, or the
bank a ``bank_capture`` element was sized for), else where the command takes the aircraft: the
initial bank plus the integral of the prefiltered roll-rate command (p_prefilt) up to the window's
end. The deadline is the scenario's (``by_s``, ``capture_time_s``), else the end of the leg's command
plus capture_after_command_s, never past the window's end. One leg keeps the plain ids
(roll_bank_capture ...); several get _leg1, _leg2 ... A leg's change runs from the previous leg's
target (the initial bank for the first).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pandas as pd

from harness.criteria.choice import DT_S, Limits, RollLegTarget
from harness.criteria.verdict import _not_evaluated, _result
from harness.metrics import ClaimResult
from harness.targets import Target

ACTIVE_RAD_S = 1e-12  # a commanded roll rate above this is a command


@dataclass(frozen=True)
class RollPlan:
    """One leg of the roll command: start/end of its pilot input (run time, s), the bank it starts
    from and its target (deg), the target's origin ("scenario", "bank_capture" or "command"), the
    capture deadline and the end of the leg's window (run time, s), its number (1-based)."""

    t_command_start_s: float
    t_command_end_s: float
    phi0_deg: float
    target_deg: float
    target_from: str
    deadline_s: float
    t_window_start_s: float = 0.0
    t_window_end_s: float = math.inf
    index: int = 1
    deadline_cut: bool = False  # the default deadline fell after the next leg's start: cut to it

    @property
    def change_deg(self) -> float:
        return self.target_deg - self.phi0_deg


def command_legs(t_s: np.ndarray, p_rad_s: np.ndarray) -> list[tuple[int, int]]:
    """(first, last + 1) sample indices of each leg: maximal runs of one nonzero sign of the command."""
    sign = np.where(np.abs(p_rad_s) > ACTIVE_RAD_S, np.sign(p_rad_s), 0.0)
    legs, start = [], None
    for k, s in enumerate(sign):
        if start is not None and s != sign[start]:
            legs.append((start, k))
            start = None
        if start is None and s != 0.0:
            start = k
    if start is not None:
        legs.append((start, len(sign)))
    return legs


def roll_legs(df: pd.DataFrame, limits: Limits, targets: tuple[RollLegTarget | None, ...] = ()) -> list[RollPlan]:
    """The legs of the roll the pilot commanded (empty when the run has no roll command). targets:
    per leg, the scenario's target or None (criteria.CriteriaChoice.leg_targets; a count that does
    not match the legs is refused by the scenario loader, here the extra ones are ignored)."""
    if df.empty or "p_pilot_rad_s" not in df:
        return []
    t = df.t_s.values
    legs = command_legs(t, df.p_pilot_rad_s.values)
    if not legs:
        return []
    phi0 = float(df.phi_deg.values[0])
    if len(legs) == 1 and not targets and limits.target_bank_deg is not None:
        targets = (RollLegTarget(limits.target_bank_deg, limits.capture_time_s),)
    cum = np.concatenate([[0.0], np.cumsum(df.p_prefilt_rad_s.values)]) * DT_S  # rad, up to sample k
    t_run_end = float(t[-1]) + DT_S
    out, start_from = [], phi0
    for i, (a, b) in enumerate(legs):
        w_end = legs[i + 1][0] if i + 1 < len(legs) else len(t)
        t_w_end = float(t[w_end]) if w_end < len(t) else t_run_end
        given = targets[i] if i < len(targets) else None
        if given is not None:
            target, origin = given.target_bank_deg, "scenario"
        else:
            target, origin = phi0 + math.degrees(float(cum[w_end])), "command"
        t_cmd_end = float(t[b - 1]) + DT_S
        if given is not None and given.by_s is not None:
            deadline, cut = given.by_s, False
        else:
            deadline = t_cmd_end + limits.capture_after_command_s
            if len(legs) == 1 and limits.capture_time_s is not None:
                deadline = limits.capture_time_s
            cut = deadline > t_w_end + 1e-9 and w_end < len(t)
            deadline = min(deadline, t_w_end) if w_end < len(t) else deadline
        out.append(RollPlan(float(t[a]), t_cmd_end, start_from, float(target), origin, float(deadline),
                            float(t[0]) if i == 0 else float(t[a]), t_w_end, i + 1, cut))
        start_from = float(target)
    return out


def roll_plan(df: pd.DataFrame, limits: Limits) -> RollPlan | None:
    """The first leg of the roll the pilot commanded (None when the run has no roll command)."""
    legs = roll_legs(df, limits)
    return legs[0] if legs else None


def with_origin(plans: list[RollPlan], origins: tuple[str, ...]) -> list[RollPlan]:
    """Name where each scenario-given target came from ("bank_capture" for a sized element)."""
    from dataclasses import replace
    return [replace(p, target_from=o) if p.target_from == "scenario" and o else p for p, o in
            zip(plans, list(origins) + [""] * (len(plans) - len(origins)))]


def _leg_words(plan: RollPlan, n_legs: int) -> str:
    """How a verdict names its leg: nothing for a one-leg roll (the category says roll)."""
    return "" if n_legs == 1 else f"roll leg {plan.index}: "


def _origin_words(plan: RollPlan) -> str:
    return {"scenario": "from the scenario", "bank_capture": "the bank_capture element's",
            "command": "where the prefiltered command integrates to"}[plan.target_from]


def leg_criteria(df: pd.DataFrame, plan: RollPlan, n_legs: int, lim: Limits, gating: bool) -> list[ClaimResult]:
    """The four verdicts of one leg (ids suffixed _leg<k> when the roll has several legs)."""
    sfx = "" if n_legs == 1 else f"_leg{plan.index}"
    who = _leg_words(plan, n_legs)
    t, phi = df.t_s.values, df.phi_deg.values
    tgt, tol = plan.target_deg, lim.bank_tol_deg
    where = f"target {tgt:+.1f} deg ({_origin_words(plan)}) from {plan.phi0_deg:+.1f} deg"
    window = (t >= plan.t_window_start_s - 1e-9) & (t < plan.t_window_end_s - 1e-9)
    w_idx = np.flatnonzero(window)
    last_t = float(t[w_idx[-1]]) if len(w_idx) else float("nan")
    ends = "the run's end" if plan.t_window_end_s >= float(t[-1]) + DT_S - 1e-9 else \
        f"leg {plan.index + 1}'s start ({plan.t_window_end_s:.2f} s)"
    out = []
    # capture
    desc = f"{who}bank captured within {tol:g} deg of {tgt:+.1f} deg (and held) by t = {plan.deadline_s:.2f} s"
    no_target = ("no roll target: the scenario's [criteria] sets no target_bank_deg and the law produces no "
                 "prefiltered roll command (p_prefilt_rad_s) to integrate")
    band = Target("phi_deg", f"{who or 'roll: '}target {tgt:+.1f}° ±{tol:g}°, by {plan.deadline_s:.2f} s", tgt, tol,
                  t0_s=plan.t_command_start_s, t1_s=min(plan.t_window_end_s, float(t[-1])),
                  deadline_s=plan.deadline_s)
    cut = f"; deadline cut to {ends}" if plan.deadline_cut else ""
    if not math.isfinite(tgt):
        out.append(_not_evaluated("roll_bank_capture" + sfx, "roll", desc, "s", "<=", plan.deadline_s, no_target,
                                  gating))
    elif plan.t_window_end_s >= float(t[-1]) + DT_S - 1e-9 and float(t[-1]) + DT_S < plan.deadline_s - 1e-9:
        out.append(_not_evaluated("roll_bank_capture" + sfx, "roll", desc, "s", "<=", plan.deadline_s,
                                  f"the run ends at {float(t[-1]) + DT_S:.2f} s, before the deadline; {where}",
                                  gating, target=band))
    else:
        ph = phi[w_idx]
        outside = np.flatnonzero(np.abs(ph - tgt) > tol)
        d = math.copysign(1.0, plan.change_deg) if plan.change_deg else 1.0
        final = float(ph[-1])
        if len(outside) == 0:
            t_cap = float(t[w_idx[0]])
        elif outside[-1] == len(ph) - 1:
            t_cap = float("inf")
        else:
            t_cap = float(t[w_idx[outside[-1] + 1]])
        if not math.isfinite(t_cap):
            miss = d * (final - tgt)
            what = (f"not captured: final phi {final:+.1f} deg at {last_t:.2f} s ({ends}), "
                    f"{abs(miss):.1f} deg {'short of' if miss < 0 else 'past'} {tgt:+.1f} deg")
        elif t_cap > plan.deadline_s + 1e-9:
            what = f"captured late: in the band from {t_cap:.2f} s, {t_cap - plan.deadline_s:.2f} s after the deadline"
        else:
            what = f"captured at {t_cap:.2f} s (phi {final:+.1f} deg at {last_t:.2f} s)"
        out.append(_result("roll_bank_capture" + sfx, "roll", desc, t_cap, "s", "<=", plan.deadline_s,
                           f"{what}; {where}{cut}", gating, target=band))
    # overshoot
    change = abs(plan.change_deg)
    desc = f"{who}overshoot past {tgt:+.1f} deg in the roll's direction (% of the {change:.1f}-deg bank change)"
    if not math.isfinite(tgt):
        out.append(_not_evaluated("roll_overshoot" + sfx, "roll", desc, "%", "<=", lim.max_overshoot_pct, no_target,
                                  gating))
    elif change < 1.0:
        out.append(_not_evaluated("roll_overshoot" + sfx, "roll", desc, "%", "<=", lim.max_overshoot_pct,
                                  f"bank change {plan.change_deg:+.2f} deg: no direction to overshoot in", gating))
    else:
        d = math.copysign(1.0, plan.change_deg)
        m = window & (t >= plan.t_command_start_s - 1e-9)
        excess = d * (phi[m] - tgt)
        k = int(np.argmax(excess))
        past = max(0.0, float(excess[k]))
        bound = Target("phi_deg", f"{who}overshoot bound {tgt + d * lim.max_overshoot_pct * change / 100:+.1f}° "
                       f"({lim.max_overshoot_pct:g} % of {change:.1f}°)", tgt + d * lim.max_overshoot_pct * change / 100.0,
                       t0_s=plan.t_command_start_s, t1_s=min(plan.t_window_end_s, float(t[-1])))
        pct = 100.0 * past / change
        note = (f"phi went {past:.2f} deg past {tgt:+.1f} deg (at {float(t[m][k]):.2f} s)" if past > 0 else
                f"phi never passed {tgt:+.1f} deg") + f"; {where}"
        out.append(_result("roll_overshoot" + sfx, "roll", desc, pct, "%", "<=", lim.max_overshoot_pct, note, gating,
                           target=bound))
    # residual P
    desc = f"{who}|P| after the capture deadline t = {plan.deadline_s:.2f} s (roll arrested)"
    m = window & (t >= plan.deadline_s - 1e-9)
    band_p = Target("p_stab_rad_s", f"{who}roll arrested, |P| ≤ {lim.residual_p_rad_s:g} rad/s after "
                    f"{plan.deadline_s:.2f} s", 0.0, lim.residual_p_rad_s, t0_s=plan.deadline_s,
                    t1_s=min(plan.t_window_end_s, float(t[-1])))
    if m.sum() < 2:
        out.append(_not_evaluated("roll_residual_p" + sfx, "roll", desc, "rad/s", "<=", lim.residual_p_rad_s,
                                  f"no time left between the deadline ({plan.deadline_s:.2f} s) and {ends}",
                                  gating, target=band_p))
    else:
        p = np.abs(df.p_stab_rad_s.values[m])
        k = int(np.argmax(p))
        out.append(_result("roll_residual_p" + sfx, "roll", desc, float(p[k]), "rad/s", "<=", lim.residual_p_rad_s,
                           f"|P| {float(p[k]):.3f} rad/s at {float(t[m][k]):.2f} s", gating, target=band_p))
    # beta excursion
    m = (t >= plan.t_command_start_s - 1e-9) & (t < plan.deadline_s - 1e-9)
    desc = f"{who}max |beta - beta_HQ| during the roll ({plan.t_command_start_s:.2f}-{plan.deadline_s:.2f} s)"
    band_b = Target("beta_deg", f"{who}|β − β_HQ| ≤ {lim.max_beta_excursion_deg:g}° "
                    f"({plan.t_command_start_s:.2f}–{plan.deadline_s:.2f} s)", 0.0, lim.max_beta_excursion_deg,
                    about="beta_hq_deg", t0_s=plan.t_command_start_s, t1_s=plan.deadline_s)
    if m.any():
        e = np.abs(df.beta_deg.values[m] - df.beta_hq_deg.values[m])
        k = int(np.argmax(e))
        out.append(_result("roll_beta_excursion" + sfx, "roll", desc, float(e[k]), "deg", "<=",
                           lim.max_beta_excursion_deg, f"|beta - beta_HQ| {float(e[k]):.2f} deg at "
                           f"{float(t[m][k]):.2f} s", gating, target=band_b))
    else:
        out.append(_not_evaluated("roll_beta_excursion" + sfx, "roll", desc, "deg", "<=", lim.max_beta_excursion_deg,
                                  "no samples between the leg's start and its deadline", gating))
    return out


def _roll_criteria(df: pd.DataFrame, lim: Limits, gating: bool,
                   targets: tuple[RollLegTarget | None, ...] = (), origins: tuple[str, ...] = ()) -> list[ClaimResult]:
    plans = with_origin(roll_legs(df, lim, targets), origins)
    out = []
    for plan in plans:
        out += leg_criteria(df, plan, len(plans), lim, gating)
    return out
