"""The guard's closed-loop check (controller.model_guard.IdentifiedModel.closed_loop_check), compiled: the
candidate law's first-move gain K_0 alone (the quadratic half of controller.riccati.horizon_riccati's backward
recursion, its very lines: the linear terms, the other stages' gains and the forward rollout are not needed;
tests/test_ident_filter_error.py: bit-equal to horizon_riccati's k0), the closed loop's spectral radii by
LAPACK's dgeev, and the whole check in one call."""

from __future__ import annotations

import math

import numpy as np
from numba import njit, types
from numba.np.linalg import _LAPACK

from controller.compiled import interruptible
from controller.design_kernel import _model_at
from controller.matrix_kernels import chol3, chol3_solve, mm
from controller.riccati_stage import N_ACT, N_FAST, N_X, N_XI, N_Z, TRACKED, _check_zoh, _stage_matrices


@njit(cache=True)
def _first_gain(ad, bd, cd, a_fast, b_fast, c, w, dt, p_term, n_steps):
    """K_0 (3 x 11), the first move's feedback gain on x_0 = (xi_0, z_0) of the horizon LQ over ``n_steps``
    stages (controller.riccati.horizon_riccati's arguments of the same names: the design model, the
    continuous accelerations' model, the squared residual weights w, dt (s), the terminal weight p_term).
    K_0 does not depend on the data (initial state, references, terminal target)."""
    m_x, m_u, phi_c, m_c = _stage_matrices(ad, bd, cd, a_fast, b_fast, c, dt)
    mxw = np.ascontiguousarray(m_x.T * w)  # (11 x 14) M_x' W
    muw = np.ascontiguousarray(m_u.T * w)  # (3 x 14)
    q = np.empty((N_X, N_X))
    r = np.empty((N_ACT, N_ACT))
    st = np.empty((N_ACT, N_X))  # S' = M_u' W M_x
    mm(mxw, m_x, q, 1.0, 0.0)
    mm(muw, m_u, r, 1.0, 0.0)
    mm(muw, m_x, st, 1.0, 0.0)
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
    ptil = np.empty((N_X, N_XI))  # P_xi - dt P_z C
    xa = np.empty((N_X, N_XI))  # (P Phi)_xi-columns = ptil Ad
    xt = np.empty((N_XI, N_X))  # X_xi - dt C' X_z of X = P Phi
    y = np.empty((N_X, N_ACT))  # P Gamma = ptil Bd
    yt = np.empty((N_XI, N_ACT))
    huu = np.empty((N_ACT, N_ACT))
    chol = np.empty((N_ACT, N_ACT))
    hux = np.empty((N_ACT, N_X))
    sol_x = np.empty((N_ACT, N_X))
    k0 = np.empty((N_ACT, N_X))
    for k in range(n_steps - 1, -1, -1):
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
        chol3(huu, chol)
        chol3_solve(chol, hux, sol_x)  # Huu^-1 hux
        if k == 0:  # the first move's gain; P_0 is not needed
            for i in range(N_ACT):
                for b in range(N_X):
                    k0[i, b] = -sol_x[i, b]
            break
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
    return k0


#: LAPACK's real dgeev as numba binds it (numba.np.linalg, scipy's LAPACK): numba's own np.linalg.eigvals of a real
#: matrix refuses complex eigenvalues, and its complex path (zgeev) costs 3x
_DGEEV = _LAPACK().numba_ez_rgeev(types.float64)
_KIND_D, _JOB_N = ord("d"), ord("N")


@njit(cache=True)
def _spectral_radius(a):
    """max |lambda| of the real square matrix ``a`` (eigenvalues only, dgeev: numpy.linalg.eigvals's routine)."""
    n = a.shape[0]
    acpy = np.asfortranarray(a)
    wr = np.empty(n)
    wi = np.empty(n)
    vl = np.empty(1)
    vr = np.empty(1)
    info = _DGEEV(_KIND_D, _JOB_N, _JOB_N, n, acpy.ctypes, n, wr.ctypes, wi.ctypes, vl.ctypes, 1, vr.ctypes, 1)
    if info != 0:
        raise ValueError("dgeev did not converge")
    r = 0.0
    for i in range(n):
        r = max(r, math.hypot(wr[i], wi[i]))
    acpy[0, 0] = vl[0] + vr[0]  # keep the buffers alive past the call (.ctypes does not)
    return r


@njit(cache=True)
def _loop_radii(ad_own, bd_own, ad_old, bd_old, f, fz, tracked, dt):
    """The guard's closed-loop check (controller.model_guard.IdentifiedModel.closed_loop_check): the spectral
    radius of the (n + 3)-square map (xi_k, z_k) -> (xi_{k+1}, z_{k+1}) of the law (F, F_z) around each
    plant (ad, bd), as model_guard.loop_matrix builds it (tracked: the rows the integrators see). Returns
    (radius around the own model, radius around the last accepted one)."""
    n = ad_own.shape[0]
    m = tracked.size
    f = np.ascontiguousarray(f)
    fz = np.ascontiguousarray(fz)
    out = np.empty(2)
    mat = np.empty((n + m, n + m))
    for k in range(2):
        ad = ad_own if k == 0 else ad_old
        bd = np.ascontiguousarray(bd_own if k == 0 else bd_old)
        axx = ad + bd @ f
        axz = bd @ fz
        mat[:n, :n] = axx
        mat[:n, n:] = axz
        for i in range(m):
            for j in range(n):
                mat[n + i, j] = -dt * axx[tracked[i], j]
            for j in range(m):
                mat[n + i, n + j] = (1.0 if i == j else 0.0) - dt * axz[tracked[i], j]
        out[k] = _spectral_radius(mat)
    return out[0], out[1]


@njit(cache=True)
def _check_radii(cand, old, p, q, r, alpha, beta, theta, phi, tau, dt, w, p_term, n_steps, tracked):
    """The whole closed-loop check of model_guard.IdentifiedModel.closed_loop_check in one compiled call, with
    the law's own kernels: the candidate's and the last accepted set's design models (packed sets,
    controller.design_kernel._model_at) at X1 = (p, q, r, alpha, beta), theta, phi; the candidate's law's
    first-move gains K_0 (_first_gain: w the stage weights, p_term the terminal weight, n_steps the horizon,
    as HorizonLQ.first_move_gains); then _loop_radii."""
    a, b, c, ad, bd, cd = _model_at(cand, p, q, r, alpha, beta, theta, phi, tau, dt)
    n_xi = ad.shape[0]
    k0 = _first_gain(ad, bd, cd, a, b, c, w, dt, p_term, n_steps)
    ad_old, bd_old = _model_at(old, p, q, r, alpha, beta, theta, phi, tau, dt)[3:5]
    return _loop_radii(ad, bd, ad_old, bd_old, k0[:, :n_xi], k0[:, n_xi:], tracked, dt)


loop_radii = interruptible(_loop_radii)
check_radii = interruptible(_check_radii)


def warm_up() -> None:
    """Compile (or load from numba's cache) the check's kernels now, not in the first guard check."""
    a, b, f = np.eye(8), np.zeros((8, 3)), np.zeros((3, 8))
    _loop_radii(a, b, a, b, f, np.zeros((3, 3)), np.array([0, 3, 4]), 0.01)
