"""``vvroll fly`` and ``vvroll list``: a scenario with the command-line overrides, flown on one plant or both."""

from __future__ import annotations

import json
import sys
from pathlib import Path

from harness import scenario as scen
from harness.cli.args import UserError
from harness.cli.printing import gating_failures_of, listing_lines, overall_line, print_claims, progress_line, say_failures


def _resolve(name: str) -> scen.Scenario:
    try:
        return scen.resolve(name)
    except scen.ScenarioError as exc:
        raise UserError(str(exc)) from None


def _override_parts(args) -> list[str]:
    """The command-line overrides as they read in a run label (harness.labels), in flag order."""
    from harness.labels import flag_part
    parts = [flag_part(name, getattr(args, key)) for key, name in
             (("altitude_ft", "altitude_ft"), ("mach", "mach"), ("bank_deg", "bank_deg"), ("duration", "duration"),
              ("seed", "seed"), ("terminal_cost", "terminal_cost"), ("failure_knowledge", "knowledge"),
              ("estimator", "estimator"), ("law", "law"), ("linearization", "linearization"))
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
        raise UserError("--label: expected a non-empty label")
    if label is not None and scen.label_problem(label):
        raise UserError(f"--label: {scen.label_problem(label)}")
    parts = _override_parts(args)
    s = _apply_overrides(s, args)
    if label or parts:
        s = dataclasses.replace(s, label=label or with_parts(s.label or s.name, parts))
    return s


def _apply_overrides(s: scen.Scenario, args) -> scen.Scenario:
    cond = {key: getattr(args, key) for key in ("altitude_ft", "mach", "bank_deg") if getattr(args, key) is not None}
    if not (cond or args.failure or args.no_limiter or args.duration is not None or args.failure_knowledge is not None
            or getattr(args, "seed", None) is not None or getattr(args, "terminal_cost", None)
            or getattr(args, "estimator", None) or getattr(args, "law", None) or getattr(args, "linearization", None)):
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
    if getattr(args, "estimator", None):
        raw.setdefault("controller", {})["estimator"] = args.estimator
    if getattr(args, "law", None):
        raw.setdefault("controller", {})["law"] = args.law
        if args.law != s.controller.law:  # another law: the scenario's params were for its own
            raw["controller"].pop("params", None)
    if getattr(args, "linearization", None):
        raw.setdefault("controller", {})["linearization"] = args.linearization
    if args.failure_knowledge is not None:
        mode, delay = _failure_knowledge(args.failure_knowledge)
        raw.setdefault("controller", {}).update(failure_knowledge=mode, failure_delay_s=delay)
    for spec in args.failure or []:
        try:
            surface, rest = spec.split("=", 1)
            fraction, t = rest.split("@", 1)
            raw.setdefault("failures", []).append({"surface": surface, "fraction": float(fraction), "t_s": float(t)})
        except ValueError:
            raise UserError(f"--failure {spec!r}: expected SURFACE=FRACTION@T_S, e.g. rudder=0.5@1.0") from None
    try:
        return scen.from_dict(raw, s.source + " (with command-line overrides)")
    except scen.ScenarioError as exc:
        raise UserError(str(exc)) from None


def _failure_knowledge(text: str) -> tuple[str, float]:
    """--failure-knowledge MODE or delayed:SECONDS -> (mode, delay_s); anything else is refused
    (harness.scenario.failure_knowledge_setting, which the API uses too)."""
    try:
        return scen.failure_knowledge_setting(text)
    except scen.ScenarioError as exc:
        raise UserError(f"--failure-knowledge {exc}") from None


def cmd_list(args) -> int:
    rows = []
    for name in scen.builtin_names():
        s = scen.resolve(name)
        rows.append((name, f"{s.duration_s:.1f} s", s.description))
    for line in listing_lines(rows):
        print(line)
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
                raise UserError(msg)
            print(f"warning: {msg}", file=sys.stderr)


def _law_or_refuse(s: scen.Scenario) -> None:
    """A law that cannot be built (module or class missing, params refused) is refused before anything
    is written, in one line naming controller.law or controller.params (harness.laws.check)."""
    from harness import laws
    try:
        laws.check(s)
    except laws.LawLoadError as exc:
        raise UserError(f"{s.source}: {exc}") from None


def _trim_or_refuse(s: scen.Scenario) -> None:
    """An in-envelope condition with no steady turn (e.g. 40,000 ft, M 0.3, bank 80 deg): refused as
    `vvroll trim` refuses it, before anything is written (the run would trim the same way)."""
    from aircraft.trim import TrimError, cached_trim, derivative_trim
    try:
        cached_trim(s.condition, s.plant)
        derivative_trim(s.condition, s.plant)
    except TrimError as exc:
        raise UserError(f"{s.source}: condition: {exc}") from None


def _dry_run(s: scen.Scenario) -> int:
    """Print what the commands do (harness.scenario.commands.describe) at the trim; fly nothing."""
    import math

    from aircraft.trim import cached_trim
    from harness.scenario.commands import describe
    trim = cached_trim(s.condition, s.plant)
    print(f"{s.label or s.name}: dry run, nothing flown ({s.condition.altitude_ft:,.0f} ft, M {s.condition.mach:g}, "
          f"bank {math.degrees(s.condition.bank_rad):+.1f} deg; trim alpha_body {math.degrees(trim.alpha_body_rad):.2f} "
          f"deg, beta {math.degrees(trim.beta_rad):+.3f} deg)")
    for line in describe(s, math.degrees(trim.alpha_body_rad), math.degrees(trim.beta_rad)):
        print(f"  {line}")
    return 0


def cmd_fly(args) -> int:
    from harness import rundir
    from harness.run import run_scenario
    s = _apply_flags(_resolve(args.scenario), args)
    plants = list(s.plants) if args.plant is None else (list(scen.PLANTS) if args.plant == "both" else [args.plant])
    out = Path(args.out) if args.out else _default_out(s)
    _trim_or_refuse(s)
    _law_or_refuse(s)
    if getattr(args, "dry_run", False):
        return _dry_run(s)
    _check_siblings(s, out, plants, args.force)
    for plant in plants:  # every plant's folder usable before the first one flies
        rundir.claim(out / plant, force=args.force).close()
    failed = crashed = False  # a run that crashed exits 1 even without --strict
    all_gating, lost = [], []
    for plant in plants:
        print(f"flying {s.label or s.name} on {plant} ...", file=sys.stderr)
        try:
            result = run_scenario(s, plant, out / plant, progress=progress_line, force=args.force)
        except KeyboardInterrupt as exc:
            print(f"{s.name} on {plant}: {exc}; partial results kept in {out / plant}", file=sys.stderr)
            return 130
        print_claims(result)
        gating = gating_failures_of(result)
        say_failures(gating, f"on {plant}" + ("" if args.strict else " (exit 0 without --strict)"))
        judged = [c for c in list(result.claims) + list(result.criteria) if c.verdict in ("PASS", "FAIL")]
        if not judged and result.status == "completed":  # --strict must be able to fail
            print(f"*** nothing was judged on {plant}: every verdict NOT EVALUATED"
                  f"{'' if args.strict else ' (exit 0 without --strict)'} ***", file=sys.stderr)
        failed |= result.status != "completed" or bool(gating) or not judged
        crashed |= result.status == "error"
        all_gating += gating
        if result.status != "completed" or not judged:
            why = result.status if result.status != "completed" else "nothing judged"
            lost.append(f"{s.label or s.name} on {plant}: {why}")
    print(overall_line(all_gating, len(plants), lost, False, f"on {' and '.join(plants)}",
                       "" if args.strict else "(exit 0 without --strict)"))
    return 1 if (crashed or (args.strict and failed)) else 0


def register(sub) -> None:
    from harness.cli.args import finite_float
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
    p.add_argument("--estimator", choices=["filter_error", "least_squares"], default=None,
                   help="the on-line estimator of --failure-knowledge identified: filter_error (default, "
                        "controller/ident_ekf.py) or least_squares (the equation-error baseline)")
    p.add_argument("--law", default=None, metavar="LAW",
                   help="the law that flies: rh-lq (the paper's, default), lqr (fixed-gain LQ servo designed at trim, "
                        "no LP: the baseline) or python:package.module:ClassName (your own, controller/protocol.py; "
                        "[controller.params] of the scenario go to it)")
    p.add_argument("--linearization", choices=["pointwise", "frozen-jacobian", "frozen"], default=None,
                   help="the paper's law's design model: pointwise (the paper), frozen-jacobian (A, B at trim, the "
                        "affine term at the current state) or frozen (A, B and the affine term at trim)")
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
    p.add_argument("--dry-run", action="store_true",
                   help="fly nothing: say what each channel commands at the trim (the bank each roll leg reaches "
                        "through the prefilter, against its target; bank_capture elements as sized; alpha/beta steps)")
    p.set_defaults(func=cmd_fly)
