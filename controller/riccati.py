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
    (N = 20, min of batches, this machine).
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
        for a in range(N_X):  # xa = ptil Ad, y = ptil Bd
            for b in range(N_XI):
                xa[a, b] = 0.0
            for i in range(N_ACT):
                y[a, i] = ptil[a, N_FAST + i] * db[i]
            for e in range(N_FAST):
                pae = ptil[a, e]
                for b in range(N_XI):
                    xa[a, b] += pae * ad[e, b]
                for i in range(N_ACT):
                    y[a, i] += pae * bd[e, i]
            for i in range(N_ACT):
                xa[a, N_FAST + i] += ptil[a, N_FAST + i] * da[i]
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
        for i in range(N_ACT):  # huu = R + Gamma' P Gamma, hux = S' + Gamma' P Phi
            for j in range(N_ACT):
                huu[i, j] = r[i, j] + db[i] * yt[N_FAST + i, j]
            for b in range(N_X):
                hux[i, b] = st[i, b] + db[i] * xt[N_FAST + i, b]
        for e in range(N_FAST):
            for i in range(N_ACT):
                bei = bd[e, i]
                for j in range(N_ACT):
                    huu[i, j] += bei * yt[e, j]
                for b in range(N_X):
                    hux[i, b] += bei * xt[e, b]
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
            if a >= N_XI:
                for b in range(ncol):
                    hx[a, b] += v[a, b]
                continue
            if a >= N_FAST:
                for b in range(ncol):
                    hx[a, b] += da[a - N_FAST] * vt[a, b]
            for e in range(N_FAST):
                aea = ad[e, a]
                for b in range(ncol):
                    hx[a, b] += aea * vt[e, b]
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
        for a in range(N_X):
            for b in range(a, N_X):
                if a < N_XI and b < N_XI:
                    acc = q[a, b]
                    if a >= N_FAST:
                        acc += da[a - N_FAST] * xt[a, b]
                    for e in range(N_FAST):
                        acc += ad[e, a] * xt[e, b]
                elif a < N_XI:
                    acc = q[a, b] + xa[b, a]
                else:
                    acc = q[a, b] + pk[a, b]
                for i in range(N_ACT):
                    acc -= hux[i, a] * sol_x[i, b]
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
        for i in range(N_ACT):
            for j in range(ncol):
                acc = ffs[k, i, j]
                for e in range(N_XI):
                    acc += gains[k, i, e] * xi[e, j]
                for e in range(N_Z):
                    acc += gains[k, i, N_XI + e] * z[e, j]
                uk[i, j] = acc
        for i in range(N_ACT):
            u[k, i] = uk[i, 0]
            rates[k, i] = (uk[i, 0] - xi[N_FAST + i, 0]) / tau[i]
            for j in range(N_ACT):
                du[N_ACT * k + i, j] = uk[i, 1 + j]
                drates[N_ACT * k + i, j] = (uk[i, 1 + j] - xi[N_FAST + i, 1 + j]) / tau[i]
        for a in range(N_FAST):
            for j in range(ncol):
                acc = cd[a] if j == 0 else 0.0
                for e in range(N_XI):
                    acc += ad[a, e] * xi[e, j]
                for i in range(N_ACT):
                    acc += bd[a, i] * uk[i, j]
                xn[a, j] = acc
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


def warm_up() -> None:
    """Compile (or load from numba's cache) both kernels now, not in the first control step."""
    ad = np.eye(N_XI)
    bd = np.vstack([np.zeros((N_FAST, N_ACT)), np.eye(N_ACT)])
    expm(np.zeros((N_XI + N_ACT + 1, N_XI + N_ACT + 1)))
    horizon_riccati(ad, bd, np.zeros(N_XI), np.ones((N_FAST, N_FAST)), np.ones((N_FAST, N_ACT)), np.zeros(N_FAST),
                    np.zeros(N_XI),
                    np.zeros(N_Z), np.zeros((1, N_Z)), np.ones(N_RES), 0.01, np.zeros((N_X, N_X)),
                    np.zeros((N_X, 4)), np.ones(N_ACT))
