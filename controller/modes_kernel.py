"""The frozen-time modes row compiled (numba): what controller.analysis.closed_loop_modes and the
Python design model (controller.linearization.linearize, controller.design_model.discretize) compute
for one row, in one call, giving the same bits (tests/test_modes_kernel.py).

Same bits, step by step, against the numpy reference on this machine:
  - the reduced model's linearization and ZOH discretization: the Python expressions in their order
    (``-1.0 / tau`` then ``* dt``; numpy's 5x5 @ 5 product as OpenBLAS's dgemv sums it,
    aircraft.compiled: fma(a4, x4, (a0 x0 + a2 x2) + (a1 x1 + a3 x3))), the same compiled expm;
  - the closed-loop matrix: 8x3 @ 3x8 and 8x3 @ 3x3 products as OpenBLAS's dgemm sums a 3-long dot
    product, fma(a2, b2, fma(a1, b1, a0 b0)); the integrator rows' products with the selector C are
    single products (a sum of one product and exact zeros; +0 for a zero, as dgemm gives);
  - eigenvalues and right eigenvectors by numpy's own dgeev, the inverse for the participation factors
    by numpy's own dgesv / zgesv (controller.numpy_lapack, under its fixed names), numpy.linalg.eig's
    real/complex split;
  - numpy's elementwise rounding (measured, /work/notes/record9/exp_ops*.py, 200,000+ values each):
    complex products fma(ar, br, -(ai bi)) + i fma(ar, bi, ai br); |z| of an array
    sqrt(fma(d, d, 1)) max(|re|, |im|), d = min / max (its SIMD loop), of a scalar libm hypot;
    (z* z).real = fma(x, x, y y); log = clog; z / dt = (re + im 0) (1/dt) + i (im - re 0) (1/dt);
    sums along axis 0 row by row; max and argmin/argmax with numpy's NaN rule (the first NaN wins).
The numbers of a row are bit-equal when the BLAS sums short dot products with FMAs as OpenBLAS does
here (Haswell kernels); on another BLAS they may differ from the numpy reference in the last bits.

numba's cache does not follow a change in controller.numpy_lapack (its kernels are compiled into these):
change this module too when that one changes.

Returns: status (0 the row is valid; 1 a non-finite plant model or gains; 2 dgeev did not converge:
the caller then runs the numpy reference, which raises as before) and the row's values in
harness.schema.MODES order (after t_s, before the disk margins).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from aircraft.compiled import fma
from controller.compiled import interruptible
from controller.design_kernel import (G_U, KINK, L_BETA, L_DA, L_DR, L_P, L_PQ, L_QR, L_R, M_0, M_ALPHA,
                                      M_ALPHA_BEYOND, M_DE, M_P2, M_PR, M_Q, M_T, N_BETA, N_DA, N_DR, N_P, N_PQ,
                                      N_R, Y_BETA, Y_DR, Y_P, Y_R, Z_ALPHA, Z_DE, Z_INTERCEPT, Z_Q)
from controller.matrix_kernels import expm
from controller.numpy_lapack import AVAILABLE, clog, eig, inverse_complex, inverse_real
from controller.ident_check import _first_gain

N_FAST, N_ACT, N_XI, N_Z = 5, 3, 8, 3
N_LOOP = N_XI + N_Z
N_ROW = 13  # values returned after the status (harness.schema.MODES: spectral_radius .. dutch_roll_share)
MARGINAL = 1e-9  # controller.analysis
AIRCRAFT_PART = 1e-6
INTEGRATOR_SHARE = 0.5
OSCILLATORY_RAD_S = 1e-6  # controller.analysis and controller.handling
DUTCH_ROLL_SHARE = 0.3
P_INDEX, R_INDEX, BETA_INDEX = 0, 2, 4


@njit(cache=True)
def reference_model(k, p, q, r, alpha, beta, theta, phi, tau, dt):
    """(A 5x5, B 5x3, c 5, Ad 8x8, Bd 8x3, cd 8) as controller.linearization.linearize and
    controller.design_model.discretize compute them (same operations in the same order) for the packed
    derivative set k (controller.design_kernel.pack) at X1 = (p, q, r rad/s, alpha, beta rad), theta,
    phi (rad); tau (3,) actuator time constants (s), dt (s)."""
    kink = k[KINK]
    slope = k[M_ALPHA]  # DerivativeSet.pitch_stiffness_at
    m_alpha = k[M_ALPHA] * alpha  # DerivativeSet.pitch_moment_alpha
    if not math.isnan(kink):
        if (kink >= 0.0 and alpha > kink) or (kink < 0.0 and alpha < kink):
            slope = k[M_ALPHA_BEYOND]
        beyond = alpha - kink
        if (kink >= 0.0 and beyond > 0.0) or (kink < 0.0 and beyond < 0.0):
            m_alpha += (k[M_ALPHA_BEYOND] - k[M_ALPHA]) * beyond
    sec2a = 1.0 / math.cos(alpha) ** 2
    sec2b = 1.0 / math.cos(beta) ** 2
    a = np.zeros((N_FAST, N_FAST))  # controller.linearization.jacobian_fast
    a[0, 0] = k[L_PQ] * q + k[L_P]
    a[0, 1] = k[L_PQ] * p + k[L_QR] * r
    a[0, 2] = k[L_QR] * q + k[L_R]
    a[0, 4] = k[L_BETA]
    a[1, 0] = k[M_PR] * r - 2.0 * k[M_P2] * p
    a[1, 1] = k[M_Q]
    a[1, 2] = k[M_PR] * p + 2.0 * k[M_P2] * r
    a[1, 3] = slope
    a[2, 0] = k[N_PQ] * q + k[N_P]
    a[2, 1] = k[N_PQ] * p - k[L_PQ] * r
    a[2, 2] = k[N_R] - k[L_PQ] * q
    a[2, 4] = k[N_BETA]
    a[3, 0] = -math.tan(beta)
    a[3, 1] = 1.0 + k[Z_Q]
    a[3, 3] = k[Z_ALPHA]
    a[3, 4] = -p * sec2b
    a[4, 0] = math.tan(alpha) + k[Y_P]
    a[4, 2] = k[Y_R] - 1.0
    a[4, 3] = p * sec2a
    a[4, 4] = k[Y_BETA]
    b = np.zeros((N_FAST, N_ACT))  # aircraft.reduced_model.control_matrix
    b[0, 1], b[0, 2] = k[L_DA], k[L_DR]
    b[1, 0] = k[M_DE]
    b[2, 1], b[2, 2] = k[N_DA], k[N_DR]
    b[3, 0] = k[Z_DE]
    b[4, 2] = k[Y_DR]
    g_u = k[G_U]
    ct = math.cos(theta)
    cp, sp = math.cos(phi), math.sin(phi)
    de = da = dr = 0.0
    f0 = np.empty(N_FAST)  # aircraft.reduced_model.fast_dynamics, surfaces at zero, its sums left to right
    f0[0] = (k[L_PQ] * p * q + k[L_QR] * q * r + k[L_P] * p + k[L_R] * r + k[L_BETA] * beta
             + k[L_DA] * da + k[L_DR] * dr)
    f0[1] = (k[M_PR] * p * r + k[M_P2] * (r * r - p * p) + k[M_0] + m_alpha + k[M_Q] * q
             + k[M_DE] * de - k[M_T])
    f0[2] = (k[N_PQ] * p * q - k[L_PQ] * q * r + k[N_P] * p + k[N_R] * r + k[N_BETA] * beta
             + k[N_DA] * da + k[N_DR] * dr)
    f0[3] = ((1.0 + k[Z_Q]) * q - math.tan(beta) * p + g_u * cp * ct + k[Z_INTERCEPT]
             + k[Z_ALPHA] * alpha + k[Z_DE] * de)
    f0[4] = (math.tan(alpha) * p + (k[Y_R] - 1.0) * r + g_u * sp * ct + k[Y_P] * p + k[Y_BETA] * beta
             + k[Y_DR] * dr)
    c = np.empty(N_FAST)
    for i in range(N_FAST):  # f0 - a @ x0, numpy's dgemv order (module docstring)
        ax = fma(a[i, 4], beta, (a[i, 0] * p + a[i, 2] * r) + (a[i, 1] * q + a[i, 3] * alpha))
        c[i] = f0[i] - ax
    n = N_XI + N_ACT + 1
    big = np.zeros((n, n))  # controller.design_model.discretize
    for i in range(N_FAST):
        for j in range(N_FAST):
            big[i, j] = a[i, j]
        for j in range(N_ACT):
            big[i, N_FAST + j] = b[i, j]
        big[i, n - 1] = c[i]
    for i in range(N_ACT):
        big[N_FAST + i, N_FAST + i] = -1.0 / tau[i]
        big[N_FAST + i, N_XI + i] = 1.0 / tau[i]
    for i in range(n):
        for j in range(n):
            big[i, j] *= dt
    e = expm(big)
    return a, b, c, e[:N_XI, :N_XI].copy(), e[:N_XI, N_XI:N_XI + N_ACT].copy(), e[:N_XI, n - 1].copy()


@njit(cache=True)
def closed_loop_matrix(ad, bd, f, fz, tracked, dt):
    """controller.analysis.closed_loop_matrix with numpy's rounding (module docstring)."""
    out = np.empty((N_LOOP, N_LOOP))
    for i in range(N_XI):
        for j in range(N_XI):
            out[i, j] = ad[i, j] + fma(bd[i, 2], f[2, j], fma(bd[i, 1], f[1, j], bd[i, 0] * f[0, j]))
        for j in range(N_Z):
            out[i, N_XI + j] = fma(bd[i, 2], fz[2, j], fma(bd[i, 1], fz[1, j], bd[i, 0] * fz[0, j]))
    for i in range(N_Z):
        t = tracked[i]
        for j in range(N_XI):
            v = -dt * out[t, j]
            out[N_XI + i, j] = v if v != 0.0 else 0.0
        for j in range(N_Z):
            v = dt * out[t, N_XI + j]
            out[N_XI + i, N_XI + j] = (1.0 if i == j else 0.0) - (v if v != 0.0 else 0.0)
    return out


@njit(cache=True)
def _abs_array(re, im):
    """|re + i im| as numpy's SIMD complex absolute computes an array's element."""
    x, y = abs(re), abs(im)
    larger, smaller = max(x, y), min(x, y)
    if larger == 0.0 or math.isinf(larger) or math.isnan(larger) or math.isnan(smaller):
        return math.hypot(re, im)  # numpy's special cases (0, inf, NaN) agree with hypot's
    d = smaller / larger
    return math.sqrt(fma(d, d, 1.0)) * larger


@njit(cache=True)
def _max_nan(values, mask):
    """np.max(values[mask]) with numpy's NaN rule; NaN if the mask is empty (the caller picks its default)."""
    best = -np.inf
    seen = False
    for i in range(values.shape[0]):
        if mask[i]:
            v = values[i]
            if math.isnan(v):
                return v
            if not seen or v > best:
                best = v
            seen = True
    return best if seen else np.nan


@njit(cache=True)
def loop_row(ad, bd, f, fz, tracked, dt):
    """(status, row (N_ROW,)) of the closed loop of gains (f, fz) around the plant model (ad, bd) at period
    dt: controller.analysis.closed_loop_modes's numbers in the modes row's order (module docstring)."""
    row = np.full(N_ROW, np.nan)
    for v in (ad, bd, f, fz):
        for x in v.ravel():
            if not math.isfinite(x):
                return 1, row
    m = closed_loop_matrix(ad, bd, f, fz, tracked, dt)
    info, real, wr, wi, vr = eig(m)
    if info != 0:
        return 2, row
    n = N_LOOP
    vec = np.empty((n, n), dtype=np.complex128)  # numpy.linalg.eig's eigenvector columns
    j = 0
    while j < n:
        if real or wi[j] == 0.0:
            for i in range(n):
                vec[i, j] = complex(vr[i, j], 0.0)
            j += 1
        else:
            for i in range(n):
                vec[i, j] = complex(vr[i, j], vr[i, j + 1])
                vec[i, j + 1] = complex(vr[i, j], -vr[i, j + 1])
            j += 2
    lam_im = np.zeros(n) if real else wi.copy()
    # participation factors |l_ik r_ki| normalized per pole (controller.handling.participation)
    if real:
        ok, left_r = inverse_real(vr)
        left = left_r.astype(np.complex128)
    else:
        ok, left = inverse_complex(vec)
    shares = np.empty((n, n))
    have_shares = ok == 0
    if have_shares:
        for i in range(n):
            for k in range(n):
                a_, b_ = left[k, i], vec[i, k]
                if real:
                    shares[i, k] = abs(a_.real * b_.real)
                else:
                    re = fma(a_.real, b_.real, -(a_.imag * b_.imag))
                    im = fma(a_.real, b_.imag, a_.imag * b_.real)
                    shares[i, k] = _abs_array(re, im)
        total = shares[0].copy()
        for i in range(1, n):
            for k in range(n):
                total[k] = total[k] + shares[i, k]
        for i in range(n):
            for k in range(n):
                shares[i, k] = shares[i, k] / (total[k] if total[k] > 0 else 1.0)
    share = np.zeros(n)
    if have_shares:
        for k in range(n):
            share[k] = (shares[n - 3, k] + shares[n - 2, k]) + shares[n - 1, k]
    s_re = np.empty(n)
    s_im = np.empty(n)
    scl = 1.0 / dt
    mag_lam = np.empty(n)
    moves = np.empty(n, dtype=np.bool_)
    held = np.empty(n, dtype=np.bool_)
    for k in range(n):
        lr, li = clog(wr[k], lam_im[k])
        s_re[k] = (lr + li * 0.0) * scl
        s_im[k] = (li - lr * 0.0) * scl
        mag_lam[k] = _abs_array(wr[k], lam_im[k])
        n5 = 0.0
        n11 = 0.0
        for i in range(n):
            x, y = vec[i, k].real, vec[i, k].imag
            sq = x * x if real else fma(x, x, y * y)
            if i == 0:
                n11 = sq
            else:
                n11 = n11 + sq
            if i == N_FAST - 1:
                n5 = n11
        moves[k] = math.sqrt(n5) > AIRCRAFT_PART * math.sqrt(n11)
        held[k] = (not moves[k]) and _abs_array(wr[k] - 1.0, lam_im[k] - 0.0) <= MARGINAL
    all_poles = np.ones(n, dtype=np.bool_)
    row[0] = _max_nan(mag_lam, all_poles)  # spectral radius
    row[1] = _max_nan(s_re, all_poles)
    unstable = 0
    for k in range(n):
        if mag_lam[k] > 1.0 + MARGINAL:
            unstable += 1
    row[2] = unstable
    # least damped oscillatory mode: np.argmin over the oscillatory poles (first minimum, first NaN)
    best, at = np.inf, -1
    for k in range(n):
        if abs(s_im[k]) > OSCILLATORY_RAD_S:
            mag = _abs_array(s_re[k], s_im[k])
            damping = -s_re[k] / mag if mag > 0 else 1.0
            if at < 0 or (not math.isnan(best) and (math.isnan(damping) or damping < best)):
                best, at = damping, k
    if at >= 0:
        row[3], row[4] = best, abs(s_im[at])
    integ = np.empty(n, dtype=np.bool_)
    for k in range(n):
        integ[k] = share[k] >= INTEGRATOR_SHARE or held[k]
    row[5] = _max_nan(s_re, moves)  # NaN when no pole moves the aircraft, as the reference
    row[6] = _max_nan(s_re, ~integ) if (~integ).any() else -np.inf
    row[7] = _max_nan(s_re, integ) if integ.any() else -np.inf
    if have_shares:  # controller.handling.dutch_roll
        best, at = -np.inf, -1
        for k in range(n):
            lateral = shares[BETA_INDEX, k] + shares[R_INDEX, k]
            if s_im[k] > OSCILLATORY_RAD_S and lateral >= DUTCH_ROLL_SHARE:
                if at < 0 or lateral > best:
                    best, at = lateral, k
        if at >= 0:
            wn = math.hypot(s_re[at], s_im[at])
            zeta = -s_re[at] / wn
            b_ = vec[BETA_INDEX, at]
            p_ = vec[P_INDEX, at]
            beta = abs(b_.real) if real else math.hypot(b_.real, b_.imag)
            pa = abs(p_.real) if real else math.hypot(p_.real, p_.imag)
            phi_beta = pa / (wn * beta) if beta > 0 else np.inf
            row[8], row[9], row[10], row[11], row[12] = zeta, wn, zeta * wn, phi_beta, best
    return 0, row


@njit(cache=True)
def plant_row(f, fz, k, p, q, r, alpha, beta, theta, phi, tau, dt, tracked):
    """(status, row, Ad, Bd, cd): loop_row around the plant's reduced model (packed set k) linearized and
    discretized at X1 = (p, q, r, alpha, beta), theta, phi as the Python reference (reference_model)."""
    ad, bd, cd = reference_model(k, p, q, r, alpha, beta, theta, phi, tau, dt)[3:]
    status, row = loop_row(ad, bd, f, fz, tracked, dt)
    return status, row, ad, bd, cd


plant_row_checked = interruptible(plant_row)


@njit(cache=True)
def law_gains(k, p, q, r, alpha, beta, theta, phi, tau, dt, w, p_term, n_steps):
    """K_0 (3 x 11) of the horizon LQ over n_steps stages designed on the packed set k at X1 = (p, q, r, alpha,
    beta), theta, phi with the Python reference's design model (reference_model), in one call: what
    controller.lq.HorizonLQ.first_move_gains returns (w the stage weights, p_term the terminal weight), by
    controller.ident_check._first_gain (the quadratic half of horizon_riccati's recursion: the same bits)."""
    a, b, c, ad, bd, cd = reference_model(k, p, q, r, alpha, beta, theta, phi, tau, dt)
    return _first_gain(ad, bd, cd, a, b, c, w, dt, p_term, n_steps)


law_gains_checked = interruptible(law_gains)

_warmed = False  # set once the kernels are compiled or loaded in this process (forked workers inherit it)


def warm_up() -> None:
    """Compile (or load from numba's cache) the kernels now, not in the first modes row."""
    global _warmed
    if _warmed:
        return
    from controller.design_kernel import N_PACKED
    k = np.zeros(N_PACKED)
    k[KINK] = k[M_ALPHA_BEYOND] = np.nan
    tau = np.full(N_ACT, 0.05)
    w = np.ones(14)
    k0 = law_gains(k, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, tau, 0.01, w, np.zeros((N_LOOP, N_LOOP)), 2)
    if AVAILABLE:
        plant_row(np.ascontiguousarray(k0[:, :N_XI]), np.ascontiguousarray(k0[:, N_XI:]), k, 0.0, 0.0, 0.0, 0.0, 0.0,
                  0.0, 0.0, tau, 0.01, np.array([0, 3, 4]))
    _warmed = True
