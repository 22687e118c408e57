"""Campaigns (harness.campaign_*): files, the Dask engine, the Parquet table, resume, lost workers.

Runs are short truth-model runs (the engine, not the physics, is under test here); the
real-cluster test starts a stock `dask scheduler` and `dask worker` on 127.0.0.1 and tears
them down.
"""

import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import pyarrow.parquet as pq
import pytest

from harness import metrics

from harness.campaign import cases as ccases
from harness.campaign import spec as cspec
from harness.campaign import store
from harness.campaign import tables as ctables
from harness.campaign.runner import run_campaign
from harness.cli import main

ROOT = Path(__file__).resolve().parents[1]
BIN = Path(sys.executable).parent

FOUR = """
name = "four"
base = "alpha-pulse"
plants = ["truth"]
[set]
duration_s = 0.6
"commands.alpha_deg[0].duration_s" = 0.3
[grid]
"condition.mach" = [0.6, 0.7]
"controller.weights.q_alpha" = [10.0, 20.0]
"""

SEARCH = """
name = "search"
base = "alpha-pulse"
plants = ["truth"]
[set]
duration_s = 0.5
[dispersions]
seed = 3
[dispersions.parameters]
"condition.mach" = {dist = "uniform", low = 0.6, high = 0.8}
"commands.alpha_deg[0].amplitude" = {dist = "normal", mean = 6.0, std = 1.0, low = 4.0, high = 8.0}
[search]
objective = "least_damping"
budget_runs = 16
popsize = 2
refine_fraction = 0.25
seed = 5
"""

# the only columns that may differ between two flights of a row: timing, where it flew, where its history went
RESULT_COLUMNS_IGNORED = {"wall_s", "cpu_s", "worker", "history"}


def _write(tmp_path, text, name="c.toml"):
    p = tmp_path / name
    p.write_text(text)
    return p


def _comparable(out):
    df = store.read_frame(out).sort_values("row_id").reset_index(drop=True)
    return df.drop(columns=sorted(RESULT_COLUMNS_IGNORED)).to_json()


@pytest.fixture(scope="module")
def four(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("four")
    c = cspec.load(_write(tmp, FOUR))
    out = tmp / "out"
    res = run_campaign(c, out, workers=2, keep_histories=True, progress=False)
    return c, out, res


def test_four_run_campaign_on_a_local_cluster(four):
    c, out, res = four
    df = store.read_frame(out)
    assert len(df) == 4 and res["flown"] == 4
    assert sorted(df.row_id) == [0, 1, 2, 3]
    assert set(df.status) == {"completed"}
    assert set(df["param.condition.mach"]) == {0.6, 0.7}
    assert set(df["param.controller.weights.q_alpha"]) == {10.0, 20.0}
    assert df.least_damping.notna().all()
    paper_ids = {c.claim_id for c in metrics.CLAIMS["alpha_pulse"]}
    from harness.criteria import base_id
    assert all(paper_ids <= {c["claim_id"] for c in crit} and {base_id(c["claim_id"]) for c in crit}
               <= ctables.criterion_ids("alpha_pulse") for crit in df.criteria)
    assert df.worker.str.startswith("tcp://127.0.0.1:").all()
    assert df.worker.nunique() == 2  # both worker processes flew
    assert (df.cpu_s > 0).all() and (df.wall_s >= df.cpu_s * 0.5).all()
    assert len(set(df.digest)) == 4
    info = json.loads((out / "campaign.json").read_text())
    assert info["status"] == "completed" and info["versions"]["jsbsim"]
    assert (out / "campaign.toml").read_text() == c.text


def test_histories_kept_as_parquet(four):
    _, out, _ = four
    df = store.read_frame(out)
    for _, r in df.iterrows():
        assert r.history == str(out / "histories" / f"row-{int(r.row_id):06d}.parquet")
        hist = pq.read_table(r.history)
        assert hist.num_rows == 60 and "p_stab_rad_s" in hist.column_names  # 0.6 s at 10 ms


def test_strict_fails_when_a_row_does_not_pass(four, capsys):
    _, out, _ = four  # 0.6-s runs: the claims' windows are not reached, so no row is PASS
    assert main(["campaign", str(out / "campaign.toml"), "--out", str(out), "--resume", "--workers", "1"]) == 0
    assert main(["campaign", str(out / "campaign.toml"), "--out", str(out), "--resume", "--workers", "1",
                 "--strict"]) == 1
    assert "4 already in the table" in capsys.readouterr().out


def test_parquet_schema(four):
    _, out, _ = four
    schema = pq.read_schema(out / store.TABLE)
    expected = store.schema({"condition.mach": "float", "controller.weights.q_alpha": "float"})
    assert schema.names == expected.names
    for name in expected.names:
        assert schema.field(name).type == expected.field(name).type, name
    crit = schema.field("criteria").type.value_type
    assert [crit.field(i).name for i in range(crit.num_fields)] == ["claim_id", "group", "figure", "description",
                                                                     "value", "unit", "op", "threshold", "verdict",
                                                                     "gating", "note"]
    groups = {c["group"] for crit_list in store.read_frame(out).criteria for c in crit_list}
    assert groups == {"paper", "general"}


def test_a_row_reflies_to_the_same_result(four, capsys):
    _, out, _ = four
    row = store.read_frame(out).set_index("row_id").loc[3]
    assert main(["campaign", "rerun", str(out), "3"]) == 0
    printed = capsys.readouterr().out
    assert f"vvroll fly {out}/rerun/row-3.toml --plant truth" in printed
    modes = (out / "rerun" / "row-3" / "truth" / "modes.csv").read_text().splitlines()[1:]
    least = min(float(line.split(",")[4]) for line in modes)
    assert least == pytest.approx(row.least_damping, rel=1e-12)
    assert main(["campaign", "rerun", str(out), "99"]) == 2


def test_resume_gives_the_uninterrupted_table(four, tmp_path):
    c, full, _ = four
    part = tmp_path / "part"
    part.mkdir()
    shutil.copy(full / "campaign.json", part / "campaign.json")
    table = pq.read_table(full / store.TABLE)
    pq.write_table(table.filter(table.column("row_id").to_numpy() % 2 == 1), part / store.TABLE)  # rows 1 and 3 done
    res = run_campaign(c, part, workers=1, resume=True, progress=False)
    assert (res["flown"], res["skipped"]) == (2, 2)
    assert _comparable(part) == _comparable(full)
    with pytest.raises(Exception, match="already holds"):
        run_campaign(c, part, workers=1, progress=False)


def test_search_resume_equivalence_and_budget(tmp_path):
    c = cspec.load(_write(tmp_path, SEARCH))
    full = tmp_path / "full"
    res = run_campaign(c, full, workers=2, progress=False)
    df = store.read_frame(full)
    assert len(df) == res["search"]["runs"] and 13 <= len(df) <= 16  # a point flown once is not flown again
    assert set(df.kind) == {"search-de", "search-refine"}
    assert (df.kind == "search-de").sum() == 10  # (1 + 1 generation) x population 5 (scipy's least)
    assert df.objective_margin.notna().all()
    assert res["search"]["best_margin"] == pytest.approx(df.objective_margin.min())
    part = tmp_path / "part"
    part.mkdir()
    shutil.copy(full / "campaign.json", part / "campaign.json")
    table = pq.read_table(full / store.TABLE)
    pq.write_table(table.filter(table.column("row_id").to_numpy() < 5), part / store.TABLE)
    res2 = run_campaign(c, part, workers=2, resume=True, progress=False)
    assert (res2["flown"], res2["skipped"]) == (len(df) - 5, 5)
    assert _comparable(part) == _comparable(full)


def test_killed_worker_costs_one_row(tmp_path):
    """SIGKILL the worker process flying a run: that row is an error with the reason, the rest complete."""
    text = FOUR.replace("duration_s = 0.6", "duration_s = 4.0")
    c = cspec.load(_write(tmp_path, text))
    out = tmp_path / "out"
    killed = {}

    def killer():
        import harness.campaign.engine as eng
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline and not killed:
            engines = [e for e in list(eng.Engine._live) if e.client is not None]
            if engines and engines[0].inflight:
                client = engines[0].client
                busy = {w: ks for w, ks in client.processing().items() if ks}
                if busy:
                    time.sleep(0.4)
                    pids = client.run(os.getpid)
                    worker = sorted(busy)[0]
                    killed["key"] = busy[worker][0]
                    os.kill(pids[worker], signal.SIGKILL)
                    return
            time.sleep(0.05)

    t = threading.Thread(target=killer, daemon=True)
    t.start()
    run_campaign(c, out, workers=2, progress=False)
    t.join(5)
    assert killed, "no worker was seen flying a run"
    df = store.read_frame(out)
    assert len(df) == 4
    errors = df[df.status == "error"]
    assert len(errors) == 1, df[["row_id", "status", "message"]]
    assert "worker process died" in errors.message.iloc[0]
    assert killed["key"].startswith(f"fly-{int(errors.row_id.iloc[0])}-")
    assert (df[df.status != "error"].status == "completed").all()
    res = run_campaign(c, out, workers=1, resume=True, progress=False)  # the lost run is flown again
    assert (res["flown"], res["skipped"]) == (1, 3)
    df = store.read_frame(out)
    assert len(df) == 4 and set(df.status) == {"completed"}


def _free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_campaign_on_a_stock_dask_scheduler_and_worker(tmp_path):
    port = _free_port()
    addr = f"tcp://127.0.0.1:{port}"
    env = {**os.environ, "PYTHONPATH": str(ROOT), "OPENBLAS_NUM_THREADS": "1"}
    procs = [subprocess.Popen([str(BIN / "dask"), "scheduler", "--host", "127.0.0.1", "--port", str(port),
                               "--no-dashboard"], env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                              start_new_session=True)]
    try:
        deadline = time.monotonic() + 60
        while True:  # the scheduler is listening
            try:
                socket.create_connection(("127.0.0.1", port), timeout=1).close()
                break
            except OSError:
                assert time.monotonic() < deadline, "dask scheduler did not start"
                time.sleep(0.2)
        procs.append(subprocess.Popen([str(BIN / "dask"), "worker", addr, "--nworkers", "2", "--nthreads", "1",
                                       "--no-dashboard", "--host", "127.0.0.1"], env=env, stdout=subprocess.DEVNULL,
                                      stderr=subprocess.DEVNULL, start_new_session=True))
        p = _write(tmp_path, FOUR)
        out = tmp_path / "out"
        assert main(["campaign", str(p), "--out", str(out), "--scheduler", addr]) == 0
        df = store.read_frame(out)
        assert len(df) == 4 and set(df.status) == {"completed"}
        assert json.loads((out / "campaign.json").read_text())["scheduler"] == addr
    finally:
        for proc in reversed(procs):
            try:
                os.killpg(proc.pid, signal.SIGTERM)
            except ProcessLookupError:
                pass
        for proc in reversed(procs):
            try:
                proc.wait(timeout=15)
            except subprocess.TimeoutExpired:
                os.killpg(proc.pid, signal.SIGKILL)
                proc.wait(timeout=5)


def test_unreachable_scheduler_is_a_user_error(tmp_path, capsys):
    p = _write(tmp_path, FOUR)
    code = main(["campaign", str(p), "--out", str(tmp_path / "o"), "--scheduler", f"tcp://127.0.0.1:{_free_port()}"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and "cannot connect" in err[0]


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
    p = _write(tmp_path, text, "bad.toml")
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
    p, out = _write(tmp_path, FOUR), tmp_path / "o"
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


def test_report_of_a_grid_campaign(four, tmp_path, capsys):
    _, out, _ = four
    assert main(["report", str(out), "--out", str(tmp_path / "rep")]) == 0
    html = (tmp_path / "rep" / "report.html").read_text()
    for text in ("Envelope maps", "Least damping ratio over the grid, truth", "Worst cases",
                 f"vvroll campaign rerun {out} 0", "Campaign definition and provenance"):
        assert text in html, text
    assert html.count("<img") >= 2


def test_report_rejects_a_folder_without_rows(tmp_path):
    (tmp_path / "campaign.json").write_text("{}")
    (tmp_path / "rows").mkdir()
    assert main(["report", str(tmp_path), "--out", str(tmp_path / "rep")]) == 2


def test_ctrl_c_keeps_finished_rows_and_resume_completes(tmp_path):
    """SIGINT to the campaign's process group (a terminal's Ctrl-C) after the first row: exit 130,
    no worker's traceback, the finished rows kept in rows.parquet; --resume flies only the rest."""
    text = FOUR.replace("duration_s = 0.6", "duration_s = 1.5").replace(
        '"condition.mach" = [0.6, 0.7]', '"condition.mach" = [0.6, 0.65, 0.7]')
    p = _write(tmp_path, text)
    out = tmp_path / "out"
    err = tmp_path / "stderr.txt"
    cmd = [sys.executable, "-c", "import sys; from harness.cli import main; sys.exit(main())",
           "campaign", str(p), "--out", str(out), "--workers", "1"]
    env = {**os.environ, "PYTHONPATH": str(ROOT), "OPENBLAS_NUM_THREADS": "1"}
    with open(err, "w") as fh:
        proc = subprocess.Popen(cmd, env=env, stderr=fh, stdout=subprocess.DEVNULL, start_new_session=True)
    deadline = time.monotonic() + 90
    while " 1/6 " not in err.read_text() and " 2/6 " not in err.read_text():
        assert proc.poll() is None and time.monotonic() < deadline, err.read_text()
        time.sleep(0.1)
    os.killpg(proc.pid, signal.SIGINT)
    assert proc.wait(timeout=60) == 130, err.read_text()
    kept = store.read_frame(out)
    assert 1 <= len(kept) < 6 and set(kept.status) == {"completed"}, kept[["row_id", "status", "message"]]
    assert "interrupted" in err.read_text() and json.loads((out / "campaign.json").read_text())["status"] == "interrupted"
    assert "Traceback" not in err.read_text(), err.read_text()  # the workers ignore it (campaign.worker_init)
    c = cspec.load(p)
    res = run_campaign(c, out, workers=2, resume=True, progress=False)
    assert res["skipped"] == len(kept) and res["flown"] == 6 - len(kept)
    df = store.read_frame(out)
    assert sorted(df.row_id) == list(range(6)) and set(df.status) == {"completed"}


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
    p = _write(tmp_path, MC_HEAD + '[grid]\n"condition.mach" = {start = 0.5, stop = 0.8, num = 1000}\n'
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
    c = cspec.load(_write(tmp_path, text))
    rng = np.random.default_rng(7)
    draws = [d.sample(rng, 5) for d in c.dispersions]
    seeds = rng.integers(0, 2**31 - 1, 5)
    cases = c.cases()
    assert [x.params["condition.mach"] for x in cases] == list(draws[0])
    assert [x.scenario_raw["seed"] for x in cases] == list(seeds)
    monkeypatch.setattr(ccases, "SAMPLE_BLOCK", 2)
    a, b = cspec.load(_write(tmp_path, text)).cases(), cspec.load(_write(tmp_path, text)).cases()
    assert [x.digest for x in a] == [x.digest for x in b] and len({x.digest for x in a}) == 5


def test_a_later_invalid_combination_becomes_an_error_row_saying_why(monkeypatch, tmp_path):
    """Beyond the cases validated at load, a combination that is not a valid scenario is flown as
    a row whose worker refuses it: status error, the scenario's reason in the message."""
    from harness.campaign.task import fly_case
    text = ('name = "combo"\nbase = "alpha-pulse"\nplants = ["truth"]\n[grid]\n"duration_s" = [1.0, 0.5]\n'
            '"commands.alpha_deg[0].start_s" = [0.0, 0.8]\n')
    p = _write(tmp_path, text)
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
    p = _write(tmp_path, MC_HEAD.replace('name = "mc"', f"name = {json.dumps(name)}"))
    assert main(["campaign", str(p)]) == 130
    assert seen == [Path("campaigns") / folder]


# ---- campaign folders: claimed, locked, never through a link, damaged ones refused (issue 27) ----------------

def _copy(four, tmp_path, name="copy"):
    _, out, _ = four
    dst = tmp_path / name
    shutil.copytree(out, dst, ignore=shutil.ignore_patterns("rerun", ".vvroll.lock"))
    return dst


def _foreign_parquet(d):
    pq.write_table(__import__("pyarrow").table({"x": [1, 2]}), d / store.TABLE)


def _other_campaigns_rows(d):
    import pyarrow as pa
    t = pq.read_table(d / store.TABLE)
    pq.write_table(t.set_column(t.schema.get_field_index("campaign"), "campaign",
                                pa.array(["other"] * t.num_rows)), d / store.TABLE)


FOLDER_DAMAGE = {
    "truncated_table": (lambda d: (d / store.TABLE).write_bytes((d / store.TABLE).read_bytes()[:300]),
                        "rows.parquet: not a readable Parquet table"),
    "empty_table": (lambda d: (d / store.TABLE).write_bytes(b""), "rows.parquet: not a readable Parquet table"),
    "bad_part": (lambda d: (d / store.PARTS / "part-000007.parquet").write_bytes(b"PAR1junk"),
                 "part-000007.parquet: not a readable Parquet table"),
    "foreign_table": (_foreign_parquet, "rows.parquet: not a vvroll campaign table of this campaign (no column"),
    "other_campaigns_rows": (_other_campaigns_rows, "rows.parquet: holds rows of campaign 'other', not 'four'"),
    "corrupt_info": (lambda d: (d / "campaign.json").write_bytes((d / "campaign.json").read_bytes()[:60]),
                     "campaign.json: not valid JSON"),
    "empty_info": (lambda d: (d / "campaign.json").write_bytes(b""), "campaign.json: not valid JSON"),
    "binary_info": (lambda d: (d / "campaign.json").write_bytes(b"\xff\xfe{}"), "campaign.json: not UTF-8"),
    "list_info": (lambda d: (d / "campaign.json").write_text("[1, 2]"), "campaign.json: not a vvroll campaign.json"),
    "foreign_info": (lambda d: (d / "campaign.json").write_text('{"name": "x"}'), "not a vvroll campaign.json"),
}


@pytest.mark.parametrize("verb", ["resume", "report", "rerun"])
@pytest.mark.parametrize("case", sorted(FOLDER_DAMAGE))
def test_a_damaged_campaign_folder_is_refused_in_one_line_and_kept(four, tmp_path, capsys, case, verb):
    """--resume, report and rerun on a damaged folder: exit 2, one line naming the file and what is
    wrong, before anything is flown or written; every file of the folder left as it was."""
    c, _, _ = four
    d = _copy(four, tmp_path)
    damage, expect = FOLDER_DAMAGE[case]
    damage(d)
    before = {p.relative_to(d): p.read_bytes() for p in d.rglob("*") if p.is_file() and p.name != ".vvroll.lock"}
    argv = {"resume": ["campaign", str(d / "campaign.toml"), "--out", str(d), "--resume", "--workers", "1"],
            "report": ["report", str(d), "--out", str(tmp_path / "rep")],
            "rerun": ["campaign", "rerun", str(d), "1"]}[verb]
    if verb == "resume":
        shutil.copy(d / "campaign.toml", tmp_path / "c.toml")
        argv[1] = str(tmp_path / "c.toml")
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err, err
    assert expect in err, err
    after = {p.relative_to(d): p.read_bytes() for p in d.rglob("*") if p.is_file() and p.name != ".vvroll.lock"}
    assert after == before  # nothing changed, every intact part kept
    assert not (tmp_path / "rep").exists() and not (d / "rerun").exists()


def test_a_second_campaign_into_a_locked_folder_is_refused_with_the_holders_pid(four, tmp_path, capsys):
    from harness import rundir
    d = _copy(four, tmp_path)
    lock = rundir.RunLock(d)  # as a running campaign holds it
    try:
        assert main(["campaign", str(d / "campaign.toml"), "--out", str(d), "--resume", "--workers", "1"]) == 2
        err = capsys.readouterr().err
        assert f"in use by another vvroll process (pid {os.getpid()})" in err and len(err.strip().splitlines()) == 1
    finally:
        lock.close()


def test_rows_without_campaign_json_and_foreign_files_are_refused(four, tmp_path, capsys):
    d = _copy(four, tmp_path)
    (d / "campaign.json").unlink()
    assert main(["campaign", str(d / "campaign.toml"), "--out", str(d), "--resume", "--workers", "1"]) == 2
    assert "holds campaign rows but no campaign.json: cannot tell which campaign" in capsys.readouterr().err
    home = tmp_path / "home"
    home.mkdir()
    (home / "thesis.tex").write_text("precious")
    assert main(["campaign", str(d / "campaign.toml"), "--out", str(home), "--workers", "1"]) == 2
    assert "already holds files that are not a campaign's (thesis.tex)" in capsys.readouterr().err
    assert sorted(p.name for p in home.iterdir()) == [".vvroll.lock", "thesis.tex"]


@pytest.mark.parametrize("target", ["campaign.toml", "campaign.json", "rows", "histories"])
def test_a_link_in_a_campaign_folder_is_refused_never_followed(tmp_path, capsys, target):
    out = tmp_path / "out"
    (out / "rows").mkdir(parents=True)
    victim = tmp_path / "victim"
    victim.mkdir() if target in ("rows", "histories") else victim.write_text("precious")
    if target in ("rows", "histories"):
        (out / "rows").rmdir() if target == "rows" else None
        (out / target).symlink_to(victim)
    else:
        (out / target).symlink_to(victim)
    assert main(["campaign", str(_write(tmp_path, FOUR)), "--out", str(out), "--workers", "1"]) == 2
    err = capsys.readouterr().err
    assert "symbolic link" in err and len(err.strip().splitlines()) == 1, err
    assert (victim.is_dir() and not list(victim.iterdir())) or victim.read_text() == "precious"


def test_an_engine_that_does_not_start_leaves_failed_and_the_retry_flies(tmp_path, capsys):
    p = _write(tmp_path, FOUR.replace('"controller.weights.q_alpha" = [10.0, 20.0]', ""))
    out = tmp_path / "out"
    assert main(["campaign", str(p), "--out", str(out), "--scheduler", f"tcp://127.0.0.1:{_free_port()}"]) == 2
    info = json.loads((out / "campaign.json").read_text())
    assert info["status"].startswith("failed: engine did not start: --scheduler tcp://127.0.0.1:")
    assert "cannot connect" in info["status"] and not (out / store.TABLE).exists()
    capsys.readouterr()
    assert main(["campaign", str(p), "--out", str(out), "--workers", "1"]) == 0
    assert json.loads((out / "campaign.json").read_text())["status"] == "completed"
    assert len(store.read_frame(out)) == 2


def test_a_full_disk_keeps_every_written_row_says_so_and_resume_completes(tmp_path, monkeypatch, capsys):
    """The second row cannot be written: the campaign stops (exit 2, one line), campaign.json says
    failed (rewritten in place: no room for a copy either), the first row is kept; --resume flies the rest."""
    import errno

    from harness import rundir
    p = _write(tmp_path, FOUR.replace('"controller.weights.q_alpha" = [10.0, 20.0]', '"controller.weights.q_alpha" = [10.0]'))
    out = tmp_path / "out"
    real = rundir.write_atomic
    written = []

    def full(path, data, **kw):
        if path.name.startswith("part-") and written:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(path))
        if path.name == "campaign.json" and written:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(path))
        if path.name.startswith("part-"):
            written.append(path)
        return real(path, data, **kw)

    monkeypatch.setattr(rundir, "write_atomic", full)
    assert main(["campaign", str(p), "--out", str(out), "--workers", "1"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err[-1].startswith("error: cannot write a row of the campaign table:") and "No space left" in err[-1], err
    info = json.loads((out / "campaign.json").read_text())
    assert info["status"].startswith("failed: cannot write a row") and info["flown"] == 1
    assert len(store.read_frame(out)) == 1 and not list(out.rglob(".*.tmp"))
    monkeypatch.setattr(rundir, "write_atomic", real)
    assert main(["campaign", str(p), "--out", str(out), "--workers", "1", "--resume"]) == 0
    assert "(1 flown, 1 already in the table" in capsys.readouterr().out
    assert len(store.read_frame(out)) == 2


def test_a_final_merge_on_a_full_disk_says_the_table_was_not_merged_and_resume_merges(tmp_path, monkeypatch, capsys):
    """Every row flown, but rows.parquet cannot be written: exit 2 in one line, campaign.json says the
    flying completed and the table was not merged; the rows are read from their parts; --resume merges."""
    import errno

    from harness import rundir
    p = _write(tmp_path, FOUR.replace('"controller.weights.q_alpha" = [10.0, 20.0]', '"controller.weights.q_alpha" = [10.0]'))
    out = tmp_path / "out"
    real = rundir.write_atomic

    def full(path, data, **kw):
        if path.name == store.TABLE:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(path))
        return real(path, data, **kw)

    monkeypatch.setattr(rundir, "write_atomic", full)
    assert main(["campaign", str(p), "--out", str(out), "--workers", "1"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err[-1].startswith("error: cannot merge the campaign table:") and "No space left" in err[-1], err
    info = json.loads((out / "campaign.json").read_text())
    assert info["status"] == "completed" and info["table"].startswith("not merged: cannot merge the campaign table")
    assert not (out / store.TABLE).exists() and len(store.read_frame(out)) == 2
    monkeypatch.setattr(rundir, "write_atomic", real)
    assert main(["campaign", str(p), "--out", str(out), "--workers", "1", "--resume"]) == 0
    info = json.loads((out / "campaign.json").read_text())
    assert info["table"] == "merged" and (out / store.TABLE).exists() and len(store.read_frame(out)) == 2


def test_sigkill_of_the_parent_loses_no_finished_row_and_resume_completes(tmp_path):
    """Every row is on disk as soon as the parent has it: after SIGKILL (no chance to merge or write
    campaign.json) the folder holds every row received, campaign.json says running, the lock went
    with the process, and --resume flies only the rest."""
    text = FOUR.replace("duration_s = 0.6", "duration_s = 1.0").replace(
        '"condition.mach" = [0.6, 0.7]', '"condition.mach" = [0.6, 0.65, 0.7]')
    p = _write(tmp_path, text)
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "harness.cli", "campaign", str(p), "--out", str(out), "--workers", "1"]
    env = {**os.environ, "PYTHONPATH": str(ROOT), "OPENBLAS_NUM_THREADS": "1"}
    proc = subprocess.Popen(cmd, env=env, stderr=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                            start_new_session=True)
    deadline = time.monotonic() + 180
    while len(store.part_files(out)) < 2:
        assert proc.poll() is None and time.monotonic() < deadline
        time.sleep(0.05)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait(timeout=30)
    kept = store.read_frame(out)
    assert len(kept) >= 2 and set(kept.status) == {"completed"}
    assert json.loads((out / "campaign.json").read_text())["status"] == "running"
    res = run_campaign(cspec.load(p), out, workers=1, resume=True, progress=False)
    assert res["skipped"] == len(kept) and res["flown"] == 6 - len(kept)
    assert sorted(store.read_frame(out).row_id) == list(range(6))


def test_parts_are_merged_as_they_accumulate_in_order(tmp_path, monkeypatch):
    """Every COMPACT_PARTS parts are merged into one; a row flown again later replaces the earlier one."""
    from harness.campaign.task import row_record
    monkeypatch.setattr(store, "COMPACT_PARTS", 4)
    c = cspec.load(_write(tmp_path, FOUR))
    cases = c.cases()
    schema = store.schema(store.param_types(c.grid, []))
    rows = store.RowStore(tmp_path / "t", schema, c.name)

    def row(case, status):
        return row_record(case, status, "", [], {"least_damping": 0.1, "max_real_s_1_s": 0.0,
                                                  "peak_rate_rad_s": 0.0, "t_end_s": 0.6, "lp_active_steps": 0},
                          1.0, 1.0, "w")

    for i in range(10):
        rows.append(row(cases[i % 4], "error" if i < 4 else "completed"))
        assert len(store.part_files(tmp_path / "t")) <= 4
    table = store.read_table(tmp_path / "t", schema, c.name)
    assert sorted(table.column("row_id").to_pylist()) == [0, 1, 2, 3]
    assert set(table.column("status").to_pylist()) == {"completed"}
    rows.consolidate()
    assert not store.part_files(tmp_path / "t") and pq.read_table(tmp_path / "t" / store.TABLE).num_rows == 4


def test_rerun_says_the_flag_it_has(four, tmp_path, capsys):
    d = _copy(four, tmp_path)
    assert main(["campaign", "rerun", str(d), "0"]) == 0
    capsys.readouterr()
    assert main(["campaign", "rerun", str(d), "0"]) == 2
    err = capsys.readouterr().err
    assert "add --force to fly the row again there" in err and "use --force to replace" not in err
    assert main(["campaign", "rerun", str(d), "0", "--force"]) == 0
    assert main(["campaign", str(d / "campaign.toml"), "--out", str(tmp_path / "x"), "--force"]) == 2
    assert "--force: only with `campaign rerun`" in capsys.readouterr().err


# ---- --scheduler: checked before connecting; what answers must be a Dask scheduler (issue 27) ---------------

@pytest.mark.parametrize("addr,expect", [
    ("tcp://127.0.0.1:99999", "Port out of range"), ("tcp://[::1:8786", "Invalid IPv6 URL"),
    ("tls://127.0.0.1:8786", "the tls:// transport is not supported"), ("inproc://x", "inproc:// transport"),
    ("tcp://127.0.0.1:abc", "Port could not be cast"), ("", "empty"), ("tcp://:8786", "no host"),
    ("tcp://127.0.0.1", "no port"), ("tcp://127.0.0.1:0", "port 0 is not in 1..65535"),
    ("tcp://h_x:1", "not a host name"), ("tcp://user@host:1", "only a host and a port")])
def test_bad_scheduler_addresses_are_refused_before_connecting(tmp_path, capsys, addr, expect):
    p = _write(tmp_path, FOUR)
    assert main(["campaign", str(p), "--out", str(tmp_path / "o"), "--scheduler", addr]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and expect in err and "--scheduler" in err, err
    assert not (tmp_path / "o").exists()  # refused while parsing the flags


def _silent_listener():
    s = socket.socket()
    s.bind(("127.0.0.1", 0))
    s.listen(4)
    return s, f"tcp://127.0.0.1:{s.getsockname()[1]}", s.close


def _http_server():
    import http.server
    httpd = http.server.HTTPServer(("127.0.0.1", 0), http.server.BaseHTTPRequestHandler)
    threading.Thread(target=httpd.serve_forever, daemon=True).start()
    return httpd, f"tcp://127.0.0.1:{httpd.server_address[1]}", lambda: (httpd.shutdown(), httpd.server_close())


@pytest.mark.parametrize("server,expect", [(_silent_listener, "sent no Dask handshake within 1 s"),
                                           (_http_server, "sent no Dask handshake within 1 s")])
def test_what_answers_at_the_scheduler_address_must_be_dask(server, expect):
    """A silent TCP listener or an HTTP server (which waits for a request): refused within the
    handshake wait, before the Dask client writes a byte (it would read an HTTP reply's first 8
    bytes as a 3-EiB frame length)."""
    from harness.campaign.engine import Engine, EngineError
    _, addr, stop = server()
    try:
        t0 = time.monotonic()
        with pytest.raises(EngineError, match=expect):
            with Engine(scheduler=addr, connect_timeout_s=1.0):
                pass
        assert time.monotonic() - t0 < 10
    finally:
        stop()


def test_a_service_that_speaks_first_but_is_not_dask_is_refused():
    from harness.campaign.engine import EngineError, _probe
    s = socket.socket()
    s.bind(("127.0.0.1", 0))
    s.listen(1)

    def serve():
        conn, _ = s.accept()
        conn.sendall(b"SSH-2.0-OpenSSH_9.6\r\n")
        time.sleep(2)
        conn.close()

    threading.Thread(target=serve, daemon=True).start()
    try:
        with pytest.raises(EngineError, match="not a Dask scheduler"):
            _probe(f"tcp://127.0.0.1:{s.getsockname()[1]}", 5.0)
    finally:
        s.close()


def test_a_table_written_before_the_margin_columns_reads_them_as_null(four, tmp_path):
    """Strict reading refuses a foreign table, not an older one of ours: the columns added later
    (store.ADDED_LATER) read as null."""
    d = _copy(four, tmp_path)
    t = pq.read_table(d / store.TABLE)
    pq.write_table(t.drop_columns(list(store.ADDED_LATER)), d / store.TABLE)
    info, table = __import__("harness.campaign.runner", fromlist=["read_folder"]).read_folder(d)
    assert table.num_rows == 4 and table.column("least_disk_margin_db").null_count == 4
    assert main(["report", str(d), "--out", str(tmp_path / "rep")]) == 0


def test_the_campaign_bench_builds_its_case():
    """`vvroll campaign bench` builds its roll case through the campaign loader (it broke when spec
    stopped importing tomllib itself)."""
    from harness.campaign.bench import _roll
    c, case = _roll(0.5)
    assert c.name == "bench" and case.params == {"failures[0].fraction": 0.5} and case.plant == "truth"
