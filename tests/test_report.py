"""The report: verdict banner first, table of contents, PDF with outline, captions and page
numbers, paper figure captions only on paper runs, user text escaped for matplotlib, several
configurations of one scenario compared, extension sections. Truth-plant runs only (~5 s)."""

import json
import math
import re
import shutil
from pathlib import Path

import pytest
from pypdf import PdfReader

from harness import metrics, scenario
from harness.run import run_scenario
from reports import figures, plots, sections
from reports.build import build_document, build_report, load_run
from reports.render import render_html


@pytest.fixture(scope="module")
def truth_runs(tmp_path_factory):
    """The three paper scenarios on the truth plant (shortened where no claim needs the time)."""
    root = tmp_path_factory.mktemp("runs")
    out = {}
    for name in ("vv-roll-rudder-failure", "alpha-pulse", "beta-pulse"):
        result = run_scenario(scenario.resolve(name), "truth", root / name)
        assert result.status == "completed", result.message
        out[name] = root / name
    return out


def _criterion(cid, value, threshold, passed, verdict=None):
    return {"claim_id": cid, "figure": "", "description": f"synthetic {cid}", "value": value, "unit": "-",
            "op": "<=", "threshold": threshold, "passed": passed, "verdict": verdict or ("PASS" if passed else "FAIL"),
            "group": "general"}


def _copy_with(src: Path, dst: Path, info_patch=None, criteria=None) -> Path:
    shutil.copytree(src, dst)
    if info_patch:
        info = json.loads((dst / "run.json").read_text())
        info_patch(info)
        (dst / "run.json").write_text(json.dumps(info))
    if criteria is not None:
        m = json.loads((dst / "metrics.json").read_text())
        m["criteria"] = criteria
        (dst / "metrics.json").write_text(json.dumps(m))
    return dst


@pytest.fixture(scope="module")
def paper_report(truth_runs, tmp_path_factory):
    """A report of the three paper runs, the roll carrying synthetic general criteria (one FAIL,
    one NOT EVALUATED), as metrics.json will have them (INTERFACES.md item 1)."""
    root = tmp_path_factory.mktemp("paper")
    roll = _copy_with(truth_runs["vv-roll-rudder-failure"], root / "roll", criteria=[
        _criterion("departure_bounds", 0.5, 1.0, True), _criterion("least_damping", 0.3, 0.1, False),
        _criterion("realtime_p99", float("nan"), 1.0, False, "NOT EVALUATED")])
    # the other two without general criteria (as older runs), so the banner counts the synthetic ones
    dirs = [roll, _copy_with(truth_runs["alpha-pulse"], root / "alpha", criteria=[]),
            _copy_with(truth_runs["beta-pulse"], root / "beta", criteria=[])]
    html, pdf = build_report(dirs, root / "report", generated="TEST")
    return html, pdf


def test_html_opens_on_the_verdict_then_matrix_then_contents_then_body_then_appendices(paper_report):
    html, _ = paper_report
    text = html.read_text()
    n_claims = sum(len(metrics.CLAIMS[k]) for k in ("roll", "alpha_pulse", "beta_pulse"))
    banner = text.index('class="banner"')
    assert banner < text.index('class="matrix') < text.index("What did not pass, in full") < text.index("Contents") \
        < text.index('id="scenarios"') < text.index('id="appendix-figures"') < text.index('id="provenance"')
    head = text[banner:text.index("Contents")]
    # one overall line: the synthetic gating FAIL makes it FAIL, named with its value
    assert "overall verdict: FAIL — 1 gating FAIL" in head
    assert "vv-roll-rudder-failure on truth: least_damping 0.3 (needs &lt;= 0.1)" in head
    assert f"paper claims: {n_claims}/{n_claims} PASS on truth" in head
    assert "general criteria: 1/3 PASS on truth (1 FAIL, 1 not evaluated)" in head
    assert "runs: 3 runs on truth, all completed" in head
    assert "…" not in head  # nothing cut off
    # each scenario's page holds its verdicts; rows passing everywhere are folded, the FAIL row kept
    assert len(re.findall(r"<h4>[0-9.]+ Verdicts of this scenario</h4>", text)) == 3
    assert ">least_damping<" in text and ">departure_bounds<" not in text and "departure_bounds 0.5" in text
    # the table of contents links to every top-level and scenario section
    for anchor in re.findall(r'<section id="([^"]+)"', text):
        if anchor in {"scenarios", "appendix-figures", "provenance"}:
            assert f'href="#{anchor}"' in text, anchor


def test_the_first_page_matrix_lists_every_runs_verdicts_with_the_failing_value(paper_report, truth_runs):
    """A FAIL in one run shows in the matrix, in its run's row, red, with its measured value; every run has
    a row and every verdict is counted in it."""
    from reports import front
    dirs = [paper_report[0].parent.parent / n for n in ("roll", "alpha", "beta")]
    runs = [load_run(d) for d in dirs]
    doc = build_document(runs, "TEST")
    table = doc.front[0]
    assert table.css == "matrix" and table.header[0] == "run"
    rows = {row[0].text: row for row in table.cells()}
    assert set(rows) == {"vv-roll-rudder-failure", "alpha-pulse", "beta-pulse"}
    for label, row in rows.items():
        run = next(r for r in runs if r["label"] == label)
        n = len(run["metrics"]["claims"]) + len(run["metrics"].get("criteria") or [])
        counted = sum(int(c.text.split("\n")[0].split("/")[1]) for c in row[1:] if c.text != "—")
        assert counted == n, (label, counted, n)
    other = table.header.index("other")  # the synthetic criteria have no category
    cell = rows["vv-roll-rudder-failure"][other]
    assert cell.css == "fail" and cell.text.startswith("✗\u00a01/3") and "✗\u00a0least_damping 0.3" in cell.text
    assert "○\u00a0realtime_p99" in cell.text
    assert rows["alpha-pulse"][table.header.index("paper claims")].text.startswith("✓\u00a0")
    listing = doc.front[2].items
    assert any(i.startswith("✗ least_damping — FAIL, needs <= 0.1") and "vv-roll-rudder-failure 0.3" in i
               for i in listing)


def test_folding_keeps_every_row_that_does_not_pass_and_names_the_folded_ones():
    from reports import verdicts
    case = {"label": "roll", "runs": {}}

    def row(cid, verdict, value):
        cell = {"value": value, "verdict": verdict, "kind": verdict, "css": "", "gating": True, "note": "",
                "text": verdict}
        return {"case": case, "claim": {"claim_id": cid, "unit": "s", "op": "<=", "threshold": 1.0,
                                        "description": f"what {cid} judges"},
                "cells": {"truth": cell, "jsbsim": dict(cell, verdict="PASS", text="PASS")}}
    rows = [row("a", "PASS", 0.5), row("b", "FAIL", 2.5), row("c", "PASS", 0.25), row("d", "NOT EVALUATED", 0.0)]
    table = verdicts.table_for(rows, ["truth", "jsbsim"], "t", "category", fold=True)
    claims = [r[0].text for r in table.cells()]
    assert claims == ["b", "d", "folded"]  # the FAIL (on one plant) and the NOT EVALUATED kept, in order
    assert "2 PASS on every plant (truth | jsbsim): a 0.5 | 0.5 s; c 0.25 | 0.25 s" in table.cells()[-1][-1].text
    assert len(verdicts.table_for(rows, ["truth", "jsbsim"], "t", "category").rows) == 4  # not folded: all


def test_pdf_has_outline_captions_page_numbers_and_sane_length(paper_report):
    _, pdf = paper_report
    reader = PdfReader(str(pdf))
    assert 8 <= len(reader.pages) <= 80, len(reader.pages)

    def titles(outline):
        for item in outline:
            yield from titles(item) if isinstance(item, list) else [item.title]
    outline = list(titles(reader.outline))
    for title in ("Scenarios", "vv-roll-rudder-failure", "alpha-pulse", "beta-pulse", "Verdicts of this scenario",
                  "Appendix A: further figures", "Appendix B: provenance", "Settings", "Derivative set"):
        assert any(title in t for t in outline), (title, outline)
    first = reader.pages[0].extract_text()
    assert "overall verdict:" in first and "paper claims:" in first and "general criteria:" in first
    assert "Table 1." in first  # the matrix
    pages = [p.extract_text() for p in reader.pages]
    text = "\n".join(pages)
    for n in range(2, 13):  # every one of the paper's Figs. 2-12 reproduced and captioned
        assert re.search(rf"Figure \d+\. Paper Fig\. {n}:", text), f"Fig. {n}"
    assert f"page 2 of {len(pages)}" in pages[1]
    assert "Claims of this scenario's runs" in text


def test_pdf_opens_on_what_did_not_pass_and_prints_every_non_pass_value(paper_report):
    """Every verdict that did not pass, of every run in the report, is printed with its measured value, and the
    full list is in the first pages."""
    from reports.verdicts import fmt
    _, pdf = paper_report
    pages = [" ".join(p.extract_text().replace("\u200b", "").split()) for p in PdfReader(str(pdf)).pages]
    assert "What did not pass, in full" in " ".join(pages[:3])
    text = " ".join(pages)
    seen = 0
    for run in ("roll", "alpha", "beta"):
        m = json.loads((pdf.parent.parent / run / "metrics.json").read_text())
        for c in m["claims"] + m["criteria"]:
            if c["verdict"] != "PASS":
                seen += 1
                assert c["claim_id"] in text and fmt(c["value"]) in text, (run, c["claim_id"], fmt(c["value"]))
    assert seen >= 2  # the synthetic FAIL and NOT EVALUATED at least


def _custom_run(truth_runs, root: Path, name: str, target=None) -> Path:
    """The paper's roll copied as a custom run, its general criteria judged again as written (with
    target_bank_deg when given), so its metrics.json carries the targets the figures draw."""
    from harness.criteria import CriteriaChoice, as_dicts, judge
    src = truth_runs["vv-roll-rudder-failure"]
    choice = CriteriaChoice(values=(("target_bank_deg", target),) if target is not None else ())
    crit = as_dicts(judge(metrics.read_history(src), metrics.read_modes(src), None, status="completed",
                          choice=choice, failure_t_s=1.0))

    def patch(info):
        info["scenario"].update(name=name, group="custom", claims=None, description="user's own <b>run</b>")
    return _copy_with(src, root / name.replace("$", "d").replace("^", "c"), patch, criteria=crit)


def _drawn(fig, label):
    """The y values of the horizontal lines a figure draws under a legend label (axhline/plot lines and
    the hlines of a windowed band)."""
    ys = {round(float(y), 9) for ax in fig.axes for line in ax.get_lines()
          if line.get_label() == label and len(set(line.get_xdata())) > 1 for y in line.get_ydata()}
    ys |= {round(float(seg[0][1]), 9) for ax in fig.axes for c in ax.collections if c.get_label() == label
           for seg in c.get_segments()}
    return sorted(ys)


def test_custom_runs_get_no_paper_captions_or_paper_lines(truth_runs, tmp_path):
    run = load_run(_custom_run(truth_runs, tmp_path, "my-60-roll", target=-60.0))
    run.update(label="my-60-roll", case_index=0)
    series = plots.make_series([run], by_case=False)
    targets = figures.run_targets([run], claims=False)
    specs = [(n, c, figures._with_targets(p, targets)) for n, c, p in figures._specs("roll", False, run["info"], series)]
    refs = [ref for _, _, panels in specs for p in panels for ref in p.refs]
    assert not any("paper" in ref.label for ref in refs)
    bank = [ref for ref in refs if ref.label.startswith("roll: target")]
    assert sorted(ref.y for ref in bank if ref.t is None) == [-66.0, -54.0]  # the run's own target, +/- 6 deg
    assert not any(ref.y in (72.0, -72.0) for ref in refs)
    # no target given: where the prefiltered command integrates to (the criterion's number, not recomputed)
    run = load_run(_custom_run(truth_runs, tmp_path, "my-roll"))
    crit = next(c for c in run["metrics"]["criteria"] if c["claim_id"] == "roll_bank_capture")
    assert -72.0 < crit["target"]["value"] < -60.0 and "integrates to" in crit["note"]
    paper_specs = figures._specs("roll", True, run["info"], series)
    assert any(ref.y == -72.0 for _, _, panels in paper_specs for p in panels for ref in p.refs)
    html, _ = build_report([tmp_path / "my-60-roll"], tmp_path / "report", generated="TEST")
    text = html.read_text()
    assert "Paper Fig." not in text and "user&#39;s own &lt;b&gt;run&lt;/b&gt;" in text


def test_the_figure_draws_the_target_the_criterion_judged(truth_runs, tmp_path):
    """The issue's bug: the verdict judged +90 deg while the figure drew +70.8 deg. The bank panel's band,
    deadline and the beta band about beta_HQ are the criterion's own numbers, read from metrics.json."""
    run = load_run(_custom_run(truth_runs, tmp_path, "my-60-roll", target=-60.0))
    run.update(label="my-60-roll", case_index=0)
    crit = {c["claim_id"]: c for c in run["metrics"]["criteria"]}
    cap, beta = crit["roll_bank_capture"]["target"], crit["roll_beta_excursion"]["target"]
    assert cap["value"] == -60.0 and cap["tol"] == 6.0 and cap["deadline_s"] == pytest.approx(3.0)
    series = plots.make_series([run], by_case=False)
    specs = figures._specs("roll", False, run["info"], series)
    fig4 = next(p for n, _, p in specs if n == "Fig. 4")
    fig = plots.overlay(series, figures._with_targets(fig4, figures.run_targets([run])), "bank")
    drawn = _drawn(fig, cap["label"])
    assert drawn == [-66.0, -54.0]  # the band the criterion judged
    assert any(line.get_label() == cap["label"] and list(line.get_xdata()) == [cap["deadline_s"]] * 2
               for ax in fig.axes for line in ax.get_lines())  # its deadline
    fig3 = next(p for n, _, p in specs if n == "Fig. 3")
    fig = plots.overlay(series, figures._with_targets(fig3, figures.run_targets([run])), "angles")
    line = next(line for ax in fig.axes for line in ax.get_lines() if line.get_label() == beta["label"])
    df = run["df"]
    m = (df.t_s.values >= beta["t0_s"] - 1e-9) & (df.t_s.values <= beta["t1_s"] + 1e-9)
    assert list(line.get_ydata()) == pytest.approx(list(df.beta_hq_deg.values[m] + beta["tol"]), abs=1e-12) or \
        list(line.get_ydata()) == pytest.approx(list(df.beta_hq_deg.values[m] - beta["tol"]), abs=1e-12)


def test_the_paper_figures_draw_the_paper_claims_as_judged(truth_runs):
    """The paper's Fig. 4 band and Fig. 6 rate bound are the claims' own (bank within 6 deg of -72 deg after
    3 s; peak rate <= 1.05 rad/s, which the figure used to draw as the LP's 1 rad/s)."""
    run = load_run(truth_runs["vv-roll-rudder-failure"])
    run.update(label="vv-roll-rudder-failure", case_index=0)
    claims = {c["claim_id"]: c for c in run["metrics"]["claims"]}
    held = claims["bank_held_after_3s"]["target"]
    assert (held["value"], held["tol"], held["t0_s"]) == (-72.0, 6.0, 3.0)
    series = plots.make_series([run], by_case=False)
    rate = figures._claim_threshold([run], "surface_rates_limited")
    specs = figures._specs("roll", True, run["info"], series, rate)
    targets = figures.run_targets([run])
    fig4 = next(p for n, _, p in specs if n == "Fig. 4")
    assert _drawn(plots.overlay(series, figures._with_targets(fig4, targets), "bank"), held["label"]) == [-78.0, -66.0]
    fig6 = next(p for n, _, p in specs if n == "Fig. 6")
    assert rate == claims["surface_rates_limited"]["threshold"] == metrics.RATE_LIMIT_RAD_S
    assert {ref.y for p in fig6 for ref in p.refs if ref.label.startswith("paper")} == {rate, -rate}


def test_user_text_reaching_matplotlib_is_escaped(truth_runs, tmp_path):
    """A scenario named `$x^$` (invalid mathtext) and a label full of TeX must not crash the report."""
    def patch(info):
        info["scenario"].update(name="$x^$", group="custom")
        info["label"] = r"$\alpha_{$ run"
    src = _copy_with(truth_runs["alpha-pulse"], tmp_path / "weird", patch)
    html, pdf = build_report([src], tmp_path / "report", generated="TEST")
    text = html.read_text()
    assert "$x^$" in text and r"$\alpha_{$ run" in text
    printed = " ".join(" ".join(p.extract_text() for p in PdfReader(str(pdf)).pages).replace("\u200b", "").split())
    assert "$x^$" in printed and r"$\alpha_{$ run" in printed  # Typst reads text as text, never as markup
    assert plots.escape("$x^$") == r"\$x^\$"


@pytest.fixture(scope="module")
def comparison_report(truth_runs, tmp_path_factory):
    """alpha-pulse twice on truth: as built, and with half the elevator at 1 s (no run labels:
    the report makes them from the differing settings)."""
    root = tmp_path_factory.mktemp("compare")
    s = scenario.resolve("alpha-pulse")
    raw = scenario.to_raw(s)
    raw["failures"] = [{"surface": "elevator", "fraction": 0.5, "t_s": 1.0}]
    raw["group"] = "paper"
    damaged = scenario.from_dict(raw, "test")
    result = run_scenario(damaged, "truth", root / "damaged")
    assert result.status == "completed"
    for d in (truth_runs["alpha-pulse"], root / "damaged"):
        info = json.loads((d / "run.json").read_text())
        # every run has a label (INTERFACES.md 1): the built-in's is its name, the edited one's says what changed
        assert info["label"] == "alpha-pulse" if d != root / "damaged" else info["label"].startswith("alpha-pulse+")
    dirs = [truth_runs["alpha-pulse"], root / "damaged"]
    return dirs, build_report(dirs, root / "report", generated="TEST")


def test_two_runs_of_one_scenario_are_distinct_with_a_difference_table(comparison_report):
    dirs, (html, pdf) = comparison_report
    runs = [load_run(d) for d in dirs]
    doc = build_document(runs, "TEST")
    labels = [r["label"] for r in runs]
    assert len(set(labels)) == 2 and labels[0] != labels[1], labels
    assert all(lab.startswith("alpha-pulse") for lab in labels)
    # distinct series styles in every figure of the scenario
    series = plots.make_series(runs, by_case=True)
    assert series[0].color != series[1].color
    text = html.read_text()
    assert "Comparison of the runs" in text and "Difference table against the baseline" in text
    # both runs' verdicts are listed: the baseline's claims do not disappear
    n_rows = len(re.findall(r"<td class=\"\">alpha_tracks_hq_model</td>", text))
    assert n_rows >= 2, n_rows  # the damaged run's FAIL in the scenario's table, plus the comparison table
    va0 = next(c["value"] for c in json.loads((dirs[0] / "metrics.json").read_text())["claims"]
               if c["claim_id"] == "alpha_tracks_hq_model")
    assert f"alpha_tracks_hq_model {format(va0, '.4g')}" in text  # the baseline's PASS, folded with its value
    for lab in labels:
        assert f"{lab} · truth" in text
    # the difference table names the setting that differs and the change in a measured value
    assert "scenario.failures" in text
    base = json.loads((dirs[0] / "metrics.json").read_text())["claims"]
    other = json.loads((dirs[1] / "metrics.json").read_text())["claims"]
    va = next(c["value"] for c in base if c["claim_id"] == "alpha_tracks_hq_model")
    vb = next(c["value"] for c in other if c["claim_id"] == "alpha_tracks_hq_model")
    assert not math.isclose(va, vb)
    assert format(vb - va, ".4g") in text
    assert "2 configurations" in text
    if pdf is not None:
        assert "Comparison of the runs" in "\n".join(p.extract_text() for p in PdfReader(str(pdf)).pages)


def test_run_labels_from_run_json_name_the_series(truth_runs, tmp_path):
    a = _copy_with(truth_runs["alpha-pulse"], tmp_path / "a", lambda i: i.update(label="alpha-pulse"))
    b = _copy_with(truth_runs["alpha-pulse"], tmp_path / "b", lambda i: i.update(label="alpha-pulse+elevator=0.5@1"))
    runs = [load_run(a), load_run(b)]
    doc = build_document(runs, "TEST")
    assert [r["label"] for r in runs] == ["alpha-pulse", "alpha-pulse+elevator=0.5@1"]
    assert [r["case_index"] for r in runs] == [0, 1]
    html = render_html(doc)
    assert "no setting differs" in html  # same settings: said, not hidden


def test_extension_sections_are_added_without_editing_build(truth_runs, tmp_path):
    @sections.section_builder(order=10)
    def _plant_options(runs):
        from reports.document import Section, Table
        return Section("Plant options (test)", [Table(["run", "plant"], [[r["label"], r["plant"]] for r in runs])])

    @sections.section_builder(order=20)
    def _broken(runs):
        raise RuntimeError("boom")

    try:
        html, _ = build_report([truth_runs["beta-pulse"]], tmp_path / "r", generated="TEST")
    finally:
        sections.BUILDERS[:] = [b for b in sections.BUILDERS if b[2] not in (_plant_options, _broken)]
    text = html.read_text()
    assert text.index("Plant options (test)") < text.index('id="provenance"')
    assert "section failed" in text and "RuntimeError: boom" in text


def test_banner_counts_gating_fails_findings_and_info_apart():
    """A FAIL that does not gate is a "finding" (amber), a machine-dependent one "info" (plain): neither
    reads as a red FAIL."""
    from harness.criteria import MACHINE_DEPENDENT
    from reports import verdicts
    assert verdicts.MACHINE_DEPENDENT == MACHINE_DEPENDENT
    case = {"label": "roll", "runs": {}}

    def row(cid, verdict, gating):
        kind, text, css = verdicts.shown({"claim_id": cid, "verdict": verdict}, gating)
        cell = {"value": 1.0, "verdict": verdict, "kind": kind, "css": css, "gating": gating, "note": "what happened",
                "text": text}
        return {"case": case, "claim": {"claim_id": cid, "unit": "s", "op": "<=", "threshold": 0.5},
                "cells": {"truth": cell, "jsbsim": dict(cell)}}
    line = verdicts.banner_line("general criteria", [row("a", "PASS", True), row("b", "FAIL", False)],
                                ["truth", "jsbsim"])
    assert line.headline == "1/2 PASS on both plants (2 findings)"
    assert line.details == ["b finding (FAIL, not gating) on 2 runs: roll on truth, roll on jsbsim"]
    assert line.css == "warn"  # a finding, not a gate
    line = verdicts.banner_line("general criteria", [row("a", "PASS", True), row("real_time_margin", "FAIL", False)],
                                ["truth", "jsbsim"])
    assert line.headline == "1/2 PASS on both plants (2 info)" and line.css == "pass"
    assert line.details == ["real_time_margin info (machine-dependent, not gating) on 2 runs: roll on truth, roll on "
                            "jsbsim"]
    line = verdicts.banner_line("general criteria", [row("a", "PASS", True), row("b", "FAIL", True)],
                                ["truth", "jsbsim"])
    assert line.css == "fail" and line.headline == "1/2 PASS on both plants (2 FAIL)"
    assert any("roll on truth: b FAIL" in d and d.endswith(": what happened") for d in line.details)
    line = verdicts.banner_line("general criteria", [row("b", "FAIL", False), row("c", "FAIL", True)], ["truth"])
    assert "c FAIL" in line.details[0] and "b finding" in line.details[-1]
    assert verdicts.shown({"verdict": "FAIL"}, False)[2] != verdicts.shown({"verdict": "FAIL"}, True)[2]


def test_an_extension_module_that_fails_to_import_is_reported_not_fatal(monkeypatch):
    import importlib
    real = importlib.import_module

    def flaky(name, *a, **k):
        if name == "reports.campaign":
            raise ImportError("no module named dask_frobnicate")
        return real(name, *a, **k)
    monkeypatch.setattr(sections.importlib, "import_module", flaky)
    monkeypatch.setattr(sections.pkgutil, "iter_modules",
                        lambda path: [type("M", (), {"name": "campaign"})()])
    out = sections.extension_sections([])
    assert any("reports.campaign: module failed to import" in s.title for s in out)


def test_the_ablations_general_criteria_do_not_gate():
    """As vvroll validate: the no-limiter roll gates only on limiter_matters (its rates must break); its rate
    FAIL is expected by the ablation (harness.verdict_kinds), shown as such, neither a finding nor dropped."""
    import pandas as pd
    from reports import verdicts
    run = {"metrics": {"criteria": [_criterion("aileron_rate_peak", 4.2, 1.4, False)]}, "ablation": True,
           "info": {"status": "completed"}, "df": pd.DataFrame()}
    rows = verdicts.rows_for([{"label": "roll-no-limiter", "runs": {"truth": run}}], ["truth"], "criteria")
    cell = rows[0]["cells"]["truth"]
    assert cell["verdict"] == "FAIL" and not cell["gating"] and cell["kind"] == "expected"
    assert cell["text"] == "expected by the ablation (FAIL, not gating)"
    line = verdicts.banner_line("general criteria", rows, ["truth"])
    assert line.headline == "0/1 PASS on truth (1 expected by the ablation)" and line.css == "pass"


def test_a_comparison_of_laws_has_one_legend_entry_per_run_and_plant_and_one_column_per_run(truth_runs, tmp_path):
    """Issue 22's runs of one scenario under different laws ("+law=lqr", "+linearization=frozen"): a shared
    legend naming each run once (colour) and each plant once (line style), a difference table with one column
    per run."""
    from reports import comparison
    from reports.cases import assign_cases
    labels = ["beta-pulse", "beta-pulse+law=lqr", "beta-pulse+linearization=frozen"]
    dirs = [_copy_with(truth_runs["beta-pulse"], tmp_path / f"r{i}", lambda info, lab=lab: info.update(label=lab))
            for i, lab in enumerate(labels)]
    runs = [load_run(d) for d in dirs]
    cases = assign_cases(runs)
    assert [c["label"] for c in cases] == labels
    series = plots.make_series(runs, by_case=True)
    specs = figures._specs("beta_pulse", True, runs[0]["info"], series)
    fig = plots.overlay(series, specs[0][2], "beta")
    legend = [t.get_text() for t in fig.legends[0].get_texts()]
    for lab in labels:
        assert legend.count(lab) == 1, legend
    assert legend.count("truth") == 1 and not any(" · " in t for t in legend), legend
    assert not any(ax.get_legend() for ax in fig.axes)  # no legend over the traces
    sec = comparison.comparison_section(cases, ["truth"])
    table = next(b for b in sec.blocks if getattr(b, "caption", "").startswith("Difference table"))
    assert table.header == ["quantity", "plant", "baseline: beta-pulse", "beta-pulse+law=lqr (Δ vs baseline)",
                            "beta-pulse+linearization=frozen (Δ vs baseline)"]
    assert all(len(row) == len(table.header) for row in table.rows)
    assert len({row[0] for row in table.rows}) == len(table.rows)  # one row per quantity: the runs are columns


def test_a_target_judged_on_both_plants_has_one_legend_entry(truth_runs, tmp_path):
    """Issue 25: each plant's own target of one criterion ("β step 1: +6.01° ±0.60°" on truth, "+5.98°" on
    JSBSim, from each plant's trim β) is one legend entry naming both values, in one colour; the lines drawn
    stay each plant's own. The β tracking figure of this pair had 18 entries (each step target twice, pilot and
    HQ model twice; validate's beta-pulse 19), now 12."""
    from harness.criteria import as_dicts, judge_info
    src = truth_runs["beta-pulse"]
    jsb = _copy_with(src, tmp_path / "jsbsim", lambda info: info.update(plant="jsbsim"))
    hist = metrics.read_history(jsb)
    for col in ("beta_deg", "beta_pilot_deg", "beta_hq_deg", "beta_ref_deg"):
        hist[col] -= 0.03  # another trim beta: the plant's own step targets
    hist.to_csv(jsb / "history.csv", index=False)
    info = json.loads((jsb / "run.json").read_text())
    m = json.loads((jsb / "metrics.json").read_text())
    m["criteria"] = as_dicts(judge_info(hist, metrics.read_modes(jsb), None, info))
    (jsb / "metrics.json").write_text(json.dumps(m))
    runs = [load_run(src), load_run(jsb)]
    for r in runs:
        r.update(label="beta-pulse", case_index=0)
    series = plots.make_series(runs, by_case=False)
    targets = figures.run_targets(runs)
    step1 = [t for t in targets if t["label"].startswith("β step 1: +")]
    assert len(step1) == 2 and step1[0]["label"] != step1[1]["label"], step1  # each plant's own
    panels = figures._with_targets(figures._specs("beta_pulse", True, runs[0]["info"], series)[0][2], targets)
    fig = plots.overlay(series, panels, "beta")
    legend = [t.get_text().replace("\n", " ") for t in fig.legends[0].get_texts()]
    assert legend.count("pilot") == 1 and legend.count("HQ model") == 1 and not any("(JSBSim)" in t for t in legend)
    one = [t for t in legend if t.startswith("β step 1: +")]
    values = [re.search(r"[+-]\d+\.\d+", t["label"]).group() for t in step1]
    assert one == [f"β step 1: {values[0]}/{values[1]}° ±0.60°, reached by 2.00 s"], legend
    for prefix in ("β step 1: overshoot", "β step 2: +", "β step 2: overshoot", "α hold"):
        assert sum(t.startswith(prefix) for t in legend) <= 1, (prefix, legend)
    assert len(legend) == 12, legend
    # both plants' lines are drawn, in one colour (the entry's)
    from matplotlib.colors import to_rgba
    lines = [ln for ax in fig.axes for ln in ax.get_lines() if ln.get_label() in {t["label"] for t in step1}]
    assert {ln.get_label() for ln in lines} == {t["label"] for t in step1}
    assert len({to_rgba(ln.get_color(), ln.get_alpha()) for ln in lines}) == 1
    assert _drawn(fig, step1[0]["label"]) != _drawn(fig, step1[1]["label"])


def _figures_of(section):
    from reports.document import Figure, Section
    for b in section.blocks:
        if isinstance(b, Figure):
            yield b
        elif isinstance(b, Section):
            yield from _figures_of(b)


def test_the_appendix_holds_the_figures_not_in_the_body(truth_runs):
    runs = [load_run(truth_runs[n]) for n in ("vv-roll-rudder-failure", "alpha-pulse")]
    doc = build_document(runs, "TEST")
    body = next(s for s in doc.sections if s.anchor == "scenarios")
    appendix = next(s for s in doc.sections if s.anchor == "appendix-figures")
    shown, more = list(_figures_of(body)), list(_figures_of(appendix))
    assert shown and more and all(f.key for f in shown) and not any(f.key for f in more)
    for name, r in zip(("vv-roll-rudder-failure", "alpha-pulse"), runs):
        every = figures.scenario_figures([r], by_case=False)
        page = next(s for s in body.subsections() if s.title == name)
        extra = next(s for s in appendix.subsections() if s.title == name)
        assert [f.caption for f in _figures_of(page)] + [f.caption for f in _figures_of(extra)] == \
            [f.caption for f in every if f.key] + [f.caption for f in every if not f.key]
        assert figures.page_height_in([f for f in every if f.key]) <= figures.PAGE_IN  # one page
    roll_page = next(s for s in body.subsections() if s.title == "vv-roll-rudder-failure")
    assert [f.paper_figure for f in _figures_of(roll_page)] == ["Fig. 2", "Fig. 3", "Fig. 4", "Fig. 6"]


def test_the_figure_mark_is_the_verdict_judged_on_what_it_draws(truth_runs, tmp_path):
    """A FAIL on the bank (roll_bank_capture's target is on phi) marks the bank figure red with its measured
    value, and no figure that does not draw phi; a figure whose verdicts all pass is marked PASS."""
    from reports import marks

    def fail_capture(m):
        for c in m["criteria"]:
            if c["claim_id"] == "roll_bank_capture":
                c.update(verdict="FAIL", passed=False, value=9.99, gating=True)
        return m
    src = _custom_run(truth_runs, tmp_path, "my-roll", target=-72.0)
    m = json.loads((src / "metrics.json").read_text())
    (src / "metrics.json").write_text(json.dumps(fail_capture(m)))
    run = load_run(src)
    run.update(label="my-roll", case_index=0)
    figs = figures.scenario_figures([run], by_case=False)
    on_phi = [f for f in figs if ("history", "phi_deg") in f.signals]
    assert on_phi and all(f.mark.kind == "FAIL" and f.mark.css == "fail" for f in on_phi)
    assert any("roll_bank_capture FAIL: 9.99 s (truth)" in item for f in on_phi for item in f.mark.items)
    assert on_phi[0].key  # a failing figure is on the scenario's page
    for f in figs:
        judged = [verdicts_kind for verdicts_kind in
                  (marks.verdicts.kind_of(run, "criteria", c) for c in run["metrics"]["criteria"]
                   if (c.get("target") and (c["target"].get("table", "history"), c["target"]["signal"]) in f.signals)
                   or c.get("figure") in f.categories)]
        assert (f.mark is None) == (not judged)
        if judged:
            assert f.mark.kind == marks.worst(judged), (f.caption, f.mark.kind, judged)
    rates = next(f for f in figs if ("history", "da_rate_rad_s") in f.signals)
    assert rates.mark.kind == "PASS" and rates.mark.symbol == "✓"
    html = render_html(build_document([load_run(src)], "TEST"))
    assert '<div class="mark fail"><span class="symbol">✗</span>' in html
