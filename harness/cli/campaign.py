"""``vvroll campaign``: run a campaign file or built-in (harness.campaign.runner); ``campaign list``;
``campaign rerun DIR ROW_ID``; ``campaign bench [N]``."""

from __future__ import annotations

import json
import sys
from pathlib import Path

from harness.campaign import spec as cspec
from harness.campaign.runner import CampaignFolderError, run_campaign, summarize, write_row_scenario
from harness.cli.args import UserError
from harness.rundir import slug

EXIT_INTERRUPTED = 130


def _resolve(target: str) -> cspec.Campaign:
    try:
        return cspec.resolve(target)
    except cspec.CampaignError as exc:
        raise UserError(str(exc)) from None


def cmd_campaign(args) -> int:
    try:
        return _campaign(args)
    except CampaignFolderError as exc:
        raise UserError(str(exc)) from None


def _campaign(args) -> int:
    target = args.target
    if target[0] == "list":
        if len(target) != 1:
            raise UserError("vvroll campaign list: takes no arguments")
        from harness.cli.printing import listing_lines
        resolved = [(name, cspec.resolve(name)) for name in cspec.builtin_names()]
        rows = [(name, f"{c.n_cases} runs", c.description) for name, c in resolved]
        for line in listing_lines(rows):
            print(line)
        return 0
    if target[0] == "bench":
        try:
            n = int(target[1]) if len(target) == 2 else 20
        except ValueError:
            n = 0
        if len(target) > 2 or n < 2:
            raise UserError("vvroll campaign bench [N]: N, the runs per configuration, must be an integer >= 2")
        from harness.campaign.bench import run_bench
        run_bench(n)
        return 0
    if target[0] == "rerun":
        if len(target) != 3:
            raise UserError("vvroll campaign rerun: expected DIR ROW_ID")
        return rerun(Path(target[1]), target[2], args.out, args.force)
    if args.force:
        raise UserError("--force: only with `campaign rerun` (a campaign folder is continued with --resume)")
    if len(target) != 1:
        raise UserError(f"vvroll campaign: expected one campaign file or built-in, got {' '.join(target)}")
    from harness.campaign.engine import EngineError, check_local_workers
    try:
        check_local_workers(args.workers)  # before anything is read or started
    except EngineError as exc:
        raise UserError(str(exc)) from None
    if args.workers is not None and args.scheduler is not None:
        raise UserError("--workers sizes the local cluster; with --scheduler the cluster's workers are used")
    c = _resolve(target[0])
    out = Path(args.out) if args.out else Path("campaigns") / slug(c.name)  # a name is a label, never a path
    try:
        res = run_campaign(c, out, args.workers, args.scheduler, args.resume, args.keep_histories)
    except KeyboardInterrupt:
        return EXIT_INTERRUPTED
    s = summarize(out)
    df = s["frame"]
    print(f"campaign {c.name}: {s['rows']} rows in {res['table']} ({res['flown']} flown, {res['skipped']} "
          f"already in the table; {res['wall_s']:.1f} s)")
    from reports.campaign_text import outcome_counts, outcome_text, params_text
    print("  status:  " + ", ".join(f"{k} {v}" for k, v in sorted(s["status"].items())))
    print(f"  rows:    {outcome_text(outcome_counts(df))}" if len(df) else "  rows:    none")
    if len(df) and df.least_damping.notna().any():
        worst = df.loc[df.least_damping.idxmin()]
        print(f"  least damping {worst.least_damping:.3f} at row {int(worst.row_id)} ({worst.plant}: "
              f"{params_text(worst.params_json)})")
    if res["search"]:
        r = res["search"]
        print(f"  search: best {c.search.objective_name} margin {r['best_margin']:.4g} after {r['runs']} runs at "
              f"{json.dumps(r['best_params'])}")
    errors = df[df.status == "error"]
    for _, r in errors.iterrows():
        print(f"error: row {int(r.row_id)} ({r.plant}): {r.message}", file=sys.stderr)
    if len(errors):
        return 1
    if args.strict and (df.verdict != "PASS").any():  # a gating FAIL, or a row not flown, not completed or not judged
        print(f"--strict: {int((df.verdict != 'PASS').sum())} of {len(df)} rows do not pass every gating criterion",
              file=sys.stderr)
        return 1
    return 0


def fly_line(dest: Path, scenario_file: Path, plant: str, modes_every_s: float) -> str:
    """The `vvroll fly` line that flies the row again as this rerun does, into the folder the rerun
    fills (hence --force: it works as printed, after the rerun too), quoted for a POSIX shell."""
    import shlex
    line = " ".join(["vvroll", "fly", shlex.quote(str(scenario_file)), "--plant", plant, "--out",
                     shlex.quote(str(dest)), "--force"])
    return line if abs(modes_every_s - 0.1) < 1e-9 else line + f"   # the campaign analysed modes every {modes_every_s} s"


def rerun(out: Path, row_id_text: str, rerun_out: str | None, force: bool = False) -> int:
    """Fly one row again with full output (history, modes, metrics) and print the equivalent fly line."""
    from harness import scenario as scen
    from harness.run import run_scenario
    try:
        row_id = int(row_id_text)
    except ValueError:
        raise UserError(f"vvroll campaign rerun: ROW_ID: expected an integer, got {row_id_text!r}") from None
    row, path, info = write_row_scenario(out, row_id)
    spec = info["campaign"]
    try:
        s = scen.load(path)
    except scen.ScenarioError as exc:
        raise UserError(f"{out}: row {row_id} is not a valid scenario as the campaign folder gives it: {exc}") from None
    dest = Path(rerun_out) if rerun_out else out / "rerun" / f"row-{row_id}"
    print(f"the same with vvroll fly: {fly_line(dest, path, row['plant'], spec['modes_every_s'])}")
    from aircraft.trim import TrimError
    from harness import rundir
    try:
        result = run_scenario(s, row["plant"], dest / row["plant"], force=force,
                              modes_every_steps=max(1, int(round(spec["modes_every_s"] / 0.01))))
    except TrimError as exc:
        print(f"row {row_id}: untrimmable: {exc}")
        return 0 if row["status"] == "untrimmable" else 1
    except rundir.OutputError as exc:  # say the flag this command has
        raise rundir.OutputError(str(exc).replace("use --force to replace the run there",
                                                  "add --force to fly the row again there")) from None
    from harness.cli.printing import print_claims
    print_claims(result)
    print(f"campaign row {row_id}: {row['status']} ({row['verdict']}); re-flown: {result.status}")
    return 0


def _scheduler(text: str) -> str:
    """argparse type of --scheduler: the address checked before anything connects (engine.scheduler_address)."""
    import argparse

    from harness.campaign.engine import EngineError, scheduler_address
    try:
        return scheduler_address(text)
    except EngineError as exc:
        raise argparse.ArgumentTypeError(str(exc).removeprefix("--scheduler ")) from None


def register(sub) -> None:
    p = sub.add_parser("campaign", help="run a campaign (grid / Monte Carlo / worst-case search) on Dask; "
                                        "`campaign list`; `campaign rerun DIR ROW_ID`")
    p.add_argument("target", nargs="+", metavar="FILE.toml|BUILTIN|list|rerun DIR ROW_ID|bench [N]",
                   help="campaign file or built-in name (see `vvroll campaign list`), or list, or rerun DIR ROW_ID, "
                        "or bench [N] (runs/hour with 1 and 2 workers, per-run overheads; N runs each, default 20)")
    p.add_argument("--out", default=None, help="output folder (default campaigns/<name>; for rerun: "
                                               "DIR/rerun/row-N)")
    p.add_argument("--workers", type=int, default=None, help="local worker processes (default: one per core)")
    p.add_argument("--scheduler", default=None, metavar="ADDRESS", type=_scheduler,
                   help="submit to an existing dask cluster, e.g. tcp://127.0.0.1:8786")
    p.add_argument("--resume", action="store_true", help="skip the rows already in the folder's table")
    p.add_argument("--strict", action="store_true",
                   help="exit 1 unless every row passes every gating criterion: a row that fails one, or is "
                        "untrimmable, diverged, lost or judged on nothing, exits 1; a non-gating FAIL (a finding, "
                        "e.g. the machine-dependent real-time margin) does not, as with fly --strict")
    p.add_argument("--keep-histories", action="store_true", help="keep each run's history as Parquet in histories/")
    p.add_argument("--force", action="store_true", help="rerun only: replace the row's earlier rerun")
    p.set_defaults(func=cmd_campaign)
