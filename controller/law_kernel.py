"""The paper's law's control step in two compiled calls (controller.law's fast path).

``prepare``: the integrators (z_k = z_{k-1} + dt (r_relaxed_{k-1} - C x_k)), the three prefilters'
step and their preview over the horizon (controller.prefilters: the roll flying-qualities filter with
its reversal split, the first-order alpha and beta models), then the design model about the measured
state (controller.design_kernel: pointwise linearization, Sec. III, and zero-order hold with the
actuators, Sec. IV A). ``solve``: the horizon LQ by the Riccati recursion (controller.riccati,
Sec. IV B, D) and the LP limiter's inactive test (controller.lp_kernels: max |rate|, every entry of
the sensitivity and the reference finite).

The same operations, in the same order, as the Python step they replace
(``RecedingHorizonController._step_reference``, which stays: frozen linearizations and the DARE
terminal cost use it, and tests/test_law_kernel.py checks this path bit-equal to it). What this saves
is Python between the kernels: the prefilters' arithmetic and previews, small-array building and
the per-call wrapping of the design and Riccati kernels, ~100 us of the ~150 us step.

State between steps (``mem``, MEM_SIZE floats, owned by the law): z (3), the prefilters' outputs
(P rad/s, alpha rad, beta rad); the last step's relaxed reference is passed in (the law keeps it).
Scratch between the two calls (``ws``, ws_size(N) floats): Ad, Bd, cd, A, B, c, xi0, then the
reference over the horizon r_1..r_N (N x 3; rows 1.. the preview, or r_1 repeated without it).
Constants (``cst``): dt (s), roll tau apply, roll tau arrest, alpha tau, beta tau (s), preview (0/1),
the actuators' tau (3, s). ``powers`` (4, N-1): exp(-dt/tau)^k, k = 1..N-1, for the roll apply and
arrest, alpha and beta time constants (controller.prefilters.decay_powers).
Units: rad, rad/s, s.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from controller.compiled import interruptible
from controller.design_kernel import N_PACKED, _model_at
from controller.lp_kernels import _max_abs_and_finite
from controller.riccati import N_RES, N_X, horizon_riccati

N_FAST, N_ACT, N_XI = 5, 3, 8
Z, FILTERS = 0, 3  # offsets in mem
MEM_SIZE = 6
AD, BD, CD, A, B, C, XI0, REF = 0, 64, 88, 96, 121, 136, 141, 149  # offsets in ws
DT, ROLL_APPLY, ROLL_ARREST, ALPHA_TAU, BETA_TAU, PREVIEW, TAU = range(7)  # offsets in cst
CST_SIZE = TAU + N_ACT


def ws_size(horizon_steps: int) -> int:
    """Floats of the scratch array for a horizon of N steps."""
    return REF + 3 * horizon_steps


@njit(cache=True)
def _roll_step(p, y, tau_apply, tau_arrest, dt):
    """controller.prefilters.RollFlyingQualitiesFilter.step: the output after one step of the held
    pilot roll rate p from the output y (rad/s)."""
    if p * y >= 0.0:
        tau = tau_apply if abs(p) >= abs(y) else tau_arrest
        return y + (1.0 - math.exp(-dt / tau)) * (p - y)
    t0 = tau_arrest * math.log((y - p) / -p)
    if t0 >= dt:
        return y + (1.0 - math.exp(-dt / tau_arrest)) * (p - y)
    return p * (1.0 - math.exp(-(dt - t0) / tau_apply))


@njit(cache=True)
def _prepare(mem, ws, packed, powers, cst, last_ref, has_last, p, q, r, alpha, beta, theta, phi, de, da, dr,
             pilot_p, pilot_alpha, pilot_beta):
    """One step's data (module docstring), mem and ws updated: the measured X1 = (p, q, r [rad/s],
    alpha, beta [rad]) (finite: the caller checks), theta, phi (rad), the surfaces (rad), the pilot's
    (P rad/s, alpha rad, beta rad); last_ref (3,) the last step's relaxed reference when has_last.
    Returns (the prefiltered reference (3,), the integrators z (3,)), new arrays."""
    ref = np.empty(3)
    dt = cst[DT]
    if has_last:
        mem[Z] = mem[Z] + dt * (last_ref[0] - p)
        mem[Z + 1] = mem[Z + 1] + dt * (last_ref[1] - alpha)
        mem[Z + 2] = mem[Z + 2] + dt * (last_ref[2] - beta)
    y = _roll_step(pilot_p, mem[FILTERS], cst[ROLL_APPLY], cst[ROLL_ARREST], dt)
    mem[FILTERS] = y
    ya = mem[FILTERS + 1]
    ya = ya + (1.0 - math.exp(-dt / cst[ALPHA_TAU])) * (pilot_alpha - ya)
    mem[FILTERS + 1] = ya
    yb = mem[FILTERS + 2]
    yb = yb + (1.0 - math.exp(-dt / cst[BETA_TAU])) * (pilot_beta - yb)
    mem[FILTERS + 2] = yb
    ref[0], ref[1], ref[2] = y, ya, yb
    n = (ws.size - REF) // 3
    rh = ws[REF:].reshape((n, 3))
    rh[0, 0], rh[0, 1], rh[0, 2] = y, ya, yb
    if cst[PREVIEW] != 0.0:
        # RollFlyingQualitiesFilter.preview: stepped through a reversal, then its branch's closed form
        k, yk = 0, y
        while k < n - 1 and pilot_p * yk < 0.0:
            yk = _roll_step(pilot_p, yk, cst[ROLL_APPLY], cst[ROLL_ARREST], dt)
            rh[1 + k, 0] = yk
            k += 1
        if k < n - 1:
            row = 0 if abs(pilot_p) >= abs(yk) else 1
            for j in range(n - 1 - k):
                rh[1 + k + j, 0] = pilot_p + (yk - pilot_p) * powers[row, j]
        for j in range(n - 1):  # FirstOrderFilter.preview
            rh[1 + j, 1] = pilot_alpha + (ya - pilot_alpha) * powers[2, j]
            rh[1 + j, 2] = pilot_beta + (yb - pilot_beta) * powers[3, j]
    else:
        for j in range(1, n):
            rh[j, 0], rh[j, 1], rh[j, 2] = y, ya, yb
    a, b, c, ad, bd, cd = _model_at(packed, p, q, r, alpha, beta, theta, phi, cst[TAU:], dt)
    ws[AD:BD] = ad.ravel()
    ws[BD:CD] = bd.ravel()
    ws[CD:A] = cd
    ws[A:B] = a.ravel()
    ws[B:C] = b.ravel()
    ws[C:XI0] = c
    xi0 = ws[XI0:REF]
    xi0[0], xi0[1], xi0[2], xi0[3], xi0[4] = p, q, r, alpha, beta
    xi0[5], xi0[6], xi0[7] = de, da, dr
    return ref, mem[Z:Z + 3].copy()


@njit(cache=True)
def _solve(mem, ws, w, p_term, x_ss, cst):
    """The horizon optimum for this step's data in ws (controller.riccati.horizon_riccati) and the
    limiter's inactive test on it: (u, du_dr, rates, drates, deflections, ddefl, peak |rate| (NaN if
    one is NaN), every entry of drates and the reference finite)."""
    n = (ws.size - REF) // 3
    ref = ws[REF:].reshape((n, 3))
    u, du, rates, drates, defl, ddefl, _ = horizon_riccati(
        ws[AD:BD].reshape((N_XI, N_XI)), ws[BD:CD].reshape((N_XI, N_ACT)), ws[CD:A], ws[A:B].reshape((N_FAST, N_FAST)),
        ws[B:C].reshape((N_FAST, N_ACT)), ws[C:XI0], ws[XI0:REF], mem[Z:Z + 3], ref, w, cst[DT], p_term, x_ss,
        cst[TAU:])
    peak, finite = _max_abs_and_finite(rates, drates, ref)
    return u, du, rates, drates, defl, ddefl, peak, finite


prepare = interruptible(_prepare)
solve = interruptible(_solve)


def constants(dt_s: float, roll_tau_apply_s: float, roll_tau_arrest_s: float, alpha_tau_s: float, beta_tau_s: float,
              preview: bool, actuator_tau_s) -> np.ndarray:
    """The ``cst`` vector (module docstring)."""
    return np.array([dt_s, roll_tau_apply_s, roll_tau_arrest_s, alpha_tau_s, beta_tau_s, 1.0 if preview else 0.0,
                     *(float(t) for t in actuator_tau_s)])


_warmed = False  # set once the kernels are compiled or loaded in this process (forked workers inherit it)


def warm_up() -> None:
    """Compile (or load from numba's cache) both kernels now, not in the first control step."""
    global _warmed
    if _warmed:
        return
    n = 2
    mem, ws = np.zeros(MEM_SIZE), np.zeros(ws_size(n))
    cst = constants(0.01, 0.8, 0.4, 0.5, 0.5, True, (0.05, 0.05, 0.05))
    prepare(mem, ws, np.zeros(N_PACKED), np.ones((4, n - 1)), cst, np.zeros(3), True, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0,
            0.0, 0.0, 0.0)
    solve(mem, ws, np.ones(N_RES), np.zeros((N_X, N_X)), np.zeros((N_X, 4)), cst)
    _warmed = True
