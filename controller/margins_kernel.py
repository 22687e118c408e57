"""The disk margins' frequency sweeps compiled (numba): what controller.margins.loop_margins computes
with numpy on a frozen-time loop, but for the AB13MD calls (slycot, at the two frequencies it picks).

On a grid of frequencies w (rad/s), with the loop's closed-loop poles p, C V and V^-1 B of its
eigendecomposition (controller.margins.SensitivityKernel), S(e^{j w dt}) - I/2 =
I/2 - C V diag(1 / (z - p)) V^-1 B, and:

  loop at a time (input i)  alpha_i = 1 / max_w |S_ii - 1/2|, the worst grid point then a fine grid of
                            ``n_refine`` points between its neighbours (controller.margins._worst);
  all loops at once         the frequency of the largest D-scaled bound on mu(S - I/2) among the grid
                            points whose largest singular value reaches the largest diagonal modulus,
                            then the fine grid's (controller.margins._multi_loop_worst); the bound at
                            both is AB13MD's, called by the caller.

Same arithmetic as the numpy reference, in loops (sums in another order: equal to rounding; tests).
Cost per frozen-time loop: ~30 us instead of ~1.5 ms of numpy calls on (3, 3) matrices.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from controller.modes_kernel import _abs_array
from controller.compiled import interruptible
from controller.numpy_lapack import AVAILABLE, eig, matmul_complex, matmul_real, solve_complex, solve_real

BALANCING_SWEEPS = 6  # as controller.margins._balanced_upper


@njit(cache=True)
def _st(poles, cv, vib, dt, omega, out):
    """out[k] = S(e^{j omega_k dt}) - I/2 (out: (n, m, m) complex)."""
    m, k = cv.shape[0], poles.shape[0]
    g = np.empty(k, dtype=np.complex128)
    for w in range(omega.shape[0]):
        z = np.exp(1j * omega[w] * dt)
        for e in range(k):
            g[e] = 1.0 / (z - poles[e])
        for a in range(m):
            for b in range(m):
                acc = 0j
                for e in range(k):
                    acc += cv[a, e] * g[e] * vib[e, b]
                out[w, a, b] = ((1.0 if a == b else 0.0) - acc) - (0.5 if a == b else 0.0)


@njit(cache=True)
def _sigma_max(mat):
    """Largest singular value of a 3x3 complex matrix: sqrt of the top eigenvalue of H = M^H M by the
    trigonometric solution of its characteristic cubic (Smith 1961; H Hermitian, so the roots are real).
    It only ranks frequencies (the margins' values are |S_ii - 1/2| and AB13MD's), so its rounding
    (~1e-15 relative against LAPACK's) only matters in a tie."""
    h00 = h11 = h22 = 0.0
    h01 = h02 = h12 = 0j
    for k in range(3):
        a, b, c = mat[k, 0], mat[k, 1], mat[k, 2]
        h00 += a.real * a.real + a.imag * a.imag
        h11 += b.real * b.real + b.imag * b.imag
        h22 += c.real * c.real + c.imag * c.imag
        h01 += a.conjugate() * b
        h02 += a.conjugate() * c
        h12 += b.conjugate() * c
    q = (h00 + h11 + h22) / 3.0
    p1 = abs(h01) ** 2 + abs(h02) ** 2 + abs(h12) ** 2
    d0, d1, d2 = h00 - q, h11 - q, h22 - q
    p2 = d0 * d0 + d1 * d1 + d2 * d2 + 2.0 * p1
    if p2 <= 0.0:
        return math.sqrt(max(q, 0.0))
    p = math.sqrt(p2 / 6.0)
    # det(H - qI) / p^3 / 2, H Hermitian: real
    det = (d0 * (d1 * d2 - abs(h12) ** 2) - d2 * abs(h01) ** 2 - d1 * abs(h02) ** 2
           + 2.0 * (h01 * h12 * h02.conjugate()).real)
    r = det / (p * p * p) / 2.0
    r = min(1.0, max(-1.0, r))
    lam = q + 2.0 * p * math.cos(math.acos(r) / 3.0)
    return math.sqrt(max(lam, 0.0))


@njit(cache=True)
def _balanced(mat):
    """Upper bound on mu (one complex scalar per loop): sigma_max(D M D^-1), D from Osborne sweeps."""
    m = mat.shape[0]
    a = np.abs(mat)
    for i in range(m):
        a[i, i] = 0.0
    d = np.ones(m)
    for _ in range(BALANCING_SWEEPS):
        for i in range(m):
            row = 0.0
            col = 0.0
            for j in range(m):
                row += a[i, j] * (1.0 / d[j])
                col += a[j, i] * d[j]
            row *= d[i]
            col /= d[i]
            if row > 0 and col > 0:
                d[i] *= math.sqrt(col / row)
    scaled = np.empty_like(mat)
    for i in range(m):
        for j in range(m):
            scaled[i, j] = mat[i, j] * (d[i] / d[j])
    return _sigma_max(scaled)


@njit(cache=True)
def _fine(omega, i, n_refine):
    return np.linspace(omega[max(i - 1, 0)], omega[min(i + 1, omega.shape[0] - 1)], n_refine)


@njit(cache=True)
def sweeps(poles, cv, vib, dt, omega, n_refine):
    """(alpha per input (m,), multi-loop grid index i, S - I/2 there (m, m), its fine grid's best point's
    S - I/2 (m, m) and frequency rad/s, the grid frequency omega_i, the balanced bounds at the grid's and
    the fine grid's points); m > 1 inputs."""
    m = cv.shape[0]
    n = omega.shape[0]
    st = np.empty((n, m, m), dtype=np.complex128)
    _st(poles, cv, vib, dt, omega, st)
    alphas = np.empty(m)
    for i in range(m):
        best, at = -1.0, 0
        for w in range(n):
            v = abs(st[w, i, i])
            if v > best:
                best, at = v, w
        fine = _fine(omega, at, n_refine)
        st_f = np.empty((n_refine, m, m), dtype=np.complex128)
        _st(poles, cv, vib, dt, fine, st_f)
        best_f = -1.0
        for w in range(n_refine):
            v = abs(st_f[w, i, i])
            if v > best_f:
                best_f = v
        alphas[i] = 1.0 / (best_f if best_f > best else best)
    # multi-loop: candidates (sigma_max >= (1 - 1e-9) x the largest diagonal modulus), the best balanced bound
    lower = 0.0
    for w in range(n):
        for i in range(m):
            lower = max(lower, abs(st[w, i, i]))
    best, at = -1.0, -1
    for w in range(n):
        if _sigma_max(st[w]) >= (1.0 - 1e-9) * lower:
            b = _balanced(st[w].copy())
            if b > best:
                best, at = b, w
    fine = _fine(omega, at, n_refine)
    st_f = np.empty((n_refine, m, m), dtype=np.complex128)
    _st(poles, cv, vib, dt, fine, st_f)
    best_f, at_f = -1.0, 0
    for w in range(n_refine):
        b = _balanced(st_f[w].copy())
        if b > best_f:
            best_f, at_f = b, w
    return alphas, at, st[at].copy(), st_f[at_f].copy(), fine[at_f], omega[at], best, best_f


@njit(cache=True)
def loop_sensitivity(ad, bd, f, fz, tracked, dt):
    """controller.margins.SensitivityKernel(loop_at_inputs(f, fz, plant)) with numpy's rounding: the loop broken
    at the actuator commands (controller.margins.Loop: a, b, c), its closed-loop matrix a - b c, numpy's dgeev
    of it (numpy.linalg.eig's real/complex split), C V and V^-1 B by numpy's own cblas gemm and gesv
    (controller.numpy_lapack, under its fixed names). Returns (status: 0, or 2 dgeev did not converge, 3 V
    singular (numpy raises); poles (11,), C V (3, 11), V^-1 B (11, 3), all complex)."""
    n_xi, m = ad.shape[0], bd.shape[1]
    n = n_xi + m
    csel = np.zeros((m, n_xi))
    for i in range(m):
        csel[i, tracked[i]] = 1.0
    dfz = np.empty((m, m))
    for i in range(m):
        for j in range(m):
            dfz[i, j] = dt * fz[i, j]
    dk = f - matmul_real(dfz, csel)  # controller_matrices: f - dt fz @ c
    c = np.empty((m, n))  # Loop.c = -[dk, ck]
    for i in range(m):
        for j in range(n_xi):
            c[i, j] = -dk[i, j]
        for j in range(m):
            c[i, n_xi + j] = -fz[i, j]
    a = np.zeros((n, n))  # [[Ad, 0], [-dt C, I]]
    b = np.zeros((n, m))  # [Bd; 0]
    for i in range(n_xi):
        for j in range(n_xi):
            a[i, j] = ad[i, j]
        for j in range(m):
            b[i, j] = bd[i, j]
    for i in range(m):
        for j in range(n_xi):
            a[n_xi + i, j] = -dt * csel[i, j]
        a[n_xi + i, n_xi + i] = 1.0
    acl = a - matmul_real(b, c)
    info, real, wr, wi, vr = eig(acl)
    poles = np.empty(n, dtype=np.complex128)
    if info != 0:
        return 2, poles, np.empty((m, n), dtype=np.complex128), np.empty((n, m), dtype=np.complex128)
    if real:
        for k in range(n):
            poles[k] = complex(wr[k], 0.0)
        cv = matmul_real(c, vr).astype(np.complex128)
        ok, vib_r = solve_real(vr, b)
        vib = vib_r.astype(np.complex128)
    else:
        vec = np.empty((n, n), dtype=np.complex128)
        k = 0
        while k < n:
            if wi[k] == 0.0:
                for i in range(n):
                    vec[i, k] = complex(vr[i, k], 0.0)
                k += 1
            else:
                for i in range(n):
                    vec[i, k] = complex(vr[i, k], vr[i, k + 1])
                    vec[i, k + 1] = complex(vr[i, k], -vr[i, k + 1])
                k += 2
        for k in range(n):
            poles[k] = complex(wr[k], wi[k])
        cv = matmul_complex(c.astype(np.complex128), vec)
        ok, vib = solve_complex(vec, b.astype(np.complex128))
    return (3 if ok != 0 else 0), poles, cv, vib


@njit(cache=True)
def margins_sweeps(ad, bd, f, fz, tracked, dt, omega, n_refine, marginal):
    """loop_sensitivity, the nominal stability test (max |pole| > 1 + marginal: numpy's |z| of an array) and
    sweeps, in one call: (status, stable, then sweeps' eight values)."""
    status, poles, cv, vib = loop_sensitivity(ad, bd, f, fz, tracked, dt)
    radius = 0.0
    for k in range(poles.shape[0]):
        radius = max(radius, _abs_array(poles[k].real, poles[k].imag))
    if status != 0 or radius > 1.0 + marginal:
        m = cv.shape[0]
        e = np.empty((m, m), dtype=np.complex128)
        return status, False, np.empty(m), -1, e, e, 0.0, 0.0, 0.0, 0.0
    alphas, at, st_g, st_f, w_f, w_g, bal_g, bal_f = sweeps(poles, cv, vib, dt, omega, n_refine)
    return status, True, alphas, at, st_g, st_f, w_f, w_g, bal_g, bal_f


margins_sweeps_checked = interruptible(margins_sweeps)


def warm_up() -> None:
    """Compile (or load from numba's cache) the kernels now, not in the first modes row."""
    poles = np.array([0.5 + 0.1j, 0.5 - 0.1j, 0.2 + 0j])
    sweeps(poles, np.ones((3, 3), dtype=np.complex128), np.eye(3, dtype=np.complex128), 0.01,
           np.logspace(-2, 2, 8), 4)
    if AVAILABLE:
        margins_sweeps(0.5 * np.eye(8), np.full((8, 3), 0.01), np.zeros((3, 8)), np.zeros((3, 3)),
                       np.array([0, 3, 4]), 0.01, np.logspace(-2, 2, 8), 4, 1e-9)
