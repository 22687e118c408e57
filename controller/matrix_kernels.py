"""Compiled kernels of small dense matrix algebra for the per-step design (numba; the matrices are
8-14 wide, where a call into LAPACK costs more than the arithmetic): products (``mm``, ``mtm``), the
3x3 Cholesky factor and solve (``chol3``, ``chol3_solve``), an LU solve with partial pivoting
(``lu_solve``) and the matrix exponential (``expm``: Pade degree 7 with scaling and squaring, Higham
2005). Used by controller.riccati (the horizon LQ), controller.terminal (the DARE),
controller.design_model / design_kernel (the ZOH discretization). Tested against numpy/scipy in
tests/test_riccati.py.
"""

from __future__ import annotations

from math import factorial

import numpy as np
from numba import njit

from controller.compiled import interruptible


@njit(cache=True)
def mm(a, b, out, alpha, beta):
    """out = alpha a @ b + beta out, for small dense matrices (beta = 0: out is only written).
    Loop order i, e, j: the inner loop runs along rows of b and out, which vectorizes."""
    m, p = a.shape[0], b.shape[1]
    for i in range(m):
        if beta == 0.0:
            for j in range(p):
                out[i, j] = 0.0
        elif beta != 1.0:
            for j in range(p):
                out[i, j] *= beta
        for e in range(a.shape[1]):
            aie = alpha * a[i, e]
            for j in range(p):
                out[i, j] += aie * b[e, j]


@njit(cache=True)
def mtm(a, b, out, alpha, beta):
    """out = alpha a' @ b + beta out, for small dense matrices (beta = 0: out is only written)."""
    m, p = a.shape[1], b.shape[1]
    if beta == 0.0:
        out[:m, :p] = 0.0
    elif beta != 1.0:
        out[:m, :p] *= beta
    for e in range(a.shape[0]):
        for i in range(m):
            aei = alpha * a[e, i]
            for j in range(p):
                out[i, j] += aei * b[e, j]


@njit(cache=True)
def chol3(h, l):
    """Lower Cholesky factor l of a symmetric positive definite 3x3 h (only l's lower triangle is
    written); raises if h is not positive definite."""
    l00 = h[0, 0]
    if not l00 > 0.0:
        raise np.linalg.LinAlgError("LQ stage Hessian not positive definite")
    l00 = np.sqrt(l00)
    l10 = h[1, 0] / l00
    l20 = h[2, 0] / l00
    d1 = h[1, 1] - l10 * l10
    if not d1 > 0.0:
        raise np.linalg.LinAlgError("LQ stage Hessian not positive definite")
    l11 = np.sqrt(d1)
    l21 = (h[2, 1] - l20 * l10) / l11
    d2 = h[2, 2] - l20 * l20 - l21 * l21
    if not d2 > 0.0:
        raise np.linalg.LinAlgError("LQ stage Hessian not positive definite")
    l[0, 0], l[1, 0], l[2, 0], l[1, 1], l[2, 1], l[2, 2] = l00, l10, l20, l11, l21, np.sqrt(d2)


@njit(cache=True)
def chol3_solve(l, b, x):
    """x = h^-1 b (b, x: 3 x m) with l the lower Cholesky factor of h (from chol3)."""
    l00, l10, l20, l11, l21, l22 = l[0, 0], l[1, 0], l[2, 0], l[1, 1], l[2, 1], l[2, 2]
    for j in range(b.shape[1]):
        y0 = b[0, j] / l00
        y1 = (b[1, j] - l10 * y0) / l11
        y2 = (b[2, j] - l20 * y0 - l21 * y1) / l22
        x2 = y2 / l22
        x1 = (y1 - l21 * x2) / l11
        x[0, j] = (y0 - l10 * x1 - l20 * x2) / l00
        x[1, j] = x1
        x[2, j] = x2


def _pade_coefficients(m: int) -> np.ndarray:
    """b_j = (2m - j)! m! / ((2m)! j! (m - j)!), j = 0..m: the degree-m diagonal Pade approximant of e^x."""
    return np.array([factorial(2 * m - j) * factorial(m) / (factorial(2 * m) * factorial(j) * factorial(m - j))
                     for j in range(m + 1)])


# The degree-7 diagonal Pade approximant and its 1-norm threshold theta_7: for ||x||_1 <= theta_7 its
# backward error is below the unit roundoff (Higham 2005, "The scaling and squaring method for the
# matrix exponential revisited", SIAM J. Matrix Anal. Appl. 26(4), Table 2.3). The design model's
# 12x12 ZOH matrix has a 1-norm of 0.39 at dt = 0.01 s, tau = 0.05 s (its actuator columns; the same
# over random states of the roll's envelope), so it needs no scaling.
_PADE7 = _pade_coefficients(7)
_THETA7 = 9.504178996162932e-1


@njit(cache=True)
def lu_solve(a, b):
    """a^-1 b by Gaussian elimination with partial pivoting (a, b overwritten; small dense a)."""
    n = a.shape[0]
    m = b.shape[1]
    for k in range(n):
        piv = k
        big = abs(a[k, k])
        for i in range(k + 1, n):
            if abs(a[i, k]) > big:
                piv, big = i, abs(a[i, k])
        if big == 0.0:
            raise np.linalg.LinAlgError("singular matrix in an LU solve (expm's Pade denominator or the DARE doubling)")
        if piv != k:
            for j in range(n):
                a[k, j], a[piv, j] = a[piv, j], a[k, j]
            for j in range(m):
                b[k, j], b[piv, j] = b[piv, j], b[k, j]
        inv = 1.0 / a[k, k]
        for i in range(k + 1, n):
            f = a[i, k] * inv
            if f != 0.0:
                for j in range(k + 1, n):
                    a[i, j] -= f * a[k, j]
                for j in range(m):
                    b[i, j] -= f * b[k, j]
    for k in range(n - 1, -1, -1):
        inv = 1.0 / a[k, k]
        for j in range(m):
            acc = b[k, j]
            for i in range(k + 1, n):
                acc -= a[k, i] * b[i, j]
            b[k, j] = acc * inv
    return b


@njit(cache=True)
def expm(a: np.ndarray) -> np.ndarray:
    """e^a for a small dense square a (the 12x12 augmented ZOH matrix): scaling by 2^-s so that
    ||a||_1 / 2^s <= theta_7, the degree-7 Pade approximant, s squarings (Higham 2005);
    equal to scipy.linalg.expm to rounding (tests/test_riccati.py)."""
    n = a.shape[0]
    norm1 = 0.0
    for j in range(n):
        col = 0.0
        for i in range(n):
            col += abs(a[i, j])
        norm1 = max(norm1, col)
    s = 0
    if norm1 > _THETA7:
        s = int(np.ceil(np.log2(norm1 / _THETA7)))
    scale = 1.0 / (2.0 ** s)
    x = np.empty((n, n))
    for i in range(n):
        for j in range(n):
            x[i, j] = a[i, j] * scale
    b = _PADE7
    # U = x (b7 x^6 + b5 x^4 + b3 x^2 + b1 I), V = b6 x^6 + b4 x^4 + b2 x^2 + b0 I
    x2 = np.empty((n, n))
    x4 = np.empty((n, n))
    x6 = np.empty((n, n))
    mm(x, x, x2, 1.0, 0.0)
    mm(x2, x2, x4, 1.0, 0.0)
    mm(x4, x2, x6, 1.0, 0.0)
    u_in = np.empty((n, n))
    v = np.empty((n, n))
    for i in range(n):
        for j in range(n):
            u_in[i, j] = b[7] * x6[i, j] + b[5] * x4[i, j] + b[3] * x2[i, j]
            v[i, j] = b[6] * x6[i, j] + b[4] * x4[i, j] + b[2] * x2[i, j]
        u_in[i, i] += b[1]
        v[i, i] += b[0]
    u = np.empty((n, n))
    mm(x, u_in, u, 1.0, 0.0)
    lhs = np.empty((n, n))
    r = np.empty((n, n))
    for i in range(n):
        for j in range(n):
            lhs[i, j] = v[i, j] - u[i, j]
            r[i, j] = v[i, j] + u[i, j]
    r = lu_solve(lhs, r)  # (V - U)^-1 (V + U)
    tmp = np.empty((n, n))
    for _ in range(s):
        mm(r, r, tmp, 1.0, 0.0)
        r[:] = tmp
    return r


expm_checked = interruptible(expm)
