"""Worst-case search over the dispersion box (optimization-based clearance: Menon, Bates &
Postlethwaite, Control Engineering Practice 15, 2007: a global evolutionary phase, then local
refinement), in the box normalised to [0, 1]^d, every phase in batches flown at once on the
campaign's Dask engine so that every worker is busy.

Global phase (``[search] method``):
  "cma"  CMA-ES (the ``cma`` package, ask/tell, bounds [0, 1], initial step 0.3; population
         max(popsize, CMA-ES's default 4 + 3 ln d) made a multiple of the workers);
  "de"   scipy's differential evolution (its ``workers`` a map-like callable flying each population);
  "sample" one Latin-hypercube batch with the box's nominal point (a space-filling design).
Refinement ("search-refine", the budget's refine_fraction): projected gradient steps from the best
point: a batch of one-sided finite differences (step FD_STEP, inward at a bound) gives the descent
direction, a batch of points along it (LINE_STEPS, projected onto the box, so a bound is reached in
one step) and of each descending coordinate moved alone to its bound picks the next point; no improvement halves the steps. Batches are padded with random
sign perturbations around the point to a multiple of the workers.

The margin the optimiser sees is the row's objective margin (criterion units, < 0 fails). A run
that diverged or crashed counts as FAILED_RUN_MARGIN (the worst case). A point that cannot be
trimmed is infeasible, not a margin: CMA-ES is told a value just worse than every feasible value
seen (ranked last: the search moves away without a huge constant distorting anything), differential
evolution is given UNFLYABLE_MARGIN, the refinement never steps onto it and takes its finite
difference on the other side. The table keeps the measured value (NaN).

Objective (``[search] objective``): a criterion's margin; ``least_damping_after_failure`` targets
the post-failure interval (controller damping after the failure's onset), ``least_disk_margin`` the
disk gain margin (harness.campaign.tables.OBJECTIVE_ALIASES).

Deterministic: the same seed, worker count and runs give the same sequence of points, so a resumed
search re-finds every row it already flew by digest.
"""

from __future__ import annotations

import math
from typing import Callable

import numpy as np
from scipy.optimize import differential_evolution
from scipy.stats import qmc

from harness.campaign.cases import Campaign, Case
from harness.campaign.tables import cma_population, margin

FAILED_RUN_MARGIN = -1.0e3
UNFLYABLE_MARGIN = 1.0e3
FD_STEP = 0.02  # finite-difference step, box-normalised
LINE_STEPS = (0.05, 0.15, 0.4, 1.0)  # along the descent direction scaled to unit max component
MIN_STEP = 1e-3  # the refinement stops when its finite-difference step falls below this


class _BudgetSpent(Exception):
    pass


def objective_margin(row: dict, criterion_id: str) -> float:
    """The measured margin of ``criterion_id`` in a row (NaN if the run did not evaluate it): the
    paper claim of that id if there is one, else the general criterion; "general:ID" the general one."""
    group, _, cid = criterion_id.rpartition(":")
    found = [c for c in row.get("criteria") or [] if c["claim_id"] == cid and (not group or c["group"] == group)]
    found.sort(key=lambda c: c["group"] != "paper")
    return margin(found[0]) if found else math.nan


def search_value(row: dict) -> float:
    """The row's margin for the optimiser; NaN for an untrimmable point (infeasible)."""
    m = row.get("objective_margin", math.nan)
    if m is not None and math.isfinite(m):
        return float(m)
    return math.nan if row["status"] == "untrimmable" else FAILED_RUN_MARGIN




class Searcher:
    """Runs the search; ``evaluate_batch(cases) -> rows`` flies (or looks up) a batch of cases;
    ``slots``: how many runs the engine flies at once (batches are made a multiple of it)."""

    def __init__(self, campaign: Campaign, evaluate_batch: Callable[[list[Case]], list[dict]], slots: int = 1):
        assert campaign.search is not None
        self.c = campaign
        self.s = campaign.search
        self.evaluate_batch = evaluate_batch
        self.slots = max(1, int(slots))
        self.lo = np.array([d.low for d in campaign.dispersions])
        self.hi = np.array([d.high for d in campaign.dispersions])
        self.runs = 0
        self.memo: dict[str, float] = {}  # digest -> search value (NaN: untrimmable)
        self.phase = f"search-{self.s.method}"
        self.rng = np.random.default_rng(self.s.seed)
        self.best_u: np.ndarray | None = None
        self.best = math.inf

    def _params(self, u: np.ndarray) -> dict:
        x = self.lo + np.clip(u, 0.0, 1.0) * (self.hi - self.lo)
        return {d.path: float(v) for d, v in zip(self.c.dispersions, x)}

    def _evaluate(self, us: list[np.ndarray], partial: bool = False, pad: tuple | None = None) -> list[float]:
        """Search values of the points; a point already flown (same digest) is not flown again. With
        ``partial`` the batch is cut to what the budget has left (raising only when nothing is left).
        ``pad`` = (point, step): the new runs are made a multiple of the workers with random sign
        perturbations of that size around that point (their values feed the incumbent only)."""
        cases, new = [], {}

        def add(u) -> bool:
            params = self._params(np.asarray(u))
            case = self.c.case(self.runs + len(new), self.phase, self.c.plants[0], params)
            if case.digest not in self.memo and case.digest not in new:
                if self.runs + len(new) >= self.s.budget_runs:
                    if not partial or not new:
                        raise _BudgetSpent()
                    return False
                new[case.digest] = case
            cases.append((case, np.clip(np.asarray(u, dtype=float), 0.0, 1.0)))
            return True

        for u in us:
            if not add(u):
                break
        if pad is not None:
            around, step = pad
            tries = 0
            while len(new) % self.slots and self.runs + len(new) < self.s.budget_runs and tries < 50:
                tries += 1
                add(np.clip(around + step * self.rng.choice([-1.0, 1.0], size=around.size), 0.0, 1.0))
        if new:
            for case, row in zip(new.values(), self.evaluate_batch(list(new.values()))):
                self.memo[case.digest] = search_value(row)
            self.runs += len(new)
        out = []
        for case, u in cases:
            v = self.memo[case.digest]
            if math.isfinite(v) and v < self.best:
                self.best, self.best_u = v, u
            out.append(v)
        return out[:len(us)]

    def map(self, func, iterable) -> list[float]:
        """The map-like ``workers`` of differential_evolution: the points go to the engine as one
        batch (``func``, scipy's wrapper of the objective, is what one point would cost alone)."""
        vals = self._evaluate([np.asarray(u) for u in iterable])
        return [UNFLYABLE_MARGIN if math.isnan(v) else v for v in vals]

    def _nominal(self) -> np.ndarray:
        return np.array([(disp.nominal - lo) / (hi - lo) for disp, lo, hi in zip(self.c.dispersions, self.lo, self.hi)])

    # -- global phases ----------------------------------------------------------------------------

    def _de(self, d: int) -> dict:
        pop, generations, _ = self.s.plan(d)
        differential_evolution(lambda u: self.map(None, [u])[0], [(0.0, 1.0)] * d, popsize=self.s.popsize,
                               maxiter=generations, tol=0.0, atol=0.0, seed=self.s.seed, polish=False,
                               init="latinhypercube", updating="deferred", workers=self.map, x0=self._nominal())
        return {"de_generations": generations, "population": pop}

    def _cma(self, d: int, runs: int) -> dict:
        import cma
        pop = cma_population(self.s.popsize, d, self.slots)
        es = cma.CMAEvolutionStrategy(self._nominal(), 0.3, {
            "bounds": [0.0, 1.0], "popsize": pop, "seed": int(self.s.seed) + 1,  # cma: seed 0 means random
            "verbose": -9, "verb_log": 0, "verb_disp": 0, "tolfun": 0.0, "tolx": 0.0, "tolstagnation": 10**9})
        generations = 0
        while self.runs + pop <= runs:
            xs = [np.asarray(x) for x in es.ask()]
            vals = self._evaluate(xs, pad=(np.asarray(es.mean), 0.3))
            feasible = [v for v in self.memo.values() if math.isfinite(v)]
            worst = max(feasible) if feasible else 0.0
            es.tell(xs, [worst + 1.0 if math.isnan(v) else v for v in vals])  # infeasible: ranked last
            generations += 1
        return {"cma_generations": generations, "population": pop}

    def _sample(self, d: int, runs: int) -> dict:
        n = max(self.slots, (runs // self.slots) * self.slots)
        points = qmc.LatinHypercube(d, seed=self.s.seed).random(n - 1)
        self._evaluate([self._nominal()] + list(points), pad=(self._nominal(), 0.25))
        return {"samples": n}

    # -- refinement -------------------------------------------------------------------------------

    def _refine(self) -> dict:
        """Projected gradient steps from the best point, batch by batch, until the budget is spent."""
        x = self.best_u.copy()
        if not math.isfinite(self.best):  # nothing feasible yet: start where the global phase left it
            self._evaluate([x])
        f = self.best if math.isfinite(self.best) else FAILED_RUN_MARGIN
        h, steps, iterations = FD_STEP, 1.0, 0
        eye = np.eye(x.size)
        while h >= MIN_STEP:
            iterations += 1
            signs = np.where(x + h > 1.0, -1.0, 1.0)
            vals = self._evaluate([np.clip(x + signs[i] * h * eye[i], 0.0, 1.0) for i in range(x.size)],
                                  partial=True, pad=(x, h))
            missing = [i for i in range(x.size) if i < len(vals) and not math.isfinite(vals[i])]
            other = dict(zip(missing, self._evaluate([np.clip(x - signs[i] * h * eye[i], 0.0, 1.0) for i in missing],
                                                     partial=True, pad=(x, h)))) if missing else {}
            g = np.zeros(x.size)
            for i in range(len(vals)):
                if math.isfinite(vals[i]):
                    g[i] = (vals[i] - f) / (signs[i] * h)
                elif i in other and math.isfinite(other[i]):  # untrimmable on that side: the other side
                    g[i] = (other[i] - f) / (-signs[i] * h)
            if self.best < f:  # a finite-difference point (or padding) was already better
                x, f = self.best_u.copy(), self.best
            scale = np.max(np.abs(g))
            if scale == 0.0:
                h /= 2.0
                continue
            direction = -g / scale
            line = [np.clip(x + steps * t * direction, 0.0, 1.0) for t in LINE_STEPS]
            for i in np.flatnonzero(g):  # each coordinate alone to its bound on the descent side
                to_bound = x.copy()
                to_bound[i] = 0.0 if g[i] > 0 else 1.0
                if abs(to_bound[i] - x[i]) > MIN_STEP:
                    line.append(to_bound)
            self._evaluate(line, partial=True, pad=(x, h))
            if self.best < f:
                x, f = self.best_u.copy(), self.best
            else:
                h, steps = h / 2.0, steps / 2.0
        return {"refine_iterations": iterations}

    def run(self) -> dict:
        d = len(self.c.dispersions)
        global_runs = self.s.budget_runs - int(round(self.s.budget_runs * self.s.refine_fraction))
        info = {}
        try:
            if self.s.method == "de":
                info = self._de(d)
            elif self.s.method == "cma":
                info = self._cma(d, global_runs)
            else:
                info = self._sample(d, global_runs)
        except _BudgetSpent:
            pass
        if self.best_u is None:  # nothing feasible found: the box's nominal point
            self.best_u = self._nominal()
        self.phase = "search-refine"
        try:
            info.update(self._refine())
        except _BudgetSpent:
            pass
        return {"best_params": self._params(self.best_u), "best_margin": self.best, "runs": self.runs,
                "method": self.s.method, "slots": self.slots, **info}
