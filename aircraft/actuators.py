"""First-order surface actuators with hardware rate limits, shared by both plants.

delta_dot = clip((delta_cmd - delta) / tau, -rate_limit, +rate_limit): the paper's first-order
lag (Sec. V: tau = 0.05 s) behind the F-16's hardware rate limits. Each sub-step of h_s
integrates the lag exactly for the held command, then limits the change to rate_limit * h_s
(the surface moves at its limit rate while the lag asks for more); position limits then clip
the deflection. Position clips are counted and rate-limited sub-steps flagged per surface,
never silent. The controller's design model keeps the paper's unlimited lag: the LP command
limiter is what keeps rates within 1 rad/s, the hardware limit is what happens if it does not.

Default limits: the F-16 of Stevens & Lewis, *Aircraft Control and Simulation*, 2nd ed.
(Wiley, 2003), whose actuator models carry elevator +/-25 deg, +/-60 deg/s; aileron
+/-21.5 deg, +/-80 deg/s; rudder +/-30 deg, +/-120 deg/s.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from aircraft.actuator_kernel import run_actuators

SURFACE_NAMES = ("elevator", "aileron", "rudder")
F16_POSITION_LIMITS_DEG = (25.0, 21.5, 30.0)  # Stevens & Lewis, 2nd ed., F-16 actuators
F16_RATE_LIMITS_DEG_S = (60.0, 80.0, 120.0)  # Stevens & Lewis, 2nd ed., F-16 actuators


@dataclass(frozen=True)
class ActuatorSettings:
    """tau_s: time constants (s) for elevator, aileron, rudder.
    limits_rad: position limits (+/- rad), default 25 / 21.5 / 30 deg.
    position_limits_on: clip deflections at limits_rad.
    rate_limits_rad_s: hardware rate limits (+/- rad/s) per surface, default 60 / 80 / 120 deg/s;
    None = no rate limit (the paper's idealized actuator).
    """

    tau_s: tuple[float, float, float] = (0.05, 0.05, 0.05)
    limits_rad: tuple[float, float, float] = tuple(math.radians(v) for v in F16_POSITION_LIMITS_DEG)
    position_limits_on: bool = True
    rate_limits_rad_s: tuple[float, float, float] | None = tuple(math.radians(v) for v in F16_RATE_LIMITS_DEG_S)


class Actuators:
    """Three first-order actuators. ``step`` advances them by ``h_s`` seconds.

    ``rate_limited`` holds, per surface, whether any sub-step since the last ``set_command``
    moved at the hardware rate limit (what the history records per controller step).

    :meth:`run` is what the plants call: all the sub-steps of a held command in one compiled call
    (:mod:`aircraft.actuator_kernel`). :meth:`step` and :meth:`position_after` are its Python
    reference, tested equal to it.
    """

    def __init__(self, settings: ActuatorSettings, initial_rad=(0.0, 0.0, 0.0)):
        self.settings = settings
        self.tau = np.array(settings.tau_s, dtype=float)
        self.limits = np.array(settings.limits_rad, dtype=float)
        self.rate_limits = None if settings.rate_limits_rad_s is None else np.array(settings.rate_limits_rad_s,
                                                                                   dtype=float)
        self.position = np.array(initial_rad, dtype=float)
        self.command = self.position.copy()
        self.saturation_events = 0
        self.rate_limited = np.zeros(3, dtype=bool)
        self._params: dict[float, np.ndarray] = {}
        self._rates = None  # rate_rad_s() as the last run() computed it; None once the state moved otherwise

    def reset(self, position_rad) -> None:
        self._rates = None
        self.position = np.array(position_rad, dtype=float)
        self.command = self.position.copy()
        self.saturation_events = 0
        self.rate_limited = np.zeros(3, dtype=bool)

    def set_command(self, command_rad) -> None:
        self._rates = None
        self.command = np.array(command_rad, dtype=float)
        self.rate_limited = np.zeros(3, dtype=bool)

    def rate_rad_s(self) -> np.ndarray:
        """Instantaneous deflection rate (rad/s) for the held command: (cmd - pos)/tau, rate-limited
        (after :meth:`run`, what the kernel computed the same way)."""
        if self._rates is not None:
            return self._rates
        rate = (self.command - self.position) / self.tau
        if self.rate_limits is not None:
            rate = np.clip(rate, -self.rate_limits, self.rate_limits)
        return rate

    def _advance(self, h_s: float) -> tuple[np.ndarray, np.ndarray]:
        """(deflection after h_s before position clipping, rate-limited flags), without moving."""
        decay = np.exp(-h_s / self.tau)
        new = self.command + (self.position - self.command) * decay
        limited = np.zeros(3, dtype=bool)
        if self.rate_limits is not None:
            max_step = self.rate_limits * h_s
            change = new - self.position
            limited = np.abs(change) > max_step
            new = self.position + np.clip(change, -max_step, max_step)
        return new, limited

    def _clip(self, new: np.ndarray) -> np.ndarray:
        return np.clip(new, -self.limits, self.limits) if self.settings.position_limits_on else new

    def position_after(self, h_s: float) -> np.ndarray:
        """Deflections (rad) h_s seconds ahead for the held command, state unchanged (RK4 midpoints)."""
        return self._clip(self._advance(h_s)[0])

    def step(self, h_s: float) -> np.ndarray:
        """Advance h_s seconds; return the new deflections (rad)."""
        self._rates = None
        new, limited = self._advance(h_s)
        self.rate_limited |= limited
        clipped = self._clip(new)
        if np.any(clipped != new):
            self.saturation_events += 1
        self.position = clipped
        return clipped

    def _params_for(self, h_s: float) -> np.ndarray:
        """The kernel's parameter block (aircraft.actuator_kernel: exp(-h/tau), exp(-(h/2)/tau),
        rate_limit h, rate_limit (h/2), limits, tau, rate limits) as the reference computes them."""
        p = self._params.get(h_s)
        if p is None:
            half = 0.5 * h_s
            rates = self.rate_limits if self.rate_limits is not None else np.zeros(3)
            p = np.array([np.exp(-h_s / self.tau), np.exp(-half / self.tau), rates * h_s, rates * half,
                          self.limits, self.tau, rates])
            self._params[h_s] = p
        return p

    def run(self, h_s: float, n: int) -> tuple[np.ndarray, np.ndarray]:
        """Advance ``n`` sub-steps of ``h_s`` seconds for the held command in one compiled call.

        Returns (mids, ends), both (n, 3) rad: ``ends[i]`` the deflections after sub-step i (what
        ``step(h_s)`` returns), ``mids[i]`` the midpoint of sub-step i (``position_after(h_s / 2)``
        before it). The state (position, rate_limited, saturation_events) ends as after n ``step``s.
        """
        ends, mids, rates = np.empty((n, 3)), np.empty((n, 3)), np.empty(3)
        self.saturation_events += run_actuators(self.position, self.command, self._params_for(h_s),
                                                self.rate_limits is not None, self.settings.position_limits_on,
                                                n, ends, mids, self.rate_limited, rates)
        self.position = ends[n - 1].copy()
        self._rates = rates
        return mids, ends
