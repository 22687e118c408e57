"""Campaign files: bad and hostile files and flags refused in one line before anything starts, the
loaders' paths and built-ins, lazy cases, Monte Carlo blocks, names that are labels (issues 13, 27)."""

import json
import os
import time
from pathlib import Path

import pytest

from campaign_common import FOUR, write_toml
from harness.campaign import cases as ccases
from harness.campaign import spec as cspec
from harness.campaign.runner import run_campaign
from harness.cli import main


BAD = [
    ("grid.condition.mach", '[grid]\n"condition.mach" = []\n', "empty grid axis"),
    ("grid", "[grid]\n", "empty grid"),
    ("grid.condition.machh", '[grid]\n"condition.machh" = [0.5]\n', "unknown key"),
    ("grid.condition.mach", '[grid]\n"condition.mach" = [2.0]\n', "outside the supported envelope"),
    ("grid.failures[3].fraction", '[grid]\n"failures[3].fraction" = [0.5]\n', "no element [3]"),
    ("grid.plant.aero_scale.Clbx", '[grid]\n"plant.aero_scale.Clbx" = [1.0]\n', "not a valid scenario"),
    ("grid.condition.mach.num", '[grid]\n"condition.mach" = {start = 0.5, stop = 0.6, num = 0}\n', "must be in [1, 1,000,000], got 0"),
    ("dispersions.parameters.condition.mach",
     '[dispersions]\nsamples = 4\n[dispersions.parameters]\n"condition.mach" = {dist = "uniform", low = 0.8, high = 0.6}\n',
     "bounds reversed"),
    ("dispersions.samples",
     '[dispersions]\nsamples = 0\n[dispersions.parameters]\n"condition.mach" = {dist = "uniform", low = 0.6, high = 0.8}\n',
     "must be in [1, 1,000,000], got 0"),
    ("dispersions.samples",
     '[dispersions]\n[dispersions.parameters]\n"condition.mach" = {dist = "uniform", low = 0.6, high = 0.8}\n',
     "missing"),
    ("dispersions.parameters.condition.mach.std",
     '[dispersions]\nsamples = 3\n[dispersions.parameters]\n"condition.mach" = {dist = "normal", mean = 0.7, low = 0.6, high = 0.8}\n',
     "missing"),
    ("dispersions.parameters.condition.mach.dist",
     '[dispersions]\nsamples = 3\n[dispersions.parameters]\n"condition.mach" = {dist = "cauchy", low = 0.6, high = 0.8}\n',
     "expected one of uniform, normal"),
    ("search.budget_runs",
     '[dispersions]\n[dispersions.parameters]\n"condition.mach" = {dist = "uniform", low = 0.6, high = 0.8}\n'
     '[search]\nobjective = "least_damping"\nbudget_runs = 5\n', "too small for the search"),
    ("search.objective",
     '[dispersions]\n[dispersions.parameters]\n"condition.mach" = {dist = "uniform", low = 0.6, high = 0.8}\n'
     '[search]\nobjective = "happiness"\nbudget_runs = 50\n', "unknown margin"),
    ("plants", 'plants = ["truth", "jsbsim"]\n[dispersions]\n[dispersions.parameters]\n'
     '"condition.mach" = {dist = "uniform", low = 0.6, high = 0.8}\n[search]\nobjective = "least_damping"\n'
     'budget_runs = 50\n', "one plant"),
    ("modes_every_s", "modes_every_s = 0.015\n", "multiple of the 0.01 s step"),
    ("margins", "margins = 1\n", "expected true or false"),
    ("margins", 'margins = false\n[dispersions]\n[dispersions.parameters]\n'
     '"condition.mach" = {dist = "uniform", low = 0.6, high = 0.8}\n[search]\nobjective = "least_disk_margin"\n'
     'budget_runs = 50\n', "is a disk margin"),
    ("colour", 'colour = "red"\n', "unknown key"),
    ("base", None, "no such built-in scenario"),
    ("", "name = \n", "not valid TOML"),
]


@pytest.mark.parametrize("key,body,expect", BAD, ids=[b[0] or "toml" for b in BAD])
def test_bad_campaign_files_exit_2_with_one_line(tmp_path, capsys, key, body, expect):
    head = 'name = "bad"\nbase = "vv-roll-rudder-failure"\n'
    text = 'name = "bad"\nbase = "no-such-scenario"\n' if body is None else head + body
    p = write_toml(tmp_path, text, "bad.toml")
    assert main(["campaign", str(p), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    assert str(p) in err[0] and expect in err[0]
    if key:
        assert f": {key}:" in err[0]
    assert not (tmp_path / "out").exists()  # nothing ran


def test_bad_flags_exit_2(tmp_path, capsys):
    assert main(["campaign", "envelope", "--workers", "0"]) == 2
    assert main(["campaign", "nope"]) == 2
    assert main(["campaign", "rerun", str(tmp_path)]) == 2
    assert main(["campaign", "rerun", str(tmp_path), "x"]) == 2
    assert main(["campaign", "rerun", str(tmp_path), "1"]) == 2  # not a campaign folder
    assert main(["campaign", "bench", "x"]) == 2
    assert main(["campaign", "bench", "1"]) == 2
    assert main(["campaign", "list", "extra"]) == 2
    assert main(["campaign", "a.toml", "b.toml"]) == 2
    assert main(["campaign", "envelope", "--workers", "2", "--scheduler", "tcp://127.0.0.1:1"]) == 2
    assert len(capsys.readouterr().err.strip().splitlines()) == 10


def test_more_local_workers_than_the_machine_holds_are_refused_before_anything_starts(tmp_path, capsys, monkeypatch):
    """`--workers 100000` started 100,000 worker processes (a hang, then the machine out of memory): the local
    cluster is bounded (4 per core, at least 8; --scheduler for more), checked before the folder is claimed,
    on the command line, in run_campaign (the pytest plugin's campaigns) and in --vvroll-workers."""
    from harness.campaign import engine
    from harness.campaign.runner import CampaignFolderError
    monkeypatch.setattr(os, "cpu_count", lambda: 2)
    assert engine.max_local_workers() == 8
    engine.check_local_workers(8)
    engine.check_local_workers(None)
    p, out = write_toml(tmp_path, FOUR), tmp_path / "o"
    for n in ("9", "100000"):
        assert main(["campaign", str(p), "--out", str(out), "--workers", n]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and err[0].startswith("error: --workers: ") and "at most 8" in err[0] and \
            "--scheduler" in err[0], err
    monkeypatch.setattr(os, "cpu_count", lambda: 16)
    assert engine.max_local_workers() == 64
    with pytest.raises(CampaignFolderError, match="100,000 local worker processes on 16 cores; at most 64"):
        run_campaign(cspec.load(p), out, workers=100_000, progress=False)
    for bad in (0, -1, True, 2.0):
        with pytest.raises(CampaignFolderError, match="expected a positive number of worker processes"):
            run_campaign(cspec.load(p), out, workers=bad, progress=False)
    assert not out.exists()  # refused before the folder was claimed


def test_paths_reach_every_scenario_field():
    base = cspec.scen.to_raw(cspec.scen.resolve("vv-roll-rudder-failure"))
    raw = ccases.apply_overrides(base, {"failures[0].fraction": 0.25, "controller.weights.q_p_s2": 7.0,
                                       "condition.load_factor_g": 2.0, "controller.limiter": False})
    s = cspec.scen.from_dict(raw)
    assert s.failures[0].fraction == 0.25 and dict(s.controller.weights)["q_p_s2"] == 7.0
    assert s.condition.load_factor_g == 2.0 and s.controller.limiter is False
    assert base["failures"][0]["fraction"] == 0.5  # the base is not changed
    with pytest.raises(ValueError):
        ccases.parse_path("failures[x].t_s")


def test_builtins_load_and_the_envelope_is_6x6():
    assert {"envelope", "dispersions", "worst-case"} <= set(cspec.builtin_names())
    env = cspec.resolve("envelope")
    assert len(env.grid["condition.altitude_ft"]) >= 6 and len(env.grid["condition.mach"]) >= 6
    assert min(env.grid["condition.altitude_ft"]) == 5000 and max(env.grid["condition.altitude_ft"]) == 30000
    assert min(env.grid["condition.mach"]) == pytest.approx(0.4) and max(env.grid["condition.mach"]) == pytest.approx(0.9)
    mc, wc = cspec.resolve("dispersions"), cspec.resolve("worst-case")
    assert mc.samples == wc.search.budget_runs
    assert [(d.path, d.low, d.high) for d in mc.dispersions] == [(d.path, d.low, d.high) for d in wc.dispersions]
    assert mc.plants == wc.plants



# ---- campaign files: the scenario loader's limits, sizes checked first, cases made lazily (issue 27) ----------

MC_HEAD = 'name = "mc"\nbase = "alpha-pulse"\nplants = ["truth"]\n[set]\nduration_s = 0.2\n'
MC_MACH = '[dispersions.parameters]\n"condition.mach" = {dist = "uniform", low = 0.6, high = 0.8}\n'
HOSTILE_CAMPAIGNS = {
    "binary": (b'name = "\xff\xfe"\nbase = "alpha-pulse"\n', "not UTF-8 text"),
    "deep_arrays": (b"x = " + b"[" * 5000 + b"]" * 5000, "nested too deeply"),
    "not_toml": (b"name = \n", "not valid TOML"),
    "samples_1e6_plus": (MC_HEAD + "[dispersions]\nsamples = 1000001\n" + MC_MACH,
                         "dispersions.samples: must be in [1, 1,000,000], got 1,000,001"),
    "num_1e9": (MC_HEAD + '[grid]\n"condition.mach" = {start = 0.5, stop = 0.8, num = 1000000000}\n',
                "grid.condition.mach.num: must be in [1, 1,000,000], got 1,000,000,000"),
    "grid_1000x1000x2": (MC_HEAD.replace('["truth"]', '["truth", "jsbsim"]') +
                         '[grid]\n"condition.mach" = {start = 0.5, stop = 0.8, num = 1000}\n'
                         '"condition.altitude_ft" = {start = 5000.0, stop = 20000.0, num = 1000}\n',
                         "2,000,000 runs (1,000 x 1,000 x 2) is more than the 1,000,000"),
    "grid_x_samples": (MC_HEAD + '[grid]\n"condition.altitude_ft" = {start = 5000.0, stop = 20000.0, num = 1000}\n'
                       "[dispersions]\nsamples = 1001\n" + MC_MACH, "1,001,000 runs (1,000 x 1,001 x 1)"),
    "budget_1e12": (MC_HEAD + "[dispersions]\n" + MC_MACH + '[search]\nobjective = "least_damping"\n'
                    "budget_runs = 1000000000000\n", "search.budget_runs: must be at most 1,000,000"),
    "negative_seed": (MC_HEAD + "[dispersions]\nsamples = 2\nseed = -1\n" + MC_MACH, "dispersions.seed: must be in"),
    "too_many_parameters": (MC_HEAD + "[dispersions]\nsamples = 2\n[dispersions.parameters]\n" + "".join(
        f'"plant.aero_scale.{g}" = {{dist = "uniform", low = 0.9, high = 1.1}}\n' for g in
        ("CYb CYdr CYda CYp CYr CLq Clb Clp Clr Clda Cldr Cma Cmde Cmq Cnb Cnp Cnr Cnda Cndr".split())) + "".join(
        f'"plant.inertia_scale[{i}]" = {{dist = "uniform", low = 0.9, high = 1.1}}\n' for i in range(3)) +
        '[grid]\n' + "".join(f'"controller.weights.{w}" = [1.0]\n' for w in
                             ("q_p_s2", "q_alpha", "q_beta", "q_ip", "q_ialpha", "q_ibeta", "r_elevator", "r_aileron",
                              "r_rudder", "q_q", "q_r")), "parameters; at most 32"),
    "name_dots": ('name = ".."\nbase = "alpha-pulse"\n', "no letter or digit"),
    "name_control": ('name = "a\\u0007b"\nbase = "alpha-pulse"\n', "control character"),
    "name_long": ('name = "' + "n" * 300 + '"\nbase = "alpha-pulse"\n', "300 characters"),
    "grid_inf": (MC_HEAD + '[grid]\n"condition.mach" = [inf]\n', "finite numbers"),
}


@pytest.mark.parametrize("case", sorted(HOSTILE_CAMPAIGNS))
def test_hostile_campaign_files_are_refused_in_one_line_at_once(case, tmp_path, capsys):
    data, expect = HOSTILE_CAMPAIGNS[case]
    p = tmp_path / f"{case}.toml"
    p.write_bytes(data if isinstance(data, bytes) else data.encode())
    t0 = time.monotonic()
    with pytest.raises(cspec.CampaignError) as exc:
        cspec.load(p)
    assert expect in str(exc.value) and str(p) in str(exc.value), str(exc.value)[:300]
    assert time.monotonic() - t0 < 20  # sizes are checked before anything is made
    assert main(["campaign", str(p), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err and len(err) < 600, err
    assert not (tmp_path / "out").exists()


def test_dev_zero_and_a_fifo_as_campaign_files_are_refused(tmp_path):
    with pytest.raises(cspec.CampaignError, match="larger than 1,000,000 bytes; not a campaign file"):
        cspec.load("/dev/zero")
    fifo = tmp_path / "c.toml"
    os.mkfifo(fifo)
    with pytest.raises(cspec.CampaignError, match="a pipe or socket"):
        cspec.load(fifo)


def test_a_million_run_campaign_loads_and_makes_its_cases_lazily(tmp_path):
    """The largest legal grid: loaded (200 cases and 50 values per axis validated), its first
    cases made at once, without making the other 999,997."""
    import itertools
    p = write_toml(tmp_path, MC_HEAD + '[grid]\n"condition.mach" = {start = 0.5, stop = 0.8, num = 1000}\n'
               '"condition.altitude_ft" = {start = 5000.0, stop = 20000.0, num = 1000}\n')
    c = cspec.load(p)
    assert c.n_cases == 1_000_000
    t0 = time.monotonic()
    first = list(itertools.islice(c.iter_cases(), 3))
    assert time.monotonic() - t0 < 2.0
    assert [x.row_id for x in first] == [0, 1, 2] and first[1].params == {
        "condition.mach": 0.5, "condition.altitude_ft": pytest.approx(5000.0 + 15000.0 / 999)}


def test_monte_carlo_samples_are_drawn_in_blocks_deterministically(monkeypatch, tmp_path):
    """Up to SAMPLE_BLOCK samples: one block (every parameter's draws, then the seeds), as before;
    beyond, block after block from the same generator: the same file gives the same cases."""
    import numpy as np
    text = MC_HEAD + "[dispersions]\nsamples = 5\nseed = 7\n" + MC_MACH + \
        '"commands.alpha_deg[0].amplitude" = {dist = "normal", mean = 6.0, std = 1.0, low = 4.0, high = 8.0}\n'
    c = cspec.load(write_toml(tmp_path, text))
    rng = np.random.default_rng(7)
    draws = [d.sample(rng, 5) for d in c.dispersions]
    seeds = rng.integers(0, 2**31 - 1, 5)
    cases = c.cases()
    assert [x.params["condition.mach"] for x in cases] == list(draws[0])
    assert [x.scenario_raw["seed"] for x in cases] == list(seeds)
    monkeypatch.setattr(ccases, "SAMPLE_BLOCK", 2)
    a, b = cspec.load(write_toml(tmp_path, text)).cases(), cspec.load(write_toml(tmp_path, text)).cases()
    assert [x.digest for x in a] == [x.digest for x in b] and len({x.digest for x in a}) == 5


def test_a_later_invalid_combination_becomes_an_error_row_saying_why(monkeypatch, tmp_path):
    """Beyond the cases validated at load, a combination that is not a valid scenario is flown as
    a row whose worker refuses it: status error, the scenario's reason in the message."""
    from harness.campaign.task import fly_case
    text = ('name = "combo"\nbase = "alpha-pulse"\nplants = ["truth"]\n[grid]\n"duration_s" = [1.0, 0.5]\n'
            '"commands.alpha_deg[0].start_s" = [0.0, 0.8]\n')
    p = write_toml(tmp_path, text)
    with pytest.raises(cspec.CampaignError, match=r"row 3 \(duration_s=0.5, .*start_s=0.8\) is not a valid scenario"):
        cspec.load(p)
    monkeypatch.setattr(cspec, "EAGER_CASES", 1)
    c = cspec.load(p)  # each axis value alone is valid; only the first case is checked now
    bad = c.cases()[3]
    row = fly_case(bad)
    assert row["status"] == "error" and "after the end of the run" in row["message"] and row["digest"] == bad.digest


@pytest.mark.parametrize("name,folder", [("../../escaped", "escaped"), ("/etc/passwd", "etc-passwd"),
                                         ("a/../../b", "a-..-..-b")])
def test_a_campaign_name_is_a_label_never_a_path(name, folder, tmp_path, monkeypatch):
    """Without --out the folder is campaigns/<slug of the name>, inside the working folder."""
    from harness.cli import campaign as cli_campaign
    seen = []

    def fake_run(c, out, *args, **kw):
        seen.append(Path(out))
        raise KeyboardInterrupt  # stop before anything is flown

    monkeypatch.setattr(cli_campaign, "run_campaign", fake_run)
    monkeypatch.chdir(tmp_path)
    p = write_toml(tmp_path, MC_HEAD.replace('name = "mc"', f"name = {json.dumps(name)}"))
    assert main(["campaign", str(p)]) == 130
    assert seen == [Path("campaigns") / folder]
