"""What both on-line estimators share: the identified parameters, the settings, the estimate snapshot.

The estimators: :mod:`controller.identification` (equation-error least squares, the baseline) and
:mod:`controller.ident_ekf` (filter error: an extended Kalman filter over states, turbulence and
derivatives, the default); ``IdentificationSettings.estimator`` chooses. Their guard:
:mod:`controller.model_guard`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from aircraft.derivatives import DerivativeSet

ESTIMATORS = ("filter_error", "least_squares")
#: the default: the filter error, consistent in turbulence and sensor noise (the study: docs/identification.md)
DEFAULT_ESTIMATOR = "filter_error"
#: IdentificationSettings.z_row_pivot: where an identified c_z_alpha turns the law's Z row
Z_ROW_PIVOTS = ("trim", "zero_lift")


@dataclass(frozen=True)
class FilterErrorSettings:
    """The filter-error estimator's design (controller.ident_ekf; the docstring there derives each).

    turbulence_sigma_fps: the design gust intensity sigma_u = sigma_w (ft/s; MIL-F-8785C light at
        10,000 ft: 6.0). scale_length_ft: Dryden L_u = L_w (ft; 1750 above 2000 ft). span_ft: b_w (ft).
    surface_sd_fraction, independent_sd_fraction: the prior of a surface's control powers: one shared
        effectiveness factor of this sd plus an independent part of this fraction of each intact power
        (controller.ident_ekf.control_power_prior); surface_sd_fraction 0: the least squares' diagonal prior.
    rate_gusts_from_angle_gusts: the pitch and yaw rate gusts are the frozen field's -d(alpha_g)/dt and
        +d(beta_g)/dt through the span's lag (True), with an independent residual of rate_gust_residual_fraction
        of their sd; False: independent Gauss-Markov processes of the full sd (controller.ident_ekf.gust_model).
    sensor_sd: design white-noise sd of the measured P, Q, R (rad/s) and alpha, beta (rad).
    accel_sd: model-error sd per step of the P, R, beta rows, then the Q, alpha rows (rad/s^2, 1/s): what the
        reduced model does not carry (surface-position noise, JSBSim's nonlinear aero).
    The forgetting factor and the prior are the least squares' (IdentificationSettings.forgetting, prior_*).
    adapt_turbulence: the turbulence variance is scaled on line by covariance matching on the beta and
        alpha innovations (an EWMA over turbulence_window_steps of scale x nu^2, within
        turbulence_scale_bounds x the design sd), frozen while a detector statistic exceeds a third of its
        threshold; False: the design intensity throughout.
    cusum_drift, cusum_threshold (-), detector_floor (-), baseline_window_steps (steps), detector_holdoff_s,
        detector_warmup_s (s): the change detector, a two-sided CUSUM of each measurement's normalized innovation
        over its own baseline sd (controller.ident_ekf); detector_window_steps: the short EWMA of nu^2 that
        freezes the turbulence adaptation. repeat_alarm_floor (-): a channel's second and later alarms act only
        if the CUSUM over the baseline floored at this (1: the filter's own innovation variance) is raised too
        (controller.ident_ekf; at most detector_floor: every alarm acts, the behaviour before).
    pitch_reset_keeps_airframe: a pitch-channel reset re-opens only the elevator's powers (c_m_de, c_z_de) and the
        intercepts; the airframe's pitch derivatives keep their covariance (an elevator failure does not change
        them: aircraft.damage). False: every parameter re-opened (the behaviour before). The lateral channel
        always re-opens all: a rudder loss changes the fin's stability derivatives too.
    """

    turbulence_sigma_fps: float = 6.0
    scale_length_ft: float = 1750.0
    span_ft: float = 30.0
    surface_sd_fraction: float = 0.5
    independent_sd_fraction: float = 0.1
    rate_gusts_from_angle_gusts: bool = True
    rate_gust_residual_fraction: float = 0.4
    sensor_sd: tuple[float, float, float, float, float] = (0.0005, 0.0005, 0.0005, 3.5e-4, 3.5e-4)
    accel_sd: tuple[float, float, float, float, float] = (0.02, 0.005, 0.002, 0.01, 0.002)
    adapt_turbulence: bool = True
    turbulence_window_steps: int = 50
    turbulence_scale_bounds: tuple[float, float] = (0.05, 3.0)
    detector_floor: float = 0.3
    cusum_drift: float = 1.0
    cusum_threshold: float = 6.0
    detector_window_steps: int = 20
    baseline_window_steps: int = 200
    detector_holdoff_s: float = 1.0
    detector_warmup_s: float = 0.5
    repeat_alarm_floor: float = 1.0
    pitch_reset_keeps_airframe: bool = True

    def __post_init__(self):
        if self.turbulence_sigma_fps < 0 or self.scale_length_ft <= 0 or self.span_ft <= 0:
            raise ValueError("turbulence_sigma_fps must be >= 0, scale_length_ft and span_ft > 0")
        if min(self.sensor_sd) <= 0 or min(self.accel_sd) <= 0:
            raise ValueError("sensor_sd and accel_sd must be > 0")
        if self.detector_window_steps < 1:
            raise ValueError("detector_window_steps must be >= 1")
        if not self.repeat_alarm_floor >= 0.0:
            raise ValueError(f"repeat_alarm_floor must be >= 0, got {self.repeat_alarm_floor!r}")


#: row -> identified parameters; "b_*" are intercepts (never fed to the law)
ROWS = {
    "P": ("c_l_p", "c_l_r", "c_l_beta", "c_l_da", "c_l_dr", "b_P"),
    "R": ("c_n_p", "c_n_r", "c_n_beta", "c_n_da", "c_n_dr", "b_R"),
    "Y": ("c_y_p", "c_y_r", "c_y_beta", "c_y_dr", "b_Y"),
    "Q": ("c_m_q", "c_m_alpha", "c_m_de", "b_Q"),
    "Z": ("c_z_q", "c_z_alpha", "c_z_de", "b_Z"),
}
ROW_NAMES = tuple(ROWS)
CHANNEL_ROWS = {"lateral": ("P", "R", "Y"), "pitch": ("Q", "Z")}
N_MAX = max(len(v) for v in ROWS.values())
#: the derivatives the law may receive (every identified one except the intercepts)
DERIVATIVES = tuple(name for row in ROWS.values() for name in row if not name.startswith("b_"))
CHANNEL_DERIVATIVES = {ch: tuple(n for r in rows for n in ROWS[r] if not n.startswith("b_"))
                       for ch, rows in CHANNEL_ROWS.items()}


@dataclass(frozen=True)
class IdentificationSettings:
    """estimator: "filter_error" (controller.ident_ekf) or "least_squares" (controller.identification, the
        baseline; DEFAULT_ESTIMATOR); ekf: the filter-error estimator's settings. The least squares' own:
    forgetting: lambda per control step (memory dt / (1 - lambda): 0.99 -> 1 s).
    prior_sd_fraction, prior_sd_floor: prior sd of each derivative = max(fraction |theta_0|, floor)
        (floor in the derivative's own unit; intercept priors use ``intercept_sd``, row unit).
    noise_sd: equation-error sd per row (P, R [rad/s^2], Y [1/s], Q [rad/s^2], Z [1/s]).
    filter_bandwidth_rad_s: the state-variable filter's bandwidth (0: no filter).
    detector_threshold: EWMA of the squared normalized residual that signals a change (-).
    detector_window_steps: EWMA length (steps). detector_holdoff_s: minimum time between resets (s).
    update_every_steps: how often each channel is offered to the guard (steps; 10 = 0.1 s; the lateral channel at
        multiples of it, the pitch channel half a period later, so no step runs two closed-loop checks).
    solve_every_steps: how often theta = M^-1 m is solved (the information is accumulated every step;
        the residual test uses the last solved estimate).
    noise_window_steps: the equation-error variance s^2 of each row is an EWMA over this many steps of
        the squared prediction residual (a running mean until that many samples; after it each sample
        clipped at 9 s^2), floored at noise_sd^2, frozen while the row's detector statistic is above a
        fifth of its threshold, so that a failure does not hide in s^2 before it is detected.
    detector_warmup_s: the detector is armed from this time on (s), once s^2 has settled on the
        measurement noise and turbulence. Why: with sensor noise and turbulence the first residuals are
        far above the noise-free floors and the detector fired at t = 0.01 s (measured, light turbulence),
        restarting both channels on data that carry noise only. The statistic is accumulated from
        this time on only.
    sign_sd: an estimate on the wrong side of zero by more than sign_sd standard deviations is
        rejected by the guard (if also beyond dead_fraction of its intact value); within it the
        derivative is taken as 0 (a dead surface; see model_guard).
    guard_max_real_s_1_s: the guard's closed-loop bound on Re s (1/s; model_guard says why 0.003).
    z_row_pivot: "trim" or "zero_lift": how an identified c_z_alpha enters the law's Z row. Both estimators fit
        the row as c_z_alpha alpha + b_Z with alpha from the trim (alpha_stab = 0) and b_Z anchored at the prior's
        intercept (intercept_sd 0.002 1/s): their slope turns the row about the trim. "trim": the law's row does the
        same (its intercept kept at the prior's: DerivativeSet.z_intercept_fixed_1_s). "zero_lift": the DerivativeSet's
        own form, c_z_alpha (alpha - alpha0l_stab) + thrust, which turns it about the zero-lift angle (-6.4 deg on
        the F-16's turn): a fed c_z_alpha 0.2 off the intact moves the law's intercept by 0.02 1/s from the
        estimator's (measured, JSBSim half elevator: alpha held 0.25 deg low for 0.5 s; docs/identification.md).
        "" (the default): "trim" with the filter error, "zero_lift" with the least squares, the baseline kept as it
        was measured (with "trim" its noise-free JSBSim half elevator goes 5 -> 4 claims, alpha RMS 0.497 -> 0.543
        deg; over its 42 half-elevator runs claims 90 -> 91).
    surface_powers_together: a surface's control powers (ident_ekf.SURFACE_POWERS) are held or offered together:
        one excited beyond min_excited releases its siblings (a failure scales every moment the surface makes,
        aircraft.damage). Why: total rudder loss, moderate truth seed 2, C_n_dr was fed at -0.1 while C_l_dr
        (excited 0.72) stayed at its intact 5.2 for 0.1 s mid-roll, and the run lost `bank_held_after_3s` (6.05 deg
        against never's 4.69); docs/identification.md. None (the default): True with the filter error, whose prior
        ties a surface's powers through one effectiveness factor (a held sibling's estimate carries what the fed
        one learnt), False with the least squares (rows estimated apart: the baseline kept as measured).
    skip_check_fraction: the guard skips its closed-loop check (3.6 ms CPU: 12 LQ solves) when no
        derivative moved more than this fraction of its intact value from the last set that passed it.
    prior_box_sd, airframe_box_sd: the guard rejects a control derivative (model_guard.CONTROL_DERIVATIVES)
        farther than prior_box_sd prior sd from its intact value, an airframe derivative farther than
        airframe_box_sd (model_guard's docstring says why 4 and 5).
    adapt_after_detection: a channel's estimates go to the guard only once its failure detector has
        fired (identify what changed). Why: on JSBSim the reduced model is not exact, and a channel the
        maneuver does not excite drifts on that mismatch (measured, alpha pulse: the lateral rows' C_l_p
        reached +3.9 +/- 0.7 against the intact -2.95, and every candidate carrying the drift was rejected,
        the pitch update with it). False: every channel is offered from the start.
    min_excited: the guard offers the law a derivative only once the data have removed this fraction of its
        prior variance (Estimate.excited; 0.75: sd at most half the prior's, 25 % of the intact value); a
        derivative below it keeps its last accepted value (held, identification.csv <name>_held). 0: every
        estimate offered (the behaviour before). Why: just after a detector reset the estimates of the
        derivatives the failure has not yet excited are noise (measured, turbulence seed 1: C_n_beta +0.03
        +/- 2.9 against 8.8 accepted 0.3 s after the rudder loss; every later candidate was rejected as
        unstable around that set).
    significant_sd, significant_fraction: a channel is also offered when one of its control powers
        moved from the law's value by more than this many sd and this fraction of its intact value
        (model_guard._significant: with noise and turbulence the estimator tracks the failure without
        a residual jump, and the detector alone never fired, measured).
    """

    estimator: str = DEFAULT_ESTIMATOR
    ekf: FilterErrorSettings = field(default_factory=FilterErrorSettings)
    forgetting: float = 0.995
    prior_sd_fraction: float = 0.5
    prior_sd_floor: float = 0.02
    intercept_sd: tuple[float, float, float, float, float] = (1e-6, 1e-6, 1e-6, 0.02, 0.002)
    noise_sd: tuple[float, float, float, float, float] = (0.005, 0.002, 0.0005, 0.002, 0.0005)
    noise_window_steps: int = 100
    detector_warmup_s: float = 0.5
    filter_bandwidth_rad_s: float = 20.0
    detector_threshold: float = 25.0
    detector_window_steps: int = 30
    detector_holdoff_s: float = 1.0
    update_every_steps: int = 10
    solve_every_steps: int = 10
    sign_sd: float = 3.0
    dead_fraction: float = 0.05
    prior_box_sd: float = 4.0
    airframe_box_sd: float = 5.0
    adapt_after_detection: bool = True
    min_excited: float = 0.75
    significant_sd: float = 4.0
    significant_fraction: float = 0.1
    skip_check_fraction: float = 0.02
    guard_max_real_s_1_s: float = 0.003
    z_row_pivot: str = ""
    surface_powers_together: bool | None = None

    def __post_init__(self):
        if self.estimator not in ESTIMATORS:
            raise ValueError(f"estimator must be one of {', '.join(ESTIMATORS)}, got {self.estimator!r}")
        if not 0.0 < self.forgetting <= 1.0:
            raise ValueError(f"forgetting must be in (0, 1], got {self.forgetting}")
        if self.prior_sd_fraction <= 0 or self.prior_sd_floor <= 0 or min(self.intercept_sd) <= 0:
            raise ValueError("prior standard deviations must be > 0")
        if min(self.noise_sd) <= 0:
            raise ValueError("noise_sd must be > 0")
        if self.z_row_pivot == "":
            object.__setattr__(self, "z_row_pivot", "trim" if self.estimator == "filter_error" else "zero_lift")
        if self.surface_powers_together is None:
            object.__setattr__(self, "surface_powers_together", self.estimator == "filter_error")
        if not isinstance(self.surface_powers_together, bool):
            raise ValueError(f"surface_powers_together must be True, False or None, got {self.surface_powers_together!r}")
        if self.z_row_pivot not in Z_ROW_PIVOTS:
            raise ValueError(f"z_row_pivot must be one of {', '.join(Z_ROW_PIVOTS)}, got {self.z_row_pivot!r}")
        if self.prior_box_sd <= 0 or self.airframe_box_sd <= 0:
            raise ValueError("prior_box_sd and airframe_box_sd must be > 0")
        if min(self.update_every_steps, self.detector_window_steps, self.solve_every_steps) < 1:
            raise ValueError("update_every_steps, solve_every_steps and detector_window_steps must be >= 1")



def prior_moments(prior: DerivativeSet, cfg: "IdentificationSettings") -> tuple[dict, dict]:
    """Per row, (theta_0, prior variances) of its parameters (ROWS order): the intact derivatives with
    sd max(prior_sd_fraction |theta_0|, prior_sd_floor); the intercepts with sd intercept_sd."""
    intercept0 = {"P": 0.0, "R": 0.0, "Y": 0.0, "Q": prior.c_m_0 - prior.c_m_t, "Z": prior.z_intercept_1_s}
    theta0, var = {}, {}
    for i, (row, names) in enumerate(ROWS.items()):
        t, v = [], []
        for name in names:
            if name.startswith("b_"):
                t.append(intercept0[row])
                v.append(cfg.intercept_sd[i] ** 2)
            else:
                t.append(getattr(prior, name))
                v.append(max(cfg.prior_sd_fraction * abs(t[-1]), cfg.prior_sd_floor) ** 2)
        theta0[row], var[row] = np.array(t), np.array(v)
    return theta0, var


def excitation_from_cov(covs: dict, prior_var: dict) -> tuple[dict, dict]:
    """(excited, info_bits) of :class:`Estimate`: ``covs`` row -> covariance of the row's parameters (ROWS
    order), ``prior_var`` row -> their prior variances; the derivatives only (intercepts left out)."""
    excited, info_bits = {}, {}
    for row, names in ROWS.items():
        idx = [j for j, n in enumerate(names) if not n.startswith("b_")]
        var0 = prior_var[row][idx]
        cov = covs[row]
        for j, v0 in zip(idx, var0):
            excited[names[j]] = float(min(max(1.0 - cov[j, j] / v0, 0.0), 1.0))
        sign, logdet = np.linalg.slogdet(cov[np.ix_(idx, idx)])
        bits = 0.5 * (float(np.sum(np.log(var0))) - logdet) / math.log(2.0) if sign > 0 else math.inf
        info_bits[row] = max(bits, 0.0)
    return excited, info_bits


@dataclass
class Estimate:
    """A snapshot: value and sd of every identified parameter (dict name -> float), rows' last
    normalized residual, detector resets so far, and what the data say about excitation:

    excited: per derivative, 1 - var / prior_var (-), the fraction of the prior variance the data have
        removed: 0 = nothing learnt beyond the intact value's prior (an unexcited derivative), 1 = fully
        determined by the data. In [0, 1] since the covariance never exceeds the prior's.
    info_bits: per row (moment or force: P roll, R yaw, Y side force, Q pitch, Z normal force), the
        information the data carry on the row's derivatives (intercepts left out):
        0.5 log2(det Pi_row / det Cov_row) bits, 0 = prior only; each halving of one sd adds 1 bit.
    """

    values: dict
    sd: dict
    residual: dict = field(default_factory=dict)
    resets: int = 0
    excited: dict = field(default_factory=dict)
    info_bits: dict = field(default_factory=dict)


