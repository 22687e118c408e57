"""``vvroll validate``: the paper's scenarios, the limiter ablation and the beyond-the-paper runs on both plants, then the report."""

from __future__ import annotations

import collections
import json
import sys
import time
from pathlib import Path

from harness import metrics
from harness import scenario as scen
from harness.cli.args import UserError
from harness.cli.printing import overall_line, print_claims, report_progress, run_line, summary_cell, summary_table
from harness.cli.runs import build_report_into
from harness.verdict_kinds import ABLATION_SUFFIX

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

# issue 22 (docs/laws.md): the paper's law without its central idea, on the paper's roll (the design
# model frozen at trim: all of it, or A and B only with the affine term at the current state), and
# the textbook fixed-gain LQ servo on the paper's three scenarios. Findings, never gating: each is
# the paper's scenario under the same name with its own label ("+linearization=frozen",
# "+law=lqr"), so the report shows it beside the paper's law (the scenario's comparison).
LAW_VARIANTS = (("vv-roll-rudder-failure", "linearization", "frozen"),
                ("vv-roll-rudder-failure", "linearization", "frozen-jacobian"),
                *((name, "law", "lqr") for name in PAPER_SCENARIOS))


def without_limiter(s: scen.Scenario) -> scen.Scenario:
    raw = scen.to_raw(s)
    raw["name"] = s.name + ABLATION_SUFFIX
    raw["controller"]["limiter"] = False
    raw["group"] = s.group  # the ablation judges the paper's own claim that the limiter matters
    # a demonstration: it gates on LIMITER_MATTERS alone; its other FAILs count as findings or, what the
    # removed limiter guards, as expected by the ablation (harness.verdict_kinds)
    raw["criteria"] = {**raw.get("criteria", {}), "gate": False}
    return scen.from_dict(raw, s.source + " (limiter off)")


def law_variant(s: scen.Scenario, key: str, value: str) -> scen.Scenario:
    """``s`` flown with ``[controller] key = value`` (law or linearization), labelled as ``vvroll fly
    --law/--linearization`` labels it, its verdicts findings (criteria gate = false)."""
    from harness.labels import flag_part, with_parts
    raw = scen.to_raw(s)
    raw.setdefault("controller", {})[key] = value
    raw["group"] = s.group  # judged by the paper's claims, as the paper's law is
    raw["label"] = with_parts(s.name, [flag_part(key, value)])
    raw["criteria"] = {**raw.get("criteria", {}), "gate": False}
    return scen.from_dict(raw, f"{s.source} ({key} = {value})")


def validate_jobs(out: Path) -> list:
    """The runs of `vvroll validate`: the paper's scenarios, the ablation, the beyond-the-paper ones."""
    from harness.execute import Job
    from harness.rundir import slug
    roll = scen.resolve(PAPER_SCENARIOS[0])
    flown = [scen.resolve(name) for name in PAPER_SCENARIOS] + [without_limiter(roll)] + \
        [scen.resolve(name) for name in BEYOND_PAPER_SCENARIOS]
    flown += [law_variant(scen.resolve(name), key, value) for name, key, value in LAW_VARIANTS]
    return [Job(s, plant, out / "runs" / slug(s.label or s.name) / plant,
                out / "logs" / f"{slug(s.label or s.name)}-{plant}.log")
            for s in flown for plant in scen.PLANTS]


def _validate_summary(r) -> list[str]:
    """The lines `validate --verbose` prints as a run finishes: every verdict with its kind (the ablation's
    own claim with them, harness.judging.counted)."""
    import contextlib
    import io
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        print_claims(r, verdicts_of(r))
    return buf.getvalue().rstrip("\n").splitlines()


def _ablation_claim(r):
    """The limiter-matters claim judged on an ablation run (None if the run has no usable history)."""
    from harness.judging import ablation_claim
    if r.status in ("error", "interrupted"):
        return None
    try:
        return ablation_claim(metrics.read_history(r.out_dir))
    except Exception:  # an unreadable history: not judged (the run's own status says why)
        return None


def _criteria_values(r) -> dict:
    """The [criteria] values of a run's run.json ({} when it cannot be read: the defaults)."""
    from harness.verdict_kinds import criteria_values
    try:
        return criteria_values(json.loads((Path(r.out_dir) / "run.json").read_text(encoding="utf-8")))
    except (OSError, ValueError, AttributeError):
        return {}


def _claim_folders(jobs, out: Path, force: bool) -> None:
    """validate --out: refuse, before anything runs, a folder that holds earlier runs (unless --force)."""
    from harness import rundir
    for job in jobs:
        rundir.claim(job.out_dir, force=force).close()  # refuses a non-empty run folder, a link, a lock
        rundir.ensure_folder(job.log_path.parent)
        if job.log_path.exists() and not force:
            raise UserError(f"{job.log_path}: already exists; use --force to replace the runs there")
        if job.log_path.is_symlink():
            raise UserError(f"{job.log_path}: is a symbolic link; refusing to write through it")
        job.log_path.unlink(missing_ok=True)


def select_jobs(jobs: list, only: str | None) -> list:
    """The jobs whose run label (the scenario's name, or e.g. alpha-pulse+law=lqr for a law variant) matches
    one of ``only``'s comma-separated shell patterns (fnmatch: alpha-pulse, 'vv-roll*', '*law=lqr'); all
    of them without --only. A pattern matching none: UserError."""
    import fnmatch
    if only is None:
        return jobs
    patterns = [p.strip() for p in only.split(",")]
    if not all(patterns):
        raise UserError(f"--only {only!r}: expected comma-separated scenario names or patterns, e.g. 'alpha-pulse,vv-roll*'")
    names = list(dict.fromkeys(j.scenario.label or j.scenario.name for j in jobs))
    for p in patterns:
        if not fnmatch.filter(names, p):
            raise UserError(f"--only {p!r}: matches none of validate's scenarios ({', '.join(names)})")
    return [j for j in jobs if any(fnmatch.fnmatchcase(j.scenario.label or j.scenario.name, p) for p in patterns)]


def cmd_validate(args) -> int:
    from harness import rundir
    out = Path(args.out)
    jobs = select_jobs(validate_jobs(out), args.only)
    lock = rundir.lock_folder(out)  # a second validate into --out (--force or not) is refused, with our pid
    try:
        return _validate(args, out, jobs)
    finally:
        lock.close()


def verdicts_of(r) -> list:
    """The verdicts validate counts a run by, each with its kind: (metrics.ClaimResult, kind) pairs
    (harness.judging.counted, the rule the report counts by): its paper claims and general criteria; the
    ablation's with its own claim, the one that gates, and its FAILs of what the removed limiter guards
    counted as expected by it."""
    from harness.judging import counted
    verdicts = list(r.claims) + list(getattr(r, "criteria", ()))
    if not r.scenario.endswith(ABLATION_SUFFIX):
        return counted(verdicts)
    claim = _ablation_claim(r)
    return counted(verdicts + ([claim] if claim else []), ablation=True, values=_criteria_values(r))


def _validate(args, out: Path, jobs) -> int:
    from harness.execute import run_jobs
    from harness.verdict_kinds import FAIL
    from harness.progress import ValidateProgress
    _claim_folders(jobs, out, args.force)
    print(f"validating: {len(jobs)} runs into {out}/runs with {args.workers} worker processes "
          f"(their output: {out}/logs) ...", file=sys.stderr)
    judged = {}  # out_dir -> the run's verdicts (the ablation's claim read from its history once)

    def verdicts(r):
        if r.out_dir not in judged:
            judged[r.out_dir] = verdicts_of(r)
        return judged[r.out_dir]
    width = max(len(j.scenario.label or j.scenario.name) for j in jobs)
    display = ValidateProgress(jobs, _validate_summary if args.verbose else lambda r: run_line(r, verdicts(r), width))
    on_done, early = display.on_done, None
    if not args.no_report:  # each scenario's figures drawn as soon as its runs have ended, beside the flying
        from reports.early import EarlyFigures
        early = EarlyFigures(list(dict.fromkeys(j.plant for j in jobs)))
        on_done = _drawing_when_done(jobs, early, display.on_done)
    try:
        outcome = run_jobs(jobs, args.workers, force=args.force, on_start=display.on_start,
                           on_progress=display.on_progress, on_done=on_done, order=fly_order(jobs))
    finally:
        display.close()
        drawn = early.finish() if early else None
    results = outcome.results
    # the ablation gates only on its own claim; "beyond the paper" runs never gate
    gating = [c for r in results for c, kind in verdicts(r) if kind == FAIL]
    for r in results:
        if r.status == "error":
            _record_lost_run(Path(r.out_dir), r.message)
    reportable = [Path(r.out_dir) for r in results if (Path(r.out_dir) / "run.json").exists()]
    if outcome.interrupted:
        print(f"interrupted: {len(outcome.not_started)} run(s) not started, "
              f"{sum(r.status == 'interrupted' for r in results)} ended early", file=sys.stderr)
    if reportable and not args.no_report:
        t0 = time.monotonic()
        html, pdf = build_report_into(reportable, out / "report", workers=args.workers, pdf=not args.no_pdf,
                                      progress=report_progress(t0), early=drawn)
        print(f"report: {html}\n        {pdf or ('no PDF (--no-pdf)' if args.no_pdf else 'no PDF (see above)')}"
              f"  ({time.monotonic() - t0:.0f} s)")
    errors = [r for r in results if r.status == "error"]
    for r in errors:
        print(f"error: {r.scenario} on {r.plant}: {r.message}", file=sys.stderr)
    _print_summary(jobs, results, verdicts)
    lost = [f"{r.label or r.scenario} on {r.plant}: {r.status}" for r in results if r.status != "completed"]
    counts = collections.Counter(kind for r in results for _, kind in verdicts(r))
    print(overall_line(gating, len(results), lost, outcome.interrupted, GATING_WORDS,
                       "" if args.strict else "(exit 0 without --strict)", counts))
    if outcome.interrupted:
        return 130
    return 1 if errors or (args.strict and gating) else 0


def fly_order(jobs) -> list[int]:
    """The job indices with each scenario's runs together (its law variants right after it), scenarios in
    the order they first appear: a scenario's runs end together, so its figures are drawn while the rest
    flies (the paper's scenarios, with the most configurations and figures, first). Results and the
    report keep the job order."""
    first = {}
    for i, j in enumerate(jobs):
        first.setdefault(j.scenario.name, i)
    return sorted(range(len(jobs)), key=lambda i: (first[jobs[i].scenario.name], i))


def _drawing_when_done(jobs, early, on_done):
    """run_jobs' on_done that also hands a scenario to ``early`` once every run of it has ended with a run
    folder the report can read (its folders in job order: the report's order)."""
    of = {}
    for i, j in enumerate(jobs):
        of.setdefault(j.scenario.name, []).append(i)
    ended = {}

    def done(i, result):
        on_done(i, result)
        ended[i] = result
        name = jobs[i].scenario.name
        if all(k in ended for k in of[name]) and all((Path(ended[k].out_dir) / "run.json").exists() for k in of[name]):
            early.scenario_done(name, [Path(ended[k].out_dir) for k in of[name]])
    return done


GATING_WORDS = "(gating: the paper's claims and general criteria of the paper's scenarios, the limiter ablation's claim)"


def _print_summary(jobs, results, verdicts) -> None:
    """The scenario x plant table on stdout: each run's PASS / FAIL n and findings, or its status."""
    by_dir = {r.out_dir: r for r in results}
    cells = {}
    for j in jobs:
        r = by_dir.get(str(j.out_dir))
        cells[(j.scenario.label or j.scenario.name, j.plant)] = summary_cell(r, verdicts(r) if r else [])
    print("\nsummary (FAIL n: gating FAILs; findings never gate; expected: the limiter ablation's FAILs of what the "
          "removed limiter guards; no gate: beyond the paper, findings only; every verdict: --verbose or the report):")
    for line in summary_table(cells, list(dict.fromkeys(j.plant for j in jobs))):
        print(f"  {line}")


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


def register(sub) -> None:
    from harness.cli.args import positive_int
    p = sub.add_parser("validate", help="the main job: the paper's scenarios on both plants, then the report")
    p.add_argument("--out", default="validation", help="output folder (default ./validation)")
    p.add_argument("--workers", type=positive_int, default=2, help="worker processes (default 2)")
    p.add_argument("--force", action="store_true", help="replace the runs already in the output folder")
    p.add_argument("--strict", action="store_true",
                   help="exit 1 if any gating verdict fails: the paper's claims of the paper's scenarios, their "
                        "general criteria, the limiter ablation's claim; 'beyond the paper' runs are findings, "
                        "never gating. Without --strict: exit 0 (1 only on a crashed run) and say how many failed")
    p.add_argument("--verbose", action="store_true",
                   help="print every verdict of every run as it finishes (default: one line per run)")
    p.add_argument("--only", default=None, metavar="PATTERN",
                   help="fly only the runs whose label matches PATTERN: names or shell patterns, comma-separated "
                        "(e.g. 'alpha-pulse,vv-roll*'; the ablation is vv-roll-rudder-failure-no-limiter, the law "
                        "variants e.g. alpha-pulse+law=lqr, '*+law=*' all of them)")
    p.add_argument("--no-report", action="store_true", help="fly and judge the runs; build no report")
    p.add_argument("--no-pdf", action="store_true", help="build the HTML report only (no PDF)")
    p.set_defaults(func=cmd_validate)
