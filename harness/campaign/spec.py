"""Campaign files: a base scenario flown many times with some of its fields changed.

A campaign TOML looks like::

    name = "envelope"
    description = "..."
    base = "vv-roll-rudder-failure"        # built-in scenario, or a scenario file (relative to this file)
    plants = ["truth", "jsbsim"]           # optional: default the base scenario's plants; each case on each
    modes_every_s = 0.1                    # optional: frozen-time analysis interval (s), default as `fly`: 0.1
    margins = true                         # optional: false skips the disk margins in that analysis (their
                                           # verdicts NOT EVALUATED, saying so): ~1/3 of a run's CPU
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

import itertools
import json
import math
from pathlib import Path

from harness import laws
from harness import scenario as scen
from harness.campaign.cases import Campaign, apply_overrides, describe
from harness.campaign.tables import (MAX_CASES, CampaignError, axis_len, axis_values, check_keys, dispersion_table,
                                     expect, fail, flatten, grid_axis, integer, number, path_ok, pytest_table,
                                     search_table, spread)
from harness.law_needs import MARGINS as MARGIN_CRITERIA

BUILTIN_DIR = Path(__file__).parent / "builtin"
# Limits (refused above them, with the number, before anything is allocated or validated); MAX_CASES is
# harness.campaign.tables's, SAMPLE_BLOCK harness.campaign.cases's
MAX_PARAMETERS = 32  # grid axes + dispersion parameters
EAGER_CASES = 200  # cases validated before the first run; the rest as they are generated
EAGER_AXIS_VALUES = 50  # values of one grid axis validated alone (evenly spaced, both ends included)


def _try_scenario(base_raw: dict, overrides: dict, src: str, key: str, what: str) -> scen.Scenario:
    try:
        return scen.from_dict(apply_overrides(base_raw, overrides), "<campaign case>")
    except ValueError as exc:  # parse_path, KeyError/IndexError are LookupError: caught below
        msg = str(exc).replace("<campaign case>: ", "")
        fail(src, key, f"{what} is not a valid scenario: {msg}")
    except LookupError as exc:
        fail(src, key, f"cannot be set on the base scenario: {exc.args[0]}")


def from_dict(data: dict, src: str, text: str = "") -> Campaign:
    """Build and validate a campaign. The sizes (grid axes, samples, budget, parameters, runs) are
    checked against the limits first, before any value is made; then each grid axis's values (at
    most EAGER_AXIS_VALUES of each, evenly spaced, both ends) and each dispersion's bounds are
    validated alone, and the first EAGER_CASES cases (all of a small campaign) as they will be
    flown. Raises CampaignError."""
    expect(isinstance(data, dict), src, "", "expected a TOML table")
    check_keys(data, {"name", "description", "base", "plants", "modes_every_s", "margins", "set", "grid",
                      "dispersions", "search", "pytest"}, src, "")
    try:
        scen.check_name(data.get("name"), src)
    except scen.ScenarioError as exc:
        raise CampaignError(str(exc)) from None
    min_pass_rate = pytest_table(data.get("pytest", {}), src)
    expect("base" in data, src, "base", "missing: name the base scenario (built-in or file)")
    base_name = data["base"]
    expect(isinstance(base_name, str), src, "base", "expected a scenario name or path")
    base_path = base_name if base_name in scen.builtin_names() else str((Path(src).parent / base_name))
    try:
        base = scen.resolve(base_path)
    except scen.ScenarioError as exc:
        fail(src, "base", f"{exc}")
    base_raw = scen.to_raw(base)
    plants = data.get("plants", list(base.plants))
    expect(isinstance(plants, list) and plants and all(isinstance(p, str) and p in scen.PLANTS for p in plants) and
            len(set(plants)) == len(plants), src, "plants", f"expected a non-empty list drawn from {', '.join(scen.PLANTS)}")
    modes_every_s = number(data.get("modes_every_s", 0.1), src, "modes_every_s")
    expect(0.01 <= modes_every_s <= 60.0 and abs(modes_every_s / 0.01 - round(modes_every_s / 0.01)) < 1e-9, src,
            "modes_every_s", f"expected a multiple of the 0.01 s step in [0.01, 60] s, got {modes_every_s}")
    margins = data.get("margins", True)
    expect(isinstance(margins, bool), src, "margins", f"expected true or false, got {margins!r}")
    desc = data.get("description", "")
    expect(isinstance(desc, str), src, "description", "expected a string")

    # ---- the shape of the campaign: sizes checked before any value is made or validated
    fixed_raw = data.get("set", {})
    expect(isinstance(fixed_raw, dict), src, "set", "expected a table of parameter = value")
    fixed = flatten(fixed_raw, lambda v: False)
    for path in fixed:
        path_ok(path, src, f"set.{path}")
    grid_raw = data.get("grid", {})
    expect(isinstance(grid_raw, dict), src, "grid", "expected a table of parameter = [values]")
    axes = {}
    for path, v in flatten(grid_raw, lambda t: {"start", "stop", "num"} & set(t) != set()).items():
        key = f"grid.{path}"
        path_ok(path, src, key)
        expect(path not in fixed, src, key, "also fixed in [set]; give it in one place")
        axes[path] = grid_axis(v, src, key)
    if "grid" in data:
        expect(bool(axes), src, "grid", "empty grid: give at least one axis")
    disp_raw = data.get("dispersions")
    dispersions, samples, seed = [], 0, 0
    if disp_raw is not None:
        expect(isinstance(disp_raw, dict), src, "dispersions", "expected a table")
        check_keys(disp_raw, {"samples", "seed", "parameters"}, src, "dispersions.")
        seed = integer(disp_raw.get("seed", 0), src, "dispersions.seed")
        expect(0 <= seed < 2**63, src, "dispersions.seed", f"must be in [0, 2**63), got {seed}")
        params = disp_raw.get("parameters", {})
        expect(isinstance(params, dict), src, "dispersions.parameters", "expected a table")
        params = flatten(params, lambda t: "dist" in t)
        expect(bool(params), src, "dispersions.parameters", "no parameters: give at least one")
        for path, spec in params.items():
            key = f"dispersions.parameters.{path}"
            path_ok(path, src, key)
            expect(path not in fixed and path not in axes, src, key, "also in [set] or [grid]; give it in one place")
            dispersions.append(dispersion_table(path, spec, src, key))
        if "search" not in data:
            expect("samples" in disp_raw, src, "dispersions.samples", "missing: how many Monte Carlo samples (N > 0)")
            samples = integer(disp_raw["samples"], src, "dispersions.samples")
            expect(0 < samples <= MAX_CASES, src, "dispersions.samples", f"must be in [1, {MAX_CASES:,}], got {samples:,}")
        else:
            expect("samples" not in disp_raw, src, "dispersions.samples",
                    "not with [search]: a search spends search.budget_runs")
    n_params = len(axes) + len(dispersions)
    expect(n_params <= MAX_PARAMETERS, src, "grid" if axes else "dispersions.parameters",
            f"{n_params} parameters; at most {MAX_PARAMETERS} (grid axes and dispersions) are accepted")
    sizes = [axis_len(a) for a in axes.values()] + ([samples] if samples else []) + [len(plants)]
    n_cases = math.prod(sizes)
    expect(n_cases <= MAX_CASES, src, "grid" if axes else "dispersions.samples",
            f"{n_cases:,} runs ({' x '.join(f'{n:,}' for n in sizes)}) is more than the {MAX_CASES:,} a campaign accepts")

    # ---- the values, each checked as a scenario
    base_fixed = _try_scenario(base_raw, fixed, src, "set", "the base scenario with these values")
    grid = {}
    for path, axis in axes.items():
        grid[path] = axis_values(axis)
        for value in spread(grid[path], EAGER_AXIS_VALUES):
            _try_scenario(base_raw, {**fixed, path: value}, src, f"grid.{path}", f"value {value!r}")
    for d in dispersions:
        for value in (d.low, d.high):
            _try_scenario(base_raw, {**fixed, d.path: value}, src, f"dispersions.parameters.{d.path}",
                          f"bound {value:g}")
    search = None
    if "search" in data:
        search = search_table(data["search"], src, base_fixed, len(dispersions))
        expect(margins or search.objective.removeprefix("general:") not in MARGIN_CRITERIA, src, "margins",
               f"false, but the search's objective {search.objective_name!r} is a disk margin")
        expect(bool(dispersions), src, "search", "a search needs [dispersions.parameters] (its box)")
        expect(not grid, src, "search", "a search runs over the dispersion box only, not with [grid]")
        expect(len(plants) == 1, src, "plants", "a search flies one plant: give plants = [\"truth\"] or [\"jsbsim\"]")
    c = Campaign(name=data["name"], description=desc, source=src, base_name=base_name, base_raw=base_raw,
                 plants=tuple(plants), fixed=fixed, grid=grid, dispersions=dispersions, samples=samples, seed=seed,
                 search=search, modes_every_s=modes_every_s, text=text, claim_set=base_fixed.claims,
                 design_point={"altitude_ft": base.condition.altitude_ft, "mach": base.condition.mach},
                 min_pass_rate=min_pass_rate, margins=margins)
    checked_laws = set()
    for case in itertools.islice(c.iter_cases(), EAGER_CASES):  # every combination of a small campaign
        try:
            s = scen.from_dict(case.scenario_raw, case.scenario_file or "<campaign case>")
            law = (s.controller.law, json.dumps(s.controller.params, sort_keys=True, default=str),
                   s.controller.failure_knowledge)
            if law not in checked_laws:  # a law that cannot be built is refused before anything flies
                checked_laws.add(law)
                laws.check(s)
        except scen.ScenarioError as exc:
            msg = str(exc).replace(f"{case.scenario_file or '<campaign case>'}: ", "")
            fail(src, "grid" if grid else "dispersions", f"row {case.row_id} ({describe(case.params)}) is not a "
                  f"valid scenario: {msg}")
    return c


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
