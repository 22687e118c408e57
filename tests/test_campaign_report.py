"""Campaign reports and CLI (issue 25): the banner's words match the table's counts, --strict does what
its help says, numbers for people, map labels that never round a FAIL onto its threshold, the Monte
Carlo's pass rates with Wilson intervals, sensitivity plots and worst cases per failing criterion,
report.html / report.pdf, and `campaign rerun`'s fly line run as printed.

The campaigns are short truth-model runs (0.6 s); verdicts are then set in the table by hand where a
test needs a given mix (a gating FAIL, a non-gating FAIL, all PASS)."""

import json
import math
import shlex
import shutil

import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from harness.campaign import spec as cspec
from harness.campaign.runner import run_campaign
from harness.cli import main
from reports import campaign_text as ct

MC = """
name = "mc"
base = "alpha-pulse"
plants = ["truth"]
[set]
duration_s = 0.6
"commands.alpha_deg[0].duration_s" = 0.3
[dispersions]
samples = 5
seed = 3
[dispersions.parameters]
"condition.mach" = {dist = "uniform", low = 0.6, high = 0.8}
"condition.altitude_ft" = {dist = "uniform", low = 9000.0, high = 16000.0}
"""


@pytest.fixture(scope="module")
def mc(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("mc")
    (tmp / "mc.toml").write_text(MC)
    out = tmp / "out"
    run_campaign(cspec.load(tmp / "mc.toml"), out, workers=1, progress=False)
    return out


def _with_verdicts(src, dest, verdicts):
    """A copy of the campaign folder whose row i has the row verdict and criteria verdicts verdicts[i]:
    "pass-all" (every criterion PASS), "pass-gating" (one non-gating FAIL), "fail" (one gating FAIL)."""
    shutil.copytree(src, dest)
    table = pq.read_table(dest / "rows.parquet")
    rows = table.to_pylist()
    for row, kind in zip(rows, verdicts):
        crits = row["criteria"]
        for c in crits:
            c["verdict"], c["passed"] = "PASS", True
        if kind != "pass-all":
            crits[0]["verdict"], crits[0]["passed"], crits[0]["gating"] = "FAIL", False, kind == "fail"
            crits[0]["value"] = 0.0983
        row["verdict"] = "FAIL" if kind == "fail" else "PASS"
    pq.write_table(pa.Table.from_pylist(rows, schema=table.schema), dest / "rows.parquet")
    return dest


def test_banner_and_terminal_count_rows_in_the_same_words(mc, tmp_path, capsys):
    d = _with_verdicts(mc, tmp_path / "c", ["pass-all", "pass-all", "pass-gating", "fail", "pass-all"])
    assert main(["campaign", str(d / "campaign.toml"), "--out", str(d), "--resume", "--workers", "1"]) == 0
    printed = capsys.readouterr().out
    words = ("3 pass every criterion, 1 pass every gating criterion (a non-gating one fails), "
             "1 fail a gating criterion")
    assert f"rows:    {words}" in printed, printed
    assert main(["report", str(d), "--out", str(tmp_path / "rep")]) == 0
    html = (tmp_path / "rep" / "report.html").read_text()
    assert f"5 runs: {words}" in html
    assert not (tmp_path / "rep" / "campaign.html").exists()


@pytest.mark.parametrize("verdicts,rc", [(["pass-all"] * 4 + ["pass-gating"], 0), (["pass-all"] * 4 + ["fail"], 1),
                                         (["pass-all"] * 5, 0)])
def test_strict_exits_1_on_a_gating_fail_only(mc, tmp_path, capsys, verdicts, rc):
    """--strict's help: exit 1 unless every row passes every gating criterion; a non-gating FAIL does not."""
    d = _with_verdicts(mc, tmp_path / "c", verdicts)
    argv = ["campaign", str(d / "campaign.toml"), "--out", str(d), "--resume", "--workers", "1"]
    assert main(argv) == 0
    assert main(argv + ["--strict"]) == rc
    err = capsys.readouterr().err
    assert ("--strict: 1 of 5 rows do not pass every gating criterion" in err) == (rc == 1), err
    from harness.cli import build_parser
    helps = build_parser()._subparsers._group_actions[0].choices["campaign"].format_help()
    assert "a non-gating FAIL" in " ".join(helps.split())


def test_monte_carlo_report_has_pass_rates_sensitivity_and_worst_per_criterion(mc, tmp_path):
    d = _with_verdicts(mc, tmp_path / "c", ["pass-all", "fail", "pass-gating", "fail", "pass-all"])
    assert main(["report", str(d), "--out", str(tmp_path / "rep")]) == 0
    html = (tmp_path / "rep" / "report.html").read_text()
    for text in ("95 % interval (Wilson)", "Sensitivity, truth", "per failing criterion", "(3 FAILs)",
                 "vvroll campaign rerun"):
        assert text in html, text
    lo, hi = ct.wilson_interval(2, 5)
    assert f"{100 * lo:.1f} - {100 * hi:.1f} %" in html  # the failed criterion passed in 2 of 5 runs
    table = html[html.index("95 % interval (Wilson)"):]
    assert table.index("2 / 5") < table.index("5 / 5")  # the failing criteria first
    assert "condition.altitude_ft = " in html and " ft, condition.mach = M 0." in html  # numbers for people
    assert "e+04" not in html


def test_wilson_interval_against_its_formula():
    lo, hi = ct.wilson_interval(7, 10)  # by hand: centre 0.6445, half-width 0.2477
    assert lo == pytest.approx(0.396778, abs=1e-6) and hi == pytest.approx(0.892209, abs=1e-6)
    from scipy.stats import binomtest
    for k, n in ((0, 5), (5, 5), (31, 200)):
        ci = binomtest(k, n).proportion_ci(method="wilson")
        assert ct.wilson_interval(k, n) == pytest.approx((ci.low, ci.high), abs=1e-12)
    assert all(math.isnan(x) for x in ct.wilson_interval(0, 0))


@pytest.mark.parametrize("value,threshold,op,text", [(0.0983, 0.1, ">=", "0.098"), (0.1, 0.1, ">=", "0.10"),
                                                     (0.104, 0.1, ">=", "0.10"), (0.0996, 0.1, ">=", "0.0996"),
                                                     (0.09999999, 0.1, ">=", "<0.1"), (-0.0961, 0.1, ">=", "-0.10"),
                                                     (6.004, 6.0, ">=", "6.00"), (5.996, 6.0, ">=", "5.996")])
def test_cell_labels_never_round_a_fail_onto_the_threshold(value, threshold, op, text):
    assert ct.cell_text(value, threshold, op) == text


def test_numbers_for_people():
    assert ct.param_text("condition.altitude_ft", 15000.0) == "15,000 ft"
    assert ct.param_text("condition.mach", 0.7) == "M 0.70"
    assert ct.axis_value_text("condition.altitude_ft", 15000.0) == "15,000"
    assert ct.params_text(json.dumps({"condition.mach": 0.65, "failures[0].fraction": 0.31234})) == \
        "condition.mach = M 0.65, failures[0].fraction = 0.3123"


def test_rerun_prints_a_fly_line_that_works_as_printed_and_describes_the_row(mc, tmp_path, capsys):
    d = tmp_path / "c"
    shutil.copytree(mc, d)
    assert main(["campaign", "rerun", str(d), "2"]) == 0
    line = next(x for x in capsys.readouterr().out.splitlines() if x.startswith("the same with vvroll fly: "))
    argv = shlex.split(line.removeprefix("the same with vvroll fly: ").split("   #")[0])
    assert argv[:2] == ["vvroll", "fly"] and main(argv[1:]) == 0  # pasted: it flies, into the folder rerun filled
    from harness import scenario as scen
    s = scen.load(d / "rerun" / "row-2.toml")
    params = json.loads(pq.read_table(d / "rows.parquet").to_pandas().set_index("row_id").loc[2, "params_json"])
    assert s.description.startswith("Row 2 of campaign 'mc': the scenario 'alpha-pulse' with ")
    assert f"condition.mach = {params['condition.mach']:.6g}" in s.description and "on truth" in s.description
    assert "Paper Figs. 7-9" not in s.description  # the base's description is not the row's


def test_verdict_maps_tell_a_finding_from_a_gating_fail():
    import pandas as pd

    from reports.campaign_maps import VERDICT_TEXT, _verdict_value
    cells = pd.DataFrame({"verdict": ["PASS", "FAIL", "FAIL", "FAIL"], "gating": [True, True, False, None]})
    assert [VERDICT_TEXT[_verdict_value(c)] for _, c in cells.iterrows()] == ["PASS", "FAIL", "FIND", "FAIL"]
