"""`vvroll fly FILE --dry-run` on a roll of several legs: each later leg's line says where the previous
leg leaves the bank. Before, every leg read "(bank +72.0 deg + the prefiltered command's integral)", the
run's initial bank, so examples/roll-reversal.toml's second leg seemed to start at +72 deg, not -67.7."""

from __future__ import annotations

from pathlib import Path

from harness.cli import main

ROOT = Path(__file__).resolve().parents[1]


def test_a_later_leg_says_where_the_previous_one_leaves_the_bank(capsys):
    assert main(["fly", str(ROOT / "examples" / "roll-reversal.toml"), "--dry-run"]) == 0
    legs = [line.strip() for line in capsys.readouterr().out.splitlines() if line.strip().startswith("roll leg")]
    assert len(legs) == 2
    assert legs[0].startswith("roll leg 1: command 0.00-1.50 s reaches -67.7 deg (bank +72.0 deg + the prefiltered")
    assert legs[1].startswith("roll leg 2: command 5.00-6.50 s reaches +72.0 deg (from -67.7 deg, where leg 1 reaches;")
