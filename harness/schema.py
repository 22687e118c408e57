"""Every column a run or a campaign writes, in one place: name, unit, frame, meaning, how it is written.

The tables of a run folder (harness.writers writes them, harness.reader reads them back):
  history.csv         one row per 10-ms controller step (:data:`HISTORY`);
  modes.csv           the frozen-time closed loop every ``modes_dt_s`` (:data:`MODES`);
  timing.csv          the controller's wall time per step (:data:`TIMING`; not deterministic);
  identification.csv  the on-line estimator, ``failure_knowledge = "identified"`` runs only
                      (:data:`IDENTIFICATION`);
and the campaign table ``rows.parquet`` (:data:`CAMPAIGN_ROWS`; its Arrow types are
harness.campaign.store's). docs/data-dictionary.md is :func:`data_dictionary` (tested equal).

Conventions: angles in deg unless the name says rad; rates in rad/s; the stability frame S is the
body frame rotated about body y by the trim angle of attack, fixed at the maneuver's start
(aircraft.frames); row k of history.csv holds the state at ``t_s`` and the command computed from it.
``fmt``: how a value is written — "%.9g" (9 significant digits; a flag or count is written the same
way, so 0/1 and 3), "%.4f" (timing, ms), "text" (written as it is), "int" (a count, str(int)).
"""

from __future__ import annotations

from dataclasses import dataclass

from aircraft.derivatives import UNITS as DERIVATIVE_UNITS
from controller.handling import DUTCH_ROLL_COLUMNS
from controller.identification import DERIVATIVES as IDENTIFIED
from controller.identification import ROW_NAMES as IDENTIFIED_ROWS
from controller.margins import COLUMNS as MARGIN_COLUMNS
from harness.ident_log import COLUMNS as IDENTIFICATION_COLUMNS

STAB = "stability axes"
BODY = "body axes"
EULER_S = "Euler angles (3-2-1) of the stability frame relative to local NED"
SURFACE = "surface (JSBSim sign convention)"


@dataclass(frozen=True)
class Column:
    name: str
    unit: str
    frame: str
    meaning: str
    fmt: str = "%.9g"  # "%.9g", "%.4f", "text", "int"


@dataclass(frozen=True)
class Table:
    """The columns of one table, in file order."""

    name: str
    file: str
    about: str
    columns: tuple[Column, ...]

    @property
    def names(self) -> list[str]:
        return [c.name for c in self.columns]

    def column(self, name: str) -> Column:
        for c in self.columns:
            if c.name == name:
                return c
        raise KeyError(f"{self.file}: no column {name!r}")


def _surfaces(suffix: str, unit: str, meaning: str, fmt: str = "%.9g", frame: str = SURFACE) -> list[Column]:
    return [Column(f"{s}{suffix}", unit, frame, meaning.format(surface=name), fmt)
            for s, name in (("de", "elevator"), ("da", "aileron"), ("dr", "rudder"))]


def _channel(letter: str, unit: str, what: str) -> list[Column]:
    return [Column(f"{letter}_pilot_{unit}", unit.replace("rad_s", "rad/s"), STAB, f"pilot's {what} command"),
            Column(f"{letter}_{'prefilt' if letter == 'p' else 'hq'}_{unit}", unit.replace("rad_s", "rad/s"), STAB,
                   f"{what} command after the {'roll flying-qualities prefilter' if letter == 'p' else 'handling-qualities model (first-order prefilter)'}"),
            Column(f"{letter}_ref_{unit}", unit.replace("rad_s", "rad/s"), STAB,
                   f"{what} reference the LQ tracked: prefiltered command plus the LP limiter's relaxation eps_{'p' if letter == 'p' else letter}")]


HISTORY_TRUE = [
    Column("t_s", "s", "", "run time of the row: the state at t_s and the command computed from it"),
    Column("phi_deg", "deg", EULER_S, "bank angle"),
    Column("theta_deg", "deg", EULER_S, "pitch angle"),
    Column("p_stab_rad_s", "rad/s", STAB, "roll rate P"),
    Column("q_rad_s", "rad/s", STAB, "pitch rate Q (the same in body axes: S is B turned about y)"),
    Column("r_stab_rad_s", "rad/s", STAB, "yaw rate R"),
    Column("alpha_stab_deg", "deg", STAB, "angle of attack atan(W/U) in S: 0 at the trim"),
    Column("alpha_body_deg", "deg", BODY, "angle of attack of the body x axis"),
    Column("beta_deg", "deg", STAB, "sideslip atan(V/U) (not asin; aircraft.frames)"),
    *_surfaces("_deg", "deg", "{surface} deflection"),
    *_surfaces("_cmd_deg", "deg", "{surface} command of this step"),
    *_surfaces("_rate_rad_s", "rad/s",
               "{surface} rate demanded over the next step, (command - deflection) / tau (the actuator lag's "
               "demand; the hardware may not deliver it: *_rate_limited)"),
    *_channel("p", "rad_s", "roll-rate"),
    *_channel("alpha", "deg", "angle-of-attack"),
    *_channel("beta", "deg", "sideslip"),
    Column("eps_p", "rad/s", STAB, "LP limiter's relaxation of the roll-rate reference (p_ref - p_prefilt)"),
    Column("eps_alpha", "rad", STAB, "LP limiter's relaxation of the alpha reference, in rad although the alpha "
                                     "columns are in deg"),
    Column("eps_beta", "rad", STAB, "LP limiter's relaxation of the beta reference, in rad although the beta "
                                    "columns are in deg"),
    Column("lp_status", "-", "", "LP limiter's outcome: inactive (no relaxation needed), optimal (the horizon's "
                                 "rates met), first_step (no relaxation meets the horizon's: the first step's rates "
                                 "met, controller.limiter), first_step_unbounded (the first step's met beyond the "
                                 "relaxation bound), least_violation (not even so: their least violation), "
                                 "disabled", "text"),
    Column("lp_max_violation_rad_s", "rad/s", "", "largest predicted surface rate over the horizon minus the "
                                                  "1 rad/s limit, after relaxation (<= 0: met)"),
    Column("mach", "-", "", "Mach number"),
    Column("altitude_ft", "ft", "", "altitude above sea level (on the truth model integrated, never fed back: "
                                    "its dynamic pressure stays the trim's)"),
    Column("nz_g", "g", BODY, "normal load factor, + when the lift pulls up (1 in level flight)"),
    Column("failure_active", "flag", "", "1 once a scenario failure has been applied to the plant"),
    Column("model_failed", "flag", "", "1 when the controller designs with a damaged derivative set"),
    Column("surfaces_saturated", "count", "", "CUMULATIVE count, since the run's start, of plant sub-steps "
                                              "(400 Hz) at which a surface was clipped at a position limit; a row "
                                              "where it grew is a step with a clip"),
    *_surfaces("_rate_limited", "flag", "1 when the {surface} moved at its hardware rate limit during the "
                                        "10-ms step that ended at t_s", frame=""),
]
_NAV = "aircraft.navigation: JSBSim's own on JSBSim; on the truth model integrated from its 7 states with U constant"
HISTORY_TRAJECTORY = [
    Column("psi_deg", "deg", EULER_S, f"heading of the stability frame from true north ({_NAV})"),
    Column("gamma_deg", "deg", "local NED", f"flight-path angle of the inertial velocity, up positive ({_NAV})"),
    Column("tas_fps", "ft/s", "", "true airspeed, air-relative (truth model: U's airspeed, less a gust's "
                                  "along-track part in turbulence)"),
    Column("north_ft", "ft", "local NED", f"position north of the start ({_NAV}; JSBSim: from its latitude)"),
    Column("east_ft", "ft", "local NED", f"position east of the start ({_NAV}; JSBSim: from its longitude)"),
    Column("latitude_deg", "deg", "WGS-84", f"geodetic latitude ({_NAV})"),
    Column("longitude_deg", "deg", "WGS-84", f"geodetic longitude ({_NAV})"),
]
_MEAS = "what the controller read (aircraft.sensors, the scenario's [sensors]); equal to {true} when [sensors] is off"
_MEASURED = ("p_stab_rad_s", "q_rad_s", "r_stab_rad_s", "alpha_stab_deg", "beta_deg", "theta_deg", "phi_deg",
             "de_deg", "da_deg", "dr_deg")
_TRUE = {c.name: c for c in HISTORY_TRUE}
HISTORY_MEASURED = [Column(f"{n}_meas", _TRUE[n].unit, _TRUE[n].frame, _MEAS.format(true=n)) for n in _MEASURED]

HISTORY = Table("history", "history.csv", "one row per 10-ms controller step; deterministic (same scenario and "
                "seed, same bytes); the metrics judge the true columns, the law saw the *_meas ones; the columns of the law's "
                "diagnostics (the *_prefilt, *_hq and *_ref references, eps_*, lp_status, lp_max_violation_rad_s, "
                "model_failed) are empty (nan, an empty lp_status) when the law that flew does not produce them "
                "(controller.protocol, docs/laws.md)",
                tuple(HISTORY_TRUE + HISTORY_TRAJECTORY + HISTORY_MEASURED))

UNDOCUMENTED = "(not documented: add it to harness.schema)"  # a test fails on it

_DUTCH_ROLL = {
    "dutch_roll_zeta": ("-", "damping ratio of the Dutch-roll mode (the closed-loop pole pair lying most on beta "
                             "and R, controller.handling; nan when none is found)"),
    "dutch_roll_wn_rad_s": ("rad/s", "its undamped natural frequency"),
    "dutch_roll_zeta_wn_rad_s": ("rad/s", "zeta times omega_n (MIL-F-8785C's zeta_d omega_nd)"),
    "dutch_roll_phi_beta": ("rad/rad", "|phi/beta| of the mode, |P| / (|s| |beta|)"),
    "dutch_roll_share": ("-", "participation of beta and R in the mode (0..1)"),
}
_SURFACE_NAMES = {"de": "elevator", "da": "aileron", "dr": "rudder"}


def _margin(name: str) -> tuple[str, str]:
    """(unit, meaning) of a controller.margins column."""
    if name == "disk_multi_freq_rad_s":
        return "rad/s", "frequency where the multi-loop disk margin is least"
    kind = {"gm": ("dB", "balanced disk gain margin"), "pm": ("deg", "balanced disk phase margin")}.get(name[5:7])
    where = name[8:].rsplit("_", 1)[0]
    if kind is None or (where not in _SURFACE_NAMES and where != "multi"):
        return "-", UNDOCUMENTED
    if where == "multi":
        return kind[0], f"multi-loop {kind[1]}: all three actuator commands perturbed at once, independently"
    return kind[0], f"{kind[1]}, loop broken at the {_SURFACE_NAMES[where]} command (the other two closed)"


def _described(names, described) -> list[Column]:
    out = []
    for n in names:
        unit, meaning = described(n)
        out.append(Column(n, unit, "", meaning))
    return out


MODES = Table("modes", "modes.csv", "the frozen-time closed loop (controller.analysis) every modes_dt_s (0.1 s): "
              "the law as designed at that instant closing the loop around the reduced model of the aircraft as "
              "actually damaged; deterministic", (
                  Column("t_s", "s", "", "run time of the analysis (the controller's state at that step)"),
                  Column("spectral_radius", "-", "", "largest |z| of the discrete closed-loop poles (< 1 stable)"),
                  Column("max_real_s_1_s", "1/s", "", "largest real part of the closed-loop poles s = ln(z)/dt "
                                                      "(< 0 stable)"),
                  Column("unstable_modes", "count", "", "number of poles with |z| > 1"),
                  Column("min_damping", "-", "", "least damping ratio of the oscillatory poles (nan: none)"),
                  Column("least_damped_freq_rad_s", "rad/s", "", "natural frequency of that least-damped pole"),
                  Column("max_real_aircraft_s_1_s", "1/s", "", "largest real part over the modes whose eigenvector "
                                                               "moves P, Q, R, alpha, beta (a dead surface held, or an "
                                                               "integrator only it could act on, left out)"),
                  Column("max_real_non_integrator_s_1_s", "1/s", "", "largest real part over the modes with "
                                                                     "participation < 0.5 on the integrator states"),
                  Column("max_real_integrator_s_1_s", "1/s", "", "largest real part over the modes with "
                                                                 "participation >= 0.5 on the integrator states"),
                  *_described(DUTCH_ROLL_COLUMNS, lambda n: _DUTCH_ROLL.get(n, ("-", UNDOCUMENTED))),
                  *_described(MARGIN_COLUMNS, _margin),
              ))

_MS = "%.4f"
TIMING = Table("timing", "timing.csv", "the controller's wall time per 10-ms step (machine-dependent, not "
               "deterministic: kept apart from history.csv)", (
                   Column("t_s", "s", "", "run time of the step"),
                   Column("linearize_ms", "ms", "", "relinearization and discretization of the design model", _MS),
                   Column("lq_ms", "ms", "", "the receding-horizon LQ solve", _MS),
                   Column("limiter_ms", "ms", "", "the LP command limiter, all of it", _MS),
                   Column("lp_solve_ms", "ms", "", "of which the LP solver itself", _MS),
                   Column("identify_ms", "ms", "", "on-line identification (0 unless identified)", _MS),
                   Column("guard_ms", "ms", "", "its model guard (0 unless identified)", _MS),
                   Column("controller_ms", "ms", "", "the whole controller step", _MS),
               ))


_IDENT_SUFFIXES = {  # per identified derivative <name><suffix>: (unit: the derivative's or this, meaning, fmt)
    "": (None, "on-line estimate of {name}", "%.9g"),
    "_sd": (None, "its standard deviation", "%.9g"),
    "_used": (None, "the value the law designs with this step", "%.9g"),
    "_true": (None, "the plant's value: the reduced-model set of the damage as flown", "%.9g"),
    "_projected": ("flag", "1 when the law's value is the guard's projection to exactly 0 (an estimate on the wrong "
                           "side of zero within the guard's sign band, taken as a dead surface), not an estimate", "int"),
    "_held": ("flag", "1 when the guard, at its last accepted update, kept the previous value: the data had not "
                      "excited the derivative (IdentificationSettings.min_excited)", "int"),
    "_excited": ("-", "1 - var / prior var: how much of the prior's uncertainty the data have removed (0: "
                      "unexcited, the law's value is then the intact prior)", "%.9g"),
}
_IDENT_ROWS = {"P": "roll moment", "R": "yaw moment", "Y": "side force", "Q": "pitch moment", "Z": "normal force"}


def _identification_column(name: str) -> Column:
    """A per-derivative or per-row column of harness.ident_log.COLUMNS, described by its pattern."""
    if name.startswith("info_") and name.endswith("_bits") and name[5:-5] in IDENTIFIED_ROWS:
        row = name[5:-5]
        return Column(name, "bits", "", f"information the data carry on the {_IDENT_ROWS.get(row, row)} row's "
                                        "derivatives (controller.identification.Estimate)")
    for suffix in sorted(_IDENT_SUFFIXES, key=len, reverse=True):
        base = name[: len(name) - len(suffix)] if suffix else name
        if name.endswith(suffix) and base in IDENTIFIED:
            unit, meaning, fmt = _IDENT_SUFFIXES[suffix]
            return Column(name, unit or DERIVATIVE_UNITS.get(base, "-"), STAB if unit is None else "",
                          meaning.format(name=base), fmt)
    return Column(name, "-", "", UNDOCUMENTED)


_IDENT_GUARD = (
    Column("t_s", "s", "", "run time of the step"),
    Column("guard", "-", "", "the guard's check every 0.1 s: accepted, rejected, or empty between checks", "text"),
    Column("guard_reason", "-", "", "why the estimate was rejected (empty otherwise)", "text"),
    Column("accepted", "count", "", "running count of accepted estimates", "int"),
    Column("rejected", "count", "", "running count of rejected estimates", "int"),
    Column("projected", "count", "", "running count of derivatives fed as 0 (controller.model_guard)", "int"),
    Column("resets", "count", "", "running count of failure-detector resets", "int"),
)


_GUARD_COLUMNS = {c.name: c for c in _IDENT_GUARD}
IDENTIFICATION = Table("identification", "identification.csv", "the on-line estimator (controller.identification, "
                       "its guard controller.model_guard), failure_knowledge = \"identified\" runs only; same t_s rows "
                       "as history.csv; deterministic; columns in harness.ident_log's order",
                       tuple(_GUARD_COLUMNS.get(n) or _identification_column(n) for n in IDENTIFICATION_COLUMNS))

RUN_TABLES = (HISTORY, MODES, TIMING, IDENTIFICATION)

CAMPAIGN_ROWS = Table("campaign rows", "rows.parquet", "one row per campaign run (harness.campaign.store; Arrow "
                      "types there)", (
                          Column("row_id", "-", "", "the run's index in the campaign", "int"),
                          Column("digest", "-", "", "the run's identity (harness.campaign.cases.case_digest): "
                                                    "--resume skips rows by it", "text"),
                          Column("campaign", "-", "", "campaign name", "text"),
                          Column("kind", "-", "", "grid, dispersion or search", "text"),
                          Column("plant", "-", "", "truth or jsbsim", "text"),
                          Column("seed", "-", "", "the run's seed", "int"),
                          Column("params_json", "-", "", "this row's parameter values, JSON", "text"),
                          Column("param.<path>", "as the field", "", "one column per campaign parameter (a dotted "
                                                                     "path into the scenario)", "text"),
                          Column("status", "-", "", "completed, diverged, untrimmable, error or interrupted", "text"),
                          Column("message", "-", "", "what happened, and when", "text"),
                          Column("verdict", "-", "", "FAIL if a gating criterion failed, else PASS if one passed, "
                                                     "else NOT EVALUATED; the status in capitals for a run that did "
                                                     "not complete", "text"),
                          Column("n_pass", "count", "", "criteria passed", "int"),
                          Column("n_fail", "count", "", "criteria failed", "int"),
                          Column("n_not_evaluated", "count", "", "criteria not evaluated", "int"),
                          Column("criteria", "-", "", "list of {claim_id, group, figure, description, value, unit, "
                                                      "op, threshold, verdict, gating, note}: the paper's claims, then "
                                                      "the general criteria (machine-dependent ones left out)", "text"),
                          Column("least_damping", "-", "", "least damping ratio over modes.csv (nan: none)"),
                          Column("max_real_s_1_s", "1/s", "", "largest frozen-time pole real part over the run"),
                          Column("peak_rate_rad_s", "rad/s", "", "peak surface rate demand, any surface"),
                          Column("t_end_s", "s", "", "t_s of the last history row"),
                          Column("lp_active_steps", "count", "", "steps the LP limiter solved (status optimal, "
                                                                 "first_step, first_step_unbounded or "
                                                                 "least_violation)", "int"),
                          Column("least_disk_margin_db", "dB", "", "least frozen-time disk gain margin over the run "
                                                                   "and the three loops broken one at a time at the "
                                                                   "actuator commands (controller.margins; nan in rows "
                                                                   "written before)"),
                          Column("least_disk_phase_margin_deg", "deg", "", "the same for the disk phase margin"),
                          Column("objective_margin", "as the objective", "", "the search objective's margin (nan "
                                                                             "when there is none)"),
                          Column("wall_s", "s", "", "the run's wall time (not deterministic)"),
                          Column("cpu_s", "s", "", "the run's thread CPU time (not deterministic)"),
                          Column("worker", "-", "", "the worker that flew it", "text"),
                          Column("history", "-", "", "path of the kept history (Parquet, --keep-histories), "
                                                     "empty if none", "text"),
                      ))


FILES = (
    ("run.json", "scenario as flown (command-line overrides included), status and message (and the traceback of a "
                 "crash), trim, initial state, the intact derivative set, controller settings, versions and git "
                 "commit, seed, `plant_config` (the `[plant]` table as flown: control power, trim mode, weight, CG, "
                 "inertia and aero scales, actuators), `derivative_trim`, `sensors` (each channel's effective chain, "
                 "`active`), `atmosphere` (`active`, `turbulence`, `severity`, `gusts`) and `atmosphere_flown` (what "
                 "this plant actually flew), `scenario_sha256`, `dt_s`, `plant_dt_s`, `modes_dt_s`, `disk_margins` "
                 "(present, `false`, only when a campaign's `margins = false` left the disk margins out: their "
                 "modes.csv columns empty, their verdicts NOT EVALUATED), `label`, "
                 "`wall_s`, `law` (the law that flew: `name`, its `class`, and `frozen_time_analysis`, whether it offers "
                 "the frozen-time analysis modes.csv holds; for a law other than the paper's, `hq_models`: `law` or "
                 "`harness`, whose command models the HQ columns hold; docs/laws.md); not deterministic (wall time, versions, commit)"),
    ("history.csv", "the time history, written as the run goes and flushed every simulated second; deterministic"),
    ("modes.csv", "the frozen-time closed loop every `modes_dt_s`; deterministic"),
    ("timing.csv", "the controller's wall time per step; not deterministic"),
    ("timing.json", "its summary (`controller_ms`: median, p95, max per stage) and the run's `wall_s`; not "
                    "deterministic"),
    ("identification.csv", "`failure_knowledge = \"identified\"` runs only; deterministic"),
    ("metrics.json", "`status`, `message`, `label`, the paper's `claims` and the general `criteria` (each: "
                     "`claim_id`, `figure`, `description`, `value` in `unit`, `op`, `threshold`, `passed`, `verdict` "
                     "PASS, FAIL or NOT EVALUATED — the run ended before the claim's window or the claim does not "
                     "apply: `note` says why —, `group`, `gating`, `note` — for a PASS or FAIL, what happened in "
                     "words —, `target`: what the verdict judged as the report draws it, `signal` (a history.csv or "
                     "modes.csv column, `table`), `label`, `value`, `tol` (half-width of the band in the signal's "
                     "unit; null: a bound), `about` (a column the band follows, e.g. `beta_hq_deg`), `t0_s`, `t1_s` "
                     "(the window), `deadline_s`; null when none, harness/targets.py) and `summary` (`samples`, `t_end_s`, "
                     "`peak_rate_rad_s` per surface, `lp_steps` per LP status, `verdicts`: counts per group and "
                     "`gating_failed`); deterministic but for the `real_time_margin` criterion's value"),
)


def data_dictionary() -> str:
    """docs/data-dictionary.md (a test keeps the file equal to this text)."""
    lines = ["# Data dictionary", "",
             "Generated from `harness/schema.py` (`python -m harness.schema > docs/data-dictionary.md`; "
             "`tests/test_record.py` keeps this file equal to it). Angles in deg unless the name says rad, "
             "rates in rad/s; the stability frame is the body frame turned about body y by the trim angle of "
             "attack and fixed at the maneuver's start (`aircraft/frames.py`). A flag is 0 or 1.", "",
             "## The files of a run folder", ""]
    lines += [f"- `{name}`: {what}." for name, what in FILES] + [""]
    for table in RUN_TABLES + (CAMPAIGN_ROWS,):
        lines += [f"## `{table.file}`", "", table.about[0].upper() + table.about[1:] + ".", "",
                  "| column | unit | frame | meaning |", "|---|---|---|---|"]
        for c in table.columns:
            lines.append(f"| `{c.name}` | {c.unit} | {c.frame} | {c.meaning} |")
        lines.append("")
    return "\n".join(lines)


if __name__ == "__main__":
    print(data_dictionary(), end="")
