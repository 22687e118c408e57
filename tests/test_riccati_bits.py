"""controller.riccati.horizon_riccati (compiled; sums along rows kept in registers) against the same
recursion written in plain loops, as the kernel was before (main b03c4c0), run here as Python: every
output bit for bit, on design models about random states (controller.design_kernel, the one the law
uses), random initial states, integrators and reference previews, both stage-weight sets."""

import numpy as np
import pytest

from controller import design_kernel, riccati
from controller.lq import HorizonLQ
from controller.matrix_kernels import chol3, chol3_solve, mm
from controller.riccati_stage import N_ACT, N_FAST, N_RES, N_X, N_XI, N_Z, TRACKED, _check_zoh, _stage_matrices
from controller.settings import ControllerSettings


def _horizon_loops(ad, bd, cd, a_fast, b_fast, c, xi0, z0, ref, w, dt, p_term, x_ss, tau):
    """controller.riccati.horizon_riccati as it was written before its sums were kept in registers
    (main b03c4c0): plain loops, run here as Python."""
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



@pytest.mark.parametrize("seed", range(12))
def test_register_form_equals_the_plain_loops_bit_for_bit(derivatives, seed):
    rng = np.random.default_rng(seed)
    settings = ControllerSettings()
    lq = HorizonLQ(settings)
    packed = design_kernel.pack(derivatives)
    tau = np.asarray(settings.actuator_tau_s, dtype=float)
    x = rng.uniform(-1, 1, 5) * np.array([2.0, 0.5, 0.5, 0.3, 0.2])
    a, b, c, ad, bd, cd = design_kernel._model_at(packed, *x, rng.uniform(-0.5, 0.5), rng.uniform(-1.5, 1.5), tau,
                                                  settings.dt_s)
    xi0 = np.concatenate([x, rng.uniform(-0.3, 0.3, 3)])
    z0 = rng.uniform(-0.1, 0.1, 3)
    ref = np.ascontiguousarray(rng.uniform(-1, 1, (settings.horizon_steps, 3)) * [2.0, 0.2, 0.1])
    w = lq.stage_w[bool(seed % 2)]
    p_term, x_ss = lq._no_terminal
    if seed % 3 == 2:  # a terminal weight and target as the DARE option passes them
        p_term = lq.terminal_weight(*design_kernel.design_model_at(packed, x, 0.1, 0.2, tau, settings.dt_s)[::-1],
                                    True)
        x_ss = np.ascontiguousarray(rng.uniform(-0.1, 0.1, (N_X, 4)))
    args = (ad, bd, cd, a, b, c, xi0, z0, ref, w, settings.dt_s, p_term, x_ss, tau)
    got = riccati.horizon_riccati(*args)
    want = _horizon_loops(*args)
    assert len(got) == len(want)
    for g, r in zip(got, want):
        assert g.shape == r.shape and g.tobytes() == r.tobytes()
