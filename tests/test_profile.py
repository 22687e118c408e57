"""The campaign bench's per-part table (harness.campaign.profile): every part is measured, the
parts add up to the run's CPU, and the timers do not change what the run flies."""

import dataclasses
import math

import pandas as pd
import pytest

from harness import scenario as scen
from harness.campaign import profile
from harness.run import fly_record


def test_the_parts_add_up_to_the_run_and_change_nothing():
    s = dataclasses.replace(scen.resolve("vv-roll-rudder-failure"), duration_s=1.2)
    rows, total, folder = profile.table("truth", s)
    parts = dict(rows)
    for name in ("plant step", "plant: actuator model", "controller step", "controller set-up", "frozen-time modes",
                 "judging", "derivative extraction", "git/JSON", "rest of the loop"):
        assert name in parts and math.isfinite(parts[name]) and parts[name] >= 0.0, name
    top = sum(v for k, v in rows if not k.startswith("plant: "))
    assert math.isclose(top, total, rel_tol=1e-9)
    assert parts["plant step"] >= parts["plant: actuator model"] and parts["controller step"] > 0 and folder > 0
    _, _, timed = profile.profile_run(s, "truth")
    plain = fly_record(s, "truth")
    pd.testing.assert_frame_equal(timed.history.frame(), plain.history.frame(), check_exact=True)


def test_the_reference_is_jsbsims_own_f16():
    cpu = profile.jsbsim_reference_cpu(repeats=1)
    assert 0.0 < cpu < 5.0


def test_the_bench_builds_its_cases():
    from harness.campaign import bench
    campaign, case = bench._roll(0.4, plant="jsbsim")
    assert case.plant == "jsbsim" and case.scenario_raw["failures"][0]["fraction"] == 0.4


def test_the_bench_prints_the_table_of_the_current_tree(capsys):
    """What ``vvroll campaign bench`` prints first: the reference, each part, the total and the ratio."""
    s = dataclasses.replace(scen.resolve("vv-roll-rudder-failure"), duration_s=0.6)
    totals = profile.print_table(("truth",), s)
    out = capsys.readouterr().out
    assert set(totals) == {"truth"} and totals["truth"] > 0
    for line in ("JSBSim's stock f16", "0.6-s campaign run (truth", "controller step", "controller set-up",
                 "frozen-time modes", "judging", "rest of the loop", "x JSBSim's f16", "total with margins = false",
                 "total of the timed run", "the run without timers"):
        assert line in out, line


@pytest.mark.slow
def test_vvroll_campaign_bench_runs(capsys):
    """The whole command, 2 runs per configuration: the table, runs/hour per plant and workers, overheads."""
    from harness.cli import main
    assert main(["campaign", "bench", "2"]) == 0
    out = capsys.readouterr().out
    for line in ("CPU per part", "truth   1 worker", "jsbsim  2 workers", "speed-up", "per-run overheads",
                 "Dask round trip"):
        assert line in out, line
