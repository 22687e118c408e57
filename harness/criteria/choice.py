"""The [criteria] table: thresholds (Limits, each with its basis), groups, disabled criteria, gate."""

from __future__ import annotations

import math
import re
from dataclasses import asdict, dataclass, fields, replace

from harness import clearance
from harness.metrics import INTEGRATOR_TOL_1_S
from harness.verdict_kinds import MACHINE_DEPENDENT  # noqa: F401 (harness.criteria exports it)

GROUPS = ("paper", "general")
DT_S = 0.01
MAX_ROLL_LEGS = 100  # as many as a channel has elements (harness.scenario MAX_ELEMENTS_PER_CHANNEL)


@dataclass(frozen=True)
class Limits:
    """Default thresholds (the basis of each beside it); any field is overridable in [criteria]."""

    # Frozen-time closed loop (modes.csv).
    integrator_tol_1_s: float = INTEGRATOR_TOL_1_S  # ours, 1e-4: e-folding >= 1e4 s, > 160x the longest run
    min_damping: float = 0.19  # MIL-F-8785C Table VI, Dutch roll, Level 1, Category A (zeta_d >= 0.19)
    min_damping_after_failure: float = 0.02  # Table VI Level 2; MIL-F-8785C 3.1.10: Level 2 in failure states
    # Departure (history.csv): gross bounds; leaving them means the aircraft departed the maneuver.
    alpha_body_max_deg: float = 25.0  # F-16 flight-control AOA limiter (~25 deg), where the data get sparse
    alpha_body_min_deg: float = -5.0  # ours: negative-alpha departure
    beta_max_deg: float = 10.0  # ours: the scenario's sideslip-command envelope (harness.scenario MAX_BETA_DEG)
    nz_max_g: float = 9.0  # F-16 symmetric design limit load factor
    nz_min_g: float = -3.0  # F-16 negative limit load factor
    p_max_rad_s: float = 5.0  # the roll-rate command envelope (harness.scenario MAX_ROLL_RATE_RAD_S)
    q_max_rad_s: float = 1.0  # ours: ~57 deg/s, twice what a 3-g maneuver at M 0.7 needs
    r_max_rad_s: float = 1.0  # ours: same bound in yaw
    # Surfaces.
    saturation_max_s: float = 0.5  # ours: half a second of lost authority on any surface
    # (position and rate limits: a run takes these from its [plant.actuators] unless [criteria] sets them)
    elevator_limit_deg: float = 25.0  # F-16 actuator position limits (Stevens & Lewis), to name the surface
    aileron_limit_deg: float = 21.5
    rudder_limit_deg: float = 30.0
    # (a run takes these from its [plant.actuators] rate_limits_deg_s unless [criteria] sets them)
    elevator_rate_max_rad_s: float = math.radians(60.0)  # F-16 actuator rate limit, 60 deg/s (Stevens & Lewis)
    aileron_rate_max_rad_s: float = math.radians(80.0)  # 80 deg/s (Stevens & Lewis F-16 model)
    rudder_rate_max_rad_s: float = math.radians(120.0)  # 120 deg/s (Stevens & Lewis F-16 model)
    # Stability margins (modes.csv; harness.clearance).
    disk_gain_margin_db: float = 6.0  # MIL-F-9490D 3.1.3.6: 6 dB at the actuator inputs, one loop at a time
    disk_phase_margin_deg: float = 45.0  # MIL-F-9490D 3.1.3.6: 45 deg
    gate_disk_margins: bool = False  # findings unless the scenario says so (harness.clearance: why)
    # Handling qualities (MIL-F-8785C, Class IV, Category A; harness.clearance, controller.handling).
    gate_handling_qualities: bool = False  # findings unless the scenario says so
    hq_level_required: float = 1.0  # Level 1 in the normal state
    hq_level_required_after_failure: float = 2.0  # MIL-F-8785C 3.1.10 / Table III: Level 2 in failure states
    hq_dutch_roll_zeta_level1: float = 0.19  # Table VI, Cat. A, Class IV (0.4 for Flight Phases CO and GA)
    hq_bank_change_deg: float = 90.0  # 3.3.4.1, Class IV, Cat. A, speed range M: 90 deg in ...
    hq_time_to_bank_level1_s: float = 1.3  # ... 1.3 s (Level 1)
    hq_time_to_bank_level2_s: float = 1.7  # ... 1.7 s (Level 2)
    hq_time_to_bank_level3_s: float = 2.6  # ... 2.6 s (Level 3)
    # Real time.
    real_time_p99_fraction: float = 0.5  # ours: p99 controller time <= half the 10-ms frame (50 % spare)
    gate_real_time: bool = False  # machine-dependent: not gating unless the scenario says so
    # Roll, per leg (direction-aware).
    bank_tol_deg: float = 6.0  # the paper's Fig. 4 band (6 deg); between the usual +/-5 / +/-10 capture bands
    capture_after_command_s: float = 1.5  # the paper's Fig. 4: held 1.5 s after its pulse ends (3 s)
    max_overshoot_pct: float = 10.0  # ours: 10 % of the bank change
    residual_p_rad_s: float = 0.05  # the paper's Fig. 4/5 "roll arrested" value
    max_beta_excursion_deg: float = 2.0  # ours: the paper's Fig. 3 1.5-deg band plus margin for off-design
    # The truth model's hypothesis (harness.criteria.hypothesis): a finding unless the scenario gates it.
    qbar_change_max_pct: float = 5.0  # ours: every dimensional derivative scales with q-bar (the module says why)
    gate_truth_hypothesis: bool = False
    target_bank_deg: float | None = None  # one leg's target; default: derived from the command
    capture_time_s: float | None = None  # run time (s); default: end of roll command + capture_after_command_s
    # Holds: a channel not commanded stays where it was (max |x - x0| over the run).
    bank_hold_deg: float = 6.0  # the capture band (paper Fig. 4: 6 deg), about the initial bank
    alpha_hold_deg: float = 1.5  # the paper's Fig. 3: |alpha_stab| <= 1.5 deg in the roll ("not unloaded")
    beta_hold_deg: float = 1.5  # the paper's Fig. 3: |beta - beta_ref| <= 1.5 deg in the roll
    # alpha and beta commands: tracking of the HQ model over the run, and each step of the command.
    alpha_tracking_rms_deg: float = 0.5  # the paper's Fig. 7: RMS(alpha - alpha_HQ) <= 0.5 deg
    alpha_tracking_peak_deg: float = 1.5  # ours: the roll's alpha band (paper Fig. 3, 1.5 deg)
    beta_tracking_rms_deg: float = 0.75  # the paper's Fig. 10: RMS(beta - beta_HQ) <= 0.75 deg
    beta_tracking_peak_deg: float = 2.0  # ours: the roll's beta excursion bound (max_beta_excursion_deg)
    step_tol_pct: float = 10.0  # ours: the usual +/-10 % capture band, of the step's size
    step_tol_min_deg: float = 0.25  # ours: at least the 0.25-deg air-data bias (vv-roll-sensors)
    alpha_capture_s: float = 2.0  # ours: 4 time constants of the alpha HQ model (0.5 s): 98 % of the step
    beta_capture_s: float = 2.8  # ours: 4 time constants of the beta HQ model (0.7 s)
    alpha_settle_s: float = 3.0  # ours: 6 time constants of the alpha HQ model
    beta_settle_s: float = 4.2  # ours: 6 time constants of the beta HQ model
    step_overshoot_pct: float = 10.0  # ours: as the roll's (max_overshoot_pct), of the step's size
    # Off-axis coupling of an alpha or beta command (no roll commanded): the paper's pulse claims.
    alpha_coupling_p_rad_s: float = 0.05  # the paper's Fig. 8: |P - P0| <= 0.05 rad/s in the alpha pulse
    alpha_coupling_r_rad_s: float = 0.05  # the paper's Fig. 8: |R - R0| <= 0.05 rad/s
    beta_coupling_p_rad_s: float = 0.15  # the paper's Fig. 11: |P - P0| <= 0.15 rad/s in the beta pulse


LIMIT_NAMES = tuple(f.name for f in fields(Limits))
BOOL_LIMITS = ("gate_real_time", "gate_disk_margins", "gate_truth_hypothesis", "gate_handling_qualities")
OPTIONAL_LIMITS = ("target_bank_deg", "capture_time_s")


@dataclass(frozen=True)
class RollLegTarget:
    """One leg's explicit target in ``[criteria] roll_legs``: the bank (deg, stability-axis phi) and,
    optionally, the run time (s) it must be captured by (default: the leg's command end +
    capture_after_command_s)."""

    target_bank_deg: float
    by_s: float | None = None


@dataclass(frozen=True)
class CriteriaChoice:
    """A scenario's [criteria] table: groups judged, criteria disabled, Limits overrides, explicit
    roll-leg targets, and gate = False for a demonstration whose verdicts are findings (shown, never
    gating). implied_roll_legs: targets the commands imply (a bank_capture element's bank), made by
    the scenario loader from the commands, never written back by to_raw (they follow the commands)."""

    groups: tuple[str, ...] = GROUPS
    disable: tuple[str, ...] = ()
    values: tuple[tuple[str, float | bool], ...] = ()
    gate: bool = True
    roll_legs: tuple[RollLegTarget, ...] = ()
    implied_roll_legs: tuple[RollLegTarget | None, ...] = ()

    def limits(self) -> Limits:
        return replace(Limits(), **dict(self.values))

    def to_raw(self) -> dict:
        raw = dict(self.values)
        if self.groups != GROUPS:
            raw["groups"] = list(self.groups)
        if self.disable:
            raw["disable"] = list(self.disable)
        if not self.gate:
            raw["gate"] = False
        if self.roll_legs:
            raw["roll_legs"] = [{k: v for k, v in asdict(leg).items() if v is not None} for leg in self.roll_legs]
        return raw

    def leg_targets(self) -> tuple[RollLegTarget | None, ...]:
        """Per leg, the target the scenario gives: roll_legs, else target_bank_deg / capture_time_s
        (one leg), else what a bank_capture element implies; None: derived from the command."""
        if self.roll_legs:
            return self.roll_legs
        lim = self.limits()
        if lim.target_bank_deg is not None:
            return (RollLegTarget(lim.target_bank_deg, lim.capture_time_s),)
        return self.implied_roll_legs


CRITERIA_IDS = (
    "run_completed", "closed_loop_stable", "closed_loop_damped", "closed_loop_damped_after_failure",
    "alpha_in_bounds", "beta_in_bounds", "nz_in_bounds", "p_in_bounds", "q_in_bounds", "r_in_bounds",
    "surfaces_saturation_time", "elevator_rate_peak", "aileron_rate_peak", "rudder_rate_peak",
    *clearance.IDS, "real_time_margin", "truth_model_hypothesis",
    "roll_bank_capture", "roll_overshoot", "roll_residual_p", "roll_beta_excursion",
    "bank_hold", "alpha_hold", "beta_hold",
    "alpha_tracking_rms", "alpha_tracking_peak", "alpha_capture", "alpha_overshoot", "alpha_settling",
    "beta_tracking_rms", "beta_tracking_peak", "beta_capture", "beta_overshoot", "beta_settling",
    "alpha_coupling_p", "alpha_coupling_r", "beta_coupling_p",
)
# a roll of several legs, a command of several steps: one verdict each, its id suffixed (roll_overshoot_leg2)
_SUFFIX = re.compile(r"^(?P<base>.+?)_(leg|step)(?P<n>[1-9][0-9]*)$")


def base_id(claim_id: str) -> str:
    """The criterion an id belongs to: roll_bank_capture_leg2 -> roll_bank_capture."""
    m = _SUFFIX.match(claim_id)
    return m.group("base") if m and m.group("base") in CRITERIA_IDS else claim_id


def disabled(claim_id: str, disable: tuple[str, ...]) -> bool:
    """Whether [criteria] disable names this verdict: its own id, or its criterion (every leg)."""
    return claim_id in disable or base_id(claim_id) in disable


def _roll_legs(v) -> tuple[RollLegTarget, ...]:
    where = "criteria.roll_legs"
    if not (isinstance(v, list) and v and len(v) <= MAX_ROLL_LEGS):
        raise ValueError(f"{where}: expected a list of 1 to {MAX_ROLL_LEGS} tables like "
                         "{target_bank_deg = -72, by_s = 3.0}, one per leg of the roll command")
    legs = []
    for i, leg in enumerate(v):
        if not isinstance(leg, dict):
            raise ValueError(f"{where}[{i}]: expected a table like {{target_bank_deg = -72, by_s = 3.0}}")
        unknown = sorted(set(leg) - {"target_bank_deg", "by_s"})
        if unknown:
            raise ValueError(f"{where}[{i}].{unknown[0]}: unknown key; expected target_bank_deg, by_s")
        if "target_bank_deg" not in leg:
            raise ValueError(f"{where}[{i}].target_bank_deg: missing required key")
        target = _finite(leg["target_bank_deg"], f"{where}[{i}].target_bank_deg")
        if abs(target) > 180.0:
            raise ValueError(f"{where}[{i}].target_bank_deg: must be within [-180, 180] deg, got {target:g}")
        by = leg.get("by_s")
        if by is not None:
            by = _finite(by, f"{where}[{i}].by_s")
            if by < 0:
                raise ValueError(f"{where}[{i}].by_s: must be >= 0 (run time, s), got {by:g}")
            if legs and legs[-1].by_s is not None and by <= legs[-1].by_s:
                raise ValueError(f"{where}[{i}].by_s: {by:g} s is not after the previous leg's {legs[-1].by_s:g} s")
        legs.append(RollLegTarget(target, by))
    return tuple(legs)


def _finite(v, where: str) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise ValueError(f"{where}: expected a number, got {v!r}")
    return float(v)


def parse_choice(raw) -> CriteriaChoice:
    """Validate a [criteria] table. Raises ValueError("key: what was expected"). Whether roll_legs
    matches the roll command's legs is checked by the scenario loader (it knows the commands)."""
    if not isinstance(raw, dict):
        raise ValueError("criteria: expected a table")
    groups, disable, values, gate, legs = GROUPS, (), [], True, ()
    for key, v in raw.items():
        if key == "gate":
            if not isinstance(v, bool):
                raise ValueError(f"criteria.gate: expected true or false, got {v!r}")
            gate = v
        elif key == "groups":
            if not (isinstance(v, list) and all(g in GROUPS for g in v) and len(set(v)) == len(v)):
                raise ValueError(f"criteria.groups: expected a list drawn from {', '.join(GROUPS)}, got {v!r}")
            if not v:
                raise ValueError(f"criteria.groups: judges nothing; give a list drawn from {', '.join(GROUPS)} "
                                 "(with nothing judged, --strict would be a test that cannot fail)")
            groups = tuple(g for g in GROUPS if g in v)
        elif key == "disable":
            if not (isinstance(v, list) and all(isinstance(c, str) and base_id(c) in CRITERIA_IDS for c in v)):
                bad = next((c for c in v if not isinstance(c, str) or base_id(c) not in CRITERIA_IDS), v) \
                    if isinstance(v, list) else v
                raise ValueError(f"criteria.disable: {bad!r} is not a criterion; expected names from "
                                 f"{', '.join(CRITERIA_IDS)} (a leg or step: roll_overshoot_leg2, alpha_capture_step1)")
            disable = tuple(sorted(set(v)))
        elif key == "roll_legs":
            legs = _roll_legs(v)
        elif key in BOOL_LIMITS:
            if not isinstance(v, bool):
                raise ValueError(f"criteria.{key}: expected true or false, got {v!r}")
            values.append((key, v))
        elif key in LIMIT_NAMES:
            v = _finite(v, f"criteria.{key}")
            if key != "target_bank_deg" and v < 0:
                raise ValueError(f"criteria.{key}: must be >= 0, got {v:g}")
            if key == "target_bank_deg" and abs(v) > 180.0:
                raise ValueError(f"criteria.{key}: must be within [-180, 180] deg, got {v:g}")
            values.append((key, v))
        else:
            raise ValueError(f"criteria.{key}: unknown key; expected groups, disable, gate, roll_legs or one of "
                             f"{', '.join(LIMIT_NAMES)}")
    if legs and any(k in ("target_bank_deg", "capture_time_s") for k, _ in values):
        raise ValueError("criteria.roll_legs: give the legs' targets there, or target_bank_deg / capture_time_s "
                         "for a one-leg roll, not both")
    return CriteriaChoice(groups, disable, tuple(sorted(values)), gate, legs)


def choice_from_dict(d: dict | None) -> CriteriaChoice:
    """The CriteriaChoice of a run.json scenario dict (asdict form; absent in older runs)."""
    if not d:
        return CriteriaChoice()

    def legs(key):
        return tuple(None if leg is None else RollLegTarget(float(leg["target_bank_deg"]), leg.get("by_s"))
                     for leg in d.get(key) or ())
    return CriteriaChoice(tuple(d.get("groups", GROUPS)), tuple(d.get("disable", ())),
                          tuple((k, v) for k, v in d.get("values", ())), bool(d.get("gate", True)),
                          legs("roll_legs"), legs("implied_roll_legs"))
