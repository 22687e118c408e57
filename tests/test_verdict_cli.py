"""CLI: --strict exit codes on the issue's examples, the loud failure count, --label, vvroll plot."""

import json
import re
from pathlib import Path

import pytest

from harness.cli import main

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


@pytest.mark.parametrize("plant", ["truth", pytest.param("jsbsim", marks=pytest.mark.slow)])
def test_off_design_bank_to_bank_fails_and_strict_exits_1(plant, tmp_path, capsys):
    """M 0.5 / 20,000 ft / 60 deg bank-to-bank: the frozen-time closed loop is unstable."""
    toml = str(EXAMPLES / "bank-to-bank-m05-20kft.toml")
    assert main(["fly", toml, "--plant", plant, "--out", str(tmp_path / "a")]) == 0
    err = capsys.readouterr().err
    assert "gating criteria FAILED" in err and "closed_loop_stable" in err
    m = json.loads((tmp_path / "a" / plant / "metrics.json").read_text())
    crit = {c["claim_id"]: c for c in m["criteria"]}
    assert crit["closed_loop_stable"]["verdict"] == "FAIL" and crit["closed_loop_stable"]["value"] > 0.05
    assert crit["closed_loop_damped"]["value"] < 0.0
    assert m["summary"]["verdicts"]["gating_failed"] >= 2
    assert main(["fly", toml, "--plant", plant, "--out", str(tmp_path / "b"), "--strict"]) == 1


@pytest.mark.parametrize("plant", ["truth", pytest.param("jsbsim", marks=pytest.mark.slow)])
def test_left_roll_passes_direction_aware_criteria_and_strict_exits_0(plant, tmp_path):
    assert main(["fly", str(EXAMPLES / "left-roll.toml"), "--plant", plant, "--out", str(tmp_path), "--strict"]) == 0
    m = json.loads((tmp_path / plant / "metrics.json").read_text())
    crit = {c["claim_id"]: c for c in m["criteria"]}
    for cid in ("roll_bank_capture", "roll_overshoot", "roll_residual_p", "roll_beta_excursion"):
        assert crit[cid]["verdict"] == "PASS", (cid, crit[cid]["value"])
    assert "+72.0 deg" in crit["roll_bank_capture"]["description"]
    claims = {c["claim_id"]: c for c in m["claims"]}
    assert claims["bank_passes_-60_by_2.5s"]["verdict"] == "PASS" and claims["bank_passes_-60_by_2.5s"]["value"] > 1.0


def test_label_from_overrides_and_from_the_flag(tmp_path):
    assert main(["fly", "alpha-pulse", "--plant", "truth", "--duration", "0.3", "--failure", "elevator=0.5@0.1",
                 "--out", str(tmp_path / "a")]) == 0
    info = json.loads((tmp_path / "a" / "truth" / "run.json").read_text())
    assert info["label"] == "alpha-pulse+duration=0.3+elevator=0.5@0.1"
    assert json.loads((tmp_path / "a" / "truth" / "metrics.json").read_text())["label"] == info["label"]
    assert main(["fly", "alpha-pulse", "--plant", "truth", "--duration", "0.3", "--label", "mine",
                 "--out", str(tmp_path / "b")]) == 0
    assert json.loads((tmp_path / "b" / "truth" / "run.json").read_text())["label"] == "mine"


def test_bad_label_exits_2(tmp_path, capsys):
    assert main(["fly", "alpha-pulse", "--plant", "truth", "--label", " ", "--out", str(tmp_path)]) == 2
    assert "--label" in capsys.readouterr().err


def test_plot_runs_and_bad_input(tmp_path, capsys):
    assert main(["fly", "alpha-pulse", "--plant", "truth", "--duration", "0.3", "--label", "$x^$",
                 "--out", str(tmp_path / "r")]) == 0
    run = str(tmp_path / "r" / "truth")
    out = tmp_path / "q.png"
    assert main(["plot", run, run, "--signals", "phi,beta,nz_g", "--out", str(out)]) == 0
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    capsys.readouterr()
    assert main(["plot", run, "--signals", "phi,zz", "--out", str(out)]) == 2
    assert "unknown signal 'zz'" in capsys.readouterr().err
    assert main(["plot", str(tmp_path), "--out", str(out)]) == 2
    assert "not a run folder" in capsys.readouterr().err


def _fake_validate(monkeypatch, tmp_path, general_verdict, gating, reported=None):
    """validate with its runs and report replaced: only what it prints and its exit status are under test.
    Every run: 2 passing paper claims and one general criterion with the verdict asked for."""
    from harness.cli import validate as commands
    from harness.metrics import ClaimResult
    from harness.run import RunResult
    crit = ClaimResult("closed_loop_stable", "stability", "synthetic", 0.08, "1/s", "<", 0.0,
                       general_verdict == "PASS", general_verdict, group="general", gating=gating)
    claims = tuple(ClaimResult(f"claim_{k}", "Fig. 2", "synthetic", 0.1, "deg", "<=", 1.0, True, "PASS")
                   for k in range(2))

    from harness import execute

    def run_jobs(jobs, workers, on_start, on_progress, on_done, **kw):  # harness.execute.run_jobs, no processes
        results = []
        for i, j in enumerate(jobs):
            on_start(i, 0)
            j.out_dir.mkdir(parents=True, exist_ok=True)
            (j.out_dir / "run.json").write_text("{}")  # reportable
            r = RunResult(j.scenario.name, j.plant, "completed", "completed", str(j.out_dir), claims, 1.0,
                          (crit,), j.scenario.name)
            on_done(i, r)
            results.append(r)
        return execute.Outcome(results, [], False)
    monkeypatch.setattr(execute, "run_jobs", run_jobs)
    monkeypatch.setattr(commands, "_ablation_claim", lambda r: None)  # no history to judge
    monkeypatch.setattr(commands, "build_report_into",
                        lambda dirs, out, **kw: (reported.append(kw) if reported is not None else None,
                                                 (out / "report.html", None))[1])


@pytest.mark.parametrize("verdict,gating,strict,rc", [("FAIL", True, True, 1), ("FAIL", True, False, 0),
                                                      ("FAIL", False, True, 0), ("PASS", True, True, 0)])
def test_validate_strict_exit_codes(verdict, gating, strict, rc, monkeypatch, tmp_path, capsys):
    _fake_validate(monkeypatch, tmp_path, verdict, gating)
    argv = ["validate", "--out", str(tmp_path)] + (["--strict"] if strict else [])
    assert main(argv) == rc
    last = capsys.readouterr().out.rstrip("\n").splitlines()[-1]
    if verdict == "FAIL" and gating:
        assert last.startswith("overall: FAIL - ") and "gating verdict(s) FAILED: closed_loop_stable" in last
        assert ("exit 0 without --strict" in last) != strict
    else:
        assert last.startswith("overall: PASS - every gating verdict passes in ")
        # a non-gating FAIL: a finding (the ablation's: expected by it), counted as the report counts them
        assert last.endswith("; 126 verdicts PASS; not gating: 0 findings (FIND), 0 info (INFO), 0 not evaluated (N/A)"
                             if verdict == "PASS" else "; 84 verdicts PASS; not gating: 40 findings (FIND), 2 expected "
                             "by the limiter ablation (EXPT), 0 info (INFO), 0 not evaluated (N/A)"), last


def test_validate_prints_one_line_per_run_then_the_summary(monkeypatch, tmp_path, capsys):
    """Issue 25: at most ~2 lines per run plus the summary; --verbose restores every verdict line."""
    from harness.cli.validate import validate_jobs
    _fake_validate(monkeypatch, tmp_path, "FAIL", True)
    n = len(validate_jobs(tmp_path))
    assert main(["validate", "--out", str(tmp_path / "a")]) == 0
    out = capsys.readouterr().out.splitlines()
    runs = [line for line in out if "completed" in line]
    # the ablation gates on its own claim alone: its FAIL of what the paper's roll gates on is expected by it
    assert len(runs) == n and all(("PASS 2  expected 1" if "-no-limiter " in line else
                                   "PASS 2  FAIL 1 [closed_loop_stable]") in line for line in runs), out[:3]
    scenarios = n // 2  # then the report's two lines; the summary: a blank line, a title, a header, a rule,
    assert len(out) == n + 2 + 4 + scenarios + 1, out  # one row per scenario; the overall line
    row = next(line for line in out if line.strip().startswith("alpha-pulse "))
    assert row.split()[1:] == ["FAIL", "1", "FAIL", "1"], row
    assert main(["validate", "--out", str(tmp_path / "b"), "--verbose"]) == 0
    verbose = capsys.readouterr().out
    assert verbose.count("PASS  Fig. 2    synthetic") == 2 * n and "general criteria: 0/1 PASS (1 FAIL)" in verbose
    assert verbose.count("general criteria: 0/1 PASS (1 expected)") == 2  # the ablation on both plants
    assert "EXPT  stability" in verbose


def test_validate_only_no_report_no_pdf(monkeypatch, tmp_path, capsys):
    reported = []
    _fake_validate(monkeypatch, tmp_path, "PASS", True, reported)
    assert main(["validate", "--out", str(tmp_path / "a"), "--only", "alpha-pulse,vv-roll-rudder-failure*",
                 "--no-pdf"]) == 0
    out = capsys.readouterr().out
    flown = sorted({line.split("]")[1].split()[0] for line in out.splitlines() if "completed" in line})
    assert flown == ["alpha-pulse", "vv-roll-rudder-failure", "vv-roll-rudder-failure-identified",
                     "vv-roll-rudder-failure-no-limiter", "vv-roll-rudder-failure-unknown"], flown
    # 10 runs of the paper's law, 6 of the roll's law variants (harness.cli.validate.LAW_VARIANTS: their labels,
    # vv-roll-rudder-failure+law=lqr etc., match the pattern; alpha-pulse+law=lqr does not match alpha-pulse)
    assert "in 16 run(s)" in out and reported == [{"workers": 2, "pdf": False, "progress": reported[0]["progress"],
                                                   "early": reported[0]["early"]}]
    assert reported[0]["early"].figures == {}  # the fake run.json files load as no run: nothing drawn ahead
    assert main(["validate", "--out", str(tmp_path / "c"), "--only", "*+law=lqr", "--no-report"]) == 0
    assert "in 6 run(s)" in capsys.readouterr().out  # the LQ baseline on the paper's three scenarios
    assert main(["validate", "--out", str(tmp_path / "b"), "--only", "beta-pulse", "--no-report"]) == 0
    assert len(reported) == 1 and "report:" not in capsys.readouterr().out


def test_summary_cells_say_pass_fail_findings_and_no_gate():
    from harness.cli.printing import summary_cell
    from harness.metrics import ClaimResult
    from harness.run import RunResult

    from harness.judging import counted

    def c(verdict, gating, claim_id="x"):
        return ClaimResult(claim_id, "f", "d", 1.0, "-", "<=", 0.5, verdict == "PASS", verdict, gating=gating)
    run = RunResult("s", "truth", "completed", "completed", "/r", (), 1.0)
    assert summary_cell(run, counted([c("PASS", True), c("FAIL", False)])) == "PASS, 1 finding"
    assert summary_cell(run, counted([c("FAIL", True), c("FAIL", True), c("FAIL", False), c("FAIL", False)])) == \
        "FAIL 2, 2 findings"
    assert summary_cell(run, counted([c("PASS", False), c("FAIL", False)])) == "no gate, 1 finding"  # beyond the paper
    assert summary_cell(run, counted([c("NOT EVALUATED", True)])) == "nothing judged"
    # the limiter ablation: its own claim gates; a FAIL of what the paper's roll gates on is expected
    assert summary_cell(run, counted([c("PASS", True, "limiter_matters"), c("FAIL", False)], ablation=True)) == \
        "PASS, 1 expected"
    assert summary_cell(None, []) == "not started"
    assert summary_cell(RunResult("s", "truth", "error", "crashed", "/r", (), 1.0), []) == "error"


@pytest.mark.parametrize("only,message", [("no-such*", "--only 'no-such*': matches none of validate's scenarios"),
                                          ("alpha-pulse,", "--only 'alpha-pulse,': expected comma-separated")])
def test_validate_only_matching_nothing_exits_2_in_one_line(only, message, tmp_path, capsys):
    assert main(["validate", "--out", str(tmp_path), "--only", only]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"error: {message}") and err.count("\n") == 1, err
    assert not any(tmp_path.iterdir())  # refused before anything is written


@pytest.mark.slow
def test_validate_terminal_on_real_runs_is_two_lines_per_run_at_most(tmp_path, capsys):
    """Issue 25's "done when", on the alpha pulse flown on both plants (--only, --no-report): each run one
    line (two if it did not complete), then the summary table and the overall line."""
    assert main(["validate", "--out", str(tmp_path), "--only", "alpha-pulse,alpha-pulse+law=lqr", "--no-report"]) == 0
    out = capsys.readouterr().out.splitlines()
    runs = [line for line in out if line.startswith("[")]
    # the paper's law and the LQ servo (validate's law variants, issue 22), on both plants
    assert len(runs) == 4 and all(" completed    PASS " in line for line in runs), out
    assert sum(" alpha-pulse " in line for line in runs) == sum(" alpha-pulse+law=lqr " in line for line in runs) == 2
    summary = out[out.index(next(line for line in out if line.startswith("summary"))):]
    assert len(out) <= 2 * len(runs) + len(summary) and len(summary) == 6, out
    assert summary[-1].startswith("overall: PASS - every gating verdict passes in 4 run(s)"), summary
    assert re.fullmatch(r"  alpha-pulse +PASS(, \d+ findings?)? +PASS(, \d+ findings?)?", summary[3]), summary
    assert re.fullmatch(r"  alpha-pulse\+law=lqr +no gate, \d+ findings? +no gate, \d+ findings?", summary[4]), summary
