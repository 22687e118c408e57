"""Fault injection (issue 13), signals: a signal mid-run, under nohup, during start-up, inside an import or a
callback; validate's killed workers and Ctrl-C. Truth plant and short runs only."""

import csv
import json
import os
import re
import signal
import subprocess
import sys
import time

import pytest

from faults_common import REPO, vvroll_process, default_signals, short_run, wait_rows
from harness import interrupt
from harness.cli import main
from harness.cli import validate as commands
from harness.execute import Job, run_jobs
from harness.run import COLUMNS



def test_vvroll_under_nohup_keeps_sighup_ignored(tmp_path):
    """`nohup vvroll ...`: SIGHUP stays ignored (the run goes on when the terminal closes); SIGTERM still
    ends it as interrupted."""
    def nohup():
        default_signals()
        signal.signal(signal.SIGHUP, signal.SIG_IGN)

    proc = vvroll_process("fly", "alpha-pulse", "--plant", "truth", "--duration", "30", "--out", str(tmp_path),
                preexec_fn=nohup)
    history = tmp_path / "truth" / "history.csv"
    wait_rows(history, 100, proc)
    proc.send_signal(signal.SIGHUP)
    wait_rows(history, 300, proc)  # two more simulated seconds: SIGHUP did not end it
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130 and "interrupted (SIGTERM)" in err, err



# ---- signals -----------------------------------------------------------------------------------

@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGHUP, signal.SIGINT])
def test_a_signal_mid_run_ends_it_as_interrupted_with_every_row_kept(sig, tmp_path):
    proc = vvroll_process("fly", "alpha-pulse", "--plant", "truth", "--duration", "30", "--out", str(tmp_path))
    history = tmp_path / "truth" / "history.csv"
    wait_rows(history, 100, proc)  # one simulated second flushed: the loop is running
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
    return [Job(short_run(duration_s=duration_s, name=f"run{i}"), "truth", tmp_path / "runs" / f"run{i}",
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



def test_a_signal_during_start_up_is_interrupted_never_a_traceback():
    """Ctrl-C at any moment of vvroll's start-up: "interrupted", status 130 (or the command done),
    never a traceback from vvroll's code. (A signal while the interpreter itself starts, in its
    site module before any vvroll code runs, is Python's own: such a traceback names no file of
    ours and is allowed here.)"""
    codes = []
    for delay in [0.02 * i for i in range(30)]:
        proc = vvroll_process("list")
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


def test_a_signal_python_could_not_raise_in_a_callback_is_delivered_again():
    """A SIGINT landing in the import system's weakref callback was printed as "Exception ignored" and
    lost (the start-up test's flake): harness.interrupt's unraisable hook delivers it again."""
    code = ("import time, types\nfrom harness import interrupt\ninterrupt.install()\n"
            "interrupt._unraisable(types.SimpleNamespace(exc_value=interrupt.Interrupted('SIGINT')))\n"
            "try:\n    time.sleep(5)\nexcept interrupt.Interrupted as exc:\n    print('raised', exc)\n")
    out = subprocess.run([sys.executable, "-c", code], cwd=REPO, capture_output=True, text=True, timeout=60)
    assert out.stdout.strip() == "raised SIGINT" and "Exception ignored" not in out.stderr, (out.stdout, out.stderr)
