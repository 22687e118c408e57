"""The tables of a campaign file, each read and checked alone: the [grid] axes, the [dispersions]
parameters, the [search] table (its objective, a criterion's margin), the [pytest] table; the limits
they are checked against; CampaignError and the checks that raise it (one line naming the file and
the key). harness.campaign.spec puts them together (``from_dict``).
"""

from __future__ import annotations

import math

import numpy as np

from harness import scenario as scen
from harness.campaign.cases import Dispersion, Search, parse_path

DISTRIBUTIONS = {"uniform": {"low", "high"}, "normal": {"mean", "std", "low", "high"}}
OBJECTIVE_ALIASES = {"least_damping": "closed_loop_damped", "capture_time": "bank_passes_-60_by_2.5s",
                     "peak_surface_rate": "surface_rates_limited",
                     "least_damping_after_failure": "general:closed_loop_damped_after_failure",
                     "least_disk_margin": "general:disk_gain_margin",
                     "least_disk_phase_margin": "general:disk_phase_margin"}
SEARCH_METHODS = ("de", "cma", "sample")
MAX_CASES = 1_000_000  # runs in one campaign (grid cells x samples x plants, or a search's budget_runs)


class CampaignError(ValueError):
    """A campaign file that cannot be run; one line naming the file, the key and what was expected
    (control characters from the document shown escaped, as harness.scenario.ScenarioError does)."""

    def __init__(self, message: str = ""):
        super().__init__(scen.one_line(message))


def fail(src: str, key: str, what: str):
    raise CampaignError(f"{src}: {key}: {what}")


def expect(cond: bool, src: str, key: str, what: str) -> None:
    if not cond:
        fail(src, key, what)


def number(v, src, key) -> float:
    expect(isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v), src, key,
            f"expected a number, got {v!r}")
    return float(v)


def integer(v, src, key) -> int:
    expect(isinstance(v, int) and not isinstance(v, bool), src, key, f"expected an integer, got {v!r}")
    return v


def flatten(table: dict, is_leaf, prefix: str = "") -> dict:
    """Nested TOML tables -> dotted paths, stopping at leaves (``is_leaf(value)``)."""
    out = {}
    for k, v in table.items():
        path = f"{prefix}{k}"
        if isinstance(v, dict) and not is_leaf(v):
            out.update(flatten(v, is_leaf, path + "."))
        else:
            out[path] = v
    return out


def check_keys(table: dict, allowed: set, src: str, where: str) -> None:
    unknown = sorted(set(table) - allowed)
    expect(not unknown, src, f"{where}{unknown[0] if unknown else ''}",
            f"unknown key; expected one of {', '.join(sorted(allowed))}")


def grid_axis(v, src: str, key: str):
    """A grid axis as written: ``(start, stop, num)`` for a range, or the list of values; its
    length is known before any value is made (MAX_CASES)."""
    if isinstance(v, dict):
        check_keys(v, {"start", "stop", "num"}, src, key + ".")
        expect({"start", "stop", "num"} <= set(v), src, key, "a range needs start, stop and num")
        num = integer(v["num"], src, key + ".num")
        expect(1 <= num <= MAX_CASES, src, key + ".num", f"must be in [1, {MAX_CASES:,}], got {num:,}")
        return number(v["start"], src, key + ".start"), number(v["stop"], src, key + ".stop"), num
    expect(isinstance(v, list), src, key, "expected a list of values or {start, stop, num}")
    expect(len(v) > 0, src, key, "empty grid axis: give at least one value")
    expect(all(isinstance(x, (int, float, str, bool)) for x in v), src, key, "values must be numbers, strings or booleans")
    expect(all(math.isfinite(x) for x in v if isinstance(x, float)), src, key, "values must be finite numbers")
    return v


def axis_len(axis) -> int:
    return axis[2] if isinstance(axis, tuple) else len(axis)


def axis_values(axis) -> list:
    if isinstance(axis, tuple):
        start, stop, num = axis
        return [round(float(x), 12) for x in np.linspace(start, stop, num)]
    return [float(x) if isinstance(x, int) and not isinstance(x, bool) else x for x in axis]


def spread(values: list, n: int) -> list:
    """At most n of the values, evenly spaced, the first and the last included."""
    if len(values) <= n:
        return values
    return [values[int(i)] for i in np.unique(np.linspace(0, len(values) - 1, n).round().astype(int))]


def pytest_table(raw, src: str) -> float | None:
    """``[pytest] min_pass_rate``: the share of rows that must PASS for the campaign's test to pass."""
    expect(isinstance(raw, dict), src, "pytest", "expected a table like [pytest] min_pass_rate = 0.95")
    check_keys(raw, {"min_pass_rate"}, src, "pytest.")
    if "min_pass_rate" not in raw:
        return None
    rate = number(raw["min_pass_rate"], src, "pytest.min_pass_rate")
    expect(0.0 <= rate <= 1.0, src, "pytest.min_pass_rate", f"expected a share of the rows in [0, 1], got {rate:g}")
    return rate


def path_ok(path: str, src: str, key: str) -> None:
    try:
        parse_path(path)
    except ValueError as exc:
        fail(src, key, str(exc))


def dispersion_table(path: str, spec, src: str, key: str) -> Dispersion:
    expect(isinstance(spec, dict) and "dist" in spec, src, key,
            "expected {dist = \"uniform\", low, high} or {dist = \"normal\", mean, std, low, high}")
    dist = spec["dist"]
    expect(isinstance(dist, str) and dist in DISTRIBUTIONS, src, key + ".dist", f"expected one of {', '.join(DISTRIBUTIONS)}, got {dist!r}")
    check_keys(spec, DISTRIBUTIONS[dist] | {"dist"}, src, key + ".")
    missing = sorted(DISTRIBUTIONS[dist] - set(spec))
    expect(not missing, src, f"{key}.{missing[0] if missing else ''}", f"missing ({dist} needs "
            f"{', '.join(sorted(DISTRIBUTIONS[dist]))}; a normal is truncated to [low, high])")
    vals = {k: number(spec[k], src, f"{key}.{k}") for k in DISTRIBUTIONS[dist]}
    expect(vals["low"] < vals["high"], src, key, f"bounds reversed or empty: low {vals['low']:g} >= high {vals['high']:g}")
    if dist == "normal":
        expect(vals["std"] > 0, src, key + ".std", f"must be > 0, got {vals['std']:g}")
        expect(vals["low"] <= vals["mean"] <= vals["high"], src, key + ".mean", "must lie within [low, high]")
    return Dispersion(path, dist, **vals)


def search_table(raw, src: str, base: scen.Scenario, n_params: int) -> Search:
    expect(isinstance(raw, dict), src, "search", "expected a table")
    check_keys(raw, {"objective", "budget_runs", "seed", "popsize", "refine_fraction", "method"}, src, "search.")
    expect("objective" in raw and isinstance(raw["objective"], str), src, "search.objective",
            f"missing: name a margin ({', '.join(OBJECTIVE_ALIASES)} or a criterion id)")
    name = raw["objective"]
    crit = OBJECTIVE_ALIASES.get(name, name)
    known = criterion_ids(base.claims)
    from harness.criteria import base_id
    expect(crit in known or base_id(crit) in known, src, "search.objective",
            f"unknown margin {name!r}; expected one of {', '.join(list(OBJECTIVE_ALIASES) + sorted(known))}")
    expect("budget_runs" in raw, src, "search.budget_runs", "missing: the number of runs the search may spend")
    budget = integer(raw["budget_runs"], src, "search.budget_runs")
    expect(budget <= MAX_CASES, src, "search.budget_runs", f"must be at most {MAX_CASES:,}, got {budget:,}")
    popsize = integer(raw.get("popsize", 5), src, "search.popsize")
    expect(popsize >= 2, src, "search.popsize", f"must be >= 2, got {popsize}")
    refine = number(raw.get("refine_fraction", 0.2), src, "search.refine_fraction")
    expect(0.0 <= refine < 1.0, src, "search.refine_fraction", f"must be in [0, 1), got {refine}")
    expect(popsize <= 1000, src, "search.popsize", f"must be at most 1000, got {popsize}")
    search_seed = integer(raw.get("seed", 0), src, "search.seed")
    expect(0 <= search_seed < 2**32, src, "search.seed", f"must be in [0, 2**32), got {search_seed}")
    method = raw.get("method", "de")
    expect(method in SEARCH_METHODS, src, "search.method", f"expected one of {', '.join(SEARCH_METHODS)}, got {method!r}")
    s = Search(crit, name, budget, search_seed, popsize, refine, method)
    if n_params and method != "de":
        first = cma_population(popsize, n_params) if method == "cma" else 2
        need = int(math.ceil(first / (1.0 - refine)))
        expect(budget - int(round(budget * refine)) >= first, src, "search.budget_runs",
                f"{budget} runs is too small for the search: its global phase needs at least {first} runs "
                f"(one {method} batch) beside the refinement's share; give >= {need}")
    elif n_params:
        pop, gens, left = s.plan(n_params)
        need = int(math.ceil(2 * pop / (1.0 - refine)))
        expect(gens >= 1 and (refine == 0.0 or left >= n_params + 1), src, "search.budget_runs",
                f"{budget} runs is too small for the search: differential evolution needs at least two generations "
                f"of {pop} runs (popsize {popsize} x {n_params} parameters, at least 5) and the refinement its share; "
                f"give >= {need}")
    return s


def cma_population(popsize: int, n_params: int, slots: int = 1) -> int:
    """The search's CMA-ES population: max(popsize, CMA-ES's default 4 + 3 ln d), a multiple of the workers."""
    n = max(popsize, 4 + int(3 * math.log(n_params)))
    return slots * max(1, math.ceil(n / slots))


def criterion_ids(claim_set: str | None) -> set[str]:
    """Criterion ids a run of this claim set may report: its paper claims and every general
    criterion (harness.criteria; the roll criteria only appear on runs with a roll command, the
    after-failure damping only on runs with a failure; a roll of several legs or a command of
    several steps reports them suffixed, roll_overshoot_leg2: harness.criteria.base_id)."""
    from harness import criteria, metrics
    ids = {c.claim_id for c in metrics.CLAIMS.get(claim_set, [])} if claim_set else set()
    return ids | set(criteria.CRITERIA_IDS) | {f"general:{c}" for c in criteria.CRITERIA_IDS}


def margin(criterion: dict) -> float:
    """Signed distance to the threshold in the criterion's unit: > 0 passes (NaN if not evaluated)."""
    v, t, op = criterion.get("value"), criterion.get("threshold"), criterion.get("op")
    if v is None or t is None or not math.isfinite(v):
        return float("nan")
    return float(v - t) if op in (">=", ">") else float(t - v)
