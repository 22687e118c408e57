"""The pytest plugin (harness.pytest_plugin, docs/pytest.md): collection, ids, options, failure text,
the JUnit content, xdist, the overwrite policy, campaigns, fixtures and bad files. Each test runs
pytest on a folder of its own (pytester); most in this process, the xdist ones in a subprocess."""

from __future__ import annotations

import csv
import json
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
QUICK = """name = "{name}"
duration_s = 0.3
{extra}
[commands]
alpha_deg = [{{kind = "pulse", amplitude = 1.0, start_s = 0.0, duration_s = 0.2}}]
"""
PASSING = QUICK.format(name="quick-pass", extra="")
FAILING = QUICK.format(name="quick-fail", extra="") + "[criteria]\nmin_damping = 0.9\n"  # closed_loop_damped FAILs


@pytest.fixture(autouse=True, scope="module")
def _imported_before_the_inline_runs():
    """pytester's in-process runs drop every module first imported during them (sys.modules snapshot):
    a lazily imported pandas or harness module would be imported anew by the next run, its classes no
    longer the ones already in use. Fly once here, so everything a run imports is imported before."""
    from harness import fly
    fly("alpha-pulse", duration_s=0.1).verdicts()


def _suite(pytester, **files: str) -> None:
    for name, text in files.items():
        (pytester.path / name).write_text(text)


def test_collection_one_item_per_file_and_plant_with_ids(pytester):
    _suite(pytester, **{"test_pass.toml": PASSING, "test_truth_only.toml": 'plants = ["truth"]\n' + PASSING.replace(
        "quick-pass", "only-truth"), "other.toml": "not = 'collected'", "test_not_toml.txt": "x"})
    ids = lambda *args: [line.strip() for line in pytester.runpytest("--collect-only", "-q", *args).outlines
                         if "::" in line]
    assert ids() == ["test_pass.toml::quick-pass[truth]", "test_pass.toml::quick-pass[jsbsim]",
                     "test_truth_only.toml::only-truth[truth]"]
    assert ids("--vvroll-plant", "jsbsim") == ["test_pass.toml::quick-pass[jsbsim]"]
    assert ids("--vvroll-plant", "truth") == ["test_pass.toml::quick-pass[truth]", "test_truth_only.toml::only-truth[truth]"]
    assert ids("-m", "not slow") == ["test_pass.toml::quick-pass[truth]", "test_truth_only.toml::only-truth[truth]"]
    assert ids("-m", "slow") == ["test_pass.toml::quick-pass[jsbsim]"]
    pytester.makeini("[pytest]\nvvroll_files = other.toml check_*.toml\n")
    (pytester.path / "other.toml").write_text(PASSING.replace("quick-pass", "other"))
    assert ids("--vvroll-plant", "truth") == ["other.toml::other[truth]"]


@pytest.mark.parametrize("text,expect", [
    ("name = 'x'\nduration_s = [", "test_bad.toml: not valid TOML: "),
    (PASSING + "[condition]\nmach = 3.0\n", "test_bad.toml: condition: Mach 3.0"),
    (PASSING.replace("duration_s", "duraton_s"), "test_bad.toml: duraton_s: unknown key; expected one of"),
    (PASSING + "[controller]\nterminal_cost = 'lqr'\n", "test_bad.toml: controller.terminal_cost: expected one of none"),
    ("name = 'c'\nbase = 'alpha-pulse'\n[pytest]\nmin_pass_rate = 1.5\n",
     "test_bad.toml: pytest.min_pass_rate: expected a share of the rows in [0, 1], got 1.5"),
    ("name = 'c'\nbase = 'alpha-pulse'\n[pytest]\nmin_pass = 0.5\n",
     "test_bad.toml: pytest.min_pass: unknown key; expected one of min_pass_rate"),
    ("name = 'c'\nbase = 'alpha-pulse'\n[pytest]\nmin_pass_rate = 'most'\n",
     "test_bad.toml: pytest.min_pass_rate: expected a number, got 'most'"),
    ("name = 'c'\nbase = 'alpha-pulse'\npytest = 3\n", "test_bad.toml: pytest: expected a table"),
])
def test_a_bad_file_is_a_collection_error_naming_file_and_key(pytester, text, expect):
    _suite(pytester, **{"test_bad.toml": text, "test_good.toml": PASSING})
    result = pytester.runpytest("--vvroll-plant", "truth", "--collect-only")
    out = result.stdout.str()
    assert result.ret == pytest.ExitCode.INTERRUPTED  # collection errors stop the session, as pytest does
    assert "ERROR collecting test_bad.toml" in out and expect in out
    assert "Traceback" not in out and "harness/" not in out  # the loader's one line, no stack


def _junit_cases(path: Path) -> dict:
    root = ET.parse(path).getroot()
    return {case.get("name"): case for case in root.iter("testcase")}


def test_pass_fail_failure_text_junit_and_findings(pytester):
    _suite(pytester, **{"test_pass.toml": PASSING, "test_fail.toml": FAILING})
    result = pytester.runpytest("--vvroll-plant", "truth", "--junitxml=j.xml", "-W", "error")
    result.assert_outcomes(passed=1, failed=1)  # no warning either (-W error would make one an error)
    out = result.stdout.str()
    assert "quick-fail on truth: 1 gating verdict FAILED" in out
    assert "FAIL general closed_loop_damped: 0.2913, needs >= 0.9 (least closed-loop damping ratio" in out
    fail_dir = pytester.path / "out"  # nothing there: the default is the session's temporary folder
    assert not fail_dir.exists() and "run folder: " in out and "/vvroll/test_fail/truth" in out
    assert "vvroll findings (FAILs that do not gate)" in out or "0 findings" in out
    cases = _junit_cases(pytester.path / "j.xml")
    assert set(cases) == {"quick-pass[truth]", "quick-fail[truth]"}
    for name, case in cases.items():
        assert case.find("properties") is None  # xunit2 has no per-test-case properties
        text = case.find("system-out").text
        assert text.startswith(f"vvroll run: {name[:-7]} on truth: completed\nrun folder: ")
        assert "general closed_loop_damped = 0.29125" in text and "general run_completed = 1.0 (>= 1.0; gating)" in text
    failed = [child.tag for child in cases["quick-fail[truth]"]]
    assert failed == ["failure", "system-out"]  # the order xunit2's schema asks for
    assert "closed_loop_damped: 0.2913, needs >= 0.9" in cases["quick-fail[truth]"].find("failure").text
    with open(pytester.path / "j.vvroll.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    damped = [r for r in rows if r["claim_id"] == "closed_loop_damped"]
    assert {r["nodeid"] for r in damped} == {"test_pass.toml::quick-pass[truth]", "test_fail.toml::quick-fail[truth]"}
    assert {(r["threshold"], r["verdict"]) for r in damped} == {("0.19", "PASS"), ("0.9", "FAIL")}
    assert all(r["plant"] == "truth" and r["kind"] == "run" for r in rows)
    assert f"verdicts (measured values) in the JUnit XML's system-out and {pytester.path / 'j.vvroll.csv'}" in out


def test_non_gating_fails_are_findings_in_the_summary(pytester):
    beyond = 'group = "beyond the paper"\n' + PASSING.replace("quick-pass", "quick-beyond")
    _suite(pytester, **{"test_beyond.toml": beyond + "[criteria]\nmin_damping = 0.9\n"})
    result = pytester.runpytest("--vvroll-plant", "truth")
    result.assert_outcomes(passed=1)
    out = result.stdout.str()
    assert "vvroll findings (FAILs that do not gate)" in out
    assert "test_beyond.toml::quick-beyond[truth]: general closed_loop_damped: 0.2913, needs >= 0.9" in out


CRASH_CONFTEST = """
import numpy as np
import controller.law as run_module
REAL = run_module.RecedingHorizonController.step

def failing_step(self, state, pilot):
    if state.t_s >= 0.2 - 1e-9:
        raise np.linalg.LinAlgError("injected")
    return REAL(self, state, pilot)

def pytest_configure(config):
    run_module.RecedingHorizonController.step = failing_step

def pytest_unconfigure(config):
    run_module.RecedingHorizonController.step = REAL
"""


def test_a_crashed_run_fails_with_its_message(pytester):
    _suite(pytester, **{"test_pass.toml": PASSING, "conftest.py": CRASH_CONFTEST})
    result = pytester.runpytest("--vvroll-plant", "truth", "--vvroll-out", "runs")
    result.assert_outcomes(failed=1)
    out = result.stdout.str()
    assert "quick-pass on truth: run error: crashed at t=0.20 s: LinAlgError: injected" in out
    assert f"run folder: {pytester.path / 'runs' / 'test_pass' / 'truth'}" in out
    assert "Traceback" not in out  # the run's traceback is in run.json, not the failure text
    assert "LinAlgError" in json.loads((pytester.path / "runs/test_pass/truth/run.json").read_text())["traceback"]


def test_bad_options_are_usage_errors(pytester):
    _suite(pytester, **{"test_pass.toml": PASSING, "afile": "x"})
    for args, expect in [(["--vvroll-plant", "moon"], "argument --vvroll-plant: invalid choice: 'moon'"),
                         (["--vvroll-workers", "0"], "expected a whole number of processes >= 1, got '0'"),
                         (["--vvroll-workers", "two"], "expected a whole number of processes >= 1, got 'two'"),
                         (["--vvroll-workers", "100000"], "100,000 local worker processes on"),
                         (["--vvroll-out", "afile"], f"--vvroll-out {pytester.path / 'afile'}: is a file, not a folder"),
                         (["--vvroll-report", "afile"], f"--vvroll-report {pytester.path / 'afile'}: is a file")]:
        result = pytester.runpytest(*args)
        assert result.ret == pytest.ExitCode.USAGE_ERROR, args
        assert expect in result.stderr.str(), (args, result.stderr.str())


def test_out_twice_replaces_the_runs_and_workers_fly_them(pytester):
    """--vvroll-out twice into the same folder: the second session replaces the runs of its items
    (and nothing else), rewrites vvroll-session.json; --vvroll-workers 2 flies them in processes."""
    _suite(pytester, **{"test_pass.toml": PASSING, "test_fail.toml": FAILING})
    stray = pytester.path / "runs" / "kept-by-the-user.txt"
    stray.parent.mkdir()
    stray.write_text("mine")
    first = pytester.runpytest("--vvroll-plant", "truth", "--vvroll-out", "runs")
    first.assert_outcomes(passed=1, failed=1)
    run_json = pytester.path / "runs" / "test_pass" / "truth" / "run.json"
    before = json.loads(run_json.read_text())["wall_s"]
    second = pytester.runpytest("--vvroll-plant", "truth", "--vvroll-out", "runs", "--vvroll-workers", "2")
    second.assert_outcomes(passed=1, failed=1)
    assert "vvroll: flying 2 runs on 2 worker processes" in second.stdout.str()
    assert json.loads(run_json.read_text())["wall_s"] != before  # flown again, in place
    assert stray.read_text() == "mine"
    session = json.loads((pytester.path / "runs" / "vvroll-session.json").read_text())
    assert sorted((r["nodeid"], r["gating_failed"]) for r in session["runs"]) == [
        ("test_fail.toml::quick-fail[truth]", 1), ("test_pass.toml::quick-pass[truth]", 0)]
    assert (pytester.path / "runs" / "logs").is_dir()  # the worker processes' output


def test_a_locked_run_folder_fails_the_item_saying_so(pytester):
    from harness import rundir
    _suite(pytester, **{"test_pass.toml": PASSING})
    lock = rundir.claim(pytester.path / "runs" / "test_pass" / "truth")  # as another session flying there
    try:
        result = pytester.runpytest("--vvroll-plant", "truth", "--vvroll-out", "runs")
    finally:
        lock.close()
    result.assert_outcomes(failed=1)
    assert "quick-pass on truth: the run folder cannot be used: " in result.stdout.str()
    assert "in use by another vvroll process (pid " in result.stdout.str()


@pytest.mark.parametrize("workers", ["1", "2"])
def test_campaign_file_with_its_min_pass_rate(pytester, workers):
    grid = ('base = "quick.toml"\n[grid]\n"criteria.min_damping" = [0.19, 0.9]\n')  # the 0.9 row FAILs
    _suite(pytester, **{"quick.toml": PASSING, "test_half.toml": 'name = "half"\n' + grid + "[pytest]\nmin_pass_rate = 0.5\n",
                        "test_most.toml": 'name = "most"\n' + grid + "[pytest]\nmin_pass_rate = 0.95\n"})
    result = pytester.runpytest_subprocess("--vvroll-plant", "truth", "--vvroll-workers", workers, "--junitxml=j.xml")
    result.assert_outcomes(passed=1, failed=1)
    out = result.stdout.str()
    assert "most on truth: 1 gating verdict FAILED" in out
    assert "FAIL campaign min_pass_rate: 0.5, needs >= 0.95 (share of the 2 rows that PASS (1), against its [pytest]" in out
    assert 'row 1 ({"criteria.min_damping": 0.9}): FAIL: general closed_loop_damped: 0.2913, needs >= 0.9' in out
    assert 'test_half.toml::half[truth]: row 1 ({"criteria.min_damping": 0.9}): FAIL: general closed_loop_damped' in out
    case = _junit_cases(pytester.path / "j.xml")["half[truth]"]
    assert "campaign min_pass_rate = 0.5 (>= 0.5; gating)" in case.find("system-out").text


FIXTURE_TEST = """
import pytest
from harness.api import GatingFailure

def test_cached(vvroll_fly):
    a = vvroll_fly("alpha-pulse", duration_s=0.2)
    assert vvroll_fly("alpha-pulse", duration_s=0.2) is a
    assert vvroll_fly("alpha-pulse", duration_s=0.3) is not a
    assert a.passed and a.path.is_dir() and "vvroll-fly" in str(a.path)

def test_strict_and_load(vvroll_fly, vvroll_load, tmp_path_factory):
    r = vvroll_fly("alpha-pulse", duration_s=0.2)  # the same run as above: flown once
    with pytest.raises(GatingFailure, match="closed_loop_damped: 0.2913, needs >= 0.9"):
        vvroll_fly("alpha-pulse", duration_s=0.2, criteria={"min_damping": 0.9}, strict=True)
    assert vvroll_load(r.path).criteria == r.criteria
"""


def test_fixtures_vvroll_fly_cached_and_vvroll_load(pytester):
    _suite(pytester, **{"test_fixtures.py": FIXTURE_TEST})
    result = pytester.runpytest("-v")
    result.assert_outcomes(passed=2)
    assert len(list(Path(pytester.path).glob("**/vvroll-fly*"))) == 0  # under the session's tmp, not here


def test_xdist_same_outcome_one_report_and_junit(pytester):
    pytest.importorskip("xdist")
    _suite(pytester, **{"test_pass.toml": PASSING, "test_fail.toml": FAILING})
    result = pytester.runpytest_subprocess("--vvroll-plant", "truth", "-n", "2", "--junitxml=j.xml",
                                           "--vvroll-report", "report", "--vvroll-out", "runs", "-W", "error")
    result.assert_outcomes(passed=1, failed=1)  # and no warning: the report's own are in its summary lines
    out = result.stdout.str()
    assert "FAIL general closed_loop_damped: 0.2913, needs >= 0.9" in out
    assert [line for line in result.outlines if line.startswith("report: ")] == [  # built once, by the controller
        f"report: {pytester.path / 'report' / 'report.html'}, {pytester.path / 'report' / 'report.pdf'}"]
    html = (pytester.path / "report" / "report.html").read_text()
    assert "quick-pass" in html and "quick-fail" in html  # one report of the runs of both xdist workers
    cases = _junit_cases(pytester.path / "j.xml")
    assert "general closed_loop_damped = 0.29125" in cases["quick-fail[truth]"].find("system-out").text
    assert "general closed_loop_damped = 0.29125" in cases["quick-pass[truth]"].find("system-out").text
    assert sorted(p.parent.name for p in (pytester.path / "runs").glob("*/truth")) == ["test_fail", "test_pass"]
    assert sorted(p.name for p in (pytester.path / "runs").iterdir()) == ["test_fail", "test_pass", "vvroll-session.json"]


def test_the_paper_scenarios_are_tested_through_the_plugin():
    """tests/scenarios/ (dogfooding): the paper's scenarios as test files, each the same scenario as
    its built-in (same digest: every field but where it was read from), flown on both plants."""
    from harness import scenario
    from harness.run import scenario_digest
    files = sorted((ROOT / "tests" / "scenarios").glob("test_*.toml"))
    names = sorted(scenario.load(f).name for f in files)
    assert names == ["alpha-pulse", "beta-pulse", "vv-roll-rudder-failure"]
    for f in files:
        s = scenario.load(f)
        assert s.group == "paper" and s.claims and s.plants == ("truth", "jsbsim")
        assert scenario_digest(s) == scenario_digest(scenario.resolve(s.name)), f"{f.name} differs from its built-in"
