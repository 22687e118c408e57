"""The filter-error estimator's per-step arithmetic, compiled (numba): one call per channel per step.

:class:`controller.ident_channel.ChannelFilter` keeps the Python reference (``f_jac``, ``step_reference``,
``forget_reference``); these kernels compute the same equations (tested equal to 1e-12) in a few tens of
microseconds instead of ~0.4 ms. Equations and units: controller.ident_ekf's docstring.

Model constants ``c``: lateral (kind 0) c_l_pq, c_l_qr, c_n_pq, tau_v, tau_p, tau_c, link;
pitch (kind 1) c_m_pr, c_m_p2, tau_v, tau_c, link. Inputs ``u``: lateral (Q, tan alpha_i, g/U sin phi cos
theta, da, dr); pitch (P, R, tan beta_i, g/U cos phi cos theta, de).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from controller.compiled import interruptible

LATERAL, PITCH = 0, 1


@njit(cache=True)
def _model(kind, x, u, c, xd, J, want_jac):
    """x_dot into xd (and the Jacobian into J when want_jac; J's unwritten entries must be 0)."""
    n = x.size
    for i in range(n):
        xd[i] = 0.0
    if kind == LATERAL:
        p, r, b, gb, pg, rg = x[0], x[1], x[2], x[3], x[4], x[5]
        q, tan_a, grav, da, dr = u[0], u[1], u[2], u[3], u[4]
        l_pq, l_qr, n_pq, tau_v, tau_p, tau_c, link = c[0], c[1], c[2], c[3], c[4], c[5], c[6]
        e = b - gb
        beta_air = math.atan(e)
        dbeta = 1.0 / (1.0 + e * e)
        pa, ra = p - pg, r - rg
        tp = x[6:12]
        tr = x[12:18]
        ty = x[18:23]
        xd[0] = l_pq * p * q + l_qr * q * r + tp[0] * pa + tp[1] * ra + tp[2] * beta_air + tp[3] * da + tp[4] * dr + tp[5]
        xd[1] = n_pq * p * q - l_pq * q * r + tr[0] * pa + tr[1] * ra + tr[2] * beta_air + tr[3] * da + tr[4] * dr + tr[5]
        xd[2] = tan_a * p - r + grav + ty[0] * pa + ty[1] * ra + ty[2] * beta_air + ty[3] * dr + ty[4]
        xd[3] = -gb / tau_v
        xd[4] = -pg / tau_p
        xd[5] = (-rg - link * gb / tau_v) / tau_c
        if want_jac:
            dp = (l_pq * q, n_pq * q, tan_a)
            drr = (l_qr * q, -l_pq * q, -1.0)
            for i in range(3):
                t0 = x[6 + 6 * i] if i < 2 else ty[0]
                t1 = x[7 + 6 * i] if i < 2 else ty[1]
                t2 = x[8 + 6 * i] if i < 2 else ty[2]
                J[i, 0] = dp[i] + t0
                J[i, 1] = drr[i] + t1
                J[i, 2] = t2 * dbeta
                J[i, 3] = -t2 * dbeta
                J[i, 4] = -t0
                J[i, 5] = -t1
            reg = (pa, ra, beta_air, da, dr, 1.0)
            for j in range(6):
                J[0, 6 + j] = reg[j]
                J[1, 12 + j] = reg[j]
            J[2, 18] = pa
            J[2, 19] = ra
            J[2, 20] = beta_air
            J[2, 21] = dr
            J[2, 22] = 1.0
            J[3, 3] = -1.0 / tau_v
            J[4, 4] = -1.0 / tau_p
            J[5, 5] = -1.0 / tau_c
            J[5, 3] = -link / (tau_v * tau_c)
    else:
        qq, a, ga, qg = x[0], x[1], x[2], x[3]
        p, r, tan_b, grav, de = u[0], u[1], u[2], u[3], u[4]
        m_pr, m_p2, tau_v, tau_c, link = c[0], c[1], c[2], c[3], c[4]
        e = a - ga
        alpha_air = math.atan(e)
        dalpha = 1.0 / (1.0 + e * e)
        qa = qq - qg
        tq = x[4:8]
        tz = x[8:12]
        xd[0] = m_pr * p * r + m_p2 * (r * r - p * p) + tq[0] * qa + tq[1] * alpha_air + tq[2] * de + tq[3]
        xd[1] = qq - tan_b * p + grav + tz[0] * qa + tz[1] * alpha_air + tz[2] * de + tz[3]
        xd[2] = -ga / tau_v
        xd[3] = (-qg - link * ga / tau_v) / tau_c
        if want_jac:
            for i in range(2):
                t0 = x[4 + 4 * i]
                t1 = x[5 + 4 * i]
                J[i, 0] = (1.0 if i == 1 else 0.0) + t0
                J[i, 1] = t1 * dalpha
                J[i, 2] = -t1 * dalpha
                J[i, 3] = -t0
            reg = (qa, alpha_air, de, 1.0)
            for j in range(4):
                J[0, 4 + j] = reg[j]
                J[1, 8 + j] = reg[j]
            J[2, 2] = -1.0 / tau_v
            J[3, 3] = -1.0 / tau_c
            J[3, 2] = -link / (tau_v * tau_c)


@njit(cache=True)
def _step(kind, x, P, u0, u1, c, z, H, meas_var, Q_kin, Q_gust, gust_scale, dt, nu):
    """Predict over one step (Heun on the mean; F = I + dt J + dt^2 J^2 / 2 on the covariance; + Q), then
    the Joseph-form update with z; x and P updated in place, normalized innovations into nu. The process
    noise is Q_kin + gust_scale Q_gust."""
    n = x.size
    m = z.size
    xd0 = np.empty(n)
    xd1 = np.empty(n)
    J = np.zeros((n, n))
    _model(kind, x, u0, c, xd0, J, True)
    x1 = x + dt * xd0
    _model(kind, x1, u1, c, xd1, J, False)
    for i in range(n):
        x[i] += 0.5 * dt * (xd0[i] + xd1[i])
    F = np.eye(n) + dt * J + (0.5 * dt * dt) * (J @ J)
    Pp = F @ P @ F.T + Q_kin + gust_scale * Q_gust
    PHt = Pp @ H.T
    S = H @ PHt
    for i in range(m):
        S[i, i] += meas_var[i]
    K = PHt @ np.linalg.inv(S)
    innov = z - H @ x
    x += K @ innov
    A = np.eye(n) - K @ H
    Pn = A @ Pp @ A.T
    for i in range(n):
        for j in range(n):
            s = 0.0
            for k in range(m):
                s += K[i, k] * meas_var[k] * K[j, k]
            Pn[i, j] += s
    for i in range(n):
        for j in range(i, n):
            v = 0.5 * (Pn[i, j] + Pn[j, i])
            P[i, j] = v
            P[j, i] = v
    for i in range(m):
        nu[i] = innov[i] / math.sqrt(S[i, i])


@njit(cache=True)
def _forget(x, P, nx, lam, prior_info, prior_info_theta0):
    """Stabilized forgetting of the parameter block (controller.ident_channel.ChannelFilter.forget_reference)."""
    ptt = P[nx:, nx:].copy()
    pxt = P[:nx, nx:].copy()
    info = np.linalg.inv(ptt)
    new_info = lam * info + (1.0 - lam) * prior_info
    new_ptt = np.linalg.inv(new_info)
    new_ptt = 0.5 * (new_ptt + new_ptt.T)
    th = x[nx:].copy()
    x[nx:] = new_ptt @ (lam * (info @ th) + (1.0 - lam) * prior_info_theta0)
    gain = pxt @ info
    new_pxt = gain @ new_ptt
    P[:nx, :nx] += new_pxt @ gain.T - pxt @ gain.T
    P[:nx, nx:] = new_pxt
    P[nx:, :nx] = new_pxt.T
    P[nx:, nx:] = new_ptt


@njit(cache=True)
def _monitor(nu, channel_of, short, base, up, down, up1, down1, base_n, t_s, c, scale):
    """The change detector and the turbulence adaptation of FilterErrorIdentifier.observe (its docstring and
    controller.ident_ekf's), one step: nu (5,) the normalized innovations (P, R, beta, Q, alpha), channel_of
    (5,) 0 lateral / 1 pitch; short, base, up, down, up1, down1 (5,) and base_n (2,) updated in place; c = (gain,
    slow, floor, drift, threshold, warm-up s, armed after n, adapt 0/1, turbulence window, scale min, scale max,
    repeat floor). up1, down1: the same CUSUM over the baseline floored at the repeat floor (the filter's own
    innovation variance, 1: what a repeat alarm must also show), reset by the caller when an alarm acts.
    Returns (the new turbulence scale, lateral raised, pitch raised, lateral's repeat statistic raised too,
    pitch's)."""
    gain, slow, floor, drift, thresh, warm, arm_n, adapt, tw, smin, smax = (c[0], c[1], c[2], c[3], c[4], c[5],
                                                                          c[6], c[7], c[8], c[9], c[10])
    floor1 = max(floor, c[11])
    m = nu.size
    held = False  # a measurement raised: the turbulence adaptation waits
    for i in range(m):
        if short[i] > 3.0 * max(base[i], floor) or max(up[i], down[i]) > 0.5 * thresh:
            held = True
    if adapt > 0.0 and not held:
        e = scale * 0.5 * (nu[2] * nu[2] + nu[4] * nu[4])
        scale = min(max(scale + (e - scale) / tw, smin), smax)
    for i in range(m):
        short[i] += (nu[i] * nu[i] - short[i]) * gain
    fired = np.zeros(2, dtype=np.bool_)
    confirmed = np.zeros(2, dtype=np.bool_)
    if t_s < warm:
        return scale, False, False, False, False
    for ch in range(2):
        raised = False
        raised1 = False
        for i in range(m):
            if channel_of[i] != ch:
                continue
            z = nu[i] / math.sqrt(max(base[i], floor))
            up[i] = max(0.0, up[i] + z - drift)
            down[i] = max(0.0, down[i] - z - drift)
            if up[i] > thresh or down[i] > thresh:
                raised = True
            z1 = nu[i] / math.sqrt(max(base[i], floor1))
            up1[i] = max(0.0, up1[i] + z1 - drift)
            down1[i] = max(0.0, down1[i] - z1 - drift)
            if up1[i] > thresh or down1[i] > thresh:
                raised1 = True
        if raised and base_n[ch] >= arm_n:
            for i in range(m):
                if channel_of[i] == ch:
                    up[i] = 0.0
                    down[i] = 0.0
            fired[ch] = True
            confirmed[ch] = raised1
        else:  # the baseline: a running mean, then an EWMA; frozen while raised
            base_n[ch] += 1
            g = max(1.0 / base_n[ch], slow)
            for i in range(m):
                if channel_of[i] == ch:
                    base[i] += (nu[i] * nu[i] - base[i]) * g
    return scale, fired[0], fired[1], confirmed[0], confirmed[1]


@njit(cache=True)
def _gather(th_lat, th_pit, cov_lat, cov_pit, var_idx, deriv_idx, deriv_var0, block_src, block_dest, blocks,
            row_logvar0, ln2):
    """FilterErrorIdentifier.estimate's arithmetic in one call (its numpy form, element by element in the same
    order: bit-equal, tests/test_ident_filter_error.py): the parameters th (lateral's then pitch's), their
    variances from the two covariances laid end to end (flat indices var_idx; below 0 -> 0, as np.maximum),
    the derivatives' excitation 1 - var / var0 clipped to [0, 1], and each row's information in bits
    0.5 (log det Pi_row - log det Cov_row) / ln 2 (ln2 = math.log(2.0); inf where the block is not positive
    definite, then at least 0), the row blocks gathered into ``blocks`` (k, 5, 5; padding kept).
    Returns (th, sd, excited, bits)."""
    n_lat, n_pit = th_lat.size, th_pit.size
    th = np.empty(n_lat + n_pit)
    th[:n_lat] = th_lat
    th[n_lat:] = th_pit
    flat_lat = cov_lat.ravel()
    flat_pit = cov_pit.ravel()
    n0 = flat_lat.size
    var = np.empty(var_idx.size)
    sd = np.empty(var_idx.size)
    for k in range(var_idx.size):
        i = var_idx[k]
        a = flat_lat[i] if i < n0 else flat_pit[i - n0]
        v = a if (a >= 0.0 or a != a) else 0.0  # np.maximum(a, 0.0)
        var[k] = v
        sd[k] = math.sqrt(v)
    excited = np.empty(deriv_idx.size)
    for k in range(deriv_idx.size):
        e = 1.0 - var[deriv_idx[k]] / deriv_var0[k]
        e = e if (e >= 0.0 or e != e) else 0.0
        excited[k] = e if (e <= 1.0 or e != e) else 1.0  # np.minimum(np.maximum(e, 0), 1)
    flat_blocks = blocks.reshape(-1)
    for k in range(block_src.size):
        i = block_src[k]
        flat_blocks[block_dest[k]] = flat_lat[i] if i < n0 else flat_pit[i - n0]
    bits = np.empty(blocks.shape[0])
    for k in range(blocks.shape[0]):
        sign, logdet = np.linalg.slogdet(blocks[k])
        b = 0.5 * (row_logvar0[k] - logdet) / ln2 if sign > 0 else math.inf
        bits[k] = b if (b >= 0.0 or b != b) else 0.0
    return th, sd, excited, bits


step = interruptible(_step)
forget = interruptible(_forget)
monitor = interruptible(_monitor)
gather = interruptible(_gather)


def warm_up() -> None:
    """Compile (or load from numba's cache) the kernels now, not in the first control step."""
    for kind, n, nx, m in ((LATERAL, 23, 6, 3), (PITCH, 12, 4, 2)):
        x = np.zeros(n)
        P = np.eye(n)
        c = np.ones(7)
        _step(kind, x, P, np.zeros(5), np.zeros(5), c, np.zeros(m), np.eye(m, n), np.ones(m), np.eye(n), np.eye(n),
              1.0, 0.01, np.zeros(m))
        _forget(x, P, nx, 0.99, np.eye(n - nx), np.zeros(n - nx))
    _monitor(np.zeros(5), np.array([0, 0, 0, 1, 1]), np.zeros(5), np.zeros(5), np.zeros(5), np.zeros(5),
             np.zeros(5), np.zeros(5), np.zeros(2), 0.0, np.ones(12), 1.0)
    one = np.array([0])
    _gather(np.zeros(17), np.zeros(8), np.eye(23), np.eye(12), one, one, np.ones(1), one, one,
            np.tile(np.eye(5), (5, 1, 1)), np.zeros(5), math.log(2.0))
