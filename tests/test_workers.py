"""validate's executor (harness.execute) reuses its worker processes: at most ``workers`` processes
fly all the runs, a run's bytes do not depend on what its process flew before, a rerun after a
kill gets a fresh process, a worker killed between runs is replaced. Truth plant, short runs (~10 s)."""

import dataclasses
import os
import signal
import time

from harness import scenario as scen
from harness.execute import Job, run_jobs


def _job(tmp_path, name, builtin="alpha-pulse", duration_s=1.0, **kw):
    s = dataclasses.replace(scen.resolve(builtin), duration_s=duration_s, plants=("truth",), name=name, **kw)
    return Job(s, "truth", tmp_path / "runs" / name, tmp_path / "logs" / f"{name}.log")


def _wait_dead(pid, timeout_s=10.0):
    """Until ``pid`` (our child) has exited, left waitable (WNOWAIT: multiprocessing reaps it). Not
    /proc's "Z" of its main thread: with OpenBLAS's threads still exiting the child is not yet
    waitable, the harness then sees it alive and gives it the next run (seen in CI, where
    OPENBLAS_NUM_THREADS is not set)."""
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout_s:
        if os.waitid(os.P_PID, pid, os.WEXITED | os.WNOHANG | os.WNOWAIT) is not None:
            return
        time.sleep(0.01)
    raise AssertionError(f"{pid} still alive")


def test_runs_share_the_worker_processes_and_do_not_depend_on_what_ran_before(tmp_path):
    # a0 first in a fresh process; a1, the same scenario, after a beta pulse and a rudder failure in it
    jobs = [_job(tmp_path, "a0"), _job(tmp_path, "b", "beta-pulse"),
            _job(tmp_path, "r", "vv-roll-rudder-failure-unknown", duration_s=1.2), _job(tmp_path, "a1")]
    jobs[3] = dataclasses.replace(jobs[3], scenario=dataclasses.replace(jobs[0].scenario))
    pids = {}
    outcome = run_jobs(jobs, workers=1, on_progress=lambda i, t, pid: pids.setdefault(i, pid))
    assert [r.status for r in outcome.results] == ["completed"] * 4
    assert len(set(pids.values())) == 1 and len(pids) == 4  # one process flew all four
    for f in ("history.csv", "modes.csv"):
        assert (jobs[0].out_dir / f).read_bytes() == (jobs[3].out_dir / f).read_bytes(), f
    assert os.getpid() not in pids.values()


def test_two_workers_fly_six_runs_in_two_processes(tmp_path):
    jobs = [_job(tmp_path, f"run{i}") for i in range(6)]
    pids = {}
    outcome = run_jobs(jobs, workers=2, on_progress=lambda i, t, pid: pids.setdefault(i, pid))
    assert [r.scenario for r in outcome.results] == [f"run{i}" for i in range(6)]  # job order
    assert all(r.status == "completed" for r in outcome.results) and len(pids) == 6
    assert len(set(pids.values())) == 2


def test_a_rerun_after_a_kill_gets_a_fresh_process_and_the_others_keep_theirs(tmp_path):
    jobs = [_job(tmp_path, f"run{i}") for i in range(4)]
    seen, killed = {}, []

    def on_progress(i, t_s, pid):
        seen.setdefault(i, []).append(pid)
        if i == 1 and not killed:
            killed.append(pid)
            os.kill(pid, signal.SIGKILL)

    outcome = run_jobs(jobs, workers=2, on_progress=on_progress)
    assert all(r.status == "completed" for r in outcome.results)
    rerun_pid = seen[1][-1]
    assert rerun_pid != killed[0]
    assert all(rerun_pid not in seen[i] for i in (0,))  # run0 flew before the kill, in another process
    assert "flying the run again in a fresh process" in jobs[1].log_path.read_text()


def test_a_worker_killed_between_runs_is_replaced(tmp_path):
    jobs = [_job(tmp_path, f"run{i}") for i in range(4)]
    pids, killed = {}, []

    def on_progress(i, t_s, pid):
        pids.setdefault(i, pid)

    def on_done(i, result):  # kill the process that just finished run0, while it is idle
        if i == 0:
            killed.append(pids[0])
            os.kill(pids[0], signal.SIGKILL)
            _wait_dead(pids[0])

    outcome = run_jobs(jobs, workers=1, on_progress=on_progress, on_done=on_done)
    assert [r.status for r in outcome.results] == ["completed"] * 4
    assert killed and all(pids[i] != killed[0] for i in (1, 2, 3))
    assert not any("again" in j.log_path.read_text() for j in jobs)  # no run was lost, none flown twice


def test_runs_start_in_the_order_given_and_come_back_in_job_order(tmp_path):
    jobs = [_job(tmp_path, f"o{k}", duration_s=0.3) for k in range(3)]
    started = []
    outcome = run_jobs(jobs, workers=1, on_start=lambda i, attempt: started.append(i), order=[2, 0, 1])
    assert started == [2, 0, 1]
    assert [r.out_dir for r in outcome.results] == [str(j.out_dir) for j in jobs]
    import pytest
    with pytest.raises(ValueError, match="each job index 0..2 once"):
        run_jobs(jobs, workers=1, order=[0, 0, 1])


def test_validate_flies_each_scenario_s_runs_together_paper_scenarios_first(tmp_path):
    from harness.cli.validate import fly_order, validate_jobs
    jobs = validate_jobs(tmp_path)
    flown = [jobs[i] for i in fly_order(jobs)]
    names = [j.scenario.name for j in flown]
    assert sorted(fly_order(jobs)) == list(range(len(jobs)))
    assert names[:8] == ["vv-roll-rudder-failure"] * 8  # the paper's law and its 3 law variants, 2 plants each
    assert len({n for n in names}) == len([n for k, n in enumerate(names) if k == 0 or names[k - 1] != n])  # contiguous
    assert [j.scenario.label or j.scenario.name for j in flown[:8:2]] == [
        "vv-roll-rudder-failure", "vv-roll-rudder-failure+linearization=frozen",
        "vv-roll-rudder-failure+linearization=frozen-jacobian", "vv-roll-rudder-failure+law=lqr"]
