"""The PDF's condensed tables (Table.printed): the HTML keeps every row; the print folds rows that pass
everywhere to their names, keeps every row that did not pass with its measured values, and says where the
full table is. Synthetic runs (no flying: ~1 s)."""

import re

import pandas as pd
import pytest

from reports.comparison import comparison_section
from reports.document import Document, Section, Table
from reports.render import render_html


def _verdict(cid, value, verdict, gating=True, unit="deg"):
    return {"claim_id": cid, "figure": "", "description": f"what {cid} judges", "value": value, "unit": unit,
            "op": "<=", "threshold": 1.0, "passed": verdict == "PASS", "verdict": verdict, "gating": gating}


def _run(label, plant, claims, criteria):
    return {"label": label, "plant": plant, "scenario": "alpha-pulse", "ablation": False, "df": pd.DataFrame(),
            "info": {"status": "completed", "label": label, "scenario": {"name": "alpha-pulse", "label": label}},
            "metrics": {"claims": claims, "criteria": criteria}}


def _cases():
    """alpha-pulse in two configurations on two plants: claim a passes everywhere; b fails (gating) on the
    second run's jsbsim; criterion c passes everywhere; d is a finding (not gating) on the baseline's truth."""
    cases = []
    for label, b_jsb, d_truth in (("alpha-pulse", ("PASS", 0.25), ("FAIL", 3.75)),
                                  ("alpha-pulse+law=lqr", ("FAIL", 2.5), ("PASS", 0.5))):
        runs = {}
        for plant in ("truth", "jsbsim"):
            b = b_jsb if plant == "jsbsim" else ("PASS", 0.125)
            d = d_truth if plant == "truth" else ("PASS", 0.0625)
            runs[plant] = _run(label, plant, [_verdict("a_claim", 0.5, "PASS"), _verdict("b_claim", b[1], b[0])],
                               [_verdict("c_crit", 0.75, "PASS"), _verdict("d_crit", d[1], d[0], gating=False)])
        cases.append({"label": label, "scenario": "alpha-pulse", "group": "paper", "runs": runs})
    return cases


def _tables(section):
    return {b.caption.split(" ")[0] + " " + b.caption.split(" ")[1]: b for b in section.blocks if isinstance(b, Table)}


def _printed(doc, folder):
    """What the PDF is typeset from (reports.pdf.document_data): its texts, one a line, and its cells' texts."""
    from reports import pdf
    data = pdf.document_data(doc, folder)
    texts, cells = [], []

    def walk(x):
        if isinstance(x, dict):
            if "rows" in x:
                cells.extend(c[0].replace(pdf.ZWSP, "") for row in x["rows"] for c in row)
            for v in x.values():
                walk(v)
        elif isinstance(x, list):
            for v in x:
                walk(v)
        elif isinstance(x, str):
            texts.append(x.replace(pdf.ZWSP, ""))
    walk(data)
    return "\n".join(texts), cells


def _rendered(section, tmp_path):
    """The screen HTML, and the print's texts and cells."""
    doc = Document("Print test", [], [], [Section("Scenarios", [section])], "GEN")
    return (render_html(doc), *_printed(doc, tmp_path))


def test_the_comparison_tables_fold_in_print_what_passes_everywhere_and_keep_every_other_value(tmp_path):
    from reports.scenario_page import scenario_pages
    page, _ = scenario_pages("alpha-pulse", _cases(), ["truth", "jsbsim"], figs=[])
    sec = page.subsections()[-1]
    assert sec.title == "Comparison of the runs"
    tables = _tables(sec)
    verdicts, differences = tables["Each run's"], tables["Difference table"]
    # the HTML's tables: every verdict row (4) and every (verdict, plant) row (8), as before
    assert [r[0] for r in verdicts.rows] == ["a_claim", "b_claim", "c_crit", "d_crit"]
    assert len(differences.rows) == 8
    # print: each run's verdicts not repeated (the scenario's verdict tables and the difference table hold them);
    # the difference table keeps the rows with something not passing, whole, and names the rest
    assert verdicts.printed.rows == [] and verdicts.printed.header == []
    assert "the 2 verdicts that did not pass on every run and plant are in this scenario's verdict tables" in \
        verdicts.printed.note and "the 2 that pass on every run and plant are named" in verdicts.printed.note
    assert [(r[0].split(" ")[0], r[1]) for r in differences.printed.rows] == \
        [("b_claim", "truth"), ("b_claim", "jsbsim"), ("d_crit", "truth"), ("d_crit", "jsbsim")]
    assert "the 2 verdicts that pass on every run and plant" in differences.printed.note
    assert "paper claims: a_claim; general criteria: c_crit." in differences.printed.note
    screen, paper, cells = _rendered(page, tmp_path)
    assert "Folded in print" not in screen and "Condensed in print" not in screen
    assert screen.count(">a_claim</td>") == 1 and "a_claim" not in cells and "b_claim" in cells
    # every value that did not pass is printed with its verdict; the full tables are named
    for text in ("2.5 FAIL", "3.75 finding (FAIL, not gating)", "2.5 (Δ 2.25)", "0.5 (Δ -3.25)"):
        assert text in paper, text
    where = re.findall(r"Condensed in print: the full table \((\d+) rows of (\d+) columns\) is Table (\d+) of the "
                       r"HTML report, section ([0-9.]+) \(Comparison of the runs\)", paper)
    assert where == [("4", "7", "3", "1.1.2"), ("8", "4", "5", "1.1.2")]
    from pypdf import PdfReader
    from reports.render import render_document
    _, pdf = render_document(Document("Print test", [], [], [Section("Scenarios", [page])], "GEN"), tmp_path / "r")
    text = " ".join(" ".join(p.extract_text() for p in PdfReader(str(pdf)).pages).replace("\u200b", "").split())
    assert "2.5 FAIL" in text and "3.75 finding" in text and "Condensed in print" in text
    assert "alpha-pulse+law=lqr: a_claim." in text and "a_claim 0.5" not in text  # folded to its name


def test_a_comparison_where_nothing_passes_everywhere_prints_its_difference_table_whole():
    cases = _cases()
    for case in cases:
        for r in case["runs"].values():
            for c in r["metrics"]["claims"] + r["metrics"]["criteria"]:
                if c["claim_id"] in ("a_claim", "c_crit"):
                    c.update(verdict="FAIL", passed=False, value=9.0)
    tables = _tables(comparison_section(cases, ["truth", "jsbsim"]))
    assert tables["Difference table"].printed is None
    assert tables["Each run's"].printed.note == "Not repeated in print: the 4 verdicts that did not pass on every " \
        "run and plant are in this scenario's verdict tables above, with the measured values and what happened, " \
        "and side by side in the difference table below."


@pytest.mark.parametrize("missing", ["jsbsim", "baseline"])
def test_a_verdict_a_run_does_not_have_is_not_folded(missing):
    cases = _cases()
    run = cases[1]["runs"]["jsbsim"] if missing == "jsbsim" else cases[0]["runs"]["truth"]
    run["metrics"]["claims"] = [c for c in run["metrics"]["claims"] if c["claim_id"] != "a_claim"]
    tables = _tables(comparison_section(cases, ["truth", "jsbsim"]))
    assert "the 1 that pass on every run and plant" in tables["Each run's"].printed.note  # c_crit alone
    assert any(str(r[0]).startswith("a_claim") for r in tables["Difference table"].printed.rows)


def test_a_scenarios_verdict_table_prints_value_and_verdict_in_one_cell_and_its_folded_rows_as_a_line():
    from reports import verdicts
    rows = verdicts.rows_for(_cases(), ["truth", "jsbsim"], "criteria")
    table = verdicts.table_for(rows, ["truth", "jsbsim"], "General criteria.", "category", fold=True)
    # the HTML's table as before: run, claim, category, measured + verdict per plant, threshold, what happened;
    # the folded rows as rows
    assert len(table.header) == 9 and [r[1].text if hasattr(r[1], "text") else r[1] for r in table.rows] == \
        ["d_crit", "folded", "folded"]
    printed = table.printed
    assert printed.header == ["run", "claim", "truth: measured, verdict", "jsbsim: measured, verdict", "threshold",
                              "what is judged: what happened"]
    assert sum(printed.widths) == 100
    (row,) = printed.cells()  # only the row that did not pass; the folded ones in the note
    assert [c.text for c in row[:4]] == ["alpha-pulse", "d_crit", "3.75 finding (FAIL, not gating)", "0.0625 PASS"]
    assert [c.css for c in row[2:4]] == ["warn", "pass"]
    assert printed.note == "Folded (their values in the HTML report): 1 PASS on every plant (truth | jsbsim), " \
        "alpha-pulse: c_crit. 2 PASS on every plant (truth | jsbsim), alpha-pulse+law=lqr: c_crit, d_crit."
    assert "c_crit 0.75 | 0.75 deg; d_crit 0.5 | 0.0625 deg" in table.rows[-1][-1].text  # the HTML's, with values
    assert verdicts.table_for(rows, ["truth", "jsbsim"], "t", "category").printed is None  # not folded: whole
    claims = verdicts.table_for(verdicts.rows_for(_cases(), ["truth", "jsbsim"], "claims"), ["truth", "jsbsim"],
                                "Claims.", True, fold=True)
    cells = claims.printed.cells()
    assert [(c[1].text, c[3].text) for c in cells] == [("b_claim", "2.5 FAIL")]  # (paper figure "": no brackets)


def _flown(label, plant, wobble):
    """A 2-s run's history with the plant-difference and trajectory channels; ``wobble`` scales its differences."""
    import numpy as np
    t = np.arange(0.0, 2.0, 0.01)
    cols = {"t_s": t, "mach": np.full_like(t, 0.7)}
    for k, col in enumerate(["phi_deg", "p_stab_rad_s", "q_rad_s", "r_stab_rad_s", "alpha_stab_deg", "beta_deg",
                             "psi_deg", "gamma_deg", "tas_fps", "altitude_ft", "north_ft", "east_ft"]):
        cols[col] = (k + 1.0) * t + wobble * np.sin((k + 1) * t) + (15000.0 if col == "altitude_ft" else 0.0) \
            + (700.0 if col == "tas_fps" else 0.0)
    run = _run(label, plant, [], [_verdict("truth_model_hypothesis", 1.0, "PASS")])
    return dict(run, df=pd.DataFrame(cols))


def test_the_agreement_tables_print_each_channels_largest_difference_and_its_time(tmp_path):
    import numpy as np
    from reports import scenario_page, trajectory
    truth, jsb = _flown("a", "truth", 0.0), _flown("a", "jsbsim", 0.5)
    table = scenario_page.agreement_table(truth, jsb)
    assert len(table.rows) == 6 and table.header[1] == "RMS difference"  # the HTML's, as before
    (row,) = table.printed.cells()
    assert table.printed.header == [r[0] for r in table.rows]
    for cell, full in zip(row, table.cells()):
        assert cell.text == f"{full[2].text} ({full[3].text} s)"
    d = 0.5 * np.sin(np.arange(0.0, 2.0, 0.01))  # bank: jsbsim - truth
    assert row[0].text.startswith(format(np.abs(d).max(), ".4g"))
    sec = trajectory.trajectory_section([truth, jsb, _flown("b", "truth", 0.0), _flown("b", "jsbsim", 0.25)])
    agreement = next(b for b in sec.blocks if isinstance(b, Table) and b.caption.startswith("Plant agreement"))
    assert len(agreement.rows) == 14 and agreement.printed is not None
    assert [r[0] for r in agreement.printed.rows] == ["a", "b"] and len(agreement.printed.header) == 8
    for k, (label, rows) in enumerate((("a", agreement.rows[:7]), ("b", agreement.rows[7:]))):
        assert [c.text for c in agreement.printed.cells()[k][1:]] == [f"{r[3].text} ({r[4].text} s)" for r in rows]
    _, paper, _ = _rendered(Section("Trajectory", [agreement]), tmp_path)
    assert "Condensed in print: the full table (14 rows of 5 columns)" in paper


def test_columns_the_same_in_every_row_are_named_once_under_the_printed_table(tmp_path):
    from reports.document import FAIL, PASS, Cell, constant_columns_folded
    rows = [[f"run-{i}", "stock", Cell("completed", PASS), Cell("late", FAIL), Cell(f"{i}.5", num=True)]
            for i in range(4)]
    table = Table(["run", "control power", "status", "flag", "value"], rows, "Runs.")
    printed = constant_columns_folded(table)
    # a column the same in every row goes to the note, unless coloured as a FAIL (or finding): that stays in sight
    assert printed.header == ["run", "flag", "value"]
    assert [c.text for c in printed.cells()[3]] == ["run-3", "late", "3.5"] and printed.cells()[0][1].css == FAIL
    assert printed.note == "The same in every row: control power stock; status completed."
    assert constant_columns_folded(Table(table.header, rows[:2], "Two rows.")) is None
    rows[1][1] = "tripled"
    assert constant_columns_folded(Table(table.header, rows, "Runs.")).header == ["run", "control power", "flag",
                                                                                  "value"]
    _, paper, _ = _rendered(Section("Plant", [Table(table.header, rows, "Runs.", printed=constant_columns_folded(
        Table(table.header, rows, "Runs.")))]), tmp_path)
    assert "The same in every row: status completed. Condensed in print: the full table (4 rows of 5 columns)" in paper
