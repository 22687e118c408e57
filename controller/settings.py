"""Typed controller settings, with the paper's values as defaults (Sec. IV).

Units of the weights follow the paper; with the integrators defined as time
integrals (z_{k+1} = z_k + dt (r - C x)), every cost term comes out in rad^2
(see controller.lq).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field

from controller.ident_settings import DEFAULT_ESTIMATOR, ESTIMATORS

FAILURE_KNOWLEDGE_MODES = ("switch", "never", "delayed", "identified")
TERMINAL_COSTS = ("none", "dare")
LINEARIZATIONS = ("pointwise", "frozen-jacobian", "frozen")  # the design model's (controller.law)


@dataclass(frozen=True)
class Weights:
    """Quadratic-cost weights (paper Sec. IV D).

    q_p_s2: (P_c - P)^2 weight, s^2.  q_alpha, q_beta: (alpha_c - alpha)^2, (beta_c - beta)^2, -.
    q_int_p: z_P^2 (z_P in rad), -.  q_int_alpha_1_s2, q_int_beta_1_s2: z^2 (z in rad s), 1/s^2.
    r_elevator, r_aileron, r_rudder: (delta_{k+1} - delta_k)^2, per rad^2 of deflection increment.
    q_pdot_s4, q_qdot_s4, q_rdot_s4: angular accelerations^2, s^4.
    q_alphadot_s2, q_betadot_s2: aerodynamic-angle rates^2, s^2.
    rate_penalty_form: how the P, Q, R, alpha, beta rate penalties are read. "per_step" (default):
        on the change per control step, x_{k+1} - x_k ~ dt * x_dot, like the actuator increments the
        paper penalizes, i.e. the printed weights times dt^2 on the model's rates. "continuous": on
        the rates themselves (rad/s^2, rad/s), the units printed beside the weights. Evidence in
        README: with "continuous" the loaded roll never reaches -72 deg.
    qdot_scale_without_roll_stick, rdot_scale_without_roll_stick: multiply q_qdot_s4 and q_rdot_s4
        while the roll stick is neutral. The paper (Sec. IV D) raises these penalties while the roll
        stick is used and says they are "lower otherwise", without numbers; we take the printed ones
        as the roll-stick values. Pitch: a tenth otherwise. Evidence (truth model, alpha pulse with
        the 0.5-s HQ model): 1.0 lags the model (RMS 1.16 deg), 0.3 gives 0.62 deg, 0.1 0.43 deg.
        Yaw: kept at 1.0, against the paper's "lower", because lowering it destabilizes the damaged
        aircraft: with 0.1, after the roll with 50 % rudder loss a 5-rad/s lateral oscillation grows
        (beta peak-to-peak 0.44 deg at 3 s, 0.78 deg at 11 s; `controller.analysis` gives damping
        -0.016 at 5.1 rad/s); 0.5 gives damping 0.073, 1.0 gives 0.16 (intact 0.29), while the beta
        pulse still tracks its HQ model (RMS 0.70 deg vs 0.57 with 0.1).
    """

    q_p_s2: float = 50.0
    q_alpha: float = 5000.0
    q_beta: float = 21000.0
    q_int_p: float = 1000.0
    q_int_alpha_1_s2: float = 1000.0
    q_int_beta_1_s2: float = 1000.0
    r_elevator: float = 7.0
    r_aileron: float = 1.0e4
    r_rudder: float = 1.0e4
    q_pdot_s4: float = 100.0
    q_alphadot_s2: float = 2.0e4
    q_betadot_s2: float = 1.0e6
    q_qdot_s4: float = 8.0e4
    q_rdot_s4: float = 1.0e5
    rate_penalty_form: str = "per_step"
    qdot_scale_without_roll_stick: float = 0.1
    rdot_scale_without_roll_stick: float = 1.0

    def __post_init__(self):
        if self.rate_penalty_form not in ("per_step", "continuous"):
            raise ValueError(f"rate_penalty_form must be 'per_step' or 'continuous', got {self.rate_penalty_form!r}")
        for name, value in asdict(self).items():
            if isinstance(value, float) and value < 0:
                raise ValueError(f"weight {name} must be >= 0, got {value}")


@dataclass(frozen=True)
class LimiterSettings:
    """LP command limiter (paper Sec. IV E).

    enabled: run the LP; if False the pilot reference goes to the LQ untouched.
    rate_limit_rad_s: actuator rate bound enforced over the whole horizon (rad/s).
    command_floor: floor on |command| in the LP cost normalisation, (P rad/s, alpha rad, beta rad),
        so that a zero command gets a large (finite) weight instead of a division by zero.
    max_relaxation: bound on |eps_i| as a multiple of the command's (floored) infinity norm; 1.0
        lets the LP cancel a command but not reverse it (controller.limiter says why it exists).
    solver: CVXPY solver name for ``problem.solve()``. CLARABEL by default: measured faster here
        than HiGHS through CVXPY (median 1.35 vs 1.64 ms per active step on the roll) and it prints
        nothing.
    direct: solve each step from the problems' canonical data with DAQP's own API
        (controller.lp_canonical; equal to ``problem.solve()`` on recorded steps); ``problem.solve()``
        with ``solver`` only when DAQP gives no verdict. False: always ``problem.solve()``.
    """

    enabled: bool = True
    rate_limit_rad_s: float = 1.0
    command_floor: tuple[float, float, float] = (0.05, math.radians(0.5), math.radians(0.5))
    solver: str = "CLARABEL"
    max_relaxation: float = 1.0
    direct: bool = True


@dataclass(frozen=True)
class PrefilterSettings:
    """Reference prefilters (first order).

    roll_tau_apply_s / roll_tau_arrest_s: roll flying-qualities filter, paper Sec. IV C (0.8 s / 0.4 s).
    alpha_tau_s, beta_tau_s: alpha and beta handling-qualities models (first order). The paper
        gives no values; we chose 0.5 s (bandwidth 2 rad/s, short-period-like) and 0.7 s. Evidence:
        the paper's Fig. 9 shows "only small elevator deflection rates" for the alpha pulse, which
        rules out faster models: with 0.25 s the elevator sits on the 1 rad/s bound for 0.2 s and
        alpha lags the model (RMS 0.94 deg); with 0.5 s the bound is touched only at the onset and
        the RMS is 0.43 deg. The rudder is rate-bound in the beta pulse whatever the model (Fig. 12
        says so); with 0.7 s beta follows within RMS 0.57 deg, with 0.5 s 0.82 deg.
    """

    roll_tau_apply_s: float = 0.8
    roll_tau_arrest_s: float = 0.4
    alpha_tau_s: float = 0.5
    beta_tau_s: float = 0.7


@dataclass(frozen=True)
class ControllerSettings:
    """dt_s: control period (s), paper 0.01.  horizon_steps: N, paper 20 (T = 0.2 s).
    actuator_tau_s: first-order actuator time constants in the design model (s), paper 0.05.
    failure_knowledge: "switch" (model switches to the damaged derivatives at the failure, as the
        paper assumes), "never" (controller keeps the intact model), "delayed" (switches
        failure_delay_s after the failure), "identified" (never told: the derivatives come from the
        on-line estimator through its guard, controller.model_guard).
    reference_preview: the reference over the horizon. True (default): r_1 .. r_N are the
        prefilter / HQ-model outputs for the pilot command held constant over the horizon (the
        paper's assumption: "the pilot input is constant"). False: the current prefiltered value
        held over the horizon. Evidence (truth model, default weights): without preview the roll
        misses the P-tracking claim (RMS 0.151 rad/s over 0-3 s vs 0.15) and the alpha pulse lags
        (RMS 0.64 vs 0.43 deg with preview); with preview the roll RMS is 0.093 rad/s.
        The LP's relaxation eps is a constant offset on the whole previewed reference.
    estimator: the on-line estimator of failure_knowledge = "identified": "filter_error" (controller.ident_ekf)
        or "least_squares" (the equation-error baseline, controller.identification); default
        controller.ident_settings.DEFAULT_ESTIMATOR.
    terminal_cost: "none" (the paper: the N-step cost only) or "dare" (beyond the paper: plus the
        infinite-horizon cost-to-go of the current design model, controller.terminal, solved per
        step). Evidence in README ("Terminal weight").
    linearization: the design model's, controller.law: "pointwise" (the paper: about the current
        state every step), "frozen-jacobian" (A, B at the trim state, the affine term at the current
        state) or "frozen" (A, B and the affine term at the trim state): the ablations of issue 22.
    """

    dt_s: float = 0.01
    horizon_steps: int = 20
    actuator_tau_s: tuple[float, float, float] = (0.05, 0.05, 0.05)
    weights: Weights = field(default_factory=Weights)
    limiter: LimiterSettings = field(default_factory=LimiterSettings)
    prefilters: PrefilterSettings = field(default_factory=PrefilterSettings)
    failure_knowledge: str = "switch"
    failure_delay_s: float = 0.0
    reference_preview: bool = True
    terminal_cost: str = "none"
    estimator: str = DEFAULT_ESTIMATOR
    linearization: str = "pointwise"

    def __post_init__(self):
        if self.linearization not in LINEARIZATIONS:
            raise ValueError(f"linearization must be one of {LINEARIZATIONS}, got {self.linearization!r}")
        if self.estimator not in ESTIMATORS:
            raise ValueError(f"estimator must be one of {ESTIMATORS}, got {self.estimator!r}")
        if self.terminal_cost not in TERMINAL_COSTS:
            raise ValueError(f"terminal_cost must be one of {TERMINAL_COSTS}, got {self.terminal_cost!r}")
        if self.failure_knowledge not in FAILURE_KNOWLEDGE_MODES:
            raise ValueError(f"failure_knowledge must be one of {FAILURE_KNOWLEDGE_MODES}, "
                             f"got {self.failure_knowledge!r}")
        if self.dt_s <= 0 or self.horizon_steps < 1:
            raise ValueError("dt_s must be > 0 and horizon_steps >= 1")
        if self.failure_delay_s < 0:
            raise ValueError("failure_delay_s must be >= 0")

    def to_dict(self) -> dict:
        return asdict(self)
