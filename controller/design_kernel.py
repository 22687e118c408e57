"""The control step's design model in one compiled call: pointwise linearization (paper Sec. III)
and zero-order-hold discretization with the actuators (Sec. IV A).

The same equations as the Python references it is tested equal to (tests/test_design_kernel.py):
:func:`controller.linearization.linearize` (A = d f11/d X1, B1, c = f11 + f12 - A X1 from
:mod:`aircraft.reduced_model`) and :func:`controller.design_model.discretize` (e^(big dt) of the
12x12 augmented matrix, the compiled expm of controller.matrix_kernels). Those references stay what the
truth plant integrates, what analysis and identification use, and what this is checked against;
this copy exists because in Python the two calls cost ~24 us of the ~130 us control step (attribute
look-ups, small-array building) and here ~7 us.

The derivative set goes in as a packed float vector (:func:`pack`, built once per set): the
coefficients by name in COEFFICIENTS, then g/U (1/s), the Z intercept (1/s), the optional
pitch-stiffness kink alpha (rad, NaN when absent) and the slope beyond it (1/s^2).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from aircraft.derivatives import DerivativeSet
from controller.compiled import interruptible
from controller.design_model import N_ACT, N_FAST, N_XI, DiscreteModel
from controller.linearization import Linearization
from controller.matrix_kernels import expm

COEFFICIENTS = ("c_l_pq", "c_l_qr", "c_l_p", "c_l_r", "c_l_beta", "c_l_da", "c_l_dr",
                "c_m_pr", "c_m_p2", "c_m_0", "c_m_alpha", "c_m_q", "c_m_de", "c_m_t",
                "c_n_pq", "c_n_p", "c_n_r", "c_n_beta", "c_n_da", "c_n_dr",
                "c_z_q", "c_z_alpha", "c_z_de", "c_y_p", "c_y_r", "c_y_beta", "c_y_dr")
(L_PQ, L_QR, L_P, L_R, L_BETA, L_DA, L_DR, M_PR, M_P2, M_0, M_ALPHA, M_Q, M_DE, M_T,
 N_PQ, N_P, N_R, N_BETA, N_DA, N_DR, Z_Q, Z_ALPHA, Z_DE, Y_P, Y_R, Y_BETA, Y_DR) = range(len(COEFFICIENTS))
G_U, Z_INTERCEPT, KINK, M_ALPHA_BEYOND = range(len(COEFFICIENTS), len(COEFFICIENTS) + 4)
N_PACKED = len(COEFFICIENTS) + 4


def pack(d: DerivativeSet) -> np.ndarray:
    """The derivative set as the kernel's float vector (module docstring)."""
    kink = d.alpha_kink_stab_rad
    tail = (d.g_ft_s2 / d.u_bar_fps, d.z_intercept_1_s, math.nan if kink is None else kink,
            math.nan if kink is None else d.c_m_alpha_beyond)
    return np.array([getattr(d, name) for name in COEFFICIENTS] + list(tail))


@njit(cache=True)
def _model_at(k, p, q, r, alpha, beta, theta, phi, tau, dt):
    """(A 5x5, B 5x3, c 5, Ad 8x8, Bd 8x3, cd 8) at X1 = (p, q, r [rad/s], alpha, beta [rad]),
    theta, phi (rad) frozen; tau (3,) actuator time constants (s), dt (s)."""
    kink = k[KINK]
    m_alpha = k[M_ALPHA] * alpha  # aircraft.derivatives: pitch_moment_alpha, pitch_stiffness_at
    slope = k[M_ALPHA]
    if not math.isnan(kink):
        beyond = alpha - kink
        if (kink >= 0.0 and beyond > 0.0) or (kink < 0.0 and beyond < 0.0):
            m_alpha += (k[M_ALPHA_BEYOND] - k[M_ALPHA]) * beyond
            slope = k[M_ALPHA_BEYOND]
    sec2a = 1.0 / math.cos(alpha) ** 2
    sec2b = 1.0 / math.cos(beta) ** 2
    ta, tb = math.tan(alpha), math.tan(beta)
    a = np.zeros((N_FAST, N_FAST))  # controller.linearization.jacobian_fast
    a[0, 0] = k[L_PQ] * q + k[L_P]
    a[0, 1] = k[L_PQ] * p + k[L_QR] * r
    a[0, 2] = k[L_QR] * q + k[L_R]
    a[0, 4] = k[L_BETA]
    a[1, 0] = k[M_PR] * r - 2.0 * k[M_P2] * p
    a[1, 1] = k[M_Q]
    a[1, 2] = k[M_PR] * p + 2.0 * k[M_P2] * r
    a[1, 3] = slope
    a[2, 0] = k[N_PQ] * q + k[N_P]
    a[2, 1] = k[N_PQ] * p - k[L_PQ] * r
    a[2, 2] = k[N_R] - k[L_PQ] * q
    a[2, 4] = k[N_BETA]
    a[3, 0] = -tb
    a[3, 1] = 1.0 + k[Z_Q]
    a[3, 3] = k[Z_ALPHA]
    a[3, 4] = -p * sec2b
    a[4, 0] = ta + k[Y_P]
    a[4, 2] = k[Y_R] - 1.0
    a[4, 3] = p * sec2a
    a[4, 4] = k[Y_BETA]
    b = np.zeros((N_FAST, N_ACT))  # aircraft.reduced_model.control_matrix
    b[0, 1], b[0, 2] = k[L_DA], k[L_DR]
    b[1, 0] = k[M_DE]
    b[2, 1], b[2, 2] = k[N_DA], k[N_DR]
    b[3, 0] = k[Z_DE]
    b[4, 2] = k[Y_DR]
    ct, cp, sp = math.cos(theta), math.cos(phi), math.sin(phi)
    f0 = np.empty(N_FAST)  # aircraft.reduced_model.fast_dynamics with the surfaces at zero
    f0[0] = k[L_PQ] * p * q + k[L_QR] * q * r + k[L_P] * p + k[L_R] * r + k[L_BETA] * beta
    f0[1] = k[M_PR] * p * r + k[M_P2] * (r * r - p * p) + k[M_0] + m_alpha + k[M_Q] * q - k[M_T]
    f0[2] = k[N_PQ] * p * q - k[L_PQ] * q * r + k[N_P] * p + k[N_R] * r + k[N_BETA] * beta
    f0[3] = (1.0 + k[Z_Q]) * q - tb * p + k[G_U] * cp * ct + k[Z_INTERCEPT] + k[Z_ALPHA] * alpha
    f0[4] = ta * p + (k[Y_R] - 1.0) * r + k[G_U] * sp * ct + k[Y_P] * p + k[Y_BETA] * beta
    x = (p, q, r, alpha, beta)
    c = np.empty(N_FAST)
    for i in range(N_FAST):
        acc = 0.0
        for j in range(N_FAST):
            acc += a[i, j] * x[j]
        c[i] = f0[i] - acc
    big = np.zeros((N_XI + N_ACT + 1, N_XI + N_ACT + 1))  # controller.design_model.discretize
    for i in range(N_FAST):
        for j in range(N_FAST):
            big[i, j] = a[i, j] * dt
        for j in range(N_ACT):
            big[i, N_FAST + j] = b[i, j] * dt
        big[i, N_XI + N_ACT] = c[i] * dt
    for i in range(N_ACT):
        big[N_FAST + i, N_FAST + i] = -dt / tau[i]
        big[N_FAST + i, N_XI + i] = dt / tau[i]
    e = expm(big)
    return a, b, c, e[:N_XI, :N_XI].copy(), e[:N_XI, N_XI:N_XI + N_ACT].copy(), e[:N_XI, N_XI + N_ACT].copy()


_model_checked = interruptible(_model_at)


def design_model_at(packed: np.ndarray, x_fast, theta_rad: float, phi_rad: float, tau_s: np.ndarray,
                    dt_s: float) -> tuple[Linearization, DiscreteModel]:
    """(linearization, discrete model) about X1 = x_fast (P, Q, R [rad/s], alpha, beta [rad]),
    theta and phi (rad) frozen, for the packed derivative set (:func:`pack`), actuator time
    constants tau_s (3,) (s) and period dt_s (s)."""
    p, q, r, alpha, beta = x_fast
    a, b, c, ad, bd, cd = _model_checked(packed, p, q, r, alpha, beta, theta_rad, phi_rad, tau_s, dt_s)
    return Linearization(a=a, b=b, c=c), DiscreteModel(ad=ad, bd=bd, cd=cd, dt_s=dt_s)


_warmed = False  # set once the kernels are compiled or loaded in this process (forked workers inherit it)


def warm_up() -> None:
    """Compile (or load from numba's cache) the kernel now, not in the first control step."""
    global _warmed
    if _warmed:
        return
    _model_at(np.zeros(N_PACKED), 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, np.ones(N_ACT), 0.01)
    _warmed = True
