"""Terminal weight from the infinite-horizon problem of the current design model (beyond the paper).

For k >= N the horizon's stage cost, in the state x_k = (xi_k, z_k) (11) and the input u_k,
for the reference held at r_N, about the equilibrium x_ss of the design model (xi_ss with
[A B] xi_ss + c = 0 and C xi_ss = r_N, u_ss = delta_ss, z_ss = 0, where every stage term of
controller.lq is zero):

    x_{k+1} = Phi x_k + Gamma u_k,   Phi = [[Ad, 0], [-dt C Ad, I]],   Gamma = [[Bd], [-dt C Bd]]
    l(x_k, u_k) = |W (M_x x_k + M_u u_k)|^2    (tracking, integrals, accelerations of x_{k+1};
                                               increments delta_{k+1} - delta_k)

whose infinite-horizon cost-to-go is (x - x_ss)' P (x - x_ss), P the stabilizing solution of the
discrete algebraic Riccati equation with cross term S = M_x' W M_u (scipy.linalg.solve_discrete_are).
Adding it to the N-step cost makes the receding-horizon first move the infinite-horizon optimal
one for the frozen design model (principle of optimality), tested in tests/test_terminal_cost.py.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit
from scipy.linalg import solve_discrete_are

from controller.compiled import interruptible
from controller.design_model import N_ACT, N_FAST, N_XI, DiscreteModel
from controller.linearization import Linearization
from controller.matrix_kernels import lu_solve, mm, mtm

TRACKED_ROWS = (0, 3, 4)  # P, alpha, beta in xi
N_Z = 3
N_X = N_XI + N_Z  # (xi, z)


class TerminalCostError(RuntimeError):
    """No stabilizing DARE solution or no equilibrium of the design model."""


@dataclass(frozen=True)
class InfiniteHorizonProblem:
    """phi (11x11), gamma (11x3), q (11x11), r (3x3), s (11x3) of the module docstring."""

    phi: np.ndarray
    gamma: np.ndarray
    q: np.ndarray
    r: np.ndarray
    s: np.ndarray

    def gain(self, p: np.ndarray) -> np.ndarray:
        """u = K x, the optimal feedback for cost-to-go x' P x: K = -(R + G'PG)^-1 (G'P Phi + S')."""
        g = self.gamma
        return -np.linalg.solve(self.r + g.T @ p @ g, g.T @ p @ self.phi + self.s.T)

    def riccati_step(self, p: np.ndarray) -> np.ndarray:
        """One step of the Riccati difference equation: the cost-to-go one stage longer."""
        g, phi = self.gamma, self.phi
        k = self.gain(p)
        return self.q + phi.T @ p @ phi + (phi.T @ p @ g + self.s) @ k


def selection_c() -> np.ndarray:
    c = np.zeros((3, N_XI))
    c[[0, 1, 2], list(TRACKED_ROWS)] = 1.0
    return c


def infinite_horizon_problem(model: DiscreteModel, lin: Linearization, stage_weights: np.ndarray,
                             dt_s: float) -> InfiniteHorizonProblem:
    """stage_weights (14,): squared weights of the residual rows in the order tracked (3), integrals
    (3), increments (3), accelerations (5), as in controller.lq."""
    c = selection_c()
    phi = np.zeros((N_X, N_X))
    phi[:N_XI, :N_XI] = model.ad
    phi[N_XI:, :N_XI] = -dt_s * c @ model.ad
    phi[N_XI:, N_XI:] = np.eye(N_Z)
    gamma = np.vstack([model.bd, -dt_s * c @ model.bd])
    out_next = np.zeros((14, N_X))  # residual rows as functions of x_{k+1}
    out_next[0:3, :N_XI] = c
    out_next[3:6, N_XI:] = np.eye(N_Z)
    out_next[6:9, N_FAST:N_XI] = np.eye(N_ACT)
    out_next[9:14, :N_XI] = np.hstack([lin.a, lin.b])
    m_x = out_next @ phi
    m_x[6:9, N_FAST:N_XI] -= np.eye(N_ACT)  # increments: delta_{k+1} - delta_k
    m_u = out_next @ gamma
    w = np.asarray(stage_weights, dtype=float)
    q = m_x.T @ (w[:, None] * m_x)
    r = m_u.T @ (w[:, None] * m_u)
    s = m_x.T @ (w[:, None] * m_u)
    return InfiniteHorizonProblem(phi, gamma, 0.5 * (q + q.T), 0.5 * (r + r.T), s)


def dare_weight(problem: InfiniteHorizonProblem) -> np.ndarray:
    """The stabilizing DARE solution P (11x11) of ``problem``."""
    try:
        p = solve_discrete_are(problem.phi, problem.gamma, problem.q, problem.r, s=problem.s)
    except (np.linalg.LinAlgError, ValueError) as exc:
        raise TerminalCostError(f"no stabilizing DARE solution for the design model: {exc}") from None
    return 0.5 * (p + p.T)


def equilibrium(lin: Linearization) -> tuple[np.ndarray, np.ndarray]:
    """(xi_ss for r = 0 (8,), d xi_ss / d r (8x3)): [A B] xi + c = 0, C xi = r, of the continuous
    design model (the discrete one has the same equilibria)."""
    m = np.zeros((N_XI, N_XI))
    m[:N_FAST, :N_FAST], m[:N_FAST, N_FAST:] = lin.a, lin.b
    m[N_FAST:, :] = selection_c()
    rhs = np.zeros((N_XI, 4))
    rhs[:N_FAST, 0] = -lin.c
    rhs[N_FAST:, 1:] = np.eye(3)
    try:
        sol = np.linalg.solve(m, rhs)
    except np.linalg.LinAlgError:
        raise TerminalCostError("the design model has no unique equilibrium for the reference") from None
    return sol[:, 0], sol[:, 1:]


def dare_doubling(problem: InfiniteHorizonProblem, tol: float = 1e-13, max_iter: int = 40) -> np.ndarray:
    """The same stabilizing P by the structure-preserving doubling algorithm: after k iterations H_k
    is the cost-to-go of 2^k stages (the Riccati iteration from P = 0 doubled each time), so ~14
    iterations of 11x11 algebra reach the 4.6-s slow mode's limit (compiled: ~0.1 ms; in numpy it
    was 0.40 ms, scipy's QZ route ~40x more; tested against scipy's in tests/test_terminal_cost.py).
    Cross term removed first: A = Phi - Gamma R^-1 S', Q = Q - S R^-1 S', G = Gamma R^-1 Gamma'."""
    h, converged = _doubling_checked(problem.phi, problem.gamma, problem.q, problem.r, problem.s, tol, max_iter)
    if not converged:
        raise TerminalCostError(f"DARE doubling did not converge in {max_iter} iterations")
    return h


@njit(cache=True)
def _doubling(phi, gamma, q, r, s, tol, max_iter):
    """(P, converged) of :func:`dare_doubling`; every solve by LU with partial pivoting."""
    n, m = gamma.shape
    rhs = np.empty((m, 2 * n))
    rhs[:, :n] = s.T
    rhs[:, n:] = gamma.T
    sol = lu_solve(r.copy(), rhs)  # R^-1 [S' Gamma']
    r_inv_st = np.ascontiguousarray(sol[:, :n])
    r_inv_gt = np.ascontiguousarray(sol[:, n:])
    a = phi.copy()
    h = q.copy()
    g = np.zeros((n, n))
    mm(gamma, r_inv_st, a, -1.0, 1.0)
    mm(s, r_inv_st, h, -1.0, 1.0)
    mm(gamma, r_inv_gt, g, 1.0, 0.0)
    w = np.empty((n, n))
    ag = np.empty((n, 2 * n))
    hwa = np.empty((n, n))
    dh = np.empty((n, n))
    wga = np.empty((n, n))
    a_next = np.empty((n, n))
    for _ in range(max_iter):
        mm(g, h, w, 1.0, 0.0)
        for i in range(n):
            w[i, i] += 1.0
        ag[:, :n] = a
        ag[:, n:] = g
        wag = lu_solve(w, ag)  # W^-1 [A G], W = I + G H (w and ag overwritten)
        wa = np.ascontiguousarray(wag[:, :n])
        wg = np.ascontiguousarray(wag[:, n:])
        mm(h, wa, hwa, 1.0, 0.0)
        mtm(a, hwa, dh, 1.0, 0.0)  # A' H W^-1 A
        mm(a, wg, wga, 1.0, 0.0)
        mm(wga, np.ascontiguousarray(a.T), g, 1.0, 1.0)  # G + A W^-1 G A'
        mm(a, wa, a_next, 1.0, 0.0)
        a[:] = a_next
        big_dh = 0.0
        big_h = 0.0
        for i in range(n):
            for j in range(n):
                h[i, j] += dh[i, j]
                big_dh = max(big_dh, abs(dh[i, j]))
                big_h = max(big_h, abs(h[i, j]))
        if big_dh <= tol * big_h:
            return 0.5 * (h + h.T), True
    return h, False


_doubling_checked = interruptible(_doubling)


def warm_up() -> None:
    """Compile (or load from numba's cache) the doubling kernel now, not in the first control step."""
    n, m = N_X, N_ACT
    gamma = np.zeros((n, m))
    gamma[:m] = np.eye(m)
    _doubling(0.5 * np.eye(n), gamma, np.eye(n), np.eye(m), np.zeros((n, m)), 1e-13, 40)
