"""Compiled (numba) pieces of the LP limiter's per-step path: each replaces a chain of numpy calls
that costs ~1-2 us per call inside the closed loop (controller.lp_canonical, controller.limiter).
Tested equal to the numpy expressions they replace (tests/test_lp_direct.py)."""

from __future__ import annotations

import numpy as np
from numba import njit

from controller.compiled import interruptible


@njit(cache=True)
def _scatter(theta, source, coef, target, out):
    """out = bincount(target, weights=coef * theta[source], minlength=out.size): the canonical
    data, affine in the parameters theta (controller.lp_canonical)."""
    out[:] = 0.0
    for k in range(target.size):
        out[target[k]] += coef[k] * theta[source[k]]


@njit(cache=True)
def _max_excess(g, x, h):
    """max_i (g x - h)_i, NaN if any row or x is not finite-valued (NaN or inf in the product)."""
    m, n = g.shape
    worst = -np.inf
    for i in range(m):
        acc = -h[i]
        for j in range(n):
            acc += g[i, j] * x[j]
        if acc != acc or acc == np.inf or acc == -np.inf:
            return np.nan
        if acc > worst:
            worst = acc
    return worst


@njit(cache=True)
def _max_excess_two_sided(a, x, bu, bl):
    """max_i max((a x)_i - bu_i, bl_i - (a x)_i): the worst violation of bl <= a x <= bu, NaN if a
    row's value is not finite (NaN or inf in x)."""
    m, n = a.shape
    worst = -np.inf
    for i in range(m):
        acc = 0.0
        for j in range(n):
            acc += a[i, j] * x[j]
        if acc != acc or acc == np.inf or acc == -np.inf:
            return np.nan
        if acc - bu[i] > worst:
            worst = acc - bu[i]
        if bl[i] - acc > worst:
            worst = bl[i] - acc
    return worst


@njit(cache=True)
def _max_abs_affine(r, v, e):
    """max_k |r_k + (v e)_k| (rad/s): the predicted rates' worst magnitude after a relaxation e;
    NaN if any is NaN."""
    worst = 0.0
    for k in range(r.size):
        acc = r[k]
        for j in range(e.size):
            acc += v[k, j] * e[j]
        if acc != acc:
            return np.nan
        if abs(acc) > worst:
            worst = abs(acc)
    return worst


@njit(cache=True)
def _max_abs_and_finite(rates, sens, ref):
    """(max |rates| (NaN if one is NaN), every entry of sens and ref finite): the limiter's
    inactive test on the LQ's predicted rates, sensitivity and the reference over the horizon."""
    worst = 0.0
    for v in rates.flat:
        if v != v:
            worst = np.nan
            break
        if abs(v) > worst:
            worst = abs(v)
    finite = True
    for v in sens.flat:
        if not np.isfinite(v):
            finite = False
            break
    if finite:
        for v in ref.flat:
            if not np.isfinite(v):
                finite = False
                break
    return worst, finite


# what the limiter calls: a signal during a call stays itself (controller.compiled)
scatter = interruptible(_scatter)
max_excess = interruptible(_max_excess)
max_excess_two_sided = interruptible(_max_excess_two_sided)
max_abs_affine = interruptible(_max_abs_affine)
max_abs_and_finite = interruptible(_max_abs_and_finite)


def warm_up() -> None:
    """Compile (or load from numba's cache) every kernel for the layouts the limiter passes
    (C-contiguous float64, intp indices; a (3,) reference without preview), so that no control
    step pays it. Called when a limiter is built and by harness.execute before forking runs."""
    v, r, e = np.zeros((2, 3)), np.zeros(2), np.zeros(3)
    idx = np.zeros(1, dtype=np.intp)
    scatter(r, idx, np.zeros(1), idx, np.zeros(2))
    max_excess(v, e, r)
    max_excess_two_sided(v, e, r, r)
    max_abs_affine(r, v, e)
    max_abs_and_finite(v, v, v)
    max_abs_and_finite(v, v, e)
