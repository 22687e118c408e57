"""Search for the case where two variants of the paper's law differ most (issue 22; docs/laws.md).

Differential evolution (scipy) over the envelope box (altitude 5,000-30,000 ft, Mach 0.4-0.9) and
the rudder failure's area left (0.25-0.75), the paper's roll on one plant: each candidate is flown
twice, pointwise and frozen-jacobian (harness.run.fly_record), and the objective is the |difference|
of one verdict value (default: the bank error after 3 s, claim bank_held_after_3s, deg). A point
that cannot be trimmed scores 0. Prints every evaluation and the best point found.

    OPENBLAS_NUM_THREADS=1 python examples/law_difference_search.py [--plant truth] [--claim ID]
        [--maxiter 3] [--popsize 5] [--seed 1]
"""

from __future__ import annotations

import argparse
import math
import time

from scipy.optimize import differential_evolution

from harness import scenario
from harness.run import fly_record

BOX = (("condition.altitude_ft", 5000.0, 30000.0), ("condition.mach", 0.4, 0.9), ("failures[0].fraction", 0.25, 0.75))


def variant(x, linearization: str):
    raw = scenario.to_raw(scenario.resolve("vv-roll-rudder-failure"))
    raw["condition"]["altitude_ft"], raw["condition"]["mach"] = float(x[0]), float(x[1])
    raw["failures"][0]["fraction"] = float(x[2])
    raw["controller"]["linearization"] = linearization
    return scenario.from_dict(raw, f"search {linearization}")


def value(rec, claim: str) -> float:
    for c in rec.claims + rec.criteria:
        if c.claim_id == claim:
            return c.value
    return math.nan


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--plant", default="truth")
    ap.add_argument("--claim", default="bank_held_after_3s")
    ap.add_argument("--maxiter", type=int, default=3)
    ap.add_argument("--popsize", type=int, default=5)
    ap.add_argument("--seed", type=int, default=1)
    a = ap.parse_args()
    n = [0]
    t0 = time.perf_counter()

    def objective(x) -> float:
        n[0] += 1
        try:
            recs = [fly_record(variant(x, lin), a.plant) for lin in ("pointwise", "frozen-jacobian")]
        except Exception as exc:  # an untrimmable corner of the box
            print(f"{n[0]:4d} {x[0]:8.0f} ft M {x[1]:.3f} rudder {x[2]:.3f}: not flown ({type(exc).__name__})", flush=True)
            return 0.0
        v = [value(r, a.claim) for r in recs]
        d = v[1] - v[0]
        print(f"{n[0]:4d} {x[0]:8.0f} ft M {x[1]:.3f} rudder {x[2]:.3f}: pointwise {v[0]:.4f} frozen-jacobian "
              f"{v[1]:.4f} diff {d:+.4f} ({recs[0].status}/{recs[1].status})", flush=True)
        return -abs(d) if math.isfinite(d) else 0.0
    res = differential_evolution(objective, [(lo, hi) for _, lo, hi in BOX], maxiter=a.maxiter, popsize=a.popsize,
                                 seed=a.seed, polish=False, tol=0, init="latinhypercube")
    print(f"best: {res.x[0]:.0f} ft, M {res.x[1]:.3f}, rudder area left {res.x[2]:.3f}: |diff| {-res.fun:.4f} "
          f"({a.claim}, {a.plant}); {n[0]} evaluations, {2 * n[0]} runs, {time.perf_counter() - t0:.0f} s")


if __name__ == "__main__":
    main()
