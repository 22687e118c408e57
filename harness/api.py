"""The Python API: ``from harness import fly, load_run`` (notebooks, users' own pytest files).

    fly(scenario_or_path, plant="truth", out=None, force=False, strict=False, **overrides) -> Result
        scenario_or_path: a built-in name, a TOML path, or a harness.scenario.Scenario.
        plant: "truth", "jsbsim", or "both" (then a dict {plant: Result}).
        out: a folder (runs go to out/<plant>, as with `vvroll fly --out`), or None: nothing is
             written, the Result is the run's record judged in memory (Result.path is then None).
        force: replace the runs already in ``out`` (`--force`; without it such a folder raises
             harness.rundir.OutputError, as the CLI refuses it).
        strict: raise GatingFailure (an AssertionError, so a test fails) when a run does not complete
             or a gating verdict fails (`--strict`), after every plant has flown; its text lists
             every gating FAIL with measured value, threshold, unit and note, and the run folder.
        overrides (each re-validated, bad values raise ScenarioError naming the key; the same
             settings as `vvroll fly`'s flags, and the label reads the same):
             mach, altitude_ft, bank_deg, load_factor_g (the trim condition); duration_s; seed;
             limiter (bool; --no-limiter); terminal_cost ("none" | "dare"); failure_knowledge
             ("switch" | "never" | "identified" | "delayed:S"); estimator ("least_squares" |
             "filter_error", the on-line estimator of "identified"); law ("rh-lq" | "lqr" |
             "python:package.module:ClassName", harness.laws; a law that cannot be built raises
             harness.laws.LawLoadError, a ScenarioError) with law_params={...} (its
             [controller.params]); linearization ("pointwise" | "frozen-jacobian" | "frozen", the
             paper's law's design model); failure="rudder=0.5@1.0" or
             failures=[...] (such strings or {surface, fraction, t_s} tables; added to the
             scenario's); weights={...} (controller.settings.Weights fields, merged into its
             [controller.weights]); criteria={...} (merged into its [criteria] table);
             label (default: the scenario name plus the overrides, e.g. alpha-pulse+mach=0.6).
        An unknown keyword raises ScenarioError with the list of known ones.
    load_run(path) -> Result: a run folder read back.

Bad arguments raise the project's own errors, one line naming the argument: ArgumentError (a
ScenarioError that is also a TypeError) for a wrong type, with the type expected; ScenarioError
for a value the scenario refuses, and for what the command line refuses too (bank_deg with
load_factor_g: the turn is trimmed at one of them). load_run of a damaged or foreign folder raises
harness.reader.RunFolderError naming the file and what is wrong (NotARunFolder without run.json).

A Result holds the history (pandas DataFrame, columns in docs/data-dictionary.md), the frozen-time
modes, the paper's ``claims`` and the general ``criteria`` as harness.metrics.ClaimResult
(measured value, unit, threshold, verdict, group, gating, note), ``trim`` (run.json's dict),
``status`` and ``message``; ``passed`` is True when the run completed and no gating verdict failed.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field, fields
from pathlib import Path

import pandas as pd

from harness import scenario as scen
from harness.metrics import ClaimResult
from harness.targets import Target

CONDITION_KEYS = ("mach", "altitude_ft", "bank_deg", "load_factor_g")
OVERRIDES = CONDITION_KEYS + ("duration_s", "seed", "limiter", "terminal_cost", "failure_knowledge", "estimator",
                              "law", "law_params", "linearization", "failure", "failures", "weights", "criteria",
                              "label")
FLY_KEYWORDS = ("plant", "out", "force", "strict")  # fly()'s own, beside the overrides
_CLAIM_FIELDS = {f.name for f in fields(ClaimResult)}
# override -> (types accepted, as the error says them); numbers and flags are re-validated by the loader
_TYPES = {**{k: ((int, float), "a number") for k in CONDITION_KEYS + ("duration_s",)},
          "seed": ((int,), "a whole number >= 0"), "limiter": ((bool,), "True or False"),
          "failure_knowledge": ((str,), "a string: switch, never, identified or delayed:SECONDS"),
          "failure": ((str, dict), "a string SURFACE=FRACTION@T_S or a dict {surface, fraction, t_s}"),
          "failures": ((list, tuple), "a list of SURFACE=FRACTION@T_S strings or {surface, fraction, t_s} dicts"),
          "criteria": ((dict,), "a dict like {'target_bank_deg': 60.0}"), "label": ((str,), "a non-empty string"),
          "terminal_cost": ((str,), "a string: none or dare"),
          "estimator": ((str,), "a string: least_squares or filter_error"),
          "law": ((str,), "a string: rh-lq, lqr or python:package.module:ClassName"),
          "law_params": ((dict,), "a dict of the law's keyword arguments ([controller.params])"),
          "linearization": ((str,), "a string: pointwise, frozen-jacobian or frozen"),
          "weights": ((dict,), "a dict of controller.settings.Weights fields, e.g. {'q_p_s2': 50.0}")}


class ArgumentError(scen.ScenarioError, TypeError):
    """An API argument of the wrong type: names the argument and the type expected."""


def _type_name(value) -> str:
    return type(value).__name__


def _check_type(key: str, value) -> None:
    types, what = _TYPES[key]
    ok = isinstance(value, types) and not (isinstance(value, bool) and bool not in types)
    if not ok:
        raise ArgumentError(f"{key}: expected {what}, got {_type_name(value)} {value!r:.60}")


def _check_path(key: str, value, allow_none: bool = False) -> None:
    import os
    if value is None and allow_none:
        return
    if not isinstance(value, (str, os.PathLike)) or (isinstance(value, str) and not value.strip()):
        raise ArgumentError(f"{key}: expected a folder path (str or pathlib.Path){' or None' if allow_none else ''}, "
                            f"got {_type_name(value)} {value!r:.60}")


@dataclass
class Result:
    """One run, read from its folder (module docstring)."""

    label: str
    scenario: str
    plant: str
    status: str
    message: str
    history: pd.DataFrame
    modes: pd.DataFrame
    claims: list[ClaimResult]
    criteria: list[ClaimResult]
    trim: dict
    path: Path | None
    info: dict = field(default_factory=dict, repr=False)

    @property
    def passed(self) -> bool:
        return self.status == "completed" and not self.failures()

    def failures(self) -> list[ClaimResult]:
        """The gating FAILs (what `vvroll fly --strict` exits 1 on)."""
        return [c for c in self.claims + self.criteria if c.verdict == "FAIL" and c.gating]

    def verdicts(self) -> pd.DataFrame:
        """Claims and criteria as one table, one row per verdict, with the run's ``plant`` and ``label``
        first: the tables of many runs concatenate (``pd.concat``) into one."""
        names = ["plant", "label"] + [f.name for f in fields(ClaimResult)]
        return pd.DataFrame([{"plant": self.plant, "label": self.label, **dataclasses.asdict(c)}
                             for c in self.claims + self.criteria], columns=names)


class GatingFailure(AssertionError):
    """``fly(..., strict=True)``: a run did not complete or a gating verdict failed. ``results``: the
    Results flown (all plants); the text lists every gating FAIL (harness.verdict_text)."""

    def __init__(self, message: str, results: list):
        super().__init__(message)
        self.results = results


def _claim(d) -> ClaimResult:
    if isinstance(d, ClaimResult):
        return d
    kw = {k: v for k, v in d.items() if k in _CLAIM_FIELDS}
    kw["value"] = float("nan") if kw.get("value") is None else float(kw["value"])
    kw["target"] = Target.from_dict(kw.get("target"))
    return ClaimResult(**kw)


def load_run(path: str | Path, keep_path: bool = True) -> Result:
    """A run folder (run.json, history.csv, modes.csv, metrics.json) as a Result: its record read
    back by harness.reader, the verdicts as metrics.json holds them."""
    from harness.reader import read_record
    _check_path("path", path)
    path = Path(path)
    return result_of(read_record(path), path if keep_path else None)


def result_of(record, path: Path | None = None) -> Result:
    """A Result of a run record (harness.record.RunRecord; verdicts as ClaimResults or their dicts)."""
    info = record.info
    return Result(label=record.label, scenario=record.scenario.get("name", ""), plant=record.plant,
                  status=record.status, message=record.message, history=record.history.frame(),
                  modes=record.modes.frame(), claims=[_claim(c) for c in record.claims],
                  criteria=[_claim(c) for c in record.criteria], trim=info.get("trim", {}), path=path, info=info)


def _failure(spec, key: str) -> dict:
    if isinstance(spec, dict):
        return spec
    try:
        surface, rest = str(spec).split("=", 1)
        fraction, t = rest.split("@", 1)
        return {"surface": surface, "fraction": float(fraction), "t_s": float(t)}
    except ValueError:
        raise scen.ScenarioError(f"{key}={spec!r}: expected SURFACE=FRACTION@T_S, e.g. rudder=0.5@1.0") from None


def with_overrides(s: scen.Scenario, **overrides) -> scen.Scenario:
    """``s`` with the API's overrides applied and validated (module docstring), labelled by them."""
    from harness.labels import flag_part, with_parts
    unknown = sorted(set(overrides) - set(OVERRIDES))
    if unknown:
        raise scen.ScenarioError(f"override {unknown[0]!r}: unknown; expected one of {', '.join(OVERRIDES)} "
                                 f"(and fly()'s own {', '.join(FLY_KEYWORDS)})")
    for key, value in overrides.items():
        _check_type(key, value)
    for i, spec in enumerate(overrides.get("failures", ())):
        if not isinstance(spec, (str, dict)):
            raise ArgumentError(f"failures[{i}]: expected a string SURFACE=FRACTION@T_S or a dict "
                                f"{{surface, fraction, t_s}}, got {_type_name(spec)} {spec!r:.60}")
    if "label" in overrides and not overrides["label"].strip():
        raise scen.ScenarioError("label: expected a non-empty label (vvroll fly --label refuses an empty one too)")
    if "label" in overrides and scen.label_problem(overrides["label"]):
        raise scen.ScenarioError(f"label: {scen.label_problem(overrides['label'])} (as vvroll fly --label)")
    if "bank_deg" in overrides and "load_factor_g" in overrides:
        raise scen.ScenarioError("bank_deg and load_factor_g: give one of them (the turn is trimmed at a bank angle "
                                 "or at a load factor; vvroll fly refuses --bank-deg with --load-factor too)")
    label = overrides.pop("label", None)
    if not overrides:
        return dataclasses.replace(s, label=label) if label else s
    raw = scen.to_raw(s)
    parts = []
    cond = {k: overrides[k] for k in CONDITION_KEYS if k in overrides}
    if cond:
        raw["condition"] = {**raw.get("condition", {}), **cond}
        if "bank_deg" in cond:
            raw["condition"].pop("load_factor_g", None)
        if "load_factor_g" in cond:
            raw["condition"].pop("bank_deg", None)
        parts += [flag_part(k, v) for k, v in cond.items()]
    for key in ("duration_s", "seed"):
        if key in overrides:
            raw[key] = overrides[key]
            parts.append(flag_part(key.removesuffix("_s"), overrides[key]))
    ctl = raw.setdefault("controller", {})
    if "limiter" in overrides:
        ctl["limiter"] = overrides["limiter"]
        parts.append("limiter" if overrides["limiter"] is True else flag_part("limiter", overrides["limiter"]))
    if "terminal_cost" in overrides:
        ctl["terminal_cost"] = overrides["terminal_cost"]
        parts.append(flag_part("terminal_cost", overrides["terminal_cost"]))
    if "failure_knowledge" in overrides:
        try:
            mode, delay = scen.failure_knowledge_setting(overrides["failure_knowledge"])
        except scen.ScenarioError as exc:
            raise scen.ScenarioError(f"failure_knowledge={exc}") from None
        ctl.update(failure_knowledge=mode, failure_delay_s=delay)
        parts.append(flag_part("knowledge", overrides["failure_knowledge"]))
    if "estimator" in overrides:
        ctl["estimator"] = overrides["estimator"]
        parts.append(flag_part("estimator", overrides["estimator"]))
    if "law" in overrides:
        ctl["law"] = overrides["law"]
        if overrides["law"] != s.controller.law:  # another law: the scenario's params were for its own
            ctl.pop("params", None)
        parts.append(flag_part("law", overrides["law"]))
    if "law_params" in overrides:
        ctl["params"] = {**ctl.get("params", {}), **overrides["law_params"]}
        parts += [flag_part(k, v) for k, v in overrides["law_params"].items()]
    if "linearization" in overrides:
        ctl["linearization"] = overrides["linearization"]
        parts.append(flag_part("linearization", overrides["linearization"]))
    specs = ([overrides["failure"]] if "failure" in overrides else []) + list(overrides.get("failures", []))
    for spec in specs:
        f = _failure(spec, "failure")
        raw.setdefault("failures", []).append(f)
        parts.append(spec if isinstance(spec, str) else f"{f.get('surface')}={f.get('fraction')}@{f.get('t_s')}")
    if "weights" in overrides:
        if not isinstance(overrides["weights"], dict):
            raise scen.ScenarioError("weights: expected a dict like {'q_p_s2': 50.0} (controller.settings.Weights)")
        ctl["weights"] = {**ctl.get("weights", {}), **overrides["weights"]}
        parts += [flag_part(k, v) for k, v in overrides["weights"].items()]
    if "criteria" in overrides:
        if not isinstance(overrides["criteria"], dict):
            raise scen.ScenarioError("criteria: expected a dict like {'target_bank_deg': 60.0}")
        raw["criteria"] = {**raw.get("criteria", {}), **overrides["criteria"]}
        parts += [flag_part(k, v) for k, v in overrides["criteria"].items()]
    new = scen.from_dict(raw, s.source + " (with API overrides)")
    return dataclasses.replace(new, label=label or with_parts(s.label or s.name, parts))


def fly(scenario_or_path, plant: str = "truth", out: str | Path | None = None, force: bool = False,
        strict: bool = False, **overrides):
    """Fly a scenario and return its Result (a dict {plant: Result} for plant="both"); module docstring."""
    import os

    from harness.run import fly_record, run_scenario
    from harness.threads import pin_blas_threads
    pin_blas_threads()
    if not isinstance(scenario_or_path, (scen.Scenario, str, os.PathLike)):
        raise ArgumentError(f"scenario_or_path: expected a built-in scenario name, a TOML path or a "
                            f"harness.scenario.Scenario, got {_type_name(scenario_or_path)} {scenario_or_path!r:.60}")
    if not isinstance(plant, str):
        raise ArgumentError(f"plant: expected a string: truth, jsbsim or both, got {_type_name(plant)} {plant!r:.60}")
    if plant not in scen.PLANTS + ("both",):
        raise scen.ScenarioError(f"plant={plant!r:.60}: expected truth, jsbsim or both")
    _check_path("out", out, allow_none=True)
    for key, flag in (("force", force), ("strict", strict)):
        if not isinstance(flag, bool):
            raise ArgumentError(f"{key}: expected True or False, got {_type_name(flag)} {flag!r:.60}")
    s = scenario_or_path if isinstance(scenario_or_path, scen.Scenario) else scen.resolve(os.fspath(scenario_or_path))
    s = with_overrides(s, **overrides)
    from harness import laws
    laws.check(s)  # a law that cannot be built: LawLoadError (a ScenarioError), before anything flies
    plants = list(scen.PLANTS) if plant == "both" else [plant]
    results = {}
    root = Path(out) if out is not None else None
    for p in plants:
        if root is not None:
            run_scenario(s, p, root / p, force=force)
            results[p] = load_run(root / p)
        else:  # nothing written: the run's record, judged in memory
            record = fly_record(s, p)
            if record.status == "interrupted":
                raise KeyboardInterrupt(record.message)
            results[p] = result_of(record)
    if strict:
        from harness.verdict_text import failure_text
        bad = [r for r in results.values() if not r.passed]
        if bad:
            raise GatingFailure("\n".join(failure_text(r, root / r.plant if out is not None else None) for r in bad),
                                list(results.values()))
    return results if plant == "both" else results[plant]
