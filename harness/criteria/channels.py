"""alpha and beta commands: tracking, each step reached, overshoot and settling; holds of the
channels not commanded; off-axis coupling of an alpha or beta command.

A channel is commanded when its pilot input (history alpha_pilot_deg, beta_pilot_deg) leaves its
trim value (alpha_stab 0, the trim sideslip beta0) anywhere in the run. Then (ids as in metrics.json):
  <ch>_tracking_rms / <ch>_tracking_peak  RMS and max |x - x_HQ| over the run (deg): the paper's pulse
                           claims (Figs. 7, 10) in general;
  and for each step of the command (a jump of the pilot input held >= STEP_MIN_HOLD_S; ramps and
  tables are judged by their tracking only), up to the next jump or the run's end (its window):
  <ch>_capture             the first time x is within tol of the commanded value (run time, s),
                           tol = max(step_tol_pct of the step, step_tol_min_deg), by the step's start
                           + <ch>_capture_s (never past the window's end);
  <ch>_settling            the time after which x stays within tol up to the window's end, by the
                           step's start + <ch>_settle_s (never past the window's end);
  <ch>_overshoot           x past the commanded value in the step's direction, % of the step (steps
                           of at least 1 deg).
  One step keeps the plain ids; several get _step1, _step2 ...
A channel not commanded is held (<ch>_hold, bank_hold when no roll is commanded): max |x - x0| over
the run within <ch>_hold_deg. Off-axis coupling of an alpha command with no roll command:
alpha_coupling_p |P - P0| and (no beta command either) alpha_coupling_r |R - R0|; of a beta command
with no roll command: beta_coupling_p |P - P0| (the paper's Figs. 8 and 11).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
import pandas as pd

from harness.criteria.choice import DT_S, Limits
from harness.criteria.verdict import _not_evaluated, _result
from harness.metrics import ClaimResult
from harness.targets import Target

COMMAND_TOL_DEG = 1e-9  # a pilot input further than this from trim is a command
STEP_MIN_HOLD_S = 0.1  # a jump of the pilot input held at least this long is a step (ramps are not)
MAX_STEPS = 20  # steps judged one by one per channel; a longer sequence: the first 20 (said so)
MIN_OVERSHOOT_STEP_DEG = 1.0  # a smaller step has no meaningful overshoot in %


@dataclass(frozen=True)
class Channel:
    """One commanded channel's columns: the judged signal, the pilot's input and the HQ model."""

    name: str  # "alpha" | "beta"
    signal: str
    pilot: str
    hq: str
    symbol: str  # as a figure's legend writes it


CHANNELS = {"alpha": Channel("alpha", "alpha_stab_deg", "alpha_pilot_deg", "alpha_hq_deg", "α"),
            "beta": Channel("beta", "beta_deg", "beta_pilot_deg", "beta_hq_deg", "β")}


@dataclass(frozen=True)
class Step:
    """A step of a channel's command: from ``before`` to ``value`` (deg) at t_s, judged up to t_end_s."""

    index: int
    t_s: float
    t_end_s: float
    before: float
    value: float
    held: bool  # the command stays at value over the whole window

    @property
    def size(self) -> float:
        return self.value - self.before


def trim_command(df: pd.DataFrame, ch: Channel) -> float:
    """The pilot input that commands nothing: alpha_stab 0 (stability axes fixed at the trim), beta0."""
    return 0.0 if ch.name == "alpha" else float(df.beta_deg.values[0])


def commanded(df: pd.DataFrame, ch: Channel) -> bool:
    return ch.pilot in df and bool(np.any(np.abs(df[ch.pilot].values - trim_command(df, ch)) > COMMAND_TOL_DEG))


def roll_commanded(df: pd.DataFrame) -> bool:
    return "p_pilot_rad_s" in df and bool(np.any(np.abs(df.p_pilot_rad_s.values) > 1e-12))


def steps(df: pd.DataFrame, ch: Channel) -> list[Step]:
    """The steps of a channel's command (jumps held at least STEP_MIN_HOLD_S), in time order."""
    t, u = df.t_s.values, df[ch.pilot].values
    prev = np.concatenate([[trim_command(df, ch)], u[:-1]])
    jumps = np.flatnonzero(np.abs(u - prev) > COMMAND_TOL_DEG)
    bounds = list(jumps) + [len(u)]
    out = []
    for i, k in enumerate(jumps):
        end = bounds[i + 1]
        if (end - k) * DT_S < STEP_MIN_HOLD_S - 1e-9:
            continue
        t_end = float(t[end]) if end < len(t) else float(t[-1]) + DT_S
        out.append(Step(len(out) + 1, float(t[k]), t_end, float(prev[k]), float(u[k]),
                        bool(np.all(np.abs(u[k:end] - u[k]) <= COMMAND_TOL_DEG))))
    return out


def _body_words(df: pd.DataFrame, ch: Channel, x: float, value: float) -> str:
    """For alpha, the same in body axes (alpha_body = alpha_stab + the trim's alpha_body)."""
    if ch.name != "alpha" or "alpha_body_deg" not in df:
        return ""
    off = float(df.alpha_body_deg.values[0] - df.alpha_stab_deg.values[0])
    return f" (alpha_body {x + off:.1f} deg of {value + off:.1f} deg)"


def step_criteria(df: pd.DataFrame, ch: Channel, step: Step, n_steps: int, lim: Limits,
                  gating: bool) -> list[ClaimResult]:
    sfx = "" if n_steps == 1 else f"_step{step.index}"
    who = f"{ch.name} step {step.index}" if n_steps > 1 else f"{ch.name} step"
    t, x = df.t_s.values, df[ch.signal].values
    w = (t >= step.t_s - 1e-9) & (t < step.t_end_s - 1e-9)
    tw, xw = t[w], x[w]
    t_run_end = float(t[-1]) + DT_S
    tol = max(lim.step_tol_pct / 100.0 * abs(step.size), lim.step_tol_min_deg)
    d = math.copysign(1.0, step.size) if step.size else 1.0
    what = f"{step.before:+.2f} -> {step.value:+.2f} deg at {step.t_s:.2f} s"
    capture_s, settle_s = (lim.alpha_capture_s, lim.alpha_settle_s) if ch.name == "alpha" else \
        (lim.beta_capture_s, lim.beta_settle_s)
    out = []
    if not step.held:
        note = "the command is not held at one value over the step (a ramp or a table follows): tracking only"
        for kind, unit in (("capture", "s"), ("settling", "s"), ("overshoot", "%")):
            out.append(_not_evaluated(f"{ch.name}_{kind}{sfx}", ch.name, f"{who} ({what}): {kind}", unit, "<=",
                                      float("nan"), note, gating))
        return out
    inside = np.abs(xw - step.value) <= tol
    # a deadline never falls after the next step's start (the run's end does not cut it: a run that
    # ends before it is not evaluated)
    last = step.t_end_s >= t_run_end - 1e-9
    deadline = step.t_s + capture_s if last else min(step.t_s + capture_s, step.t_end_s)
    # the pilot moves on before the step's capture time: a step not reached or settled by then is not a FAIL
    # (the command did not ask for it), only its tracking judges it
    short = "" if last or step.t_end_s - step.t_s >= capture_s - 1e-9 else (
        f"the command changes at {step.t_end_s:.2f} s, {step.t_end_s - step.t_s:.2f} s after the step, before its "
        f"{capture_s:g}-s capture time: judged by its tracking")
    desc = f"{who} ({what}): {ch.name} within {tol:.2f} deg of {step.value:+.2f} deg by t = {deadline:.2f} s"
    sym = who.replace(ch.name, ch.symbol, 1)  # "α step 2" in a legend
    band = Target(ch.signal, f"{sym}: {step.value:+.2f}° ±{tol:.2f}°, reached by {deadline:.2f} s",
                  step.value, tol, t0_s=step.t_s, t1_s=min(step.t_end_s, float(t[-1])), deadline_s=deadline)
    k_best = int(np.argmax(d * xw))
    best = float(xw[k_best])
    if inside.any():
        t_in = float(tw[np.argmax(inside)])
        note = f"{ch.name} within {tol:.2f} deg of {step.value:+.2f} deg at {t_in:.2f} s"
        if t_in > deadline + 1e-9:
            note = f"reached late: {note}, {t_in - deadline:.2f} s after the deadline"
        out.append(_result(f"{ch.name}_capture{sfx}", ch.name, desc, t_in, "s", "<=", deadline, note, gating,
                           target=band))
    elif last and t_run_end < deadline - 1e-9:
        out.append(_not_evaluated(f"{ch.name}_capture{sfx}", ch.name, desc, "s", "<=", deadline,
                                  f"the run ends at {t_run_end:.2f} s, before the deadline", gating, target=band))
    elif short:
        out.append(_not_evaluated(f"{ch.name}_capture{sfx}", ch.name, desc, "s", "<=", deadline,
                                  f"{short}; {ch.name} reached {best:+.2f} deg of {step.value:+.2f} deg", gating,
                                  target=band))
    else:
        out.append(_result(f"{ch.name}_capture{sfx}", ch.name, desc, float("inf"), "s", "<=", deadline,
                           f"not reached: {ch.name} reached {best:+.2f} deg of the commanded {step.value:+.2f} deg "
                           f"(at {float(tw[k_best]):.2f} s; tolerance {tol:.2f} deg)"
                           + _body_words(df, ch, best, step.value), gating, target=band))
    # settling: inside from some time up to the window's end
    settle_by = step.t_s + settle_s if last else min(step.t_s + settle_s, step.t_end_s)
    desc = (f"{who} ({what}): {ch.name} settled within {tol:.2f} deg of {step.value:+.2f} deg "
            f"(and held to {min(step.t_end_s, t_run_end):.2f} s) by t = {settle_by:.2f} s")
    settle_band = Target(ch.signal, band.label, step.value, tol, t0_s=band.t0_s, t1_s=band.t1_s,
                         deadline_s=settle_by)
    outside = np.flatnonzero(~inside)
    if len(outside) == 0:
        t_set, note = float(tw[0]), "within the band from the step's start"
    elif outside[-1] == len(xw) - 1:
        t_set = float("inf")
        note = (f"not settled: {ch.name} {float(xw[-1]):+.2f} deg at {float(tw[-1]):.2f} s, "
                f"{abs(float(xw[-1]) - step.value):.2f} deg from {step.value:+.2f} deg (tolerance {tol:.2f} deg)")
    else:
        t_set = float(tw[outside[-1] + 1])
        note = f"within the band from {t_set:.2f} s" + (f", {t_set - settle_by:.2f} s after the deadline"
                                                        if t_set > settle_by + 1e-9 else "")
    if (short or (last and t_run_end < settle_by - 1e-9)) and not t_set <= settle_by:
        # the run ends (or the command moves on) before the deadline and it has not settled: nothing to judge
        out.append(_not_evaluated(f"{ch.name}_settling{sfx}", ch.name, desc, "s", "<=", settle_by,
                                  short or f"the run ends at {t_run_end:.2f} s, before the settling deadline, "
                                  "not settled", gating, target=settle_band))
    else:
        if last and t_run_end < settle_by - 1e-9:
            note += f" to the run's end ({t_run_end:.2f} s)"
        out.append(_result(f"{ch.name}_settling{sfx}", ch.name, desc, t_set, "s", "<=", settle_by, note, gating,
                           target=settle_band))
    # overshoot
    desc = f"{who} ({what}): overshoot past {step.value:+.2f} deg (% of the {abs(step.size):.2f}-deg step)"
    if abs(step.size) < MIN_OVERSHOOT_STEP_DEG:
        out.append(_not_evaluated(f"{ch.name}_overshoot{sfx}", ch.name, desc, "%", "<=", lim.step_overshoot_pct,
                                  f"a {abs(step.size):.2f}-deg step (below {MIN_OVERSHOOT_STEP_DEG:g} deg): "
                                  "too small to judge an overshoot in %", gating))
    elif last and t_run_end < deadline - 1e-9 and not inside.any():
        out.append(_not_evaluated(f"{ch.name}_overshoot{sfx}", ch.name, desc, "%", "<=", lim.step_overshoot_pct,
                                  f"the run ends at {t_run_end:.2f} s, before the step is reached or its deadline",
                                  gating))
    else:
        past = max(0.0, d * (best - step.value))
        bound = step.value + d * lim.step_overshoot_pct / 100.0 * abs(step.size)
        note = (f"{ch.name} went {past:.2f} deg past {step.value:+.2f} deg (at {float(tw[k_best]):.2f} s)" if past > 0
                else f"{ch.name} never passed {step.value:+.2f} deg")
        out.append(_result(f"{ch.name}_overshoot{sfx}", ch.name, desc, 100.0 * past / abs(step.size), "%", "<=",
                           lim.step_overshoot_pct, note, gating,
                           target=Target(ch.signal, f"{sym}: overshoot bound {bound:+.2f}° "
                                         f"({lim.step_overshoot_pct:g} % of the step)", bound, t0_s=step.t_s,
                                         t1_s=min(step.t_end_s, float(t[-1])))))
    return out


def channel_criteria(df: pd.DataFrame, ch: Channel, lim: Limits, gating: bool) -> list[ClaimResult]:
    """Tracking over the run and every step of a commanded channel."""
    t = df.t_s.values
    e = df[ch.signal].values - df[ch.hq].values
    rms_thr, peak_thr = (lim.alpha_tracking_rms_deg, lim.alpha_tracking_peak_deg) if ch.name == "alpha" else \
        (lim.beta_tracking_rms_deg, lim.beta_tracking_peak_deg)
    k = int(np.argmax(np.abs(e)))
    rms = float(np.sqrt(np.mean(e * e)))
    found = steps(df, ch)
    capture_s = lim.alpha_capture_s if ch.name == "alpha" else lim.beta_capture_s
    t_run_end = float(t[-1]) + DT_S
    if found and t_run_end < found[0].t_s + capture_s - 1e-9:  # the response is cut short: nothing to judge
        why = (f"the run ends at {t_run_end:.2f} s, before the first step ({found[0].t_s:.2f} s) has had "
               f"{capture_s:g} s to be followed")
        out = [_not_evaluated(f"{ch.name}_tracking_rms", ch.name, f"RMS({ch.name} - {ch.name}_HQ) over the run", "deg",
                              "<=", rms_thr, why, gating),
               _not_evaluated(f"{ch.name}_tracking_peak", ch.name, f"max |{ch.name} - {ch.name}_HQ| over the run", "deg",
                              "<=", peak_thr, why, gating)]
        for s in found[:MAX_STEPS]:
            out += step_criteria(df, ch, s, len(found[:MAX_STEPS]), lim, gating)
        return out
    out = [_result(f"{ch.name}_tracking_rms", ch.name, f"RMS({ch.name} - {ch.name}_HQ) over the run",
                   rms, "deg", "<=", rms_thr, f"RMS {rms:.2f} deg over {float(t[0]):.2f}-{float(t[-1]) + DT_S:.2f} s; "
                   f"largest {ch.name} - {ch.name}_HQ {float(e[k]):+.2f} deg at {float(t[k]):.2f} s", gating),
           _result(f"{ch.name}_tracking_peak", ch.name, f"max |{ch.name} - {ch.name}_HQ| over the run",
                   float(abs(e[k])), "deg", "<=", peak_thr, f"{ch.name} - {ch.name}_HQ {float(e[k]):+.2f} deg at "
                   f"{float(t[k]):.2f} s", gating,
                   target=Target(ch.signal, f"{ch.symbol} within ±{peak_thr:g}° of its HQ model", 0.0, peak_thr,
                                 about=ch.hq))]
    judged = found[:MAX_STEPS]
    for s in judged:
        out += step_criteria(df, ch, s, len(judged), lim, gating)
    if len(found) > MAX_STEPS:
        out[-1] = replace(out[-1], note=out[-1].note + f"; {len(found) - MAX_STEPS} more steps after "
                          f"{found[MAX_STEPS - 1].t_end_s:.2f} s: tracking only")
    return out


def _hold(df: pd.DataFrame, cid: str, category: str, signal: str, name: str, unit: str, symbol: str, thr: float,
          why: str, gating: bool) -> ClaimResult:
    t, x = df.t_s.values, df[signal].values
    x0 = float(x[0])
    dev = x - x0
    k = int(np.argmax(np.abs(dev)))
    u = "°" if unit == "deg" else f" {unit}"
    words = (f"{name} {float(x[k]):+.2f} {unit} at {float(t[k]):.2f} s ({float(dev[k]):+.2f} {unit} from "
             f"{x0:+.2f} {unit}); {why}")
    return _result(cid, category, f"{name} held: max |{name} - {name}0| ({why})", float(abs(dev[k])), unit, "<=", thr,
                   words, gating, target=Target(signal, f"{symbol} hold: {x0:+.2f}{u} ±{thr:g}{u} ({why})", x0, thr))


def hold_criteria(df: pd.DataFrame, lim: Limits, gating: bool) -> list[ClaimResult]:
    """bank_hold, alpha_hold, beta_hold for the channels not commanded."""
    out = []
    if not roll_commanded(df):
        out.append(_hold(df, "bank_hold", "hold", "phi_deg", "phi", "deg", "φ", lim.bank_hold_deg,
                         "no roll commanded", gating))
    for ch, thr in ((CHANNELS["alpha"], lim.alpha_hold_deg), (CHANNELS["beta"], lim.beta_hold_deg)):
        if ch.pilot in df and not commanded(df, ch):
            out.append(_hold(df, f"{ch.name}_hold", "hold", ch.signal, ch.name, "deg", ch.symbol, thr,
                             f"no {ch.name} commanded", gating))
    return out


def coupling_criteria(df: pd.DataFrame, lim: Limits, gating: bool) -> list[ClaimResult]:
    """Off-axis rates of an alpha or beta command flown without a roll command."""
    if roll_commanded(df):
        return []
    a, b = commanded(df, CHANNELS["alpha"]), commanded(df, CHANNELS["beta"])
    cases = []
    if a:
        cases.append(("alpha_coupling_p", "alpha", "p_stab_rad_s", "P", lim.alpha_coupling_p_rad_s))
        if not b:
            cases.append(("alpha_coupling_r", "alpha", "r_stab_rad_s", "R", lim.alpha_coupling_r_rad_s))
    if b:
        cases.append(("beta_coupling_p", "beta", "p_stab_rad_s", "P", lim.beta_coupling_p_rad_s))
    out = []
    for cid, ch, col, name, thr in cases:
        t, x = df.t_s.values, df[col].values
        dev = x - float(x[0])
        k = int(np.argmax(np.abs(dev)))
        out.append(_result(cid, ch, f"off-axis coupling of the {ch} command: max |{name} - {name}0|",
                           float(abs(dev[k])), "rad/s", "<=", thr,
                           f"{name} {float(x[k]):+.3f} rad/s at {float(t[k]):.2f} s ({float(dev[k]):+.3f} from "
                           f"{float(x[0]):+.3f})", gating,
                           target=Target(col, f"{ch} command: |{name} − {name}0| ≤ {thr:g} rad/s", float(x[0]), thr)))
    return out


def command_criteria(df: pd.DataFrame, lim: Limits, gating: bool) -> list[ClaimResult]:
    """Every alpha/beta verdict of a run: commanded channels, holds, coupling."""
    out = []
    for ch in CHANNELS.values():
        if ch.pilot in df and ch.hq in df and commanded(df, ch):
            out += channel_criteria(df, ch, lim, gating)
    return out + hold_criteria(df, lim, gating) + coupling_criteria(df, lim, gating)
