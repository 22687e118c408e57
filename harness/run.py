"""Closed-loop runs: controller at 100 Hz, plant at its own step, zero-order hold between.

A run is a plain function of a picklable :class:`harness.scenario.Scenario`. It fills one
in-memory record (harness.record: columnar tables, schema in harness.schema and
docs/data-dictionary.md), judged once (harness.judging) and written once (harness.writers; its end:
harness.run_end): ``fly_record`` keeps it in memory (campaign rows); ``run_scenario`` writes into
its output folder:
  history.csv   the time history, written as the run goes and flushed
                every simulated second, so a crash or Ctrl-C keeps what was computed;
                deterministic: same scenario, same bytes;
  timing.csv    controller wall time per step (ms); not deterministic;
  timing.json   its summary (median/p95/max per stage) and the run's wall time; not deterministic;
  modes.csv     frozen-time closed-loop poles every 0.1 s (controller.analysis): the law as
                the controller designs it, closing the loop around the reduced model of the
                aircraft as actually damaged (so a failure the controller was not told of shows);
  metrics.json  status, label, the paper's claims ("claims", harness.metrics) and the general
                criteria ("criteria", harness.criteria) evaluated on this run, with a summary;
                deterministic except the real_time_margin criterion's measured value (the timing
                summary is in timing.json);
  run.json      scenario, status, trim, derivative set, settings, versions, git commit, seed;
                not deterministic (wall time, versions, commit).
The folder is claimed and locked first, JSON files are written atomically, links are never
followed (harness.rundir); signals end a run as "interrupted" (harness.interrupt).
"""

from __future__ import annotations

import math
import time
import traceback
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from aircraft.condition import PlantDivergence
from aircraft.damage import INTACT
from aircraft.jsbsim_plant import JSBSimPlant
from aircraft.sensors import SensorModel
from aircraft.trim import cached_trim, derivative_trim
from aircraft.truth_plant import TruthModelPlant
from controller.analysis import modes_row
from controller.margins import COLUMNS as MARGIN_COLUMNS, disk_margins
from controller.law import RecedingHorizonController
from controller.limiter import LimiterError
from controller.prefilters import HandlingQualitiesModels
from controller.protocol import PilotCommand
from controller.settings import ControllerSettings
from harness import ident_log, interrupt, judging, labels, laws, reuse, run_end, rundir, schema, writers
from harness.laws import controller_settings  # noqa: F401  (harness.run.controller_settings, as before)
from harness.record import RunRecord, live_record
from harness.run_end import DT_S, RunResult  # harness.run.DT_S, harness.run.RunResult, as before
from harness.run_identity import scenario_digest, versions  # harness.run.versions, as before
from harness.scenario import Scenario
from harness.threads import frozen_heap

FLUSH_EVERY_STEPS = 100  # one simulated second

# the tables' columns (harness.schema holds their units, frames and meanings)
COLUMNS = schema.HISTORY.names
MEAS_COLUMNS = [c.name for c in schema.HISTORY_MEASURED]  # equal to the true columns when [sensors] is off
TRAJECTORY_COLUMNS = [c.name for c in schema.HISTORY_TRAJECTORY]  # aircraft.navigation
TIMING_COLUMNS = schema.TIMING.names
MODES_EVERY_STEPS = 10  # frozen-time closed-loop analysis at 10 Hz
MODES_COLUMNS = schema.MODES.names
NO_MARGINS = (math.nan,) * len(MARGIN_COLUMNS)  # a modes row's margins when not computed


def _modes_row(law, law_name: str, settings: ControllerSettings, plant_derivatives, state,
               pilot: PilotCommand, margins: bool = True) -> tuple | None:
    """One modes row (harness.schema.MODES): the law's frozen-time gains at ``state``
    (controller.protocol; None when it offers none now) around the plant's reduced model.
    ``margins`` False: the disk margins' columns NaN (not computed: a campaign's margins = false)."""
    gains = laws.checked_gains(law, law_name, state, pilot)
    if gains is None:
        return None
    values, plant_model = modes_row(gains.f, gains.f_z, plant_derivatives, state.fast_state, state.theta_stab_rad,
                                    state.phi_stab_rad, settings.actuator_tau_s, settings.dt_s)
    margin_row = disk_margins(gains.f, gains.f_z, plant_model).row() if margins else NO_MARGINS
    return (state.t_s, *values, *margin_row)


def _fmt(v) -> str:
    if isinstance(v, str):
        return v
    if isinstance(v, (bool, np.bool_)):
        return str(int(v))
    return f"{float(v):.9g}"


@dataclass
class _Flight:
    """What a run flies with, set up from its scenario (``_setup``)."""

    scenario: Scenario
    plant_name: str
    plant: object
    ctl: object  # the law (controller.protocol), built by harness.laws
    sensors: SensorModel | None
    state: object
    derivatives_for: object
    tau: np.ndarray
    beta0: float
    record: RunRecord
    modes_every_steps: int
    settings: ControllerSettings = None
    law_name: str = "rh-lq"
    frozen_time: bool = True  # the law offers frozen_time_gains
    margins: bool = True  # the modes rows' disk margins computed (a campaign's margins = false: not)


def _setup(scenario: Scenario, plant_name: str, modes_every_steps: int, versions_info: dict | None,
           margins: bool = True) -> _Flight:
    trim = cached_trim(scenario.condition, scenario.plant)
    # where the derivatives come from: the flown turn, or the paper's weighted level trim ([plant] trim)
    d_trim = derivative_trim(scenario.condition, scenario.plant)
    derivatives_for = reuse.derivatives_source(scenario.condition, scenario.plant)  # once per process and damage
    actuators = scenario.plant.actuators.settings()
    plant = TruthModelPlant(derivatives_for, actuators) if plant_name == "truth" else \
        JSBSimPlant(actuators, config=scenario.plant)
    settings = controller_settings(scenario)
    limiter = reuse.limiter(settings.limiter, settings.horizon_steps) if scenario.controller.law == "rh-lq" else None
    ctl = laws.build(scenario.controller, settings, derivatives_for, limiter=limiter,
                     scenario_source=scenario.source)
    plant.set_atmosphere(scenario.atmosphere, scenario.seed)
    state = plant.reset(trim)
    beta0 = state.beta_rad
    tau = np.asarray(plant.actuators.settings.tau_s)
    # sensors between plant and controller: the law, its integrators and the frozen-time analysis see
    # ``measured``; the history's true columns (and so the metrics) are the plant's ``state``
    sensors = SensorModel(scenario.sensors, DT_S, scenario.seed) if scenario.sensors.active else None
    if sensors:
        sensors.reset(state)
    run_info = {"scenario": (scenario_dict := asdict(scenario)), "plant": plant_name, "trim": trim.to_dict(),
                "initial_state": {k: v for k, v in asdict(state).items() if k != "extra"},
                "derivatives": derivatives_for(INTACT).to_dict(),  # read back as JSON below
                "controller_settings": settings.to_dict(),
                "versions": versions_info if versions_info is not None else versions(), "seed": scenario.seed,
                "plant_config": scenario.plant.to_dict(), "derivative_trim": d_trim.to_dict(),
                "scenario_sha256": scenario_digest(scenario, scenario_dict), "dt_s": DT_S, "plant_dt_s": plant.dt_s,
                "sensors": scenario.sensors.to_dict(),
                "atmosphere": scenario.atmosphere.to_dict(),
                "atmosphere_flown": scenario.atmosphere.describe(plant_name, scenario.seed),
                "label": labels.run_label(scenario), "status": "running"}
    run_info["modes_dt_s"] = modes_every_steps * DT_S
    if not margins:  # judged NOT EVALUATED, saying why (harness.law_needs)
        run_info["disk_margins"] = False
    frozen_time = laws.offers_frozen_time(ctl)
    run_info["law"] = {"name": laws.law_name(scenario.controller), "class": f"{type(ctl).__module__}.{type(ctl).__qualname__}",
                       "frozen_time_analysis": frozen_time}
    # the record holds what run.json holds: the dict as the JSON file gives it back
    info = writers.as_read_back(run_info)
    n_steps = int(round(scenario.duration_s / DT_S))
    record = live_record(info, n_steps, modes_every_steps, getattr(ctl, "identified", None) is not None)
    return _Flight(scenario, plant_name, plant, ctl, sensors, state, derivatives_for, tau, beta0, record,
                   modes_every_steps, settings, laws.law_name(scenario.controller), frozen_time, margins)


def run_scenario(scenario: Scenario, plant_name: str, out_dir: str | Path, progress=None,
                 modes_every_steps: int = MODES_EVERY_STEPS, force: bool = False, margins: bool = True) -> RunResult:
    """Fly ``scenario`` on ``plant_name`` ("truth" or "jsbsim"), writing into ``out_dir``.
    ``modes_every_steps``: frozen-time analysis interval in controller steps (campaigns may thin it);
    ``margins`` False: no disk margins in the modes rows (a campaign's margins = false; NOT EVALUATED).

    ``out_dir`` is claimed first (harness.rundir.claim: refused if it holds files, unless ``force``,
    if it contains a link, or if another run holds its lock; raises rundir.OutputError). SIGINT,
    SIGTERM, SIGHUP (harness.interrupt) end the run as "interrupted": rows so far kept, metrics.json
    and run.json written, then KeyboardInterrupt is raised. If an output cannot be written (full
    disk), the end status still goes to run.json when anything can be written, then OutputError."""
    out = Path(out_dir)
    lock = rundir.claim(out, force=force)
    with interrupt.ending_once():  # the first signal ends the run; later ones wait for its end status
        try:
            return _fly(scenario, plant_name, out, progress, modes_every_steps, margins)
        finally:
            try:
                with interrupt.deferred():
                    lock.close()
            except KeyboardInterrupt:  # the run's one signal, before the lock was released or after: released now
                lock.close()
                raise


def fly_record(scenario: Scenario, plant_name: str, modes_every_steps: int = MODES_EVERY_STEPS,
               versions_info: dict | None = None, margins: bool = True) -> RunRecord:
    """Fly ``scenario`` in memory, nothing written: the judged record (campaign rows,
    harness.campaign.task). ``versions_info``: versions() computed once by the caller (else here).
    A signal ends the run as "interrupted" (the record says so; nothing is raised)."""
    started = time.perf_counter()
    flight = _setup(scenario, plant_name, modes_every_steps, versions_info, margins)
    with frozen_heap():
        _, _, status, message = _loop(flight, None, None)
    flight.record.info.update(status=status, message=message)
    judging.judge(flight.record)
    flight.record.info.update(wall_s=time.perf_counter() - started)
    return flight.record


def _fly(scenario: Scenario, plant_name: str, out: Path, progress, modes_every_steps: int,
         margins: bool = True) -> RunResult:
    started = time.perf_counter()
    flight = _setup(scenario, plant_name, modes_every_steps, None, margins)
    record = flight.record
    writer = ended = result = late = None
    for _ in range(2):  # twice only if the one signal a run raises came before its first step or after its last
        try:
            if ended is None:
                try:
                    rundir.write_atomic(out / "run.json", writers.info_json(record.info))
                except OSError as exc:
                    raise rundir.OutputError(f"cannot write {rundir.describe_os_error(exc)}") from None
                writer = writers.FolderWriter(out, record)
                with frozen_heap():
                    ended = _loop(flight, writer, progress)  # a signal during the steps ends the loop itself
            with interrupt.deferred():  # a signal from here on waits until the end status is written
                if result is None:
                    k, write_error, status, message = ended
                    write_error, status, message = run_end.write_rest(writer, k, write_error, status, message)
                    result = run_end.finish(flight, out, status, message, write_error, started)
            break
        except KeyboardInterrupt as exc:  # raised once per run (harness.interrupt.ending_once): nothing cuts this
            if ended is None:  # before the first step (or in the loop's return): the rows so far are kept
                k = len(record.history)
                record.keep_steps(DT_S)
                ended = (k, None, "interrupted", f"interrupted ({str(exc) or 'SIGINT'}) at t={k * DT_S:.2f} s")
            elif result is None and ended[2] != "interrupted":  # after the last step: the run completed
                late = exc
            else:  # the interrupted run's end (finish raises it), or a signal held back until the end was written
                raise
        except BaseException:  # run.json or a table that cannot be created (OutputError), a full disk, SystemExit
            if writer is not None:
                writer.close()
            raise
    if late is not None:  # the run's end written, the signal raised now
        raise late
    return result


def _loop(flight: _Flight, writer, progress):
    """The closed loop, appending rows to the record (and writing them every simulated second when
    there is a ``writer``); returns (last step, write error, status, message)."""
    scenario, plant_name, plant, ctl, sensors = (flight.scenario, flight.plant_name, flight.plant, flight.ctl,
                                                 flight.sensors)
    state, derivatives_for, tau, beta0, record = (flight.state, flight.derivatives_for, flight.tau, flight.beta0,
                                                  flight.record)
    history, timing, modes, ident = record.history, record.timing, record.modes, record.identification
    modes_every_steps = flight.modes_every_steps
    status, message = "completed", "completed"
    n_steps = int(round(scenario.duration_s / DT_S))
    alpha_body0 = state.alpha_body_rad  # the trim's: an alpha_target in body axes is reached from it
    applied = set()
    damage_state = INTACT
    k, write_error = 0, None
    deg = 180.0 / math.pi  # x * deg is math.degrees(x) bit for bit (CPython multiplies by this constant)
    tau0, tau1, tau2 = (float(v) for v in tau)
    settings, law_name, frozen_time = flight.settings, flight.law_name, flight.frozen_time
    rh_lq = type(ctl) is RecedingHorizonController  # the paper's law: steps unchecked, rows of own numbers
    nan3 = (math.nan, math.nan, math.nan)
    # a law that gives no reference is judged on the paper's command models of the pilot input, run
    # here as the paper's law runs them (controller.prefilters.HandlingQualitiesModels, docs/laws.md)
    hq_models = None if rh_lq else HandlingQualitiesModels(settings.prefilters)
    hq_by_harness = 0
    try:
        # the law's prefilters start at the pre-maneuver (trim) values, not at the first pilot input
        laws.call(ctl.reset, law_name, "reset", 0.0, state, PilotCommand(state.p_stab_rad_s, state.alpha_stab_rad,
                                                                          beta0))
        if hq_models is not None:
            hq_models.reset(state.p_stab_rad_s, state.alpha_stab_rad, beta0)
        for k in range(n_steps):
            t = k * DT_S
            for i, f in enumerate(scenario.failures):
                if i not in applied and t + 1e-9 >= f.t_s:
                    plant.apply_failure(f.surface, f.fraction)
                    damage_state = damage_state.with_surface(f.surface, f.fraction)
                    laws.call(ctl.notify_failure, law_name, "notify_failure", t, t, damage_state)
                    applied.add(i)
            pilot = PilotCommand(*scenario.pilot(t, beta0, alpha_body0))
            measured = sensors.measure(state) if sensors else state
            t0 = time.perf_counter()
            step = laws.call(ctl.step, law_name, "step", t, measured, pilot)
            step_ms = 1e3 * (time.perf_counter() - t0)
            if not rh_lq:
                step = laws.checked_step(step, law_name, t)
            # plain floats (x * deg is math.degrees(x) and numpy's degrees, bit for bit; cheaper than either)
            c0, c1, c2 = step.command.as_tuple()
            s0, s1, s2 = state.surfaces_rad
            m0, m1, m2 = measured.surfaces_rad
            hq = step.reference_prefiltered
            if hq_models is not None:
                models = hq_models.step(pilot.p_rad_s, pilot.alpha_stab_rad, pilot.beta_rad, DT_S)
                if hq is None:
                    hq, hq_by_harness = models, hq_by_harness + 1
            rel = step.reference_relaxed if step.reference_relaxed is not None else nan3
            lim = step.limiter if step.limiter is not None else laws.NO_LIMITER
            # the step's rows, the history row last: a signal cuts a step short before it, or after every
            # row of it (harness.record.RunRecord.keep_steps keeps the tables' steps equal)
            modes_row = None
            if frozen_time and k % modes_every_steps == 0:
                modes_row = _modes_row(ctl, law_name, settings, derivatives_for(damage_state), measured, pilot,
                                       flight.margins)
            ident_row = None if ident is None else ident_log.row(t, step.identification,
                                                                 derivatives_for(damage_state), _fmt)
            if modes_row is not None:
                modes.append(modes_row)
            if ident_row is not None:
                ident.append(ident_row)
            tm = step.timings_ms
            if rh_lq:
                timing.append_own((t, tm["linearize"], tm["lq"], tm["limiter"], tm["lp_solve"], tm["identify"],
                               tm["guard"], tm["total"]))
            else:  # a stage the law does not time is empty; the whole step timed here when it does not say
                tm = tm or {}
                timing.append((t, *(tm.get(key, math.nan) for key in laws.STAGES), tm.get("total", step_ms)))
            (history.append_own if rh_lq else history.append)((
                t, state.phi_stab_rad * deg, state.theta_stab_rad * deg, state.p_stab_rad_s,
                state.q_stab_rad_s, state.r_stab_rad_s, state.alpha_stab_rad * deg,
                state.alpha_body_rad * deg, state.beta_rad * deg,
                s0 * deg, s1 * deg, s2 * deg, c0 * deg, c1 * deg, c2 * deg,
                (c0 - s0) / tau0, (c1 - s1) / tau1, (c2 - s2) / tau2,
                pilot.p_rad_s, hq[0], rel[0], pilot.alpha_stab_rad * deg, hq[1] * deg,
                rel[1] * deg, pilot.beta_rad * deg, hq[2] * deg, rel[2] * deg,
                *lim.eps, lim.max_violation_rad_s,
                state.mach, state.altitude_ft, state.nz_g, bool(applied),
                step.model_failed if step.model_failed is not None else math.nan,
                state.surfaces_saturated, *state.rate_limited,
                state.psi_stab_rad * deg, state.gamma_rad * deg, state.tas_fps, state.north_ft,
                state.east_ft, state.latitude_deg, state.longitude_deg,
                measured.p_stab_rad_s, measured.q_stab_rad_s, measured.r_stab_rad_s,
                measured.alpha_stab_rad * deg, measured.beta_rad * deg,
                measured.theta_stab_rad * deg, measured.phi_stab_rad * deg,
                m0 * deg, m1 * deg, m2 * deg), (lim.status,))
            state = plant.step(step.command, DT_S)
            if (k + 1) % FLUSH_EVERY_STEPS == 0:
                if writer is not None:
                    with interrupt.deferred():  # a signal meanwhile: after the block, no half-written block
                        writer.write()
                if progress:
                    progress(plant_name, (k + 1) * DT_S, scenario.duration_s)
    except PlantDivergence as exc:
        status, message = "diverged", f"diverged at t={exc.t_s:.3f} s: {exc.reason}"
    except LimiterError as exc:
        status, message = "error", f"limiter error: {exc}"
    except KeyboardInterrupt as exc:
        status, message = "interrupted", f"interrupted ({str(exc) or 'SIGINT'}) at t={k * DT_S:.2f} s"
    except Exception as exc:
        if (signal_exc := interrupt.in_chain(exc)) is not None:  # a signal inside a compiled call or a law
            status, message = "interrupted", f"interrupted ({str(signal_exc) or 'SIGINT'}) at t={k * DT_S:.2f} s"
        elif isinstance(exc, laws.LawError):  # the law raised or returned something unusable: its message says which
            status, message = "error", str(exc)
            record.info["traceback"] = traceback.format_exc()
        elif isinstance(exc, OSError):  # an output that cannot be written (full disk): stop, say so
            write_error = exc
            status, message = "error", f"output not written at t={k * DT_S:.2f} s: {rundir.describe_os_error(exc)}"
        else:  # a crash in the law or a plant: keep the data, say where
            status, message = "error", f"crashed at t={k * DT_S:.2f} s: {type(exc).__name__}: {exc}"
            record.info["traceback"] = traceback.format_exc()
    if status != "completed":  # a step cut short: its rows in no table
        record.keep_steps(DT_S)
    if hq_models is not None:  # run.json: whose command models the HQ columns hold
        record.info["law"]["hq_models"] = "harness" if hq_by_harness else "law"
    return k, write_error, status, message
