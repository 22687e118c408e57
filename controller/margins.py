"""Frozen-time disk margins of the receding-horizon law, the loop broken at the actuator command inputs.

At one instant the law's first move is u_k = F xi_k + F_z z_k (controller.analysis) with the
integrators updated from the measured state before the move, z_k = z_{k-1} + dt (r - C xi_k). As a
dynamic controller with state w_k = z_{k-1} (3 states) and input xi_k (8):

    w_{k+1} = w_k - dt C xi_k
    u_k     = F_z w_k + (F - dt F_z C) xi_k

around the plant model xi_{k+1} = Ad xi_k + Bd u_k (the reduced model of the aircraft as damaged,
ZOH at dt; its closed loop has the poles of controller.analysis.closed_loop_matrix). Broken at u
(elevator, aileron, rudder commands), the return ratio is M(z) = K(z) P(z), closed with positive
feedback u = M u; in python-control's negative-feedback convention the loop transfer is L = -M.

Margins (Seiler, Packard & Gahinet, "An Introduction to Disk Margins", IEEE CSM 40(5), 2020;
``control.disk_margins``, balanced disk, skew 0): the disk margin alpha is 1 / max over frequency of
|S - I/2| (SISO) or of its structured singular value with one complex scalar per loop (multi-loop,
slycot's AB13MD upper bound), S = (I + L)^-1. It guarantees stability for any gain in
[(1 - alpha/2)/(1 + alpha/2), (1 + alpha/2)/(1 - alpha/2)] (the disk gain margin, dB) or any phase
change up to the disk phase margin (deg), in one loop at a time (the others closed: its sensitivity
is S_ii) or in all three loops at once, independently. A disk margin is a lower bound on the
classical gain and phase margins of the same loop.

What it means for a receding-horizon law: the margin of the LTI loop the law forms at that instant
(its first-move gain, frozen, around the model frozen at that state); not a margin of the nonlinear,
time-varying loop the aircraft flies, nor of the LP limiter (inactive in the linear loop).
A nominally unstable frozen-time loop (a pole outside the unit circle) has no margin: 0 dB / 0 deg.

Discrete time: the frequency grid runs to the Nyquist frequency pi/dt (314 rad/s at 100 Hz), log
spaced, then each margin's worst frequency is refined on a fine local grid. The sweeps are compiled
(controller.margins_kernel; the numpy ones here are its reference, loop_margins(compiled=False)), and
disk_margins builds the loop and its sensitivity in the same compiled call; AB13MD (~0.63 ms a call, at
one of the two multi-loop peaks most often: worst_of_two) is then most of the cost: ~0.9 ms per
frozen-time loop (docs/performance.md).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from controller import margins_kernel, numpy_lapack
from controller.analysis import MARGINAL, N_Z
from controller.design_model import N_ACT, N_XI, DiscreteModel
from controller.lq import TRACKED_ROWS

SURFACES = ("de", "da", "dr")  # the actuator command inputs, in u's order (elevator, aileron, rudder)
OMEGA_MIN_RAD_S = 1e-2  # lowest frequency of the grid: a 630-s period, beyond any run
N_GRID = 120  # log-spaced points to the Nyquist frequency
N_REFINE = 24  # points of the local grid around each worst frequency
COLUMNS = tuple([f"disk_gm_{s}_db" for s in SURFACES] + ["disk_gm_multi_db"]
                + [f"disk_pm_{s}_deg" for s in SURFACES] + ["disk_pm_multi_deg", "disk_multi_freq_rad_s"])


@dataclass(frozen=True)
class DiskMargins:
    """Disk gain margins (dB) and phase margins (deg) of one frozen-time loop broken at the actuator
    commands: per surface (loop at a time, the other two closed; order elevator, aileron, rudder)
    and multi-loop (all three at once, independent perturbations). multi_freq_rad_s: where the
    multi-loop disk margin is least. nominally_stable False: the loop is already unstable, so every
    margin is 0 (no perturbation is needed to destabilize it)."""

    gm_db: tuple[float, ...]
    pm_deg: tuple[float, ...]
    gm_multi_db: float
    pm_multi_deg: float
    multi_freq_rad_s: float
    nominally_stable: bool = True

    @property
    def least_gm_db(self) -> float:
        return float(min(min(self.gm_db), self.gm_multi_db))

    @property
    def least_pm_deg(self) -> float:
        return float(min(min(self.pm_deg), self.pm_multi_deg))

    def row(self) -> tuple[float, ...]:
        """Values in COLUMNS order."""
        return (*self.gm_db, self.gm_multi_db, *self.pm_deg, self.pm_multi_deg, self.multi_freq_rad_s)


def controller_matrices(f: np.ndarray, fz: np.ndarray, dt_s: float):
    """(Ak, Bk, Ck, Dk) of the law as a dynamic controller xi -> u (module docstring)."""
    c = np.zeros((N_Z, N_XI))
    c[[0, 1, 2], list(TRACKED_ROWS)] = 1.0
    return np.eye(N_Z), -dt_s * c, fz, f - dt_s * fz @ c


@dataclass(frozen=True)
class Loop:
    """L = -K P broken at the actuator commands, discrete, no feedthrough: state (xi_k, w_k) (11), input
    v_k (the commands entering the actuators), output u_k (the law's commands), sign for negative
    feedback: xi_{k+1} = Ad xi + Bd v, w_{k+1} = w + Bk xi, -L's output u = Ck w + Dk xi; closing
    v = u gives the law's loop."""

    a: np.ndarray
    b: np.ndarray
    c: np.ndarray
    dt_s: float

    def statespace(self):
        """The same loop as a python-control StateSpace (the reference the kernel is checked against)."""
        import control
        return control.ss(self.a, self.b, self.c, np.zeros((self.c.shape[0], self.b.shape[1])), self.dt_s)


def loop_at_inputs(f: np.ndarray, fz: np.ndarray, plant: DiscreteModel) -> Loop:
    """The frozen-time loop of the law with first-move gains (f, fz) around ``plant``, broken at u."""
    ak, bk, ck, dk = controller_matrices(f, fz, plant.dt_s)
    a = np.block([[plant.ad, np.zeros((N_XI, N_Z))], [bk, ak]])
    b = np.vstack([plant.bd, np.zeros((N_Z, N_ACT))])
    return Loop(a, b, -np.hstack([dk, ck]), plant.dt_s)


def frequency_grid(dt_s: float, n: int = N_GRID) -> np.ndarray:
    """Log-spaced frequencies (rad/s) from OMEGA_MIN_RAD_S to the Nyquist frequency pi/dt."""
    return np.logspace(math.log10(OMEGA_MIN_RAD_S), math.log10(math.pi / dt_s), n)


def gain_phase(alpha):
    """Balanced disk (skew 0) margin alpha -> (gain margin dB, phase margin deg), as control.disk_margins
    gives them: 20 log10((2 + alpha) / (2 - alpha)) (inf for alpha >= 2) and 2 atan(alpha / 2)."""
    alpha = np.asarray(alpha, dtype=float)
    with np.errstate(divide="ignore", invalid="ignore"):
        gm = np.where(alpha < 2.0, 20.0 * np.log10((2.0 + alpha) / np.where(alpha < 2.0, 2.0 - alpha, 1.0)), np.inf)
    return gm, np.degrees(2.0 * np.arctan(alpha / 2.0))


class SensitivityKernel:
    """S(e^{j w dt}) = (I + L)^-1 of one frozen-time loop at many frequencies at once, from the
    eigendecomposition of its closed-loop matrix (L has no feedthrough: S = I - C (zI - A + B C)^-1 B)."""

    def __init__(self, loop: Loop):
        lam, v = np.linalg.eig(loop.a - loop.b @ loop.c)
        self.poles = lam
        self.cv = loop.c @ v
        self.vib = np.linalg.solve(v, loop.b)
        self.dt_s = loop.dt_s

    def __call__(self, omega: np.ndarray) -> np.ndarray:
        """(n, 3, 3) complex: S at each frequency (rad/s)."""
        z = np.exp(1j * np.asarray(omega) * self.dt_s)
        g = 1.0 / (z[:, None] - self.poles[None, :])  # (n, 11)
        return np.eye(self.cv.shape[0])[None] - (self.cv[None] * g[:, None, :]) @ self.vib


def _upper_bounds(m: np.ndarray) -> np.ndarray:
    """(n,) upper bounds on mu of (n, 3, 3) matrices with one complex scalar block per loop:
    the largest singular value of D M D^-1 with D from a few Osborne balancing sweeps."""
    d = np.ones(m.shape[:2])
    a = np.abs(m)
    for _ in range(6):
        for i in range(m.shape[1]):
            scaled = a * d[:, :, None] / d[:, None, :]
            row = np.sum(scaled[:, i, :], axis=1) - scaled[:, i, i]
            col = np.sum(scaled[:, :, i], axis=1) - scaled[:, i, i]
            ok = (row > 0) & (col > 0)
            d[:, i] *= np.where(ok, np.sqrt(np.where(ok, col, 1.0) / np.where(ok, row, 1.0)), 1.0)
    scaled = m * d[:, :, None] / d[:, None, :]
    return np.linalg.svd(scaled, compute_uv=False)[:, 0]


def _singular_max(m: np.ndarray) -> np.ndarray:
    """(n,) largest singular values of (n, 3, 3) complex matrices."""
    return np.sqrt(np.maximum(np.linalg.eigvalsh(np.conj(np.swapaxes(m, 1, 2)) @ m)[:, -1], 0.0))


def _balanced_upper(m: np.ndarray, sweeps: int = 6) -> np.ndarray:
    """(n,) upper bounds on mu of (n, 3, 3) matrices with one complex scalar block per loop: the
    largest singular value of D M D^-1 (any positive diagonal D bounds mu) with D from Osborne
    balancing sweeps of the off-diagonal moduli (row by row)."""
    a = np.abs(m) * (1.0 - np.eye(m.shape[1]))[None]
    d = np.ones(m.shape[:2])
    for _ in range(sweeps):
        for i in range(m.shape[1]):
            row = np.einsum("nj,nj->n", a[:, i, :], 1.0 / d) * d[:, i]
            col = np.einsum("nj,nj->n", a[:, :, i], d) / d[:, i]
            ok = (row > 0) & (col > 0)
            d[:, i] *= np.where(ok, np.sqrt(np.where(ok, col, 1.0) / np.where(ok, row, 1.0)), 1.0)
    return _singular_max(m * (d[:, :, None] / d[:, None, :]))


def _ab13md(m: np.ndarray) -> float:
    """AB13MD's upper bound on mu (slycot, as control.disk_margins calls it) of one 3x3 matrix with one
    complex scalar block per loop."""
    from slycot import ab13md
    n = m.shape[0]
    return float(ab13md(np.asfortranarray(m), np.ones(n, dtype=int), np.full(n, 2, dtype=int))[0])


def _multi_loop_worst(kernel: "SensitivityKernel", omega: np.ndarray, st: np.ndarray,
                      refine: bool = True) -> tuple[float, float]:
    """(least multi-loop disk margin, its frequency rad/s): 1 / the largest bound on mu(S - I/2) with one
    complex scalar block per loop (st: S - I/2 on the grid). mu lies between the largest diagonal modulus (one loop perturbed alone) and
    any D-scaled largest singular value; a frequency whose unscaled singular value is below the
    largest diagonal modulus cannot hold the maximum, so the balanced bound is formed only at the
    others, and AB13MD (slycot, what control.disk_margins calls at every frequency) at the peak of
    the grid and at the peak of a fine grid between its neighbours. On the frozen-time loops the
    balanced bound equals AB13MD's to ~1e-14; the tests compare with control.disk_margins."""
    if st.shape[1] == 1:
        mu = np.abs(st[:, 0, 0])
        i = int(np.argmax(mu))
        return 1.0 / float(mu[i]), float(omega[i])
    lower = np.max(np.abs(np.diagonal(st, axis1=1, axis2=2)), axis=1)  # one loop perturbed alone
    candidates = np.flatnonzero(_singular_max(st) >= (1.0 - 1e-9) * np.max(lower))  # rounding: sigma = |m_ii|
    i = int(candidates[np.argmax(_balanced_upper(st[candidates]))])
    best, where = _ab13md(st[i]), float(omega[i])
    if not refine:
        return 1.0 / best, where
    fine = np.linspace(omega[max(i - 1, 0)], omega[min(i + 1, len(omega) - 1)], N_REFINE)
    st_fine = kernel(fine) - 0.5 * np.eye(st.shape[1])
    j = int(np.argmax(_balanced_upper(st_fine)))
    at = _ab13md(st_fine[j])
    if at > best:
        best, where = at, float(fine[j])
    return 1.0 / best, where


AB13MD_OVER_BALANCED = 1e-4  # AB13MD's bound exceeds the balanced one by at most this, relative (seen: 1.0e-6)


def worst_of_two(st_grid: np.ndarray, st_fine: np.ndarray, bal_grid: float, bal_fine: float) -> tuple[float, bool]:
    """(AB13MD's bound at the fine grid's point if it is above the grid point's, else at the grid point's;
    whether it is the fine point's): what _multi_loop_worst returns (``at > best``), most often with one
    AB13MD call (~0.63 ms) instead of two. bal_*: the balanced D-scaled bounds there (margins_kernel).
    AB13MD minimizes its bound over D (and G) scalings, so it is not above the balanced D's bound but by
    its tolerance: over 1,180 peaks of the law's loops (sessions 7 and 9) AB13MD / balanced - 1 <= 1.0e-6;
    AB13MD_OVER_BALANCED allows 100x that. AB13MD is called first where the balanced bound is larger; if
    its value exceeds the other point's balanced bound x (1 + AB13MD_OVER_BALANCED), the other point's
    AB13MD cannot exceed it and is not called (skipped at 237 of 260 peaks of three scenarios, both plants)."""
    if bal_fine > bal_grid:
        at = _ab13md(st_fine)
        if at > bal_grid * (1.0 + AB13MD_OVER_BALANCED):
            return at, True
        best = _ab13md(st_grid)
    else:
        best = _ab13md(st_grid)
        if best >= bal_fine * (1.0 + AB13MD_OVER_BALANCED):
            return best, False
        at = _ab13md(st_fine)
    return (at, True) if at > best else (best, False)


def _worst(kernel: "SensitivityKernel", omega: np.ndarray, st: np.ndarray, measure,
           refine: bool = True) -> tuple[float, float]:
    """(least disk margin alpha, its frequency rad/s) of 1 / measure(S - I/2) over the grid (st: S - I/2
    there), then again on a fine grid between the worst point's neighbours."""
    peak = measure(st)
    i = int(np.argmax(peak))
    if not refine:
        return 1.0 / float(peak[i]), float(omega[i])
    fine = np.linspace(omega[max(i - 1, 0)], omega[min(i + 1, len(omega) - 1)], N_REFINE)
    peak_fine = measure(kernel(fine) - 0.5 * np.eye(st.shape[1]))
    j = int(np.argmax(peak_fine))
    if peak_fine[j] > peak[i]:
        return 1.0 / float(peak_fine[j]), float(fine[j])
    return 1.0 / float(peak[i]), float(omega[i])


def single_loop(loop, i: int):
    """The SISO loop of actuator command i with the other two loops closed (loop at a time): the
    negative-feedback L_i, whose sensitivity 1 / (1 + L_i) is S_ii (the reference the kernel is
    checked against, with control.disk_margins)."""
    import control
    m = -loop.statespace()  # return ratio, positive feedback
    others = np.eye(loop.b.shape[1])
    others[i, i] = 0.0
    closed = control.feedback(m, control.ss([], [], [], others, loop.dt_s), sign=+1)
    return -closed[i, i]


_TRACKED = np.array(TRACKED_ROWS, dtype=np.int64)
_grids: dict[float, np.ndarray] = {}  # dt_s -> frequency_grid(dt_s) (never written to)


def disk_margins(f: np.ndarray, fz: np.ndarray, plant: DiscreteModel, omega: np.ndarray | None = None,
                 refine: bool = True, compiled: bool = True) -> DiskMargins:
    """Disk margins of the law with first-move gains (f, fz) closing the loop around ``plant``. compiled (the
    default grid, refined, numpy's LAPACK found: controller.numpy_lapack): the loop, its sensitivity's
    eigendecomposition and the sweeps in one call (margins_kernel.margins_sweeps), then AB13MD
    (worst_of_two): the same bits as loop_margins(loop_at_inputs(f, fz, plant)) (tests/test_margins.py),
    which runs otherwise, and where the kernel refuses the loop (dgeev not converged, singular eigenvectors)."""
    if compiled and refine and omega is None and numpy_lapack.AVAILABLE and plant.bd.shape[1] == N_ACT:
        dt = plant.dt_s
        grid = _grids.get(dt)
        if grid is None:
            grid = _grids.setdefault(dt, frequency_grid(dt))
        out = margins_kernel.margins_sweeps_checked(
            np.ascontiguousarray(plant.ad, dtype=float), np.ascontiguousarray(plant.bd, dtype=float),
            np.ascontiguousarray(f, dtype=float), np.ascontiguousarray(fz, dtype=float), _TRACKED, float(dt), grid,
            N_REFINE, MARGINAL)
        if out[0] == 0:
            if not out[1]:
                zeros = (0.0,) * N_ACT
                return DiskMargins(zeros, zeros, 0.0, 0.0, float("nan"), nominally_stable=False)
            alphas, _, st_grid, st_fine, w_fine, w_grid, bal_grid, bal_fine = out[2:]
            best, fine = worst_of_two(st_grid, st_fine, bal_grid, bal_fine)
            gm, pm = gain_phase(np.append(alphas, 1.0 / best))  # elementwise as four calls (tested)
            return DiskMargins(tuple(gm[:N_ACT].tolist()), tuple(pm[:N_ACT].tolist()), float(gm[N_ACT]),
                               float(pm[N_ACT]), float(w_fine if fine else w_grid))
    return loop_margins(loop_at_inputs(f, fz, plant), omega, refine)


def loop_margins(loop: Loop, omega: np.ndarray | None = None, refine: bool = True,
                 compiled: bool = True) -> DiskMargins:
    """Disk margins of a loop broken at its inputs: per input with the others closed, and all at once.
    Without ``refine``, equal to control.disk_margins of single_loop(loop, i) and of loop.statespace()
    on the same grid (tests); with it, each worst frequency is refined between its grid neighbours.
    compiled: the sweeps by controller.margins_kernel (three inputs, refined); False: in numpy here
    (the kernel's reference; the same numbers to rounding, tests/test_margins.py)."""
    kernel = SensitivityKernel(loop)
    n = loop.b.shape[1]
    if np.max(np.abs(kernel.poles)) > 1.0 + MARGINAL:
        zeros = tuple([0.0] * n)
        return DiskMargins(zeros, zeros, 0.0, 0.0, float("nan"), nominally_stable=False)
    omega = frequency_grid(loop.dt_s) if omega is None else np.asarray(omega, dtype=float)
    if refine and n == 3 and compiled:
        return _compiled_margins(kernel, omega, loop.dt_s)
    st = kernel(omega) - 0.5 * np.eye(n)
    per = []
    for i in range(n):
        alpha, _ = _worst(kernel, omega, st, lambda m, i=i: np.abs(m[:, i, i]), refine)
        per.append(gain_phase(alpha))
    alpha, w = _multi_loop_worst(kernel, omega, st, refine)
    gm, pm = gain_phase(alpha)
    return DiskMargins(tuple(float(p[0]) for p in per), tuple(float(p[1]) for p in per), float(gm), float(pm), w)


def _compiled_margins(kernel: SensitivityKernel, omega: np.ndarray, dt_s: float) -> DiskMargins:
    """loop_margins' refined sweeps by controller.margins_kernel; the larger of AB13MD's bounds at the two
    frequencies it picks (the grid's and the fine grid's multi-loop peaks), as _multi_loop_worst, by
    worst_of_two."""
    alphas, _, st_grid, st_fine, w_fine, w_grid, bal_grid, bal_fine = margins_kernel.sweeps(
        np.ascontiguousarray(kernel.poles, dtype=np.complex128), np.ascontiguousarray(kernel.cv, dtype=np.complex128),
        np.ascontiguousarray(kernel.vib, dtype=np.complex128), dt_s, omega, N_REFINE)
    per = [gain_phase(a) for a in alphas]
    best, fine = worst_of_two(st_grid, st_fine, bal_grid, bal_fine)
    where = float(w_fine if fine else w_grid)
    gm, pm = gain_phase(1.0 / best)
    return DiskMargins(tuple(float(p[0]) for p in per), tuple(float(p[1]) for p in per), float(gm), float(pm), where)
