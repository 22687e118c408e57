"""The filter error's detector reset (controller.ident_channel.ChannelFilter.reset_parameters): what it re-opens."""

import numpy as np
import pytest

from controller.ident_channel import CHANNEL_STATES
from controller.ident_ekf import FilterErrorIdentifier
from controller.ident_settings import CHANNEL_ROWS, ROWS, FilterErrorSettings, IdentificationSettings

DT_S = 0.01


def _learnt(flt, rng):
    """A channel filter whose covariance has been "learnt": a random positive-definite one, every entry non-zero."""
    a = rng.normal(size=(flt.n, flt.n))
    flt.cov = a @ a.T / flt.n + 0.1 * np.eye(flt.n)
    return flt.cov.copy()


@pytest.mark.parametrize("keep", [False, True])
def test_pitch_reset_reopens_the_elevator_and_keeps_the_airframe_when_asked(derivatives, keep):
    """pitch_reset_keeps_airframe: a pitch reset gives the elevator's powers (c_m_de, c_z_de) and the intercepts their
    prior covariance (shared effectiveness included) and no correlation with anything; the airframe's pitch
    derivatives and the states keep every covariance they had. Without it (the default), and in the lateral channel
    always, every parameter gets the prior's and no correlation with the states."""
    rng = np.random.default_rng(3)
    est = FilterErrorIdentifier(derivatives, DT_S, IdentificationSettings(
        ekf=FilterErrorSettings(pitch_reset_keeps_airframe=keep)))
    for ch in ("pitch", "lateral"):
        flt = est.filters[ch]
        nx = len(CHANNEL_STATES[ch])
        before = _learnt(flt, rng)
        flt.reset_parameters()
        names = [n for r in CHANNEL_ROWS[ch] for n in ROWS[r]]
        opened = [nx + j for j, n in enumerate(names) if not keep or ch == "lateral" or n.endswith("_de")
                  or n.startswith("b_")]
        kept = [i for i in range(flt.n) if i not in opened]  # the states and (kept) airframe parameters
        assert flt.cov[np.ix_(opened, opened)] == pytest.approx(flt.prior_cov[np.ix_(np.array(opened) - nx,
                                                                                      np.array(opened) - nx)], abs=0)
        assert not flt.cov[np.ix_(opened, kept)].any() and not flt.cov[np.ix_(kept, opened)].any()
        assert np.array_equal(flt.cov[np.ix_(kept, kept)], before[np.ix_(kept, kept)])
        if ch == "pitch" and keep:
            assert [names[i - nx] for i in opened] == ["c_m_de", "b_Q", "c_z_de", "b_Z"]
            assert flt.cov[nx + names.index("c_m_de"), nx + names.index("c_z_de")] != 0.0  # one effectiveness
        else:
            assert len(kept) == nx
