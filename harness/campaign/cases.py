"""A campaign and its cases: the data a campaign file becomes (harness.campaign.spec reads the file).

``Campaign`` holds the base scenario, the fixed changes, the grid axes' values, the dispersions and
the search; it makes the cases (``Campaign.iter_cases``: as the engine asks for them, so a campaign of
a million runs starts at once) and Monte Carlo samples (SAMPLE_BLOCK at a time, memory bounded).
A ``Case`` is one run: small and picklable (it goes to a Dask worker). Parameters are dotted paths
into the scenario's TOML-shaped dict (``parse_path``, ``apply_overrides``).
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

SAMPLE_BLOCK = 100_000  # Monte Carlo draws are made this many samples at a time (memory stays bounded)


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
    scenario_file: str = ""  # the base scenario's file (absolute; "" for a built-in): a python: law beside it
    margins: bool = True  # the disk margins computed in the modes rows (the campaign file's margins)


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
    margins: bool = True  # margins = false: the frozen-time disk margins not computed (NOT EVALUATED)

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
        return raw, scen.from_dict(raw, f"{self.source} [{describe(params)}]")

    def case(self, row_id: int, kind: str, plant: str, params: dict, seed: int | None = None) -> Case:
        """One run. A combination of values that is not a valid scenario (possible only beyond the
        EAGER_CASES checked when the file was loaded) is still a case: its worker refuses the
        scenario and its row is an error saying why (its digest is that of the changed dict)."""
        raw = apply_overrides(self.base_raw, {**self.fixed, **params})
        if seed is not None:
            raw["seed"] = int(seed)
        try:
            digest = case_digest(scen.from_dict(raw, f"{self.source} [{describe(params)}]"), plant,
                                 self.modes_every_steps, self.margins)
        except scen.ScenarioError:
            key = json.dumps(["not a valid scenario", raw, plant, self.modes_every_steps], sort_keys=True, default=str)
            digest = hashlib.sha256(key.encode()).hexdigest()
        return Case(row_id, kind, plant, raw, dict(params), digest, self.modes_every_steps,
                    scenario_file=self.base_file, margins=self.margins)

    @property
    def base_file(self) -> str:
        """The base scenario's file, absolute ("" for a built-in): a worker finds a python: law
        beside it, as ``vvroll fly FILE`` does (harness.laws)."""
        if self.base_name in scen.builtin_names():
            return ""
        return str((Path(self.source).parent / self.base_name).resolve())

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
                "claims": self.claim_set, "design_point": self.design_point, "parameters": self.param_paths,
                # only when off, so the spec hash (resume) of every campaign written before the key is unchanged
                **({} if self.margins else {"margins": False})}


def describe(params: dict) -> str:
    return ", ".join(f"{k}={v:.6g}" if isinstance(v, float) else f"{k}={v}" for k, v in params.items())


def case_digest(s: scen.Scenario, plant: str, modes_every_steps: int, margins: bool = True) -> str:
    """The row's identity: the scenario as flown (harness.run_identity.scenario_digest), the plant, the
    analysis interval and whether the margins are computed (only when not: the digests of rows
    written before the option are unchanged). Resume skips a case whose digest is in the table."""
    from harness.run_identity import scenario_digest
    key = json.dumps([scenario_digest(s), plant, modes_every_steps] + ([] if margins else ["no disk margins"]))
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
