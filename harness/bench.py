"""Benchmark: fly the paper's roll on the truth model and time each controller stage.

Prints, per controller step, median / p95 / p99 / max of linearize (incl. prefilters and
discretization), LQ, limiter and total wall time in ms, the step's CPU time on this thread
(user + system; wall time above it is time the thread spent off the CPU, i.e. the OS or
hypervisor, not the control law), how many steps needed the LP and the LP solve time when
active. Speed is measured here, never asserted in tests.
"""

from __future__ import annotations

import functools
import platform
import time

import numpy as np

from aircraft.damage import INTACT
from aircraft.extraction import extract
from aircraft.trim import trim_level_turn
from aircraft.truth_plant import TruthModelPlant
from controller.law import PilotCommand, RecedingHorizonController
from harness import scenario as scen
from harness.run import DT_S, controller_settings


def run_bench(repeats: int = 3) -> dict:
    s = scen.resolve("vv-roll-rudder-failure")
    trim = trim_level_turn(s.condition)
    src = functools.lru_cache(maxsize=None)(lambda state: extract(trim, state))
    stages = {"linearize": [], "lq": [], "limiter": [], "total": []}
    lp_active, lp_ms, cpu_ms = 0, [], []
    for _ in range(repeats):
        plant = TruthModelPlant(src)
        state = plant.reset(trim)
        ctl = RecedingHorizonController(controller_settings(s), src)
        beta0 = state.beta_rad
        ctl.reset(PilotCommand(state.p_stab_rad_s, state.alpha_stab_rad, beta0))
        for k in range(int(round(s.duration_s / DT_S))):
            t = k * DT_S
            failure = s.failures[0]
            if abs(t - failure.t_s) < 1e-9:
                plant.apply_failure(failure.surface, failure.fraction)
                ctl.notify_failure(t, INTACT.with_surface(failure.surface, failure.fraction))
            cpu0 = time.thread_time()
            step = ctl.step(state, PilotCommand(*s.pilot(t, beta0)))
            cpu_ms.append(1e3 * (time.thread_time() - cpu0))
            for key in stages:
                stages[key].append(step.timings_ms[key])
            if step.limiter.status not in ("inactive", "disabled"):
                lp_active += 1
                lp_ms.append(step.timings_ms["lp_solve"])
            state = plant.step(step.command, DT_S)
    n = len(stages["total"])
    print(f"vvroll bench: {s.name} on the truth model, {repeats} x {n // repeats} controller steps "
          f"({platform.processor() or platform.machine()}, python {platform.python_version()})")
    print(f"{'stage':12s} {'median ms':>10s} {'p95 ms':>10s} {'p99 ms':>10s} {'max ms':>10s}")
    out = {}
    for key, vals in stages.items():
        v = np.array(vals)
        out[key] = (float(np.median(v)), float(np.percentile(v, 95)), float(v.max()))
        print(f"{key:12s} {out[key][0]:10.3f} {out[key][1]:10.3f} {np.percentile(v, 99):10.3f} {out[key][2]:10.3f}")
    v = np.array(cpu_ms)
    print(f"{'total (CPU)':12s} {np.median(v):10.3f} {np.percentile(v, 95):10.3f} {np.percentile(v, 99):10.3f} "
          f"{v.max():10.3f}   <- this thread's CPU time (user + system); wall above it = time off the CPU")
    print(f"LP needed on {lp_active} of {n} steps ({100.0 * lp_active / n:.1f} %)")
    if lp_ms:
        v = np.array(lp_ms)
        print(f"LP solve when active: median {np.median(v):.3f} ms, p95 {np.percentile(v, 95):.3f} ms, "
              f"max {v.max():.3f} ms")
    total = np.array(stages["total"])
    print(f"frame budget 10 ms: worst total uses {100.0 * out['total'][2] / 10.0:.0f} %; "
          f"steps over 5 ms: {int(np.sum(total > 5.0))} of {n}; over 10 ms: {int(np.sum(total > 10.0))}")
    return out
