"""First-order surface actuators shared by both plants (paper Sec. V: tau = 0.05 s).

delta_dot = (delta_cmd - delta) / tau, integrated exactly over each sub-step for a
held command. Position limits clip the deflection (counted, never silent); rate
limits are available but off by default, as in the paper's simulation (the LP
limiter alone keeps rates within 1 rad/s).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

SURFACE_NAMES = ("elevator", "aileron", "rudder")


@dataclass(frozen=True)
class ActuatorSettings:
    """tau_s: time constants (s) for elevator, aileron, rudder.
    limits_rad: position limits (+/- rad) for elevator 25 deg, aileron 21.5 deg, rudder 30 deg.
    position_limits_on: clip deflections at limits_rad.
    rate_limit_rad_s: hard rate limit (rad/s) applied if not None (off by default).
    """

    tau_s: tuple[float, float, float] = (0.05, 0.05, 0.05)
    limits_rad: tuple[float, float, float] = (math.radians(25.0), math.radians(21.5), math.radians(30.0))
    position_limits_on: bool = True
    rate_limit_rad_s: float | None = None


class Actuators:
    """Three first-order actuators. ``step`` advances them by ``h_s`` seconds."""

    def __init__(self, settings: ActuatorSettings, initial_rad=(0.0, 0.0, 0.0)):
        self.settings = settings
        self.tau = np.array(settings.tau_s, dtype=float)
        self.limits = np.array(settings.limits_rad, dtype=float)
        self.position = np.array(initial_rad, dtype=float)
        self.command = self.position.copy()
        self.saturation_events = 0

    def reset(self, position_rad) -> None:
        self.position = np.array(position_rad, dtype=float)
        self.command = self.position.copy()
        self.saturation_events = 0

    def set_command(self, command_rad) -> None:
        self.command = np.array(command_rad, dtype=float)

    def rate_rad_s(self) -> np.ndarray:
        """Instantaneous deflection rate (rad/s) for the held command: (cmd - pos)/tau."""
        rate = (self.command - self.position) / self.tau
        if self.settings.rate_limit_rad_s is not None:
            rate = np.clip(rate, -self.settings.rate_limit_rad_s, self.settings.rate_limit_rad_s)
        return rate

    def step(self, h_s: float) -> np.ndarray:
        """Advance h_s seconds; return the new deflections (rad)."""
        decay = np.exp(-h_s / self.tau)
        new = self.command + (self.position - self.command) * decay
        if self.settings.rate_limit_rad_s is not None:
            max_step = self.settings.rate_limit_rad_s * h_s
            new = self.position + np.clip(new - self.position, -max_step, max_step)
        if self.settings.position_limits_on:
            clipped = np.clip(new, -self.limits, self.limits)
            if np.any(clipped != new):
                self.saturation_events += 1
            new = clipped
        self.position = new
        return new
