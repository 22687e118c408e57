"""Compiled kernel of the per-step design: the horizon LQ by Riccati recursion (the small matrix
kernels it uses, and the ZOH matrix exponential, are controller.matrix_kernels's).

The horizon problem of controller.lq (paper Sec. IV B, D), in the state x_k = (xi_k, z_k) (11),
xi the 8-state design model and z the three integrators:

    x_{k+1} = Phi x_k + Gamma u_k + phi_k,   Phi = [[Ad, 0], [-dt C Ad, I]],  Gamma = [[Bd], [-dt C Bd]],
                                           phi_k = [cd; dt r_{k+1} - dt C cd]
    stage k = 0..N-1:  rho_k' W rho_k,  rho_k = M_x x_k + M_u u_k + m_k  (14 rows, W diagonal)
        rows 0-2  C xi_{k+1} - r_{k+1}          tracking of P, alpha, beta
        rows 3-5  z_{k+1}                        integrals
        rows 6-8  delta_{k+1} - delta_k          actuator increments
        rows 9-13 [A B] xi_{k+1} + c             accelerations
    terminal: (x_N - x_ss)' P_T (x_N - x_ss)     (P_T = 0 for the paper's law)

is solved by the backward Riccati recursion of its value function V_k(x) = x' P_k x + 2 p_k' x,
then a forward rollout u_k = K_k x_k + k_k. The problem is linear in its data, so extra columns
carry the sensitivity to a constant offset on every r_k (what the LP limiter changes): for those,
x_0 = 0, cd = c = 0, phi_k = [0; dt e_j], the tracking row -e_j and x_ss its offset part.

This is the same quadratic program as the condensed normal equations in controller.lq
(``HorizonLQ.solve_dense``, tested equal); it costs O(N n^3) instead of O((3N)^3) and, compiled
with numba, a few tens of microseconds. Units: rad, rad/s, s as in controller.lq.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from controller.compiled import interruptible
from controller.matrix_kernels import chol3, chol3_solve, expm, mm
from controller.riccati_stage import N_ACT, N_FAST, N_RES, N_X, N_XI, N_Z, TRACKED, _check_zoh, _stage_matrices


@njit(cache=True)
def horizon_riccati(ad, bd, cd, a_fast, b_fast, c, xi0, z0, ref, w, dt, p_term, x_ss, tau):
    """The horizon optimum and its reference sensitivity (module docstring).

    ad (8x8), bd (8x3), cd (8,): the discrete design model; a_fast (5x5) = A, b_fast (5x3) = B, c (5,): the
    continuous accelerations' model; xi0 (8,), z0 (3,); ref (N, 3): r_1..r_N (P rad/s, alpha rad,
    beta rad); w (14,): squared residual weights (tracked, integrals, increments, accelerations);
    dt (s); p_term (11x11) terminal weight (zeros: none); x_ss (11, 4): terminal target for the data
    column and for unit reference offsets; tau (3,) actuator time constants (s). All C-contiguous.

    Returns u (N, 3), du_dr (3N, 3), rates (N, 3) (u_k - delta_k)/tau, drates (3N, 3),
    deflections (N+1, 3) delta_0..delta_N, ddefl (3N, 3) for delta_1..delta_N, k0 (3 x 11) the
    first move's feedback gain on x_0 = (xi0, z0).

    The products with Phi and Gamma use their structure (Phi = [[Ad, 0], [-dt C Ad, I]],
    Gamma = [[Bd], [-dt C Bd]]): P Phi = [(P_xi - dt P_z C) Ad, P_z], P Gamma = (P_xi - dt P_z C) Bd and
    Phi' X = [Ad' (X_xi - dt C' X_z); X_z], Gamma' X = Bd' (X_xi - dt C' X_z). Ad and Bd's actuator
    rows are those of the zero-order hold of first-order actuators (diagonal, else exact zeros;
    checked, ValueError otherwise), which the products skip: 27 us per solve instead of 53 us
    (N = 20, min of batches, this machine). The sums along a row (P Ad, the stage gradients, the
    four columns of the linear terms and of the rollout) are kept in registers, each entry's terms
    added in the same order as the plain loops (tests/test_riccati_bits.py: bit for bit): 0.81 of the
    loop form's time on 1,000 recorded control steps. The stage matrices: controller.riccati_stage.
    """
    n = ref.shape[0]
    ncol = 4  # the data, then unit offsets on the three references
    m_x, m_u, phi_c, m_c = _stage_matrices(ad, bd, cd, a_fast, b_fast, c, dt)
    mxw = np.ascontiguousarray(m_x.T * w)  # (11 x 14) M_x' W
    muw = np.ascontiguousarray(m_u.T * w)  # (3 x 14)
    q = np.empty((N_X, N_X))
    r = np.empty((N_ACT, N_ACT))
    st = np.empty((N_ACT, N_X))  # S' = M_u' W M_x
    mm(mxw, m_x, q, 1.0, 0.0)
    mm(muw, m_u, r, 1.0, 0.0)
    mm(muw, m_x, st, 1.0, 0.0)
    # linear terms q_k = M_x' W m_k, s_k = M_u' W m_k: m_k = m_c + (the references' rows), so
    # q_k = qc + dq r_{k+1} for the data and dq for the offsets (dq_j = dt M_x'W[:, 3+j] - M_x'W[:, j])
    qc = np.zeros(N_X)
    sc = np.zeros(N_ACT)
    for e in range(N_RES):
        for i in range(N_X):
            qc[i] += mxw[i, e] * m_c[e]
        for i in range(N_ACT):
            sc[i] += muw[i, e] * m_c[e]
    dq = np.empty((N_X, N_Z))
    ds = np.empty((N_ACT, N_Z))
    for j in range(N_Z):
        for i in range(N_X):
            dq[i, j] = dt * mxw[i, 3 + j] - mxw[i, j]
        for i in range(N_ACT):
            ds[i, j] = dt * muw[i, 3 + j] - muw[i, j]

    # backward: V_k(x) = x' P x + 2 p' x. Ad = [[E, F], [0, Da]], Bd = [[G], [Db]] (Da, Db diagonal,
    # the actuators' exp(-dt/tau), 1 - exp(-dt/tau)); the products below skip the structural zeros,
    # and the new P is formed on its upper triangle only (it is symmetric).
    _check_zoh(ad, bd, cd)
    da = np.empty(N_ACT)
    db = np.empty(N_ACT)
    for i in range(N_ACT):
        da[i] = ad[N_FAST + i, N_FAST + i]
        db[i] = bd[N_FAST + i, i]
    pk = p_term.copy()
    pv = np.zeros((N_X, ncol))
    mm(p_term, x_ss, pv, -1.0, 0.0)
    gains = np.empty((n, N_ACT, N_X))
    ffs = np.empty((n, N_ACT, ncol))
    ptil = np.empty((N_X, N_XI))  # P_xi - dt P_z C
    xa = np.empty((N_X, N_XI))  # (P Phi)_xi-columns = ptil Ad
    xt = np.empty((N_XI, N_X))  # X_xi - dt C' X_z of X = P Phi
    y = np.empty((N_X, N_ACT))  # P Gamma = ptil Bd
    yt = np.empty((N_XI, N_ACT))
    huu = np.empty((N_ACT, N_ACT))
    chol = np.empty((N_ACT, N_ACT))
    hux = np.empty((N_ACT, N_X))
    hu = np.empty((N_ACT, ncol))
    v = np.empty((N_X, ncol))
    vt = np.empty((N_XI, ncol))
    hx = np.empty((N_X, ncol))
    sol_x = np.empty((N_ACT, N_X))
    sol_u = np.empty((N_ACT, ncol))
    for k in range(n - 1, -1, -1):
        for a in range(N_X):
            for b in range(N_XI):
                ptil[a, b] = pk[a, b]
            for i in range(N_Z):
                ptil[a, TRACKED[i]] -= dt * pk[a, N_XI + i]
        for a in range(N_X):  # xa = ptil Ad, y = ptil Bd (accumulated in registers)
            x0 = x1 = x2 = x3 = x4 = x5 = x6 = x7 = 0.0
            y0 = ptil[a, N_FAST] * db[0]
            y1 = ptil[a, N_FAST + 1] * db[1]
            y2 = ptil[a, N_FAST + 2] * db[2]
            for e in range(N_FAST):
                pae = ptil[a, e]
                x0 += pae * ad[e, 0]
                x1 += pae * ad[e, 1]
                x2 += pae * ad[e, 2]
                x3 += pae * ad[e, 3]
                x4 += pae * ad[e, 4]
                x5 += pae * ad[e, 5]
                x6 += pae * ad[e, 6]
                x7 += pae * ad[e, 7]
                y0 += pae * bd[e, 0]
                y1 += pae * bd[e, 1]
                y2 += pae * bd[e, 2]
            xa[a, 0], xa[a, 1], xa[a, 2], xa[a, 3], xa[a, 4] = x0, x1, x2, x3, x4
            xa[a, 5] = x5 + ptil[a, N_FAST] * da[0]
            xa[a, 6] = x6 + ptil[a, N_FAST + 1] * da[1]
            xa[a, 7] = x7 + ptil[a, N_FAST + 2] * da[2]
            y[a, 0], y[a, 1], y[a, 2] = y0, y1, y2
        for a in range(N_XI):  # xt = X_xi - dt C' X_z, X = [xa, P_z]; yt likewise from y
            for b in range(N_XI):
                xt[a, b] = xa[a, b]
            for b in range(N_Z):
                xt[a, N_XI + b] = pk[a, N_XI + b]
            for b in range(N_ACT):
                yt[a, b] = y[a, b]
        for i in range(N_Z):
            t = TRACKED[i]
            for b in range(N_XI):
                xt[t, b] -= dt * xa[N_XI + i, b]
            for b in range(N_Z):
                xt[t, N_XI + b] -= dt * pk[N_XI + i, N_XI + b]
            for b in range(N_ACT):
                yt[t, b] -= dt * y[N_XI + i, b]
        for i in range(N_ACT):  # huu = R + Gamma' P Gamma, hux = S' + Gamma' P Phi (rows in registers)
            dbi = db[i]
            u0 = r[i, 0] + dbi * yt[N_FAST + i, 0]
            u1 = r[i, 1] + dbi * yt[N_FAST + i, 1]
            u2 = r[i, 2] + dbi * yt[N_FAST + i, 2]
            h0 = st[i, 0] + dbi * xt[N_FAST + i, 0]
            h1 = st[i, 1] + dbi * xt[N_FAST + i, 1]
            h2 = st[i, 2] + dbi * xt[N_FAST + i, 2]
            h3 = st[i, 3] + dbi * xt[N_FAST + i, 3]
            h4 = st[i, 4] + dbi * xt[N_FAST + i, 4]
            h5 = st[i, 5] + dbi * xt[N_FAST + i, 5]
            h6 = st[i, 6] + dbi * xt[N_FAST + i, 6]
            h7 = st[i, 7] + dbi * xt[N_FAST + i, 7]
            h8 = st[i, 8] + dbi * xt[N_FAST + i, 8]
            h9 = st[i, 9] + dbi * xt[N_FAST + i, 9]
            h10 = st[i, 10] + dbi * xt[N_FAST + i, 10]
            for e in range(N_FAST):
                bei = bd[e, i]
                u0 += bei * yt[e, 0]
                u1 += bei * yt[e, 1]
                u2 += bei * yt[e, 2]
                h0 += bei * xt[e, 0]
                h1 += bei * xt[e, 1]
                h2 += bei * xt[e, 2]
                h3 += bei * xt[e, 3]
                h4 += bei * xt[e, 4]
                h5 += bei * xt[e, 5]
                h6 += bei * xt[e, 6]
                h7 += bei * xt[e, 7]
                h8 += bei * xt[e, 8]
                h9 += bei * xt[e, 9]
                h10 += bei * xt[e, 10]
            huu[i, 0], huu[i, 1], huu[i, 2] = u0, u1, u2
            hux[i, 0], hux[i, 1], hux[i, 2], hux[i, 3], hux[i, 4], hux[i, 5] = h0, h1, h2, h3, h4, h5
            hux[i, 6], hux[i, 7], hux[i, 8], hux[i, 9], hux[i, 10] = h6, h7, h8, h9, h10
        # v = P phi_k + p_{k+1} (phi_k's actuator rows are zero)
        for a in range(N_X):
            acc = pv[a, 0]
            for e in range(N_FAST):
                acc += pk[a, e] * phi_c[e]
            for i in range(N_Z):
                acc += pk[a, N_XI + i] * (phi_c[N_XI + i] + dt * ref[k, i])
                v[a, 1 + i] = pv[a, 1 + i] + dt * pk[a, N_XI + i]
            v[a, 0] = acc
        for a in range(N_XI):
            for b in range(ncol):
                vt[a, b] = v[a, b]
        for i in range(N_Z):
            for b in range(ncol):
                vt[TRACKED[i], b] -= dt * v[N_XI + i, b]
        # hu = s_k + Gamma' v; hx = q_k + Phi' v = q_k + [Ad' vt; v_z]
        for i in range(N_ACT):
            acc = sc[i]
            for j in range(N_Z):
                acc += ds[i, j] * ref[k, j]
                hu[i, 1 + j] = ds[i, j]
            hu[i, 0] = acc
            for b in range(ncol):
                hu[i, b] += db[i] * vt[N_FAST + i, b]
            for e in range(N_FAST):
                bei = bd[e, i]
                for b in range(ncol):
                    hu[i, b] += bei * vt[e, b]
        for a in range(N_X):
            acc = qc[a]
            for j in range(N_Z):
                acc += dq[a, j] * ref[k, j]
                hx[a, 1 + j] = dq[a, j]
            hx[a, 0] = acc
            c0, c1, c2, c3 = acc, hx[a, 1], hx[a, 2], hx[a, 3]  # the four columns in registers
            if a >= N_XI:
                c0 += v[a, 0]
                c1 += v[a, 1]
                c2 += v[a, 2]
                c3 += v[a, 3]
            else:
                if a >= N_FAST:
                    d = da[a - N_FAST]
                    c0 += d * vt[a, 0]
                    c1 += d * vt[a, 1]
                    c2 += d * vt[a, 2]
                    c3 += d * vt[a, 3]
                for e in range(N_FAST):
                    aea = ad[e, a]
                    c0 += aea * vt[e, 0]
                    c1 += aea * vt[e, 1]
                    c2 += aea * vt[e, 2]
                    c3 += aea * vt[e, 3]
            hx[a, 0], hx[a, 1], hx[a, 2], hx[a, 3] = c0, c1, c2, c3
        chol3(huu, chol)
        chol3_solve(chol, hux, sol_x)  # Huu^-1 hux
        chol3_solve(chol, hu, sol_u)  # Huu^-1 hu
        for i in range(N_ACT):
            for b in range(N_X):
                gains[k, i, b] = -sol_x[i, b]
            for b in range(ncol):
                ffs[k, i, b] = -sol_u[i, b]
        # P = Q + Phi' P Phi - hux' Huu^-1 hux, upper triangle: Phi' P Phi = [[Ad' xt_xi, Ad' xt_z],
        # [(P Phi)_z,xi, P_zz]], its xi-z block taken as the transpose of the z-xi one (xa's z rows).
        # Every term read is already formed (xt, xa, q, hux), or (zz) the entry itself: P is updated in place.
        for a in range(N_X):  # (blocks without branches: xi-xi, xi-z, z-z; each entry's sum in the same order)
            h0, h1, h2 = hux[0, a], hux[1, a], hux[2, a]
            if a < N_XI:
                a0, a1, a2, a3, a4 = ad[0, a], ad[1, a], ad[2, a], ad[3, a], ad[4, a]
                for b in range(a, N_XI):
                    acc = q[a, b]
                    if a >= N_FAST:
                        acc += da[a - N_FAST] * xt[a, b]
                    acc += a0 * xt[0, b]
                    acc += a1 * xt[1, b]
                    acc += a2 * xt[2, b]
                    acc += a3 * xt[3, b]
                    acc += a4 * xt[4, b]
                    acc -= h0 * sol_x[0, b]
                    acc -= h1 * sol_x[1, b]
                    acc -= h2 * sol_x[2, b]
                    pk[a, b] = acc
                    pk[b, a] = acc
                for b in range(N_XI, N_X):
                    acc = q[a, b] + xa[b, a]
                    acc -= h0 * sol_x[0, b]
                    acc -= h1 * sol_x[1, b]
                    acc -= h2 * sol_x[2, b]
                    pk[a, b] = acc
                    pk[b, a] = acc
            else:
                for b in range(a, N_X):
                    acc = q[a, b] + pk[a, b]
                    acc -= h0 * sol_x[0, b]
                    acc -= h1 * sol_x[1, b]
                    acc -= h2 * sol_x[2, b]
                    pk[a, b] = acc
                    pk[b, a] = acc
            for b in range(ncol):  # p = hx - hux' Huu^-1 hu
                acc = hx[a, b]
                for i in range(N_ACT):
                    acc -= hux[i, a] * sol_u[i, b]
                pv[a, b] = acc
    # forward rollout, all columns at once: x_0 = (xi0, z0) for the data, 0 for the offsets;
    # xi_{k+1} = Ad xi + Bd u + cd (data), z_{k+1} = z + dt (r_{k+1} - C xi_{k+1}) (r = e_j: offsets)
    xi = np.zeros((N_XI, ncol))
    z = np.zeros((N_Z, ncol))
    xi[:, 0] = xi0
    z[:, 0] = z0
    u = np.empty((n, N_ACT))
    du = np.empty((N_ACT * n, N_ACT))
    rates = np.empty((n, N_ACT))
    drates = np.empty((N_ACT * n, N_ACT))
    defl = np.empty((n + 1, N_ACT))
    ddefl = np.empty((N_ACT * n, N_ACT))
    defl[0] = xi0[N_FAST:]
    uk = np.empty((N_ACT, ncol))
    xn = np.empty((N_XI, ncol))
    for k in range(n):
        for i in range(N_ACT):  # the four columns' sums interleaved (each in its own order)
            c0, c1, c2, c3 = ffs[k, i, 0], ffs[k, i, 1], ffs[k, i, 2], ffs[k, i, 3]
            for e in range(N_XI):
                g = gains[k, i, e]
                c0 += g * xi[e, 0]
                c1 += g * xi[e, 1]
                c2 += g * xi[e, 2]
                c3 += g * xi[e, 3]
            for e in range(N_Z):
                g = gains[k, i, N_XI + e]
                c0 += g * z[e, 0]
                c1 += g * z[e, 1]
                c2 += g * z[e, 2]
                c3 += g * z[e, 3]
            uk[i, 0], uk[i, 1], uk[i, 2], uk[i, 3] = c0, c1, c2, c3
        for i in range(N_ACT):
            u[k, i] = uk[i, 0]
            rates[k, i] = (uk[i, 0] - xi[N_FAST + i, 0]) / tau[i]
            for j in range(N_ACT):
                du[N_ACT * k + i, j] = uk[i, 1 + j]
                drates[N_ACT * k + i, j] = (uk[i, 1 + j] - xi[N_FAST + i, 1 + j]) / tau[i]
        for a in range(N_FAST):
            c0, c1, c2, c3 = cd[a], 0.0, 0.0, 0.0
            for e in range(N_XI):
                g = ad[a, e]
                c0 += g * xi[e, 0]
                c1 += g * xi[e, 1]
                c2 += g * xi[e, 2]
                c3 += g * xi[e, 3]
            for i in range(N_ACT):
                g = bd[a, i]
                c0 += g * uk[i, 0]
                c1 += g * uk[i, 1]
                c2 += g * uk[i, 2]
                c3 += g * uk[i, 3]
            xn[a, 0], xn[a, 1], xn[a, 2], xn[a, 3] = c0, c1, c2, c3
        for i in range(N_ACT):
            for j in range(ncol):
                xn[N_FAST + i, j] = da[i] * xi[N_FAST + i, j] + db[i] * uk[i, j]
        xi[:] = xn
        for i in range(N_Z):
            t = TRACKED[i]
            z[i, 0] += dt * (ref[k, i] - xn[t, 0])
            for j in range(N_Z):
                z[i, 1 + j] += dt * ((1.0 if i == j else 0.0) - xn[t, 1 + j])
        for i in range(N_ACT):
            defl[k + 1, i] = xi[N_FAST + i, 0]
            for j in range(N_ACT):
                ddefl[N_ACT * k + i, j] = xi[N_FAST + i, 1 + j]
    return u, du, rates, drates, defl, ddefl, gains[0].copy()


horizon = interruptible(horizon_riccati)


_warmed = False  # set once the kernels are compiled or loaded in this process (forked workers inherit it)


def warm_up() -> None:
    """Compile (or load from numba's cache) both kernels now, not in the first control step."""
    global _warmed
    if _warmed:
        return
    ad = np.eye(N_XI)
    bd = np.vstack([np.zeros((N_FAST, N_ACT)), np.eye(N_ACT)])
    expm(np.zeros((N_XI + N_ACT + 1, N_XI + N_ACT + 1)))
    horizon_riccati(ad, bd, np.zeros(N_XI), np.ones((N_FAST, N_FAST)), np.ones((N_FAST, N_ACT)), np.zeros(N_FAST),
                    np.zeros(N_XI),
                    np.zeros(N_Z), np.zeros((1, N_Z)), np.ones(N_RES), 0.01, np.zeros((N_X, N_X)),
                    np.zeros((N_X, 4)), np.ones(N_ACT))
    _warmed = True
