"""reports/trajectory.py: the trajectory section draws what truth_model_hypothesis judges."""

import dataclasses

import numpy as np
import pytest

from harness import scenario
from harness.run import run_scenario
from reports import trajectory
from reports.build import load_run

REVERSAL = "examples/roll-reversal.toml"


@pytest.fixture(scope="module")
def reversal_runs(tmp_path_factory):
    s = dataclasses.replace(scenario.load(REVERSAL), duration_s=2.0)
    out = tmp_path_factory.mktemp("rev")
    for plant in ("truth", "jsbsim"):
        assert run_scenario(s, plant, out / plant).status == "completed"
    return [load_run(out / p) for p in ("truth", "jsbsim")]


def test_the_curve_is_the_criterions_quantity(reversal_runs):
    for r in reversal_runs:
        verdict = next(c for c in r["metrics"]["criteria"] if c["claim_id"] == "truth_model_hypothesis")
        assert np.abs(trajectory.qbar_change_pct(r["df"])).max() == pytest.approx(verdict["value"], rel=1e-9)


def test_the_section_tabulates_both_plants_and_their_agreement(reversal_runs):
    runs = [dict(r, label="roll-reversal") for r in reversal_runs]
    sec = trajectory.trajectory_section(runs)
    tables = [b for b in sec.blocks if hasattr(b, "rows")]
    assert [row[1] for row in tables[0].rows] == ["truth", "JSBSim"]
    channels = [row[1] for row in tables[1].rows]
    assert channels[:4] == ["heading ψ (°)", "flight-path γ (°)", "true airspeed (ft/s)", "altitude (ft)"]
    assert channels[-1] == "horizontal position (ft)"
    assert sum(1 for b in sec.blocks if hasattr(b, "png_b64")) == 1


def test_runs_without_the_trajectory_columns_are_left_out(reversal_runs):
    old = dict(reversal_runs[0], df=reversal_runs[0]["df"].drop(columns=["psi_deg"]), label="old")
    assert trajectory.trajectory_section([old]) is None


def test_with_several_cases_only_those_that_fail_the_criterion_get_a_figure(reversal_runs):
    ok = [dict(r, label="passes") for r in reversal_runs]
    bad = [dict(r, label="fails", metrics={"criteria": [dict(c, verdict="FAIL") if c["claim_id"] ==
                                                         "truth_model_hypothesis" else c
                                                         for c in r["metrics"]["criteria"]]}) for r in reversal_runs]
    sec = trajectory.trajectory_section(ok + bad)
    figures = [b for b in sec.blocks if hasattr(b, "png_b64")]
    assert len(figures) == 1 and "fails" in figures[0].caption
    assert any(isinstance(b, str) and "Figures for the 1 of 2 runs" in b for b in sec.blocks)


def _png_pixels(figure) -> np.ndarray:
    import base64
    import io

    from PIL import Image
    return np.asarray(Image.open(io.BytesIO(base64.b64decode(figure.png_b64))).convert("RGB")).astype(int)


def test_the_figures_are_drawn_on_one_reused_figure_with_a_new_figures_pixels(reversal_runs):
    """Each case's figure on this process's one trajectory figure, emptied (its lines, band, legends):
    the same pixels as on a new figure, whatever was drawn on it before."""
    from reports import plots
    other = [dict(r, df=r["df"].assign(altitude_ft=r["df"].altitude_ft * 1.5, north_ft=r["df"].north_ft * -2.0))
             for r in reversal_runs]
    plots._REUSED.clear()
    trajectory._figure(reversal_runs, "first", 5.0)
    assert ("trajectory",) in plots._REUSED  # a figure was kept for the next case
    fig = plots._REUSED[("trajectory",)][0]
    reused = trajectory._figure(other, "second", 2.5)
    assert len(fig.axes[2].patches) == 1 and len(fig.legends) == 1  # not piled up
    assert sum(len(ax.lines) for ax in fig.axes) == 10  # 4 panels x 2 plants + the 2 start marks
    plots._REUSED.clear()
    fresh = trajectory._figure(other, "second", 2.5)
    a, b = _png_pixels(reused), _png_pixels(fresh)
    assert a.shape == b.shape and int(np.abs(a - b).max()) == 0
    assert _png_pixels(trajectory._figure(reversal_runs, "first", 5.0)).shape == a.shape


def test_one_legend_above_the_panels_and_every_label_inside_the_figure(reversal_runs):
    """The plants and the criterion's band named once, above the panels (each panel had its own legend of the
    same plants, placed by a search); the fixed layout keeps every panel's tick and axis labels inside the
    figure and clear of the other panels and of the legend."""
    from reports import plots
    plots._REUSED.clear()
    trajectory._figure(reversal_runs, "first", 5.0)
    fig = plots._REUSED[("trajectory",)][0]
    assert all(ax.get_legend() is None for ax in fig.axes) and len(fig.legends) == 1
    assert [t.get_text() for t in fig.legends[0].get_texts()] == ["truth", "JSBSim", "±5 % (truth_model_hypothesis)"]
    renderer = fig.canvas.get_renderer()
    legend = fig.legends[0].get_window_extent(renderer)
    boxes = [ax.get_tightbbox(renderer) for ax in fig.axes]
    for i, box in enumerate(boxes):
        assert fig.bbox.x0 <= box.x0 and box.x1 <= fig.bbox.x1 and fig.bbox.y0 <= box.y0 and box.y1 <= legend.y0
        assert not any(box.overlaps(other) for other in boxes[i + 1:])
    assert legend.y1 < fig.texts[0].get_window_extent(renderer).y0  # below the title
