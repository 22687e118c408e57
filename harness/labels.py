"""Run labels: the display text that tells runs apart (run.json and metrics.json "label").

A run's label is the scenario's own ``label`` when set (the CLI sets it from the flags, e.g.
``alpha-pulse+elevator=0.5@1``; ``--label`` or the API's ``label=`` set it outright), else the
scenario's name — plus, when the scenario carries a built-in's name but differs from it (edited
through ``harness.scenario.to_raw`` by a script or a campaign), the settings that differ, so a
changed run is never taken for the built-in.
"""

from __future__ import annotations

import hashlib
import json

from harness import scenario as scen

IGNORED = {"name", "description", "label", "group"}  # not settings of the run
MAX_DIFF_CHARS = 60
_BUILTIN_SETTINGS: dict[str, tuple[tuple[int, int], dict]] = {}  # name -> ((mtime_ns, size), settings)


def _flatten(d, prefix="") -> dict:
    out = {}
    for k, v in d.items():
        key = f"{prefix}{k}"
        if isinstance(v, dict) and v:
            out.update(_flatten(v, key + "."))
        else:
            out[key] = v
    return out


def _compact(v) -> str:
    return json.dumps(v, separators=(",", ":"), sort_keys=True, default=str).replace('"', "")


def flag_part(key: str, value) -> str:
    """One override as it reads in a label: ``mach=0.8``, ``elevator=0.5@1``, ``no-limiter``."""
    if value is True:
        return key
    if isinstance(value, float) and value.is_integer():
        value = int(value)
    return f"{key}={value}"


def with_parts(name: str, parts: list[str]) -> str:
    return name + "".join(f"+{p}" for p in parts)


def _builtin_settings(name: str) -> dict:
    """The flattened settings of built-in scenario ``name``, read once per process and version of
    its file (a campaign labels every run: its TOML was parsed again each time). Not to be changed."""
    try:
        st = (scen.BUILTIN_DIR / f"{name}.toml").stat()
        version = (st.st_mtime_ns, st.st_size)
    except OSError:
        version = None
    hit = _BUILTIN_SETTINGS.get(name)
    if hit is not None and version is not None and hit[0] == version:
        return hit[1]
    base = _flatten({k: v for k, v in scen.to_raw(scen.resolve(name)).items() if k not in IGNORED})
    if version is not None:
        _BUILTIN_SETTINGS[name] = (version, base)
    return base


def run_label(s: scen.Scenario) -> str:
    """The label of a run of ``s`` (module docstring)."""
    if s.label:
        return s.label
    if s.name not in scen.builtin_names():
        return s.name
    try:
        base = _builtin_settings(s.name)
    except scen.ScenarioError:
        return s.name
    mine = _flatten({k: v for k, v in scen.to_raw(s).items() if k not in IGNORED})
    differ = [f"{k}={_compact(v)}" for k, v in sorted(mine.items()) if base.get(k) != v]
    differ += [f"-{k}" for k in sorted(base) if k not in mine]
    if not differ:
        return s.name
    text = ",".join(differ)
    return f"{s.name}+{text if len(text) <= MAX_DIFF_CHARS else hashlib.sha1(text.encode()).hexdigest()[:8]}"
