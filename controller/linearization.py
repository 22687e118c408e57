"""Pointwise linearization of the fast dynamics in total variables (paper Sec. III).

X1_dot = A X1 + B U + c over the horizon, with A = df11/dX1 at the current
(non-equilibrium) X1, theta and phi frozen, and c = f11(X10) + f12(X20) - A X10.
A is the exact Jacobian of :func:`aircraft.reduced_model.fast_dynamics`; the paper's
printed A is its small-angle form (V0/U for tan(beta0), -P0 for -P0 sec^2(beta0),
P0 for P0 sec^2(alpha0)), equal to it to second order in alpha and beta.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from aircraft import reduced_model
from aircraft.derivatives import DerivativeSet


@dataclass(frozen=True)
class Linearization:
    """A (5x5, 1/s), B (5x3, per rad), c (5,): rows (P_dot, Q_dot, R_dot [rad/s^2], alpha_dot, beta_dot [rad/s])."""

    a: np.ndarray
    b: np.ndarray
    c: np.ndarray


def jacobian_fast(d: DerivativeSet, x_fast) -> np.ndarray:
    """A = d f11 / d X1 at X1 = (P, Q, R, alpha, beta) (rad/s, rad)."""
    p, q, r, alpha, beta = x_fast
    sec2a = 1.0 / math.cos(alpha) ** 2
    sec2b = 1.0 / math.cos(beta) ** 2
    return np.array([
        [d.c_l_pq * q + d.c_l_p, d.c_l_pq * p + d.c_l_qr * r, d.c_l_qr * q + d.c_l_r, 0.0, d.c_l_beta],
        [d.c_m_pr * r - 2.0 * d.c_m_p2 * p, d.c_m_q, d.c_m_pr * p + 2.0 * d.c_m_p2 * r, d.pitch_stiffness_at(alpha),
         0.0],
        [d.c_n_pq * q + d.c_n_p, d.c_n_pq * p - d.c_l_pq * r, d.c_n_r - d.c_l_pq * q, 0.0, d.c_n_beta],
        [-math.tan(beta), 1.0 + d.c_z_q, 0.0, d.c_z_alpha, -p * sec2b],
        [math.tan(alpha) + d.c_y_p, 0.0, d.c_y_r - 1.0, p * sec2a, d.c_y_beta],
    ])


def linearize(d: DerivativeSet, x_fast, theta_rad: float, phi_rad: float) -> Linearization:
    """Pointwise linearization about the current state (total variables)."""
    x0 = np.asarray(x_fast, dtype=float)
    a = jacobian_fast(d, x0)
    f0 = reduced_model.fast_dynamics(d, x0, theta_rad, phi_rad, (0.0, 0.0, 0.0))
    return Linearization(a=a, b=reduced_model.control_matrix(d), c=f0 - a @ x0)
