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


# rows of the parameter block (7, 3) a kernel call reads (Actuators builds it once per sub-step length)
DECAY, DECAY_MID, MAX_STEP, MAX_STEP_MID, LIMITS, TAU, RATE_LIMITS = range(7)


@njit(cache=True)
def _run(position, command, params, rate_on, clip_on, n, ends, mids, limited, rates):
    """Advance ``n`` sub-steps: writes ends (n, 3) and mids (n, 3) (rad), ORs the rate-limited flags into
    ``limited`` (3,) and writes the rates (3,) rad/s at the end for the held command (as
    Actuators.rate_rad_s computes them); returns the number of sub-steps with a position clip.
    The outputs are the caller's arrays (no array is built or returned here: a numba call that returns
    arrays costs ~10x one that fills them, measured).

    position, command (3,) rad (read only); params (7, 3): decay = exp(-h/tau), decay_mid =
    exp(-(h/2)/tau), max_step = rate_limit h, max_step_mid = rate_limit (h/2) (rad), limits (rad),
    tau (s), rate_limits (rad/s; read only when rate_on)."""
    clipped_steps = 0
    pos = position.copy()
    for i in range(n):
        clipped = False
        for j in range(3):
            mid = command[j] + (pos[j] - command[j]) * params[DECAY_MID, j]
            new = command[j] + (pos[j] - command[j]) * params[DECAY, j]
            if rate_on:
                mid = pos[j] + _limited(mid - pos[j], params[MAX_STEP_MID, j])
                change = new - pos[j]
                if abs(change) > params[MAX_STEP, j]:
                    limited[j] = True
                new = pos[j] + _limited(change, params[MAX_STEP, j])
            if clip_on:
                mids[i, j] = _limited(mid, params[LIMITS, j])
                ends[i, j] = _limited(new, params[LIMITS, j])
                if ends[i, j] != new:  # NaN counts, as np.any(clipped != new) does
                    clipped = True
            else:
                mids[i, j] = mid
                ends[i, j] = new
        for j in range(3):
            pos[j] = ends[i, j]
        if clipped:
            clipped_steps += 1
    for j in range(3):
        rates[j] = (command[j] - pos[j]) / params[TAU, j]
        if rate_on:
            rates[j] = _limited(rates[j], params[RATE_LIMITS, j])
    return clipped_steps


run_actuators = interruptible(_run)


def warm_up() -> None:
    """Compile (or load from numba's cache) the kernel now, not in the first control step."""
    out = np.zeros((1, 3))
    _run(np.zeros(3), np.zeros(3), np.ones((7, 3)), True, True, 1, out, out.copy(), np.zeros(3, dtype=np.bool_),
         np.zeros(3))
