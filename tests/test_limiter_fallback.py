"""The limiter's fallback when no constant relaxation meets the horizon's rate rows (controller.limiter):
the first step's rows only. The step recorded at 2.41 s in the alpha pulse with half the elevator (truth,
the failure told), and that run in closed loop (docs/results.md)."""

import numpy as np
import pytest

from controller.limiter import CommandLimiter
from controller.settings import LimiterSettings
from harness import scenario
from harness.run import fly_record

# steps 0-3 of the LQ's predicted rates (rad/s; rows: elevator, aileron, rudder) and their sensitivity to
# eps = (eps_P rad/s, eps_alpha rad, eps_beta rad), as recorded at 2.41 s (rounded); later steps set inside
RATES_RAD_S = np.array([[-0.70948, 0.001919, 0.006619], [-1.008978, 0.001728, 0.00587],
                        [-0.935772, 0.001538, 0.005189], [-0.825817, 0.001353, 0.00457]])
SENSITIVITY = np.array([
    [[0.1281, -824.9757, 0.7538], [8.3081, 0.0555, 9.3571], [0.9677, 0.0385, 64.93]],
    [[0.0042, -8.6659, -0.0914], [7.1502, 0.0522, 6.6041], [0.7627, 0.0376, 51.1892]],
    [[-0.0023, 77.6685, -0.1393], [6.0929, 0.049, 4.2505], [0.5902, 0.0364, 39.4077]],
    [[0.0034, 82.1553, -0.1058], [5.1357, 0.0457, 2.2783], [0.4472, 0.0347, 29.3913]]])
COMMAND_NORM = np.array([9.937e-08, 0.0443806, 1.807e-04])  # P rad/s, alpha rad, beta rad over the horizon


def _recorded_step():
    rates = np.zeros((20, 3))
    sens = np.zeros((20, 3, 3))
    rates[:4], sens[:4] = RATES_RAD_S, SENSITIVITY
    return rates.reshape(-1), sens.reshape(60, 3)


def test_recorded_step_keeps_the_first_steps_rates_and_borrows_no_channel():
    """No eps meets steps 1 and 2 (eps_alpha <= -1.04e-3 for step 1's elevator rate, >= -0.83e-3 for
    step 2's). The first step's rates are within the bound unrelaxed, so the LQ's move goes through:
    eps = 0. (The 60-row least violation put eps_P and eps_beta at their bounds and the applied
    elevator rate at -0.016 rad/s.)"""
    lim = CommandLimiter(LimiterSettings(), 20)
    rates, sens = _recorded_step()
    res = lim.solve(rates, sens, COMMAND_NORM, t_s=2.41)
    assert res.status == "first_step"
    assert np.all(res.eps == 0.0)
    first = rates[:3] + sens[:3] @ res.eps
    assert first[0] == pytest.approx(-0.70948)  # the elevator's applied rate, rad/s
    assert res.max_violation_rad_s == pytest.approx(0.008978, abs=1e-6)  # step 1's, reported


def test_first_step_relaxes_the_least_where_its_move_exceeds_the_bound():
    """The same step with the first move at -2 rad/s: eps_alpha brings it to the bound (-1 rad/s),
    not beyond, and no other channel is used (the cheapest per rad/s: alpha, 825 rad/s per rad)."""
    lim = CommandLimiter(LimiterSettings(), 20)
    rates, sens = _recorded_step()
    rates[0] = -2.0
    res = lim.solve(rates, sens, COMMAND_NORM, t_s=2.41)
    assert res.status == "first_step"
    assert res.eps[0] == pytest.approx(0.0, abs=1e-12) and res.eps[2] == pytest.approx(0.0, abs=1e-12)
    assert (rates[:3] + sens[:3] @ res.eps)[0] == pytest.approx(-1.0, abs=1e-7)


def test_first_step_beyond_the_relaxation_bound_without_borrowing():
    """The first move at -40 rad/s needs eps_alpha = -0.0473 rad, beyond the alpha command's 0.0444: the
    first step's rows are met without the bound, by eps_alpha alone (the bounded least violation put eps_P
    and eps_beta at their bounds too, for ~0.2 rad/s of the elevator's 39 rad/s excess)."""
    lim = CommandLimiter(LimiterSettings(), 20)
    rates, sens = _recorded_step()
    rates[0] = -40.0
    res = lim.solve(rates, sens, COMMAND_NORM, t_s=2.41)
    assert res.status == "first_step_unbounded"
    assert res.eps[1] == pytest.approx((-40.0 + 1.0) / 824.9757, rel=1e-3)
    assert abs(res.eps[0]) < 1e-9 and abs(res.eps[2]) < 1e-9
    assert np.max(np.abs(rates[:3] + sens[:3] @ res.eps)) <= 1.0 + 1e-6


@pytest.mark.parametrize("case", ["noise-free", "moderate seed 6"])
def test_oracle_half_elevator_keeps_the_commanded_rates_within_the_bound(case):
    """The alpha pulse with half the elevator at 1 s, the failure told (truth): the peak commanded surface
    rate within the bound. Noise-free (before the first-step fallback: 6.27 rad/s, roll coupling 0.063
    rad/s; never told: 1.00 and 0.0001); in moderate turbulence, seed 6 (the first step beyond the
    relaxation bound on 107 steps: before it was lifted there, 27.2 rad/s)."""
    if case == "noise-free":
        s = scenario.resolve("alpha-pulse-elevator-failure")
    else:
        from harness.ident_study import case_scenario
        s = case_scenario("elevator50", "switch", "moderate", "filter_error", 6)
    record = fly_record(s, "truth")
    claims = {c.claim_id: c for c in record.claims}
    assert record.status == "completed"
    assert claims["surface_rates_limited"].verdict == "PASS", claims["surface_rates_limited"]
    if case == "noise-free":
        assert claims["surface_rates_limited"].value <= 1.0 + 1e-6
        assert claims["no_roll_coupling"].verdict == "PASS" and claims["beta_stays_zero"].verdict == "PASS"
