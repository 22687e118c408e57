"""Fault injection (issue 13): signals mid-run, killed validate workers, concurrent writers, existing
and linked output folders, unwritable outputs, a full disk, damaged run folders given to the report,
names that try to leave the output tree. Truth plant and short runs only, so it stays fast."""

import csv
import dataclasses
import errno
import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from harness import interrupt, rundir
from harness.cli import validate as commands
from harness import scenario as scen
from harness.cli import main
from harness.execute import Job, run_jobs
from harness.run import COLUMNS, run_scenario

REPO = Path(__file__).resolve().parents[1]


def _short(builtin="alpha-pulse", duration_s=0.3, **kw):
    return dataclasses.replace(scen.resolve(builtin), duration_s=duration_s, plants=("truth",), **kw)


def _default_signals():
    """The child starts as from a terminal: a suite run under nohup (SIGHUP ignored, inherited) must not
    make vvroll keep SIGHUP ignored in the signal tests (it does, rightly, under nohup itself)."""
    for sig in interrupt.HANDLED:
        signal.signal(sig, signal.SIG_DFL)


def _cli(*argv, **kw):
    env = {**os.environ, "PYTHONPATH": str(REPO), "OPENBLAS_NUM_THREADS": "1"}
    kw.setdefault("preexec_fn", _default_signals)
    return subprocess.Popen([sys.executable, "-m", "harness.cli", *argv], env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, **kw)


def test_vvroll_under_nohup_keeps_sighup_ignored(tmp_path):
    """`nohup vvroll ...`: SIGHUP stays ignored (the run goes on when the terminal closes); SIGTERM still
    ends it as interrupted."""
    def nohup():
        _default_signals()
        signal.signal(signal.SIGHUP, signal.SIG_IGN)

    proc = _cli("fly", "alpha-pulse", "--plant", "truth", "--duration", "30", "--out", str(tmp_path),
                preexec_fn=nohup)
    history = tmp_path / "truth" / "history.csv"
    _wait_rows(history, 100, proc)
    proc.send_signal(signal.SIGHUP)
    _wait_rows(history, 300, proc)  # two more simulated seconds: SIGHUP did not end it
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130 and "interrupted (SIGTERM)" in err, err


def _wait_rows(history: Path, rows: int, proc, timeout_s=60.0) -> None:
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout_s:
        if history.exists() and history.read_text().count("\n") > rows:
            return
        assert proc.poll() is None, proc.communicate()
        time.sleep(0.05)
    raise AssertionError(f"{history}: fewer than {rows} rows after {timeout_s} s")


def _one_line_error(err: str) -> None:
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err, err


# ---- signals -----------------------------------------------------------------------------------

@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGHUP, signal.SIGINT])
def test_a_signal_mid_run_ends_it_as_interrupted_with_every_row_kept(sig, tmp_path):
    proc = _cli("fly", "alpha-pulse", "--plant", "truth", "--duration", "30", "--out", str(tmp_path))
    history = tmp_path / "truth" / "history.csv"
    _wait_rows(history, 100, proc)  # one simulated second flushed: the loop is running
    proc.send_signal(sig)
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    info = json.loads((tmp_path / "truth" / "run.json").read_text())
    assert info["status"] == "interrupted" and sig.name in info["message"], info["message"]
    assert json.loads((tmp_path / "truth" / "metrics.json").read_text())["status"] == "interrupted"
    with open(history) as fh:
        rows = list(csv.reader(fh))
    assert rows[0] == COLUMNS[:len(rows[0])] and len(rows) >= 101  # the first flushed second at least (under load
    # the signal can land before the next row is computed); the message check below pins every row to the signal
    assert all(len(r) == len(rows[0]) for r in rows)  # no half row at the end
    t = [float(r[0]) for r in rows[1:]]
    assert t == pytest.approx([0.01 * k for k in range(len(t))])  # every step up to the signal, in order
    assert f"t={t[-1] + 0.01:.2f} s" in info["message"] or f"t={t[-1]:.2f} s" in info["message"]


def test_a_second_signal_while_the_end_status_is_written_waits_for_it():
    with pytest.raises(interrupt.Interrupted, match="SIGTERM"):
        with interrupt.deferred():
            interrupt._handler(signal.SIGTERM, None)  # held back ...
            done = True  # ... so this line runs
    assert done


# ---- validate: killed workers, Ctrl-C -----------------------------------------------------------

def _jobs(tmp_path, n, duration_s=1.0):
    return [Job(_short(duration_s=duration_s, name=f"run{i}"), "truth", tmp_path / "runs" / f"run{i}",
                tmp_path / "logs" / f"run{i}.log") for i in range(n)]


def test_a_killed_worker_costs_only_its_own_run(tmp_path, monkeypatch):
    """run0's worker dies once (flown again, completes), run1's every time (error), run2 completes. The
    worker kills itself at t = 0.2 s (the workers are forked: this patch is theirs): a kill from the
    parent's progress callback raced the run's end once its 1 s flew faster than the parent read the
    messages (CI, session 9: run1's retry had completed before the parent saw t = 0.2 s)."""
    from harness import run as run_module
    real = run_module.run_scenario
    marker = tmp_path / "run0-killed-once"

    def run_scenario(scenario, plant, out_dir, progress=None, force=False):
        def progress_then_die(plant_name, t_s, total_s):
            if t_s >= 0.2 and (scenario.name == "run1" or (scenario.name == "run0" and not marker.exists())):
                if scenario.name == "run0":
                    marker.touch()
                os.kill(os.getpid(), signal.SIGKILL)
            progress(plant_name, t_s, total_s)
        return real(scenario, plant, out_dir, progress=progress_then_die, force=force)

    monkeypatch.setattr(run_module, "run_scenario", run_scenario)  # harness.execute imports it per job
    outcome = run_jobs(_jobs(tmp_path, 3), workers=2)
    status = {r.scenario: r for r in outcome.results}
    assert marker.exists()
    assert status["run0"].status == "completed" and status["run2"].status == "completed"
    assert status["run1"].status == "error" and "SIGKILL, twice" in status["run1"].message
    assert "flying the run again" in (tmp_path / "logs" / "run0.log").read_text()
    assert json.loads((tmp_path / "runs" / "run0" / "run.json").read_text())["status"] == "completed"
    assert not outcome.interrupted and not outcome.not_started


def _patched_validate(monkeypatch, tmp_path, n, on_progress, duration_s=1.0):
    monkeypatch.setattr(commands, "validate_jobs", lambda out: _jobs(out, n, duration_s))
    from harness import progress
    real = progress.ValidateProgress.on_progress

    def hooked(self, i, t_s, pid):
        on_progress(i, t_s, pid)
        real(self, i, t_s, pid)

    monkeypatch.setattr(progress.ValidateProgress, "on_progress", hooked)


def test_validate_with_a_worker_killed_builds_the_report_from_all_runs(tmp_path, monkeypatch, capsys):
    killed = []

    def kill_once(i, t_s, pid):
        if i == 0 and t_s >= 0.2 and not killed:
            killed.append(pid)
            os.kill(pid, signal.SIGKILL)

    _patched_validate(monkeypatch, tmp_path, 3, kill_once)
    assert main(["validate", "--out", str(tmp_path), "--workers", "2"]) == 0
    out = capsys.readouterr().out
    assert killed and all(re.search(rf"\] +run{i} +truth +completed ", out) for i in range(3)), out
    assert (tmp_path / "report" / "report.html").exists() and (tmp_path / "report" / "report.pdf").exists()
    assert "run0" in (tmp_path / "report" / "report.html").read_text()


def test_ctrl_c_during_validate_stops_at_once_and_reports_what_finished(tmp_path, monkeypatch, capsys):
    sent = []
    flying = set()

    def ctrl_c(i, t_s, pid):
        flying.add(i)
        # both workers' runs under way (under load the second can start a few hundred steps late;
        # a run ended before it began writes nothing), then Ctrl-C
        if t_s >= 0.3 and flying >= {0, 1} and not sent:
            sent.append(i)
            os.kill(os.getpid(), signal.SIGINT)  # to the harness only: it must pass it on to the workers

    _patched_validate(monkeypatch, tmp_path, 4, ctrl_c, duration_s=20.0)
    t0 = time.monotonic()
    rc = main(["validate", "--out", str(tmp_path), "--workers", "2"])
    captured = capsys.readouterr()
    assert rc == 130 and time.monotonic() - t0 < 60
    assert "2 run(s) not started, 2 ended early" in captured.err, captured.err
    for i in (0, 1):
        info = json.loads((tmp_path / "runs" / f"run{i}" / "run.json").read_text())
        assert info["status"] == "interrupted" and "SIGTERM" in info["message"]
    assert not (tmp_path / "runs" / "run2" / "run.json").exists()
    assert (tmp_path / "report" / "report.html").exists()
    assert signal.getsignal(signal.SIGINT) is not signal.SIG_IGN  # handlers restored


# ---- output folders ------------------------------------------------------------------------------

def test_a_second_fly_into_a_running_folder_is_refused(tmp_path, capsys):
    proc = _cli("fly", "alpha-pulse", "--plant", "truth", "--duration", "30", "--out", str(tmp_path))
    try:
        _wait_rows(tmp_path / "truth" / "history.csv", 10, proc)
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
    _one_line_error(err)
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
    _one_line_error(err)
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
    _one_line_error(err)
    assert "not a folder" in err or "Not a directory" in err, err


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes into read-only folders")
def test_read_only_output_folder_exits_2(tmp_path, capsys):
    (tmp_path / "ro").mkdir()
    os.chmod(tmp_path / "ro", 0o500)
    assert main(["fly", "alpha-pulse", "--plant", "truth", "--duration", "0.1", "--out", str(tmp_path / "ro")]) == 2
    _one_line_error(capsys.readouterr().err)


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


# ---- reports from damaged folders ------------------------------------------------------------------

@pytest.fixture(scope="module")
def good_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("good")
    run_scenario(_short(duration_s=0.3), "truth", out)
    return out


DAMAGE = {
    "truncated_run_json": ("run.json", lambda b: b[:100], "run.json is not valid JSON"),
    "foreign_run_json": ("run.json", lambda b: b'{"hello": 1}', "not a vvroll run.json"),
    "list_run_json": ("run.json", lambda b: b"[1, 2]", "not a JSON object"),
    "binary_run_json": ("run.json", lambda b: b"\xff\xfe\x00\x01", "run.json is not UTF-8"),
    "binary_history": ("history.csv", lambda b: b"\xff\xfe\x00\x01" * 50, "history.csv is not UTF-8"),
    "foreign_history": ("history.csv", lambda b: b"a,b\n1,2\n", "lacks column 't_s'"),
    "text_in_history": ("history.csv", lambda b: b.replace(b"\n0.01,", b"\nzero,", 1), "is not numeric"),
    "ragged_history": ("history.csv", lambda b: b + b"1,2,3,4,5,6,7,8,9,10" * 20 + b"\n", "not a readable CSV"),
    "corrupt_metrics": ("metrics.json", lambda b: b[: len(b) // 2], "metrics.json is not valid JSON"),
    "foreign_metrics": ("metrics.json", lambda b: b'{"claims": [1]}', "not a vvroll metrics.json"),
    "corrupt_modes": ("modes.csv", lambda b: b"\x00\x01\x02\xff" * 10, "modes.csv is not UTF-8"),
}


def _damaged(good_run, tmp_path, case):
    import shutil
    fname, damage, _ = DAMAGE[case]
    folder = tmp_path / case
    shutil.copytree(good_run, folder)
    (folder / fname).write_bytes(damage((folder / fname).read_bytes()))
    return folder


@pytest.mark.parametrize("case", sorted(DAMAGE))
def test_load_run_refuses_a_damaged_folder_naming_file_and_reason(case, good_run, tmp_path):
    from reports.build import ReportInputError, load_run
    folder = _damaged(good_run, tmp_path, case)
    with pytest.raises(ReportInputError, match=DAMAGE[case][2]) as exc:
        load_run(folder)
    assert str(folder) in str(exc.value)


def test_report_builds_from_the_good_folders_and_names_the_damaged(good_run, tmp_path, capsys):
    bad = [_damaged(good_run, tmp_path, case) for case in ("truncated_run_json", "binary_history", "corrupt_modes")]
    rc = main(["report", str(good_run), *map(str, bad), "--out", str(tmp_path / "report")])
    captured = capsys.readouterr()
    assert rc == 2
    assert all(f"refused {b}" in captured.err for b in bad) and "Traceback" not in captured.err
    assert "(from 1 of 4 folders)" in captured.out
    assert (tmp_path / "report" / "report.html").exists() and (tmp_path / "report" / "report.pdf").exists()
    assert not list((tmp_path / "report").glob(".report-*"))  # the temporary folder is gone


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
    _one_line_error(out.stderr)
    assert "No space left on device" in out.stderr


def test_a_name_with_mathtext_reaches_the_report_as_text(tmp_path, capsys):
    path = tmp_path / "s.toml"
    path.write_text('name = "$\\\\frac{1}{$ 50% ^_^ $x$"\nduration_s = 0.2\nplants = ["truth"]\n')
    assert main(["fly", str(path), "--out", str(tmp_path / "run")]) == 0
    assert main(["report", str(tmp_path / "run" / "truth"), "--out", str(tmp_path / "report")]) == 0
    assert (tmp_path / "report" / "report.html").exists()


def test_metrics_json_is_byte_deterministic_and_timing_is_apart(tmp_path):
    s = _short(duration_s=0.3)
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
    _one_line_error(err)
    assert expect in err, err


# ---- --strict must be able to fail (issue 27) -----------------------------------------------------------------

def test_strict_fails_a_run_where_nothing_was_judged(tmp_path, capsys):
    """`groups = []` is refused; a scenario whose groups judge nothing it has (the paper's claims of
    a scenario that names none) flies, says so, and --strict exits 1."""
    empty = tmp_path / "empty.toml"
    empty.write_text('name = "e"\nduration_s = 0.2\nplants = ["truth"]\n[criteria]\ngroups = []\n')
    assert main(["fly", str(empty), "--strict", "--out", str(tmp_path / "e")]) == 2
    err = capsys.readouterr().err
    _one_line_error(err)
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
        proc = _cli("fly", "alpha-pulse", "--plant", "truth", "--duration", "5", "--out", str(mnt / "r"))
        _, err = proc.communicate(timeout=300)
        assert proc.returncode == 2 and "No space left on device" in err
        _one_line_error(err.strip().splitlines()[-1])
        for name in ("history.csv", "timing.csv", "modes.csv"):
            text = (mnt / "r" / "truth" / name).read_text()
            rows = text.split("\n")
            assert rows[-1] == "", (name, rows[-1][:80])  # ends at a row boundary
            assert len({r.count(",") for r in rows[:-1]}) == 1, name  # every row whole
        assert json.loads((mnt / "r" / "truth" / "run.json").read_text())["status"] == "error"
    finally:
        subprocess.run(["umount", str(mnt)], check=True)


def test_a_signal_during_start_up_is_interrupted_never_a_traceback():
    """Ctrl-C at any moment of vvroll's start-up: "interrupted", status 130 (or the command done),
    never a traceback from vvroll's code. (A signal while the interpreter itself starts, in its
    site module before any vvroll code runs, is Python's own: such a traceback names no file of
    ours and is allowed here.)"""
    codes = []
    for delay in [0.02 * i for i in range(30)]:
        proc = _cli("list")
        time.sleep(delay)
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=60)
        ours = [line for line in err.splitlines() if line.strip().startswith("File") and
                any(f"{REPO / pkg}/" in line for pkg in ("harness", "aircraft", "controller", "reports"))]
        assert not ours and "Interrupted" not in err, (delay, err)
        assert proc.returncode in (0, 1, 130, -signal.SIGINT), (delay, proc.returncode, err)
        assert proc.returncode != 1 or "Traceback" in err and not ours  # 1: the interpreter's start-up only
        codes.append(proc.returncode)
    assert 130 in codes  # some signals landed inside vvroll's start-up and were handled


@pytest.mark.parametrize("signal_exc", [interrupt.Interrupted("SIGINT"), KeyboardInterrupt()],
                         ids=["ours", "python's own, before install"])
def test_a_signal_wrapped_by_an_import_is_interrupted(monkeypatch, capsys, signal_exc):
    """CI's start-up test once caught a SIGINT inside numpy's import, in ``finfo``'s class body: Python
    3.11 re-raises an exception from ``__set_name__`` as "RuntimeError: Error calling __set_name__ ...",
    the signal as its cause, and main() printed that traceback. The signal behind any exception is an
    interruption (status 130, one line); an exception with no signal behind it is still raised."""
    import harness.cli as cli

    def importing(*_):
        try:
            raise signal_exc
        except KeyboardInterrupt as exc:
            raise RuntimeError("Error calling __set_name__ on 'cached_property' instance 'epsneg' in 'finfo'") from exc

    monkeypatch.setattr(cli, "build_parser", importing)
    assert main(["list"]) == 130
    assert capsys.readouterr().err == "interrupted (SIGINT)\n"

    def bug(*_):
        raise RuntimeError("a bug of ours")

    monkeypatch.setattr(cli, "build_parser", bug)
    monkeypatch.setitem(interrupt._state, "received", None)
    with pytest.raises(RuntimeError, match="a bug of ours"):
        main(["list"])


def test_console_main_runs_nothing_outside_its_handlers(monkeypatch):
    """`vvroll`'s entry point: a signal at any point of it is status 130. Its `import gc` ran before the try,
    so a Ctrl-C there was a KeyboardInterrupt traceback (status -2; 1 in 20 random SIGINTs of `vvroll list`
    under load, the start-up test's flake): an import in it, main() and gc.freeze() interrupted."""
    import builtins
    import gc

    from harness import cli
    real_import = builtins.__import__

    def interrupted_import(name, *args, **kwargs):
        if name == "gc":  # where the Ctrl-C landed: the import console_main made before its try
            raise KeyboardInterrupt
        return real_import(name, *args, **kwargs)

    monkeypatch.setattr(cli, "main", lambda argv=None: 0)
    builtins.__import__ = interrupted_import
    try:
        rc = cli.console_main()
    except KeyboardInterrupt:
        rc = "KeyboardInterrupt raised"
    finally:
        builtins.__import__ = real_import
    assert rc == 0
    monkeypatch.setattr(gc, "freeze", lambda: (_ for _ in ()).throw(KeyboardInterrupt))
    assert cli.console_main() == 130
    monkeypatch.setattr(cli, "main", lambda argv=None: (_ for _ in ()).throw(KeyboardInterrupt))
    assert cli.console_main() == 130


def test_main_installs_the_handlers_inside_its_try(monkeypatch, capsys):
    from harness import cli

    def interrupted_parser():
        raise interrupt.Interrupted("SIGINT")

    monkeypatch.setattr(cli, "build_parser", interrupted_parser)
    assert cli.main(["list"]) == 130
    assert capsys.readouterr().err.strip() == "interrupted (SIGINT)"


def test_a_second_validate_into_the_same_folder_is_refused_even_with_force(tmp_path, capsys):
    lock = rundir.RunLock(tmp_path)  # as a running validate holds its --out
    try:
        assert main(["validate", "--out", str(tmp_path), "--force", "--workers", "1"]) == 2
        err = capsys.readouterr().err
        _one_line_error(err)
        assert f"in use by another vvroll process (pid {os.getpid()})" in err
    finally:
        lock.close()
    assert sorted(p.name for p in tmp_path.iterdir()) == [".vvroll.lock"]  # nothing was flown or removed


# ---- plot and the Python API on bad input (issue 27) ---------------------------------------------------------

@pytest.mark.parametrize("case", sorted(DAMAGE))
def test_plot_refuses_a_damaged_folder_as_the_report_does(case, good_run, tmp_path, capsys):
    folder = _damaged(good_run, tmp_path, case)
    assert main(["plot", str(folder), "--out", str(tmp_path / "p.png")]) == 2
    err = capsys.readouterr().err
    _one_line_error(err)
    assert DAMAGE[case][2] in err and str(folder) in err
    assert not (tmp_path / "p.png").exists()


@pytest.mark.parametrize("argv,expect", [
    (["--out", "x.xyz"], "unknown image format '.xyz'; expected one of"), (["--out", "plot"], "no image format suffix"),
    (["--signals", ",".join(["phi"] * 1000)], "1,000 signals; at most 16 panels"),
    (["--signals", "phi,nope"], "unknown signal 'nope'"),
    (["--signals", ""], "expected at least one signal name"), (["--signals", " , "], "expected at least one signal name"),
    (["--signals", "phi,,p"], "an empty name in 'phi,,p'")])
def test_plot_refuses_bad_flags_at_once(argv, expect, good_run, tmp_path, capsys):
    argv = [a if a not in ("x.xyz", "plot") else str(tmp_path / a) for a in argv]
    t0 = time.monotonic()
    assert main(["plot", str(good_run), *argv] + ([] if "--out" in argv else ["--out", str(tmp_path / "p.png")])) == 2
    err = capsys.readouterr().err
    _one_line_error(err)
    assert expect in err and time.monotonic() - t0 < 30
    assert not list(tmp_path.glob("*.png")) and not list(tmp_path.glob(".*.tmp"))


def test_plot_writes_whole_and_replaces_a_link(good_run, tmp_path):
    victim = tmp_path / "victim.png"
    victim.write_bytes(b"precious")
    (tmp_path / "p.png").symlink_to(victim)
    assert main(["plot", str(good_run), "--signals", "phi,p", "--out", str(tmp_path / "p.png")]) == 0
    assert victim.read_bytes() == b"precious" and not (tmp_path / "p.png").is_symlink()
    assert (tmp_path / "p.png").read_bytes()[:4] == b"\x89PNG" and not list(tmp_path.glob(".*.tmp"))


@pytest.mark.parametrize("call,expect", [
    (lambda fly: fly("alpha-pulse", failures=3), "failures: expected a list of"),
    (lambda fly: fly("alpha-pulse", failures=[3]), "failures[0]: expected a string"),
    (lambda fly: fly("alpha-pulse", failure=3), "failure: expected a string"),
    (lambda fly: fly("alpha-pulse", mach="0.6"), "mach: expected a number, got str '0.6'"),
    (lambda fly: fly("alpha-pulse", mach=True), "mach: expected a number, got bool True"),
    (lambda fly: fly("alpha-pulse", seed=1.5), "seed: expected a whole number"),
    (lambda fly: fly("alpha-pulse", limiter="no"), "limiter: expected True or False, got str 'no'"),
    (lambda fly: fly("alpha-pulse", criteria=[1]), "criteria: expected a dict"),
    (lambda fly: fly("alpha-pulse", label=7), "label: expected a non-empty string"),
    (lambda fly: fly("alpha-pulse", plant=3), "plant: expected a string"),
    (lambda fly: fly("alpha-pulse", out=3), "out: expected a folder path"),
    (lambda fly: fly("alpha-pulse", force="yes"), "force: expected True or False"),
    (lambda fly: fly(42), "scenario_or_path: expected a built-in scenario name"),
])
def test_the_api_refuses_wrong_types_naming_the_type_expected(call, expect):
    from harness import api
    with pytest.raises(api.ArgumentError) as exc:
        call(api.fly)
    assert expect in str(exc.value) and isinstance(exc.value, (TypeError, scen.ScenarioError))


def test_the_api_refuses_what_the_cli_refuses(capsys):
    from harness import api
    with pytest.raises(scen.ScenarioError, match="bank_deg and load_factor_g: give one of them"):
        api.fly("alpha-pulse", bank_deg=60.0, load_factor_g=2.0, duration_s=0.1)
    assert main(["trim", "--bank-deg", "60", "--load-factor", "2"]) == 2
    base = scen.resolve("alpha-pulse")
    for text in ("never:5", "delayed", "delayed:-1", "switch:"):  # what --failure-knowledge refuses
        with pytest.raises(scen.ScenarioError, match="expected switch, never, identified or delayed:SECONDS"):
            api.with_overrides(base, failure_knowledge=text)
        assert main(["fly", "alpha-pulse", "--failure-knowledge", text]) == 2
    with pytest.raises(scen.ScenarioError, match="label: expected a non-empty label"):
        api.with_overrides(base, label="  ")
    assert main(["fly", "alpha-pulse", "--label", "  "]) == 2
    capsys.readouterr()
    # a label is printed on terminals and in reports: no control character (an escape sequence recoloured the
    # terminal), at most 200 characters typed, as a name; the same in a scenario file's label
    for label, expect in (("a\x1b[31mred", r"contains the control character '\\x1b'"), ("a\nb", "control character"),
                          ("x" * 201, "201 characters; at most 200")):
        with pytest.raises(scen.ScenarioError, match=expect):
            api.with_overrides(base, label=label)
        assert main(["fly", "alpha-pulse", "--label", label]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and err[0].startswith("error: --label: "), err
    with pytest.raises(scen.ScenarioError, match=r"label: contains the control character '\\x07'"):
        scen.from_dict({**scen.to_raw(base), "label": "bell\x07"}, "f.toml")
    assert api.with_overrides(base, label="x" * 200).label == "x" * 200
    with pytest.raises(api.ArgumentError, match="path: expected a folder path"):
        api.load_run(3)


def test_every_api_override_has_its_type_check():
    """An override added to harness.api.OVERRIDES gets its accepted types in _TYPES (the type check
    would otherwise miss it)."""
    from harness import api
    assert set(api._TYPES) == set(api.OVERRIDES)


@pytest.mark.parametrize("case", sorted(DAMAGE))
def test_the_api_load_run_refuses_a_damaged_folder_naming_file_and_reason(case, good_run, tmp_path):
    """harness.load_run reads through harness.reader, which raises the project's RunFolderError (one line,
    the file and what is wrong) as the report's reader refuses the same folders."""
    from harness import api
    from harness.reader import RunFolderError
    folder = _damaged(good_run, tmp_path, case)
    with pytest.raises(RunFolderError, match=DAMAGE[case][2]) as exc:
        api.load_run(folder)
    assert str(folder) in str(exc.value) and "\n" not in str(exc.value)


def test_the_api_load_run_of_a_folder_without_run_json(tmp_path):
    from harness import api
    from harness.reader import NotARunFolder
    with pytest.raises(NotARunFolder, match="not a run folder"):
        api.load_run(tmp_path)
    with pytest.raises(FileNotFoundError):  # as before
        api.load_run(tmp_path)


def test_a_signal_python_could_not_raise_in_a_callback_is_delivered_again():
    """A SIGINT landing in the import system's weakref callback was printed as "Exception ignored" and
    lost (the start-up test's flake): harness.interrupt's unraisable hook delivers it again."""
    code = ("import time, types\nfrom harness import interrupt\ninterrupt.install()\n"
            "interrupt._unraisable(types.SimpleNamespace(exc_value=interrupt.Interrupted('SIGINT')))\n"
            "try:\n    time.sleep(5)\nexcept interrupt.Interrupted as exc:\n    print('raised', exc)\n")
    out = subprocess.run([sys.executable, "-c", code], cwd=REPO, capture_output=True, text=True, timeout=60)
    assert out.stdout.strip() == "raised SIGINT" and "Exception ignored" not in out.stderr, (out.stdout, out.stderr)
