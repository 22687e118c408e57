"""The plugin's counts read as English: "1 row did not pass", "1 campaign judged", "1 campaign, 2 runs
judged". Before: "1 rows did not pass", "1 campaigns judged", and "3 campaign/runs judged" for a mixed
session (docs/pytest.md's envelope-quick, flown as printed)."""

from __future__ import annotations

from pathlib import Path
from types import SimpleNamespace

import pandas as pd

from harness.pytest_items import campaign_record
from harness.pytest_outputs import summary_lines


def _state(kinds: list[str]) -> SimpleNamespace:
    records = [{"nodeid": f"t{i}", "kind": k, "status": "completed", "verdicts": [], "run_dir": f"/tmp/r/{i}"}
               for i, k in enumerate(kinds)]
    return SimpleNamespace(records=records, given_out=None, report=None,
                           config=SimpleNamespace(option=SimpleNamespace(xmlpath=None)))


def test_summary_counts_each_kind_with_its_plural():
    assert summary_lines(_state(["campaign"]))[1][0].startswith("vvroll: 1 campaign judged, 0 failed, 0 findings")
    assert summary_lines(_state(["run", "campaign", "run"]))[1][0].startswith("vvroll: 1 campaign, 2 runs judged,")
    assert summary_lines(_state(["run"]))[1][0].startswith("vvroll: 1 run judged,")


def test_campaign_note_counts_rows_in_the_singular():
    rows = pd.DataFrame({"verdict": ["FAIL", "PASS", "PASS"], "criteria": [[], [], []], "row_id": [0, 1, 2],
                         "params_json": ["{}"] * 3, "message": ["x", "", ""]})
    record = campaign_record("t", SimpleNamespace(min_pass_rate=0.95, name="c"), "truth", Path("/tmp/c"), rows)
    assert record["verdicts"][0]["note"] == "1 row did not pass"
