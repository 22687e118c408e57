"""CLI commands of the harness: list, fly, validate, report, bench."""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

from harness import metrics
from harness import scenario as scen

PAPER_SCENARIOS = ("vv-roll-rudder-failure", "alpha-pulse", "beta-pulse")
# flown by `validate` after the paper's: the roll when the controller is not told of the damage,
# and the alpha pulse with half the elevator
BEYOND_PAPER_SCENARIOS = ("vv-roll-rudder-failure-unknown", "vv-roll-rudder-loss-unknown",
                          "alpha-pulse-elevator-failure",
                          "vv-roll-corrected-control-power",  # the roll with S&L's aileron/rudder power
                          "vv-roll-m05-20kft-dare",  # the DARE terminal weight where the paper's law is unstable
                          # the three failures never told, identified on line (controller/identification.py)
                          "vv-roll-rudder-failure-identified", "vv-roll-rudder-loss-identified",
                          "alpha-pulse-elevator-failure-identified")
# realistic sensors (noise, bias, air-data lag, 1-2 frame delay) and MIL-F-8785C turbulence + a 1-cosine gust
BEYOND_PAPER_SCENARIOS += ("vv-roll-sensors", "alpha-pulse-sensors", "alpha-pulse-turbulence", "vv-roll-turbulence")
ABLATION_SUFFIX = "-no-limiter"


def _user_error(msg):
    from harness.cli import UserError
    return UserError(msg)


def _resolve(name: str) -> scen.Scenario:
    try:
        return scen.resolve(name)
    except scen.ScenarioError as exc:
        raise _user_error(str(exc)) from None


def _progress(plant, t, total):
    print(f"  [{plant}] t = {t:4.1f} / {total:.1f} s", file=sys.stderr, flush=True)


def _print_verdicts(results, brief: bool = False) -> None:
    for c in results:
        mark = "N/A " if c.verdict == metrics.NOT_EVALUATED else ("PASS" if c.passed else "FAIL")
        tag = "" if getattr(c, "gating", True) or mark != "FAIL" else " (not gating)"
        if c.verdict == metrics.NOT_EVALUATED:
            print(f"  {mark}  {c.figure:9s} {c.description:58s} ({getattr(c, 'note', '') or 'run ends before its window'})")
        elif not (brief and c.passed):
            print(f"  {mark}  {c.figure:9s} {c.description:58s} {c.value:10.4f} {c.unit:6s} {c.op} {c.threshold:g}{tag}")


def _print_claims(result) -> None:
    """A run's verdicts: the paper's claims in full, the general criteria (FAILs in full, a count of PASSes)."""
    label = getattr(result, "label", "") or result.scenario
    print(f"{label} on {result.plant}: {result.message}  ({result.out_dir})")
    if result.claims:
        print("  paper claims:")
        _print_verdicts(result.claims)
    general = getattr(result, "criteria", ())
    if general:
        n_pass = sum(c.verdict == "PASS" for c in general)
        print(f"  general criteria: {n_pass}/{len(general)} PASS")
        _print_verdicts(general, brief=True)


def _gating_failures(result) -> list:
    from harness.criteria import gating_failures
    return gating_failures(list(result.claims) + list(getattr(result, "criteria", ())))


def _say_failures(failures: list, where: str) -> None:
    """Loud, on stderr: how many gating verdicts failed (the exit status only says so with --strict)."""
    if failures:
        print(f"*** {len(failures)} gating criteria FAILED {where}: "
              f"{', '.join(sorted({c.claim_id for c in failures}))} ***", file=sys.stderr)


def _override_parts(args) -> list[str]:
    """The command-line overrides as they read in a run label (harness.labels), in flag order."""
    from harness.labels import flag_part
    parts = [flag_part(name, getattr(args, key)) for key, name in
             (("altitude_ft", "altitude_ft"), ("mach", "mach"), ("bank_deg", "bank_deg"), ("duration", "duration"),
              ("seed", "seed"), ("terminal_cost", "terminal_cost"), ("failure_knowledge", "knowledge"))
             if getattr(args, key, None) is not None]
    if args.no_limiter:
        parts.append("no-limiter")
    return parts + list(args.failure or [])


def _apply_flags(s: scen.Scenario, args) -> scen.Scenario:
    """The scenario with the command-line overrides applied; its label says which (or --label)."""
    import dataclasses
    from harness.labels import with_parts
    label = getattr(args, "label", None)
    if label is not None and not label.strip():
        raise _user_error("--label: expected a non-empty label")
    parts = _override_parts(args)
    s = _apply_overrides(s, args)
    if label or parts:
        s = dataclasses.replace(s, label=label or with_parts(s.label or s.name, parts))
    return s


def _apply_overrides(s: scen.Scenario, args) -> scen.Scenario:
    cond = {key: getattr(args, key) for key in ("altitude_ft", "mach", "bank_deg") if getattr(args, key) is not None}
    if not (cond or args.failure or args.no_limiter or args.duration is not None or args.failure_knowledge is not None
            or getattr(args, "seed", None) is not None or getattr(args, "terminal_cost", None)):
        return s
    raw = scen.to_raw(s)
    if getattr(args, "seed", None) is not None:
        raw["seed"] = args.seed
    if args.duration is not None:
        raw["duration_s"] = args.duration
    if cond:
        raw["condition"] = {**raw.get("condition", {}), **cond}
        if "bank_deg" in cond:
            raw["condition"].pop("load_factor_g", None)
    if args.no_limiter:
        raw.setdefault("controller", {})["limiter"] = False
    if getattr(args, "terminal_cost", None):
        raw.setdefault("controller", {})["terminal_cost"] = args.terminal_cost
    if args.failure_knowledge is not None:
        mode, delay = _failure_knowledge(args.failure_knowledge)
        raw.setdefault("controller", {}).update(failure_knowledge=mode, failure_delay_s=delay)
    for spec in args.failure or []:
        try:
            surface, rest = spec.split("=", 1)
            fraction, t = rest.split("@", 1)
            raw.setdefault("failures", []).append({"surface": surface, "fraction": float(fraction), "t_s": float(t)})
        except ValueError:
            raise _user_error(f"--failure {spec!r}: expected SURFACE=FRACTION@T_S, e.g. rudder=0.5@1.0") from None
    try:
        return scen.from_dict(raw, s.source + " (with command-line overrides)")
    except scen.ScenarioError as exc:
        raise _user_error(str(exc)) from None


def _failure_knowledge(text: str) -> tuple[str, float]:
    """--failure-knowledge MODE or delayed:SECONDS -> (mode, delay_s); anything else is refused."""
    import math

    from controller.settings import FAILURE_KNOWLEDGE_MODES
    mode, sep, delay = text.partition(":")
    expected = (f"--failure-knowledge {text!r}: expected {', '.join(m for m in FAILURE_KNOWLEDGE_MODES if m != 'delayed')}"
                " or delayed:SECONDS, e.g. delayed:0.5")
    if mode not in FAILURE_KNOWLEDGE_MODES or (sep and mode != "delayed") or (mode == "delayed" and not sep):
        raise _user_error(expected)
    if not sep:
        return mode, 0.0
    try:
        seconds = float(delay)
    except ValueError:
        raise _user_error(expected) from None
    if not (math.isfinite(seconds) and seconds >= 0.0):
        raise _user_error(expected)
    return mode, seconds


def without_limiter(s: scen.Scenario) -> scen.Scenario:
    raw = scen.to_raw(s)
    raw["name"] = s.name + ABLATION_SUFFIX
    raw["controller"]["limiter"] = False
    raw["group"] = s.group  # the ablation judges the paper's own claim that the limiter matters
    # a demonstration: its verdicts are findings; validate gates it on LIMITER_MATTERS alone
    raw["criteria"] = {**raw.get("criteria", {}), "gate": False}
    return scen.from_dict(raw, s.source + " (limiter off)")


def cmd_list(args) -> int:
    for name in scen.builtin_names():
        s = scen.resolve(name)
        print(f"{name:26s} {s.duration_s:4.1f} s  {s.description.splitlines()[0] if s.description else ''}")
    return 0


def _default_out(s: scen.Scenario) -> Path:
    """runs/<slug of the name>: a name is a label, never a path (harness.rundir.slug)."""
    from harness.rundir import slug
    return Path("runs") / slug(s.name)


def _check_siblings(s: scen.Scenario, out: Path, plants: list[str], force: bool) -> None:
    """Refuse to fly one plant beside the other plant's run of a different scenario (the report
    would compare two different scenarios as one) unless --force; say which."""
    from harness.run import scenario_digest
    digest = scenario_digest(s)
    for other in scen.PLANTS:
        info_path = out / other / "run.json"
        if other in plants or not info_path.is_file():
            continue
        try:
            info = json.loads(info_path.read_text(encoding="utf-8"))
            theirs, their_name = info.get("scenario_sha256"), info.get("scenario", {}).get("name")
        except (OSError, ValueError, AttributeError):
            theirs, their_name = None, "an unreadable run"
        if theirs != digest:
            msg = (f"{out / other} holds a run of a different scenario ({their_name!r}, not this {s.name!r} as "
                   f"flown now); fly --plant both, choose another --out, or --force")
            if not force:
                raise _user_error(msg)
            print(f"warning: {msg}", file=sys.stderr)


def _trim_or_refuse(s: scen.Scenario) -> None:
    """An in-envelope condition with no steady turn (e.g. 40,000 ft, M 0.3, bank 80 deg): refused as
    `vvroll trim` refuses it, before anything is written (the run would trim the same way)."""
    from aircraft.trim import TrimError, cached_trim, derivative_trim
    try:
        cached_trim(s.condition, s.plant)
        derivative_trim(s.condition, s.plant)
    except TrimError as exc:
        raise _user_error(f"{s.source}: condition: {exc}") from None


def cmd_fly(args) -> int:
    from harness import rundir
    from harness.run import run_scenario
    s = _apply_flags(_resolve(args.scenario), args)
    plants = list(s.plants) if args.plant is None else (list(scen.PLANTS) if args.plant == "both" else [args.plant])
    out = Path(args.out) if args.out else _default_out(s)
    _trim_or_refuse(s)
    _check_siblings(s, out, plants, args.force)
    for plant in plants:  # every plant's folder usable before the first one flies
        rundir.claim(out / plant, force=args.force).close()
    failed = crashed = False  # a run that crashed exits 1 even without --strict
    for plant in plants:
        print(f"flying {s.label or s.name} on {plant} ...", file=sys.stderr)
        try:
            result = run_scenario(s, plant, out / plant, progress=_progress, force=args.force)
        except KeyboardInterrupt as exc:
            print(f"{s.name} on {plant}: {exc}; partial results kept in {out / plant}", file=sys.stderr)
            return 130
        _print_claims(result)
        gating = _gating_failures(result)
        _say_failures(gating, f"on {plant}" + ("" if args.strict else " (exit 0 without --strict)"))
        failed |= result.status != "completed" or bool(gating)
        crashed |= result.status == "error"
    return 1 if (crashed or (args.strict and failed)) else 0


def validate_jobs(out: Path) -> list:
    """The runs of `vvroll validate`: the paper's scenarios, the ablation, the beyond-the-paper ones."""
    from harness.execute import Job
    from harness.rundir import slug
    roll = scen.resolve(PAPER_SCENARIOS[0])
    flown = [scen.resolve(name) for name in PAPER_SCENARIOS] + [without_limiter(roll)] + \
        [scen.resolve(name) for name in BEYOND_PAPER_SCENARIOS]
    return [Job(s, plant, out / "runs" / slug(s.name) / plant, out / "logs" / f"{slug(s.name)}-{plant}.log")
            for s in flown for plant in scen.PLANTS]


def _validate_summary(r) -> list[str]:
    """The lines `validate` prints as a run finishes (the ablation: its one claim)."""
    import contextlib
    import io
    if not r.scenario.endswith(ABLATION_SUFFIX):
        buf = io.StringIO()
        with contextlib.redirect_stdout(buf):
            _print_claims(r)
        return buf.getvalue().rstrip("\n").splitlines()
    lines = [f"{r.scenario} on {r.plant}: {r.message}  ({r.out_dir})"]
    claim = _ablation_claim(r)
    if claim:
        lines.append(f"  {'PASS' if claim.passed else 'FAIL'}  {claim.description}: {claim.value:.3f} rad/s "
                     f"{claim.op} {claim.threshold}")
    return lines


def _ablation_claim(r):
    """The limiter-matters claim judged on an ablation run (None if the run has no usable history)."""
    if r.status in ("error", "interrupted"):
        return None
    try:
        return metrics.LIMITER_MATTERS.judge(metrics.read_history(r.out_dir))
    except Exception:  # an unreadable history: not judged (the run's own status says why)
        return None


def _claim_folders(jobs, out: Path, force: bool) -> None:
    """validate --out: refuse, before anything runs, a folder that holds earlier runs (unless --force)."""
    from harness import rundir
    rundir.ensure_folder(out)
    for job in jobs:
        rundir.claim(job.out_dir, force=force).close()  # refuses a non-empty run folder, a link, a lock
        rundir.ensure_folder(job.log_path.parent)
        if job.log_path.exists() and not force:
            raise _user_error(f"{job.log_path}: already exists; use --force to replace the runs there")
        if job.log_path.is_symlink():
            raise _user_error(f"{job.log_path}: is a symbolic link; refusing to write through it")
        job.log_path.unlink(missing_ok=True)


def cmd_validate(args) -> int:
    from harness.execute import run_jobs
    from harness.progress import ValidateProgress
    out = Path(args.out)
    jobs = validate_jobs(out)
    _claim_folders(jobs, out, args.force)
    print(f"validating: {len(jobs)} runs into {out}/runs with {args.workers} worker processes "
          f"(their output: {out}/logs) ...", file=sys.stderr)
    display = ValidateProgress(jobs, _validate_summary)
    try:
        outcome = run_jobs(jobs, args.workers, force=args.force, on_start=display.on_start,
                           on_progress=display.on_progress, on_done=display.on_done)
    finally:
        display.close()
    results = outcome.results
    gating = []  # the ablation gates only on its own claim; "beyond the paper" runs never gate
    for r in results:
        if r.scenario.endswith(ABLATION_SUFFIX):
            claim = _ablation_claim(r)
            gating += [] if claim is None or claim.passed else [claim]
        else:
            gating += _gating_failures(r)
    for r in results:
        if r.status == "error":
            _record_lost_run(Path(r.out_dir), r.message)
    reportable = [Path(r.out_dir) for r in results if (Path(r.out_dir) / "run.json").exists()]
    if outcome.interrupted:
        print(f"interrupted: {len(outcome.not_started)} run(s) not started, "
              f"{sum(r.status == 'interrupted' for r in results)} ended early", file=sys.stderr)
    if reportable:
        html, pdf = _build_report(reportable, out / "report", workers=args.workers)
        print(f"report: {html}\n        {pdf or 'no PDF (see above)'}")
    errors = [r for r in results if r.status == "error"]
    for r in errors:
        print(f"error: {r.scenario} on {r.plant}: {r.message}", file=sys.stderr)
    if outcome.interrupted:
        return 130
    _say_failures(gating, "across the validation runs" + ("" if args.strict else " (exit 0 without --strict)"))
    if not gating:
        print("all gating verdicts PASS (paper claims of the paper scenarios, general criteria)", file=sys.stderr)
    return 1 if errors or (args.strict and gating) else 0


def _record_lost_run(out_dir: Path, message: str) -> None:
    """A worker that died left run.json at "running": say what became of it."""
    from harness.rundir import write_atomic
    path = out_dir / "run.json"
    try:
        info = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return
    if isinstance(info, dict) and info.get("status") == "running":
        info.update(status="error", message=message)
        write_atomic(path, json.dumps(info, indent=2, sort_keys=True))


def _build_report(run_dirs: list[Path], out: Path, workers: int | None = None) -> tuple[Path, Path | None]:
    """build_report into a fresh temporary folder beside ``out``, then each file renamed into ``out``:
    an earlier report is replaced whole or not at all (never a half-written PDF). ``workers``:
    processes drawing the figures (default: the CPUs available)."""
    import shutil
    import tempfile

    from harness import rundir
    from reports.build import build_report
    rundir.ensure_folder(out)
    tmp = Path(tempfile.mkdtemp(prefix=".report-", dir=out))
    try:
        built = build_report(run_dirs, tmp, workers=workers)
        final = []
        for path in built:
            if path is None:  # no PDF on this machine (build_report said why)
                final.append(None)
                continue
            target = out / path.name
            if target.is_symlink():
                raise rundir.OutputError(f"{target}: is a symbolic link; refusing to write through it")
            os.replace(path, target)
            final.append(target)
        return tuple(final)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def cmd_report(args) -> int:
    """Build from the folders that load; a folder that does not is named with its reason (exit 2)."""
    from reports.build import ReportInputError
    from reports.campaign import CampaignInputError, build_campaign_report, is_campaign_dir
    campaigns = [Path(p) for p in args.run_dirs if is_campaign_dir(Path(p))]  # campaign folders: their own report
    if campaigns:
        try:
            html, pdf = build_campaign_report(campaigns, Path(args.out))
        except CampaignInputError as exc:
            raise _user_error(str(exc)) from None
        print(f"campaign report: {html}\n                 {pdf or 'no PDF (see above)'}")
        args.run_dirs = [p for p in args.run_dirs if Path(p) not in campaigns]
        if not args.run_dirs:
            return 0
    from reports.build import load_run
    good, refused = [], []
    for p in args.run_dirs:
        try:
            load_run(Path(p))
            good.append(Path(p))
        except ReportInputError as exc:
            refused.append(str(exc))
    for reason in refused:
        print(f"error: refused {reason}", file=sys.stderr)
    if not good:
        raise _user_error("report: no usable run folder given")
    try:
        html, pdf = _build_report(good, Path(args.out))
    except ReportInputError as exc:
        raise _user_error(str(exc)) from None
    print(f"report: {html}\n        {pdf or 'no PDF (see above)'}" + (f"  (from {len(good)} of {len(args.run_dirs)} folders)" if refused else ""))
    return 2 if refused else 0


def cmd_plot(args) -> int:
    from reports.quicklook import PlotInputError, plot_runs
    try:
        path = plot_runs([Path(p) for p in args.run_dirs], Path(args.out), args.signals)
    except PlotInputError as exc:
        raise _user_error(str(exc)) from None
    print(f"plot: {path}")
    return 0


def cmd_bench(args) -> int:
    from harness import bench
    if args.steps_repeat < 1:
        raise _user_error(f"bench: --steps-repeat must be >= 1, got {args.steps_repeat}")
    if args.companion:
        bench.run_companion(args.steps_repeat)
    elif args.concurrent is None:
        bench.run_bench(args.steps_repeat)
    elif args.concurrent < 2:
        raise _user_error(f"bench: --concurrent must be >= 2 (this bench and N-1 others), got {args.concurrent}")
    else:
        bench.run_concurrent(args.steps_repeat, args.concurrent)
    return 0


def register(sub, parser_class, add_condition_flags) -> None:
    from harness.cli import finite_float, positive_int
    p = sub.add_parser("list", help="list the built-in scenarios")
    p.set_defaults(func=cmd_list)

    p = sub.add_parser("fly", help="fly a built-in scenario or a TOML scenario file")
    p.add_argument("scenario", help="built-in name (see `vvroll list`) or path to a .toml file")
    p.add_argument("--plant", choices=["truth", "jsbsim", "both"], default=None,
                   help="plant(s) to fly (default: the scenario's, normally both)")
    p.add_argument("--out", default=None, help="output folder (default runs/<scenario>)")
    p.add_argument("--failure", action="append", metavar="SURFACE=FRACTION@T_S",
                   help="add a failure: rudder (area), aileron or elevator (effectiveness) keeps FRACTION "
                        "from T_S on, e.g. rudder=0.5@1.0 (repeatable)")
    p.add_argument("--no-limiter", action="store_true", help="fly without the LP command limiter")
    p.add_argument("--terminal-cost", choices=["none", "dare"], default=None,
                   help="terminal weight of the horizon LQ: none (the paper) or dare (infinite-horizon cost-to-go)")
    p.add_argument("--failure-knowledge", default=None, metavar="MODE",
                   help="what the controller learns of a failure: switch (at once), never, delayed:SECONDS, "
                        "identified (on-line estimator, controller/identification.py)")
    p.add_argument("--duration", type=finite_float, default=None, help="override the duration (s)")
    p.add_argument("--seed", type=int, default=None,
                   help="override the scenario's seed (non-negative integer: sensor noise, turbulence)")
    p.add_argument("--altitude-ft", type=finite_float, default=None, help="override the trim altitude (ft)")
    p.add_argument("--mach", type=finite_float, default=None, help="override the trim Mach number")
    p.add_argument("--bank-deg", type=finite_float, default=None, help="override the trim bank angle (deg)")
    p.add_argument("--label", default=None,
                   help="display label of the runs (default: the scenario name plus the overrides, "
                        "e.g. alpha-pulse+elevator=0.5@1)")
    p.add_argument("--strict", action="store_true",
                   help="exit 1 if a run does not complete or any gating verdict fails: the paper's claims in the "
                        "paper's scenarios, the general criteria (harness/criteria.py) in every paper or custom run "
                        "(not the machine-dependent real-time margin); 'beyond the paper' scenarios are findings, "
                        "never gating. Without --strict: exit 0 and say how many failed")
    p.add_argument("--force", action="store_true", help="replace the runs already in the output folder")
    p.set_defaults(func=cmd_fly)

    p = sub.add_parser("validate", help="the main job: the paper's scenarios on both plants, then the report")
    p.add_argument("--out", default="validation", help="output folder (default ./validation)")
    p.add_argument("--workers", type=positive_int, default=2, help="worker processes (default 2)")
    p.add_argument("--force", action="store_true", help="replace the runs already in the output folder")
    p.add_argument("--strict", action="store_true",
                   help="exit 1 if any gating verdict fails: the paper's claims of the paper's scenarios, their "
                        "general criteria, the limiter ablation's claim; 'beyond the paper' runs are findings, "
                        "never gating. Without --strict: exit 0 (1 only on a crashed run) and say how many failed")
    p.set_defaults(func=cmd_validate)

    p = sub.add_parser("report", help="build the HTML/PDF report from existing run folders")
    p.add_argument("run_dirs", nargs="+", help="run folders (each holds run.json and history.csv)")
    p.add_argument("--out", default="report", help="output folder (default ./report)")
    p.set_defaults(func=cmd_report)

    p = sub.add_parser("plot", help="quick look at run folders: chosen signals over time, one series per run")
    p.add_argument("run_dirs", nargs="+", help="run folders (each holds run.json and history.csv)")
    p.add_argument("--signals", default=None,
                   help="comma-separated: phi,theta,p,q,r,alpha,beta,nz,de,da,dr,mach or history.csv columns "
                        "(default phi,p,alpha,beta,de,da,dr)")
    p.add_argument("--out", default="vvroll-plot.png", help="image file (default ./vvroll-plot.png; .pdf/.svg too)")
    p.set_defaults(func=cmd_plot)

    p = sub.add_parser("bench", help="time the control law on the paper's roll (truth model)")
    p.add_argument("--steps-repeat", type=int, default=3, help="how many times to fly the roll (default 3)")
    p.add_argument("--concurrent", type=int, default=None, metavar="N",
                   help="measure alone, then with N-1 other bench processes computing beside it")
    p.add_argument("--companion", action="store_true", help=argparse.SUPPRESS)  # started by --concurrent
    p.set_defaults(func=cmd_bench)
