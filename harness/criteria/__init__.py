"""General criteria: a verdict for every run, whatever its scenario (group "general").

The paper's claims (harness.metrics, group "paper") judge the paper's three scenarios against
thresholds read from its figures. These criteria judge any run against thresholds an engineer
would accept off the design point too. Each threshold below is a field of :class:`Limits` with
its basis beside it; a scenario overrides any of them in its ``[criteria]`` table (module
docstring of harness.scenario). Every criterion is computed from the run's own tables
(history.csv, modes.csv, timing.csv), so a report judges exactly what was written.

Criteria (ids as in metrics.json):
  run_completed            the run reached its end: a diverged or crashed run fails.
  closed_loop_stable       frozen-time closed loop (controller.analysis, modes.csv): largest pole
                           real part, integrators' poles excluded (1/s, < 0). An integrator's pole
                           (participation of the integrator states >= 0.5) with real part within
                           +integrator_tol_1_s of 0 is a pure integrator (e.g. the beta integrator
                           driving a dead rudder): tolerated and said so; beyond it, it fails.
  closed_loop_damped       least damping ratio of the oscillatory closed-loop poles, intact;
  closed_loop_damped_after_failure   the same after a failure's onset.
  alpha_in_bounds / beta_in_bounds / nz_in_bounds / p_in_bounds / q_in_bounds / r_in_bounds
                           departure: the state left gross bounds (the envelope of the model).
  surfaces_saturation_time time any surface sits at a position limit (s).
  elevator_rate_peak / aileron_rate_peak / rudder_rate_peak   peak rate the law demands of each actuator
                           (history's *_rate_rad_s = (command - deflection)/tau, rad/s) against its hardware
                           limit (the scenario's [plant.actuators] rate_limits_deg_s; F-16 60/80/120 deg/s).
  disk_gain_margin / disk_phase_margin / disk_gain_margin_multiloop
                           frozen-time disk margins at the actuator commands (harness.clearance, which
                           says why they are findings unless ``gate_disk_margins = true``).
  real_time_margin         p99 controller time per step (ms, timing.csv) against the frame.
                           Machine-dependent (a shared 2-core machine is not a flight computer):
                           shown, not gating unless ``gate_real_time = true``.
  truth_model_hypothesis   largest change of the dynamic pressure from the trim's (%, history altitude_ft and
                           mach): the truth model holds U and q-bar, so beyond qbar_change_max_pct (5 %) a
                           truth-vs-JSBSim comparison is not like for like (harness.criteria.hypothesis).
                           A finding unless ``gate_truth_hypothesis = true``.
  Roll criteria, per leg (runs with a roll command; harness.criteria.roll):
  roll_bank_capture, roll_overshoot, roll_residual_p, roll_beta_excursion (one leg; several legs:
                           the ids suffixed _leg1, _leg2 ...), each leg against its own target.
  alpha and beta commands, holds, coupling (harness.criteria.channels):
  alpha_tracking_rms/_peak, alpha_capture, alpha_settling, alpha_overshoot (per step: _step1 ...),
  the same for beta; bank_hold / alpha_hold / beta_hold for the channels not commanded;
  alpha_coupling_p, alpha_coupling_r, beta_coupling_p (off-axis rates, no roll commanded).
  Every criterion, its default and its basis: docs/criteria.md.

Every verdict says what happened in its ``note`` (e.g. "not captured: final phi +71.3 deg at 4.99 s
(the run's end), 18.7 deg short of +90.0 deg"), and carries the Target it judged (harness.targets),
which the report's figures draw as judged.

Gating: in a "paper" or "custom" scenario every general criterion gates (``vvroll fly --strict``
exits 1 on a FAIL) except real_time_margin and truth_model_hypothesis (and the disk margins: harness.clearance); in a "beyond the paper" scenario, or one whose
[criteria] says ``gate = false`` (the limiter ablation), nothing gates: its verdicts are findings
(a demonstration of where the law fails).
"""

from __future__ import annotations

from harness.criteria.choice import (BOOL_LIMITS, CRITERIA_IDS, DT_S, GROUPS, LIMIT_NAMES, MACHINE_DEPENDENT,
                                     OPTIONAL_LIMITS, CriteriaChoice, Limits, RollLegTarget, base_id,
                                     choice_from_dict, parse_choice)
from harness.criteria.judge import judge, judge_info, judge_run_dir
from harness.criteria.roll import RollPlan, roll_legs, roll_plan
from harness.criteria.verdict import as_dicts, gating_failures, verdict_counts

__all__ = ["BOOL_LIMITS", "CRITERIA_IDS", "DT_S", "GROUPS", "LIMIT_NAMES", "MACHINE_DEPENDENT", "OPTIONAL_LIMITS",
           "CriteriaChoice", "Limits", "RollLegTarget", "RollPlan", "as_dicts", "base_id", "choice_from_dict",
           "gating_failures", "judge", "judge_info", "judge_run_dir", "parse_choice", "roll_legs", "roll_plan", "verdict_counts"]
