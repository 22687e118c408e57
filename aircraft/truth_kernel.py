"""The truth plant's RK4 of Eqs. (1)-(7) over a control step, compiled.

One call integrates the 7-state model (X7 = P, Q, R [rad/s], V/U, W/U, theta, phi [rad],
stability axes) through the sub-steps of a held command, with the deflections the actuator
kernel computed for each sub-step (:meth:`aircraft.actuators.Actuators.run`). The same
arithmetic, in the same order, as the Python reference it is tested equal to
(tests/test_plant_kernels.py): :func:`aircraft.reduced_model.derivative7` (and its
:func:`~aircraft.reduced_model.fast_dynamics`) inside the RK4 loop of
:meth:`aircraft.truth_plant.TruthModelPlant.step`, which stays the reference and what the
controller linearizes.

The derivative set goes in as a packed float vector (:func:`pack`, built once per set): the
coefficients by name in COEFFICIENTS, then g/U (1/s), the Z intercept (1/s), the optional
pitch-stiffness kink alpha (rad, NaN when absent), the slope beyond it (1/s^2), and the
exponent 2.0 of cos^2(alpha) in the alpha-dot terms: read at run time so that LLVM calls
``pow`` as CPython's ``x ** 2`` does (a constant exponent is folded into ``x * x``, which differs
from glibc's ``pow`` in the last bit on ~0.1 % of arguments).

``corr`` (7,) is subtracted from every derivative evaluation: the equivalent-disturbance
offset of :mod:`aircraft.atmosphere` held over a sub-step (zeros in still air: x - 0.0 is x).
In turbulence and gusts (:func:`rk4_disturbed_steps`) each sub-step's correction is computed in the
kernel, term by term as :meth:`aircraft.atmosphere.TruthDisturbance.correction` (the reference,
which :meth:`~aircraft.truth_plant.TruthModelPlant.step_reference` flies) from that sub-step's
sample (drawn before the call: the samples do not depend on the state), with numpy's 3x3 and 5x5
products rounded as OpenBLAS rounds them (:mod:`aircraft.compiled`).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from aircraft.compiled import fma, interruptible
from aircraft.derivatives import DerivativeSet

COEFFICIENTS = ("c_l_pq", "c_l_qr", "c_l_p", "c_l_r", "c_l_beta", "c_l_da", "c_l_dr",
                "c_m_pr", "c_m_p2", "c_m_0", "c_m_alpha", "c_m_q", "c_m_de", "c_m_t",
                "c_n_pq", "c_n_p", "c_n_r", "c_n_beta", "c_n_da", "c_n_dr",
                "c_z_q", "c_z_alpha", "c_z_de", "c_y_p", "c_y_r", "c_y_beta", "c_y_dr",
                "c_z_alphadot", "c_m_alphadot")
(L_PQ, L_QR, L_P, L_R, L_BETA, L_DA, L_DR, M_PR, M_P2, M_0, M_ALPHA, M_Q, M_DE, M_T,
 N_PQ, N_P, N_R, N_BETA, N_DA, N_DR, Z_Q, Z_ALPHA, Z_DE, Y_P, Y_R, Y_BETA, Y_DR,
 Z_ALPHADOT, M_ALPHADOT) = range(len(COEFFICIENTS))
G_U, Z_INTERCEPT, KINK, M_ALPHA_BEYOND, TWO = range(len(COEFFICIENTS), len(COEFFICIENTS) + 5)
SPEED_DERIVATIVES = ("c_l_u", "c_m_u", "c_n_u", "c_z_u", "c_y_u")  # atmosphere.speed_derivatives' rows
L_U, M_U, N_U, Z_U, Y_U = range(len(COEFFICIENTS) + 5, len(COEFFICIENTS) + 10)
ALPHA0L, THRUST_Z, U_OVER_G, HAS_SPEED_STATE = range(len(COEFFICIENTS) + 10, len(COEFFICIENTS) + 14)
SPEED_REF = len(COEFFICIENTS) + 14  # 8: DerivativeSet.speed_reference
SPEED_H = SPEED_REF + 8  # 40: DerivativeSet.speed_state_derivatives, row-major
N_PACKED = SPEED_H + 40
N_STATE = 7


def pack(d: DerivativeSet) -> np.ndarray:
    """The derivative set as the kernel's float vector (module docstring; then the airspeed derivatives
    of aircraft.atmosphere.speed_derivatives, 0 where the set has none, the load-factor constants, and
    speed_derivatives_at's flag, reference (8) and H (40), zeros without them)."""
    kink = d.alpha_kink_stab_rad
    tail = (d.g_ft_s2 / d.u_bar_fps, d.z_intercept_1_s, math.nan if kink is None else kink,
            math.nan if kink is None else d.c_m_alpha_beyond, 2.0)
    speed = tuple(float(getattr(d, name) or 0.0) for name in SPEED_DERIVATIVES)
    load = (d.alpha0l_stab_rad, d.z_intercept_1_s + d.c_z_alpha * d.alpha0l_stab_rad,  # atmosphere.thrust_z_1_s
            d.u_bar_fps / d.g_ft_s2)
    has = d.speed_state_derivatives is not None and d.speed_reference is not None
    state = (1.0 if has else 0.0,) + (tuple(d.speed_reference) + tuple(d.speed_state_derivatives) if has else (0.0,) * 48)
    return np.array([float(getattr(d, name)) for name in COEFFICIENTS] + list(tail) + list(speed) + list(load)
                    + list(state))


@njit(cache=True)
def _derivative7(k, x, de, da, dr, corr, out):
    """out = dX7/dt - corr at x for the surfaces (de, da, dr) rad (reduced_model.derivative7)."""
    p, q, r, v_u, w_u, theta, phi = x[0], x[1], x[2], x[3], x[4], x[5], x[6]
    alpha, beta = math.atan(w_u), math.atan(v_u)
    # reduced_model.fast_dynamics, term by term in its order
    g_u = k[G_U]
    ct = math.cos(theta)
    cp, sp = math.cos(phi), math.sin(phi)
    m_alpha = k[M_ALPHA] * alpha  # DerivativeSet.pitch_moment_alpha
    kink = k[KINK]
    if not math.isnan(kink):
        beyond = alpha - kink
        if (kink >= 0.0 and beyond > 0.0) or (kink < 0.0 and beyond < 0.0):
            m_alpha += (k[M_ALPHA_BEYOND] - k[M_ALPHA]) * beyond
    p_dot = k[L_PQ] * p * q + k[L_QR] * q * r + k[L_P] * p + k[L_R] * r + k[L_BETA] * beta \
        + k[L_DA] * da + k[L_DR] * dr
    q_dot = k[M_PR] * p * r + k[M_P2] * (r * r - p * p) + k[M_0] + m_alpha + k[M_Q] * q \
        + k[M_DE] * de - k[M_T]
    r_dot = k[N_PQ] * p * q - k[L_PQ] * q * r + k[N_P] * p + k[N_R] * r + k[N_BETA] * beta \
        + k[N_DA] * da + k[N_DR] * dr
    w_dot = (1.0 + k[Z_Q]) * q - math.tan(beta) * p + g_u * cp * ct + k[Z_INTERCEPT] \
        + k[Z_ALPHA] * alpha + k[Z_DE] * de
    v_dot = math.tan(alpha) * p + (k[Y_R] - 1.0) * r + g_u * sp * ct + k[Y_P] * p + k[Y_BETA] * beta \
        + k[Y_DR] * dr
    if k[Z_ALPHADOT] != 0.0 or k[M_ALPHADOT] != 0.0:
        c2 = math.cos(alpha) ** k[TWO]
        w_dot = w_dot / (1.0 - k[Z_ALPHADOT] * c2)
        q_dot = q_dot + k[M_ALPHADOT] * c2 * w_dot
    theta_dot = q * cp - r * sp
    phi_dot = p + (q * sp + r * cp) * math.tan(theta)
    out[0] = p_dot - corr[0]
    out[1] = q_dot - corr[1]
    out[2] = r_dot - corr[2]
    out[3] = v_dot - corr[3]
    out[4] = w_dot - corr[4]
    out[5] = theta_dot - corr[5]
    out[6] = phi_dot - corr[6]


@njit(cache=True)
def _substep(k, xc, u0, mids, ends, i, h, corr, k1, k2, k3, k4, xs):
    """One RK4 sub-step of h from xc (in place) with the deflections u0 (start), mids[i], ends[i]
    and the held correction corr; True when the result is finite (TruthModelPlant.step_reference)."""
    half = 0.5 * h
    sixth = h / 6.0
    _derivative7(k, xc, u0[0], u0[1], u0[2], corr, k1)
    for j in range(N_STATE):
        xs[j] = xc[j] + half * k1[j]
    _derivative7(k, xs, mids[i, 0], mids[i, 1], mids[i, 2], corr, k2)
    for j in range(N_STATE):
        xs[j] = xc[j] + half * k2[j]
    _derivative7(k, xs, mids[i, 0], mids[i, 1], mids[i, 2], corr, k3)
    for j in range(N_STATE):
        xs[j] = xc[j] + h * k3[j]
    _derivative7(k, xs, ends[i, 0], ends[i, 1], ends[i, 2], corr, k4)
    finite = True
    for j in range(N_STATE):
        xc[j] = xc[j] + sixth * (k1[j] + 2.0 * k2[j] + 2.0 * k3[j] + k4[j])
        if not math.isfinite(xc[j]):
            finite = False
    return finite


@njit(cache=True)
def _rk4(k, x, start, mids, ends, h, corr):
    """(X7 after each sub-step (n, 7), index of the first sub-step whose result is not finite or -1;
    the rows after that one are not computed).

    x (7,) the state; start (3,) the deflections (rad) before the first sub-step; mids, ends
    (n, 3) the deflections at each sub-step's midpoint and end (rad); h (s) the sub-step.
    Every sub-step's state comes out so that what is integrated beside the model from it (the
    trajectory, say) can be, without another call per sub-step."""
    n = ends.shape[0]
    k1, k2, k3, k4 = np.empty(N_STATE), np.empty(N_STATE), np.empty(N_STATE), np.empty(N_STATE)
    xs = np.empty(N_STATE)
    out = np.empty((n, N_STATE))
    xc = x.copy()
    u0 = start.copy()
    for i in range(n):
        finite = _substep(k, xc, u0, mids, ends, i, h, corr, k1, k2, k3, k4, xs)
        out[i, :] = xc
        if not finite:
            return out, i
        for j in range(3):
            u0[j] = ends[i, j]
    return out, -1


@njit(cache=True)
def _gemv3(a0, a1, a2, x0, x1, x2):
    """A row of a 3x3 @ 3 numpy product as OpenBLAS's dgemv rounds it (aircraft.compiled)."""
    return fma(a2, x2, fma(a0, x0, a1 * x1))


@njit(cache=True)
def _gemv5(a0, a1, a2, a3, a4, x0, x1, x2, x3, x4):
    """A row of a 5x5 @ 5 numpy product as OpenBLAS's dgemv rounds it (aircraft.compiled)."""
    return fma(a4, x4, (a0 * x0 + a2 * x2) + (a1 * x1 + a3 * x3))


@njit(cache=True)
def _wind_in_stab(x, psi, wind, rates):
    """(wx, wy, wz ft/s, pt, qt, rt rad/s): the sample in the stability frame of X7 = x at heading psi,
    frames.dcm_ned_to_body(phi, theta, psi) @ wind and @ rates as numpy rounds them."""
    theta, phi = x[5], x[6]
    cph, sph = math.cos(phi), math.sin(phi)
    cth, sth = math.cos(theta), math.sin(theta)
    cps, sps = math.cos(psi), math.sin(psi)
    c00, c01, c02 = cth * cps, cth * sps, -sth
    c10, c11, c12 = sph * sth * cps - cph * sps, sph * sth * sps + cph * cps, sph * cth
    c20, c21, c22 = cph * sth * cps + sph * sps, cph * sth * sps - sph * cps, cph * cth
    return (_gemv3(c00, c01, c02, wind[0], wind[1], wind[2]), _gemv3(c10, c11, c12, wind[0], wind[1], wind[2]),
            _gemv3(c20, c21, c22, wind[0], wind[1], wind[2]), _gemv3(c00, c01, c02, rates[0], rates[1], rates[2]),
            _gemv3(c10, c11, c12, rates[0], rates[1], rates[2]), _gemv3(c20, c21, c22, rates[0], rates[1], rates[2]))


@njit(cache=True)
def _speed_derivatives_at(k, p_air, q_air, r_air, alpha_air, beta_air, s, du):
    """du (5) = aircraft.atmosphere.speed_derivatives_at(d, x_air, s), term by term."""
    du[0], du[1], du[2], du[3], du[4] = k[L_U], k[M_U], k[N_U], k[Z_U], k[Y_U]
    if k[HAS_SPEED_STATE] == 0.0:
        return
    x = (p_air, q_air, r_air, alpha_air, beta_air, s[0], s[1], s[2])
    for i in range(5):
        acc = 0.0
        for j in range(8):
            acc += k[SPEED_H + 8 * i + j] * (x[j] - k[SPEED_REF + j])
        du[i] = du[i] + acc


@njit(cache=True)
def _air_outputs(k, x, psi, wind, rates, u, s):
    """What TruthModelPlant.state reports in turbulence: (alpha_air, beta_air [rad], airspeed change
    [ft/s], nz [g]) as alpha - offset[3], beta - offset[4], air_relative's dv and load_factor_g
    (aircraft.atmosphere.TruthDisturbance) compute them; s: the surfaces (rad)."""
    p, q, r, v_u, w_u = x[0], x[1], x[2], x[3], x[4]
    wx, wy, wz, pt, qt, rt = _wind_in_stab(x, psi, wind, rates)
    alpha, beta = math.atan(w_u), math.atan(v_u)
    off3 = alpha - math.atan2(w_u * u - wz, u - wx)  # offset()
    off4 = beta - math.atan2(v_u * u - wy, u - wx)
    ax, ay, az = u - wx, v_u * u - wy, w_u * u - wz  # air_relative()
    dv = math.sqrt(ax * ax + ay * ay + az * az) - u * math.sqrt(1.0 + v_u * v_u + w_u * w_u)
    alpha_air, q_air = math.atan2(az, ax), q - qt
    z = k[Z_ALPHA] * (alpha_air - k[ALPHA0L]) + k[Z_Q] * q_air + k[Z_DE] * s[0]  # aero_terms()[3]
    du = np.empty(5)
    _speed_derivatives_at(k, p - pt, q_air, r - rt, alpha_air, math.atan2(ay, ax), s, du)
    z = z + du[3] * dv + k[THRUST_Z]
    return alpha - off3, beta - off4, dv, -k[U_OVER_G] * z


@njit(cache=True)
def _correction(k, x, psi, wind, rates, u, s, du, out):
    """out = TruthDisturbance.correction(d, x, psi, s) for the held sample: wind (NED, ft/s) and rate
    gusts (NED axes, rad/s) at heading psi (rad), surfaces s (rad); u = U-bar (ft/s), du scratch (5). Term by term as aircraft.atmosphere (air_relative, aero_matrix,
    speed_derivatives_at) and frames.dcm_ned_to_body."""
    p, q, r, v_u, w_u = x[0], x[1], x[2], x[3], x[4]
    wx, wy, wz, pt, qt, rt = _wind_in_stab(x, psi, wind, rates)
    ax, ay, az = u - wx, v_u * u - wy, w_u * u - wz
    e0, e1, e2 = p - (p - pt), q - (q - qt), r - (r - rt)  # fast - x_air
    e3 = math.atan(w_u) - math.atan2(az, ax)
    e4 = math.atan(v_u) - math.atan2(ay, ax)
    dv = math.sqrt(ax * ax + ay * ay + az * az) - u * math.sqrt(1.0 + v_u * v_u + w_u * w_u)
    _speed_derivatives_at(k, p - pt, q - qt, r - rt, math.atan2(az, ax), math.atan2(ay, ax), s, du)
    out[0] = _gemv5(k[L_P], 0.0, k[L_R], 0.0, k[L_BETA], e0, e1, e2, e3, e4) - du[0] * dv
    out[1] = _gemv5(0.0, k[M_Q], 0.0, k[M_ALPHA], 0.0, e0, e1, e2, e3, e4) - du[1] * dv
    out[2] = _gemv5(k[N_P], 0.0, k[N_R], 0.0, k[N_BETA], e0, e1, e2, e3, e4) - du[2] * dv
    out[4] = _gemv5(0.0, k[Z_Q], 0.0, k[Z_ALPHA], 0.0, e0, e1, e2, e3, e4) - du[3] * dv
    out[3] = _gemv5(k[Y_P], 0.0, k[Y_R], 0.0, k[Y_BETA], e0, e1, e2, e3, e4) - du[4] * dv
    out[5] = 0.0
    out[6] = 0.0


@njit(cache=True)
def _rk4_disturbed(k, x, start, mids, ends, h, winds, rates, u, psi):
    """(X7 after each sub-step (n, 7), index of the first non-finite sub-step or -1, heading psi after)
    in turbulence and gusts: each sub-step's correction from its sample (winds, rates (n, 3): NED ft/s
    and rad/s) at the state, surfaces and heading it starts from, held over it; psi (rad) advanced from
    the start state's rates, as TruthModelPlant.step_reference does."""
    n = ends.shape[0]
    k1, k2, k3, k4 = np.empty(N_STATE), np.empty(N_STATE), np.empty(N_STATE), np.empty(N_STATE)
    xs, corr, du = np.empty(N_STATE), np.empty(N_STATE), np.empty(5)
    out = np.empty((n, N_STATE))
    xc = x.copy()
    u0 = start.copy()
    for i in range(n):
        _correction(k, xc, psi, winds[i], rates[i], u, u0, du, corr)
        q0, r0, th0, ph0 = xc[1], xc[2], xc[5], xc[6]
        finite = _substep(k, xc, u0, mids, ends, i, h, corr, k1, k2, k3, k4, xs)
        out[i, :] = xc
        psi += h * (q0 * math.sin(ph0) + r0 * math.cos(ph0)) / math.cos(th0)
        if not finite:
            return out, i, psi
        for j in range(3):
            u0[j] = ends[i, j]
    return out, -1, psi


rk4_steps = interruptible(_rk4)
rk4_disturbed_steps = interruptible(_rk4_disturbed)
air_outputs = interruptible(_air_outputs)


def warm_up() -> None:
    """Compile (or load from numba's cache) the kernel now, not in the first control step."""
    k = np.zeros(N_PACKED)
    k[KINK] = math.nan
    _rk4(k, np.zeros(N_STATE), np.zeros(3), np.zeros((1, 3)), np.zeros((1, 3)), 0.0025, np.zeros(N_STATE))
    _rk4_disturbed(k, np.zeros(N_STATE), np.zeros(3), np.zeros((1, 3)), np.zeros((1, 3)), 0.0025, np.zeros((1, 3)),
                   np.zeros((1, 3)), 800.0, 0.0)
    _air_outputs(k, np.zeros(N_STATE), 0.0, np.zeros(3), np.zeros(3), 800.0, np.zeros(3))
