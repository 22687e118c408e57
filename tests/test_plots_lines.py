"""The scenario panels' lines (reports.plots._line, _hline, _vline): matplotlib's artists added directly, without
plot/axhline/axvline/hlines; a reference line's limit taken as it is, the view autoscaled once from all lines."""

import numpy as np
import pandas as pd
from matplotlib.axes import Axes

from reports import plots, plots_lines
from reports.plots import Panel, Ref
from test_plots_agg import _figure, _pixels


def _counted_calls(monkeypatch) -> dict:
    calls = {}
    for name in ("plot", "axhline", "axvline", "hlines"):
        original = getattr(Axes, name)

        def counted(self, *a, _o=original, _n=name, **k):
            calls[_n] = calls.get(_n, 0) + 1
            return _o(self, *a, **k)
        monkeypatch.setattr(Axes, name, counted)
    return calls


def test_the_panels_lines_are_added_directly_with_matplotlibs_artists_limits_and_pixels(monkeypatch):
    # bounds +-1.05 and a deadline either inside the traces' data or outside their view: the same view either way
    for shift in (0.37, 2.0):
        calls = _counted_calls(monkeypatch)
        fig = _figure(shift)
        got = _pixels(fig, plots.AggCanvas)
        assert calls == {}  # traces, commands, references and the failure onset: no plot/axhline/axvline/hlines
        limits = [(ax.dataLim.bounds, ax.viewLim.bounds, len(ax.lines), len(ax.collections)) for ax in fig.axes]
        monkeypatch.undo()
        monkeypatch.setattr(plots_lines, "FAST_REFS", False)
        old = _figure(shift)
        want = _pixels(old, plots.AggCanvas)
        monkeypatch.undo()
        assert got.shape == want.shape and int(np.abs(got.astype(int) - want).max()) == 0, f"shift {shift}"
        # the same lines; the limits the same but for axhline's round trip through the display (an ulp or two)
        assert [lim[2:] for lim in limits] == [(len(ax.lines), len(ax.collections)) for ax in old.axes]
        assert np.allclose([lim[:2] for lim in limits], [(ax.dataLim.bounds, ax.viewLim.bounds) for ax in old.axes],
                           rtol=1e-13, atol=1e-13)


def _edge_case() -> tuple[list, list]:
    """A trace within +-1 and its bound at +-1.05: inside the trace's own view (+-1.1), outside its data."""
    t = np.arange(501) * 0.01
    df = pd.DataFrame({"t_s": t, "p_stab_rad_s": np.sin(2 * np.pi * t / 5.0)})
    series = [plots.Series(df, "truth", "truth", "tab:blue", "-", "o")]
    return series, [Panel("P (rad/s)", ("p_stab_rad_s", "P"), refs=(Ref("bound ±1.05", 1.05), Ref("bound ±1.05", -1.05)))]


def test_a_reference_line_near_the_panels_edge_gets_the_same_margin_as_the_traces():
    series, panels = _edge_case()
    fig = plots.overlay(series, panels, "edge")
    _pixels(fig, plots.AggCanvas)
    lo, hi = fig.axes[0].get_ylim()
    # the view autoscaled over the trace and both bounds (5 % of their span each side), not over the trace alone
    # (axhline decided before each line whether to autoscale: the bounds sat 0.05 from the frame, at +-1.1)
    assert np.isclose(hi, 1.05 + 0.05 * 2.1) and np.isclose(lo, -hi), (lo, hi)
    d = fig.axes[0].dataLim
    assert (d.y0, d.y1) == (-1.05, 1.05)  # the bounds' own values, not through the display transform and back
