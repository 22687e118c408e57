"""Reference prefilters (paper Sec. IV C), discretized exactly for a held input.

y_{k+1} = y_k + (1 - exp(-dt/tau)) (u_k - y_k).

``preview`` gives the filter's next outputs for the pilot input held where it is (the
paper's assumption over the horizon) without changing the filter's state.
"""

from __future__ import annotations

import math

import numpy as np


class FirstOrderFilter:
    """First-order lag with time constant tau_s (s); units pass through."""

    def __init__(self, tau_s: float, initial: float = 0.0):
        if tau_s <= 0:
            raise ValueError("tau_s must be > 0")
        self.tau_s = tau_s
        self.y = initial

    def reset(self, value: float) -> None:
        self.y = value

    def step(self, u: float, dt_s: float) -> float:
        self.y += (1.0 - math.exp(-dt_s / self.tau_s)) * (u - self.y)
        return self.y

    def preview(self, u: float, n: int, dt_s: float) -> np.ndarray:
        """(n,) outputs of the next n steps with u held; the state is unchanged."""
        decay = math.exp(-dt_s / self.tau_s)
        return u + (self.y - u) * decay ** np.arange(1, n + 1)


class RollFlyingQualitiesFilter:
    """Roll-rate command filter: tau_apply_s while the pilot asks for at least as much roll rate
    (same sign, larger or equal magnitude) as the filter holds, tau_arrest_s otherwise."""

    def __init__(self, tau_apply_s: float = 0.8, tau_arrest_s: float = 0.4, initial_rad_s: float = 0.0):
        self.apply = FirstOrderFilter(tau_apply_s, initial_rad_s)
        self.tau_arrest_s = tau_arrest_s

    @property
    def y(self) -> float:
        return self.apply.y

    def reset(self, value_rad_s: float) -> None:
        self.apply.reset(value_rad_s)

    def step(self, p_pilot_rad_s: float, dt_s: float) -> float:
        y = self.apply.y
        applying = p_pilot_rad_s * y >= 0.0 and abs(p_pilot_rad_s) >= abs(y)
        tau = self.apply.tau_s if applying else self.tau_arrest_s
        self.apply.y = y + (1.0 - math.exp(-dt_s / tau)) * (p_pilot_rad_s - y)
        return self.apply.y

    def preview(self, p_pilot_rad_s: float, n: int, dt_s: float) -> np.ndarray:
        """(n,) outputs of the next n steps with the pilot input held (mode switches included);
        the state is unchanged."""
        y0 = self.apply.y
        out = np.array([self.step(p_pilot_rad_s, dt_s) for _ in range(n)])
        self.apply.y = y0
        return out
