"""Departure (gross state bounds), surfaces (position and rate limits) and the real-time margin."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd

from harness.criteria.choice import DT_S, Limits
from harness.criteria.verdict import _not_evaluated, _result
from harness.metrics import ClaimResult
from harness.targets import Target


def _departure(df: pd.DataFrame, lim: Limits, gating: bool) -> list[ClaimResult]:
    out = []
    a = df.alpha_body_deg.values
    hi, lo = float(np.max(a)), float(np.min(a))
    # one margin for a two-sided bound: how far inside the nearer bound the worst sample stays
    out.append(_result("alpha_in_bounds", "departure",
                       f"alpha_body within [{lim.alpha_body_min_deg:g}, {lim.alpha_body_max_deg:g}] deg: least margin",
                       min(lim.alpha_body_max_deg - hi, lo - lim.alpha_body_min_deg), "deg", ">=", 0.0,
                       f"alpha_body from {lo:.2f} to {hi:.2f} deg", gating))
    b = np.abs(df.beta_deg.values)
    k = int(np.argmax(b))
    out.append(_result("beta_in_bounds", "departure", "max |beta|", float(b[k]), "deg", "<=", lim.beta_max_deg,
                       f"beta {float(df.beta_deg.values[k]):+.3g} deg at {float(df.t_s.values[k]):.2f} s", gating))
    nz = df.nz_g.values
    out.append(_result("nz_in_bounds", "departure", f"nz within [{lim.nz_min_g:g}, {lim.nz_max_g:g}] g: least margin",
                       min(lim.nz_max_g - float(np.max(nz)), float(np.min(nz)) - lim.nz_min_g), "g", ">=", 0.0,
                       f"nz from {np.min(nz):.2f} to {np.max(nz):.2f} g", gating))
    for cid, col, thr, name in (("p_in_bounds", "p_stab_rad_s", lim.p_max_rad_s, "P"),
                                ("q_in_bounds", "q_rad_s", lim.q_max_rad_s, "Q"),
                                ("r_in_bounds", "r_stab_rad_s", lim.r_max_rad_s, "R")):
        v = df[col].values
        k = int(np.argmax(np.abs(v)))
        out.append(_result(cid, "departure", f"max |{name}|", float(abs(v[k])), "rad/s", "<=", thr,
                           f"{name} {float(v[k]):+.3g} rad/s at {float(df.t_s.values[k]):.2f} s", gating))
    return out


SURFACES = (("elevator", "de_deg", "elevator_limit_deg"), ("aileron", "da_deg", "aileron_limit_deg"),
            ("rudder", "dr_deg", "rudder_limit_deg"))
AT_LIMIT_DEG = 1e-6  # a deflection within this of its position limit is at it (history.csv keeps 9 digits)


def spans(t_s: np.ndarray, mask: np.ndarray) -> list[tuple[float, float]]:
    """(start, end) run times (s) of the stretches where mask holds; end = last sample + one step."""
    out, start = [], None
    for k, m in enumerate(mask):
        if m and start is None:
            start = k
        if not m and start is not None:
            out.append((float(t_s[start]), float(t_s[k - 1]) + DT_S))
            start = None
    if start is not None:
        out.append((float(t_s[start]), float(t_s[-1]) + DT_S))
    return out


def saturation_words(df: pd.DataFrame, lim: Limits) -> list[str]:
    """Per surface at a position limit: "aileron at its position limit for 1.08 s (3.92-5.00 s)"."""
    words = []
    t = df.t_s.values
    for name, col, key in SURFACES:
        if col not in df:
            continue
        at = np.abs(df[col].values) >= getattr(lim, key) - AT_LIMIT_DEG
        if not at.any():
            continue
        where = spans(t, at)
        shown = ", ".join(f"{a:.2f}-{b:.2f} s" for a, b in where[:3]) + (f", ... ({len(where) - 3} more)"
                                                                          if len(where) > 3 else "")
        words.append(f"{name} at its position limit (+/-{getattr(lim, key):g} deg) for "
                     f"{np.count_nonzero(at) * DT_S:.2f} s ({shown})")
    return words


def _surfaces(df: pd.DataFrame, lim: Limits, gating: bool) -> list[ClaimResult]:
    # surfaces_saturated counts position-limit clips cumulatively (per plant step): a step with a
    # clip is a step where it grew
    sat = np.diff(df.surfaces_saturated.values, prepend=0)
    value = float(np.count_nonzero(sat > 0)) * DT_S
    words = saturation_words(df, lim)
    note = "; ".join(words) if words else ("no surface at a position limit" if value == 0 else
                                           "clipped within steps; no deflection recorded at a limit")
    out = [_result("surfaces_saturation_time", "surfaces", "time any surface is at a position limit", value, "s",
                   "<=", lim.saturation_max_s, note, gating)]
    for (name, _, _), col, thr in zip(SURFACES, ("de_rate_rad_s", "da_rate_rad_s", "dr_rate_rad_s"),
                                      (lim.elevator_rate_max_rad_s, lim.aileron_rate_max_rad_s,
                                       lim.rudder_rate_max_rad_s)):
        v = df[col].values
        k = int(np.argmax(np.abs(v)))
        out.append(_result(f"{name}_rate_peak", "surfaces", f"peak {name} rate (actuator limit "
                           f"{math.degrees(thr):.0f} deg/s)", float(abs(v[k])), "rad/s", "<=", thr,
                           f"{name} rate {float(v[k]):+.3g} rad/s ({math.degrees(float(v[k])):+.0f} deg/s) at "
                           f"{float(df.t_s.values[k]):.2f} s", gating,
                           target=Target(col, f"{name} actuator rate limit ±{math.degrees(thr):.0f}°/s "
                                         f"({thr:.3g} rad/s)", 0.0, thr)))
    return out


def _real_time(timing: pd.DataFrame | None, lim: Limits, gating: bool) -> ClaimResult:
    frame_ms = DT_S * 1000.0
    thr = lim.real_time_p99_fraction * frame_ms
    desc = f"p99 controller time per step (frame {frame_ms:g} ms; machine-dependent)"
    gate = gating and lim.gate_real_time
    if timing is None or timing.empty or "controller_ms" not in timing:
        return _not_evaluated("real_time_margin", "real time", desc, "ms", "<=", thr, "no timing.csv", gate)
    ms = timing.controller_ms.values
    p99 = float(np.quantile(ms, 0.99))
    return _result("real_time_margin", "real time", desc, p99, "ms", "<=", thr,
                   f"median {np.median(ms):.2f} ms, max {np.max(ms):.2f} ms; "
                   + ("gating" if gate else "not gating (machine-dependent)"), gate)
