"""Worst-case search against Monte Carlo on one dispersion box, several seeds (issue 20).

    python examples/clearance/search_vs_mc.py BOX.toml --objective least_damping --seeds 1 2 3 \
        --mc-runs 80 --search-runs 40 --method cma --out /tmp/search-vs-mc [--workers 2]

For each seed: the box's Monte Carlo with that seed and --mc-runs samples, then the search ([search]
added to the same file: that objective, --search-runs, that seed, --method, --refine-fraction) on
the same box and engine. Prints one Markdown row per seed and method: the worst margin each found,
the run at which the search first went below the Monte Carlo's worst, wall time per run of each
(campaign wall / runs) and their ratio, and how the search's runs spread over the workers (the row
``worker`` column). Flies real runs: minutes per campaign on two cores.
"""

from __future__ import annotations

import argparse
import copy
import json
import math
import sys
import time
from pathlib import Path

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

from harness.campaign import spec as cspec
from harness.campaign import store
from harness.campaign.runner import run_campaign
from harness.campaign.search import objective_margin
from harness.campaign.tables import OBJECTIVE_ALIASES
from harness.threads import pin_blas_threads


def _campaign(path: Path, data: dict) -> cspec.Campaign:
    return cspec.from_dict(data, str(path), text="")


def _fly(c: cspec.Campaign, out: Path, workers: int) -> tuple[list[dict], float]:
    """The campaign's rows and wall time (s); a folder holding this campaign completed is read, not flown."""
    info = out / "campaign.json"
    done = info.exists() and json.loads(info.read_text()).get("status") == "completed"
    if done:
        wall = float(json.loads(info.read_text())["wall_s"])
    else:
        if out.exists():
            import shutil
            shutil.rmtree(out)
        t0 = time.perf_counter()
        run_campaign(c, out, workers=workers, progress=False)
        wall = time.perf_counter() - t0
    rows = store.read_table(out).to_pylist()
    rows.sort(key=lambda r: r["row_id"])
    return rows, wall


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("box", type=Path)
    ap.add_argument("--objective", default="least_damping")
    ap.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 3])
    ap.add_argument("--mc-runs", type=int, default=80)
    ap.add_argument("--search-runs", type=int, default=40)
    ap.add_argument("--method", nargs="+", default=["cma"])
    ap.add_argument("--refine-fraction", type=float, default=0.5)
    ap.add_argument("--popsize", type=int, default=2)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--out", type=Path, required=True)
    args = ap.parse_args(argv)
    pin_blas_threads()
    base = tomllib.loads(args.box.read_text())
    crit = OBJECTIVE_ALIASES.get(args.objective, args.objective)
    print(f"box {args.box.name}, objective {args.objective}, Monte Carlo {args.mc_runs} runs, search "
          f"{args.search_runs} runs, {args.workers} workers")
    print("| seed | method | MC worst margin | search worst margin | search below MC's worst from run | "
          "MC wall/run (s) | search wall/run (s) | ratio | search runs per worker |")
    print("|---|---|---|---|---|---|---|---|---|")
    results = []
    for seed in args.seeds:
        mc_data = copy.deepcopy(base)
        mc_data["name"] = f"{base['name']}-mc-{seed}"
        mc_data["dispersions"]["seed"] = seed
        mc_data["dispersions"]["samples"] = args.mc_runs
        mc_rows, mc_wall = _fly(_campaign(args.box, mc_data), args.out / f"mc-{seed}", args.workers)
        mc_m = [objective_margin(r, crit) for r in mc_rows]
        mc_worst = min((m for m in mc_m if math.isfinite(m)), default=math.nan)
        for method in args.method:
            s_data = copy.deepcopy(base)
            s_data["name"] = f"{base['name']}-{method}-{seed}"
            s_data["dispersions"] = {k: v for k, v in base["dispersions"].items() if k != "samples"}
            s_data["dispersions"]["seed"] = seed
            s_data["search"] = {"objective": args.objective, "budget_runs": args.search_runs, "seed": seed,
                                "method": method, "refine_fraction": args.refine_fraction, "popsize": args.popsize}
            rows, wall = _fly(_campaign(args.box, s_data), args.out / f"{method}-{seed}", args.workers)
            margins = [r["objective_margin"] for r in rows]
            finite = [m for m in margins if m is not None and math.isfinite(m)]
            worst = min(finite, default=math.nan)
            below = next((i + 1 for i, m in enumerate(margins) if m is not None and math.isfinite(m) and m < mc_worst),
                         None)
            per_worker = {}
            for r in rows:
                per_worker[r["worker"]] = per_worker.get(r["worker"], 0) + 1
            ratio = (wall / len(rows)) / (mc_wall / len(mc_rows))
            results.append({"seed": seed, "method": method, "mc_worst": mc_worst, "search_worst": worst,
                            "below_from": below, "mc_wall_per_run_s": mc_wall / len(mc_rows),
                            "search_wall_per_run_s": wall / len(rows), "ratio": ratio,
                            "per_worker": sorted(per_worker.values()), "search_runs": len(rows), "mc_runs": len(mc_rows)})
            print(f"| {seed} | {method} | {mc_worst:.4f} | {worst:.4f} | {below if below else 'never'} | "
                  f"{mc_wall / len(mc_rows):.2f} | {wall / len(rows):.2f} | {ratio:.2f} | "
                  f"{'/'.join(str(n) for n in sorted(per_worker.values()))} |", flush=True)
    (args.out / "results.json").write_text(json.dumps(results, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
