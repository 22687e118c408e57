"""Benchmark: fly the paper's roll on the truth model and time each controller stage.

Prints, per controller step, median / p95 / p99 / max of linearize (incl. prefilters and
discretization), LQ, limiter and total wall time in ms (then the same roll flown with
failure_knowledge = "identified": the on-line estimator's and its guard's time; and with
terminal_cost = "dare": the LQ stage with its per-step DARE), the step's CPU time on this thread
(user + system; wall time above it is time the thread spent off the CPU: another process
or thread had the core), how many steps needed the LP and the LP solve time when active.
Speed is measured here, never asserted in tests.

``concurrent = N`` first measures alone, then again with N - 1 other bench processes
computing beside it (as validate or campaign workers run), and prints both. Before BLAS
was pinned to one thread per process (harness.threads), two benches at once made the
median step 18.8x slower: the processes' OpenBLAS threads competed for the cores.
"""

from __future__ import annotations

import contextlib
import dataclasses
import functools
import json
import os
import platform
import subprocess
import sys
import time

import numpy as np

from aircraft.damage import INTACT
from aircraft.extraction import extract
from aircraft.trim import trim_level_turn
from aircraft.truth_plant import TruthModelPlant
from controller.law import PilotCommand, RecedingHorizonController
from harness import scenario as scen
from harness.run import DT_S, controller_settings
from harness.threads import frozen_heap

STAGES = ("linearize", "lq", "limiter", "total")


def blas_description() -> str:
    """The BLAS/OpenMP pools loaded in this process and their thread counts (threadpoolctl)."""
    from threadpoolctl import threadpool_info
    pools = threadpool_info()
    return ", ".join(f"{p['internal_api']} {p['num_threads']} thread(s)" for p in pools) or "none loaded"


def _setup():
    s = scen.resolve("vv-roll-rudder-failure")
    trim = trim_level_turn(s.condition)
    src = functools.lru_cache(maxsize=None)(lambda state: extract(trim, state))
    return s, trim, src


def measure(repeats: int = 3, ready=None, failure_knowledge: str | None = None,
            terminal_cost: str | None = None, estimator: str | None = None) -> dict:
    """Fly the roll ``repeats`` times; raw per-step samples (ms) by stage, CPU, LP-active solves.
    ``ready`` is called once the set-up (trim, derivatives, CVXPY compilation) is done.
    ``failure_knowledge``: override the scenario's (e.g. "identified"; the estimator's stages are
    then sampled too: "identify" every step, "guard" on the steps it runs). ``terminal_cost``:
    override the scenario's ("dare": the per-step DARE terminal weight, beyond the paper). ``estimator``: the
    identified mode's on-line estimator ("filter_error" | "least_squares")."""
    s, trim, src = _setup()
    samples = {k: [] for k in STAGES}
    samples.update(cpu=[], lp_solve=[], lp_stage=[], identify=[], guard=[], ident_guard=[], ident_guard_cpu=[])
    settings = controller_settings(s)
    if failure_knowledge:
        settings = dataclasses.replace(settings, failure_knowledge=failure_knowledge)
    if terminal_cost:
        settings = dataclasses.replace(settings, terminal_cost=terminal_cost)
    if estimator:
        settings = dataclasses.replace(settings, estimator=estimator)
    controllers = [RecedingHorizonController(settings, src) for _ in range(repeats)]
    if ready:
        ready()
    with frozen_heap():  # as harness.run flies: no full garbage collection over the set-up inside a step
        _fly_all(controllers, s, trim, src, samples, failure_knowledge)
    return samples


def _fly_all(controllers, s, trim, src, samples: dict, failure_knowledge: str | None) -> None:
    """The timed loops of :func:`measure`: every controller flies the roll once; samples appended."""
    for ctl in controllers:
        plant = TruthModelPlant(src)
        state = plant.reset(trim)
        beta0 = state.beta_rad
        ctl.reset(state, PilotCommand(state.p_stab_rad_s, state.alpha_stab_rad, beta0))
        failure = s.failures[0]
        for k in range(int(round(s.duration_s / DT_S))):
            t = k * DT_S
            if abs(t - failure.t_s) < 1e-9:
                plant.apply_failure(failure.surface, failure.fraction)
                ctl.notify_failure(t, INTACT.with_surface(failure.surface, failure.fraction))
            cpu0 = time.thread_time()
            step = ctl.step(state, PilotCommand(*s.pilot(t, beta0)))
            samples["cpu"].append(1e3 * (time.thread_time() - cpu0))
            for key in STAGES:
                samples[key].append(step.timings_ms[key])
            if failure_knowledge == "identified":
                tm = step.timings_ms
                samples["identify"].append(tm["identify"])
                samples["ident_guard"].append(tm["identify"] + tm["guard"])
                samples["ident_guard_cpu"].append(tm["identify_cpu"] + tm["guard_cpu"])
                if step.identification.decision is not None:
                    samples["guard"].append(tm["guard"])
            if step.limiter.status not in ("inactive", "disabled"):
                samples["lp_solve"].append(step.timings_ms["lp_solve"])
                samples["lp_stage"].append(step.timings_ms["limiter"])
            state = plant.step(step.command, DT_S)


def _stats(v) -> tuple[float, float, float, float]:
    v = np.asarray(v, dtype=float)
    if v.size == 0:
        return (float("nan"),) * 4
    return (float(np.median(v)), float(np.percentile(v, 95)), float(np.percentile(v, 99)), float(v.max()))


def summarize(samples: dict) -> dict:
    """{stage: (median, p95, p99, max) ms} plus step counts."""
    out = {k: _stats(samples.get(k, [])) for k in (*STAGES, "cpu", "lp_solve", "lp_stage", "identify", "guard",
                                                   "ident_guard", "ident_guard_cpu")}
    out["steps"] = len(samples["total"])
    out["lp_active"] = len(samples["lp_solve"])
    out["over_5ms"] = int(np.sum(np.asarray(samples["total"]) > 5.0))
    out["guard_steps"] = len(samples.get("guard", []))
    return out


def print_summary(stats: dict, title: str) -> None:
    n = stats["steps"]
    print(title)
    print(f"{'stage':12s} {'median ms':>10s} {'p95 ms':>10s} {'p99 ms':>10s} {'max ms':>10s}")
    for key in STAGES:
        print(f"{key:12s} " + " ".join(f"{x:10.3f}" for x in stats[key]))
    print(f"{'total (CPU)':12s} " + " ".join(f"{x:10.3f}" for x in stats["cpu"])
          + "   <- this thread's CPU time (user + system); wall above it = time off the CPU")
    print(f"LP needed on {stats['lp_active']} of {n} steps ({100.0 * stats['lp_active'] / max(n, 1):.1f} %)")
    if stats["lp_active"]:
        m, p95, _, mx = stats["lp_solve"]
        ms, p95s, _, mxs = stats["lp_stage"]
        print(f"LP when active: solve median {m:.3f} ms, p95 {p95:.3f}, max {mx:.3f}; "
              f"limiter stage median {ms:.3f} ms, p95 {p95s:.3f}, max {mxs:.3f}")
    print(f"frame budget 10 ms: worst total uses {100.0 * stats['total'][3] / 10.0:.0f} %; "
          f"steps over 5 ms: {stats['over_5ms']} of {n}")


def run_bench(repeats: int = 3) -> dict:
    """Measure alone in this process and print the table."""
    stats = summarize(measure(repeats))
    print_summary(stats, f"vvroll bench: vv-roll-rudder-failure on the truth model, {repeats} x "
                         f"{stats['steps'] // repeats} controller steps ({platform.processor() or platform.machine()}, "
                         f"python {platform.python_version()}; BLAS: {blas_description()})")
    print_identification(repeats)
    print_terminal_cost(repeats)
    return stats


def print_identification(repeats: int) -> dict:
    """The same roll with failure_knowledge = "identified", once per on-line estimator: the estimator (every
    step), the guard (every 0.1 s, on the steps a channel is offered), estimator + guard per step (wall and
    this thread's CPU; issue 24's budget: p99 <= 0.5 ms), and the whole step with them."""
    out = {}
    for estimator in ("filter_error", "least_squares"):
        stats = summarize(measure(repeats, failure_knowledge="identified", estimator=estimator))
        print(f"with failure_knowledge = identified, estimator = {estimator} ({stats['steps'] // repeats} steps x "
              f"{repeats}):")
        for key, what in (("identify", "estimator, every step"),
                          ("guard", f"guard, on the {stats['guard_steps']} steps it ran"),
                          ("ident_guard", "estimator + guard, every step (budget p99 <= 0.5 ms)"),
                          ("ident_guard_cpu", "the same, this thread's CPU time"), ("total", "whole step")):
            print(f"{key:15s} " + " ".join(f"{x:10.3f}" for x in stats[key]) + f"   <- {what}")
        out[estimator] = stats
    return out


def print_terminal_cost(repeats: int) -> dict:
    """The same roll with terminal_cost = "dare": the LQ stage then solves the design model's DARE
    (controller.terminal) every step, then the horizon; and the whole step."""
    stats = summarize(measure(repeats, terminal_cost="dare"))
    print(f"with terminal_cost = dare ({stats['steps'] // repeats} steps x {repeats}):")
    for key, what in (("lq", "DARE terminal weight + horizon"), ("total", "whole step")):
        print(f"{key:12s} " + " ".join(f"{x:10.3f}" for x in stats[key]) + f"   <- {what}")
    return stats


def _load() -> str:
    return " ".join(f"{x:.2f}" for x in os.getloadavg())


@contextlib.contextmanager
def busy_cores(n: int):
    """``n`` other processes each spinning a pure-Python busy loop for the duration of the block (the
    real-time condition of issue 24's budget: the other core busy), stopped by their own pids after; a loop
    whose parent is gone (the bench killed) stops by itself within a fraction of a second."""
    loop = ("import os\nparent = os.getppid()\nwhile os.getppid() == parent:\n"
            "    for _ in range(200_000):\n        pass\n")
    procs = [subprocess.Popen([sys.executable, "-c", loop], stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL)
             for _ in range(n)]
    try:
        time.sleep(0.2)  # every loop is spinning
        print(f"busy loops beside the measurement: pids {', '.join(str(p.pid) for p in procs)}; load average {_load()}")
        yield procs
    finally:
        for p in procs:
            p.kill()
            p.wait()


def run_identification(repeats: int, busy: int = 0) -> dict:
    """Only the identified block (``vvroll bench --identification``), with ``busy`` busy loops beside it."""
    cpu = platform.processor() or platform.machine()
    print(f"vvroll bench --identification: vv-roll-rudder-failure on the truth model ({cpu}, {os.cpu_count()} CPUs, "
          f"python {platform.python_version()}; BLAS: {blas_description()}); load average {_load()}")
    measure(1, failure_knowledge="identified")  # set-up and compiled kernels warm, as in a campaign worker
    with busy_cores(busy) if busy else contextlib.nullcontext():
        out = print_identification(repeats)
    print(f"load average at the end {_load()}")
    return out


def run_companion(repeats: int) -> None:
    """A bench started by ``run_concurrent``: 'ready' on stdout after set-up, JSON stats at the end."""
    def ready():
        print("ready", flush=True)
    print(json.dumps(summarize(measure(repeats, ready))), flush=True)


def run_concurrent(repeats: int, n_processes: int) -> tuple[dict, dict, list[dict]]:
    """Alone, then with n_processes - 1 companion benches computing beside this one."""
    alone = run_bench(repeats)
    others = n_processes - 1
    cmd = [sys.executable, "-m", "harness.cli", "bench", "--steps-repeat", str(repeats + 1), "--companion"]
    procs = [subprocess.Popen(cmd, stdout=subprocess.PIPE, text=True, env=dict(os.environ)) for _ in range(others)]
    try:
        for p in procs:  # every companion has finished its set-up and is computing
            line = p.stdout.readline().strip()
            if line != "ready":
                raise RuntimeError(f"companion bench (pid {p.pid}) did not start: {line!r}")
        print()
        together = summarize(measure(repeats))
        print_summary(together, f"the same, with {others} other bench process(es) computing beside it "
                                f"(pids {', '.join(str(p.pid) for p in procs)})")
        companions = [json.loads(p.communicate()[0].strip().splitlines()[-1]) for p in procs]
    finally:
        for p in procs:
            if p.poll() is None:
                p.kill()
                p.wait()
    for i, c in enumerate(companions):
        print(f"companion {i + 1}: total median {c['total'][0]:.3f} ms, p99 {c['total'][2]:.3f} ms, "
              f"max {c['total'][3]:.3f} ms over {c['steps']} steps")
    ratio = together["total"][0] / alone["total"][0]
    print(f"concurrent / alone: median x{ratio:.2f}, p99 x{together['total'][2] / alone['total'][2]:.2f}")
    return alone, together, companions
