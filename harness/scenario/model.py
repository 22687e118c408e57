"""The Scenario dataclass and its parts (failures, the controller's choices)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from aircraft.atmosphere import AtmosphereSettings
from aircraft.condition import FlightCondition
from aircraft.config import DEFAULT as DEFAULT_PLANT
from aircraft.config import AircraftConfig
from aircraft.sensors import SensorSettings
from controller.ident_settings import DEFAULT_ESTIMATOR
from controller.settings import Weights
from harness.criteria import CriteriaChoice
from harness.scenario.elements import Element
from harness.scenario.limits import PLANTS


@dataclass(frozen=True)
class Failure:
    """surface: "rudder" (remaining area), "aileron" or "elevator" (remaining effectiveness; see
    aircraft.damage); fraction in [0, 1];
    t_s: onset time (s)."""

    surface: str
    fraction: float
    t_s: float


@dataclass(frozen=True)
class ControllerChoice:
    """limiter on/off, failure_knowledge mode and delay (s), weight overrides (Weights fields),
    terminal_cost ("none" | "dare", controller.settings.ControllerSettings), estimator (the on-line
    estimator of failure_knowledge = "identified": "filter_error" | "least_squares").
    law: which law flies (harness.laws): "rh-lq" (the paper's), "lqr" (the fixed-gain baseline,
    controller.lqr_servo) or "python:package.module:Class" (a user's law, controller.protocol);
    linearization: the paper's law's design model ("pointwise" | "frozen-jacobian" | "frozen",
    controller.law); params: the [controller.params] table given to a user's law, as (key, value)
    pairs in key order (values as TOML gives them)."""

    limiter: bool = True
    failure_knowledge: str = "switch"
    failure_delay_s: float = 0.0
    weights: tuple[tuple[str, float], ...] = ()
    terminal_cost: str = "none"
    estimator: str = DEFAULT_ESTIMATOR
    law: str = "rh-lq"
    linearization: str = "pointwise"
    params: tuple[tuple[str, object], ...] = ()


@dataclass(frozen=True)
class Scenario:
    """Everything a run needs; picklable, so runs can go to worker processes."""

    name: str
    duration_s: float
    condition: FlightCondition = field(default_factory=FlightCondition)
    roll_rate_rad_s: tuple[Element, ...] = ()
    alpha_deg: tuple[Element, ...] = ()
    beta_deg: tuple[Element, ...] = ()
    failures: tuple[Failure, ...] = ()
    controller: ControllerChoice = field(default_factory=ControllerChoice)
    plants: tuple[str, ...] = PLANTS
    claims: str | None = None
    description: str = ""
    group: str = "custom"
    seed: int = 0
    plant: AircraftConfig = DEFAULT_PLANT  # the aircraft both plants fly ([plant] table)
    source: str = "built-in"
    sensors: SensorSettings = field(default_factory=SensorSettings)
    atmosphere: AtmosphereSettings = field(default_factory=AtmosphereSettings)
    criteria: CriteriaChoice = field(default_factory=CriteriaChoice)
    label: str = ""  # display label of the runs; "" = the name (harness.labels)

    def pilot(self, t_s: float, beta_trim_rad: float, alpha_body_trim_rad: float = 0.0) -> tuple[float, float, float]:
        """(P rad/s, alpha_stab rad, beta rad) the pilot commands at t_s (before prefilters).
        beta_trim_rad: the trim's sideslip (reverse_trim, and beta is commanded about it);
        alpha_body_trim_rad: the trim's body-axis alpha (an alpha_target in body axes)."""
        p = sum(e.value(t_s, 0.0) for e in self.roll_rate_rad_s)
        a0 = math.degrees(alpha_body_trim_rad)
        a = math.radians(sum(e.value(t_s, a0 if e.kind == "alpha_target" else 0.0) for e in self.alpha_deg))
        b_deg0 = math.degrees(beta_trim_rad)
        b = math.radians(b_deg0 + sum(e.value(t_s, b_deg0) for e in self.beta_deg))
        return p, a, b

    def weights(self) -> Weights:
        return Weights(**dict(self.controller.weights))
