"""Campaign folders: damaged, locked, linked and foreign folders refused and kept; an engine that does not
start, a full disk, SIGKILL of the parent, merges, rerun (issues 13, 27)."""

import json
import os
import shutil
import signal
import subprocess
import sys
import time

import pyarrow.parquet as pq
import pytest

from campaign_common import FOUR, ROOT, copy_campaign, free_port, write_toml
from harness.campaign import spec as cspec
from harness.campaign import store
from harness.campaign.runner import run_campaign
from harness.cli import main


# ---- campaign folders: claimed, locked, never through a link, damaged ones refused (issue 27) ----------------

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
    d = copy_campaign(four, tmp_path)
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
    d = copy_campaign(four, tmp_path)
    lock = rundir.RunLock(d)  # as a running campaign holds it
    try:
        assert main(["campaign", str(d / "campaign.toml"), "--out", str(d), "--resume", "--workers", "1"]) == 2
        err = capsys.readouterr().err
        assert f"in use by another vvroll process (pid {os.getpid()})" in err and len(err.strip().splitlines()) == 1
    finally:
        lock.close()


def test_rows_without_campaign_json_and_foreign_files_are_refused(four, tmp_path, capsys):
    d = copy_campaign(four, tmp_path)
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
    assert main(["campaign", str(write_toml(tmp_path, FOUR)), "--out", str(out), "--workers", "1"]) == 2
    err = capsys.readouterr().err
    assert "symbolic link" in err and len(err.strip().splitlines()) == 1, err
    assert (victim.is_dir() and not list(victim.iterdir())) or victim.read_text() == "precious"


def test_an_engine_that_does_not_start_leaves_failed_and_the_retry_flies(tmp_path, capsys):
    p = write_toml(tmp_path, FOUR.replace('"controller.weights.q_alpha" = [10.0, 20.0]', ""))
    out = tmp_path / "out"
    assert main(["campaign", str(p), "--out", str(out), "--scheduler", f"tcp://127.0.0.1:{free_port()}"]) == 2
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
    p = write_toml(tmp_path, FOUR.replace('"controller.weights.q_alpha" = [10.0, 20.0]', '"controller.weights.q_alpha" = [10.0]'))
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
    p = write_toml(tmp_path, FOUR.replace('"controller.weights.q_alpha" = [10.0, 20.0]', '"controller.weights.q_alpha" = [10.0]'))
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
    p = write_toml(tmp_path, text)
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
    c = cspec.load(write_toml(tmp_path, FOUR))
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
    d = copy_campaign(four, tmp_path)
    assert main(["campaign", "rerun", str(d), "0"]) == 0
    capsys.readouterr()
    assert main(["campaign", "rerun", str(d), "0"]) == 2
    err = capsys.readouterr().err
    assert "add --force to fly the row again there" in err and "use --force to replace" not in err
    assert main(["campaign", "rerun", str(d), "0", "--force"]) == 0
    assert main(["campaign", str(d / "campaign.toml"), "--out", str(tmp_path / "x"), "--force"]) == 2
    assert "--force: only with `campaign rerun`" in capsys.readouterr().err


def test_a_table_written_before_the_margin_columns_reads_them_as_null(four, tmp_path):
    """Strict reading refuses a foreign table, not an older one of ours: the columns added later
    (store.ADDED_LATER) read as null."""
    d = copy_campaign(four, tmp_path)
    t = pq.read_table(d / store.TABLE)
    pq.write_table(t.drop_columns(list(store.ADDED_LATER)), d / store.TABLE)
    info, table = __import__("harness.campaign.runner", fromlist=["read_folder"]).read_folder(d)
    assert table.num_rows == 4 and table.column("least_disk_margin_db").null_count == 4
    assert main(["report", str(d), "--out", str(tmp_path / "rep")]) == 0
