"""vvroll bench: bad flags exit 2 with one line; the summary counts what it measured.
(Speed itself is printed by the bench, never asserted.)"""

import pytest

from harness import bench
from harness.cli import main


@pytest.mark.parametrize("argv", [["bench", "--concurrent", "1"], ["bench", "--concurrent", "0"],
                                  ["bench", "--steps-repeat", "0"], ["bench", "--concurrent", "two"],
                                  ["bench", "--plants", "--concurrent", "2"], ["bench", "--plants", "--steps-repeat", "0"],
                                  ["bench", "--identification", "--busy", "0"], ["bench", "--busy", "1"],
                                  ["bench", "--identification", "--concurrent", "2"], ["bench", "--plants", "--busy", "1"],
                                  ["bench", "--identification", "--busy", "one"],
                                  ["bench", "--identification", "--busy", "100000"]])
def test_bench_bad_flags_exit_2_one_line(argv, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("error:") and "\n" not in err


def test_summary_counts_steps_and_lp_solves():
    samples = {k: [0.1, 0.2, 0.3, 6.0] for k in (*bench.STAGES, "cpu")}
    samples.update(lp_solve=[1.0], lp_stage=[1.1])
    stats = bench.summarize(samples)
    assert stats["steps"] == 4 and stats["lp_active"] == 1 and stats["over_5ms"] == 1
    assert stats["total"][0] == pytest.approx(0.25) and stats["total"][3] == 6.0


def test_blas_is_pinned_to_one_thread_in_tests():
    from threadpoolctl import threadpool_info
    # conftest pins as the CLI does (harness.threads)
    pools = [p for p in threadpool_info() if p["user_api"] == "blas"]
    assert pools and all(p["num_threads"] == 1 for p in pools)
    assert "1 thread" in bench.blas_description()


def test_frozen_heap_freezes_for_the_block_and_gives_it_back():
    """The closed loop runs with the set-up's heap frozen (no full collection over it inside a step,
    which cost one 78-154 ms step per bench), and the heap is given back after, even on an error."""
    import gc

    from harness.threads import frozen_heap

    assert gc.get_freeze_count() == 0
    keep = [[i] for i in range(1000)]  # container objects the collector tracks
    with frozen_heap():
        assert gc.get_freeze_count() >= len(keep)
    assert gc.get_freeze_count() == 0
    with pytest.raises(RuntimeError):
        with frozen_heap():
            raise RuntimeError("inside the loop")
    assert gc.get_freeze_count() == 0


def test_plant_bench_reference_is_the_stock_f16_straight_and_level():
    """The reference the plants are timed against: JSBSim's own f16 (its FCS on), trimmed at 10,000 ft /
    M 0.7, stays straight and level over the 2000 steps it flies."""
    from harness import plant_bench
    fdm, note = plant_bench.stock_f16_trimmed()
    assert fdm.get_model_name() == "f16" and "alpha" in note
    assert abs(fdm["aero/qbar-psf"] - 499.27) < 0.1
    for _ in range(plant_bench.REFERENCE_STEPS):
        fdm.run()
    assert abs(fdm["simulation/sim-time-sec"] - 5.0) < 1e-9
    assert abs(fdm["position/h-sl-ft"] - 10000.0) < 10.0 and abs(fdm["velocities/mach"] - 0.7) < 0.001
    assert abs(fdm["attitude/phi-deg"]) < 0.1 and abs(fdm["velocities/p-rad_sec"]) < 1e-3


def test_plant_bench_table_prints_every_measurement_and_its_ratio(capsys):
    from harness import plant_bench
    b = plant_bench.PlantBench(cpu_s={"reference": [0.04, 0.03, 0.05], "jsbsim plant step": [0.09, 0.06, 0.2]},
                               notes={"reference": "alpha 0.53 deg", "load": "load average 1.00 at start"})
    plant_bench.print_table(b)
    out = capsys.readouterr().out
    assert "reference" in out and "alpha 0.53 deg" in out and "median of 3 rounds" in out
    line = next(ln for ln in out.splitlines() if ln.startswith("jsbsim plant step"))
    assert line.split()[-4:] == ["0.0900", "0.0600", "0.2000", "2.25"]


def test_identified_bench_times_estimator_plus_guard_every_step():
    """The identified block samples estimator + guard on every step (wall and CPU) for the estimator asked
    for, and the guard on the steps it ran (issue 24's budget is printed, never asserted)."""
    samples = bench.measure(1, failure_knowledge="identified", estimator="filter_error")
    stats = bench.summarize(samples)
    assert len(samples["ident_guard"]) == len(samples["ident_guard_cpu"]) == len(samples["total"]) == stats["steps"]
    assert 0 < stats["guard_steps"] < stats["steps"]
    assert all(v >= 0.0 for v in samples["ident_guard_cpu"])


def test_busy_cores_spin_for_the_block_and_stop_after(capsys):
    """vvroll bench --busy N: N processes spinning beside the measurement (using CPU while the block runs), all
    stopped at its end, their pids and the load printed."""
    import os
    import time
    from pathlib import Path

    def cpu_s(pid):  # utime + stime of /proc/<pid>/stat (fields 14, 15), in seconds
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
        return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")

    with bench.busy_cores(1) as procs:
        assert len(procs) == 1 and procs[0].poll() is None
        cpu0 = cpu_s(procs[0].pid)
        time.sleep(0.5)
        assert cpu_s(procs[0].pid) - cpu0 > 0.05
    assert procs[0].poll() is not None
    out = capsys.readouterr().out
    assert f"pids {procs[0].pid}" in out and "load average" in out


def test_a_busy_loop_stops_by_itself_when_the_bench_is_killed(tmp_path):
    """A bench killed inside busy_cores (no chance to stop its loops): each loop sees its parent gone and ends."""
    import os
    import subprocess
    import sys
    import time
    script = ("import os, sys\nfrom harness import bench\nwith bench.busy_cores(1) as procs:\n"
              "    print(procs[0].pid, flush=True)\n    os._exit(0)\n")
    out = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=60, check=True)
    pid = int(out.stdout.split()[-1])
    deadline = time.monotonic() + 10.0
    while time.monotonic() < deadline:
        try:
            stat = open(f"/proc/{pid}/stat").read()
        except FileNotFoundError:
            break
        if stat.rsplit(")", 1)[1].split()[0] == "Z":  # ended, not yet reaped by its new parent
            break
        time.sleep(0.05)
    else:
        os.kill(pid, 9)
        raise AssertionError(f"busy loop {pid} still spinning 10 s after its bench ended")
