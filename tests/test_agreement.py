"""harness.agreement: the plant-agreement-in-turbulence command's pieces and its bad input."""

import math

import numpy as np
import pytest

from harness import agreement


def test_band_power_of_a_sine_is_its_mean_square_in_its_band():
    t = np.arange(0, 20, 0.01)
    x = 0.3 * np.sin(2 * math.pi * 2.0 * t)  # 2 Hz: in the 1-3 Hz band, mean square 0.045
    lo, mid, hi = agreement.band_powers(x)
    assert mid == pytest.approx(0.045, rel=0.05) and lo < 1e-3 * mid and hi < 1e-3 * mid


def test_scenarios_are_the_turn_hold_and_the_paper_roll_with_or_without_turbulence():
    turb, still = agreement.scenarios("moderate"), agreement.scenarios("none")
    assert set(turb) == set(still) == {"72° turn hold", "paper roll"}
    assert turb["paper roll"]["atmosphere"] == {"turbulence": "milspec", "severity": "moderate"}
    assert "atmosphere" not in still["paper roll"] and "failures" in still["paper roll"]
    assert turb["72° turn hold"]["duration_s"] == agreement.TURN_HOLD_S


@pytest.mark.parametrize("argv", [["--seeds", "a-b"], ["--seeds", "3,x"], ["--workers", "0"], ["--severity", "gale"],
                                  ["--truth-generator", "mine"]])
def test_bad_input_exits_2_with_one_line(argv, capsys):
    with pytest.raises(SystemExit) as e:
        rc = agreement.main(argv)
        raise SystemExit(rc)
    err = capsys.readouterr().err.strip().splitlines()
    assert e.value.code == 2 and len(err) == 1 and "Traceback" not in "\n".join(err)


@pytest.mark.slow
def test_plants_agree_in_turbulence_on_one_sample_path(tmp_path, monkeypatch):
    """The issue-23 measurement, short: seeds 2-3, a 4-s turn hold and the 5-s paper roll, closed loop, both
    plants on JSBSim's sample path: the turbulence's effect on P, R, beta, alpha agrees within 15 % (docs/results.md
    has seeds 1-12: within 3 % in the hold). Before the rate-gust signs were fixed, the hold's P differed 2x; before
    the truth model's airspeed derivatives followed the state (atmosphere.speed_derivatives_at), seed 3's roll P
    differed 1.76x (JSBSim's aileron loses q-bar in the tail gust; the arrest is aileron-rate-bound)."""
    monkeypatch.setattr(agreement, "TURN_HOLD_S", 4.0)
    result = agreement.measure([2, 3], "moderate", 2, tmp_path)
    hold = result["72° turn hold"]
    for c in agreement.JUDGED:
        ratio = hold["jsbsim"][c].mean_rms / hold["truth"][c].mean_rms
        assert abs(ratio - 1.0) < 0.1, (c, ratio)
    assert agreement.agreement_failures(result) == []
