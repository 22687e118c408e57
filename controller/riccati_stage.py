"""The horizon problem's stage matrices for controller.riccati (its module docstring gives the problem):
the residual rows M_x, M_u, m_c of one stage from the design model, and the check of the zero-order-hold
structure the recursion relies on. Units: rad, rad/s, s."""

from __future__ import annotations

import numpy as np
from numba import njit

from controller.matrix_kernels import mm

N_FAST, N_ACT, N_XI, N_Z = 5, 3, 8, 3
N_X = N_XI + N_Z
N_RES = 14
TRACKED = (0, 3, 4)  # P, alpha, beta in xi


@njit(cache=True)
def _check_zoh(ad, bd, cd):
    """Raise unless (Ad, Bd, cd) have the zero-order-hold structure of first-order actuators that
    the recursion uses: actuator rows of Ad zero but the diagonal, of Bd diagonal, of cd zero
    (exact zeros: controller.design_model builds them so; measured exact over 20,000 random models)."""
    for i in range(N_ACT):
        row = N_FAST + i
        for j in range(N_XI):
            if j != row and ad[row, j] != 0.0:
                raise ValueError("Ad's actuator rows are not those of first-order actuators")
        for j in range(N_ACT):
            if j != i and bd[row, j] != 0.0:
                raise ValueError("Bd's actuator rows are not those of first-order actuators")
        if cd[row] != 0.0:
            raise ValueError("cd has a non-zero actuator row")


@njit(cache=True)
def _stage_matrices(ad, bd, cd, a_fast, b_fast, c, dt):
    """M_x (14x11), M_u (14x3) and m_c (14,) = out_next phi_c + [0; 0; 0; c], phi_c = [cd; -dt C cd]
    the part of phi_k that does not depend on k (out_next: the residual rows as functions of
    x_{k+1})."""
    phi = np.zeros((N_X, N_X))
    gam = np.zeros((N_X, N_ACT))
    phi[:N_XI, :N_XI] = ad
    gam[:N_XI, :] = bd
    phi_c = np.zeros(N_X)
    phi_c[:N_XI] = cd
    for i in range(N_Z):
        t = TRACKED[i]
        phi[N_XI + i, N_XI + i] = 1.0
        for j in range(N_XI):
            phi[N_XI + i, j] = -dt * ad[t, j]
        for j in range(N_ACT):
            gam[N_XI + i, j] = -dt * bd[t, j]
        phi_c[N_XI + i] = -dt * cd[t]
    out = np.zeros((N_RES, N_X))
    for i in range(N_Z):
        out[i, TRACKED[i]] = 1.0
        out[3 + i, N_XI + i] = 1.0
        out[6 + i, N_FAST + i] = 1.0
    out[9:14, :N_FAST] = a_fast
    out[9:14, N_FAST:N_XI] = b_fast
    m_x = np.zeros((N_RES, N_X))
    m_u = np.zeros((N_RES, N_ACT))
    mm(out, phi, m_x, 1.0, 0.0)
    mm(out, gam, m_u, 1.0, 0.0)
    for i in range(N_ACT):
        m_x[6 + i, N_FAST + i] -= 1.0  # increments: delta_{k+1} - delta_k
    m_c = np.zeros(N_RES)
    for i in range(N_RES):
        for j in range(N_X):
            m_c[i] += out[i, j] * phi_c[j]
    m_c[9:14] += c
    return m_x, m_u, phi_c, m_c
