"""A campaign file's ``margins = false`` (harness.campaign.spec): the frozen-time disk margins are not
computed, their verdicts are NOT EVALUATED saying so, and nothing else a run flies or judges changes."""

import dataclasses
import math

import numpy as np

from harness import scenario as scen
from harness.campaign import cases, spec
from harness.campaign.task import fly_case
from harness.law_needs import MARGINS
from harness.metrics import NOT_EVALUATED
from harness.run import fly_record

HEAD = 'name = "m"\nbase = "vv-roll-rudder-failure"\nplants = ["truth"]\n'
GRID = '[set]\nduration_s = 1.5\n[grid]\n"failures[0].fraction" = [0.3, 0.5]\n'


def test_the_key_reaches_every_case_and_the_digest_only_when_off():
    on, off = (spec.from_dict(scen.tomllib.loads(HEAD + extra + GRID), "<m>") for extra in ("", "margins = false\n"))
    assert on.margins and not off.margins
    assert all(c.margins for c in on.cases()) and not any(c.margins for c in off.cases())
    # the digest of a row with margins is what it was before the key existed; without, another row
    s = on.scenario_for({"failures[0].fraction": 0.3})[1]
    assert on.cases()[0].digest == cases.case_digest(s, "truth", on.modes_every_steps)
    assert {c.digest for c in on.cases()}.isdisjoint(c.digest for c in off.cases())
    assert "margins" not in on.spec_dict() and off.spec_dict()["margins"] is False  # old spec hashes unchanged


def test_without_margins_only_the_margins_change_and_their_verdicts_say_why():
    s = dataclasses.replace(scen.resolve("vv-roll-rudder-failure"), duration_s=1.2)
    with_m, without = fly_record(s, "truth"), fly_record(s, "truth", margins=False)
    assert with_m.history.frame().equals(without.history.frame())
    a, b = with_m.modes.frame(), without.modes.frame()
    disk = [c for c in a.columns if c.startswith("disk_")]
    assert disk and b[disk].isna().all().all() and a[disk].notna().any().all()
    assert a.drop(columns=disk).equals(b.drop(columns=disk))  # poles, damping, Dutch roll: the same
    assert without.info["disk_margins"] is False and "disk_margins" not in with_m.info
    verdicts = {c.claim_id: c for c in without.criteria}
    for cid in MARGINS:
        assert verdicts[cid].verdict == NOT_EVALUATED and "margins = false" in verdicts[cid].note
        assert math.isnan(verdicts[cid].value)
    others = {c.claim_id: c.verdict for c in with_m.criteria + with_m.claims if c.claim_id not in MARGINS
              and c.claim_id != "real_time_margin"}
    assert others == {c.claim_id: c.verdict for c in without.criteria + without.claims
                      if c.claim_id not in MARGINS and c.claim_id != "real_time_margin"}


def test_a_campaign_row_without_margins():
    c = spec.from_dict(scen.tomllib.loads(HEAD + "margins = false\n" + GRID), "<m>")
    row = fly_case(c.cases()[0])
    assert row["status"] == "completed"
    crit = {x["claim_id"]: x for x in row["criteria"]}
    assert crit["disk_gain_margin"]["verdict"] == NOT_EVALUATED and np.isnan(row["least_disk_margin_db"])


def test_the_campaign_report_says_the_margins_were_not_computed():
    from reports.campaign import definition_section
    spec_ = {"base": "vv-roll-rudder-failure", "plants": ["truth"], "set": {}, "modes_every_s": 0.1}
    def rows(extra):
        return [r[0] for r in definition_section({"spec": {**spec_, **extra}, "info": {}}).blocks[0].rows]
    assert "disk margins" in rows({"margins": False}) and "disk margins" not in rows({})
