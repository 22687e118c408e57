"""On-line identification of the reduced model's derivatives (the paper's indirect adaptive loop).

The paper (Secs. I, VI) leaves the failed derivatives to on-line system identification. This
module estimates them from what the controller measures at every control step: the fast state
(P, Q, R rad/s; alpha_stab, beta rad), the Euler angles (theta, phi) and the surface positions
(de, da, dr rad). Pure numpy; the guard that decides what the law may use is
:mod:`controller.model_guard`.

Equations (one linear regression per row of Eqs. (1)-(5); the model is linear in its derivatives
once the inertia-coupling coefficients, which are mass properties and not aerodynamics, and the
kinematic terms are taken as known)::

    y_i(t) = x_i_dot - k_i(x) = phi_i(x, delta)' theta_i + e_i

    row  x_i      known k_i                                  theta_i (regressor)
    P    P        c_l_pq P Q + c_l_qr Q R                     c_l_p (P), c_l_r (R), c_l_beta (beta), c_l_da (da), c_l_dr (dr), b_P (1)
    R    R        c_n_pq P Q - c_l_pq Q R                     c_n_p (P), c_n_r (R), c_n_beta (beta), c_n_da (da), c_n_dr (dr), b_R (1)
    Y    V/U      tan(alpha) P - R + g/U sin(phi) cos(theta)  c_y_p (P), c_y_r (R), c_y_beta (beta), c_y_dr (dr), b_Y (1)
    Q    Q        c_m_pr P R + c_m_p2 (R^2 - P^2)             c_m_q (Q), c_m_alpha (alpha), c_m_de (de), b_Q (1)
    Z    W/U      Q - tan(beta) P + g/U cos(phi) cos(theta)   c_z_q (Q), c_z_alpha (alpha), c_z_de (de), b_Z (1)

The b_i are intercepts (nuisance parameters): they absorb what the reduced model does not carry
(JSBSim's trim offsets, the pitch row's c_m_0 - c_m_t and the Z row's intercept) so that those do
not bias the derivatives. They are never fed to the law. The design model keeps the prior's pitch intercept; its
Z intercept follows a fed c_z_alpha about the zero-lift angle (DerivativeSet.z_intercept_1_s) unless
IdentificationSettings.z_row_pivot is "trim" (then it too stays the prior's, as the fit assumes).

Rates, by the midpoint rule (no differentiator): between two measurements,
y_k = (x_k - x_{k-1}) / dt - (k(x_k) + k(x_{k-1})) / 2 and phi_k = (phi(x_k) + phi(x_{k-1})) / 2,
second-order accurate in dt (the actuators' 0.05-s lag is five steps). V/U = tan(beta) and
W/U = tan(alpha) are differenced, the variables the model's rows are written in. Then y_k and phi_k
both go through the same first-order low-pass (``filter_bandwidth_rad_s``; a = 1 - exp(-w dt)):
the same linear filter on both sides of a linear regression keeps it exact ("state-variable
filter"), while it cuts the noise that differencing amplifies (white noise sigma on x becomes
sqrt(2) sigma / dt on y; the filter passes a fraction ~ sqrt(a / 2) of it).

Estimator: exponentially weighted least squares regularized toward the prior theta_0 (the intact
set), in information form, each row separately (Smith, Chandler & Pachter, the paper's Ref. 5,
regularize for the same reason: data from a maneuver do not excite every derivative)::

    M_k = lambda M_{k-1} + phi_k phi_k' / s^2 + (1 - lambda) Pi^-1
    m_k = lambda m_{k-1} + phi_k y_k    / s^2 + (1 - lambda) Pi^-1 theta_0
    theta_k = M_k^-1 m_k,     Cov(theta_k) ~ M_k^-1

It minimizes sum_j lambda^(k-j) (y_j - phi_j' theta)^2 / s^2 + (theta - theta_0)' Pi^-1 (theta -
theta_0): plain RLS with forgetting plus a prior term that is itself never forgotten. Why this and
not plain RLS or a Kalman parameter filter: with no excitation plain RLS's covariance grows as
lambda^-k (wind-up) and the estimate wanders on noise; a random-walk Kalman filter's covariance also
grows without bound along unexcited directions. Here M_k >= Pi^-1 always, so the covariance never
exceeds the prior's Pi, and along a direction the data do not excite the estimate decays back to
theta_0 at the forgetting rate: with a rudder that never moves, C_n_dr stays at its intact value;
with a dead rudder that the law still moves, the data say C_n_dr = 0 and win over the prior.
Pi: diagonal, sd = ``prior_sd_fraction`` x |theta_0| (floor ``prior_sd_floor``); s: the row's
equation-error sd (``noise_sd``), measured on intact flights of both plants (README).

Failure detector (residual test): the normalized one-step prediction residual
nu_k = (y_k - phi_k' theta_{k-1}) / s is averaged as an EWMA of nu^2 over ``detector_window_steps``;
above ``detector_threshold`` in any row of a channel (lateral: P, R, Y; pitch: Q, Z) that channel's
data information is dropped (M = Pi^-1, m = Pi^-1 theta_0; the estimate restarts from the prior and
the post-failure data then dominate at once), at most once per ``detector_holdoff_s``. For the
``solve_every_steps`` samples after a reset the estimate is solved every step and the residual
statistic is not accumulated (the residual of the bare prior after a failure is no evidence of a
second change: without this the detector fired again at every holdoff, measured).
"""

from __future__ import annotations

import math

import numpy as np

from aircraft.derivatives import DerivativeSet
from controller.ident_settings import (CHANNEL_DERIVATIVES, CHANNEL_ROWS, DERIVATIVES, N_MAX, ROW_NAMES,  # noqa: F401
                                       ROWS, Estimate, IdentificationSettings, excitation_from_cov, prior_moments)

def _regression(d: DerivativeSet, x, theta_rad: float, phi_rad: float, surfaces) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(s (5,), k (5,), phi (5, N_MAX)): differenced variable, known part and regressors per row."""
    p, q, r, alpha, beta = x
    de, da, dr = surfaces
    g_u = d.g_ft_s2 / d.u_bar_fps
    ta, tb = math.tan(alpha), math.tan(beta)
    ct = math.cos(theta_rad)
    flat = np.array([
        p, r, tb, q, ta,                                            # s
        d.c_l_pq * p * q + d.c_l_qr * q * r,                        # k
        d.c_n_pq * p * q - d.c_l_pq * q * r,
        ta * p - r + g_u * math.sin(phi_rad) * ct,
        d.c_m_pr * p * r + d.c_m_p2 * (r * r - p * p),
        q - tb * p + g_u * math.cos(phi_rad) * ct,
        p, r, beta, da, dr, 1.0,                                    # phi (zero-padded)
        p, r, beta, da, dr, 1.0,
        p, r, beta, dr, 1.0, 0.0,
        q, alpha, de, 1.0, 0.0, 0.0,
        q, alpha, de, 1.0, 0.0, 0.0,
    ])
    return flat[:5], flat[5:10], flat[10:].reshape(5, N_MAX)


class OnlineIdentifier:
    """``observe(t, x, theta, phi, surfaces)`` every control step; ``estimate()`` any time."""

    def __init__(self, prior: DerivativeSet, dt_s: float, settings: IdentificationSettings | None = None):
        self.settings = cfg = settings or IdentificationSettings()
        self.prior = prior
        self.dt_s = dt_s
        n_rows = len(ROWS)
        theta0 = np.zeros((n_rows, N_MAX))
        prior_var = np.ones((n_rows, N_MAX))
        self.mask = np.zeros((n_rows, N_MAX), dtype=bool)
        self.theta0_rows, self.prior_var_rows = prior_moments(prior, cfg)
        for i, (row, names) in enumerate(ROWS.items()):
            n = len(names)
            self.mask[i, :n] = True
            theta0[i, :n] = self.theta0_rows[row]
            prior_var[i, :n] = self.prior_var_rows[row]
        self.theta0 = theta0
        # padded entries: unit information, zero mean, so the batched solve leaves them at 0
        self.prior_info = np.zeros((n_rows, N_MAX, N_MAX))
        idx = np.arange(N_MAX)
        self.prior_info[:, idx, idx] = np.where(self.mask, 1.0 / prior_var, 1.0)
        self.prior_vec = np.einsum("kij,kj->ki", self.prior_info, theta0)
        self.noise_floor_var = np.asarray(cfg.noise_sd, dtype=float) ** 2
        self.filter_gain = 1.0 - math.exp(-cfg.filter_bandwidth_rad_s * dt_s) if cfg.filter_bandwidth_rad_s > 0 else 1.0
        self.channel_rows = {ch: [ROW_NAMES.index(r) for r in rows] for ch, rows in CHANNEL_ROWS.items()}
        self._prior_info_leak = (1.0 - cfg.forgetting) * self.prior_info
        self._prior_vec_leak = (1.0 - cfg.forgetting) * self.prior_vec
        self._detector_gain = 1.0 / cfg.detector_window_steps
        self._noise_gain = 1.0 / cfg.noise_window_steps
        self.reset()

    def reset(self) -> None:
        """Back to the prior: no data, no filter history."""
        self.info = self.prior_info.copy()
        self.vec = self.prior_vec.copy()
        self.theta = self.theta0.copy()
        self.cov = np.linalg.inv(self.info)
        self._last = None  # (s, k, phi) at the previous measurement
        self._yf = None
        self._phif = None
        self.detector = np.zeros(len(ROWS))
        self.noise_var = self.noise_floor_var.copy()
        self._noise_mean = self.noise_floor_var.copy()
        self._noise_n = 0
        self._settle = 0
        self._steps_at_reset: dict[str, int] = {}
        self._inv_var = 1.0 / self.noise_var
        self._inv_sd = np.sqrt(self._inv_var)
        self._estimate = None
        self.residual = np.zeros(len(ROWS))
        self.resets = 0
        self.reset_times_s: list[tuple[float, str]] = []
        self._last_reset_s = {ch: -math.inf for ch in CHANNEL_ROWS}
        self.steps = 0

    def observe(self, t_s: float, x_fast, theta_rad: float, phi_rad: float, surfaces_rad) -> None:
        """One measurement (the controller's, at the start of its step)."""
        cur = _regression(self.prior, x_fast, theta_rad, phi_rad, surfaces_rad)
        last, self._last = self._last, cur
        if last is None:
            return
        y = (cur[0] - last[0]) / self.dt_s - 0.5 * (cur[1] + last[1])
        phi = 0.5 * (cur[2] + last[2])
        if self._yf is None:
            self._yf, self._phif = y, phi
        else:
            a = self.filter_gain
            self._yf += a * (y - self._yf)
            self._phif += a * (phi - self._phif)
        y, phi = self._yf, self._phif
        cfg = self.settings
        # residual test on the prediction of the last solved estimate
        e = y - (phi * self.theta).sum(axis=1)
        nu = e * self._inv_sd
        self.residual = nu
        settling = self._settle > 0  # just after a reset: theta is still the prior, its residual says nothing
        if not settling and t_s >= cfg.detector_warmup_s:  # warm-up: s^2 still settling, no statistic
            self.detector += (nu * nu - self.detector) * self._detector_gain
        if t_s >= cfg.detector_warmup_s and self.detector.max() > cfg.detector_threshold and self._detect(t_s):
            self._yf = None  # the filter's memory straddles the change: restart it, skip this sample
            return
        # equation-error variance: slow EWMA of the prediction residual, frozen while a row looks changed
        quiet = ((self.detector < 0.2 * cfg.detector_threshold) | (t_s < cfg.detector_warmup_s)) & ~settling
        self._noise_n += 1
        gain = max(self._noise_gain, 1.0 / self._noise_n)  # a running mean until the window is full
        e2 = e * e if self._noise_n <= cfg.noise_window_steps else np.minimum(e * e, 9.0 * self.noise_var)
        self._noise_mean = np.where(quiet, self._noise_mean + (e2 - self._noise_mean) * gain, self._noise_mean)
        self.noise_var = np.maximum(self.noise_floor_var, self._noise_mean)
        self._inv_var = 1.0 / self.noise_var
        self._inv_sd = np.sqrt(self._inv_var)
        lam = cfg.forgetting
        wphi = phi * self._inv_var[:, None]
        self.info *= lam
        self.info += wphi[:, :, None] * phi[:, None, :]
        self.info += self._prior_info_leak
        self.vec *= lam
        self.vec += wphi * y[:, None]
        self.vec += self._prior_vec_leak
        self.steps += 1
        if settling or self.steps % cfg.solve_every_steps == 0:
            self.solve()
        if settling:
            self._settle -= 1

    def _detect(self, t_s: float) -> bool:
        """Reset every channel whose rows' residual statistic is above the threshold (holdoff)."""
        cfg = self.settings
        changed = False
        for ch, rows in self.channel_rows.items():
            if np.any(self.detector[rows] > cfg.detector_threshold) and t_s - self._last_reset_s[ch] >= cfg.detector_holdoff_s:
                self.info[rows] = self.prior_info[rows]
                self.vec[rows] = self.prior_vec[rows]
                self.theta[rows] = self.theta0[rows]
                self.cov[rows] = np.linalg.inv(self.info[rows])
                self.detector[rows] = 0.0
                self._last_reset_s[ch] = t_s
                self.resets += 1
                self.reset_times_s.append((t_s, ch))
                self._estimate = None
                self._settle = cfg.solve_every_steps
                self._steps_at_reset[ch] = self.steps
                changed = True
        return changed

    def settled(self, channel: str) -> bool:
        """True once ``channel`` has been reset by the detector and has had ``solve_every_steps``
        samples since (its estimate is then no longer the bare prior)."""
        at = self._steps_at_reset.get(channel)
        return at is not None and self.steps - at >= self.settings.solve_every_steps

    def solve(self) -> None:
        """theta = M^-1 m and Cov = M^-1 for every row (one batched inverse)."""
        self.cov = np.linalg.inv(self.info)
        self.theta = (self.cov @ self.vec[:, :, None])[:, :, 0]
        self._estimate = None

    def estimate(self) -> Estimate:
        """Values and sd of every identified parameter (derivatives and intercepts) at the last solve."""
        if self._estimate is None:
            values, sd = {}, {}
            for i, names in enumerate(ROWS.values()):
                for j, name in enumerate(names):
                    values[name] = float(self.theta[i, j])
                    sd[name] = float(math.sqrt(max(self.cov[i, j, j], 0.0)))
            covs = {row: self.cov[i, :len(names), :len(names)] for i, (row, names) in enumerate(ROWS.items())}
            excited, info_bits = excitation_from_cov(covs, self.prior_var_rows)
            self._estimate = Estimate(values, sd, {}, self.resets, excited, info_bits)
        return self._estimate
