"""Filter-error identification: an extended Kalman filter over the states, the turbulence and the derivatives.

Why (measured, docs/identification.md): the equation-error least squares of
:mod:`controller.identification` regresses differenced measurements on measured regressors. In
turbulence the aerodynamic moments depend on the *air-relative* rates P - p_g, R - r_g, Q - q_g while the
gyros measure the inertial ones, and the air-data angles carry the gust angles; the equation error is
then colored (the gusts' correlation times 0.04-1.8 s) and correlated with the regressors through the
aircraft's response and the closed loop, the classical bias of equation-error estimation in process
noise. Sensor noise on the differenced output fed back through the law biases it too. The filter-error
method (Maine & Iliff; Jategaonkar, *Flight Vehicle System Identification*, ch. 5) models both: the
process noise (turbulence) as states with their own dynamics, the sensor noise at the measurement.

Per channel one EKF (lateral: 6 states + 17 parameters; pitch: 4 + 8), time step dt = the control step.
Lateral states: P, R (inertial, stability axes, rad/s), b = V/U (inertial), g_b (sideslip gust, w_y/U),
p_g, r_g (rate gusts, rad/s), then the P, R, Y rows' parameters (identification.ROWS). With
beta_air = atan(b - g_b) and the air-relative rates (Eqs. (1), (3), (5) with the aerodynamic terms at
the air-relative state, the kinematic ones at the inertial state, as both plants fly it)::

    a_P  = (P - p_g, R - r_g, beta_air, da, dr, 1)
    P'   = c_l_pq P Q + c_l_qr Q R + theta_P . a_P
    R'   = c_n_pq P Q - c_l_pq Q R + theta_R . a_P
    b'   = tan(alpha_i) P - R + g/U sin(phi) cos(theta) + theta_Y . (P - p_g, R - r_g, beta_air, dr, 1)
    g_b' = -g_b / tau_b + w,   p_g' = -p_g / tau_p + w,   r_g' = -r_g / tau_r + w
    theta' = 0, with the least squares' stabilized forgetting toward theta_0 (forget())

Pitch states: Q, a = W/U (inertial), g_a (alpha gust, w_z/U), q_g, then the Q, Z rows' parameters::

    a_Q = (Q - q_g, alpha_air, de, 1),  alpha_air = atan(a - g_a)
    Q'  = c_m_pr P R + c_m_p2 (R^2 - P^2) + theta_Q . a_Q
    a'  = Q - tan(beta_i) P + g/U cos(phi) cos(theta) + theta_Z . a_Q

Measurements: P, R, tan(beta) (lateral); Q, tan(alpha) (pitch), each with white noise of the design sd
(``sensor_sd``). Q, theta, phi and the surfaces are known inputs (measured; the other channel's inertial
angle is its filter's state). The turbulence states are first-order Gauss-Markov processes with the
MIL-F-8785C Dryden intensities and scale lengths at the design intensity (:func:`gust_model`): each rate
gust is modelled independently of the velocity gusts (no assumption on the sign of their link, which
the plants resolve through the wind azimuth). The parameters are constant with the least squares' stabilized
forgetting toward the intact set theta_0 and its prior variance Pi: without data the estimate returns to theta_0 and the
covariance to Pi (it never exceeds it: no wind-up), as the least squares' prior term does; the memory is
the least squares' forgetting factor (lam = 0.995 per step: 2 s).

Discretization: mean by Heun's method (second order; inputs at both ends of the step, as the least
squares' midpoint rule), covariance by F = I + dt J + dt^2 J^2 / 2 (J the Jacobian at the step's start),
Joseph-form update. Failure detector: a failure makes the model mispredict the accelerations the
failed surface no longer gives, a persistent bias in the innovations; per measurement a two-sided CUSUM
(Page) of the normalized innovation over its own baseline sd, z = nu / sqrt(max(b, detector_floor)) with
b the mean of nu^2 (a running mean, then an EWMA over ``baseline_window_steps``, frozen while raised):
S+ = max(0, S+ + z - k), S- = max(0, S- - z - k), raised above h (``cusum_drift``, ``cusum_threshold``).
Relative, so that it sees a failure in still air (innovations ~0) as in turbulence (~1). When any of a
channel's measurements is raised, the channel's parameter covariance is reset to the prior's (the mean
kept), at most once per ``detector_holdoff_s``; the pitch channel's only for the elevator's powers and the
intercepts (``pitch_reset_keeps_airframe``: an elevator failure changes nothing else, and re-opened airframe rows
took the first gust-driven innovations after the reset: truth moderate seed 9's C_m_q at 2.2x its value for 1 s,
measured, docs/identification.md). Chosen by measurement (study/detectors.py, docs/identification.md)
over the squared-innovation EWMA, which missed every total rudder loss in light turbulence.

A repeat alarm (a channel already reset once) acts only if the same CUSUM with the baseline floored at
``repeat_alarm_floor`` (1: the filter's own predicted innovation variance) is raised too. In still air the
baseline sits at ``detector_floor`` (the innovations are the reduced model's mismatch, well inside the
filter's own sd), which lets the first failure be seen at all; once the failure is seen and the parameters
re-opened, an excursion within the filter's own sd is no evidence of a second change. Measured (JSBSim, half
elevator at 1 s, still air, study/detector_trace.py): the failure's alarm at 1.01 s was one innovation of
-5.7 sd; 1.2 s later, at the alpha pulse's end, the pitch-rate innovation ran -0.5 .. -1.5 sd for 8 steps over
a baseline of 0.31 and the CUSUM crossed its threshold (a second, false reset at 2.22 s that discarded the
pitch rows' learning); against the filter's sd the same run sums to 1.5 of the 6 needed. In turbulence the
baseline is about 1 and the two statistics agree.
"""

from __future__ import annotations

import math

import numpy as np

from aircraft.derivatives import DerivativeSet
from controller import ident_kernel
from controller.ident_channel import CHANNEL_STATES, ChannelFilter
from controller.ident_settings import CHANNEL_ROWS, ROWS, Estimate, FilterErrorSettings, prior_moments


def gust_model(sigma_fps: float, scale_length_ft: float, span_ft: float, airspeed_fps: float) -> dict:
    """The gust states' model, from the Dryden forms as JSBSim codes them (FGWinds, MIL-STD-1797A;
    aircraft.atmosphere.dryden_parameters is the plants' version). Returns sd (rad, rad/s) and time
    constants (s):

    angle gusts v/U, w/U: sd sigma/U, tau_v = L/(2U) (the first-order filter's (1 - 2T/tau_u) pole);
    p_g: sd 1.9 sigma / sqrt(L b), tau_p = sqrt(L b) / (2.6 U), independent of the others;
    q_g, r_g: the frozen field's q_g = -(1/U) dw_g/dt, r_g = +(1/U) dv_g/dt (aircraft.atmosphere derives the
    signs), low-passed over the span by 1/(1 + tau s), tau = 4b/(pi U) for q_g and 3b/(pi U) for r_g. In
    the banked stability frame the two lags mix (at 72 deg bank the body pitch gust is mostly the NED yaw
    gust's, and the reverse), so both use their mean, tau_c. Their sd: the derivative of a first-order
    process of variance sigma^2 and time constant tau_v has the flat spectrum 2 sigma^2 / tau_v, through
    1/(tau s + 1) the variance sigma^2 / (tau_v tau): sd = sigma / U / sqrt(tau_v tau_c).
    At 10,000 ft, M 0.7, light (sigma 6 ft/s): p_g 0.050, q_g, r_g 0.035 rad/s, angles 0.0080 rad. The truth
    plant's stability-axis gusts in the 72-deg turn, measured over 100 s (study/gust_coupling.py): p_g 0.049,
    q_g 0.036, r_g 0.033 rad/s; r_g is 0.96 correlated with +d(beta_g)/dt through the mean lag (slope 0.96,
    residual sd 0.009) and q_g with -d(alpha_g)/dt (1.08, 0.010) on heading 0; the plants resolve the gusts
    in fixed NED axes, so away from heading 0 the components mix: residual sd 0.016 / 0.013 at 0.3 rad,
    0.028 / 0.020 at 0.6 rad (the paper's turn stays within about 0.15 rad of its initial heading)."""
    u = airspeed_fps
    tau_v = scale_length_ft / (2.0 * u)
    tau_p = math.sqrt(scale_length_ft * span_ft) / (2.6 * u)
    tau_c = 0.5 * (4.0 + 3.0) * span_ft / (math.pi * u)
    return {"angle_sd": sigma_fps / u, "tau_v": tau_v,
            "p_sd": 1.9 * sigma_fps / math.sqrt(scale_length_ft * span_ft), "tau_p": tau_p,
            "rate_sd": sigma_fps / u / math.sqrt(tau_v * tau_c), "tau_c": tau_c}


#: a surface's control powers (one damage scales them together; identification.ROWS names)
SURFACE_POWERS = {"elevator": ("c_m_de", "c_z_de"), "aileron": ("c_l_da", "c_n_da"),
                  "rudder": ("c_l_dr", "c_n_dr", "c_y_dr")}


def control_power_prior(names, theta0: np.ndarray, var: np.ndarray, cfg: FilterErrorSettings) -> np.ndarray:
    """The parameters' prior covariance: the least squares' diagonal prior, except that a surface's control
    powers share an effectiveness factor. A surface failure (area or effectiveness lost, aircraft.damage)
    scales the surface's force, hence every moment it makes, by one factor, so the powers are
    theta_i = (1 + k) theta_0,i + e_i, with k ~ N(0, surface_sd_fraction^2) and independent
    e_i ~ N(0, (independent_sd_fraction theta_0,i)^2) (what a non-proportional change may add):
    Pi_ij = surface_sd_fraction^2 theta_0,i theta_0,j + delta_ij (independent_sd_fraction theta_0,i)^2, each
    variance at least the diagonal prior's floor. Then data on one power (the rudder's yawing moment) inform
    the others (its rolling moment, which the roll gusts hide)."""
    cov = np.diag(var)
    if cfg.surface_sd_fraction <= 0.0:
        return cov
    index = {n: i for i, n in enumerate(names)}
    for powers in SURFACE_POWERS.values():
        idx = [index[n] for n in powers if n in index]
        for a in idx:
            for b in idx:
                cov[a, b] = cfg.surface_sd_fraction ** 2 * theta0[a] * theta0[b]
            cov[a, a] += (cfg.independent_sd_fraction * theta0[a]) ** 2
            if theta0[a] == 0.0:  # a power that is zero intact: its own (floor) prior
                cov[a, a] = var[a]
    return cov



class FilterErrorIdentifier:
    """Same interface as controller.identification.OnlineIdentifier: ``observe(t, x, theta, phi, surfaces)``
    every control step; ``estimate()``; ``settled(channel)``; ``resets``."""

    def __init__(self, prior: DerivativeSet, dt_s: float, settings):
        self.settings = settings
        self.cfg = cfg = settings.ekf
        self.prior = prior
        self.dt_s = dt_s
        self.theta0_rows, self.prior_var_rows = prior_moments(prior, settings)
        gusts = gust_model(cfg.turbulence_sigma_fps, cfg.scale_length_ft, cfg.span_ft, prior.u_bar_fps)
        if cfg.turbulence_sigma_fps == 0.0:  # still air assumed: the gust states kept, their variance ~0
            gusts = gust_model(1e-6, cfg.scale_length_ft, cfg.span_ft, prior.u_bar_fps)
        self._layout()
        ident_kernel.warm_up()
        self.filters = {}
        for ch, rows in CHANNEL_ROWS.items():
            th0 = np.concatenate([self.theta0_rows[r] for r in rows])
            names = [n for r in rows for n in ROWS[r]]
            cov = control_power_prior(names, th0, np.concatenate([self.prior_var_rows[r] for r in rows]), cfg)
            self.filters[ch] = ChannelFilter(ch, prior, dt_s, th0, cov, cfg, gusts, settings.forgetting,
                                              settings.solve_every_steps)
        self.reset()

    def _layout(self) -> None:
        """Index arrays for estimate(): every parameter in the filters' order, the derivatives among them,
        each row's derivative block in its channel's parameter covariance (padded to 5 x 5 with 1)."""
        names, deriv_idx, row_ix, logvar0 = [], [], [], []
        for ch, rows in CHANNEL_ROWS.items():
            k = 0
            for row in rows:
                idx = [k + j for j, n in enumerate(ROWS[row]) if not n.startswith("b_")]
                row_ix.append((ch == "lateral", np.ix_(idx, idx), len(idx)))
                var0 = self.prior_var_rows[row][[j for j, n in enumerate(ROWS[row]) if not n.startswith("b_")]]
                logvar0.append(float(np.sum(np.log(var0))))
                for j, n in enumerate(ROWS[row]):
                    if not n.startswith("b_"):
                        deriv_idx.append(len(names))
                    names.append(n)
                k += len(ROWS[row])
        self._names = names
        self._deriv_idx = np.array(deriv_idx)
        self._deriv_names = [names[i] for i in deriv_idx]
        self._deriv_var0 = np.concatenate([self.prior_var_rows[r] for rows in CHANNEL_ROWS.values() for r in rows])[deriv_idx]
        self._row_ix = row_ix
        self._row_logvar0 = np.array(logvar0)
        self._info_blocks = np.tile(np.eye(5), (len(row_ix), 1, 1))
        # estimate()'s gathers from the two channels' covariances laid end to end (lateral n x n, then pitch):
        # the parameters' variances, and each row's derivative block into its padded 5 x 5 slot
        sizes = {ch: (len(rows), sum(len(ROWS[r]) for r in rows)) for ch, rows in CHANNEL_ROWS.items()}
        n_x = {ch: len(CHANNEL_STATES[ch]) for ch in CHANNEL_ROWS}
        dims = {ch: n_x[ch] + sizes[ch][1] for ch in CHANNEL_ROWS}
        base = {"lateral": 0, "pitch": dims["lateral"] ** 2}
        var_idx = [base[ch] + (n_x[ch] + j) * (dims[ch] + 1) for ch in CHANNEL_ROWS for j in range(sizes[ch][1])]
        src, dest = [], []
        for k, (is_lat, ix, n) in enumerate(row_ix):
            ch = "lateral" if is_lat else "pitch"
            rows_i, cols_i = ix
            for a in range(n):
                for b in range(n):
                    src.append(base[ch] + (n_x[ch] + int(rows_i[a, 0])) * dims[ch] + n_x[ch] + int(cols_i[0, b]))
                    dest.append(k * 25 + a * 5 + b)
        self._var_idx, self._block_src, self._block_dest = np.array(var_idx), np.array(src), np.array(dest)

    def reset(self) -> None:
        self._last = None
        self._nu = np.zeros(5)
        self._channel_of = np.array([0, 0, 0, 1, 1])
        self._short, self._base, self._up, self._down, self._up1, self._down1 = (np.zeros(5) for _ in range(6))
        self._base_n = np.zeros(2)
        cfg = self.cfg
        self._monitor_c = np.array([1.0 / cfg.detector_window_steps, 1.0 / cfg.baseline_window_steps, cfg.detector_floor,
                                    cfg.cusum_drift, cfg.cusum_threshold, cfg.detector_warmup_s, cfg.detector_window_steps,
                                    1.0 if cfg.adapt_turbulence else 0.0, cfg.turbulence_window_steps,
                                    cfg.turbulence_scale_bounds[0] ** 2, cfg.turbulence_scale_bounds[1] ** 2,
                                    cfg.repeat_alarm_floor])
        self.turbulence_scale = 1.0
        for flt in self.filters.values():
            flt.gust_scale = 1.0
        self.resets = 0
        self.reset_times_s: list[tuple[float, str]] = []
        self._last_reset_s = {ch: -math.inf for ch in self.filters}
        self._steps_at_reset: dict[str, int] = {}
        self.steps = 0
        self._estimate = None
        self.residual = {}

    def observe(self, t_s: float, x_fast, theta_rad: float, phi_rad: float, surfaces_rad) -> None:
        """One measurement (the controller's, at the start of its step)."""
        p, q, r, alpha, beta = x_fast
        de, da, dr = surfaces_rad
        g_u = self.prior.g_ft_s2 / self.prior.u_bar_fps
        ct = math.cos(theta_rad)
        cur = (p, q, r, math.tan(alpha), math.tan(beta), g_u * math.sin(phi_rad) * ct, g_u * math.cos(phi_rad) * ct,
               de, da, dr)
        last, self._last = self._last, cur
        lat, pit = self.filters["lateral"], self.filters["pitch"]
        z_lat = np.array([p, r, cur[4]])
        z_pit = np.array([q, cur[3]])
        if last is None:
            lat.start(z_lat)
            pit.start(z_pit)
            return
        # the other channel's inertial angle: its filter's state (tan of the inertial angle)
        tan_b = lat.x[2]
        tan_a = pit.x[1]
        nu_p = pit.step((last[0], last[2], tan_b, last[6], last[7]), (p, r, tan_b, cur[6], de), z_pit)
        nu_l = lat.step((last[1], tan_a, last[5], last[8], last[9]), (q, tan_a, cur[5], da, dr), z_lat)
        self.steps += 1
        if self.steps % self.settings.solve_every_steps == 0:
            lat.forget()
            pit.forget()
            self._estimate = None  # the snapshot is refreshed at this rate, as the least squares' solve
        self.residual = {"lateral": nu_l, "pitch": nu_p}
        self._nu[:3] = nu_l
        self._nu[3:] = nu_p
        self._detect(t_s)

    def _detect(self, t_s: float) -> None:
        """The change detector and the turbulence adaptation on this step's normalized innovations ``self._nu``
        (compiled: ident_kernel.monitor; see the module docstring): turbulence intensity by covariance matching
        on the angle measurements' innovations (beta, alpha: gust-dominated, barely moved by a surface
        failure), frozen while a measurement is raised; a channel whose alarm acts has its parameters reset."""
        lat, pit = self.filters["lateral"], self.filters["pitch"]
        scale, fired_lat, fired_pit, conf_lat, conf_pit = ident_kernel.monitor(
            self._nu, self._channel_of, self._short, self._base, self._up, self._down, self._up1, self._down1,
            self._base_n, t_s, self._monitor_c, self.turbulence_scale)
        self.turbulence_scale = lat.gust_scale = pit.gust_scale = scale
        for ch, fired, confirmed, idx in (("lateral", fired_lat, conf_lat, slice(0, 3)),
                                          ("pitch", fired_pit, conf_pit, slice(3, 5))):
            # a channel's repeat alarm acts only if it also stands against the filter's own innovation sd
            # (repeat_alarm_floor; the module docstring)
            if (fired and t_s - self._last_reset_s[ch] >= self.cfg.detector_holdoff_s
                    and (confirmed or ch not in self._steps_at_reset)):
                self.filters[ch].reset_parameters()
                self._short[idx] = 0.0
                self._up1[idx] = 0.0
                self._down1[idx] = 0.0
                self._last_reset_s[ch] = t_s
                self._steps_at_reset[ch] = self.steps
                self.resets += 1
                self.reset_times_s.append((t_s, ch))

    @property
    def detector(self) -> dict:
        """Per channel, the short EWMA of each measurement's squared normalized innovation (a view)."""
        return {"lateral": self._short[:3], "pitch": self._short[3:]}

    @property
    def baseline(self) -> dict:
        """Per channel, each measurement's baseline mean of nu^2 (a view)."""
        return {"lateral": self._base[:3], "pitch": self._base[3:]}

    def settled(self, channel: str) -> bool:
        """True once ``channel``'s detector has fired and ``solve_every_steps`` samples have followed."""
        at = self._steps_at_reset.get(channel)
        return at is not None and self.steps - at >= self.settings.solve_every_steps

    def estimate(self) -> Estimate:
        """Values and sd of every identified parameter (derivatives and intercepts), as of the last
        ``solve_every_steps`` boundary (the guard reads it at that rate; the filter runs every step); the
        excitation measures of controller.ident_settings.Estimate (the same as excitation_from_cov). The
        arithmetic in one compiled call (ident_kernel.gather; estimate_reference is the same in numpy, bit-equal)."""
        if self._estimate is None:
            lat, pit = self.filters["lateral"], self.filters["pitch"]
            th, sd, excited, bits = ident_kernel.gather(
                lat.x[lat.n_x:], pit.x[pit.n_x:], lat.cov, pit.cov, self._var_idx, self._deriv_idx, self._deriv_var0,
                self._block_src, self._block_dest, self._info_blocks, self._row_logvar0, math.log(2.0))
            self._estimate = Estimate(dict(zip(self._names, th.tolist())), dict(zip(self._names, sd.tolist())), {},
                                      self.resets, dict(zip(self._deriv_names, excited.tolist())),
                                      dict(zip(ROWS, bits.tolist())))
        return self._estimate

    def estimate_reference(self) -> Estimate:
        """estimate() in numpy (the reference the compiled gather is tested bit-equal to); not cached."""
        lat, pit = self.filters["lateral"], self.filters["pitch"]
        th = np.concatenate((lat.x[lat.n_x:], pit.x[pit.n_x:]))
        flat = np.concatenate((lat.cov.ravel(), pit.cov.ravel()))  # gathers by index (_layout): one copy
        var = np.maximum(flat[self._var_idx], 0.0)
        values = dict(zip(self._names, th.tolist()))
        sd = dict(zip(self._names, np.sqrt(var).tolist()))
        excited = dict(zip(self._deriv_names, np.minimum(np.maximum(1.0 - var[self._deriv_idx] / self._deriv_var0,
                                                                    0.0), 1.0).tolist()))
        blocks = np.tile(np.eye(5), (len(self._row_ix), 1, 1))
        blocks.reshape(-1)[self._block_dest] = flat[self._block_src]
        sign, logdet = np.linalg.slogdet(blocks)
        bits = np.where(sign > 0, 0.5 * (self._row_logvar0 - logdet) / math.log(2.0), np.inf)
        info_bits = dict(zip(ROWS, np.maximum(bits, 0.0).tolist()))
        return Estimate(values, sd, {}, self.resets, excited, info_bits)
