"""Where a campaign run's CPU goes (``vvroll campaign bench``): one warm 5-s campaign run
(harness.run.fly_record, as harness.campaign.task flies it) with each part's CPU time taken as it
runs, beside JSBSim's own stock F-16 flying the same 5 s, measured in the same process.

Parts (thread CPU time, ``time.thread_time``; the timers themselves cost ~1 us per call, a few ms
per run, inside "rest of the loop"):
  plant step          the plant's ``step`` (all of it), split for JSBSim into ``fdm.run`` itself,
                      the 400-Hz actuator model (``Actuators.run``) and the rest (surface writes,
                      state conversion, checks; the fdm is wrapped in a forwarding proxy to time
                      ``run``, which adds to "the rest"); for the truth plant into the actuator
                      model and the rest (the RK4 of Eqs. (1)-(7));
  controller step     the law's ``step`` (controller.law.RecedingHorizonController.step, 500 per run);
  controller set-up   building the law (harness.laws.build; its CVXPY limiter reused per worker: harness.reuse);
  frozen-time modes   the modes row (controller.analysis, margins; every modes_every_s);
  table writing       none in a campaign row (no CSV); the same record written as a run folder
                      (CSV + JSON, fsynced) is timed beside it, for a folder run;
  judging             harness.judging.judge on the record;
  derivative extr.    aircraft.extraction.extract (per worker and damage once reused);
  git/JSON            versions() (git twice; once per worker in a campaign) and run.json's text;
  rest of the loop    the run's total CPU minus the parts above (row assembly, pilot command,
                      sensors, trim cache look-up...).
Each plant's figures are those of the least disturbed of 3 warm runs (least total CPU): on a shared
machine CPU time too grows with the load (caches, memory bandwidth), so compare the ratio. The timers
themselves cost: ``time.thread_time`` is a system call here (~1.2 us; ~3 us per timed call with the
wrapper), ~3,500 timed calls in a JSBSim run (2,000 of them ``fdm.run``), ~10 ms; so the run's own
CPU (the headline total, and the margins = false total) is measured on runs flown without them
(:func:`plain_cpu`, as harness.campaign.task flies a row), and the timed parts sum to the timed run.
The reference: JSBSim's stock ``f16`` (with its FCS), straight and level at 10,000 ft, Mach 0.7
(JSBSim's own trim), 2000 ``fdm.run()`` at 400 Hz; the best of 3 (CPU).
"""

from __future__ import annotations

import contextlib
import tempfile
import time
from collections import defaultdict
from pathlib import Path

from harness.plant_bench import REFERENCE_STEPS  # 2000: 5 s at 400 Hz


class _Timed:
    """Accumulates thread CPU time per part."""

    def __init__(self):
        self.cpu = defaultdict(float)
        self.calls = defaultdict(int)

    def wrap(self, part: str, fn):
        cpu, calls, clock = self.cpu, self.calls, time.thread_time

        def timed(*args, **kwargs):
            t = clock()
            try:
                return fn(*args, **kwargs)
            finally:
                cpu[part] += clock() - t
                calls[part] += 1
        return timed


class _FdmProxy:
    """Forwards everything to a JSBSim FGFDMExec, timing ``run``."""

    def __init__(self, fdm, timed: _Timed):
        object.__setattr__(self, "_fdm", fdm)
        object.__setattr__(self, "run", timed.wrap("plant: JSBSim fdm.run", fdm.run))

    def __getitem__(self, key):
        return self._fdm[key]

    def __setitem__(self, key, value):
        self._fdm[key] = value

    def __getattr__(self, name):
        return getattr(self._fdm, name)


@contextlib.contextmanager
def _patched(obj, name: str, value):
    old = getattr(obj, name)
    setattr(obj, name, value)
    try:
        yield
    finally:
        setattr(obj, name, old)


def profile_run(scenario, plant: str, modes_every_steps: int = 10, margins: bool = True) -> tuple[dict, float, object]:
    """({part: CPU s}, total CPU s, the record) of one run of ``scenario`` flown as a campaign row
    (harness.run.fly_record; ``margins`` False: a campaign's margins = false), each part timed as above."""
    from aircraft import extraction
    from harness import judging, laws, reuse, run, writers
    timed = _Timed()
    real_setup = run._setup

    def setup(*args, **kwargs):
        flight = real_setup(*args, **kwargs)
        p = flight.plant
        p.actuators.run = timed.wrap("plant: actuator model", p.actuators.run)
        if hasattr(p, "fdm"):
            p.fdm = _FdmProxy(p.fdm, timed)
        p.step = timed.wrap("plant step", p.step)
        flight.ctl.step = timed.wrap("controller step", flight.ctl.step)
        return flight

    with contextlib.ExitStack() as stack:
        stack.enter_context(_patched(run, "_setup", setup))
        stack.enter_context(_patched(laws, "build", timed.wrap("controller set-up", laws.build)))
        stack.enter_context(_patched(run, "_modes_row", timed.wrap("frozen-time modes", run._modes_row)))
        stack.enter_context(_patched(judging, "judge", timed.wrap("judging", judging.judge)))
        stack.enter_context(_patched(reuse, "extract", timed.wrap("derivative extraction", extraction.extract)))
        stack.enter_context(_patched(run, "versions", timed.wrap("git/JSON", run.versions)))
        stack.enter_context(_patched(writers, "info_json", timed.wrap("git/JSON", writers.info_json)))
        stack.enter_context(_patched(writers, "as_read_back", timed.wrap("git/JSON", writers.as_read_back)))
        t0 = time.thread_time()
        record = run.fly_record(scenario, plant, modes_every_steps=modes_every_steps, versions_info=None,
                                margins=margins)
        total = time.thread_time() - t0
    return dict(timed.cpu), total, record


def plain_cpu(scenario, plant: str, modes_every_steps: int = 10, margins: bool = True, repeats: int = 3) -> float:
    """CPU s of the least disturbed of ``repeats`` warm runs of ``scenario`` flown as a campaign row
    (harness.run.fly_record), with no timer inside."""
    from harness import run
    run.fly_record(scenario, plant, modes_every_steps=modes_every_steps, versions_info={}, margins=margins)  # warm
    best = float("inf")
    for _ in range(repeats):
        t = time.thread_time()
        run.fly_record(scenario, plant, modes_every_steps=modes_every_steps, versions_info={}, margins=margins)
        best = min(best, time.thread_time() - t)
    return best


def folder_write_cpu(record) -> float:
    """CPU s to write ``record`` as a run folder (the CSV tables, metrics/timing/run JSON, fsynced)."""
    from harness import rundir, writers
    with tempfile.TemporaryDirectory(prefix="vvroll-bench-") as tmp:
        out = Path(tmp)
        t = time.thread_time()
        rundir.write_atomic(out / "run.json", writers.info_json(record.info))
        w = writers.FolderWriter(out, record)
        w.write()
        w.close()
        rundir.write_atomic(out / "metrics.json", writers.metrics_json(record))
        rundir.write_atomic(out / "timing.json", writers.timing_json(record.controller_ms, 0.0))
        writers.write_status(out, record.info)
        return time.thread_time() - t


def jsbsim_reference_cpu(repeats: int = 3) -> float:
    """CPU s of JSBSim's stock f16 (its FCS included) flying REFERENCE_STEPS steps at 400 Hz, straight
    and level at 10,000 ft / Mach 0.7 after JSBSim's own trim (harness.plant_bench.stock_f16_trimmed,
    the reference `vvroll bench --plants` uses too); the best of ``repeats``."""
    from harness.plant_bench import stock_f16_trimmed
    best = float("inf")
    for _ in range(repeats):
        fdm, _notes = stock_f16_trimmed()
        t = time.thread_time()
        for _ in range(REFERENCE_STEPS):
            fdm.run()
        best = min(best, time.thread_time() - t)
    return best


PART_ORDER = ("plant step", "plant: JSBSim fdm.run", "plant: actuator model", "plant: rest", "controller step",
              "controller set-up", "frozen-time modes", "table writing", "judging", "derivative extraction",
              "git/JSON", "rest of the loop")


def table(plant: str, scenario=None, modes_every_steps: int = 10,
          repeats: int = 3, margins: bool = True) -> tuple[list[tuple[str, float]], float, float]:
    """([(part, CPU s)], total CPU s of the campaign run, CPU s of the same run written as a folder)
    for a warm run (one flown before, untimed, so the worker's caches and compiled kernels are in):
    the run of least total CPU of ``repeats``."""
    from harness import scenario as scen
    s = scenario or scen.resolve("vv-roll-rudder-failure")
    profile_run(s, plant, modes_every_steps, margins)  # warm: caches, kernels, the limiter
    parts, total, record = min((profile_run(s, plant, modes_every_steps, margins) for _ in range(repeats)),
                               key=lambda r: r[1])  # the least disturbed of ``repeats`` runs
    parts.setdefault("plant: JSBSim fdm.run", 0.0)
    parts["plant: rest"] = parts.get("plant step", 0.0) - parts["plant: JSBSim fdm.run"] - \
        parts.get("plant: actuator model", 0.0)
    parts["table writing"] = 0.0
    parts.setdefault("derivative extraction", 0.0)  # 0 when the worker's cache has them (harness.reuse)
    inner = {"plant: JSBSim fdm.run", "plant: actuator model", "plant: rest"}
    counted = sum(v for k, v in parts.items() if k not in inner)
    parts["rest of the loop"] = total - counted
    rows = [(k, parts[k]) for k in PART_ORDER if k in parts and not (plant == "truth" and k == "plant: JSBSim fdm.run")]
    return rows, total, folder_write_cpu(record)


def print_table(plants=("truth", "jsbsim"), scenario=None) -> dict:
    """Print the per-part table of each plant and the reference; returns {plant: total CPU s}.
    ``scenario``: the run to time (default the paper's 5-s roll with the rudder failure)."""
    from harness import scenario as scen
    s = scenario or scen.resolve("vv-roll-rudder-failure")
    totals, refs = {}, [jsbsim_reference_cpu()]
    tables = {}
    no_margins = {}
    plain = {}
    for plant in plants:  # the reference measured between the runs too: the least disturbed of all
        tables[plant] = table(plant, s)
        plain[plant] = plain_cpu(s, plant)
        no_margins[plant] = plain_cpu(s, plant, margins=False)
        refs.append(jsbsim_reference_cpu())
    ref = min(refs)
    print(f"JSBSim's stock f16 with its FCS, straight and level at 10,000 ft / M 0.7, {REFERENCE_STEPS} steps at "
          f"400 Hz: {ref:.4f} s CPU (best of {3 * len(refs)}, measured before and after each plant's runs; "
          f"worst {max(refs):.4f} s)")
    for plant in plants:
        rows, total, folder = tables[plant]
        totals[plant] = plain[plant]
        print(f"\n{s.duration_s:g}-s campaign run ({plant}, {s.name}, modes every 0.1 s), warm, CPU per part:")
        print(f"  {'part':28s} {'CPU s':>8s} {'share':>6s}")
        for name, sec in rows:
            indent = "  - " if name.startswith("plant: ") else "  "
            label = name.removeprefix("plant: ")
            print(f"{indent}{label:{28 if indent == '  ' else 26}s} {sec:8.4f} {100 * sec / total:5.1f}%")
        print(f"  {'total of the timed run':28s} {total:8.4f}   (the parts above, timers included)")
        own = plain[plant]
        print(f"  {'total':28s} {own:8.4f}   = {own / ref:.1f} x JSBSim's f16 ({ref:.4f} s) (the run without "
              "timers, as a campaign row flies)")
        modes = dict(rows).get("frozen-time modes", 0.0)
        print(f"  {'total less the modes':28s} {own - modes:8.4f}   = {(own - modes) / ref:.1f} x (what the "
              "frozen-time analysis costs on top: controller.analysis, controller.margins)")
        off = no_margins[plant]
        print(f"  {'total with margins = false':28s} {off:8.4f}   = {off / ref:.1f} x (a campaign's margins = false: the "
              "disk margins not computed, their verdicts NOT EVALUATED)")
        print(f"  (the same run written as a run folder, CSV + JSON fsynced: +{folder:.4f} s CPU)")
    return totals
