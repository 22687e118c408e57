"""The paper's claims as computable metrics, one table (reading notes sec. 9).

Thresholds come from reading the paper's figures (the brief's starting values); a
threshold changes only with evidence, written beside it. Every metric is computed
from a run's history.csv, so reports and tests judge exactly what was written.
"""

from __future__ import annotations

import collections
import dataclasses
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np
import pandas as pd

from harness.targets import Target

RATE_LIMIT_RAD_S = 1.05  # the LP bound is 1 rad/s; 5 % for the discrete prediction vs plant
NOT_EVALUATED = "NOT EVALUATED"


@dataclass(frozen=True)
class ClaimResult:
    """A claim judged on one run. value in `unit`; passed = value <op> threshold.
    verdict: "PASS", "FAIL", or "NOT EVALUATED" when the run ended before the claim's window
    (a short or interrupted run) or the claim does not apply to it (``note`` says why); then value
    is NaN and passed is False. group: "paper" (the paper's claims, this module) or "general"
    (harness.criteria). gating: whether a FAIL counts against the run (``--strict`` exits 1).
    figure: the paper's figure for a paper claim, the category for a general criterion.
    target: what was judged, as the report's figures draw it (harness.targets.Target), or None."""

    claim_id: str
    figure: str
    description: str
    value: float
    unit: str
    op: str
    threshold: float
    passed: bool
    verdict: str = ""
    group: str = "paper"
    gating: bool = True
    note: str = ""
    target: Target | None = None


@dataclass(frozen=True)
class Claim:
    claim_id: str
    figure: str
    description: str
    unit: str
    op: str  # "<=" or ">=" or "<"
    threshold: float
    measure: Callable[[pd.DataFrame], float]
    needs_until_s: float = 0.0  # the run must reach this time (s) for the claim to be judged
    table: str = "history"  # which of the run's tables the measure reads: "history" or "modes"
    target: Callable[[pd.DataFrame], Target] | None = None  # what the paper's figure draws, from the same table

    def not_evaluated(self) -> ClaimResult:
        return ClaimResult(self.claim_id, self.figure, self.description, float("nan"), self.unit, self.op,
                           self.threshold, False, NOT_EVALUATED)

    def judge(self, df: pd.DataFrame) -> ClaimResult:
        if df.empty or df.t_s.values[-1] < self.needs_until_s - 0.011:
            return self.not_evaluated()
        try:
            value = float(self.measure(df))
        except (ValueError, IndexError, KeyError):
            value = float("nan")
        ok = {"<=": value <= self.threshold, ">=": value >= self.threshold, "<": value < self.threshold}[self.op]
        passed = bool(ok and math.isfinite(value))
        return ClaimResult(self.claim_id, self.figure, self.description, value, self.unit, self.op,
                           self.threshold, passed, "PASS" if passed else "FAIL",
                           target=self.target(df) if self.target else None)


def _window(df, t0=None, t1=None):
    m = np.ones(len(df), dtype=bool)
    if t0 is not None:
        m &= df.t_s.values >= t0 - 1e-9
    if t1 is not None:
        m &= df.t_s.values < t1 - 1e-9
    idx = np.flatnonzero(m)
    if len(idx) == 0:
        raise ValueError("empty window")
    if idx[-1] - idx[0] + 1 == len(idx):  # one run of rows (t_s increases): the same rows as df[m], no copy
        return df.iloc[idx[0]:idx[-1] + 1]
    return df[m]


def _rms(x) -> float:
    x = np.asarray(x, dtype=float)
    return float(np.sqrt(np.mean(x * x)))


def _max_abs(x) -> float:
    return float(np.max(np.abs(np.asarray(x, dtype=float))))


def _first_time(df, mask) -> float:
    idx = np.flatnonzero(mask)
    if len(idx) == 0:
        return float("inf")
    return float(df.t_s.values[idx[0]])


def _p_error_rms(df, t0: float, t1: float) -> float:
    """RMS(P - P_ref) over [t0, t1) s (rad/s)."""
    w = _window(df, t0, t1)
    return _rms(w.p_stab_rad_s.values - w.p_ref_rad_s.values)


def _peak_rate(df) -> float:
    return _max_abs(np.column_stack([df[c].values for c in ("de_rate_rad_s", "da_rate_rad_s", "dr_rate_rad_s")]))


def _target(signal, label, value, tol=None, about="", t0_s=None, t1_s=None, deadline_s=None, initial=False):
    """A claim's Target (harness.targets) as a function of the judged table; initial: the band about the
    signal's first value (Q back to trim, P - P0)."""
    return lambda d: Target(signal, label, float(d[signal].values[0]) + value if initial else value, tol, about,
                            t0_s, t1_s, deadline_s)


ROLL = [
    Claim("bank_passes_-60_by_2.5s", "Fig. 4", "bank angle passes -60 deg by 2.5 s", "s", "<=", 2.5,
          lambda d: _first_time(d, d.phi_deg.values <= -60.0), needs_until_s=2.5,
          target=_target("phi_deg", "paper: passes −60° by 2.5 s", -60.0, t1_s=2.5, deadline_s=2.5)),
    Claim("bank_held_after_3s", "Fig. 4", "bank within 6 deg of -72 deg after 3 s", "deg", "<=", 6.0,
          lambda d: _max_abs(_window(d, 3.0).phi_deg + 72.0), needs_until_s=4.0,
          target=_target("phi_deg", "paper: within 6° of −72° after 3 s", -72.0, 6.0, t0_s=3.0)),
    Claim("roll_arrested_after_3s", "Fig. 4", "|P| after 3 s (roll arrested, P ~ Pc ~ 0)", "rad/s", "<=", 0.05,
          lambda d: _max_abs(_window(d, 3.0).p_stab_rad_s), needs_until_s=4.0,
          target=_target("p_stab_rad_s", "paper: roll arrested, |P| ≤ 0.05 rad/s after 3 s", 0.0, 0.05, t0_s=3.0)),
    Claim("p_tracking_rms_0_3s", "Fig. 2", "RMS(P - P_ref) over 0-3 s", "rad/s", "<=", 0.15,
          lambda d: _p_error_rms(d, 0.0, 3.0), needs_until_s=3.0),
    Claim("p_tracking_rms_before_failure", "Fig. 2", "RMS(P - P_ref) over 0-1 s (before the failure)", "rad/s",
          "<=", 0.15, lambda d: _p_error_rms(d, 0.0, 1.0), needs_until_s=1.0),
    Claim("p_tracking_rms_after_failure", "Fig. 2", "RMS(P - P_ref) over 1-3 s (after the failure)", "rad/s",
          "<=", 0.15, lambda d: _p_error_rms(d, 1.0, 3.0), needs_until_s=3.0),
    Claim("alpha_not_unloaded", "Fig. 3", "max |alpha_stab| (the aircraft is not unloaded)", "deg", "<=", 1.5,
          lambda d: _max_abs(d.alpha_stab_deg), target=_target("alpha_stab_deg", "paper: |α_stab| ≤ 1.5°", 0.0, 1.5)),
    Claim("beta_tracking", "Fig. 3", "max |beta - beta_ref| (beta0 -> -beta0)", "deg", "<=", 1.5,
          lambda d: _max_abs(d.beta_deg - d.beta_ref_deg),
          target=_target("beta_deg", "paper: |β − β_ref| ≤ 1.5° (β0 → −β0)", 0.0, 1.5, about="beta_ref_deg")),
    Claim("q_returns_to_trim", "Fig. 5", "max |Q - Q0| after 3.5 s", "rad/s", "<=", 0.02,
          lambda d: _max_abs(_window(d, 3.5).q_rad_s - d.q_rad_s.values[0]), needs_until_s=4.5,
          target=_target("q_rad_s", "paper: Q back to trim (±0.02 rad/s) after 3.5 s", 0.0, 0.02, t0_s=3.5,
                         initial=True)),
    Claim("r_reverses", "Fig. 5", "R_final / R0 (negative: yaw rate polarity reversed)", "-", "<", 0.0,
          lambda d: float(d.r_stab_rad_s.values[-1] / d.r_stab_rad_s.values[0]), needs_until_s=4.0,
          target=_target("r_stab_rad_s", "paper: R reverses polarity (0)", 0.0)),
    Claim("surface_rates_limited", "Fig. 6", "peak surface rate, any surface", "rad/s", "<=", RATE_LIMIT_RAD_S,
          _peak_rate),
]

ALPHA_PULSE = [
    Claim("alpha_tracks_hq_model", "Fig. 7", "RMS(alpha - alpha_HQ)", "deg", "<=", 0.5,
          lambda d: _rms(d.alpha_stab_deg - d.alpha_hq_deg)),
    Claim("beta_stays_zero", "Fig. 7", "max |beta - beta0| (off-axis)", "deg", "<=", 0.5,
          lambda d: _max_abs(d.beta_deg - d.beta_deg.values[0]),
          target=_target("beta_deg", "paper: β stays ≈ β0 (±0.5°)", 0.0, 0.5, initial=True)),
    Claim("no_roll_coupling", "Fig. 8", "max |P - P0|", "rad/s", "<=", 0.05,
          lambda d: _max_abs(d.p_stab_rad_s - d.p_stab_rad_s.values[0]),
          target=_target("p_stab_rad_s", "paper: |P − P0| ≤ 0.05 rad/s", 0.0, 0.05, initial=True)),
    Claim("no_yaw_coupling", "Fig. 8", "max |R - R0|", "rad/s", "<=", 0.05,
          lambda d: _max_abs(d.r_stab_rad_s - d.r_stab_rad_s.values[0]),
          target=_target("r_stab_rad_s", "paper: |R − R0| ≤ 0.05 rad/s", 0.0, 0.05, initial=True)),
    Claim("surface_rates_limited", "Fig. 9", "peak surface rate, any surface", "rad/s", "<=", RATE_LIMIT_RAD_S,
          _peak_rate),
]

BETA_PULSE = [
    Claim("beta_tracks_hq_model", "Fig. 10", "RMS(beta - beta_HQ)", "deg", "<=", 0.75,
          lambda d: _rms(d.beta_deg - d.beta_hq_deg)),
    Claim("alpha_stays_zero", "Fig. 10", "max |alpha_stab| (off-axis)", "deg", "<=", 0.5,
          lambda d: _max_abs(d.alpha_stab_deg), target=_target("alpha_stab_deg", "paper: |α_stab| ≤ 0.5°", 0.0, 0.5)),
    Claim("roll_coupling_small", "Fig. 11", "max |P - P0|", "rad/s", "<=", 0.15,
          lambda d: _max_abs(d.p_stab_rad_s - d.p_stab_rad_s.values[0]),
          target=_target("p_stab_rad_s", "paper: |P − P0| ≤ 0.15 rad/s", 0.0, 0.15, initial=True)),
    Claim("surface_rates_limited", "Fig. 12", "peak surface rate, any surface", "rad/s", "<=", RATE_LIMIT_RAD_S,
          _peak_rate),
]

# Not the paper's claims but what its reviewer needs under them: the frozen-time closed loop
# (controller.analysis; the law around the reduced model of the aircraft as damaged) along the
# run. The paper says R "could be better damped", so it gives no number; the damping threshold
# is ours, between MIL-F-8785C's Dutch-roll minima for Level 2 (0.02) and Level 1 Category A (0.19).
MIN_DAMPING = 0.1
# An integrator's pole (controller.analysis: participation on the integrator states >= 0.5) with real
# part within this of 0 is a pure integrator, tolerated by the stability verdicts: e-folding time
# >= 1e4 s, > 160x the longest run (60 s), <= 0.6 % growth over it. Ours.
INTEGRATOR_TOL_1_S = 1e-4


def closed_loop_max_real(modes: pd.DataFrame, integrator_tol_1_s: float = INTEGRATOR_TOL_1_S) -> float:
    """Largest closed-loop pole real part (1/s) over the run, an integrator's pole within
    integrator_tol_1_s of 0 apart (a pure integrator, tolerated: controller.analysis). Older
    modes.csv without the integrators' columns: a largest real part within the tolerance counts
    as that integrator (reported as the tolerance's negative, i.e. stable)."""
    if "max_real_non_integrator_s_1_s" in modes:
        other = float(modes.max_real_non_integrator_s_1_s.max())
        integ = float(modes.max_real_integrator_s_1_s.max())
        return max(other, integ) if integ > integrator_tol_1_s else other
    value = float(modes.max_real_s_1_s.max())
    return -integrator_tol_1_s if 0.0 <= value <= integrator_tol_1_s else value


CLOSED_LOOP = [
    Claim("closed_loop_stable", "analysis",
          "frozen-time closed loop: largest pole real part (pure integrators at s = 0 apart)", "1/s", "<", 0.0,
          closed_loop_max_real, table="modes"),
    Claim("closed_loop_damped", "analysis", "frozen-time closed loop: least damping ratio (>= 0.1: ours, the paper "
          "gives none; between MIL-F-8785C's Level 2 0.02 and Level 1 0.19)", "-", ">=", MIN_DAMPING,
          lambda m: float(np.nanmin(m.min_damping.values)), table="modes"),
]

CLAIMS = {"roll": ROLL + CLOSED_LOOP, "alpha_pulse": ALPHA_PULSE + CLOSED_LOOP, "beta_pulse": BETA_PULSE + CLOSED_LOOP,
          "closed_loop": CLOSED_LOOP}  # maneuvers off the paper's condition: the paper's numbers do not apply

LIMITER_MATTERS = Claim("limiter_matters", "Fig. 6", "peak surface rate of the same roll without the limiter",
                        "rad/s", ">=", 1.0, _peak_rate)


def read_history(run_dir: str | Path) -> pd.DataFrame:
    return pd.read_csv(Path(run_dir) / "history.csv")


def read_modes(run_dir: str | Path) -> pd.DataFrame:
    """modes.csv of a run (an empty table, so its claims are not evaluated, if there is none)."""
    path = Path(run_dir) / "modes.csv"
    return pd.read_csv(path) if path.exists() else pd.DataFrame({"t_s": []})


PAPER_BANK_DEG = 72.0  # the paper's roll: +72 -> -72 deg
# lateral columns that change sign in the mirror image of a roll (left wing down <-> right wing down)
MIRRORED_COLUMNS = ("phi_deg", "p_stab_rad_s", "r_stab_rad_s", "beta_deg", "p_pilot_rad_s", "p_prefilt_rad_s",
                    "p_ref_rad_s", "beta_pilot_deg", "beta_hq_deg", "beta_ref_deg", "da_deg", "dr_deg",
                    "da_rate_rad_s", "dr_rate_rad_s")


def roll_geometry(df: pd.DataFrame) -> tuple[float | None, str]:
    """(mirror, why) for the paper's roll claims on this run: +1 for the paper's roll (+72 deg
    toward -72), -1 for its mirror image (-72 toward +72: the claims are judged on the mirrored
    history), None when the run is neither (the claims do not apply; ``why`` says why)."""
    if df.empty:
        return 1.0, ""
    phi0 = float(df.phi_deg.values[0])
    net = float(np.sum(df.p_pilot_rad_s.values))
    if abs(abs(phi0) - PAPER_BANK_DEG) > 1.0 or net == 0.0 or math.copysign(1.0, net) == math.copysign(1.0, phi0):
        return None, (f"the paper's roll claims are written for its roll from +/-72 deg to the opposite bank; "
                      f"this run starts at {phi0:+.1f} deg with a net roll command {'toward' if net * phi0 < 0 else 'away from'} "
                      f"the opposite bank: judged by the general roll criteria instead")
    return math.copysign(1.0, phi0), "" if phi0 > 0 else "mirror image of the paper's roll (-72 -> +72 deg)"


def _mirrored(df: pd.DataFrame) -> pd.DataFrame:
    out = df.copy()
    for col in MIRRORED_COLUMNS:
        if col in out:
            out[col] = -out[col]
    return out


def _mirrored_target(t: Target | None) -> Target | None:
    """A target judged on the mirrored history, back in the run's own frame (lateral signals negated)."""
    if t is None or t.signal not in MIRRORED_COLUMNS:
        return t
    return dataclasses.replace(t, value=-t.value, label=t.label.replace("−60", "+60").replace("−72", "+72"))


def evaluate_run(run_dir: str | Path, claim_set: str | None, gating: bool = True) -> list[ClaimResult]:
    """evaluate_tables() on a run folder's history.csv and modes.csv."""
    if not claim_set:
        return []
    return evaluate_tables(read_history(run_dir), read_modes(run_dir), claim_set, gating)


def evaluate_tables(history: pd.DataFrame, modes: pd.DataFrame, claim_set: str | None,
                    gating: bool = True) -> list[ClaimResult]:
    """Judge every claim of ``claim_set`` on the run's tables (an empty list for custom runs).
    The roll claims are direction-aware: judged on the mirrored history for a roll from -72 deg to
    +72 deg, NOT EVALUATED (with the reason in ``note``) for any other roll. gating: whether their
    FAILs count against the run (only in the paper's own scenarios)."""
    if not claim_set:
        return []
    tables = {"history": history, "modes": modes}
    note = ""
    if claim_set == "roll":
        mirror, note = roll_geometry(tables["history"])
        if mirror is None:
            return [dataclasses.replace(c.not_evaluated(), gating=gating, note=note) for c in CLAIMS[claim_set]]
        if mirror < 0:
            tables["history"] = _mirrored(tables["history"])
    out = []
    for c in CLAIMS[claim_set]:
        r = dataclasses.replace(c.judge(tables[c.table]), gating=gating, note=note)
        if note and c.table == "history":
            r = dataclasses.replace(r, description=r.description.replace("-60 deg", "+60 deg").replace(
                "-72 deg", "+72 deg") + " [mirrored]", target=_mirrored_target(r.target))
        out.append(r)
    return out


def summary(run_dir: str | Path) -> dict:
    """summary_tables() of a run folder."""
    run_dir = Path(run_dir)
    timing_path = run_dir / "timing.csv"
    return summary_tables(read_history(run_dir), pd.read_csv(timing_path) if timing_path.exists() else None)


def summary_tables(df: pd.DataFrame, tm: pd.DataFrame | None) -> dict:
    """Peak rates, LP activity and controller timing (``controller_ms``) of one run."""
    out = {"samples": int(len(df))}
    if not df.empty:
        out.update({
            "t_end_s": float(df.t_s.values[-1]),
            "peak_rate_rad_s": {s: _max_abs(df[f"{s}_rate_rad_s"]) for s in ("de", "da", "dr")},
            "lp_steps": _counts(df.lp_status),
        })
    if tm is not None and not tm.empty:
        out["controller_ms"] = {col: timing_summary(tm[col].values)
                                for col in ("linearize_ms", "lq_ms", "limiter_ms", "controller_ms")}
    return out


def _counts(column: pd.Series) -> dict[str, int]:
    """{value: count} of a text column, NA left out, most frequent first: Series.value_counts() as a
    dict (0.2 against 0.4 ms for 500 rows; its order among equal counts may differ, and metrics.json
    sorts its keys)."""
    return dict(collections.Counter(column.dropna().tolist()).most_common())


def timing_summary(ms) -> dict:
    """{"median", "p95", "max"} of one timing column (ms), NaN skipped (a stage the law does not time),
    NaN when nothing is left: pandas' Series.median, quantile(0.95) (linear) and max. From one sort,
    with numpy's own arithmetic (np.median: the middle value or the mean of the two, (a + b) / 2;
    np.quantile "linear": index (n - 1) q, then a + (b - a) g, or b - (b - a)(1 - g) when g >= 0.5),
    ~0.1 ms a column less than calling them (tests/test_record.py: equal to pandas, NaN columns too)."""
    x = np.asarray(ms, dtype=float)
    x = np.sort(x[~np.isnan(x)]).tolist()
    n = len(x)
    if n == 0:
        return {"median": math.nan, "p95": math.nan, "max": math.nan}
    median = x[n // 2] if n % 2 else (x[n // 2 - 1] + x[n // 2]) / 2
    at = (n - 1) * 0.95
    if at >= n - 1:
        p95 = x[-1]
    else:
        lo = math.floor(at)
        a, b, g = x[lo], x[lo + 1], at - lo
        p95 = b - (b - a) * (1 - g) if g >= 0.5 else a + (b - a) * g
    return {"median": median, "p95": p95, "max": x[-1]}
