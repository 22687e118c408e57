"""The textbook baseline: a fixed-gain infinite-horizon LQ servo designed at trim (law "lqr").

The paper's law without its three ideas (pointwise relinearization, the finite receding horizon
and the LP limiter), everything else the same: the design model at the trim state (A, B and c of
controller.linearization, the actuators and zero-order hold of controller.design_model, the
derivative set the law knows), the same stage cost and weights as controller.lq (tracking,
integrals, accelerations, surface increments; the roll-stick / no-roll-stick weights), the same
integrators z_k = z_{k-1} + dt (r_{k-1} - C x_k) and the same prefilters (without preview: a fixed
gain has no horizon). The gain is the stabilizing DARE solution's (controller.terminal, the
infinite-horizon problem of that model):

    u_k = delta_ss(r_k) + K_xi (xi_k - xi_ss(r_k)) + K_z z_k

with xi_ss(r) the design model's equilibrium for the reference r ([A B] xi + c = 0, C xi = r;
controller.terminal.equilibrium) and delta_ss its deflections. By the principle of optimality
K equals the first-move gain of the paper's law with terminal_cost = "dare" and linearization =
"frozen" (tests/test_laws.py). There is no command limiter: the reference tracked is the
prefiltered command.

What the law knows of a failure follows ControllerSettings.failure_knowledge as for the paper's
law (switch, never, delayed), redesigned at the trim state for the known set; "identified" is
refused (it would need a DARE per identified set: not a textbook fixed-gain law).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from aircraft.condition import PlantState, SurfaceCommand
from aircraft.damage import INTACT, Damage
from aircraft.derivatives import DerivativeSet
from controller import terminal
from controller.design_model import N_FAST, N_XI, discretize
from controller.linearization import linearize
from controller.lq import HorizonLQ
from controller.prefilters import FirstOrderFilter, RollFlyingQualitiesFilter
from controller.protocol import DerivativeSource, FrozenTimeGains, LawStep, PilotCommand
from controller.settings import ControllerSettings


@dataclass(frozen=True)
class ServoDesign:
    """The servo for one derivative set at the trim state. gains[roll_stick]: K (3x11) on
    (xi - xi_ss, z); xi_ss0 (8,), dxi_dr (8x3): the equilibrium for r = 0 and its sensitivity."""

    derivatives: DerivativeSet
    gains: dict
    xi_ss0: np.ndarray
    dxi_dr: np.ndarray


def design(settings: ControllerSettings, lq: HorizonLQ, d: DerivativeSet, trim: PlantState) -> ServoDesign:
    """K for both roll-stick weight sets of ``lq`` (controller.lq's stage weights), at ``trim``."""
    lin = linearize(d, np.array(trim.fast_state), trim.theta_stab_rad, trim.phi_stab_rad)
    model = discretize(lin, settings.actuator_tau_s, settings.dt_s)
    gains = {}
    for roll_stick in (True, False):
        problem = terminal.infinite_horizon_problem(model, lin, lq.stage_w[roll_stick], settings.dt_s)
        gains[roll_stick] = problem.gain(terminal.dare_doubling(problem))
    xi_ss0, dxi_dr = terminal.equilibrium(lin)
    return ServoDesign(d, gains, xi_ss0, dxi_dr)


class LQRServo:
    """Law "lqr" (module docstring); a controller.protocol law."""

    def __init__(self, settings: ControllerSettings, derivatives_for: DerivativeSource):
        if settings.failure_knowledge == "identified":
            raise ValueError("law lqr: failure_knowledge \"identified\" is not supported (a fixed-gain law); use "
                             "switch, never or delayed")
        self.settings = settings
        self.derivatives_for = derivatives_for
        self.lq = HorizonLQ(settings)  # the stage weights, exactly as the paper's law has them
        terminal.warm_up()
        pf = settings.prefilters
        self.roll_filter = RollFlyingQualitiesFilter(pf.roll_tau_apply_s, pf.roll_tau_arrest_s)
        self.alpha_filter = FirstOrderFilter(pf.alpha_tau_s)
        self.beta_filter = FirstOrderFilter(pf.beta_tau_s)
        self.trim: PlantState | None = None
        self.servo: ServoDesign | None = None

    def reset(self, trim: PlantState, pilot: PilotCommand) -> None:
        """Design at ``trim`` for the intact set; integrators zero; prefilters start at ``pilot``."""
        self.trim = trim
        self.derivatives = self.derivatives_for(INTACT)
        self.servo = design(self.settings, self.lq, self.derivatives, trim)
        self.z = np.zeros(3)
        self.last_reference: np.ndarray | None = None
        self.roll_filter.reset(pilot.p_rad_s)
        self.alpha_filter.reset(pilot.alpha_stab_rad)
        self.beta_filter.reset(pilot.beta_rad)
        self.pending_failure: tuple[float, Damage] | None = None
        self.model_failed = False

    def notify_failure(self, t_s: float, damage: Damage) -> None:
        """As the paper's law (controller.law): learnt at once, after failure_delay_s, or never."""
        mode = self.settings.failure_knowledge
        if mode == "never":
            return
        self.pending_failure = (t_s + (self.settings.failure_delay_s if mode == "delayed" else 0.0), damage)

    def step(self, measured: PlantState, pilot: PilotCommand) -> LawStep:
        t0 = time.perf_counter()
        if self.servo is None:
            raise RuntimeError("law lqr: call reset(trim, pilot) before step")
        s = self.settings
        if self.pending_failure and measured.t_s + 1e-9 >= self.pending_failure[0]:
            self.derivatives = self.derivatives_for(self.pending_failure[1])
            self.servo = design(s, self.lq, self.derivatives, self.trim)
            self.pending_failure = None
            self.model_failed = True
        fast = measured.fast_state
        if not all(map(math.isfinite, fast)):
            raise ValueError(f"non-finite measured state at t={measured.t_s:.3f} s")
        if self.last_reference is not None:
            self.z = self.z + s.dt_s * (self.last_reference - np.array((fast[0], fast[3], fast[4])))
        ref = np.array([self.roll_filter.step(pilot.p_rad_s, s.dt_s),
                        self.alpha_filter.step(pilot.alpha_stab_rad, s.dt_s),
                        self.beta_filter.step(pilot.beta_rad, s.dt_s)])
        self.last_reference = ref
        k = self.servo.gains[abs(pilot.p_rad_s) > 0.0]
        xi_ss = self.servo.xi_ss0 + self.servo.dxi_dr @ ref
        xi = np.array(fast + tuple(measured.surfaces_rad))
        u = xi_ss[N_FAST:] + k[:, :N_XI] @ (xi - xi_ss) + k[:, N_XI:] @ self.z
        return LawStep(command=SurfaceCommand(float(u[0]), float(u[1]), float(u[2])), reference_prefiltered=ref,
                       reference_relaxed=ref, model_failed=self.model_failed,
                       timings_ms={"total": 1e3 * (time.perf_counter() - t0)})

    def frozen_time_gains(self, measured: PlantState, pilot: PilotCommand) -> FrozenTimeGains:
        """K's (F, F_z): fixed, but for the roll-stick weight switch and a failure learnt."""
        k = self.servo.gains[pilot.p_rad_s != 0.0]
        return FrozenTimeGains(k[:, :N_XI], k[:, N_XI:])
