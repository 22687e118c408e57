"""Roll flying-qualities filter: the first step from the trim roll rate, and reversals
discretized exactly (arrest to zero, then apply, within one step)."""

import math

import pytest

from controller.prefilters import RollFlyingQualitiesFilter

TRIM_P_RAD_S = 4.2e-5  # stability-axis P at trim in the paper's loaded turn


def test_first_step_from_trim_p_takes_the_apply_branch():
    roll = RollFlyingQualitiesFilter(0.8, 0.4)
    roll.reset(TRIM_P_RAD_S)
    first = roll.step(-2.1, 0.01)
    # apply branch (0.8 s) after an 8-microsecond arrest to zero: -2.1 (1 - exp(-0.009992/0.8))
    assert first == pytest.approx(-0.02607, abs=1e-5)
    assert abs(first - (-0.0518)) > 0.02  # the arrest branch for the whole step gave -0.0518


def _fine(y0, p, seconds, h=1e-6):
    """Reference: the switching filter integrated in tiny steps (branch chosen per microstep)."""
    y = y0
    for _ in range(int(round(seconds / h))):
        applying = p * y >= 0.0 and abs(p) >= abs(y)
        tau = 0.8 if applying else 0.4
        y += (1.0 - math.exp(-h / tau)) * (p - y)
    return y


@pytest.mark.parametrize("y0, p", [(TRIM_P_RAD_S, -2.1), (-0.05, 1.0), (0.003, -0.5), (0.5, -1.0)])
def test_reversal_step_equals_the_continuous_switching_filter(y0, p):
    roll = RollFlyingQualitiesFilter(0.8, 0.4, initial_rad_s=y0)
    assert roll.step(p, 0.01) == pytest.approx(_fine(y0, p, 0.01), abs=2e-6)


@pytest.mark.parametrize("y0, p", [(TRIM_P_RAD_S, -2.1), (2.0, -2.0), (0.5, 0.2), (-0.3, -1.0), (0.4, 0.0),
                                   (0.0, 0.0), (-1.5, 0.01)])
def test_preview_equals_stepping_the_filter(y0, p):
    """The preview (stepped through a reversal, then the closed form of the branch it settles on)
    equals stepping a copy of the filter, and leaves the filter's state alone."""
    roll = RollFlyingQualitiesFilter(0.8, 0.4, initial_rad_s=y0)
    preview = roll.preview(p, 40, 0.01)
    assert roll.y == y0
    copy = RollFlyingQualitiesFilter(0.8, 0.4, initial_rad_s=y0)
    stepped = [copy.step(p, 0.01) for _ in range(40)]
    assert preview == pytest.approx(stepped, rel=1e-13, abs=1e-15)
