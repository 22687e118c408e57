"""The law protocol: what the harness asks of any flight control law, and what it gets back.

A law is an object with three verbs (the harness calls them in this order; one law object flies
one run at a time):

    reset(trim, pilot)             once, before the first step: ``trim`` the plant's state at the
                                   maneuver's start (stability axes fixed there, aircraft.frames:
                                   alpha_stab = 0, theta_stab = 0, the trim surfaces), ``pilot`` the
                                   pilot's command then (the prefilters' starting values)
    notify_failure(t_s, damage)    the plant's damage became ``damage`` (aircraft.damage.Damage) at
                                   t_s; what the law does with it is its own business
                                   (the paper's law: ControllerSettings.failure_knowledge)
    step(measured, pilot)          every 10 ms: the measured state (aircraft.condition.PlantState,
                                   after the sensors) and the pilot's command -> a :class:`LawStep`,
                                   or just the three actuator commands (a SurfaceCommand, or any
                                   sequence of 3 numbers: elevator, aileron, rudder, rad)

and, optionally, ``frozen_time_gains(measured, pilot) -> FrozenTimeGains | None``: the law's
first move at this instant as a linear feedback in the form of the paper's law (below), so the
harness can close it around the reduced model of the aircraft (controller.analysis: frozen-time
poles, controller.margins: disk margins). A law without it, or returning None, gets the
closed-loop simulation criteria only; the frozen-time ones are NOT EVALUATED, saying why.

Everything a :class:`LawStep` carries beyond the command is optional: the history's columns a law
does not fill are written empty (NaN, and an empty lp_status), and the criteria that need them
are NOT EVALUATED with the reason.

A user's law is a class named in a scenario, ``[controller] law = "python:package.module:Class"``,
built as ``Class(context, **params)`` with a :class:`LawContext` and the ``[controller.params]``
table; its __init__ may raise ValueError or TypeError for bad params (the harness reports it as
the user's mistake, one line). ``examples/roll_pi_law.py`` is one.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from typing import Callable, Protocol, runtime_checkable

import numpy as np

from aircraft.condition import PlantState, SurfaceCommand
from aircraft.damage import Damage
from aircraft.derivatives import DerivativeSet

DerivativeSource = Callable[[Damage], DerivativeSet]  # damage state -> reduced-model derivative set

BUILTIN_LAWS = ("rh-lq", "lqr")  # the paper's receding-horizon LQ (controller.law), the baseline (controller.lqr_servo)
DEFAULT_LAW = "rh-lq"
# a user's law: python:package.module:ClassName (dotted module path, a class name)
PYTHON_LAW = re.compile(r"python:([A-Za-z_][A-Za-z0-9_]*(?:\.[A-Za-z_][A-Za-z0-9_]*)*):([A-Za-z_][A-Za-z0-9_]*)")


@dataclass(frozen=True)
class PilotCommand:
    """Pilot inputs: stability-axis roll rate (rad/s), stability-axis alpha and beta (rad)."""

    p_rad_s: float
    alpha_stab_rad: float
    beta_rad: float


@dataclass(frozen=True)
class LimiterReport:
    """What a command limiter did this step. eps: (P rad/s, alpha rad, beta rad) added to the
    reference; status: inactive, optimal, first_step, first_step_unbounded, least_violation, disabled
    (or the law's own word); max_violation_rad_s: largest predicted surface rate minus the rate bound (<= 0: met)."""

    eps: np.ndarray
    status: str
    max_violation_rad_s: float


@dataclass(frozen=True, kw_only=True)
class LawStep:
    """One step of a law. command: actuator commands (rad). The rest is optional (None: the law
    does not produce it; the history's column is then empty):
    reference_prefiltered: (P rad/s, alpha rad, beta rad) the pilot's command after the law's
        prefilters / handling-qualities models (history p_prefilt, alpha_hq, beta_hq);
    reference_relaxed: the reference the law actually tracked (p_ref, alpha_ref, beta_ref);
    limiter: a command limiter's report (eps, lp_status, lp_max_violation_rad_s), any object with
        eps, status and max_violation_rad_s (controller.limiter.LimiterResult is one);
    model_failed: whether the law designs with a damaged model;
    timings_ms: wall ms per stage, keys of harness.schema.TIMING (linearize, lq, limiter, lp_solve,
        identify, guard, total); the harness times the whole call when "total" is absent;
    identification: controller.model_guard.IdentificationSnapshot (failure_knowledge identified)."""

    command: SurfaceCommand
    reference_prefiltered: np.ndarray | None = None
    reference_relaxed: np.ndarray | None = None
    limiter: object | None = None
    model_failed: bool | None = None
    timings_ms: dict | None = None
    identification: object | None = None


@dataclass(frozen=True)
class FrozenTimeGains:
    """The law's first move at one instant, u_0 = F xi + F_z z + g (rad), in the paper's form:
    xi = (P, Q, R [rad/s], alpha, beta [rad], de, da, dr [rad]) the design state (stability axes,
    the surfaces' deflections), z = (z_P rad, z_alpha, z_beta rad s) integrators updated at the
    start of each step with the new measurement, z_k = z_{k-1} + dt (r - (P, alpha, beta)_k)
    (controller.law). f: (3, 8) d u_0 / d xi; f_z: (3, 3) d u_0 / d z (zeros for an integrator the
    law does not have). controller.analysis closes it around a plant model."""

    f: np.ndarray
    f_z: np.ndarray

    def __post_init__(self):
        f, fz = np.asarray(self.f, dtype=float), np.asarray(self.f_z, dtype=float)
        if f.shape != (3, 8) or fz.shape != (3, 3):
            raise ValueError(f"frozen-time gains must be F (3, 8) and F_z (3, 3), got {f.shape} and {fz.shape}")
        if not (np.all(np.isfinite(f)) and np.all(np.isfinite(fz))):
            raise ValueError("frozen-time gains are not finite")
        object.__setattr__(self, "f", f)
        object.__setattr__(self, "f_z", fz)

    def as_tuple(self) -> tuple[np.ndarray, np.ndarray]:
        return self.f, self.f_z


@dataclass(frozen=True)
class LawContext:
    """What the harness gives a law when it builds it.
    settings: controller.settings.ControllerSettings (dt_s, weights, actuator tau_s, failure
        knowledge, prefilters ...) as the scenario sets them; a law may use or ignore them.
    derivatives_for: damage -> the reduced model's derivative set at the scenario's derivative trim
        (aircraft.derivatives.DerivativeSet; INTACT from aircraft.damage for the intact aircraft).
    limiter: a controller.limiter.CommandLimiter built for settings.limiter (reused across runs in
        a process), or None.
    law: the law's name as the scenario gives it ("rh-lq", "lqr", "python:pkg.mod:Class")."""

    settings: object
    derivatives_for: DerivativeSource
    limiter: object | None = None
    law: str = "rh-lq"
    params: dict = field(default_factory=dict)


@runtime_checkable
class Law(Protocol):
    """The verbs the harness calls (module docstring)."""

    def reset(self, trim: PlantState, pilot: PilotCommand) -> None: ...

    def notify_failure(self, t_s: float, damage: Damage) -> None: ...

    def step(self, measured: PlantState, pilot: PilotCommand) -> LawStep | SurfaceCommand: ...
