"""Reference prefilters (paper Sec. IV C), discretized exactly for a held input.

y_{k+1} = y_k + (1 - exp(-dt/tau)) (u_k - y_k).

``preview`` gives the filter's next outputs for the pilot input held where it is (the
paper's assumption over the horizon) without changing the filter's state.
"""

from __future__ import annotations

import functools
import math

import numpy as np


@functools.lru_cache(maxsize=64)
def decay_powers(tau_s: float, n: int, dt_s: float) -> np.ndarray:
    """(n,) exp(-dt/tau)^k, k = 1..n (read-only, cached: the previews' closed form)."""
    powers = math.exp(-dt_s / tau_s) ** np.arange(1, n + 1)
    powers.flags.writeable = False
    return powers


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
        return u + (self.y - u) * decay_powers(self.tau_s, n, dt_s)


class RollFlyingQualitiesFilter:
    """Roll-rate command filter: tau_apply_s while the pilot asks for at least as much roll rate
    (same sign, larger or equal magnitude) as the filter holds, tau_arrest_s otherwise.

    Discretized exactly for a held input, including the switch: when the pilot reverses the
    output's sign, the output arrests (tau_arrest_s) until it crosses zero and applies
    (tau_apply_s) for the rest of the step. Without the split, a filter started at the trim
    roll rate (+4.2e-5 rad/s in the loaded turn) spent the whole first step of a -2.1 rad/s
    command on the arrest branch: -0.0518 instead of -0.0261 rad/s, +1.09 deg of reference.
    """

    def __init__(self, tau_apply_s: float = 0.8, tau_arrest_s: float = 0.4, initial_rad_s: float = 0.0):
        self.apply = FirstOrderFilter(tau_apply_s, initial_rad_s)
        self.tau_arrest_s = tau_arrest_s

    @property
    def y(self) -> float:
        return self.apply.y

    def reset(self, value_rad_s: float) -> None:
        self.apply.reset(value_rad_s)

    def step(self, p_pilot_rad_s: float, dt_s: float) -> float:
        p, y = p_pilot_rad_s, self.apply.y
        if p * y >= 0.0:
            tau = self.apply.tau_s if abs(p) >= abs(y) else self.tau_arrest_s
            self.apply.y = y + (1.0 - math.exp(-dt_s / tau)) * (p - y)
            return self.apply.y
        # reversal: arrest to zero, y(t) = p + (y - p) exp(-t / tau_arrest), zero at t0
        t0_s = self.tau_arrest_s * math.log((y - p) / -p)
        if t0_s >= dt_s:
            self.apply.y = y + (1.0 - math.exp(-dt_s / self.tau_arrest_s)) * (p - y)
        else:
            self.apply.y = p * (1.0 - math.exp(-(dt_s - t0_s) / self.apply.tau_s))
        return self.apply.y

    def preview(self, p_pilot_rad_s: float, n: int, dt_s: float) -> np.ndarray:
        """(n,) outputs of the next n steps with the pilot input held (mode switches included);
        the state is unchanged. Stepped while the output's sign is opposite the pilot's (a
        reversal); after that the branch cannot change (the output approaches the held input
        monotonically), so the rest is the closed form of that branch."""
        p, y0 = p_pilot_rad_s, self.apply.y
        out = np.empty(n)
        k = 0
        while k < n and p * self.apply.y < 0.0:
            out[k] = self.step(p, dt_s)
            k += 1
        if k < n:
            y = self.apply.y
            tau = self.apply.tau_s if abs(p) >= abs(y) else self.tau_arrest_s
            out[k:] = p + (y - p) * decay_powers(tau, n - k, dt_s)
        self.apply.y = y0
        return out


class HandlingQualitiesModels:
    """The paper's three command models together (Sec. IV C): the roll flying-qualities filter on the
    pilot's roll rate and the first-order alpha and beta handling-qualities models, as the paper's
    law prefilters its commands (controller.law). ``prefilters``: controller.settings.PrefilterSettings.
    The harness runs them on the pilot command for a law that gives no reference of its own, so every
    law is judged on the same targets (harness.run; docs/laws.md)."""

    def __init__(self, prefilters):
        self.roll = RollFlyingQualitiesFilter(prefilters.roll_tau_apply_s, prefilters.roll_tau_arrest_s)
        self.alpha = FirstOrderFilter(prefilters.alpha_tau_s)
        self.beta = FirstOrderFilter(prefilters.beta_tau_s)

    def reset(self, p_rad_s: float, alpha_stab_rad: float, beta_rad: float) -> None:
        """Start at these commands (the trim's: the paper's law starts its prefilters there)."""
        self.roll.reset(p_rad_s)
        self.alpha.reset(alpha_stab_rad)
        self.beta.reset(beta_rad)

    def step(self, p_rad_s: float, alpha_stab_rad: float, beta_rad: float, dt_s: float) -> tuple:
        """(P rad/s, alpha_stab rad, beta rad) of the models after one step of the held pilot input."""
        return (self.roll.step(p_rad_s, dt_s), self.alpha.step(alpha_stab_rad, dt_s), self.beta.step(beta_rad, dt_s))
