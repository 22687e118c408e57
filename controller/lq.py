"""Receding-horizon LQ tracking with integral action (paper Sec. IV B, D).

Over k = 1..N, with xi the 8-state design model, z the integrators and r_k the
reference (held constant, or the prefilters' preview for a held pilot input), minimize

    J = sum_k  (r_k - C xi_k)' Q_t (r_k - C xi_k)        tracking of P, alpha, beta
             + z_k' Q_I z_k,   z_k = z_0 + dt sum_{i<=k} (r_i - C xi_i)   integrals (rad, rad s)
             + a_k' Q_a a_k,   a_k = [A B] xi_k + c      (P, Q, R)_dot, alpha_dot, beta_dot
                                 (times dt, i.e. the change per step, in the default "per_step" form)
             + (delta_k - delta_{k-1})' R (delta_k - delta_{k-1})   actuator increments
             + (x_N - x_ss)' P (x_N - x_ss),  x = (xi, z)   terminal weight, settings.terminal_cost:
                 "none" (the paper) or "dare" (controller.terminal: the infinite-horizon cost-to-go
                 of the current design model about its equilibrium for r_N)

subject to xi_{k+1} = Ad xi_k + Bd u_k + cd. The paper's Z recursion has no dt; we
integrate in time so that every term is in rad^2 with the paper's weight units
(Q_IP = 1000, Q_I_alpha = 1000/s^2 ...). Each step it is solved by the
backward Riccati recursion of controller.riccati (compiled; O(N n^3)). The reference it is tested
against (``solve_dense``): the problem condensed into U = (u_0..u_{N-1}) (3N unknowns), the outputs
affine in U through block lower-Toeplitz prediction matrices, the normal equations H U = b solved
by Cholesky (LAPACK dpotrf/dpotrs). ``solve`` itself is checked against an independent CVXPY QP
(tests/test_controller.py).
The optimum is affine in the reference: U* = U*(r) + dU/dr (r' - r); the LP limiter
uses that sensitivity. The law U_k = F X_k + G R_k + h is the first move.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.linalg.lapack import dpotrf, dpotrs

from controller import terminal
from controller.design_model import N_ACT, N_FAST, N_XI, DiscreteModel
from controller.linearization import Linearization
from controller.riccati import horizon, warm_up
from controller.settings import ControllerSettings
from controller.terminal import dare_doubling, equilibrium, infinite_horizon_problem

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
    """Builds the constant parts once; ``solve`` is called every dt.

    The prediction matrices are block lower-Toeplitz (block (k, j) = W Ad^(k-1-j) Bd, W the
    11 output rows: tracked P, alpha, beta; the three deflections; the five accelerations), so
    they are gathered from the N impulse-response blocks, not built from full 8-state blocks.
    """

    def __init__(self, settings: ControllerSettings):
        self.settings = settings
        w = settings.weights
        n = self.n = settings.horizon_steps
        self.dt = dt = settings.dt_s
        self.wt = np.tile(np.sqrt([w.q_p_s2, w.q_alpha, w.q_beta]), n)
        self.wz = np.tile(np.sqrt([w.q_int_p, w.q_int_alpha_1_s2, w.q_int_beta_1_s2]), n)
        self.wd = np.tile(np.sqrt([w.r_elevator, w.r_aileron, w.r_rudder]), n)
        accel_w = np.array([w.q_pdot_s4, w.q_qdot_s4, w.q_rdot_s4, w.q_alphadot_s2, w.q_betadot_s2])
        if w.rate_penalty_form == "per_step":  # penalize dt * x_dot, the change over one step
            accel_w = accel_w * dt ** 2
        off_stick = accel_w.copy()
        off_stick[1] *= w.qdot_scale_without_roll_stick
        off_stick[2] *= w.rdot_scale_without_roll_stick
        self.wa2 = {True: np.tile(accel_w, n), False: np.tile(off_stick, n)}  # squared weights
        wz2 = self.wz ** 2
        self._condensed = False  # the stacked-horizon matrices of the dense reference: built on first use
        base = np.concatenate([self.wt[:3] ** 2, wz2[:3], self.wd[:3] ** 2])
        self.stage_w = {rs: np.concatenate([base, self.wa2[rs][:5]]) for rs in (True, False)}  # controller.terminal order
        self.tau = np.asarray(settings.actuator_tau_s, dtype=float)
        self._no_terminal = (np.zeros((N_XI + 3, N_XI + 3)), np.zeros((N_XI + 3, 4)))
        self._terminal_cache: tuple | None = None  # (model, roll_stick, P): analysis re-solves one model
        warm_up()  # compile or load the kernels now, not in the first control step
        if settings.terminal_cost == "dare":
            terminal.warm_up()

    def _build_condensed(self) -> None:
        """The constant matrices of the condensed problem over the stacked horizon (``solve_dense``,
        ``first_move_gains_dense``: the references; the compiled recursion does not use them)."""
        n, dt = self.n, self.dt
        wz2 = self.wz ** 2
        sel = np.zeros((6, N_XI))
        sel[[0, 1, 2], list(TRACKED_ROWS)] = 1.0
        sel[3:, N_FAST:] = np.eye(N_ACT)
        self.sel = sel  # tracked rows, then deflections; the accelerations come from the model
        idx = np.subtract.outer(np.arange(n), np.arange(n))  # k - j
        self.gather = np.where(idx >= 0, idx, n)  # index n is a zero block
        # constant cost matrices over the stacked horizon (3N): with e = R - (tracked outputs),
        # tracking + integrals = |Wt e|^2 + |Wz (z0 + dt L e)|^2, L the running sum, so
        # Qt = Wt^2 + dt^2 L' Wz^2 L; increments = |Wd (D delta - (delta_0, 0 ..))|^2, D = I - shift
        lsum = np.kron(np.tril(np.ones((n, n))), np.eye(3))
        ones_r = np.kron(np.ones((n, 1)), np.eye(3))
        self.qt = np.diag(self.wt ** 2) + dt ** 2 * lsum.T @ (wz2[:, None] * lsum)
        self.qz = dt * lsum.T * wz2  # multiplies the tiled z0
        self.qt_ones = self.qt @ ones_r  # a constant offset added to every r_k
        diff = np.eye(3 * n) - np.eye(3 * n, k=-3)
        self.qd = diff.T @ (self.wd[:, None] ** 2 * diff)
        self.qd_first = diff.T[:, :3] * self.wd[:3] ** 2  # multiplies delta_0
        self.tau_tiled = np.tile(np.asarray(self.settings.actuator_tau_s, dtype=float), n)
        self._condensed = True

    def _toeplitz(self, blocks: np.ndarray) -> np.ndarray:
        """(n, r, 3) impulse-response blocks -> (n r, 3 n) block lower-Toeplitz matrix."""
        n, r, _ = blocks.shape
        ext = np.concatenate([blocks, np.zeros((1, r, N_ACT))])
        return ext[self.gather].transpose(0, 2, 1, 3).reshape(n * r, n * N_ACT)

    def _normal_equations(self, model: DiscreteModel, lin: Linearization, xi0s, z0s, reference, roll_stick: bool):
        """H (3N x 3N) and the right-hand sides (3N, m + 3) of H U = b for m initial conditions at once
        (columns of xi0s (8, m), z0s (3, m)), then the sensitivity to a constant reference offset; the
        deflection Toeplitz matrix and the free deflections (3N, m) for the outputs."""
        if not self._condensed:
            self._build_condensed()
        n, dt = self.n, self.dt
        m = xi0s.shape[1]
        ad, bd, cd = model.ad, model.bd, model.cd
        # powers Ad^k applied to [Bd, xi0s, cd], k = 0..N: impulse responses Ad^k Bd and the free
        # responses xi_k = Ad^k xi0 + sum_{i<k} Ad^i cd
        pw = np.empty((n + 1, N_XI, N_ACT + m + 1))
        pw[0, :, :N_ACT], pw[0, :, N_ACT:N_ACT + m], pw[0, :, -1] = bd, xi0s, cd
        for k in range(1, n + 1):
            np.matmul(ad, pw[k - 1], out=pw[k])
        g = pw[:n, :, :N_ACT]
        free = pw[1:, :, N_ACT:N_ACT + m] + np.cumsum(pw[:n, :, -1], axis=0)[:, :, None]  # (n, 8, m)
        w_out = np.vstack([self.sel, np.hstack([lin.a, lin.b])])  # (11, 8): tracked, defl, accel
        y = w_out @ g  # (n, 11, 3)
        yf = w_out @ free  # (n, 11, m)
        tr = self._toeplitz(y[:, 0:3])
        dfl = self._toeplitz(y[:, 3:6])
        acc = self._toeplitz(y[:, 6:11])
        tr_f, dfl_f = yf[:, 0:3].reshape(3 * n, m), yf[:, 3:6].reshape(3 * n, m)
        acc_f = (yf[:, 6:11] + lin.c[None, :, None]).reshape(5 * n, m)
        wa2 = self.wa2[bool(roll_stick)]
        delta0 = xi0s[N_FAST:]
        r = np.asarray(reference, dtype=float)
        e0 = (np.tile(r, n) if r.shape == (3,) else r.reshape(-1))[:, None] - tr_f  # tracking error, free response
        # normal equations H U = b of the quadratic cost (gradient = 0)
        qt_tr = self.qt @ tr
        qd_dfl = self.qd @ dfl
        h = tr.T @ qt_tr + (acc.T * wa2) @ acc + dfl.T @ qd_dfl
        b = qt_tr.T @ e0 + tr.T @ (self.qz @ np.tile(z0s, (n, 1))) - acc.T @ (wa2[:, None] * acc_f) \
            - qd_dfl.T @ dfl_f + dfl.T @ (self.qd_first @ delta0)
        rhs = np.hstack([b, tr.T @ self.qt_ones])
        if self.settings.terminal_cost == "dare":
            r_end = r if r.shape == (3,) else r[-1]
            h, rhs = self._add_terminal(h, rhs, model, lin, g, free[-1], z0s + dt * e0.reshape(n, 3, m).sum(axis=0),
                                        r_end, bool(roll_stick))
        return h, rhs, dfl, dfl_f

    def first_move_gains(self, model: DiscreteModel, lin: Linearization, roll_stick: bool) -> tuple[np.ndarray, np.ndarray]:
        """(F 3x8, F_z 3x3): d(u_0)/d(xi0) and d(u_0)/d(z0) at this linearization, exact (the optimum is
        affine in the data): the first stage's Riccati feedback gain K_0."""
        k0 = self._riccati(model, lin, np.zeros(N_XI), np.zeros(3), np.zeros(3), roll_stick)[-1]
        return k0[:, :N_XI], k0[:, N_XI:]

    def first_move_gains_dense(self, model: DiscreteModel, lin: Linearization, roll_stick: bool) -> tuple[np.ndarray, np.ndarray]:
        """``first_move_gains`` from the condensed normal equations (one factorization: base, 8 unit
        states, 3 unit integrators); the reference for tests."""
        xi0s = np.hstack([np.zeros((N_XI, 1)), np.eye(N_XI), np.zeros((N_XI, 3))])
        z0s = np.hstack([np.zeros((3, 1 + N_XI)), np.eye(3)])
        h, rhs, _, _ = self._normal_equations(model, lin, xi0s, z0s, np.zeros(3), roll_stick)
        chol, info = dpotrf(h, lower=0)
        if info != 0:
            raise np.linalg.LinAlgError(f"LQ normal matrix not positive definite (dpotrf info {info})")
        sol, _ = dpotrs(chol, rhs[:, :1 + N_XI + 3], lower=0)
        u0 = sol[:N_ACT]
        return u0[:, 1:1 + N_XI] - u0[:, :1], u0[:, 1 + N_XI:] - u0[:, :1]

    def solve(self, model: DiscreteModel, lin: Linearization, xi0, z0, reference, roll_stick: bool) -> HorizonSolution:
        """Optimal horizon for state xi0 (8,), integrators z0 (3,) and the reference (P rad/s,
        alpha rad, beta rad): either (3,), held over the horizon, or (N, 3), r_1 .. r_N. du_dr is the
        sensitivity to a constant offset added to every r_k (what the limiter changes).
        Solved by the compiled Riccati recursion of controller.riccati."""
        u, du_dr, rates, drates, defl, ddefl, _ = self._riccati(model, lin, xi0, z0, reference, roll_stick)
        return HorizonSolution(u, du_dr, rates, drates, defl, ddefl)

    def _riccati(self, model: DiscreteModel, lin: Linearization, xi0, z0, reference, roll_stick: bool):
        n = self.n
        r = np.asarray(reference, dtype=float)
        ref = np.ascontiguousarray(np.broadcast_to(r, (n, 3)) if r.shape == (3,) else r.reshape(n, 3))
        if self.settings.terminal_cost == "dare":
            p_term = self.terminal_weight(model, lin, bool(roll_stick))
            xi_ss0, dxi_dr = equilibrium(lin)
            x_ss = np.zeros((N_XI + 3, 4))
            x_ss[:N_XI, 0] = xi_ss0 + dxi_dr @ ref[-1]
            x_ss[:N_XI, 1:] = dxi_dr
        else:
            p_term, x_ss = self._no_terminal
        return horizon(model.ad, model.bd, model.cd, lin.a, lin.b, lin.c, np.asarray(xi0, dtype=float),
                       np.asarray(z0, dtype=float), ref, self.stage_w[bool(roll_stick)], self.dt, p_term, x_ss,
                       self.tau)

    def solve_dense(self, model: DiscreteModel, lin: Linearization, xi0, z0, reference, roll_stick: bool) -> HorizonSolution:
        """``solve`` by the condensed normal equations H U = b (Cholesky): the reference the Riccati
        kernel is tested against (tests/test_riccati.py), ~5x slower."""
        if not self._condensed:
            self._build_condensed()
        n = self.n
        xi0 = np.asarray(xi0, dtype=float)
        h, rhs, dfl, dfl_f = self._normal_equations(model, lin, xi0[:, None], np.asarray(z0, dtype=float)[:, None],
                                                    reference, roll_stick)
        dfl_f = dfl_f[:, 0]
        delta0 = xi0[N_FAST:]
        chol, info = dpotrf(h, lower=0)
        if info != 0:
            raise np.linalg.LinAlgError(f"LQ normal matrix not positive definite (dpotrf info {info})")
        sol, info = dpotrs(chol, rhs, lower=0)
        u = sol[:, 0]
        du_dr = sol[:, 1:]
        defl = dfl @ u + dfl_f  # delta_1 .. delta_N
        ddefl = dfl @ du_dr
        start = np.concatenate([delta0, defl[:-3]])  # deflection at the start of each interval
        rates = (u - start) / self.tau_tiled
        drates = du_dr.copy()
        drates[3:] -= ddefl[:-3]
        drates /= self.tau_tiled[:, None]
        deflections = np.vstack([delta0, defl.reshape(n, N_ACT)])
        return HorizonSolution(u.reshape(n, N_ACT), du_dr, rates.reshape(n, N_ACT), drates, deflections, ddefl)

    def terminal_weight(self, model: DiscreteModel, lin: Linearization, roll_stick: bool) -> np.ndarray:
        """P (11x11) of controller.terminal for this design model (cached for repeated solves of one model)."""
        cached = self._terminal_cache
        if cached is not None and cached[0] is model and cached[1] == roll_stick:
            return cached[2]
        p = dare_doubling(infinite_horizon_problem(model, lin, self.stage_w[roll_stick], self.dt))
        self._terminal_cache = (model, roll_stick, p)
        return p

    def _add_terminal(self, h, rhs, model, lin, g, xi_free_end, z_free_end, r_end, roll_stick):
        """+ (x_N - x_ss)' P (x_N - x_ss), x_N = (xi_N, z_N) affine in U; x_ss for r_N (+ the offset).
        xi_free_end (8, m), z_free_end (3, m): x_N for U = 0, one column per right-hand side."""
        n, dt = self.n, self.dt
        p = self.terminal_weight(model, lin, roll_stick)
        xi_ss0, dxi_dr = equilibrium(lin)
        c = np.zeros((3, N_XI))
        c[[0, 1, 2], list(TRACKED_ROWS)] = 1.0
        t_end = np.empty((N_XI + 3, 3 * n))
        t_end[:N_XI] = g[::-1].transpose(1, 0, 2).reshape(N_XI, 3 * n)  # d xi_N / d u_j = Ad^(N-1-j) Bd
        tail = np.cumsum(g, axis=0)[::-1]  # [j]: sum_{p <= N-1-j} Ad^p Bd
        t_end[N_XI:] = -dt * (c @ tail).transpose(1, 0, 2).reshape(3, 3 * n)  # d z_N / d u_j
        m = xi_free_end.shape[1]
        end0 = np.zeros((N_XI + 3, m + 3))  # x_N(U = 0) - x_ss: data columns, then unit reference offsets
        end0[:N_XI, :m] = xi_free_end - (xi_ss0 + dxi_dr @ r_end)[:, None]
        end0[N_XI:, :m] = z_free_end
        end0[:N_XI, m:] = -dxi_dr
        end0[N_XI:, m:] = dt * n * np.eye(3)
        pt = p @ t_end
        return h + t_end.T @ pt, rhs - pt.T @ end0
