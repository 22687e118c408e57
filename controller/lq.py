"""Receding-horizon LQ tracking with integral action (paper Sec. IV B, D).

Over k = 1..N, with xi the 8-state design model, z the integrators and r_k the
reference (held constant, or the prefilters' preview for a held pilot input), minimize

    J = sum_k  (r_k - C xi_k)' Q_t (r_k - C xi_k)        tracking of P, alpha, beta
             + z_k' Q_I z_k,   z_k = z_0 + dt sum_{i<=k} (r_i - C xi_i)   integrals (rad, rad s)
             + a_k' Q_a a_k,   a_k = [A B] xi_k + c      (P, Q, R)_dot, alpha_dot, beta_dot
                                 (times dt, i.e. the change per step, in the default "per_step" form)
             + (delta_k - delta_{k-1})' R (delta_k - delta_{k-1})   actuator increments

subject to xi_{k+1} = Ad xi_k + Bd u_k + cd. The paper's Z recursion has no dt; we
integrate in time so that every term is in rad^2 with the paper's weight units
(Q_IP = 1000, Q_I_alpha = 1000/s^2 ...). The problem is condensed into a weighted
least-squares problem in U = (u_0..u_{N-1}) (3N unknowns) and solved by Cholesky.
The optimum is affine in the reference: U* = U*(r) + dU/dr (r' - r); the LP limiter
uses that sensitivity. The law U_k = F X_k + G R_k + h is the first move.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.linalg import cho_factor, cho_solve

from controller.design_model import N_ACT, N_FAST, N_XI, DiscreteModel
from controller.linearization import Linearization
from controller.settings import ControllerSettings

TRACKED_ROWS = (0, 3, 4)  # P, alpha, beta in xi


@dataclass(frozen=True)
class HorizonSolution:
    """u_rad: (N, 3) optimal commands (de, da, dr); du_dr: (3N, 3) d(U)/d(reference).
    rates_rad_s: (N, 3) predicted actuator rates (u_k - delta_k)/tau at the start of each
    interval (the peak rate within it, for a first-order actuator); drates_dr: (3N, 3).
    deflections_rad: (N+1, 3) predicted delta_0..delta_N; ddefl_dr: (3N, 3) for delta_1..delta_N."""

    u_rad: np.ndarray
    du_dr: np.ndarray
    rates_rad_s: np.ndarray
    drates_dr: np.ndarray
    deflections_rad: np.ndarray
    ddefl_dr: np.ndarray

    def shifted(self, eps) -> "HorizonSolution":
        """The solution for reference r + eps (exact: the optimum is affine in r)."""
        eps = np.asarray(eps, dtype=float)
        n = self.u_rad.shape[0]
        defl = self.deflections_rad.copy()
        defl[1:] += (self.ddefl_dr @ eps).reshape(n, N_ACT)
        return HorizonSolution(self.u_rad + (self.du_dr @ eps).reshape(n, N_ACT), self.du_dr,
                               self.rates_rad_s + (self.drates_dr @ eps).reshape(n, N_ACT), self.drates_dr,
                               defl, self.ddefl_dr)


class HorizonLQ:
    """Builds the constant parts once; ``solve`` is called every dt."""

    def __init__(self, settings: ControllerSettings):
        self.settings = settings
        w = settings.weights
        n = self.n = settings.horizon_steps
        dt = settings.dt_s
        c = np.zeros((3, N_XI))
        c[[0, 1, 2], list(TRACKED_ROWS)] = 1.0
        s = np.zeros((N_ACT, N_XI))
        s[:, N_FAST:] = np.eye(N_ACT)
        eye_n = np.eye(n)
        self.c_big = np.kron(eye_n, c)
        self.s_first = s
        lsum = np.kron(np.tril(np.ones((n, n))), np.eye(3))
        ones_r = np.kron(np.ones((n, 1)), np.eye(3))
        self.wt = np.tile(np.sqrt([w.q_p_s2, w.q_alpha, w.q_beta]), n)
        self.wz = np.tile(np.sqrt([w.q_int_p, w.q_int_alpha_1_s2, w.q_int_beta_1_s2]), n)
        self.wd = np.tile(np.sqrt([w.r_elevator, w.r_aileron, w.r_rudder]), n)
        self.accel_w = np.array([w.q_pdot_s4, w.q_qdot_s4, w.q_rdot_s4, w.q_alphadot_s2, w.q_betadot_s2])
        if w.rate_penalty_form == "per_step":  # penalize dt * x_dot, the change over one step
            self.accel_w = self.accel_w * dt ** 2
        self.p_t = self.wt[:, None] * self.c_big
        self.p_z = self.wz[:, None] * (dt * lsum @ self.c_big)
        self.p_d = self.wd[:, None] * np.kron(eye_n - np.eye(n, k=-1), s)
        self.shift = np.kron(np.eye(n, k=-1), s)  # Xi -> (0, delta_1 .. delta_{N-1})
        rows = 14 * n
        # residual rows driven by the reference trajectory R = (r_1 .. r_N), (3N,)
        self.m_rtraj = np.zeros((rows, 3 * n))
        self.m_rtraj[:3 * n] = np.diag(self.wt)
        self.m_rtraj[3 * n:6 * n] = self.wz[:, None] * (dt * lsum)
        self.m_r = self.m_rtraj @ ones_r  # a constant offset added to every r_k
        self.tau_tiled = np.tile(np.asarray(settings.actuator_tau_s, dtype=float), n)
        self.idx = np.subtract.outer(np.arange(n), np.arange(n))  # k - j

    def solve(self, model: DiscreteModel, lin: Linearization, xi0, z0, reference, roll_stick: bool) -> HorizonSolution:
        """Optimal horizon for state xi0 (8,), integrators z0 (3,) and the reference (P rad/s,
        alpha rad, beta rad): either (3,), held over the horizon, or (N, 3), r_1 .. r_N. du_dr is the
        sensitivity to a constant offset added to every r_k (what the limiter changes)."""
        n = self.n
        xi0 = np.asarray(xi0, dtype=float)
        ad, bd, cd = model.ad, model.bd, model.cd
        pw = np.empty((n + 1, N_XI, N_XI))
        pw[0] = np.eye(N_XI)
        for k in range(1, n + 1):
            pw[k] = ad @ pw[k - 1]
        ab = pw[:n] @ bd  # (n, 8, 3): Ad^i Bd
        mask = self.idx >= 0
        blocks = ab[np.where(mask, self.idx, 0)] * mask[:, :, None, None]  # (n, n, 8, 3)
        su = blocks.transpose(0, 2, 1, 3).reshape(n * N_XI, n * N_ACT)
        xi_free = (pw[1:] @ xi0 + np.cumsum(pw[:n] @ cd, axis=0)).reshape(-1)

        aa = np.hstack([lin.a, lin.b])  # accelerations of the continuous model, 5x8
        accel_w = self.accel_w.copy()
        if not roll_stick:
            accel_w[1:3] *= self.settings.weights.accel_scale_without_roll_stick
        wa = np.tile(np.sqrt(accel_w), n)
        aa_su = np.einsum("ij,kjl->kil", aa, su.reshape(n, N_XI, n * N_ACT)).reshape(5 * n, n * N_ACT)
        aa_free = (xi_free.reshape(n, N_XI) @ aa.T + lin.c).reshape(-1)

        m = np.vstack([-self.p_t @ su, -self.p_z @ su, wa[:, None] * aa_su, self.p_d @ su])
        d0 = np.zeros(3 * n)
        d0[:3] = self.s_first @ xi0
        m0 = np.concatenate([
            -self.p_t @ xi_free,
            self.wz * np.tile(z0, n) - self.p_z @ xi_free,
            wa * aa_free,
            self.p_d @ xi_free - self.wd * d0,
        ])
        r = np.asarray(reference, dtype=float)
        r_term = self.m_r @ r if r.shape == (3,) else self.m_rtraj @ r.reshape(-1)
        h = m.T @ m
        rhs = m.T @ np.column_stack([m0 + r_term, self.m_r])
        sol = -cho_solve(cho_factor(h), rhs)
        u = sol[:, 0]
        du_dr = sol[:, 1:]
        # predicted deflections at the start of each interval: delta_0 = S xi0, delta_k = S Xi_k
        start = d0 + self.shift @ (su @ u + xi_free)
        rates = (u - start) / self.tau_tiled
        drates = (du_dr - self.shift @ (su @ du_dr)) / self.tau_tiled[:, None]
        deflections = np.vstack([xi0[N_FAST:], (su @ u + xi_free).reshape(n, N_XI)[:, N_FAST:]])
        ddefl = (su @ du_dr).reshape(n, N_XI, 3)[:, N_FAST:, :].reshape(n * N_ACT, 3)
        return HorizonSolution(u.reshape(n, N_ACT), du_dr, rates.reshape(n, N_ACT), drates, deflections, ddefl)
