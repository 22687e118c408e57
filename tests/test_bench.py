"""vvroll bench: bad flags exit 2 with one line; the summary counts what it measured.
(Speed itself is printed by the bench, never asserted.)"""

import pytest

from harness import bench
from harness.cli import main


@pytest.mark.parametrize("argv", [["bench", "--concurrent", "1"], ["bench", "--concurrent", "0"],
                                  ["bench", "--steps-repeat", "0"], ["bench", "--concurrent", "two"]])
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
