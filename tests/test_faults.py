"""Fault injection (issue 13, 27): concurrent writers, existing and linked output folders, unwritable outputs,
a full disk, names that try to leave the output tree, bad numbers on the command line, --strict, validate's
lock. Signals and killed workers: test_faults_signals.py; damaged folders, plot and the API:
test_faults_folders.py. Truth plant and short runs only, so it stays fast."""

import csv
import errno
import json
import os
import signal
import subprocess
import sys

import pytest

from faults_common import REPO, vvroll_process, one_line_error, short_run, wait_rows
from harness import rundir
from harness.cli import main
from harness.cli import validate as commands
from harness.run import run_scenario


# ---- output folders ------------------------------------------------------------------------------

def test_a_second_fly_into_a_running_folder_is_refused(tmp_path, capsys):
    proc = vvroll_process("fly", "alpha-pulse", "--plant", "truth", "--duration", "30", "--out", str(tmp_path))
    try:
        wait_rows(tmp_path / "truth" / "history.csv", 10, proc)
        rc = main(["fly", "alpha-pulse", "--plant", "truth", "--duration", "0.1", "--out", str(tmp_path), "--force"])
        err = capsys.readouterr().err
        assert rc == 2 and "in use by another vvroll process (pid" in err and str(proc.pid) in err, err
    finally:
        proc.send_signal(signal.SIGTERM)
        proc.communicate(timeout=60)
    assert json.loads((tmp_path / "truth" / "run.json").read_text())["status"] == "interrupted"


def test_an_existing_run_folder_is_refused_unless_force(tmp_path, capsys):
    argv = ["fly", "alpha-pulse", "--plant", "truth", "--duration", "0.1", "--out", str(tmp_path)]
    assert main(argv) == 0
    before = (tmp_path / "truth" / "history.csv").read_bytes()
    capsys.readouterr()
    assert main(["fly", "beta-pulse", *argv[2:]]) == 2
    err = capsys.readouterr().err
    one_line_error(err)
    assert "already holds files" in err and "--force" in err
    assert (tmp_path / "truth" / "history.csv").read_bytes() == before
    assert main(["fly", "beta-pulse", *argv[2:], "--force"]) == 0
    assert json.loads((tmp_path / "truth" / "run.json").read_text())["scenario"]["name"] == "beta-pulse"
    # the other plant's folder holds beta-pulse now: alpha-pulse alone beside it is refused
    os.rename(tmp_path / "truth", tmp_path / "jsbsim")
    capsys.readouterr()
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert "holds a run of a different scenario ('beta-pulse'" in err, err


def test_validate_refuses_an_output_folder_with_runs_before_flying_anything(tmp_path, capsys):
    job_dir = commands.validate_jobs(tmp_path)[0].out_dir
    job_dir.mkdir(parents=True)
    (job_dir / "history.csv").write_text("old")
    assert main(["validate", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    one_line_error(err)
    assert "already holds files" in err and (job_dir / "history.csv").read_text() == "old"


def test_links_in_an_output_folder_are_never_followed(tmp_path, capsys):
    victim = tmp_path / "victim.txt"
    victim.write_text("precious")
    run = tmp_path / "out" / "truth"
    run.mkdir(parents=True)
    (run / "timing.csv").symlink_to(victim)
    for force in ([], ["--force"]):
        rc = main(["fly", "alpha-pulse", "--plant", "truth", "--duration", "0.1", "--out", str(tmp_path / "out"),
                   *force])
        err = capsys.readouterr().err
        assert rc == 2 and "symbolic link (timing.csv)" in err, err
    assert victim.read_text() == "precious"
    # the run folder itself a link
    (tmp_path / "elsewhere").mkdir()
    (tmp_path / "out2").mkdir()
    (tmp_path / "out2" / "truth").symlink_to(tmp_path / "elsewhere")
    assert main(["fly", "alpha-pulse", "--plant", "truth", "--duration", "0.1", "--out", str(tmp_path / "out2")]) == 2
    assert not any((tmp_path / "elsewhere").iterdir())
    # the low-level writers: a link planted after the check is refused (stream) or replaced (atomic)
    link = tmp_path / "link.csv"
    link.symlink_to(victim)
    with pytest.raises(rundir.OutputError, match="symbolic link"):
        rundir.open_stream(link)
    rundir.write_atomic(link, "new")
    assert victim.read_text() == "precious" and link.read_text() == "new" and not link.is_symlink()


@pytest.mark.parametrize("case", ["file", "dev_full", "plant_subfolder_file", "report_out_file",
                                  "validate_out_file"])
def test_unusable_output_exits_2_with_one_line(case, tmp_path, capsys):
    a_file = tmp_path / "a_file"
    a_file.write_text("x")
    fly = ["fly", "alpha-pulse", "--plant", "truth", "--duration", "0.1", "--out"]
    if case == "file":
        argv = fly + [str(a_file)]
    elif case == "dev_full":
        argv = fly + ["/dev/full"]
    elif case == "plant_subfolder_file":
        (tmp_path / "o").mkdir()
        (tmp_path / "o" / "truth").write_text("x")
        argv = fly + [str(tmp_path / "o")]
    elif case == "report_out_file":
        assert main(fly + [str(tmp_path / "run")]) == 0
        argv = ["report", str(tmp_path / "run" / "truth"), "--out", str(a_file)]
    else:
        argv = ["validate", "--out", str(a_file)]
    capsys.readouterr()
    assert main(argv) == 2
    err = capsys.readouterr().err
    one_line_error(err)
    assert "not a folder" in err or "Not a directory" in err, err


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes into read-only folders")
def test_read_only_output_folder_exits_2(tmp_path, capsys):
    (tmp_path / "ro").mkdir()
    os.chmod(tmp_path / "ro", 0o500)
    assert main(["fly", "alpha-pulse", "--plant", "truth", "--duration", "0.1", "--out", str(tmp_path / "ro")]) == 2
    one_line_error(capsys.readouterr().err)


class _FullDisk:
    """A text stream that raises ENOSPC once ``room`` characters have been written."""

    def __init__(self, inner, room):
        self.inner, self.room = inner, room

    def write(self, text):
        self.room -= len(text)
        if self.room < 0:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), self.inner.name)
        return self.inner.write(text)

    def __getattr__(self, name):
        return getattr(self.inner, name)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.inner.close()


def test_a_full_disk_mid_run_still_marks_the_end_status(tmp_path, monkeypatch, capsys):
    real_stream, real_atomic = rundir.open_stream, rundir.write_atomic

    def stream(path):
        fh = real_stream(path)
        return _FullDisk(fh, 20_000) if path.name == "history.csv" else fh

    def atomic(path, text):  # no room for a second copy: metrics.json fails, run.json is rewritten in place
        if path.name != "run.json" or json.loads(text)["status"] != "running":
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(path))
        return real_atomic(path, text)

    monkeypatch.setattr(rundir, "open_stream", stream)
    monkeypatch.setattr(rundir, "write_atomic", atomic)
    rc = main(["fly", "alpha-pulse", "--plant", "truth", "--duration", "2", "--out", str(tmp_path)])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and err[-1].startswith("error: ") and "No space left on device" in err[-1], err
    assert err[-1].count("No space left on device") == 1, err  # the cause said once
    info = json.loads((tmp_path / "truth" / "run.json").read_text())
    assert info["status"] == "error" and "output not written" in info["message"]
    assert not list(tmp_path.glob("truth/.*.tmp"))  # no temporary file left behind


# ---- names ---------------------------------------------------------------------------------------

@pytest.mark.parametrize("name,folder", [("../../escaped", "escaped"), ("/etc/passwd", "etc-passwd"),
                                         ("a/../../b", "a-..-..-b"), ("plain-name", "plain-name"),
                                         ("roll 50% $\\alpha$", "roll-50-alpha")])
def test_a_name_is_a_label_never_a_path(name, folder, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "work").mkdir()
    monkeypatch.chdir(tmp_path / "work")
    path = tmp_path / "s.toml"
    path.write_text(f'name = {json.dumps(name)}\nduration_s = 0.05\nplants = ["truth"]\n')
    assert main(["fly", str(path)]) == 0
    assert sorted(p.name for p in (tmp_path / "work" / "runs").iterdir()) == [folder]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s.toml", "work"]  # nothing outside runs/
    assert json.loads((tmp_path / "work" / "runs" / folder / "truth" / "run.json").read_text())["scenario"]["name"] == name


def test_slug_is_safe_for_any_text():
    from hypothesis import given, settings
    from hypothesis import strategies as st

    @settings(max_examples=300, deadline=None)
    @given(st.text())
    def check(name):
        s = rundir.slug(name)
        assert len(s) <= rundir.MAX_SLUG_CHARS and s not in (".", "..") and "/" not in s and "\x00" not in s
        assert not s.startswith((".", "-"))
        assert all(c.isascii() and (c.isalnum() or c in "._+=@-") for c in s)

    check()


def test_stdout_on_a_full_device_is_one_line(tmp_path):
    with open("/dev/full", "w") as full:
        env = {**os.environ, "PYTHONPATH": str(REPO), "OPENBLAS_NUM_THREADS": "1"}
        out = subprocess.run([sys.executable, "-m", "harness.cli", "list"], stdout=full, stderr=subprocess.PIPE,
                             text=True, env=env, timeout=60)
    assert out.returncode == 2
    one_line_error(out.stderr)
    assert "No space left on device" in out.stderr


def test_a_name_with_mathtext_reaches_the_report_as_text(tmp_path, capsys):
    path = tmp_path / "s.toml"
    path.write_text('name = "$\\\\frac{1}{$ 50% ^_^ $x$"\nduration_s = 0.2\nplants = ["truth"]\n')
    assert main(["fly", str(path), "--out", str(tmp_path / "run")]) == 0
    assert main(["report", str(tmp_path / "run" / "truth"), "--out", str(tmp_path / "report")]) == 0
    assert (tmp_path / "report" / "report.html").exists()


def test_metrics_json_is_byte_deterministic_and_timing_is_apart(tmp_path):
    s = short_run(duration_s=0.3)
    run_scenario(s, "truth", tmp_path / "a")
    run_scenario(s, "truth", tmp_path / "b")
    a, b = (json.loads((tmp_path / x / "metrics.json").read_text()) for x in "ab")
    for m in (a, b):  # the one measured wall-time verdict is machine-dependent by design
        m["criteria"] = [c for c in m.get("criteria", []) if c["claim_id"] != "real_time_margin"]
        m["summary"].get("verdicts", {}).clear()
    assert a == b and "controller_ms" not in a["summary"]
    assert "controller_ms" in json.loads((tmp_path / "a" / "timing.json").read_text())


@pytest.mark.parametrize("argv,expect", [(["validate", "--workers", "0"], "--workers: expected a whole number >= 1"),
                                         (["validate", "--workers", "-1"], "got -1"),
                                         (["bench", "--steps-repeat", "0"], "--steps-repeat must be >= 1"),
                                         (["bench", "--steps-repeat", "-1"], "--steps-repeat must be >= 1"),
                                         (["fly", "alpha-pulse", "--altitude-ft", "-1e308"], "altitude -1e+308 ft"),
                                         (["fly", "alpha-pulse", "--mach", "nan"], "expected a finite number"),
                                         (["fly", "alpha-pulse", "--failure-knowledge", "never:5"], "delayed:SECONDS"),
                                         (["fly", "alpha-pulse", "--failure-knowledge", ""], "delayed:SECONDS"),
                                         (["fly", "alpha-pulse", "--altitude-ft", "40000", "--mach", "0.3",
                                           "--bank-deg", "80"], "cannot trim")])
def test_bad_numbers_and_modes_on_the_command_line_exit_2(argv, expect, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err
    one_line_error(err)
    assert expect in err, err


# ---- --strict must be able to fail (issue 27) -----------------------------------------------------------------

def test_strict_fails_a_run_where_nothing_was_judged(tmp_path, capsys):
    """`groups = []` is refused; a scenario whose groups judge nothing it has (the paper's claims of
    a scenario that names none) flies, says so, and --strict exits 1."""
    empty = tmp_path / "empty.toml"
    empty.write_text('name = "e"\nduration_s = 0.2\nplants = ["truth"]\n[criteria]\ngroups = []\n')
    assert main(["fly", str(empty), "--strict", "--out", str(tmp_path / "e")]) == 2
    err = capsys.readouterr().err
    one_line_error(err)
    assert "criteria.groups: judges nothing" in err
    paper_only = tmp_path / "paper.toml"
    paper_only.write_text('name = "p"\nduration_s = 0.2\nplants = ["truth"]\n[criteria]\ngroups = ["paper"]\n')
    assert main(["fly", str(paper_only), "--out", str(tmp_path / "p0")]) == 0
    assert "nothing was judged on truth" in capsys.readouterr().err
    assert main(["fly", str(paper_only), "--strict", "--out", str(tmp_path / "p1")]) == 1


# ---- rows on a full disk, start-up signals, validate's lock (issue 27) ---------------------------------------

def test_a_full_disk_never_leaves_half_a_row_in_any_stream(tmp_path, monkeypatch):
    """rundir.RowStream: the disk takes part of a write and then fails (as a real full disk does):
    the file is cut back to its last whole row, the rows not written stay in memory, and once
    there is room again they follow in order."""
    room = {"bytes": 150}

    def disk(fd, data):
        n = min(len(data), room["bytes"])
        if n == 0:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        room["bytes"] -= n
        return os.write(fd, data[:n])

    monkeypatch.setattr(rundir.RowStream, "_write", staticmethod(disk))
    path = tmp_path / "modes.csv"
    with pytest.raises(OSError, match="No space left on device") as exc:
        with rundir.open_stream(path) as fh:
            w = csv.writer(fh, lineterminator="\n")
            for i in range(40):
                w.writerow([i, "x" * 10, 0.5])
            fh.flush()
    assert str(path) in str(exc.value)
    text = path.read_text()
    assert text == "" or text.endswith("\n")  # whole rows only
    stream = rundir.open_stream(tmp_path / "timing.csv")
    room["bytes"] = 100
    for i in range(40):
        stream.write(f"{i},{'y' * 10}\n")
    with pytest.raises(OSError):
        stream.flush()
    assert (tmp_path / "timing.csv").read_text().count("\n") == len((tmp_path / "timing.csv").read_text().splitlines())
    room["bytes"] = 10_000
    stream.close()
    assert (tmp_path / "timing.csv").read_text().splitlines() == [f"{i},{'y' * 10}" for i in range(40)]


@pytest.mark.skipif(os.geteuid() != 0, reason="mounts a small tmpfs (root only)")
def test_a_real_full_disk_mid_run_leaves_whole_rows_in_every_csv(tmp_path):
    mnt = tmp_path / "small"
    mnt.mkdir()
    subprocess.run(["mount", "-t", "tmpfs", "-o", "size=200k", "tmpfs", str(mnt)], check=True)
    try:
        proc = vvroll_process("fly", "alpha-pulse", "--plant", "truth", "--duration", "5", "--out", str(mnt / "r"))
        _, err = proc.communicate(timeout=300)
        assert proc.returncode == 2 and "No space left on device" in err
        one_line_error(err.strip().splitlines()[-1])
        for name in ("history.csv", "timing.csv", "modes.csv"):
            text = (mnt / "r" / "truth" / name).read_text()
            rows = text.split("\n")
            assert rows[-1] == "", (name, rows[-1][:80])  # ends at a row boundary
            assert len({r.count(",") for r in rows[:-1]}) == 1, name  # every row whole
        assert json.loads((mnt / "r" / "truth" / "run.json").read_text())["status"] == "error"
    finally:
        subprocess.run(["umount", str(mnt)], check=True)


def test_a_second_validate_into_the_same_folder_is_refused_even_with_force(tmp_path, capsys):
    lock = rundir.RunLock(tmp_path)  # as a running validate holds its --out
    try:
        assert main(["validate", "--out", str(tmp_path), "--force", "--workers", "1"]) == 2
        err = capsys.readouterr().err
        one_line_error(err)
        assert f"in use by another vvroll process (pid {os.getpid()})" in err
    finally:
        lock.close()
    assert sorted(p.name for p in tmp_path.iterdir()) == [".vvroll.lock"]  # nothing was flown or removed
