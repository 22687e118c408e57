"""``vvroll report``, ``vvroll plot`` and ``vvroll bench``: reading run folders, timing the law."""

from __future__ import annotations

import os
import sys
from pathlib import Path

from harness.cli.args import UserError


def build_report_into(run_dirs: list[Path], out: Path, workers: int | None = None, pdf: bool = True,
                      progress=None, early=None) -> tuple[Path, Path | None]:
    """build_report into a fresh temporary folder beside ``out``, then each file renamed into ``out``:
    an earlier report is replaced whole or not at all (never a half-written PDF). ``workers``:
    processes drawing the figures (default: the CPUs available); ``pdf``: False for the HTML alone;
    ``progress``: called with a line as each stage starts (reports.build.build_report); ``early``: what
    validate drew while it flew (reports.early.Drawn) or None."""
    import shutil
    import tempfile

    from harness import rundir
    from reports.build import build_report
    rundir.ensure_folder(out)
    tmp = Path(tempfile.mkdtemp(prefix=".report-", dir=out))
    try:
        built = build_report(run_dirs, tmp, workers=workers, pdf=pdf, progress=progress, early=early)
        final = []
        for path in built:
            if path is None:  # no PDF (--no-pdf, or none on this machine: build_report said why)
                stale = out / built[0].with_suffix(".pdf").name  # an earlier run's PDF beside this HTML
                if stale.is_file() and not stale.is_symlink():
                    stale.unlink()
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
        from harness.campaign.runner import CampaignFolderError, read_folder
        for folder in campaigns:  # every file checked as --resume and rerun check it: one line naming it
            try:
                read_folder(folder)
            except CampaignFolderError as exc:
                raise UserError(str(exc)) from None
        args.run_dirs = [p for p in args.run_dirs if Path(p) not in campaigns]
        # report.html and report.pdf, as a run report: beside run folders, the campaign's go one folder down
        target = Path(args.out) / "campaign" if args.run_dirs else Path(args.out)
        try:
            html, pdf = build_campaign_report(campaigns, target)
        except CampaignInputError as exc:
            raise UserError(str(exc)) from None
        print(f"campaign report: {html}\n                 {pdf or 'no PDF (see above)'}")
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
        raise UserError("report: no usable run folder given")
    import time

    from harness.cli.printing import report_progress
    t0 = time.monotonic()
    try:
        html, pdf = build_report_into(good, Path(args.out), progress=report_progress(t0))
    except ReportInputError as exc:
        raise UserError(str(exc)) from None
    print(f"report: {html}\n        {pdf or 'no PDF (see above)'}" + (f"  (from {len(good)} of {len(args.run_dirs)} folders)" if refused else ""))
    return 2 if refused else 0


def cmd_plot(args) -> int:
    from reports.quicklook import PlotInputError, plot_runs
    try:
        path = plot_runs([Path(p) for p in args.run_dirs], Path(args.out), args.signals)
    except PlotInputError as exc:
        raise UserError(str(exc)) from None
    print(f"plot: {path}")
    return 0


def cmd_bench(args) -> int:
    from harness import bench
    if args.steps_repeat < 1:
        raise UserError(f"bench: --steps-repeat must be >= 1, got {args.steps_repeat}")
    if args.plants:
        if args.concurrent is not None or args.companion or args.identification or args.busy is not None:
            raise UserError("bench: --plants measures in this process alone; it takes no --concurrent, "
                            "--identification or --busy")
        from harness import plant_bench
        plant_bench.print_table(plant_bench.measure(args.steps_repeat))
        return 0
    if args.busy is not None and args.busy < 1:
        raise UserError(f"bench: --busy must be >= 1 (busy-loop processes beside the measurement), got {args.busy}")
    if args.busy is not None and args.busy > (os.cpu_count() or 1):
        raise UserError(f"bench: --busy {args.busy:,}: at most one busy loop per core ({os.cpu_count() or 1} here)")
    if (args.busy is not None or args.identification) and (args.concurrent is not None or args.companion):
        raise UserError("bench: --identification/--busy measure in this process; they take no --concurrent")
    if args.identification or args.busy is not None:
        if not args.identification:
            raise UserError("bench: --busy goes with --identification (the estimator + guard block)")
        bench.run_identification(args.steps_repeat, args.busy or 0)
    elif args.companion:
        bench.run_companion(args.steps_repeat)
    elif args.concurrent is None:
        bench.run_bench(args.steps_repeat)
    elif args.concurrent < 2:
        raise UserError(f"bench: --concurrent must be >= 2 (this bench and N-1 others), got {args.concurrent}")
    else:
        bench.run_concurrent(args.steps_repeat, args.concurrent)
    return 0


def register(sub) -> None:
    import argparse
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
    p.add_argument("--plants", action="store_true",
                   help="instead: CPU of our two plants (plant step, campaign run) against JSBSim's stock f16 "
                        "flying 2000 steps, side by side; --steps-repeat rounds (median)")
    p.add_argument("--identification", action="store_true",
                   help="only the failure_knowledge = identified block: estimator + guard per step, per estimator")
    p.add_argument("--busy", type=int, default=None, metavar="N",
                   help="with --identification: N busy-loop processes beside the measurement (the other core busy)")
    p.add_argument("--companion", action="store_true", help=argparse.SUPPRESS)  # started by --concurrent
    p.set_defaults(func=cmd_bench)
