"""One channel's extended Kalman filter of the filter-error estimator (controller.ident_ekf, whose
docstring derives the model: states, parameters, turbulence, measurements, discretization): its
model and Jacobian (``f_jac``), the step (compiled: controller.ident_kernel; ``step_reference`` the
same in numpy), the stabilized forgetting of the parameters and their reset on a detected failure.
"""

from __future__ import annotations

import math

import numpy as np

from aircraft.derivatives import DerivativeSet
from controller import ident_kernel
from controller.ident_settings import CHANNEL_ROWS, ROWS, FilterErrorSettings

CHANNEL_STATES = {"lateral": ("P", "R", "b", "g_b", "p_g", "r_g"), "pitch": ("Q", "a", "g_a", "q_g")}


class ChannelFilter:
    """One channel's EKF: n_x dynamic states then the channel's parameters (rows in CHANNEL_ROWS order)."""

    def __init__(self, channel: str, prior: DerivativeSet, dt_s: float, theta0: np.ndarray, prior_cov: np.ndarray,
                 cfg: FilterErrorSettings, gusts: dict, forgetting: float, forget_every: int = 1):
        self.channel = channel
        self.prior = prior
        self.dt = dt_s
        self.n_x = nx = len(CHANNEL_STATES[channel])
        self.theta0 = theta0
        self.prior_cov = prior_cov
        prior_var = np.diag(prior_cov)
        n = nx + theta0.size
        self.n = n
        self.forget_every = forget_every
        self.lam = forgetting ** forget_every  # forget() runs every forget_every steps
        self.kind = ident_kernel.LATERAL if channel == "lateral" else ident_kernel.PITCH
        g = gusts
        self.tau_v, self.tau_p, self.tau_c = g["tau_v"], g["tau_p"], g["tau_c"]
        # the rate gust's link to the angle gust's rate: r_g ~ +d(g_b)/dt, q_g ~ -d(g_a)/dt (0: independent)
        link = 1.0 if cfg.rate_gusts_from_angle_gusts else 0.0
        self.link = link if channel == "lateral" else -link
        resid_sd = g["rate_sd"] * (cfg.rate_gust_residual_fraction if link else 1.0)
        if channel == "lateral":
            acc = np.array([cfg.accel_sd[0], cfg.accel_sd[1], cfg.accel_sd[2]])
            self.meas_sd = np.array([cfg.sensor_sd[0], cfg.sensor_sd[2], cfg.sensor_sd[4]])
            i_angle, i_rate, i_p = 3, 5, 4
        else:
            acc = np.array([cfg.accel_sd[3], cfg.accel_sd[4]])
            self.meas_sd = np.array([cfg.sensor_sd[1], cfg.sensor_sd[3]])
            i_angle, i_rate, i_p = 2, 3, None
        self.i_angle, self.i_rate, self.i_p = i_angle, i_rate, i_p
        n_kin = len(acc)
        self.meas_var = self.meas_sd ** 2
        # process noise per step (discrete equivalents of the Gauss-Markov processes; the parameters have
        # none: stabilized forgetting instead, forget())
        Q = np.zeros((n, n))
        Q[np.arange(n_kin), np.arange(n_kin)] = (acc * dt_s) ** 2
        v_w = g["angle_sd"] ** 2 * (1.0 - math.exp(-2.0 * dt_s / self.tau_v))
        c = self.link * (1.0 - math.exp(-dt_s / self.tau_c)) / dt_s  # rate-gust response to the angle increment
        Q[i_angle, i_angle] = v_w
        Q[i_angle, i_rate] = Q[i_rate, i_angle] = c * v_w
        Q[i_rate, i_rate] = c * c * v_w + resid_sd ** 2 * (1.0 - math.exp(-2.0 * dt_s / self.tau_c))
        p0 = np.zeros(n)
        p0[:n_kin] = self.meas_var[:n_kin]  # the kinematic states start at their measurements
        p0[i_angle] = g["angle_sd"] ** 2
        p0[i_rate] = g["rate_sd"] ** 2
        if i_p is not None:
            Q[i_p, i_p] = g["p_sd"] ** 2 * (1.0 - math.exp(-2.0 * dt_s / self.tau_p))
            p0[i_p] = g["p_sd"] ** 2
        gust = np.zeros(n, dtype=bool)
        gust[n_kin:nx] = True
        self.gust_block = np.outer(gust, gust)
        self.Q_kin = np.where(self.gust_block, 0.0, Q)
        self.Q_gust = np.where(self.gust_block, Q, 0.0)
        self.gust_scale = 1.0  # the turbulence variance relative to the design's (FilterErrorIdentifier adapts it)
        self.p_init = np.diag(p0)
        self.p_init[nx:, nx:] = prior_cov
        self.prior_info = np.linalg.inv(prior_cov)
        self.prior_info_theta0 = self.prior_info @ theta0
        d = prior
        self.consts = (np.array([d.c_l_pq, d.c_l_qr, d.c_n_pq, self.tau_v, self.tau_p, self.tau_c, self.link])
                       if channel == "lateral" else np.array([d.c_m_pr, d.c_m_p2, self.tau_v, self.tau_c, self.link]))
        self.nu = np.zeros(len(self.meas_sd))
        self.x = None
        self.cov = None
        # the parameters a detector reset re-opens (indices among the channel's parameters); None: all of them.
        # The pitch channel's only failure is the elevator's (aircraft.damage: its tables read at e de), which
        # changes its powers and not the airframe's derivatives: with pitch_reset_keeps_airframe its reset re-opens
        # the elevator's powers and the intercepts only
        self.opened = None
        if channel == "pitch" and cfg.pitch_reset_keeps_airframe:
            names = [n for r in CHANNEL_ROWS[channel] for n in ROWS[r]]
            self.opened = np.array([j for j, n in enumerate(names) if n.endswith("_de") or n.startswith("b_")])

    # -- model ---------------------------------------------------------------------------------
    def f_jac(self, x: np.ndarray, u: tuple, want_jac: bool):
        """(x_dot, J) at state x and inputs u (see the module docstring); J only if want_jac."""
        d = self.prior
        nx = self.n_x
        th = x[nx:]
        xd = np.zeros(self.n)
        ia, ir = self.i_angle, self.i_rate
        xd[ia] = -x[ia] / self.tau_v
        xd[ir] = (-x[ir] - self.link * x[ia] / self.tau_v) / self.tau_c
        if self.i_p is not None:
            xd[self.i_p] = -x[self.i_p] / self.tau_p
        J = None
        if want_jac:
            J = np.zeros((self.n, self.n))
            J[ia, ia] = -1.0 / self.tau_v
            J[ir, ir] = -1.0 / self.tau_c
            J[ir, ia] = -self.link / (self.tau_v * self.tau_c)
            if self.i_p is not None:
                J[self.i_p, self.i_p] = -1.0 / self.tau_p
        if self.channel == "lateral":
            p, r, b, gb, pg, rg = x[:6]
            q, tan_a, grav, da, dr = u
            e = b - gb
            beta_air = math.atan(e)
            dbeta = 1.0 / (1.0 + e * e)
            reg = np.array([p - pg, r - rg, beta_air, da, dr, 1.0])
            reg_y = np.array([p - pg, r - rg, beta_air, dr, 1.0])
            tp, tr, ty = th[0:6], th[6:12], th[12:17]
            xd[0] = d.c_l_pq * p * q + d.c_l_qr * q * r + tp @ reg
            xd[1] = d.c_n_pq * p * q - d.c_l_pq * q * r + tr @ reg
            xd[2] = tan_a * p - r + grav + ty @ reg_y
            if want_jac:
                for i, (t, dp, drr) in enumerate(((tp, d.c_l_pq * q, d.c_l_qr * q), (tr, d.c_n_pq * q, -d.c_l_pq * q),
                                                  (ty, tan_a, -1.0))):
                    J[i, 0] = dp + t[0]
                    J[i, 1] = drr + t[1]
                    J[i, 2] = t[2] * dbeta
                    J[i, 3] = -t[2] * dbeta
                    J[i, 4] = -t[0]
                    J[i, 5] = -t[1]
                J[0, 6:12] = reg
                J[1, 12:18] = reg
                J[2, 18:23] = reg_y
        else:
            qq, a, ga, qg = x[:4]
            p, r, tan_b, grav, de = u
            e = a - ga
            alpha_air = math.atan(e)
            dalpha = 1.0 / (1.0 + e * e)
            reg = np.array([qq - qg, alpha_air, de, 1.0])
            tq, tz = th[0:4], th[4:8]
            xd[0] = d.c_m_pr * p * r + d.c_m_p2 * (r * r - p * p) + tq @ reg
            xd[1] = qq - tan_b * p + grav + tz @ reg
            if want_jac:
                for i, (t, dq) in enumerate(((tq, 0.0), (tz, 1.0))):
                    J[i, 0] = dq + t[0]
                    J[i, 1] = t[1] * dalpha
                    J[i, 2] = -t[1] * dalpha
                    J[i, 3] = -t[0]
                J[0, 4:8] = reg
                J[1, 8:12] = reg
        return xd, J

    def measurement(self) -> tuple[np.ndarray, np.ndarray]:
        """(H (m, n), predicted measurement) for the channel's measurements."""
        x = self.x
        if self.channel == "lateral":
            h = np.array([x[0], x[1], x[2] - x[3]])
        else:
            h = np.array([x[0], x[1] - x[2]])
        return self._H, h

    def start(self, z: np.ndarray) -> None:
        """First measurement: states at the measurement, gusts 0, parameters the prior's."""
        x = np.zeros(self.n)
        x[self.n_x:] = self.theta0
        if self.channel == "lateral":
            x[0], x[1], x[2] = z
            self._H = np.zeros((3, self.n))
            self._H[0, 0] = self._H[1, 1] = self._H[2, 2] = 1.0
            self._H[2, 3] = -1.0
        else:
            x[0], x[1] = z
            self._H = np.zeros((2, self.n))
            self._H[0, 0] = self._H[1, 1] = 1.0
            self._H[1, 2] = -1.0
        self.x = x
        self.cov = self.p_init.copy()

    def step(self, u0: tuple, u1: tuple, z: np.ndarray) -> np.ndarray:
        """Predict over one step (inputs u0 at its start, u1 at its end), update with z; returns the
        normalized innovations (m,). Compiled (controller.ident_kernel); step_reference is the same in numpy."""
        ident_kernel.step(self.kind, self.x, self.cov, np.asarray(u0, dtype=float), np.asarray(u1, dtype=float),
                          self.consts, z, self._H, self.meas_var, self.Q_kin, self.Q_gust, self.gust_scale, self.dt,
                          self.nu)
        return self.nu.copy()

    def step_reference(self, u0: tuple, u1: tuple, z: np.ndarray) -> np.ndarray:
        """step() in numpy (the kernel's reference)."""
        dt = self.dt
        x = self.x
        f0, J = self.f_jac(x, u0, True)
        x1 = x + dt * f0
        f1, _ = self.f_jac(x1, u1, False)
        self.x = x + 0.5 * dt * (f0 + f1)
        F = np.eye(self.n) + dt * J
        F += 0.5 * dt * dt * (J @ J)
        P = F @ self.cov @ F.T
        P += self.Q_kin
        P += self.gust_scale * self.Q_gust
        H, h = self.measurement()
        innov = z - h
        PHt = P @ H.T
        S = H @ PHt
        S[np.diag_indices_from(S)] += self.meas_var
        K = np.linalg.solve(S, PHt.T).T
        self.x = self.x + K @ innov
        ikh = np.eye(self.n) - K @ H
        P = ikh @ P @ ikh.T + (K * self.meas_var) @ K.T
        self.cov = 0.5 * (P + P.T)
        return innov / np.sqrt(np.diag(S))

    def forget(self) -> None:
        """forget_reference(), compiled (controller.ident_kernel)."""
        ident_kernel.forget(self.x, self.cov, self.n_x, self.lam, self.prior_info, self.prior_info_theta0)

    def forget_reference(self) -> None:
        """Stabilized forgetting of the parameters (Kulhavy & Zarrop 1993), the least squares' own: their
        marginal information M = Cov_tt^-1 becomes lam M + (1 - lam) Pi^-1 and its mean the same blend with
        theta_0, while the states' conditional distribution given the parameters is kept. So the
        parameters' covariance never exceeds the prior's, and along a direction the data do not excite the
        estimate returns to the intact value at the forgetting rate (memory dt / (1 - lam))."""
        nx, lam, P = self.n_x, self.lam, self.cov
        ptt = P[nx:, nx:]
        pxt = P[:nx, nx:]
        info = np.linalg.inv(ptt)
        new_info = lam * info
        new_info += (1.0 - lam) * self.prior_info
        new_ptt = np.linalg.inv(new_info)
        new_ptt = 0.5 * (new_ptt + new_ptt.T)
        th = self.x[nx:]
        self.x[nx:] = new_ptt @ (lam * (info @ th) + (1.0 - lam) * self.prior_info_theta0)
        gain = pxt @ info  # regression of the states on the parameters, kept
        new_pxt = gain @ new_ptt
        P[:nx, :nx] += new_pxt @ gain.T - pxt @ gain.T
        P[:nx, nx:] = new_pxt
        P[nx:, :nx] = new_pxt.T
        P[nx:, nx:] = new_ptt

    def reset_parameters(self) -> None:
        """The parameters' covariance back to the prior's (mean kept), their cross-covariances to 0; with
        ``opened`` set (FilterErrorSettings.pitch_reset_keeps_airframe) only those parameters' (the rest keep their
        covariance with each other and with the states)."""
        nx = self.n_x
        if self.opened is None:
            self.cov[nx:, :] = 0.0
            self.cov[:, nx:] = 0.0
            self.cov[nx:, nx:] = self.prior_cov
            return
        o = self.opened
        self.cov[nx + o, :] = 0.0
        self.cov[:, nx + o] = 0.0
        self.cov[np.ix_(nx + o, nx + o)] = self.prior_cov[np.ix_(o, o)]

