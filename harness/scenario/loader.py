"""Reading a scenario: from_dict (validated), to_raw (back to the TOML-shaped dict), read_toml and load
(a file), the built-ins and resolve (a built-in name or a path)."""

from __future__ import annotations

import math
import sys
import unicodedata
from dataclasses import asdict, fields, replace
from pathlib import Path

import numpy as np

from aircraft.atmosphere import AtmosphereSettings
from aircraft.condition import EnvelopeError, FlightCondition
from aircraft.damage import SURFACES
from aircraft.sensors import SensorSettings
from controller.ident_settings import DEFAULT_ESTIMATOR, ESTIMATORS
from controller.protocol import BUILTIN_LAWS, PYTHON_LAW
from controller.settings import FAILURE_KNOWLEDGE_MODES, LINEARIZATIONS, TERMINAL_COSTS, Weights
from harness.criteria import parse_choice
from harness.scenario import commands
from harness.scenario.elements import _element, _element_raw
from harness.scenario.limits import (CHANNELS, CLAIM_SETS, GROUPS, MAX_ALPHA_DEG, MAX_BETA_DEG, MAX_DURATION_S,
                                     MAX_ELEMENTS_PER_CHANNEL, MAX_FAILURES, MAX_FILE_BYTES, MAX_NAME_CHARS,
                                     MAX_ROLL_RATE_RAD_S, MAX_WEIGHT, MIN_DURATION_S, MIN_INCREMENT_WEIGHT, PLANTS,
                                     ScenarioError, _check_keys, _expect, _number, _where, show)
from harness.scenario.model import ControllerChoice, Failure, Scenario
from harness.scenario.tables import _atmosphere, _atmosphere_raw, _plant_config, _sensors, _sensors_raw

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib


def from_dict(data: dict, src: str = "<scenario>") -> Scenario:
    """Build and validate a scenario from a TOML-shaped dict. Raises ScenarioError."""
    top = {"name", "description", "duration_s", "condition", "commands", "failures", "controller",
           "plants", "claims", "seed", "group", "sensors", "plant", "atmosphere", "criteria", "label"}
    _check_keys(data, top, {"name", "duration_s"}, src, "")
    check_name(data["name"], src)
    duration = _number(data["duration_s"], src, "duration_s")
    _expect(MIN_DURATION_S <= duration <= MAX_DURATION_S, src, "duration_s",
            f"must be in [{MIN_DURATION_S}, {MAX_DURATION_S}] s (at least one 10-ms controller step), "
            f"got {show(duration)}")

    cond_raw = data.get("condition", {})
    _expect(isinstance(cond_raw, dict), src, "condition", "expected a table")
    _check_keys(cond_raw, {"altitude_ft", "mach", "bank_deg", "load_factor_g"}, set(), src, "condition.")
    _expect(not ("bank_deg" in cond_raw and "load_factor_g" in cond_raw), src, "condition",
            "give bank_deg or load_factor_g, not both")
    try:
        condition = FlightCondition(**{k: _number(v, src, f"condition.{k}") for k, v in cond_raw.items()})
    except EnvelopeError as exc:
        raise ScenarioError(f"{_where(src, 'condition')}: {exc}") from None

    cmd_raw = data.get("commands", {})
    _expect(isinstance(cmd_raw, dict), src, "commands", "expected a table")
    _check_keys(cmd_raw, set(CHANNELS), set(), src, "commands.")
    channels = {}
    for ch in CHANNELS:
        items = cmd_raw.get(ch, [])
        _expect(isinstance(items, list), src, f"commands.{ch}", "expected a list of elements")
        _expect(len(items) <= MAX_ELEMENTS_PER_CHANNEL, src, f"commands.{ch}",
                f"{len(items):,} elements; at most {MAX_ELEMENTS_PER_CHANNEL} per channel are accepted")
        channels[ch] = tuple(_element(e, src, f"commands.{ch}[{i}]", duration, ch) for i, e in enumerate(items))
    _expect(sum(e.kind == "alpha_target" for e in channels["alpha_deg"]) <= 1, src, "commands.alpha_deg",
            "at most one alpha_target (elements add up: two absolute targets would not reach either)")
    channels["roll_rate_rad_s"] = commands.size_roll(channels["roll_rate_rad_s"], math.degrees(condition.bank_rad),
                                                     duration, src)

    failures = []
    fail_raw = data.get("failures", [])
    _expect(isinstance(fail_raw, list), src, "failures", "expected an array of tables [[failures]]")
    _expect(len(fail_raw) <= MAX_FAILURES, src, "failures",
            f"{len(fail_raw):,} failures; at most {MAX_FAILURES} are accepted")
    for i, f in enumerate(fail_raw):
        where = f"failures[{i}]"
        _expect(isinstance(f, dict), src, where, "expected a table")
        _check_keys(f, {"surface", "fraction", "t_s"}, {"surface", "fraction", "t_s"}, src, where + ".")
        _expect(f["surface"] in SURFACES, src, where + ".surface",
                f"expected one of {', '.join(SURFACES)}, got {f['surface']!r}")
        frac = _number(f["fraction"], src, where + ".fraction")
        _expect(0.0 <= frac <= 1.0, src, where + ".fraction", f"must be within [0, 1], got {show(frac)}")
        t = _number(f["t_s"], src, where + ".t_s")
        _expect(0.0 <= t < duration, src, where + ".t_s",
                f"must be within [0, duration_s={show(duration)}), got {show(t)}")
        failures.append(Failure(f["surface"], frac, t))

    ctl_raw = data.get("controller", {})
    _expect(isinstance(ctl_raw, dict), src, "controller", "expected a table")
    _check_keys(ctl_raw, {"limiter", "failure_knowledge", "failure_delay_s", "weights", "terminal_cost", "estimator",
                          "law", "linearization", "params"}, set(), src, "controller.")
    law, linearization, params = _law_choice(ctl_raw, src)
    estimator = ctl_raw.get("estimator", DEFAULT_ESTIMATOR)
    _expect(estimator in ESTIMATORS, src, "controller.estimator",
            f"expected one of {', '.join(ESTIMATORS)}, got {estimator!r}")
    terminal = ctl_raw.get("terminal_cost", "none")
    _expect(terminal in TERMINAL_COSTS, src, "controller.terminal_cost",
            f"expected one of {', '.join(TERMINAL_COSTS)}, got {terminal!r}")
    limiter = ctl_raw.get("limiter", True)
    _expect(isinstance(limiter, bool), src, "controller.limiter", "expected true or false")
    mode = ctl_raw.get("failure_knowledge", "switch")
    _expect(mode in FAILURE_KNOWLEDGE_MODES, src, "controller.failure_knowledge",
            f"expected one of {', '.join(FAILURE_KNOWLEDGE_MODES)}, got {mode!r}")
    delay = _number(ctl_raw.get("failure_delay_s", 0.0), src, "controller.failure_delay_s")
    _expect(delay >= 0.0, src, "controller.failure_delay_s", "must be >= 0")
    w_raw = ctl_raw.get("weights", {})
    _expect(isinstance(w_raw, dict), src, "controller.weights", "expected a table")
    weight_fields = {f.name for f in fields(Weights)}
    _check_keys(w_raw, weight_fields, set(), src, "controller.weights.")
    weights = []
    for k, v in w_raw.items():
        if k == "rate_penalty_form":
            _expect(v in ("per_step", "continuous"), src, "controller.weights.rate_penalty_form",
                    "expected \"per_step\" or \"continuous\"")
            weights.append((k, v))
        else:
            val = _number(v, src, f"controller.weights.{k}")
            _expect(0 <= val <= MAX_WEIGHT, src, f"controller.weights.{k}",
                    f"must be in [0, {MAX_WEIGHT:g}], got {show(val)}")
            weights.append((k, val))
    effective = Weights(**dict(weights))
    for k in ("r_elevator", "r_aileron", "r_rudder"):
        _expect(getattr(effective, k) >= MIN_INCREMENT_WEIGHT, src, f"controller.weights.{k}",
                f"must be >= {MIN_INCREMENT_WEIGHT:g} (the surface-increment weights keep the LQ's normal matrix "
                f"positive definite), got {show(getattr(effective, k))}")

    plants = data.get("plants", list(PLANTS))
    _expect(isinstance(plants, list) and plants and all(p in PLANTS for p in plants), src, "plants",
            f"expected a non-empty list drawn from {', '.join(PLANTS)}")
    claims = data.get("claims")
    _expect(claims is None or claims in CLAIM_SETS, src, "claims", f"expected one of {', '.join(CLAIM_SETS)}")
    seed = data.get("seed", 0)
    _expect(isinstance(seed, int) and not isinstance(seed, bool) and 0 <= seed < 2 ** 63, src, "seed",
            f"expected a non-negative integer, got {seed!r}")
    desc = data.get("description", "")
    _expect(isinstance(desc, str), src, "description", "expected a string")
    group = data.get("group", "custom")
    _expect(group in GROUPS, src, "group", f"expected one of {', '.join(GROUPS)}, got {group!r}")
    plant_cfg = _plant_config(data.get("plant", {}), src)
    label = data.get("label", "")
    _expect(isinstance(label, str), src, "label", "expected a string")
    _expect(label_problem(label, typed=False) is None, src, "label", str(label_problem(label, typed=False)))
    try:
        criteria = parse_choice(data.get("criteria", {}))
        commands.check_roll_legs(channels["roll_rate_rad_s"], duration, criteria, src)
        criteria = replace(criteria, implied_roll_legs=commands.implied_legs(channels["roll_rate_rad_s"], duration))
    except ValueError as exc:
        raise ScenarioError(f"{src}: {exc}") from None
    scenario = Scenario(
        plant=plant_cfg,
        name=data["name"], duration_s=duration, condition=condition, failures=tuple(failures),
        controller=ControllerChoice(limiter, mode, delay, tuple(sorted(weights)), terminal, estimator, law,
                                    linearization, params),
        plants=tuple(plants), claims=claims, description=desc, group=group, seed=seed, source=src,
        sensors=_sensors(data.get("sensors", {}), src), atmosphere=_atmosphere(data.get("atmosphere", {}), src,
                                                                               duration),
        criteria=criteria, label=label, **channels)
    _check_command_envelope(scenario, src)
    return scenario


def _law_choice(ctl_raw: dict, src: str) -> tuple[str, str, tuple]:
    """[controller] law, linearization, params: the syntax only (harness.laws imports and builds a
    python: law before anything flies)."""
    law = ctl_raw.get("law", "rh-lq")
    _expect(isinstance(law, str) and (law in BUILTIN_LAWS or PYTHON_LAW.fullmatch(law) is not None), src,
            "controller.law", f"expected {', '.join(BUILTIN_LAWS)} or python:package.module:ClassName, got {law!r}")
    linearization = ctl_raw.get("linearization", "pointwise")
    _expect(linearization in LINEARIZATIONS, src, "controller.linearization",
            f"expected one of {', '.join(LINEARIZATIONS)}, got {linearization!r}")
    _expect(linearization == "pointwise" or law == "rh-lq", src, "controller.linearization",
            f"{linearization!r} is a variant of the paper's law (law = \"rh-lq\"), not of {law!r}")
    params = ctl_raw.get("params", {})
    _expect(isinstance(params, dict), src, "controller.params", "expected a table")
    _expect(not params or law not in BUILTIN_LAWS, src, "controller.params",
            f"the built-in law {law!r} takes no params (its settings are the [controller] keys); params go to a "
            f"python: law")
    return law, linearization, tuple(sorted(params.items()))


def label_problem(label: str, typed: bool = True) -> str | None:
    """What is wrong with a label, or None: no control character (labels are printed on terminals, in
    reports and in JUnit XML) and, for one a person typed (--label, fly(label=): typed), at most
    MAX_NAME_CHARS characters, as a name. A file's ``label`` is checked for control characters only: the
    loader also reads the labels vvroll made (the name plus the overrides, which can be longer)."""
    if typed and len(label) > MAX_NAME_CHARS:
        return f"{len(label):,} characters; at most {MAX_NAME_CHARS}"
    bad = next((c for c in label if unicodedata.category(c) in ("Cc", "Cs")), None)
    return None if bad is None else f"contains the control character {bad!r}"


def check_name(name, src: str) -> None:
    """A name is a label (any text a person types); its folder is harness.rundir.slug(name)."""
    from harness.rundir import slug
    _expect(isinstance(name, str) and name.strip() != "", src, "name", "expected a non-empty string")
    _expect(len(name) <= MAX_NAME_CHARS, src, "name", f"{len(name):,} characters; at most {MAX_NAME_CHARS}")
    bad = next((c for c in name if unicodedata.category(c) in ("Cc", "Cs")), None)
    _expect(bad is None, src, "name", f"contains the control character {bad!r}")
    _expect(slug(name) != "", src, "name", f"{show(name)} has no letter or digit to name its output folder by")


def _check_command_envelope(s: Scenario, src: str) -> None:
    """Sample the pilot commands every 10 ms (trim beta taken as 0) and reject out-of-envelope values;
    each element is evaluated on all samples at once, so the check is linear in the input."""
    t = np.arange(int(s.duration_s / 0.01) + 1) * 0.01
    limits = (("roll_rate_rad_s", 1.0, MAX_ROLL_RATE_RAD_S, "rad/s"), ("alpha_deg", 1.0, MAX_ALPHA_DEG, "deg"),
              ("beta_deg", 1.0, MAX_BETA_DEG, "deg"))
    for ch, _, limit, unit in limits:
        total = np.zeros_like(t)
        for e in getattr(s, ch):
            if e.kind == "alpha_target" and e.axes == "body":
                continue  # the trim's alpha_body is not known here: its target is bounded on its own
            total += e.values(t, 0.0)
        bad = np.flatnonzero(~(np.abs(total) <= limit))
        if bad.size:
            k = int(bad[0])
            raise ScenarioError(f"{_where(src, 'commands.' + ch)}: {show(float(total[k]))} {unit} at t={t[k]:.2f} s "
                                f"exceeds the +/-{limit:g} {unit} envelope")


def to_raw(s: Scenario) -> dict:
    """Back to the TOML-shaped dict that ``from_dict`` reads: ``from_dict(to_raw(s)) == s`` except
    ``source`` and ``group`` (a scenario changed through this dict is "custom" unless the caller says
    otherwise). Overrides and campaigns edit this dict, so every scenario field must round-trip here."""
    cond = {"altitude_ft": s.condition.altitude_ft, "mach": s.condition.mach}
    if s.condition.load_factor_g is not None:
        cond["load_factor_g"] = s.condition.load_factor_g
    else:
        cond["bank_deg"] = s.condition.bank_deg
    raw = {"name": s.name, "description": s.description, "duration_s": s.duration_s, "condition": cond,
           "commands": {ch: [_element_raw(e) for e in getattr(s, ch)] for ch in CHANNELS},
           "failures": [asdict(f) for f in s.failures],
           "controller": {"limiter": s.controller.limiter, "failure_knowledge": s.controller.failure_knowledge,
                          "failure_delay_s": s.controller.failure_delay_s, "weights": dict(s.controller.weights),
                          "terminal_cost": s.controller.terminal_cost, "estimator": s.controller.estimator,
                          "law": s.controller.law, "linearization": s.controller.linearization},
           "plants": list(s.plants), "seed": s.seed}
    if s.controller.params:
        raw["controller"]["params"] = dict(s.controller.params)
    raw["plant"] = s.plant.to_dict()
    if s.claims:
        raw["claims"] = s.claims
    if s.sensors != SensorSettings():
        raw["sensors"] = _sensors_raw(s.sensors)
    if s.atmosphere != AtmosphereSettings():
        raw["atmosphere"] = _atmosphere_raw(s.atmosphere)
    if s.criteria.to_raw():
        raw["criteria"] = s.criteria.to_raw()
    if s.label:
        raw["label"] = s.label
    return raw


def failure_knowledge_setting(text: str) -> tuple[str, float]:
    """``--failure-knowledge`` / the API's ``failure_knowledge``: MODE (switch, never, identified) or
    delayed:SECONDS -> (mode, delay in s). Anything else (never:5, delayed without seconds, a
    negative or non-finite delay) raises ScenarioError saying what is expected."""
    import math
    mode, sep, delay = str(text).partition(":")
    expected = (f"{text!r}: expected {', '.join(m for m in FAILURE_KNOWLEDGE_MODES if m != 'delayed')}"
                " or delayed:SECONDS, e.g. delayed:0.5")
    if mode not in FAILURE_KNOWLEDGE_MODES or (sep and mode != "delayed") or (mode == "delayed" and not sep):
        raise ScenarioError(expected)
    if not sep:
        return mode, 0.0
    try:
        seconds = float(delay)
    except ValueError:
        raise ScenarioError(expected) from None
    if not (math.isfinite(seconds) and seconds >= 0.0):
        raise ScenarioError(expected)
    return mode, seconds


def read_toml(path: str | Path, what: str = "a scenario") -> tuple[str, dict]:
    """(text, data) of a TOML file, read within the loader's limits: at most MAX_FILE_BYTES (so
    /dev/zero or a huge file cannot hang it), UTF-8, not nested too deeply, never following a
    FIFO or device into a blocking read. Raises ScenarioError naming the file. Campaign files
    (harness.campaign.spec) are read by the same function."""
    import os
    import stat
    path = Path(path)
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | os.O_CLOEXEC)  # a FIFO would block a plain open
        with open(fd, "rb", closefd=True) as fh:
            if stat.S_ISFIFO(os.fstat(fd).st_mode) or stat.S_ISSOCK(os.fstat(fd).st_mode):
                raise ScenarioError(f"{path}: a pipe or socket, not {what} file")
            os.set_blocking(fd, True)
            raw = fh.read(MAX_FILE_BYTES + 1)  # bounded: /dev/zero or a huge file cannot hang the loader
    except OSError as exc:
        raise ScenarioError(f"{path}: cannot read: {exc.strerror or exc}") from None
    if len(raw) > MAX_FILE_BYTES:
        raise ScenarioError(f"{path}: larger than {MAX_FILE_BYTES:,} bytes; not {what} file")
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ScenarioError(f"{path}: not UTF-8 text (byte {exc.start}); {what} is a TOML text file") from None
    try:
        return text, tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{path}: not valid TOML: {exc}") from None
    except RecursionError:
        raise ScenarioError(f"{path}: not valid TOML: nested too deeply") from None


def load(path: str | Path) -> Scenario:
    """Read and validate a scenario TOML file. Raises ScenarioError naming the file and key."""
    return from_dict(read_toml(path)[1], str(path))


BUILTIN_DIR = Path(__file__).parent.parent / "scenarios"  # harness/scenarios/*.toml


def builtin_names() -> list[str]:
    return sorted(p.stem for p in BUILTIN_DIR.glob("*.toml"))


def resolve(name_or_path: str) -> Scenario:
    """A built-in scenario by name, or a TOML file by path."""
    if name_or_path in builtin_names():
        return load(BUILTIN_DIR / f"{name_or_path}.toml")
    p = Path(name_or_path)
    if p.suffix == ".toml" or p.exists():
        return load(p)
    raise ScenarioError(f"{name_or_path}: no such built-in scenario ({', '.join(builtin_names())}) or file")
