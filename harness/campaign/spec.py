"""Campaign files: a base scenario flown many times with some of its fields changed.

A campaign TOML looks like::

    name = "envelope"
    description = "..."
    base = "vv-roll-rudder-failure"        # built-in scenario, or a scenario file (relative to this file)
    plants = ["truth", "jsbsim"]           # optional: default the base scenario's plants; each case on each
    modes_every_s = 0.1                    # optional: frozen-time analysis interval (s), default as `fly`: 0.1
    [set]                                  # optional: fixed changes to the base scenario
    duration_s = 5.0
    [grid]                                 # optional: full factorial over the axes
    "condition.altitude_ft" = {start = 5000.0, stop = 30000.0, num = 6}   # or a list of values
    "condition.mach" = [0.4, 0.5, 0.6, 0.7, 0.8, 0.9]
    [dispersions]                          # optional: Monte Carlo (or, with [search], the search box)
    samples = 200                          # N > 0 (not with [search], which spends search.budget_runs)
    seed = 1                               # seeds the sampling and each sample's scenario seed
    [dispersions.parameters]
    "failures[0].fraction" = {dist = "uniform", low = 0.3, high = 0.7}
    "failures[0].t_s" = {dist = "normal", mean = 1.0, std = 0.2, low = 0.5, high = 1.5}  # truncated to [low, high]
    [search]                               # optional: worst-case search over the dispersion box
    objective = "least_damping"            # a margin (below) to minimise
    budget_runs = 200                      # runs in all: the global phase, then local refinement
    seed = 1
    method = "de"                          # global phase: "de" (differential evolution), "cma" (CMA-ES) or
                                           # "sample" (one Latin-hypercube batch); harness.campaign.search
    popsize = 5                            # de: population = popsize x parameters; cma: population (at least
                                           # CMA-ES's default 4 + 3 ln d)
    refine_fraction = 0.2                  # share of the budget left for the local refinement
    [pytest]                               # optional: as a test of the pytest plugin (docs/pytest.md)
    min_pass_rate = 0.95                   # share of rows that must PASS, in [0, 1] (default 1: every row)

Parameters are dotted paths into the scenario's TOML-shaped dict (``harness.scenario.to_raw``):
``condition.mach``, ``failures[0].fraction``, ``controller.weights.q_p_s2``, ``controller.limiter``
(grid values may be booleans or strings), and every table a scenario accepts, so a new scenario
field is a campaign axis without a change here. Each changed dict is re-validated by
``harness.scenario.from_dict``: a path the scenario does not accept, or a value it rejects, is a
campaign-file error (exit 2) before anything runs. A key with dots may be quoted or written as
nested tables (``[grid.condition] mach = [...]``).

Limits (refused above them, with the number, before any case is made): the file as a scenario
file (``harness.scenario.read_toml``: 1,000,000 bytes of UTF-8 TOML, not nested too deeply); the
name as a scenario name (a label: its default folder is ``campaigns/<harness.rundir.slug(name)>``);
at most MAX_CASES = 1,000,000 runs (grid cells x samples x plants; a search's budget_runs), each
range's ``num`` and ``samples`` checked against it before anything is allocated; at most
MAX_PARAMETERS = 32 parameters (grid axes and dispersions); search popsize <= 1000. Cases are made
as the engine asks for them (``Campaign.iter_cases``), so a large campaign starts flying at once:
the first EAGER_CASES = 200 cases (all of a small campaign) and each axis's values (at most 50 of
each, evenly spaced, both ends) are validated when the file is loaded; a later combination that is
not a valid scenario becomes an error row that says why.

Margins (criterion units; > 0 passes, < 0 fails): for a criterion ``value <= threshold`` (or ``<``)
the margin is ``threshold - value``, for ``value >= threshold`` it is ``value - threshold``.
``objective`` names a criterion id (a paper claim of the base scenario, or a general criterion of
harness.criteria; ``general:ID`` picks the general one where both have the id, e.g.
``general:closed_loop_damped`` with its 0.19 threshold) or one of the aliases in
``OBJECTIVE_ALIASES``: ``least_damping`` (least damping ratio minus 0.1), ``capture_time``
(2.5 s minus the time bank passes -60 deg), ``peak_surface_rate`` (1.05 rad/s minus the peak rate),
``least_damping_after_failure`` (least damping after the failure's onset minus 0.02: the post-failure
interval), ``least_disk_margin`` (least disk gain margin minus 6 dB), ``least_disk_phase_margin``.
"""

from __future__ import annotations

import copy
import hashlib
import itertools
import json
import math
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from harness import scenario as scen

BUILTIN_DIR = Path(__file__).parent / "builtin"
DISTRIBUTIONS = {"uniform": {"low", "high"}, "normal": {"mean", "std", "low", "high"}}
OBJECTIVE_ALIASES = {"least_damping": "closed_loop_damped", "capture_time": "bank_passes_-60_by_2.5s",
                     "peak_surface_rate": "surface_rates_limited",
                     "least_damping_after_failure": "general:closed_loop_damped_after_failure",
                     "least_disk_margin": "general:disk_gain_margin",
                     "least_disk_phase_margin": "general:disk_phase_margin"}
SEARCH_METHODS = ("de", "cma", "sample")
# Limits (refused above them, with the number, before anything is allocated or validated)
MAX_CASES = 1_000_000  # runs in one campaign (grid cells x samples x plants, or a search's budget_runs)
MAX_PARAMETERS = 32  # grid axes + dispersion parameters
SAMPLE_BLOCK = 100_000  # Monte Carlo draws are made this many samples at a time (memory stays bounded)
EAGER_CASES = 200  # cases validated before the first run; the rest as they are generated
EAGER_AXIS_VALUES = 50  # values of one grid axis validated alone (evenly spaced, both ends included)


class CampaignError(ValueError):
    """A campaign file that cannot be run; one line naming the file, the key and what was expected
    (control characters from the document shown escaped, as harness.scenario.ScenarioError does)."""

    def __init__(self, message: str = ""):
        super().__init__(scen.one_line(message))


@dataclass(frozen=True)
class Dispersion:
    """One random parameter: uniform on [low, high], or normal(mean, std) truncated to [low, high]."""

    path: str
    dist: str
    low: float
    high: float
    mean: float = float("nan")
    std: float = float("nan")

    def sample(self, rng: np.random.Generator, n: int) -> np.ndarray:
        if self.dist == "uniform":
            return rng.uniform(self.low, self.high, n)
        from scipy.stats import truncnorm
        a, b = (self.low - self.mean) / self.std, (self.high - self.mean) / self.std
        return truncnorm.rvs(a, b, loc=self.mean, scale=self.std, size=n, random_state=rng)

    @property
    def nominal(self) -> float:
        return self.mean if self.dist == "normal" else 0.5 * (self.low + self.high)


@dataclass(frozen=True)
class Search:
    objective: str  # a criterion id (aliases resolved)
    objective_name: str  # as written
    budget_runs: int
    seed: int
    popsize: int
    refine_fraction: float
    method: str = "de"

    def plan(self, n_params: int) -> tuple[int, int, int]:
        """(population, DE generations after the initial one, runs left for the refinement)."""
        pop = max(self.popsize * n_params, 5)  # scipy's differential_evolution takes at least 5
        de_runs = int(self.budget_runs * (1.0 - self.refine_fraction))
        generations = de_runs // pop - 1
        return pop, generations, self.budget_runs - (generations + 1) * pop


@dataclass(frozen=True)
class Case:
    """One run of a campaign: small and picklable (goes to a Dask worker)."""

    row_id: int
    kind: str  # "nominal", "grid", "dispersion", "search-de", "search-refine"
    plant: str
    scenario_raw: dict
    params: dict  # campaign parameter path -> value (this case's grid and dispersion values)
    digest: str
    modes_every_steps: int
    history_path: str = ""  # where to write the history (Parquet) if kept


@dataclass
class Campaign:
    name: str
    description: str
    source: str
    base_name: str
    base_raw: dict
    plants: tuple[str, ...]
    fixed: dict
    grid: dict  # path -> list of values
    dispersions: list[Dispersion]
    samples: int
    seed: int
    search: Search | None
    modes_every_s: float
    text: str = ""
    claim_set: str | None = None
    design_point: dict = field(default_factory=dict)
    min_pass_rate: float | None = None  # [pytest] min_pass_rate: share of rows that must PASS (pytest plugin)

    @property
    def param_paths(self) -> list[str]:
        return list(self.grid) + [d.path for d in self.dispersions]

    @property
    def modes_every_steps(self) -> int:
        return max(1, int(round(self.modes_every_s / 0.01)))

    def scenario_for(self, params: dict, seed: int | None = None) -> tuple[dict, scen.Scenario]:
        raw = apply_overrides(self.base_raw, {**self.fixed, **params})
        if seed is not None:
            raw["seed"] = int(seed)
        return raw, scen.from_dict(raw, f"{self.source} [{_describe(params)}]")

    def case(self, row_id: int, kind: str, plant: str, params: dict, seed: int | None = None) -> Case:
        """One run. A combination of values that is not a valid scenario (possible only beyond the
        EAGER_CASES checked when the file was loaded) is still a case: its worker refuses the
        scenario and its row is an error saying why (its digest is that of the changed dict)."""
        raw = apply_overrides(self.base_raw, {**self.fixed, **params})
        if seed is not None:
            raw["seed"] = int(seed)
        try:
            digest = case_digest(scen.from_dict(raw, f"{self.source} [{_describe(params)}]"), plant,
                                 self.modes_every_steps)
        except scen.ScenarioError:
            key = json.dumps(["not a valid scenario", raw, plant, self.modes_every_steps], sort_keys=True, default=str)
            digest = hashlib.sha256(key.encode()).hexdigest()
        return Case(row_id, kind, plant, raw, dict(params), digest, self.modes_every_steps)

    @property
    def n_cases(self) -> int:
        """How many runs the campaign flies (a search: its budget), without generating them."""
        if self.search:
            return self.search.budget_runs
        return math.prod(len(v) for v in self.grid.values()) * max(1, self.samples) * len(self.plants)

    def _samples(self):
        """(dispersion values, scenario seed) per Monte Carlo sample, drawn SAMPLE_BLOCK samples at a
        time from a generator seeded with ``seed`` (each block: every parameter's draws in turn, then
        the block's scenario seeds), so the memory is bounded whatever ``samples`` is. The same file
        gives the same samples; a campaign of at most SAMPLE_BLOCK samples draws them in one block."""
        if not self.dispersions:
            yield {}, None
            return
        rng = np.random.default_rng(self.seed)
        for start in range(0, self.samples, SAMPLE_BLOCK):
            n = min(SAMPLE_BLOCK, self.samples - start)
            draws = {d.path: d.sample(rng, n) for d in self.dispersions}
            seeds = rng.integers(0, 2**31 - 1, n)
            for i in range(n):
                yield {p: float(v[i]) for p, v in draws.items()}, int(seeds[i])

    def iter_cases(self):
        """Every case of a grid / Monte Carlo campaign, generated as they are asked for (a search
        makes its own as it goes): a campaign of a million runs starts flying at once. Raises
        ScenarioError for a combination of values that is not a valid scenario."""
        if self.search:
            return
        kind = "dispersion" if self.dispersions else ("grid" if self.grid else "nominal")
        row_id = 0
        for combo in itertools.product(*self.grid.values()):
            cell = dict(zip(self.grid, combo))
            for sample, seed in self._samples():
                for plant in self.plants:
                    yield self.case(row_id, kind, plant, {**cell, **sample}, seed)
                    row_id += 1

    def cases(self) -> list[Case]:
        """Every case as a list (small campaigns and tests; runs use iter_cases)."""
        return list(self.iter_cases())

    def spec_dict(self) -> dict:
        """What campaign.json records about the campaign (the report reads it)."""
        return {"name": self.name, "description": self.description, "source": self.source, "base": self.base_name,
                "base_scenario": self.base_raw, "plants": list(self.plants), "set": self.fixed, "grid": self.grid,
                "dispersions": [d.__dict__ for d in self.dispersions], "samples": self.samples, "seed": self.seed,
                "search": self.search.__dict__ if self.search else None, "modes_every_s": self.modes_every_s,
                "claims": self.claim_set, "design_point": self.design_point, "parameters": self.param_paths}


def _describe(params: dict) -> str:
    return ", ".join(f"{k}={v:.6g}" if isinstance(v, float) else f"{k}={v}" for k, v in params.items())


def case_digest(s: scen.Scenario, plant: str, modes_every_steps: int) -> str:
    """The row's identity: the scenario as flown (harness.run.scenario_digest), the plant and the
    analysis interval. Resume skips a case whose digest is already in the table."""
    from harness.run import scenario_digest
    key = json.dumps([scenario_digest(s), plant, modes_every_steps])
    return hashlib.sha256(key.encode()).hexdigest()


_TOKEN = re.compile(r"([A-Za-z_][A-Za-z0-9_]*)((?:\[\d+\])*)")


def parse_path(path: str) -> list:
    """``failures[0].fraction`` -> ["failures", 0, "fraction"]; ValueError if malformed."""
    out = []
    for part in path.split("."):
        m = _TOKEN.fullmatch(part)
        if not m:
            raise ValueError(f"malformed parameter path {path!r} (expected names and [index], e.g. failures[0].t_s)")
        out.append(m.group(1))
        out.extend(int(i) for i in re.findall(r"\[(\d+)\]", m.group(2)))
    return out


def apply_overrides(raw: dict, overrides: dict) -> dict:
    """A deep copy of ``raw`` with each dotted path set. A missing table on the way is created (the
    scenario's validation then says whether it exists); a list index must exist. KeyError/IndexError
    name the path that cannot be set."""
    out = copy.deepcopy(raw)
    for path, value in overrides.items():
        keys = parse_path(path)
        node = out
        for i, k in enumerate(keys[:-1]):
            if isinstance(k, int):
                if not isinstance(node, list) or k >= len(node):
                    raise IndexError(f"{path}: the base scenario has no element [{k}] there")
                node = node[k]
            else:
                if not isinstance(node, dict):
                    raise KeyError(f"{path}: {k!r} is not inside a table")
                if k not in node:
                    node[k] = [] if isinstance(keys[i + 1], int) else {}
                node = node[k]
        last = keys[-1]
        if isinstance(last, int):
            if not isinstance(node, list) or last >= len(node):
                raise IndexError(f"{path}: the base scenario has no element [{last}] there")
        elif not isinstance(node, dict):
            raise KeyError(f"{path}: {last!r} is not inside a table")
        if path == "condition.load_factor_g" or path == "condition.bank_deg":
            node.pop("bank_deg" if last == "load_factor_g" else "load_factor_g", None)  # one of the two
        node[last] = value
    return out


def _fail(src: str, key: str, what: str):
    raise CampaignError(f"{src}: {key}: {what}")


def _expect(cond: bool, src: str, key: str, what: str) -> None:
    if not cond:
        _fail(src, key, what)


def _num(v, src, key) -> float:
    _expect(isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v), src, key,
            f"expected a number, got {v!r}")
    return float(v)


def _int(v, src, key) -> int:
    _expect(isinstance(v, int) and not isinstance(v, bool), src, key, f"expected an integer, got {v!r}")
    return v


def _flatten(table: dict, is_leaf, prefix: str = "") -> dict:
    """Nested TOML tables -> dotted paths, stopping at leaves (``is_leaf(value)``)."""
    out = {}
    for k, v in table.items():
        path = f"{prefix}{k}"
        if isinstance(v, dict) and not is_leaf(v):
            out.update(_flatten(v, is_leaf, path + "."))
        else:
            out[path] = v
    return out


def _check_keys(table: dict, allowed: set, src: str, where: str) -> None:
    unknown = sorted(set(table) - allowed)
    _expect(not unknown, src, f"{where}{unknown[0] if unknown else ''}",
            f"unknown key; expected one of {', '.join(sorted(allowed))}")


def _try_scenario(base_raw: dict, overrides: dict, src: str, key: str, what: str) -> scen.Scenario:
    try:
        return scen.from_dict(apply_overrides(base_raw, overrides), "<campaign case>")
    except ValueError as exc:  # parse_path, KeyError/IndexError are LookupError: caught below
        msg = str(exc).replace("<campaign case>: ", "")
        _fail(src, key, f"{what} is not a valid scenario: {msg}")
    except LookupError as exc:
        _fail(src, key, f"cannot be set on the base scenario: {exc.args[0]}")


def _grid_axis(v, src: str, key: str):
    """A grid axis as written: ``(start, stop, num)`` for a range, or the list of values; its
    length is known before any value is made (MAX_CASES)."""
    if isinstance(v, dict):
        _check_keys(v, {"start", "stop", "num"}, src, key + ".")
        _expect({"start", "stop", "num"} <= set(v), src, key, "a range needs start, stop and num")
        num = _int(v["num"], src, key + ".num")
        _expect(1 <= num <= MAX_CASES, src, key + ".num", f"must be in [1, {MAX_CASES:,}], got {num:,}")
        return _num(v["start"], src, key + ".start"), _num(v["stop"], src, key + ".stop"), num
    _expect(isinstance(v, list), src, key, "expected a list of values or {start, stop, num}")
    _expect(len(v) > 0, src, key, "empty grid axis: give at least one value")
    _expect(all(isinstance(x, (int, float, str, bool)) for x in v), src, key, "values must be numbers, strings or booleans")
    _expect(all(math.isfinite(x) for x in v if isinstance(x, float)), src, key, "values must be finite numbers")
    return v


def _axis_len(axis) -> int:
    return axis[2] if isinstance(axis, tuple) else len(axis)


def _axis_values(axis) -> list:
    if isinstance(axis, tuple):
        start, stop, num = axis
        return [round(float(x), 12) for x in np.linspace(start, stop, num)]
    return [float(x) if isinstance(x, int) and not isinstance(x, bool) else x for x in axis]


def _spread(values: list, n: int) -> list:
    """At most n of the values, evenly spaced, the first and the last included."""
    if len(values) <= n:
        return values
    return [values[int(i)] for i in np.unique(np.linspace(0, len(values) - 1, n).round().astype(int))]


def from_dict(data: dict, src: str, text: str = "") -> Campaign:
    """Build and validate a campaign. The sizes (grid axes, samples, budget, parameters, runs) are
    checked against the limits first, before any value is made; then each grid axis's values (at
    most EAGER_AXIS_VALUES of each, evenly spaced, both ends) and each dispersion's bounds are
    validated alone, and the first EAGER_CASES cases (all of a small campaign) as they will be
    flown. Raises CampaignError."""
    _expect(isinstance(data, dict), src, "", "expected a TOML table")
    _check_keys(data, {"name", "description", "base", "plants", "modes_every_s", "set", "grid", "dispersions",
                       "search", "pytest"}, src, "")
    try:
        scen.check_name(data.get("name"), src)
    except scen.ScenarioError as exc:
        raise CampaignError(str(exc)) from None
    min_pass_rate = _pytest_table(data.get("pytest", {}), src)
    _expect("base" in data, src, "base", "missing: name the base scenario (built-in or file)")
    base_name = data["base"]
    _expect(isinstance(base_name, str), src, "base", "expected a scenario name or path")
    base_path = base_name if base_name in scen.builtin_names() else str((Path(src).parent / base_name))
    try:
        base = scen.resolve(base_path)
    except scen.ScenarioError as exc:
        _fail(src, "base", f"{exc}")
    base_raw = scen.to_raw(base)
    plants = data.get("plants", list(base.plants))
    _expect(isinstance(plants, list) and plants and all(isinstance(p, str) and p in scen.PLANTS for p in plants) and
            len(set(plants)) == len(plants), src, "plants", f"expected a non-empty list drawn from {', '.join(scen.PLANTS)}")
    modes_every_s = _num(data.get("modes_every_s", 0.1), src, "modes_every_s")
    _expect(0.01 <= modes_every_s <= 60.0 and abs(modes_every_s / 0.01 - round(modes_every_s / 0.01)) < 1e-9, src,
            "modes_every_s", f"expected a multiple of the 0.01 s step in [0.01, 60] s, got {modes_every_s}")
    desc = data.get("description", "")
    _expect(isinstance(desc, str), src, "description", "expected a string")

    # ---- the shape of the campaign: sizes checked before any value is made or validated
    fixed_raw = data.get("set", {})
    _expect(isinstance(fixed_raw, dict), src, "set", "expected a table of parameter = value")
    fixed = _flatten(fixed_raw, lambda v: False)
    for path in fixed:
        _path_ok(path, src, f"set.{path}")
    grid_raw = data.get("grid", {})
    _expect(isinstance(grid_raw, dict), src, "grid", "expected a table of parameter = [values]")
    axes = {}
    for path, v in _flatten(grid_raw, lambda t: {"start", "stop", "num"} & set(t) != set()).items():
        key = f"grid.{path}"
        _path_ok(path, src, key)
        _expect(path not in fixed, src, key, "also fixed in [set]; give it in one place")
        axes[path] = _grid_axis(v, src, key)
    if "grid" in data:
        _expect(bool(axes), src, "grid", "empty grid: give at least one axis")
    disp_raw = data.get("dispersions")
    dispersions, samples, seed = [], 0, 0
    if disp_raw is not None:
        _expect(isinstance(disp_raw, dict), src, "dispersions", "expected a table")
        _check_keys(disp_raw, {"samples", "seed", "parameters"}, src, "dispersions.")
        seed = _int(disp_raw.get("seed", 0), src, "dispersions.seed")
        _expect(0 <= seed < 2**63, src, "dispersions.seed", f"must be in [0, 2**63), got {seed}")
        params = disp_raw.get("parameters", {})
        _expect(isinstance(params, dict), src, "dispersions.parameters", "expected a table")
        params = _flatten(params, lambda t: "dist" in t)
        _expect(bool(params), src, "dispersions.parameters", "no parameters: give at least one")
        for path, spec in params.items():
            key = f"dispersions.parameters.{path}"
            _path_ok(path, src, key)
            _expect(path not in fixed and path not in axes, src, key, "also in [set] or [grid]; give it in one place")
            dispersions.append(_dispersion(path, spec, src, key))
        if "search" not in data:
            _expect("samples" in disp_raw, src, "dispersions.samples", "missing: how many Monte Carlo samples (N > 0)")
            samples = _int(disp_raw["samples"], src, "dispersions.samples")
            _expect(0 < samples <= MAX_CASES, src, "dispersions.samples", f"must be in [1, {MAX_CASES:,}], got {samples:,}")
        else:
            _expect("samples" not in disp_raw, src, "dispersions.samples",
                    "not with [search]: a search spends search.budget_runs")
    n_params = len(axes) + len(dispersions)
    _expect(n_params <= MAX_PARAMETERS, src, "grid" if axes else "dispersions.parameters",
            f"{n_params} parameters; at most {MAX_PARAMETERS} (grid axes and dispersions) are accepted")
    sizes = [_axis_len(a) for a in axes.values()] + ([samples] if samples else []) + [len(plants)]
    n_cases = math.prod(sizes)
    _expect(n_cases <= MAX_CASES, src, "grid" if axes else "dispersions.samples",
            f"{n_cases:,} runs ({' x '.join(f'{n:,}' for n in sizes)}) is more than the {MAX_CASES:,} a campaign accepts")

    # ---- the values, each checked as a scenario
    base_fixed = _try_scenario(base_raw, fixed, src, "set", "the base scenario with these values")
    grid = {}
    for path, axis in axes.items():
        grid[path] = _axis_values(axis)
        for value in _spread(grid[path], EAGER_AXIS_VALUES):
            _try_scenario(base_raw, {**fixed, path: value}, src, f"grid.{path}", f"value {value!r}")
    for d in dispersions:
        for value in (d.low, d.high):
            _try_scenario(base_raw, {**fixed, d.path: value}, src, f"dispersions.parameters.{d.path}",
                          f"bound {value:g}")
    search = None
    if "search" in data:
        search = _search(data["search"], src, base_fixed, len(dispersions))
        _expect(bool(dispersions), src, "search", "a search needs [dispersions.parameters] (its box)")
        _expect(not grid, src, "search", "a search runs over the dispersion box only, not with [grid]")
        _expect(len(plants) == 1, src, "plants", "a search flies one plant: give plants = [\"truth\"] or [\"jsbsim\"]")
    c = Campaign(name=data["name"], description=desc, source=src, base_name=base_name, base_raw=base_raw,
                 plants=tuple(plants), fixed=fixed, grid=grid, dispersions=dispersions, samples=samples, seed=seed,
                 search=search, modes_every_s=modes_every_s, text=text, claim_set=base_fixed.claims,
                 design_point={"altitude_ft": base.condition.altitude_ft, "mach": base.condition.mach},
                 min_pass_rate=min_pass_rate)
    for case in itertools.islice(c.iter_cases(), EAGER_CASES):  # every combination of a small campaign
        try:
            scen.from_dict(case.scenario_raw, "<campaign case>")
        except scen.ScenarioError as exc:
            msg = str(exc).replace("<campaign case>: ", "")
            _fail(src, "grid" if grid else "dispersions", f"row {case.row_id} ({_describe(case.params)}) is not a "
                  f"valid scenario: {msg}")
    return c


def _pytest_table(raw, src: str) -> float | None:
    """``[pytest] min_pass_rate``: the share of rows that must PASS for the campaign's test to pass."""
    _expect(isinstance(raw, dict), src, "pytest", "expected a table like [pytest] min_pass_rate = 0.95")
    _check_keys(raw, {"min_pass_rate"}, src, "pytest.")
    if "min_pass_rate" not in raw:
        return None
    rate = _num(raw["min_pass_rate"], src, "pytest.min_pass_rate")
    _expect(0.0 <= rate <= 1.0, src, "pytest.min_pass_rate", f"expected a share of the rows in [0, 1], got {rate:g}")
    return rate


def _path_ok(path: str, src: str, key: str) -> None:
    try:
        parse_path(path)
    except ValueError as exc:
        _fail(src, key, str(exc))


def _dispersion(path: str, spec, src: str, key: str) -> Dispersion:
    _expect(isinstance(spec, dict) and "dist" in spec, src, key,
            "expected {dist = \"uniform\", low, high} or {dist = \"normal\", mean, std, low, high}")
    dist = spec["dist"]
    _expect(isinstance(dist, str) and dist in DISTRIBUTIONS, src, key + ".dist", f"expected one of {', '.join(DISTRIBUTIONS)}, got {dist!r}")
    _check_keys(spec, DISTRIBUTIONS[dist] | {"dist"}, src, key + ".")
    missing = sorted(DISTRIBUTIONS[dist] - set(spec))
    _expect(not missing, src, f"{key}.{missing[0] if missing else ''}", f"missing ({dist} needs "
            f"{', '.join(sorted(DISTRIBUTIONS[dist]))}; a normal is truncated to [low, high])")
    vals = {k: _num(spec[k], src, f"{key}.{k}") for k in DISTRIBUTIONS[dist]}
    _expect(vals["low"] < vals["high"], src, key, f"bounds reversed or empty: low {vals['low']:g} >= high {vals['high']:g}")
    if dist == "normal":
        _expect(vals["std"] > 0, src, key + ".std", f"must be > 0, got {vals['std']:g}")
        _expect(vals["low"] <= vals["mean"] <= vals["high"], src, key + ".mean", "must lie within [low, high]")
    return Dispersion(path, dist, **vals)


def _search(raw, src: str, base: scen.Scenario, n_params: int) -> Search:
    _expect(isinstance(raw, dict), src, "search", "expected a table")
    _check_keys(raw, {"objective", "budget_runs", "seed", "popsize", "refine_fraction", "method"}, src, "search.")
    _expect("objective" in raw and isinstance(raw["objective"], str), src, "search.objective",
            f"missing: name a margin ({', '.join(OBJECTIVE_ALIASES)} or a criterion id)")
    name = raw["objective"]
    crit = OBJECTIVE_ALIASES.get(name, name)
    known = criterion_ids(base.claims)
    from harness.criteria import base_id
    _expect(crit in known or base_id(crit) in known, src, "search.objective",
            f"unknown margin {name!r}; expected one of {', '.join(list(OBJECTIVE_ALIASES) + sorted(known))}")
    _expect("budget_runs" in raw, src, "search.budget_runs", "missing: the number of runs the search may spend")
    budget = _int(raw["budget_runs"], src, "search.budget_runs")
    _expect(budget <= MAX_CASES, src, "search.budget_runs", f"must be at most {MAX_CASES:,}, got {budget:,}")
    popsize = _int(raw.get("popsize", 5), src, "search.popsize")
    _expect(popsize >= 2, src, "search.popsize", f"must be >= 2, got {popsize}")
    refine = _num(raw.get("refine_fraction", 0.2), src, "search.refine_fraction")
    _expect(0.0 <= refine < 1.0, src, "search.refine_fraction", f"must be in [0, 1), got {refine}")
    _expect(popsize <= 1000, src, "search.popsize", f"must be at most 1000, got {popsize}")
    search_seed = _int(raw.get("seed", 0), src, "search.seed")
    _expect(0 <= search_seed < 2**32, src, "search.seed", f"must be in [0, 2**32), got {search_seed}")
    method = raw.get("method", "de")
    _expect(method in SEARCH_METHODS, src, "search.method", f"expected one of {', '.join(SEARCH_METHODS)}, got {method!r}")
    s = Search(crit, name, budget, search_seed, popsize, refine, method)
    if n_params and method != "de":
        first = cma_population(popsize, n_params) if method == "cma" else 2
        need = int(math.ceil(first / (1.0 - refine)))
        _expect(budget - int(round(budget * refine)) >= first, src, "search.budget_runs",
                f"{budget} runs is too small for the search: its global phase needs at least {first} runs "
                f"(one {method} batch) beside the refinement's share; give >= {need}")
    elif n_params:
        pop, gens, left = s.plan(n_params)
        need = int(math.ceil(2 * pop / (1.0 - refine)))
        _expect(gens >= 1 and (refine == 0.0 or left >= n_params + 1), src, "search.budget_runs",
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


def load(path: str | Path) -> Campaign:
    """Read a campaign file within the scenario loader's limits (harness.scenario.read_toml: size,
    UTF-8, nesting) and validate it (from_dict). Raises CampaignError naming the file."""
    try:
        text, data = scen.read_toml(path, "a campaign")
    except scen.ScenarioError as exc:
        raise CampaignError(str(exc)) from None
    return from_dict(data, str(path), text)


def builtin_names() -> list[str]:
    return sorted(p.stem for p in BUILTIN_DIR.glob("*.toml"))


def resolve(name_or_path: str) -> Campaign:
    if name_or_path in builtin_names():
        return load(BUILTIN_DIR / f"{name_or_path}.toml")
    p = Path(name_or_path)
    if p.suffix == ".toml" or p.exists():
        return load(p)
    raise CampaignError(f"{name_or_path}: no such built-in campaign ({', '.join(builtin_names())}) or file")
