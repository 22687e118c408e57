"""Campaigns (harness.campaign_*): the Dask engine on a LocalCluster, the Parquet table, resume, lost
workers, the campaign report. Files: test_campaign_files.py; folders: test_campaign_folders.py; a stock
`dask scheduler`/`dask worker` and --scheduler: test_campaign_scheduler.py. Runs are short truth-model runs
(the engine, not the physics, is under test here); the four-run grid is conftest.py's `four`.
"""

import json
import os
import shutil
import signal
import subprocess
import sys
import threading
import time

import pyarrow.parquet as pq
import pytest

from campaign_common import FOUR, ROOT, SEARCH, comparable_rows, write_toml
from harness import metrics
from harness.campaign import spec as cspec
from harness.campaign import store
from harness.campaign import tables as ctables
from harness.campaign.runner import run_campaign
from harness.cli import main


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
    assert comparable_rows(part) == comparable_rows(full)
    with pytest.raises(Exception, match="already holds"):
        run_campaign(c, part, workers=1, progress=False)


def test_search_resume_equivalence_and_budget(tmp_path):
    c = cspec.load(write_toml(tmp_path, SEARCH))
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
    assert comparable_rows(part) == comparable_rows(full)


def test_killed_worker_costs_one_row(tmp_path):
    """SIGKILL the worker process flying a run: that row is an error with the reason, the rest complete."""
    text = FOUR.replace("duration_s = 0.6", "duration_s = 4.0")
    c = cspec.load(write_toml(tmp_path, text))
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
    p = write_toml(tmp_path, text)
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



def test_the_campaign_bench_builds_its_case():
    """`vvroll campaign bench` builds its roll case through the campaign loader (it broke when spec
    stopped importing tomllib itself)."""
    from harness.campaign.bench import _roll
    c, case = _roll(0.5)
    assert c.name == "bench" and case.params == {"failures[0].fraction": 0.5} and case.plant == "truth"
