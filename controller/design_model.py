"""Discrete design model: fast dynamics + first-order actuators (paper Sec. IV A).

Continuous 8-state model xi = (P, Q, R, alpha, beta, de, da, dr):
    xi_dot = [[A, B], [0, -1/tau]] xi + [[0], [1/tau]] u + [[c], [0]]
with u the actuator commands (rad). Discretized by zero-order hold at dt: the
matrix exponential of the augmented [[Ac, Bc, cc], [0, 0, 0]] (the intercept is a
constant input), giving xi_{k+1} = Ad xi_k + Bd u_k + cd. The exponential is the compiled
Pade / scaling-and-squaring one of controller.matrix_kernels (equal to scipy.linalg.expm to rounding).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from controller.linearization import Linearization
from controller.matrix_kernels import expm_checked as expm

N_FAST = 5
N_ACT = 3
N_XI = N_FAST + N_ACT


@dataclass(frozen=True)
class DiscreteModel:
    """xi_{k+1} = ad @ xi_k + bd @ u_k + cd (8x8, 8x3, 8), at period dt_s."""

    ad: np.ndarray
    bd: np.ndarray
    cd: np.ndarray
    dt_s: float


def continuous_augmented(lin: Linearization, tau_s) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(Ac 8x8, Bc 8x3, cc 8) of the fast dynamics with first-order actuators."""
    inv_tau = 1.0 / np.asarray(tau_s, dtype=float)
    ac = np.zeros((N_XI, N_XI))
    ac[:N_FAST, :N_FAST] = lin.a
    ac[:N_FAST, N_FAST:] = lin.b
    ac[N_FAST:, N_FAST:] = -np.diag(inv_tau)
    bc = np.zeros((N_XI, N_ACT))
    bc[N_FAST:, :] = np.diag(inv_tau)
    cc = np.zeros(N_XI)
    cc[:N_FAST] = lin.c
    return ac, bc, cc


def discretize(lin: Linearization, tau_s, dt_s: float) -> DiscreteModel:
    """Zero-order-hold discretization of the augmented model (exact for held u and c):
    e^(big dt), big = [[Ac, Bc, cc], [0, 0, 0]] (12x12), filled directly (the hot path)."""
    big = np.zeros((N_XI + N_ACT + 1, N_XI + N_ACT + 1))
    big[:N_FAST, :N_FAST] = lin.a
    big[:N_FAST, N_FAST:N_XI] = lin.b
    big[:N_FAST, -1] = lin.c
    for i, tau in enumerate(tau_s):
        big[N_FAST + i, N_FAST + i] = -1.0 / tau
        big[N_FAST + i, N_XI + i] = 1.0 / tau
    big *= dt_s
    e = expm(big)
    return DiscreteModel(ad=np.ascontiguousarray(e[:N_XI, :N_XI]), bd=np.ascontiguousarray(e[:N_XI, N_XI:N_XI + N_ACT]),
                         cd=np.ascontiguousarray(e[:N_XI, -1]), dt_s=dt_s)


def affine_input_map(lin: Linearization, tau_s, dt_s: float) -> np.ndarray:
    """Gc (8x5): the zero-order hold of a constant affine term, cd = Gc @ c for the model of ``lin``'s
    A, B with any c (5,) (exact: cd is linear in c, Gc = int_0^dt e^(Ac s) ds [I5; 0]), from the
    exponential of [[Ac, E], [0, 0]] dt, E = [I5; 0] (8x5). For designs whose A, B stay fixed while c
    moves (controller.law, "frozen-jacobian")."""
    n = N_XI + N_FAST
    big = np.zeros((n, n))
    big[:N_FAST, :N_FAST] = lin.a
    big[:N_FAST, N_FAST:N_XI] = lin.b
    big[:N_FAST, N_XI:] = np.eye(N_FAST)
    for i, tau in enumerate(tau_s):
        big[N_FAST + i, N_FAST + i] = -1.0 / tau
    e = expm(big * dt_s)
    return np.ascontiguousarray(e[:N_XI, N_XI:])
