"""The README's Python API example, run exactly as written; the API's overrides and bad input."""

import os
import re
from pathlib import Path

import pytest

from harness import scenario
from harness.api import fly, with_overrides

README = Path(__file__).resolve().parents[1] / "README.md"


def _readme_example() -> str:
    text = README.read_text()
    section = text[text.index("## Python API"):]
    return re.search(r"```python\n(.*?)```", section, re.S).group(1)


def test_readme_example_runs_as_written(tmp_path, capsys):
    code = _readme_example()
    assert code.count("\n") <= 12 and "from harness import fly, load_run" in code
    cwd = os.getcwd()
    os.chdir(tmp_path)
    try:
        exec(compile(code, str(README), "exec"), {})
    finally:
        os.chdir(cwd)
    out = capsys.readouterr().out
    assert "vv-roll-rudder-failure completed passed" in out
    assert "vv-roll-rudder-failure+mach=0.5+altitude_ft=20000" in out
    assert "general closed_loop_stable" in out  # the off-design roll is unstable: named with its value
    assert (tmp_path / "runs" / "off" / "truth" / "history.csv").exists()


def test_fly_in_a_temporary_folder_leaves_nothing(tmp_path, monkeypatch):
    import tempfile
    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))
    r = fly("alpha-pulse", duration_s=0.5)
    assert r.path is None and r.status == "completed" and len(r.history) == 50
    assert r.label == "alpha-pulse+duration=0.5"
    assert {c.group for c in r.criteria} == {"general"} and r.trim["nz_g"] > 3.0
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("kw,expect", [({"mach": 3.0}, "Mach 3.0"), ({"colour": "red"}, "override 'colour'"),
                                       ({"failure": "rudder:0.5"}, "SURFACE=FRACTION@T_S"),
                                       ({"criteria": {"min_dampingg": 1}}, "criteria.min_dampingg")])
def test_bad_overrides_raise_scenario_error(kw, expect):
    with pytest.raises(scenario.ScenarioError, match=re.escape(expect)):
        with_overrides(scenario.resolve("alpha-pulse"), **kw)


def test_harness_import_is_light():
    import subprocess
    import sys
    code = "import harness, sys; print('pandas' in sys.modules, 'harness.api' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         env={**os.environ, "PYTHONPATH": str(README.parent)}).stdout.split()
    assert out == ["False", "False"]


def test_fly_has_the_cli_settings_terminal_cost_and_weights():
    r = fly("alpha-pulse", duration_s=0.1, terminal_cost="dare", weights={"q_p_s2": 60.0}, seed=3)
    flown = r.info["controller_settings"]
    assert flown["terminal_cost"] == "dare" and flown["weights"]["q_p_s2"] == 60.0 and r.info["seed"] == 3
    assert flown["weights"]["q_alpha"] == 5000.0  # the other weights keep their values
    assert r.label == "alpha-pulse+duration=0.1+seed=3+terminal_cost=dare+q_p_s2=60"


@pytest.mark.parametrize("kw,expect", [({"terminal_cost": "lqr"}, "controller.terminal_cost: expected one of none, dare"),
                                       ({"weights": {"q_pp": 1.0}}, "controller.weights.q_pp: unknown key"),
                                       ({"weights": {"r_rudder": 0.0}}, "controller.weights.r_rudder: must be >= 1e-06"),
                                       ({"weights": [1.0]}, "weights: expected a dict"),
                                       ({"estimator": "kalman"}, "controller.estimator: expected one of")])
def test_bad_terminal_cost_and_weights_name_the_key(kw, expect):
    with pytest.raises(scenario.ScenarioError, match=re.escape(expect)):
        with_overrides(scenario.resolve("alpha-pulse"), **kw)


def test_estimator_keyword_as_the_cli_flag():
    s = with_overrides(scenario.resolve("alpha-pulse"), failure_knowledge="identified", estimator="filter_error")
    assert s.controller.estimator == "filter_error" and s.controller.failure_knowledge == "identified"
    assert s.label == "alpha-pulse+knowledge=identified+estimator=filter_error"


def test_unknown_keyword_lists_every_known_one():
    with pytest.raises(scenario.ScenarioError) as info:
        fly("alpha-pulse", plant="truth", forse=True)
    text = str(info.value)
    for name in ("terminal_cost", "weights", "failure_knowledge", "estimator", "seed", "label", "limiter", "force", "strict",
                 "out", "plant"):
        assert name in text


def test_force_replaces_the_run_in_out_and_verdicts_concatenate(tmp_path):
    import pandas as pd

    from harness.rundir import OutputError
    first = fly("alpha-pulse", out=tmp_path, duration_s=0.1)
    with pytest.raises(OutputError, match="already holds files"):
        fly("alpha-pulse", out=tmp_path, duration_s=0.1)
    second = fly("alpha-pulse", out=tmp_path, duration_s=0.2, force=True)
    assert len(second.history) == 20 and second.path == tmp_path / "truth"
    table = pd.concat([first.verdicts(), second.verdicts()])
    assert list(table.columns[:3]) == ["plant", "label", "claim_id"] and set(table.plant) == {"truth"}
    assert set(table.label) == {"alpha-pulse+duration=0.1", "alpha-pulse+duration=0.2"}
    assert len(table) == sum(len(r.claims) + len(r.criteria) for r in (first, second))


def test_strict_raises_with_every_gating_fail_and_the_folder(tmp_path):
    from harness.api import GatingFailure
    example = README.parent / "examples" / "bank-to-bank-m05-20kft.toml"
    with pytest.raises(GatingFailure) as info:
        fly(example, out=tmp_path, strict=True)
    text = str(info.value)
    assert isinstance(info.value, AssertionError) and len(info.value.results) == 1
    assert text.startswith("bank-to-bank-m05-20kft on truth: 7 gating verdicts FAILED")  # beta: RMS, not settled
    assert "general closed_loop_stable: 0.08936 1/s, needs < 0 1/s (frozen-time closed loop" in text
    assert "worst at t = 2.6 s" in text  # the note, in words
    for crit in ("closed_loop_damped", "surfaces_saturation_time", "roll_bank_capture", "roll_residual_p"):
        assert f"FAIL general {crit}:" in text
    assert "real_time_margin" not in text  # not gating
    assert f"run folder: {tmp_path / 'truth'}" in text
    assert fly("alpha-pulse", duration_s=0.1, strict=True).passed


def test_every_cli_fly_setting_is_a_fly_keyword():
    """`vvroll fly`'s flags, each with its fly() keyword: a flag added to the CLI without one fails here."""
    from harness.api import FLY_KEYWORDS, OVERRIDES
    from harness.cli import build_parser
    parser = build_parser()
    sub = next(a for a in parser._actions if a.dest == "command").choices["fly"]
    # dry_run flies nothing (a preview, not a fly() setting; in Python: harness.scenario.commands.describe)
    aliases = {"scenario": None, "no_limiter": "limiter", "duration": "duration_s", "help": None, "dry_run": None}
    dests = {a.dest for a in sub._actions}
    missing = [d for d in sorted(dests) if aliases.get(d, d) is not None and aliases.get(d, d) not in OVERRIDES + FLY_KEYWORDS]
    assert not missing, f"vvroll fly flags with no fly() keyword: {missing}"
    assert {"terminal_cost", "failure_knowledge", "seed", "label", "force", "strict", "plant", "out"} <= dests
