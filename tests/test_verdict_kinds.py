"""One rule counts a verdict (harness.verdict_kinds): validate's terminal and the report agree on every kind.

The limiter ablation gates on its own claim alone (limiter_matters, paper Fig. 6); its FAILs of what the
removed limiter guards (what gates on the paper's roll: the rates) are "expected by the ablation", its FAILs
that are findings on the paper's roll too (the disk margins, the HQ Level) stay findings.
"""

from __future__ import annotations

import collections
import json

import pytest

from harness import scenario, verdict_kinds as vk
from harness.cli import validate
from harness.run import run_scenario
from reports import front
from reports.build import build_document, load_run
from reports.cases import assign_cases

ROLL = "vv-roll-rudder-failure"


@pytest.fixture(scope="module")
def roll_and_ablation(tmp_path_factory):
    """The paper's roll and validate's limiter ablation of it, on the truth plant: {label: RunResult}."""
    root = tmp_path_factory.mktemp("kinds")
    roll = scenario.resolve(ROLL)
    out = {}
    for s in (roll, validate.without_limiter(roll)):
        result = run_scenario(s, "truth", root / s.name)
        assert result.status == "completed", result.message
        out[s.name] = result
    return out


def _terminal(result) -> collections.Counter:
    return collections.Counter(kind for _, kind in validate.verdicts_of(result))


def _report(folders) -> dict:
    cases = assign_cases([load_run(d) for d in folders])
    counts = {}
    for case in cases:
        for _, plant, kind, _ in front._judged(case, ["truth"]):
            counts.setdefault(case["label"], collections.Counter())[kind] += 1
    return counts


def test_the_terminal_and_the_report_count_every_kind_of_every_run_alike(roll_and_ablation):
    """PASS, FAIL, finding, expected, info and NOT EVALUATED of each run (validate's 42 runs: the same in
    both, /tmp/o12/counts.py); before the one rule, the ablation's 13 paper claims were counted by the
    terminal (surface_rates_limited a finding) and left out of the report."""
    report = _report([r.out_dir for r in roll_and_ablation.values()])
    for name, result in roll_and_ablation.items():
        assert _terminal(result) == report[name], name
    assert report[ROLL + vk.ABLATION_SUFFIX][vk.EXPECTED] >= 1


def test_the_overall_lines_count_alike(roll_and_ablation):
    """The terminal's overall line and the report's give the same numbers: PASS, findings, expected, info,
    not evaluated."""
    import re

    from harness.cli.printing import overall_line
    results = list(roll_and_ablation.values())
    counts = collections.Counter(k for r in results for _, k in validate.verdicts_of(r))
    line = overall_line([], len(results), [], False, "", "", counts)
    doc = build_document([load_run(r.out_dir) for r in results], "TEST", workers=1)
    banner = doc.banner[0].headline

    def numbers(text, words):
        return [int(re.search(rf"(\d+) {w}", text).group(1)) if re.search(rf"(\d+) {w}", text) else 0 for w in words]
    words = ("verdicts PASS", "findings", "expected by the", "info", "not evaluated")
    assert numbers(line, words) == numbers(banner, words) == \
        [counts[vk.PASS], counts[vk.FINDING], counts[vk.EXPECTED], counts[vk.INFO], counts[vk.NOT_EVALUATED]]
    assert counts[vk.EXPECTED] == 2 and counts[vk.PASS] > 50


def test_the_ablation_gates_on_its_claim_its_rate_fails_expected_its_margins_findings(roll_and_ablation):
    ablation = dict((c.claim_id, k) for c, k in validate.verdicts_of(roll_and_ablation[ROLL + vk.ABLATION_SUFFIX]))
    roll = dict((c.claim_id, k) for c, k in validate.verdicts_of(roll_and_ablation[ROLL]))
    assert ablation[vk.ABLATION_CLAIM] == vk.PASS and vk.ABLATION_CLAIM not in roll
    # without the limiter the surface rates exceed 1 rad/s: what the paper's roll gates on, expected here
    assert ablation["surface_rates_limited"] == vk.EXPECTED and roll["surface_rates_limited"] == vk.PASS
    assert ablation["aileron_rate_peak"] == vk.EXPECTED and roll["aileron_rate_peak"] == vk.PASS
    # the findings of the ablation are the paper roll's own (the rudder loop's disk margins, the HQ Level)
    assert {c for c, k in ablation.items() if k == vk.FINDING} == {c for c, k in roll.items() if k == vk.FINDING}
    assert "disk_gain_margin" in {c for c, k in roll.items() if k == vk.FINDING}
    assert vk.FAIL not in ablation.values() and vk.FAIL not in roll.values()


def test_a_failed_ablation_claim_gates():
    assert vk.kind("FAIL", False, vk.ABLATION_CLAIM, "Fig. 6", is_claim=True, ablation=True) == vk.FAIL
    # a gating flag left on another verdict of the ablation (an older run) does not make it gate
    assert vk.kind("FAIL", True, "surface_rates_limited", "Fig. 6", is_claim=True, ablation=True) == vk.EXPECTED
    assert vk.kind("FAIL", False, "real_time_margin", "run", is_claim=False, ablation=True) == vk.INFO
    assert vk.kind("FAIL", False, "surface_rates_limited", "Fig. 6", is_claim=True) == vk.FINDING


def test_a_verdict_that_is_none_of_the_three_is_refused():
    with pytest.raises(ValueError, match="verdict 'MAYBE': expected PASS, FAIL or NOT EVALUATED"):
        vk.kind("MAYBE", True, "x", "", is_claim=False)


@pytest.mark.parametrize("gate_all", [False, True])
def test_the_criteria_that_are_findings_by_their_own_rule_are_the_criteria_judges(roll_and_ablation, gate_all):
    """gates_when_gated (what the ablation calls expected) is what harness.criteria gates in a gating paper
    scenario, criterion by criterion, with the four gate_* flags off (defaults) and on."""
    from harness.criteria import judge_info
    from harness.reader import read_record
    record = read_record(roll_and_ablation[ROLL].out_dir, verdicts=False)
    info = json.loads(json.dumps(record.info))
    flags = ("gate_disk_margins", "gate_handling_qualities", "gate_real_time", "gate_truth_hypothesis")
    assert set(flags) == set(vk.OWN_GATE_BY_CATEGORY.values()) | set(vk.OWN_GATE_BY_ID.values())
    if gate_all:
        crit = info["scenario"].setdefault("criteria", {})
        crit["values"] = list(crit.get("values", [])) + [[f, True] for f in flags]
    found = judge_info(record.history.frame(), record.modes.frame(),
                       record.timing.frame() if record.timing is not None else None, info)
    values = vk.criteria_values(info)
    assert len(found) > 30
    wrong = [c.claim_id for c in found
             if vk.gates_when_gated(c.claim_id, c.figure, False, values) != c.gating]
    assert not wrong
    assert any(not c.gating for c in found) != gate_all


def test_the_ablations_own_claim_is_a_row_of_its_own_never_folded(roll_and_ablation):
    """The ablation's table shows limiter_matters (the gating evidence) as a row even though it passes; the
    other passing claims fold into the "PASS on every plant" line."""
    from reports import verdicts
    runs = [load_run(r.out_dir) for r in roll_and_ablation.values()]
    cases = [c for c in assign_cases(runs) if c["label"].endswith(vk.ABLATION_SUFFIX)]
    table = verdicts.table_for(verdicts.rows_for(cases, ["truth"], "claims"), ["truth"], "claims", True, fold=True)
    shown = [row[0] for row in table.rows]
    assert vk.ABLATION_CLAIM in shown and "surface_rates_limited" in shown
    assert table.rows[shown.index(vk.ABLATION_CLAIM)][3].text == "PASS"
    folded = [c.text for row in table.rows for c in row if hasattr(c, "text") and "PASS on every plant" in c.text]
    assert len(folded) == 1 and vk.ABLATION_CLAIM not in folded[0] and "bank_passes_-60_by_2.5s" in folded[0]
