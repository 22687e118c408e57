"""Frozen-time closed-loop analysis of the receding-horizon law (evidence, not control).

At one operating point the law's first move is affine in the design state and the
integrators, u_0 = F xi + F_z z + g (lq.py; the optimum is linear in the data), so F and
F_z follow exactly from unit solves. With the integrator update of law.py,
z_k = z_{k-1} + dt (r - C x_k), and a plant model xi_{k+1} = Ad xi + Bd u + cd, the
closed loop in (xi, z) (11 states) is

    xi_{k+1} = (Ad + Bd F) xi_k + Bd F_z z_k                      + const
    z_{k+1}  = -dt C (Ad + Bd F) xi_k + (I - dt C Bd F_z) z_k      + const

The plant model may differ from the controller's (a failure the controller does not
know of). Eigenvalues are per control step; s = ln(lambda) / dt gives the equivalent
continuous poles (1/s), damping ratio -Re(s)/|s|.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from controller import design_kernel, modes_kernel, numpy_lapack
from controller.design_model import N_XI, DiscreteModel, discretize
from controller.handling import NO_DUTCH_ROLL, DutchRoll, dutch_roll, participation
from controller.linearization import Linearization, linearize
from controller.lq import TRACKED_ROWS, HorizonLQ

MARGINAL = 1e-9  # |lambda| - 1 below which a pole counts as on the unit circle
AIRCRAFT_PART = 1e-6  # relative size of an eigenvector's (P, Q, R, alpha, beta) part that counts
N_Z = 3  # integrator states z (P, alpha, beta), after xi in the closed-loop state
INTEGRATOR_SHARE = 0.5  # a pole is an integrator's when its participation on z is at least this

@dataclass(frozen=True)
class ClosedLoopModes:
    """eigenvalues: (11,) discrete-time closed-loop poles. s_1_s: ln(lambda)/dt (1/s).
    spectral_radius: max |lambda| (< 1 is stable). unstable_modes: count of |lambda| > 1 + MARGINAL
    (a pole on the unit circle to rounding, e.g. an integrator driving a dead surface, is marginal:
    not counted here, but max_real_s_1_s is then ~0, not < 0).
    max_real_s_1_s: max Re(s) = ln(spectral radius)/dt (1/s; < 0 is stable; its inverse is the
    slowest mode's time constant, or the divergence's e-folding time when positive).
    min_damping: least damping ratio of the oscillatory modes (|Im s| > 1e-6 rad/s), NaN if none.
    least_damped_freq_rad_s: |Im s| of that mode (rad/s).
    max_real_aircraft_s_1_s: max Re(s) over the modes that move the aircraft, i.e. whose eigenvector
    has a (P, Q, R, alpha, beta) part above AIRCRAFT_PART of its norm (1/s). A mode without one lives
    in the actuators and integrators alone: a dead surface held where it is, or an integrator whose
    only surface is dead (lambda = 1 with the whole rudder lost, whatever the controller knows).
    integrator_share: (11,) participation of the integrator states z in each pole (0..1; the
    participation factors |l_k r_k| of the left/right eigenvectors, normalized per pole, summed over z).
    max_real_non_integrator_s_1_s: max Re(s) over the other poles.
    max_real_integrator_s_1_s: max Re(s) over the integrators' poles (share >= INTEGRATOR_SHARE) and the
    held ones (|lambda - 1| <= MARGINAL without an aircraft part: a dead surface held where it is);
    ~0 (to rounding) for an integrator that drives a surface with no effect, a pure integrator.
    dutch_roll: the Dutch-roll mode identified by its participation on (beta, R) (controller.handling)."""

    eigenvalues: np.ndarray
    s_1_s: np.ndarray
    spectral_radius: float
    max_real_s_1_s: float
    unstable_modes: int
    min_damping: float
    least_damped_freq_rad_s: float
    max_real_aircraft_s_1_s: float = float("nan")
    integrator_share: np.ndarray | None = None
    max_real_non_integrator_s_1_s: float = float("nan")
    max_real_integrator_s_1_s: float = float("nan")
    dutch_roll: DutchRoll = NO_DUTCH_ROLL


def first_move_gains(lq: HorizonLQ, model: DiscreteModel, lin: Linearization,
                     roll_stick: bool) -> tuple[np.ndarray, np.ndarray]:
    """(F 3x8, F_z 3x3): d(u_0)/d(xi) and d(u_0)/d(z) of the law at this linearization (the first
    stage's Riccati gain K_0; tests compare it with unit re-solves of ``lq.solve`` and with the
    condensed normal equations)."""
    return lq.first_move_gains(model, lin, roll_stick)


def closed_loop_matrix(f: np.ndarray, fz: np.ndarray, plant: DiscreteModel, dt_s: float) -> np.ndarray:
    """The (11, 11) map (xi_k, z_k) -> (xi_{k+1}, z_{k+1}) of the module docstring."""
    c = np.zeros((3, N_XI))
    c[[0, 1, 2], list(TRACKED_ROWS)] = 1.0
    axx = plant.ad + plant.bd @ f
    axz = plant.bd @ fz
    out = np.empty((N_XI + 3, N_XI + 3))  # the blocks copied in place (np.block's assembly costs ~20 us a call)
    out[:N_XI, :N_XI] = axx
    out[:N_XI, N_XI:] = axz
    out[N_XI:, :N_XI] = -dt_s * c @ axx
    out[N_XI:, N_XI:] = np.eye(3) - dt_s * c @ axz
    return out


def frozen_closed_loop(lq: HorizonLQ, model: DiscreteModel, lin: Linearization, plant: DiscreteModel,
                       roll_stick: bool, gains: tuple[np.ndarray, np.ndarray] | None = None) -> ClosedLoopModes:
    """Poles of the law designed on (model, lin) closing the loop around ``plant``. gains: the law's
    (F, F_z) there when already computed (first_move_gains), e.g. for controller.margins too."""
    f, fz = gains if gains is not None else first_move_gains(lq, model, lin, roll_stick)
    return closed_loop_modes(f, fz, plant)


def closed_loop_modes(f: np.ndarray, fz: np.ndarray, plant: DiscreteModel) -> ClosedLoopModes:
    """Poles of any law whose first move is u = F xi + F_z z (controller.protocol.FrozenTimeGains:
    F 3x8, F_z 3x3, the integrators of the module docstring) closing the loop around ``plant``
    (period plant.dt_s)."""
    dt = plant.dt_s
    lam, vec = np.linalg.eig(closed_loop_matrix(f, fz, plant, dt))
    shares = participation(vec)
    share = integrator_share(shares, vec.shape[1])
    s = np.log(lam.astype(complex)) / dt
    moves = np.linalg.norm(vec[:5], axis=0) > AIRCRAFT_PART * np.linalg.norm(vec, axis=0)
    mag = np.abs(s)
    oscillatory = np.abs(s.imag) > 1e-6
    damping = np.where(mag > 0, -s.real / np.where(mag > 0, mag, 1.0), 1.0)
    if oscillatory.any():
        i = int(np.flatnonzero(oscillatory)[np.argmin(damping[oscillatory])])
        zeta, freq = float(damping[i]), float(abs(s[i].imag))
    else:
        zeta, freq = float("nan"), float("nan")
    # set apart with the integrators: a pole at lambda = 1 to rounding that does not move the aircraft,
    # i.e. a dead surface held where it is (with a whole surface lost, a repeated lambda = 1 splits its
    # participation arbitrarily between the integrator and the dead actuator: 0.0 or +-7e-14 1/s, a coin
    # flip for a "< 0" verdict)
    held = ~moves & (np.abs(lam - 1.0) <= MARGINAL)
    integ = (share >= INTEGRATOR_SHARE) | held
    return ClosedLoopModes(eigenvalues=lam, s_1_s=s, spectral_radius=float(np.max(np.abs(lam))),
                           max_real_s_1_s=float(np.max(s.real)), unstable_modes=int(np.sum(np.abs(lam) > 1.0 + MARGINAL)), min_damping=zeta,
                           least_damped_freq_rad_s=freq, integrator_share=share,
                           max_real_aircraft_s_1_s=float(np.max(s.real[moves])) if moves.any() else float("nan"),
                           max_real_non_integrator_s_1_s=float(np.max(s.real[~integ])) if (~integ).any() else float("-inf"),
                           max_real_integrator_s_1_s=float(np.max(s.real[integ])) if integ.any() else float("-inf"),
                           dutch_roll=dutch_roll(s, vec, shares) if shares is not None else NO_DUTCH_ROLL)


def integrator_share(shares: np.ndarray | None, n_poles: int) -> np.ndarray:
    """Share of the integrator states (the last N_Z) in each pole, from the participation factors
    (controller.handling.participation: scale-free, so it does not depend on the units of the states;
    an integrator driving a dead surface gives 1.0). Defective (no eigenvector basis): zeros, no pole
    called an integrator's."""
    return np.zeros(n_poles) if shares is None else shares[-N_Z:].sum(axis=0)



_TRACKED = np.array(TRACKED_ROWS, dtype=np.int64)
_packed: dict[int, tuple[object, np.ndarray]] = {}  # id(derivative set) -> (the set, design_kernel.pack(set))


def _pack(derivatives) -> np.ndarray:
    """design_kernel.pack of a derivative set, kept per set object (a run asks for a few, once per damage)."""
    hit = _packed.get(id(derivatives))
    if hit is not None and hit[0] is derivatives:
        return hit[1]
    if len(_packed) > 64:
        _packed.clear()
    packed = design_kernel.pack(derivatives)
    _packed[id(derivatives)] = (derivatives, packed)
    return packed


def modes_row(f: np.ndarray, fz: np.ndarray, plant_derivatives, x_fast, theta_rad: float, phi_rad: float,
              tau_s, dt_s: float, compiled: bool = True) -> tuple[tuple, DiscreteModel]:
    """(the modes row's closed-loop values, the plant model): the loop of gains (F 3x8, F_z 3x3) around the
    plant's reduced model (derivative set ``plant_derivatives``) linearized at X1 = x_fast (P, Q, R rad/s,
    alpha, beta rad), theta, phi (rad) and discretized with actuator time constants tau_s (s) at dt_s (s).
    The values, in harness.schema.MODES order after t_s: spectral radius, max Re s, unstable modes, min
    damping, its frequency, max Re s of the aircraft's, the non-integrators' and the integrators' poles,
    then the Dutch roll's (controller.handling.DutchRoll.row). compiled: one call of
    controller.modes_kernel.plant_row (the same bits as the numpy reference on this machine's BLAS,
    tests/test_modes_kernel.py); False, or a model the kernel refuses (not finite, dgeev not converged):
    linearize, discretize and closed_loop_modes, the reference."""
    if compiled and numpy_lapack.AVAILABLE:
        p, q, r, alpha, beta = x_fast
        tau = np.asarray(tau_s, dtype=float)
        status, row, ad, bd, cd = modes_kernel.plant_row_checked(
            np.ascontiguousarray(f, dtype=float), np.ascontiguousarray(fz, dtype=float), _pack(plant_derivatives),
            float(p), float(q), float(r), float(alpha), float(beta), float(theta_rad), float(phi_rad), tau,
            float(dt_s), _TRACKED)
        if status == 0:
            values = row.tolist()
            values[2] = int(values[2])
            return tuple(values), DiscreteModel(ad=ad, bd=bd, cd=cd, dt_s=dt_s)
    plant = discretize(linearize(plant_derivatives, np.array(x_fast), theta_rad, phi_rad), tau_s, dt_s)
    modes = closed_loop_modes(f, fz, plant)
    return (modes.spectral_radius, modes.max_real_s_1_s, modes.unstable_modes, modes.min_damping,
            modes.least_damped_freq_rad_s, modes.max_real_aircraft_s_1_s, modes.max_real_non_integrator_s_1_s,
            modes.max_real_integrator_s_1_s, *modes.dutch_roll.row()), plant
