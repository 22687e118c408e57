"""Which law flies a run (the scenario's ``[controller] law``), built before anything flies, and
what it returns checked every step (controller.protocol).

  "rh-lq"                          the paper's receding-horizon LQ (controller.law), with its
                                   ``linearization`` variants
  "lqr"                            the fixed-gain LQ servo designed at trim (controller.lqr_servo)
  "python:package.module:Class"    a user's law: ``Class(context, **params)`` with a
                                   controller.protocol.LawContext and ``[controller.params]``

A python: module is imported as Python would (sys.path), else from the current folder, else from
the scenario file's folder (so a law beside its scenario file needs no installing). Mistakes in the
choice (module or class missing, not a law, params refused) raise :class:`LawLoadError`, one line
naming ``controller.law`` or ``controller.params`` (the CLI exits 2 on it). A law that raises, returns
a non-finite command or the wrong shape during a run raises :class:`LawError` from :func:`checked_step`
/ :func:`checked_gains`: the run ends as "error" with that message, its rows so far kept.
"""

from __future__ import annotations

import dataclasses
import importlib
import inspect
import math
import os
import re
import sys
from pathlib import Path

import numpy as np

from aircraft.condition import PlantDivergence, SurfaceCommand
from controller.limiter import LimiterError
from controller.settings import ControllerSettings, LimiterSettings
from controller.protocol import BUILTIN_LAWS, PYTHON_LAW, FrozenTimeGains, LawContext, LawStep
from harness.scenario.limits import ScenarioError

VERBS = ("reset", "notify_failure", "step")  # what a law must have (controller.protocol.Law)


class LawLoadError(ScenarioError):
    """The scenario names a law that cannot be built; one line saying what and where (a
    ScenarioError: the CLI exits 2 on it, the API raises it)."""


class LawError(RuntimeError):
    """A law misbehaved during a run (raised, a non-finite command, the wrong shape)."""


def _import(module: str, scenario_source: str = ""):
    """The module, found on sys.path, else in the current folder, else beside the scenario file."""
    extra = [os.getcwd()]
    toml = re.match(r"(.*?\.toml)\b", scenario_source or "")
    if toml and Path(toml.group(1)).is_file():
        extra.append(str(Path(toml.group(1)).resolve().parent))
    tried = list(sys.path)
    for folder in [None] + extra:
        if folder is not None:
            if folder in sys.path:
                continue
            sys.path.append(folder)
            tried.append(folder)
        try:
            return importlib.import_module(module)
        except ModuleNotFoundError as exc:
            if exc.name is None or not (module == exc.name or module.startswith(exc.name + ".")):
                raise LawLoadError(f"controller.law: module {module!r} failed to import: {exc}") from None
        except Exception as exc:  # the user's module itself is broken: say how, in one line
            raise LawLoadError(f"controller.law: module {module!r} failed to import: {type(exc).__name__}: "
                               f"{_one_line(exc)}") from None
    raise LawLoadError(f"controller.law: no module named {module!r} (looked on sys.path, in {extra[0]}"
                       f"{' and ' + extra[1] if len(extra) > 1 else ''})")


def _one_line(exc: BaseException) -> str:
    return " ".join(str(exc).split()) or type(exc).__name__


def law_class(law: str, scenario_source: str = "") -> type:
    """The class a ``python:package.module:Class`` law names, checked to have the protocol's verbs."""
    m = PYTHON_LAW.fullmatch(law)
    if m is None:
        raise LawLoadError(f"controller.law: expected {', '.join(BUILTIN_LAWS)} or python:package.module:ClassName, "
                           f"got {law!r}")
    module_name, class_name = m.groups()
    module = _import(module_name, scenario_source)
    cls = getattr(module, class_name, None)
    if cls is None:
        raise LawLoadError(f"controller.law: module {module_name!r} ({getattr(module, '__file__', '?')}) has no "
                           f"{class_name!r}")
    if not inspect.isclass(cls):
        raise LawLoadError(f"controller.law: {module_name}:{class_name} is a {type(cls).__name__}, not a class")
    missing = [v for v in VERBS if not callable(getattr(cls, v, None))]
    if missing:
        raise LawLoadError(f"controller.law: {module_name}:{class_name} is not a law: it lacks "
                           f"{', '.join(m + '()' for m in missing)} (controller.protocol.Law)")
    return cls


def build(choice, settings, derivatives_for, limiter=None, scenario_source: str = ""):
    """The law of ``choice`` (harness.scenario.ControllerChoice) for one run, not yet reset.
    settings: controller.settings.ControllerSettings; limiter: a CommandLimiter to reuse (rh-lq)."""
    if choice.law == "rh-lq":
        from controller.law import RecedingHorizonController
        return RecedingHorizonController(settings, derivatives_for, limiter=limiter)
    if choice.law == "lqr":
        from controller.lqr_servo import LQRServo
        try:
            return LQRServo(settings, derivatives_for)
        except ValueError as exc:
            raise LawLoadError(f"controller.failure_knowledge: {exc}") from None
    cls = law_class(choice.law, scenario_source)
    params = dict(choice.params)
    context = LawContext(settings=settings, derivatives_for=derivatives_for, law=choice.law, params=params)
    try:
        inspect.signature(cls).bind(context, **params)
    except TypeError as exc:
        raise LawLoadError(f"controller.params: {choice.law} does not take them: {_one_line(exc)} (it is built as "
                           f"{cls.__name__}(context, **params); its signature: {_signature(cls)})") from None
    try:
        return cls(context, **params)
    except (ValueError, TypeError) as exc:
        raise LawLoadError(f"controller.params: {choice.law} refused them: {_one_line(exc)}") from None


def controller_settings(s) -> ControllerSettings:
    """The ControllerSettings a scenario (harness.scenario.Scenario) sets: weights, limiter, failure
    knowledge, terminal cost, estimator, the paper's law's linearization."""
    return ControllerSettings(weights=s.weights(), limiter=LimiterSettings(enabled=s.controller.limiter),
                              failure_knowledge=s.controller.failure_knowledge,
                              failure_delay_s=s.controller.failure_delay_s, terminal_cost=s.controller.terminal_cost,
                              estimator=s.controller.estimator, linearization=s.controller.linearization)


def check(scenario) -> None:
    """Build the scenario's law once, before anything flies, so a law that cannot be built is the
    user's mistake (LawLoadError, one line) and not a crashed run: a python: law is imported and
    constructed with its params (then dropped); lqr refuses failure_knowledge "identified"."""
    c = scenario.controller
    if c.law == "rh-lq":
        return
    if c.law == "lqr":
        if c.failure_knowledge == "identified":
            raise LawLoadError("controller.failure_knowledge: law lqr: \"identified\" is not supported (a fixed-gain "
                               "law); use switch, never or delayed")
        return
    from harness import reuse
    build(c, controller_settings(scenario), reuse.derivatives_source(scenario.condition, scenario.plant),
          scenario_source=scenario.source)


def _signature(cls) -> str:
    try:
        return f"{cls.__name__}{inspect.signature(cls)}"
    except (TypeError, ValueError):
        return "unknown"


def offers_frozen_time(law) -> bool:
    """Whether the law offers the frozen-time analysis (controller.protocol: frozen_time_gains)."""
    return callable(getattr(law, "frozen_time_gains", None))


def checked_step(out, name: str, t_s: float) -> LawStep:
    """A law's step output as a LawStep (a SurfaceCommand or 3 numbers are wrapped), its command
    finite and its references of 3 values; else LawError saying what came back."""
    step, given = (out, out.command) if isinstance(out, LawStep) else (None, out)
    cmd = given if isinstance(given, SurfaceCommand) else _command(given, name, t_s)
    if step is None:
        step = LawStep(command=cmd)
    elif cmd is not given:
        step = dataclasses.replace(step, command=cmd)
    u = (cmd.elevator_rad, cmd.aileron_rad, cmd.rudder_rad)
    if not all(isinstance(v, (int, float)) and math.isfinite(v) for v in u):
        raise LawError(f"law {name} returned a non-finite command (elevator, aileron, rudder) = "
                       f"({', '.join(repr(v) for v in u)}) rad at t={t_s:.2f} s")
    for field in ("reference_prefiltered", "reference_relaxed"):
        ref = getattr(step, field)
        if ref is not None and np.shape(ref) != (3,):
            raise LawError(f"law {name} returned {field} of shape {np.shape(ref)} at t={t_s:.2f} s; expected 3 "
                           f"values (P rad/s, alpha rad, beta rad) or None")
    return step


def _command(given, name: str, t_s: float) -> SurfaceCommand:
    """3 numbers (elevator, aileron, rudder rad) as a SurfaceCommand; LawError for anything else."""
    try:
        values = np.asarray(given, dtype=float)
    except (TypeError, ValueError):
        values = None
    if values is None or values.shape != (3,):
        what = type(given).__name__ + ("" if values is None else f" of shape {values.shape}")
        raise LawError(f"law {name} returned a {what} at t={t_s:.2f} s; expected a LawStep, a SurfaceCommand or "
                       f"3 numbers (elevator, aileron, rudder rad)")
    return SurfaceCommand(float(values[0]), float(values[1]), float(values[2]))


def checked_gains(law, name: str, measured, pilot) -> FrozenTimeGains | None:
    """The law's frozen-time gains at this instant (None: none offered now), checked; LawError else."""
    try:
        gains = law.frozen_time_gains(measured, pilot)
    except KeyboardInterrupt:
        raise
    except Exception as exc:
        raise LawError(f"law {name}: frozen_time_gains raised at t={measured.t_s:.2f} s: {type(exc).__name__}: "
                       f"{_one_line(exc)}") from exc
    if gains is None or isinstance(gains, FrozenTimeGains):
        return gains
    try:
        f, fz = gains
        return FrozenTimeGains(f, fz)
    except (TypeError, ValueError) as exc:
        raise LawError(f"law {name}: frozen_time_gains returned {type(gains).__name__} at t={measured.t_s:.2f} s, "
                       f"not FrozenTimeGains(F (3, 8), F_z (3, 3)): {_one_line(exc)}") from None


def law_name(choice) -> str:
    """The law as labels and messages name it: "rh-lq" (+ its linearization when not pointwise)."""
    return choice.law if choice.linearization == "pointwise" else f"{choice.law} ({choice.linearization})"


STAGES = ("linearize", "lq", "limiter", "lp_solve", "identify", "guard")  # timing.csv's stage columns


class _NoLimiter:
    """The history's LP columns for a law without a limiter: empty."""

    eps = (math.nan, math.nan, math.nan)
    status = ""
    max_violation_rad_s = math.nan


NO_LIMITER = _NoLimiter()


def call(verb, name: str, what: str, t_s: float, *args):
    """``verb(*args)``; an exception from the law as a LawError naming the law, the verb and the time
    (interrupts, the paper's law's limiter errors and a plant's divergence pass through)."""
    try:
        return verb(*args)
    except (KeyboardInterrupt, LimiterError, PlantDivergence, LawError):
        raise
    except Exception as exc:
        raise LawError(f"crashed at t={t_s:.2f} s: {type(exc).__name__}: {_one_line(exc)} (in law {name}, "
                       f"{what}())") from exc
