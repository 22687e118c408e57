"""Clearance criteria on one run (group "general", called from harness.criteria.judge): frozen-time
stability margins from modes.csv, and handling-qualities Levels (MIL-F-8785C, Class IV, Category A;
controller.handling) from modes.csv and history.csv.

  disk_gain_margin           least disk gain margin over the run and over the three loops broken one
                             at a time at the actuator commands (dB; controller.margins)
  disk_phase_margin          least disk phase margin, same loops (deg)
  disk_gain_margin_multiloop least disk gain margin with all three loops perturbed at once (dB; its
                             phase margin in the note)

Thresholds: 6 dB and 45 deg (MIL-F-9490D 3.1.3.6, gain and phase margins at the actuator inputs, one
loop broken at a time), overridable in [criteria] (disk_gain_margin_db, disk_phase_margin_deg). The
disk couples them: a balanced disk margin alpha gives 20 log10((2 + alpha)/(2 - alpha)) dB and
2 atan(alpha/2), so 6 dB of disk gain margin is 36.9 deg of disk phase margin and 45 deg needs
7.66 dB; a disk margin is a lower bound on the classical margins MIL-F-9490D states.

Handling qualities (findings unless ``gate_handling_qualities = true``; value = the Level, 1-3, 4 =
worse than Level 3, against the Level required: hq_level_required = 1, and 2 after a failure,
MIL-F-8785C 3.1.10 Table III: Level 2 in failure states):
  hq_dutch_roll_level / hq_dutch_roll_level_after_failure
                             worst Table VI Level of the Dutch roll identified among the frozen-time
                             poles (zeta_d, omega_nd, zeta_d omega_nd; modes.csv dutch_roll_*)
  hq_roll_mode_level         roll-mode time constant tau_R from the closed-loop response: the time P
                             takes to reach 63.2 % of the pilot's first roll-rate command (from its
                             onset, while it is held; the prefilter is part of what the pilot flies)
  hq_roll_performance_level  time from the roll command's onset to a bank change of hq_bank_change_deg
                             (90 deg: Class IV, Category A, speed range M; 1.3 / 1.7 / 2.6 s)
  hq_spiral_level            NOT EVALUATED: the frozen-time state has no bank angle, and the law holds
                             the bank through its roll-rate integrator (residual P: roll_residual_p)
The roll criteria appear on runs with a roll command only.

Margins not gating by default (``gate_disk_margins = true`` makes them gate): the paper's law has less than
this at its own design point, intact (elevator 41.8 deg, rudder 36.3 deg / 5.9 dB at t = 0 of the
paper's roll) and ~2 dB / 13 deg in the rudder loop after the 50 % rudder loss; the paper states no
margin requirement, so these are findings about the law, shown beside its claims.
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd

from controller.handling import DUTCH_ROLL_MINIMUMS, dutch_roll_level, roll_mode_level
from controller.margins import SURFACES

SURFACE_NAMES = {"de": "elevator", "da": "aileron", "dr": "rudder"}
IDS = ("disk_gain_margin", "disk_phase_margin", "disk_gain_margin_multiloop", "hq_dutch_roll_level",
       "hq_dutch_roll_level_after_failure", "hq_roll_mode_level", "hq_roll_performance_level", "hq_spiral_level")
TAU_R_FRACTION = 1.0 - 1.0 / math.e  # 63.2 %: one time constant of a first-order response


def _where(modes: pd.DataFrame, i: int, failure_t_s: float | None) -> str:
    t = float(modes.t_s.values[i])
    when = f"t = {t:.1f} s"
    if failure_t_s is not None:
        when += " (after the failure)" if t >= failure_t_s - 1e-9 else " (before the failure)"
    return when


def _split(modes: pd.DataFrame, col: str, failure_t_s: float | None) -> str:
    """The least value before and after a failure's onset, when the run has one."""
    if failure_t_s is None:
        return ""
    before = modes.t_s.values < failure_t_s - 1e-9
    parts = []
    for name, m in (("before the failure", before), ("after", ~before)):
        if m.any():
            parts.append(f"{name} {np.min(modes[col].values[m]):.2f}")
    return "; least " + ", ".join(parts)


def judge(modes: pd.DataFrame, failure_t_s: float | None, lim, gating: bool, result, not_evaluated) -> list:
    """The margin criteria on a modes.csv table. ``lim``: harness.criteria.Limits; ``result`` and
    ``not_evaluated``: its verdict makers (so the verdicts are built one way in one place)."""
    gate = gating and lim.gate_disk_margins
    gm_cols = [f"disk_gm_{s}_db" for s in SURFACES]
    pm_cols = [f"disk_pm_{s}_deg" for s in SURFACES]
    descs = (("disk_gain_margin", "least disk gain margin, each surface's loop broken at its actuator command "
              "(MIL-F-9490D: 6 dB)", "dB", lim.disk_gain_margin_db),
             ("disk_phase_margin", "least disk phase margin, each surface's loop broken at its actuator command "
              "(MIL-F-9490D: 45 deg)", "deg", lim.disk_phase_margin_deg),
             ("disk_gain_margin_multiloop", "least disk gain margin, all three loops perturbed at once", "dB",
              lim.disk_gain_margin_db))
    if modes.empty or not set(gm_cols + pm_cols) <= set(modes.columns):
        return [not_evaluated(cid, "margins", desc, unit, ">=", thr,
                              "no disk margins in modes.csv (a run written before they were)", gate)
                for cid, desc, unit, thr in descs]
    out = []
    stable = modes.disk_multi_freq_rad_s.notna().values if "disk_multi_freq_rad_s" in modes else np.ones(len(modes), bool)
    unstable_note = "" if stable.all() else (f"; the frozen-time loop is unstable on {int((~stable).sum())} of "
                                             f"{len(modes)} rows (margin 0 there)")
    for cid, cols, (_, desc, unit, thr) in (("disk_gain_margin", gm_cols, descs[0]),
                                            ("disk_phase_margin", pm_cols, descs[1])):
        values = np.column_stack([modes[c].values for c in cols]).astype(float)  # = modes[cols].values, no frame
        i, j = np.unravel_index(int(np.argmin(values)), values.shape)
        surface = SURFACE_NAMES[SURFACES[j]]
        what = (f"{surface} loop: {values[i, j]:.2f} {unit}" if stable[i] else
                "the frozen-time loop itself is unstable (no margin in any loop)")
        note = (f"{what} at {_where(modes, i, failure_t_s)}"
                + _split(modes, cols[j], failure_t_s) + unstable_note)
        out.append(result(cid, "margins", desc, float(values[i, j]), unit, ">=", thr, note, gate))
    gm = modes.disk_gm_multi_db.values.astype(float)
    i = int(np.argmin(gm))
    pm = float(modes.disk_pm_multi_deg.values[i])
    w = float(modes.disk_multi_freq_rad_s.values[i])
    note = (f"{gm[i]:.2f} dB / {pm:.1f} deg{'' if stable[i] else ' (the frozen-time loop unstable)'} at "
            f"{_where(modes, i, failure_t_s)}"
            + (f", {w:.2f} rad/s" if math.isfinite(w) else "") + _split(modes, "disk_gm_multi_db", failure_t_s)
            + unstable_note)
    out.append(result("disk_gain_margin_multiloop", "margins", descs[2][1], float(gm[i]), "dB", ">=",
                      lim.disk_gain_margin_db, note, gate))
    return out


# -- handling qualities ---------------------------------------------------------------------------

def _dutch_roll(modes, failure_t_s, lim, gate, result, not_evaluated) -> list:
    table = dict(DUTCH_ROLL_MINIMUMS)
    table[1] = (lim.hq_dutch_roll_zeta_level1,) + table[1][1:]
    l1 = table[1]
    need = f"Level 1 needs zeta_d >= {l1[0]:g}, zeta*omega >= {l1[1]:g} rad/s, omega_nd >= {l1[2]:g} rad/s"
    cols = ("dutch_roll_zeta", "dutch_roll_wn_rad_s", "dutch_roll_phi_beta")
    out = []
    t = modes.t_s.values if not modes.empty else np.array([])
    after = (t >= failure_t_s - 1e-9) if failure_t_s is not None else np.zeros(len(t), dtype=bool)
    for cid, m, thr, what in (("hq_dutch_roll_level", ~after, lim.hq_level_required, "before any failure"),
                              ("hq_dutch_roll_level_after_failure", after, lim.hq_level_required_after_failure,
                               "after the failure's onset")):
        if cid.endswith("after_failure") and failure_t_s is None:
            continue
        desc = f"Dutch-roll Level (MIL-F-8785C Table VI, Class IV, Cat. A), {what}"
        if modes.empty or not set(cols) <= set(modes.columns):
            out.append(not_evaluated(cid, "handling qualities", desc, "level", "<=", thr,
                                     "no Dutch-roll columns in modes.csv (a run written before they were)", gate))
            continue
        z, w, pb = (modes[c].values[m].astype(float) for c in cols)
        levels = np.array([dutch_roll_level(a, b, c, table) for a, b, c in zip(z, w, pb)], dtype=int)
        found = levels > 0
        if not found.any():
            out.append(not_evaluated(cid, "handling qualities", desc, "level", "<=", thr,
                                     "no oscillatory pole with its participation on beta and R (no Dutch roll "
                                     "identified)", gate))
            continue
        worst = np.flatnonzero(found)[np.argmax(levels[found])]
        # of the rows at the worst Level, the least damped
        same = np.flatnonzero(levels == levels[worst])
        k = int(same[np.argmin(z[same])])
        note = (f"Level {levels[k]} at t = {t[m][k]:.1f} s: zeta_d {z[k]:.3f}, omega_nd {w[k]:.2f} rad/s, "
                f"zeta*omega {z[k] * w[k]:.2f} rad/s, |phi/beta| {pb[k]:.2f} ({need}); identified on "
                f"{int(found.sum())} of {int(m.sum())} rows")
        out.append(result(cid, "handling qualities", desc, float(levels[k]), "level", "<=", thr, note, gate))
    return out


def roll_response(history: pd.DataFrame) -> dict | None:
    """The first roll command's onset t0 (s), its rate (rad/s), tau_R (s: P from its value at t0 to
    63.2 % of the way to the command, while the command is held; NaN if not reached) and the held
    interval (s). None without a roll command."""
    if history.empty or "p_pilot_rad_s" not in history:
        return None
    pilot = history.p_pilot_rad_s.values
    on = np.flatnonzero(np.abs(pilot) > 1e-12)
    if len(on) == 0:
        return None
    i0 = int(on[0])
    cmd = float(pilot[i0])
    held = np.flatnonzero(np.abs(pilot[i0:] - cmd) > 1e-12)
    i1 = i0 + (int(held[0]) if len(held) else len(pilot) - i0)
    t = history.t_s.values
    p = history.p_stab_rad_s.values
    frac = (p[i0:i1] - p[i0]) / (cmd - p[i0])
    reached = np.flatnonzero(frac >= TAU_R_FRACTION)
    tau = float(t[i0 + reached[0]] - t[i0]) if len(reached) else float("nan")
    return {"t0_s": float(t[i0]), "cmd_rad_s": cmd, "tau_s": tau, "held_s": float(t[i1 - 1] - t[i0] + 0.01)}


def _roll(history, lim, gate, result, not_evaluated) -> list:
    resp = roll_response(history)
    if resp is None:
        return []
    out = []
    desc = "roll-mode time constant Level (MIL-F-8785C Table VII, Class IV, Cat. A: 1.0 / 1.4 / 10 s)"
    if math.isnan(resp["tau_s"]):
        out.append(not_evaluated("hq_roll_mode_level", "handling qualities", desc, "level", "<=",
                                 lim.hq_level_required,
                                 f"P did not reach 63 % of the {resp['cmd_rad_s']:+.2f} rad/s command in the "
                                 f"{resp['held_s']:.2f} s it was held", gate))
    else:
        level = roll_mode_level(resp["tau_s"])
        out.append(result("hq_roll_mode_level", "handling qualities", desc, float(level), "level", "<=",
                          lim.hq_level_required,
                          f"Level {level}: tau_R {resp['tau_s']:.2f} s (P to 63 % of the {resp['cmd_rad_s']:+.2f} rad/s "
                          f"command from t = {resp['t0_s']:.2f} s; the law's roll prefilter included)", gate))
    bounds = (lim.hq_time_to_bank_level1_s, lim.hq_time_to_bank_level2_s, lim.hq_time_to_bank_level3_s)
    change = lim.hq_bank_change_deg
    desc = (f"roll performance Level: time to bank {change:g} deg (MIL-F-8785C 3.3.4.1, Class IV, Cat. A: "
            f"{bounds[0]:g} / {bounds[1]:g} / {bounds[2]:g} s)")
    t = history.t_s.values
    phi = history.phi_deg.values
    i0 = int(np.searchsorted(t, resp["t0_s"] - 1e-9))
    moved = np.flatnonzero(np.abs(phi[i0:] - phi[i0]) >= change)
    if len(moved) == 0:
        out.append(not_evaluated("hq_roll_performance_level", "handling qualities", desc, "level", "<=",
                                 lim.hq_level_required,
                                 f"the bank changed by at most {np.max(np.abs(phi[i0:] - phi[i0])):.1f} deg, less than "
                                 f"{change:g}", gate))
    else:
        t_bank = float(t[i0 + moved[0]] - t[i0])
        level = next((k for k, b in enumerate(bounds, start=1) if t_bank <= b), 4)
        out.append(result("hq_roll_performance_level", "handling qualities", desc, float(level), "level", "<=",
                          lim.hq_level_required,
                          f"Level {level}: {change:g} deg of bank change in {t_bank:.2f} s from the command's onset "
                          f"(a loaded roll from a {phi[i0]:+.0f}-deg turn; the requirement is stated from 1 g)", gate))
    out.append(not_evaluated("hq_spiral_level", "handling qualities",
                             "spiral stability Level (MIL-F-8785C Table VIII: time to double 12 / 8 / 4 s)", "level",
                             "<=", lim.hq_level_required,
                             "not measurable here: the frozen-time state has no bank angle and the law holds the bank "
                             "through its roll-rate integrator (see roll_residual_p)", gate))
    return out


def judge_handling(history: pd.DataFrame, modes: pd.DataFrame, failure_t_s: float | None, lim, gating: bool,
                   result, not_evaluated) -> list:
    """The handling-qualities criteria (module docstring); arguments as judge()."""
    gate = gating and lim.gate_handling_qualities
    return (_dutch_roll(modes, failure_t_s, lim, gate, result, not_evaluated)
            + _roll(history, lim, gate, result, not_evaluated))
