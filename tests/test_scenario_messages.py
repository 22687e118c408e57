"""A misspelt failure surface is named in the loader's one line, as a misspelt command kind is
("expected one of rudder, aileron, elevator, got 'rudr'"; before, the line did not say what was given)."""

from __future__ import annotations

import pytest

from harness import scenario as scen


def test_unknown_failure_surface_names_what_was_given():
    raw = {"name": "x", "duration_s": 1.0, "failures": [{"surface": "rudr", "fraction": 0.5, "t_s": 0.5}]}
    with pytest.raises(scen.ScenarioError, match=r"x: failures\[0\]\.surface: expected one of rudder, aileron, "
                                                 r"elevator, got 'rudr'$"):
        scen.from_dict(raw, "x")
