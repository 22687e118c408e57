"""Fault injection, signals: a signal at any bytecode of a run's write path keeps every row computed
before it, once, in every table, with run.json and metrics.json saying so (tests/faults_inject.py).

CI, session 12 (main 0578d07): a SIGINT mid-run left history.csv without its row t = 1.00 s, the run
ending at 1.48 s. Root cause: LiveTable.append_own counted a row in three stores (the pending list,
the text column, ``n``); a signal between the first and the last left one pending row uncounted, so
the next conversion put the 48 pending rows one place early: t = 1.00 s over the row t = 0.99 s
already written, and the last write started at t = 1.01 s. These tests deliver the signal at each
such place deterministically (not by luck of timing) and fail on 0578d07. The whole sweep (every
place: ~4,200 runs, ~12 min) is ``python tests/faults_inject.py [SIGNAL] [--second]``; here a part.
"""

import signal

import pytest

import faults_inject as fi


@pytest.fixture(scope="module")
def root(tmp_path_factory):
    return tmp_path_factory.mktemp("inject")


@pytest.fixture(scope="module")
def places(root):
    return fi.places(root)


def _check(root, chosen, signum=signal.SIGINT, second=False):
    assert chosen, "no place selected"
    bad = fi.sweep(root, chosen, signum, second)
    assert not bad, f"{len(bad)} of {len(chosen)} places:\n" + "\n".join(bad[:20])


def test_a_signal_at_every_bytecode_of_a_rows_append_keeps_every_row_once(root, places):
    """The CI failure: every bytecode of LiveTable.append_own and append (and what they call), in the step
    right after a flush, with rows waiting (phase 2: the shift showed as a lost row only then) and in the
    flush's step."""
    chosen = [(k, i) for k, i in places.items()
              if k[0] == "record.py" and k[1] in ("append_own", "append", "_texts", "_grow") and k[3][:1] == ("_loop",)]
    assert len(chosen) > 100
    _check(root, chosen)


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGHUP])
def test_sigterm_and_sighup_inside_a_rows_append_take_the_same_path(root, places, sig):
    _check(root, [(k, i) for k, i in places.items() if k[0] == "record.py" and k[1] == "append_own"], sig)


def test_a_signal_anywhere_in_the_write_path_keeps_every_row_once(root, places):
    """Every 20th place of the run after its first flush (a step's computation and rows, the flush's
    conversion, rounding, CSV text, row stream, the loop's end, the final write, judging's reads, the
    end status, harness.interrupt itself): ~210 of ~4,200."""
    _check(root, list(places.items())[::20])


def test_a_second_signal_anywhere_while_the_first_is_handled_changes_nothing(root):
    """SIGTERM at every 10th place executed after a first SIGINT (the loop's end, keeping the steps, the
    final write, closing the files, judging, the end status, the lock): the run still ends as the first
    said, all its rows once; the second is held back and dropped (one that lands inside the first's own
    handler before it latches is the one raised instead: the run then says SIGTERM, its rows the same).
    After the run's block (harness.interrupt.ending_once) a signal is the caller's again: raised."""
    second = fi.places(root, second=True)
    assert len(second) > 1000
    _check(root, list(second.items())[::10], signal.SIGTERM, second=True)
