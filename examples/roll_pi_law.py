"""An example of a user's own law (controller.protocol): a classical stability-augmentation law.

Select it in a scenario (the module is found beside the scenario file, in the current folder or on
sys.path; harness.laws):

    [controller]
    law = "python:roll_pi_law:RollRatePI"          # examples/roll-pi-law.toml does this
    [controller.params]                            # optional: any keyword of RollRatePI below
    kp_roll_1_s = 5.0

Each axis asks for an angular acceleration and divides it by the control power the harness's
derivative set gives (a one-line dynamic inversion, so the gains are in 1/s and 1/s^2 whatever
the flight condition), added to the trim deflections:

    aileron   P_dot_c = kp_roll (P_c - P) + ki_roll int(P_c - P)                    da = P_dot_c / C_l_da
    elevator  Q_dot_c = k_alpha (a_c - a) + ki_alpha int(a_c - a) - k_q Q_wo         de = Q_dot_c / C_m_de
    rudder    R_dot_c = -k_beta (b_c - b) - k_r R_wo                                 dr = R_dot_c / C_n_dr

P_c, a_c, b_c: the pilot's roll rate, alpha and beta after the same prefilters as the paper's law
(controller.prefilters: the 0.8 s / 0.4 s roll flying-qualities filter, the alpha and beta
handling-qualities models of ControllerSettings.prefilters). Q_wo, R_wo: the pitch and yaw rates
through a washout (high-pass, time constant washout_s), so the dampers do not fight the turn's
steady rates. It knows nothing of failures (notify_failure ignores them) and offers no frozen-time
analysis (its washout filters are states the paper's form has no room for): it gets the
closed-loop simulation criteria only.
"""

from __future__ import annotations

import math

import numpy as np

from aircraft.condition import SurfaceCommand
from aircraft.damage import INTACT
from controller.prefilters import FirstOrderFilter, RollFlyingQualitiesFilter
from controller.protocol import LawContext, LawStep


class RollRatePI:
    """Roll-rate PI on the aileron, alpha PI with a pitch damper on the elevator, a yaw damper with
    sideslip feedback on the rudder (module docstring). Gains >= 0: kp_roll_1_s, ki_roll_1_s2,
    k_alpha_1_s2, ki_alpha_1_s3, k_q_1_s, k_beta_1_s2, k_r_1_s; washout_s > 0 (s)."""

    def __init__(self, context: LawContext, kp_roll_1_s: float = 5.0, ki_roll_1_s2: float = 5.0,
                 k_alpha_1_s2: float = 16.0, ki_alpha_1_s3: float = 8.0, k_q_1_s: float = 5.0,
                 k_beta_1_s2: float = 16.0, k_r_1_s: float = 5.0, washout_s: float = 1.0):
        gains = dict(kp_roll_1_s=kp_roll_1_s, ki_roll_1_s2=ki_roll_1_s2, k_alpha_1_s2=k_alpha_1_s2,
                     ki_alpha_1_s3=ki_alpha_1_s3, k_q_1_s=k_q_1_s, k_beta_1_s2=k_beta_1_s2, k_r_1_s=k_r_1_s)
        for name, value in gains.items():
            if not isinstance(value, (int, float)) or isinstance(value, bool) or not math.isfinite(value) or value < 0:
                raise ValueError(f"{name} must be a finite number >= 0, got {value!r}")
        if not isinstance(washout_s, (int, float)) or not math.isfinite(washout_s) or washout_s <= 0:
            raise ValueError(f"washout_s must be a finite number > 0 (s), got {washout_s!r}")
        self.gains = {k: float(v) for k, v in gains.items()}
        self.washout_s = float(washout_s)
        self.dt_s = context.settings.dt_s
        d = context.derivatives_for(INTACT)
        self.control_power = (d.c_m_de, d.c_l_da, d.c_n_dr)  # 1/s^2 per rad
        pf = context.settings.prefilters
        self.roll_filter = RollFlyingQualitiesFilter(pf.roll_tau_apply_s, pf.roll_tau_arrest_s)
        self.alpha_filter = FirstOrderFilter(pf.alpha_tau_s)
        self.beta_filter = FirstOrderFilter(pf.beta_tau_s)

    def reset(self, trim, pilot) -> None:
        self.trim_surfaces = np.array(trim.surfaces_rad)
        self.q_low, self.r_low = trim.q_stab_rad_s, trim.r_stab_rad_s  # the washouts' low-passed rates
        self.int_p = self.int_alpha = 0.0
        self.roll_filter.reset(pilot.p_rad_s)
        self.alpha_filter.reset(pilot.alpha_stab_rad)
        self.beta_filter.reset(pilot.beta_rad)

    def notify_failure(self, t_s, damage) -> None:
        """A classical law is not told: nothing changes."""

    def step(self, measured, pilot) -> LawStep:
        g, dt = self.gains, self.dt_s
        p_c = self.roll_filter.step(pilot.p_rad_s, dt)
        a_c = self.alpha_filter.step(pilot.alpha_stab_rad, dt)
        b_c = self.beta_filter.step(pilot.beta_rad, dt)
        e_p, e_a = p_c - measured.p_stab_rad_s, a_c - measured.alpha_stab_rad
        self.int_p += dt * e_p
        self.int_alpha += dt * e_a
        k = dt / self.washout_s
        self.q_low += k * (measured.q_stab_rad_s - self.q_low)
        self.r_low += k * (measured.r_stab_rad_s - self.r_low)
        q_wo, r_wo = measured.q_stab_rad_s - self.q_low, measured.r_stab_rad_s - self.r_low
        p_dot = g["kp_roll_1_s"] * e_p + g["ki_roll_1_s2"] * self.int_p
        q_dot = g["k_alpha_1_s2"] * e_a + g["ki_alpha_1_s3"] * self.int_alpha - g["k_q_1_s"] * q_wo
        r_dot = -g["k_beta_1_s2"] * (b_c - measured.beta_rad) - g["k_r_1_s"] * r_wo
        m_de, l_da, n_dr = self.control_power
        u = self.trim_surfaces + np.array([q_dot / m_de, p_dot / l_da, r_dot / n_dr])
        ref = np.array([p_c, a_c, b_c])
        return LawStep(command=SurfaceCommand(float(u[0]), float(u[1]), float(u[2])), reference_prefiltered=ref,
                       reference_relaxed=ref, model_failed=False)
