"""Paired campaigns (issue 22): the law axes of a campaign grid (controller.law,
controller.linearization), refused values, and the per-case differences of each criterion
(reports.campaign_paired) on a synthetic campaign table and on a real one."""

from __future__ import annotations

import json

import pandas as pd
import pytest

from harness.campaign import spec
from harness.campaign.tables import CampaignError
from harness.cli import main
from reports.campaign_paired import compared_axis, paired_frame, paired_section


def _campaign(tmp_path, grid: str):
    f = tmp_path / "c.toml"
    f.write_text(f'name = "c"\nbase = "vv-roll-rudder-failure"\nplants = ["truth"]\n[grid]\n{grid}\n')
    return f


def test_law_axes_are_grid_axes(tmp_path):
    c = spec.load(_campaign(tmp_path, '"controller.law" = ["rh-lq", "lqr"]'))
    assert [case.scenario_raw["controller"].get("law", "rh-lq") for case in c.cases()] == ["rh-lq", "lqr"]
    c = spec.load(_campaign(tmp_path, '"controller.linearization" = ["pointwise", "frozen-jacobian", "frozen"]\n'
                                      '"condition.mach" = [0.6, 0.7]'))
    assert len(c.cases()) == 6 and compared_axis(c.spec_dict()) == "controller.linearization"


@pytest.mark.parametrize("grid, expected", [
    ('"controller.linearization" = ["pointwise", "sometimes"]', "controller.linearization: expected one of"),
    ('"controller.law" = ["rh-lq", "python:no_such_module:Law"]', "controller.law: no module named 'no_such_module'"),
    ('"controller.law" = ["rh-lq", "lqr"]\n"controller.linearization" = ["pointwise", "frozen"]',
     "'frozen' is a variant of the paper's law"),
])
def test_bad_law_axis_values_exit_2_in_one_line(tmp_path, capsys, grid, expected):
    with pytest.raises(CampaignError, match="c.toml: grid"):
        spec.load(_campaign(tmp_path, grid))
    assert main(["campaign", str(_campaign(tmp_path, grid)), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and expected in err[0], err
    assert not (tmp_path / "out").exists()


def _row(row_id, lin, frac, bank, verdict, plant="truth"):
    crit = [{"claim_id": "bank_held_after_3s", "group": "paper", "value": bank, "unit": "deg", "verdict": verdict},
            {"claim_id": "closed_loop_stable", "group": "general", "value": -0.1, "unit": "1/s", "verdict": "PASS"}]
    return {"row_id": row_id, "plant": plant, "seed": 7, "status": "completed", "criteria": crit,
            "params_json": json.dumps({"controller.linearization": lin, "failures[0].fraction": frac})}


def test_paired_frame_pairs_each_case_with_its_baseline():
    df = pd.DataFrame([_row(0, "pointwise", 0.3, 4.2, "PASS"), _row(1, "pointwise", 0.6, 4.0, "PASS"),
                       _row(2, "frozen", 0.3, 14.5, "FAIL"), _row(3, "frozen", 0.6, 4.5, "PASS")])
    camp = {"spec": {"grid": {"controller.linearization": ["pointwise", "frozen"]}}, "df": df}
    pf = paired_frame(camp)
    bank = pf[pf.criterion == "paper:bank_held_after_3s"].set_index("row")
    assert list(bank.row_baseline) == [0, 1] and list(bank.delta.round(6)) == [10.3, 0.5]
    assert list(bank.changed) == [True, False] and bank.loc[2, "verdict"] == "FAIL"
    assert bank.loc[2, "case"] == "failures[0].fraction = 0.3" or "0.3" in bank.loc[2, "case"]
    assert not pf[pf.criterion == "general:closed_loop_stable"].changed.any()
    sec = paired_section(camp)
    summary, changed = sec.blocks[-2], sec.blocks[-1]
    first = summary.rows[0]
    assert first[1] == "paper:bank_held_after_3s" and first[4].text == "1" and first[8].text == "10.3"
    assert len(changed.rows) == 1 and changed.rows[0][3] == "paper:bank_held_after_3s"
    assert paired_frame({"spec": {"grid": {"condition.mach": [0.6, 0.7]}}, "df": df}).empty  # nothing compared


def test_a_paired_campaign_reports_its_differences(tmp_path):
    f = tmp_path / "p.toml"
    f.write_text('name = "p"\nbase = "alpha-pulse"\nplants = ["truth"]\n[set]\nduration_s = 1.0\n'
                 '[grid]\n"controller.linearization" = ["pointwise", "frozen"]\n"condition.mach" = [0.6, 0.7]\n')
    assert main(["campaign", str(f), "--out", str(tmp_path / "camp"), "--workers", "1"]) in (0, 1)
    from reports.campaign import load_campaign
    pf = paired_frame(load_campaign(tmp_path / "camp"))
    assert set(pf.compared) == {"frozen"} and pf.row.nunique() == 2 and pf.row_baseline.nunique() == 2
    assert main(["report", str(tmp_path / "camp"), "--out", str(tmp_path / "rep")]) == 0
    assert "Paired comparison: controller.linearization" in (tmp_path / "rep" / "report.html").read_text()
