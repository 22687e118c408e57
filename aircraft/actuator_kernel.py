"""The 400-Hz actuator model of :mod:`aircraft.actuators` over a whole held command, compiled.

One call advances the three first-order actuators (hardware rate limits, position limits)
through ``n`` sub-steps of ``h_s`` for the command held over a control step. The actuators do
not depend on the aircraft state, so a plant gets every sub-step's deflections at once and
then integrates its own dynamics: JSBSim writes ``ends[i]`` before its i-th ``run()``; the truth
plant's RK4 uses ``starts[i]``, ``mids[i]`` and ``ends[i]``.

The same arithmetic, in the same order, as the Python reference it is tested equal to
(tests/test_plant_kernels.py): :meth:`aircraft.actuators.Actuators.step` for the ends and
:meth:`~aircraft.actuators.Actuators.position_after` (``h_s / 2``) for the midpoints. The
decay factors ``exp(-h/tau)`` come in from numpy (as the reference computes them), so that no
exponential is evaluated twice in two libraries.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from aircraft.compiled import interruptible


@njit(cache=True)
def _limited(value, limit):
    """np.clip(value, -limit, limit) for one float (NaN stays NaN)."""
    if value < -limit:
        value = -limit
    if value > limit:
        value = limit
    return value


@njit(cache=True)
def _run(position, command, decay, decay_mid, max_step, max_step_mid, limits, rate_on, clip_on, n, tau,
         rate_limits):
    """(ends (n, 3), mids (n, 3), rate-limited flags (3,), sub-steps with a position clip, the rates
    (3,) rad/s at the end for the held command, as Actuators.rate_rad_s computes them).

    position, command (3,) rad; decay = exp(-h/tau), decay_mid = exp(-(h/2)/tau) (3,);
    max_step = rate_limit h, max_step_mid = rate_limit (h/2) (3,) rad; limits (3,) rad;
    tau (3,) s; rate_limits (3,) rad/s (read only when rate_on)."""
    ends = np.empty((n, 3))
    mids = np.empty((n, 3))
    limited = np.zeros(3, dtype=np.bool_)
    clipped_steps = 0
    pos = position.copy()
    for i in range(n):
        clipped = False
        for j in range(3):
            mid = command[j] + (pos[j] - command[j]) * decay_mid[j]
            new = command[j] + (pos[j] - command[j]) * decay[j]
            if rate_on:
                mid = pos[j] + _limited(mid - pos[j], max_step_mid[j])
                change = new - pos[j]
                if abs(change) > max_step[j]:
                    limited[j] = True
                new = pos[j] + _limited(change, max_step[j])
            if clip_on:
                mids[i, j] = _limited(mid, limits[j])
                ends[i, j] = _limited(new, limits[j])
                if ends[i, j] != new:  # NaN counts, as np.any(clipped != new) does
                    clipped = True
            else:
                mids[i, j] = mid
                ends[i, j] = new
        for j in range(3):
            pos[j] = ends[i, j]
        if clipped:
            clipped_steps += 1
    rates = np.empty(3)
    for j in range(3):
        rates[j] = (command[j] - pos[j]) / tau[j]
        if rate_on:
            rates[j] = _limited(rates[j], rate_limits[j])
    return ends, mids, limited, clipped_steps, rates


run_actuators = interruptible(_run)


def warm_up() -> None:
    """Compile (or load from numba's cache) the kernel now, not in the first control step."""
    ones = np.ones(3)
    _run(np.zeros(3), np.zeros(3), ones, ones, ones, ones, ones, True, True, 1, ones, ones)
