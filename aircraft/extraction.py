"""Extract the paper's derivative set from the JSBSim F-16 at a trim point.

Central differences of JSBSim's own aerodynamic forces and moments (about the CG)
with respect to each stability-axis state and surface, at the trim point, with
the constant-U hypothesis (W = U tan(alpha), V = U tan(beta), U fixed). Steps
(secants): rates 0.05 rad/s, angles and surfaces 1 deg. M_alpha per the configured
``pitch_stiffness`` (:class:`aircraft.config.AircraftConfig`): the +/-1 deg secant, the local
slope of the Cm table segment holding the trim, or that slope with the next segment's beyond the
breakpoint (a piecewise-linear M(alpha) in the truth and design models). Forces and moments are rotated
into the stability frame; roll/yaw moments are made primed with the stability-axis
inertia tensor; the inertia-coupling terms are Stevens & Lewis's c1..c9 in
stability axes (C_lqr = c1, C_lpq = c2, C_mpr = c5, C_mp2 = c6, C_npq = c8).

Intercepts are chosen so that the reduced model reproduces JSBSim's Z force and
pitching moment exactly at trim:
  c_t = T/(m U); alpha0l_body - alpha0l_stab = alpha_t (thrust along body x),
  alpha0l_stab from the Z force at trim; c_m_t = -M_prop/I_y; c_m_0 from the aero
  pitching moment at trim.

Airspeed derivatives c_[yzlmn]_u (used only for a gust's airspeed change, :mod:`aircraft.atmosphere`):
central differences over +/-1 % of the trim airspeed at the trim's angles, rates and surfaces; their change
with the state (``speed_state_derivatives``): central differences of those over the steps above (mixed
second derivatives). JSBSim's airspeed derivatives are far from constant: in the paper roll (P -1.6 rad/s,
aileron -16.5 deg) dL'/dV is -0.0075 1/s^2 per ft/s against -0.00015 at the trim, and this expansion gives
-0.0075 (tests/test_atmosphere.py).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from aircraft import damage, f16_variant, frames, jsbsim_fdm
from aircraft.derivatives import DerivativeSet, Provenance
from aircraft.trim import Trim

RATE_STEP_RAD_S = 0.05
ANGLE_STEP_RAD = math.radians(1.0)
SURFACE_STEP_RAD = math.radians(1.0)
SPEED_STEP = 0.01  # airspeed derivatives: +/-1 % of the trim airspeed (~7.5 ft/s, the u-gust's sigma)

# perturbation variables, in this order
VARIABLES = ("P", "Q", "R", "alpha", "beta", "de", "da", "dr")


def u_bar_fps(trim: Trim) -> float:
    """U-bar: the stability-axis forward speed at trim (ft/s)."""
    return trim.vt_fps / math.sqrt(1.0 + math.tan(trim.beta_rad) ** 2)


def stab_body_state(trim: Trim, p_stab: float, q_stab: float, r_stab: float, alpha_stab: float,
                    beta: float, phi_stab: float, theta_stab: float) -> jsbsim_fdm.BodyState:
    """JSBSim body state for a stability-axis state (constant U hypothesis)."""
    a_ref = trim.alpha_body_rad
    u = u_bar_fps(trim)
    v_body = frames.body_to_stab_matrix(a_ref).T @ np.array([u, u * math.tan(beta), u * math.tan(alpha_stab)])
    pb, qb, rb = frames.rates_stab_to_body(p_stab, q_stab, r_stab, a_ref)
    phi_b, theta_b, psi_b = frames.euler_stab_to_body(phi_stab, theta_stab, 0.0, a_ref)
    return jsbsim_fdm.BodyState(u_fps=v_body[0], v_fps=v_body[1], w_fps=v_body[2], p_rad_s=pb, q_rad_s=qb,
                                r_rad_s=rb, phi_rad=phi_b, theta_rad=theta_b, psi_rad=psi_b,
                                altitude_ft=trim.condition.altitude_ft)


def inertia_coefficients(j_stab: np.ndarray) -> dict[str, float]:
    """Stevens & Lewis c1..c9 from a stability-axis inertia tensor (J[0,2] = -Jxz)."""
    ix, iy, iz, jxz = j_stab[0, 0], j_stab[1, 1], j_stab[2, 2], -j_stab[0, 2]
    gam = ix * iz - jxz ** 2
    return {
        "c1": ((iy - iz) * iz - jxz ** 2) / gam, "c2": (ix - iy + iz) * jxz / gam,
        "c3": iz / gam, "c4": jxz / gam, "c5": (iz - ix) / iy, "c6": jxz / iy, "c7": 1.0 / iy,
        "c8": (ix * (ix - iy) + jxz ** 2) / gam, "c9": ix / gam,
    }


LOCAL_ANGLE_STEP_RAD = math.radians(0.1)


def _pitch_stiffness(ev, x0: np.ndarray, trim: Trim, mode: str) -> tuple[float, float | None, float | None]:
    """(c_m_alpha, alpha_kink_stab_rad, c_m_alpha_beyond) for ``mode`` "local" or "piecewise".

    The Cm table changes slope at its rows (breakpoints, body alpha). "local": the tangent at the
    trim, a central difference of +/-0.1 deg (less if a breakpoint is nearer: never across it).
    "piecewise" adds the nearest breakpoint (in stability-axis alpha, 0 at trim) and, beyond it, the
    secant over the next 1 deg (the next segment's slope).
    """
    rows = f16_variant.pitch_table_alpha_rows_rad()
    a_t = trim.alpha_body_rad
    nearest = min(rows, key=lambda r: abs(r - a_t))

    def m_at(alpha_body: float) -> float:
        x = x0.copy()
        x[3] = alpha_body - a_t
        return float(ev(*x)[3])

    def slope(a, b):
        return (m_at(b) - m_at(a)) / (b - a)

    h = min(LOCAL_ANGLE_STEP_RAD, 0.9 * abs(nearest - a_t)) or LOCAL_ANGLE_STEP_RAD
    local = slope(a_t - h, a_t + h)
    if mode == "local":
        return local, None, None
    side = 1.0 if nearest >= a_t else -1.0
    beyond = slope(nearest, nearest + side * ANGLE_STEP_RAD)
    return local, nearest - a_t, beyond


class _Evaluator:
    """Generalised aero accelerations y = (Y/mU, Z/mU, L', M/Iy, N') at a stability-axis point."""

    def __init__(self, fdm, trim: Trim):
        self.fdm, self.trim = fdm, trim
        self.r = frames.body_to_stab_matrix(trim.alpha_body_rad)
        self.u = u_bar_fps(trim)

    def __call__(self, p, q, r, alpha, beta, de, da, dr, speed_scale=1.0):
        """``speed_scale``: the airspeed times this at the same angles (the rows stay per m U-bar)."""
        t = self.trim
        state = stab_body_state(t, p, q, r, alpha, beta, t.phi_stab_rad, t.theta_stab_rad)
        if speed_scale != 1.0:
            state = dataclasses.replace(state, u_fps=state.u_fps * speed_scale, v_fps=state.v_fps * speed_scale,
                                        w_fps=state.w_fps * speed_scale)
        jsbsim_fdm.set_state(self.fdm, state, (de, da, dr), t.throttle_cmd_norm)
        fm = jsbsim_fdm.aero_forces_moments(self.fdm)
        m = jsbsim_fdm.mass_slug(self.fdm)
        j_s = frames.inertia_body_to_stab(jsbsim_fdm.inertia_tensor_slugft2(self.fdm), t.alpha_body_rad)
        c = inertia_coefficients(j_s)
        f_s, m_s = self.r @ fm[:3], self.r @ fm[3:]
        return np.array([
            f_s[1] / (m * self.u), f_s[2] / (m * self.u),
            c["c3"] * m_s[0] + c["c4"] * m_s[2], c["c7"] * m_s[1], c["c4"] * m_s[0] + c["c9"] * m_s[2],
        ])


def extract(trim: Trim, state: damage.Damage = damage.INTACT, fdm=None) -> DerivativeSet:
    """Derivative set at ``trim`` for the damage ``state`` (default intact), from the JSBSim
    variant of ``trim.config`` (the airframe both plants fly)."""
    fdm = fdm or jsbsim_fdm.new_fdm(config=trim.config)
    for name, value in state.properties().items():
        fdm[name] = value
    ev = _Evaluator(fdm, trim)
    p0, q0, r0 = trim.rates_stab_rad_s
    x0 = np.array([p0, q0, r0, 0.0, trim.beta_rad, *trim.surfaces_rad])
    steps = np.array([RATE_STEP_RAD_S] * 3 + [ANGLE_STEP_RAD] * 2 + [SURFACE_STEP_RAD] * 3)
    jac = np.zeros((5, 8))
    for i, h in enumerate(steps):
        xp, xm = x0.copy(), x0.copy()
        xp[i] += h
        xm[i] -= h
        jac[:, i] = (ev(*xp) - ev(*xm)) / (2.0 * h)
    y0 = ev(*x0)
    d = dict(zip(VARIABLES, range(8)))
    mode = trim.config.pitch_stiffness
    kink = beyond = None
    c_m_alpha = jac[3, d["alpha"]]  # the M row
    if mode != "secant":
        c_m_alpha, kink, beyond = _pitch_stiffness(ev, x0, trim, mode)
    Y, Z, L, M, N = range(5)

    # propulsion and inertia at trim
    jsbsim_fdm.set_state(fdm, trim.body, trim.surfaces_rad, trim.throttle_cmd_norm)
    jsbsim_fdm.engine_steady_state(fdm)
    prop = jsbsim_fdm.prop_forces_moments(fdm)
    m = jsbsim_fdm.mass_slug(fdm)
    j_s = frames.inertia_body_to_stab(jsbsim_fdm.inertia_tensor_slugft2(fdm), trim.alpha_body_rad)
    c = inertia_coefficients(j_s)
    u = u_bar_fps(trim)
    r_mat = frames.body_to_stab_matrix(trim.alpha_body_rad)
    prop_f_s, prop_m_s = r_mat @ prop[:3], r_mat @ prop[3:]
    c_t = prop[0] / (m * u)
    thrust_z = -c_t * math.sin(trim.alpha_body_rad)
    de_t = trim.elevator_rad
    c_z_alpha, c_z_q, c_z_de = jac[Z, d["alpha"]], jac[Z, d["Q"]], jac[Z, d["de"]]
    # Z/mU at trim (aero + propulsion) = c_z_q q0 + c_z_de de_t + intercept
    z_total = y0[Z] + prop_f_s[2] / (m * u)
    intercept = z_total - c_z_q * q0 - c_z_de * de_t
    alpha0l_stab = -(intercept - thrust_z) / c_z_alpha
    c_m_q, c_m_de = jac[M, d["Q"]], jac[M, d["de"]]
    c_m_0 = y0[M] - c_m_q * q0 - c_m_de * de_t
    # last: the engine's state after these evaluations is not the trim's
    def speed_at(x):
        return (ev(*x, speed_scale=1.0 + SPEED_STEP) - ev(*x, speed_scale=1.0 - SPEED_STEP)) / (
            2.0 * SPEED_STEP * trim.vt_fps)
    speed = speed_at(x0)
    h_speed = np.zeros((5, 8))  # d(speed)/dx: the airspeed derivatives' change with the state (rows Y Z L M N)
    for i, h in enumerate(steps):
        xp, xm = x0.copy(), x0.copy()
        xp[i] += h
        xm[i] -= h
        h_speed[:, i] = (speed_at(xp) - speed_at(xm)) / (2.0 * h)

    return DerivativeSet(
        u_bar_fps=u, g_ft_s2=jsbsim_fdm.gravity_ft_s2(fdm),
        c_y_beta=jac[Y, d["beta"]], c_y_p=jac[Y, d["P"]], c_y_r=jac[Y, d["R"]], c_y_dr=jac[Y, d["dr"]],
        c_z_alpha=c_z_alpha, c_z_q=c_z_q, c_z_alphadot=0.0, c_z_de=c_z_de,
        c_t=c_t, alpha0l_stab_rad=alpha0l_stab, alpha0l_body_rad=alpha0l_stab + trim.alpha_body_rad,
        c_l_beta=jac[L, d["beta"]], c_l_p=jac[L, d["P"]], c_l_r=jac[L, d["R"]],
        c_l_da=jac[L, d["da"]], c_l_dr=jac[L, d["dr"]],
        c_m_0=c_m_0, c_m_alpha=c_m_alpha, c_m_alphadot=0.0, c_m_q=c_m_q, c_m_de=c_m_de,
        c_m_t=-c["c7"] * prop_m_s[1],
        c_n_beta=jac[N, d["beta"]], c_n_p=jac[N, d["P"]], c_n_r=jac[N, d["R"]],
        c_n_da=jac[N, d["da"]], c_n_dr=jac[N, d["dr"]],
        c_l_pq=c["c2"], c_l_qr=c["c1"], c_m_pr=c["c5"], c_m_p2=c["c6"], c_n_pq=c["c8"],
        provenance=Provenance(
            flight_condition=trim.condition.to_dict(), jsbsim_version=jsbsim_fdm.jsbsim_version(),
            rudder_area_fraction=state.rudder, aileron_effectiveness=state.aileron,
            elevator_effectiveness=state.elevator,
            trim_alpha_body_rad=trim.alpha_body_rad,
            steps={"rate_rad_s": RATE_STEP_RAD_S, "angle_rad": ANGLE_STEP_RAD, "surface_rad": SURFACE_STEP_RAD,
                   "pitch_stiffness": mode}),
        alpha_kink_stab_rad=kink, c_m_alpha_beyond=beyond,
        c_y_u=speed[Y], c_z_u=speed[Z], c_l_u=speed[L], c_m_u=speed[M], c_n_u=speed[N],
        speed_state_derivatives=tuple(h_speed[[L, M, N, Z, Y]].ravel()), speed_reference=tuple(x0),
    )
