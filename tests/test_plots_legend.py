"""The scenario figures' legend (reports.plots_legend.FigureLegend): matplotlib's layout and pixels, fewer artists."""

import numpy as np
from matplotlib.lines import Line2D
from matplotlib.offsetbox import OffsetBox
from matplotlib.text import Text

from reports import plots
from test_plots_agg import _panels, _pixels, _series


def _legend_draws(monkeypatch, k: int) -> tuple[dict, np.ndarray, object, list]:
    """(draw calls by kind while the figure's legend draws, the pixels, the legend's box, its texts) of figure k."""
    calls = {"lines": 0, "texts": 0, "boxes": 0}
    inside = [False]
    for cls, kind in ((Line2D, "lines"), (Text, "texts"), (OffsetBox, "boxes")):
        original = cls.draw

        def counted(self, renderer, _o=original, _k=kind):
            calls[_k] += inside[0]
            return _o(self, renderer)
        monkeypatch.setattr(cls, "draw", counted)
    fig = plots.overlay(_series(0.5 * k - 1.0), _panels(k), f"case {k}")
    legend = fig.legends[0]
    original_draw = type(legend).draw

    def in_legend(renderer):
        inside[0] = True
        try:
            return original_draw(legend, renderer)
        finally:
            inside[0] = False
    legend.draw = in_legend
    pixels = _pixels(fig, plots.AggCanvas)
    monkeypatch.undo()
    return calls, pixels, legend.get_window_extent(fig.canvas.get_renderer()), [t.get_text() for t in legend.get_texts()]


def test_the_figure_legend_draws_its_entries_without_a_box_tree_and_matplotlibs_pixels(monkeypatch):
    for k in range(7):  # 1-3 panels; markers, steps, a collection's dash, wrapped two-line labels (k >= 3)
        fast, got, box, texts = _legend_draws(monkeypatch, k)
        assert fast["lines"] == len(texts) and fast["texts"] <= sum("\n" in t for t in texts) and fast["boxes"] == 0
        monkeypatch.setattr(plots, "FAST_LEGEND", False)
        own, want, own_box, own_texts = _legend_draws(monkeypatch, k)
        assert own["lines"] == len(texts) and own["texts"] == len(texts) and own["boxes"] > len(texts)
        assert texts == own_texts and np.allclose(box.bounds, own_box.bounds, atol=1e-9), (box, own_box)
        assert got.shape == want.shape and int(np.abs(got.astype(int) - want).max()) == 0, f"figure {k}"
    assert any("\n" in t for t in texts)  # the wrapped labels were among them


def test_a_figure_legend_refuses_what_it_cannot_draw_and_unequal_lists():
    import matplotlib.pyplot as plt
    import pytest

    from reports import plots_legend
    fig = plt.figure()
    with pytest.raises(ValueError, match="2 handles for 1 labels"):
        plots_legend.FigureLegend(fig, [Line2D([], []), Line2D([], [])], ["a"], anchor=(0.5, 1.0))
    with pytest.raises(TypeError, match="no handle for a Rectangle"):
        from matplotlib.patches import Rectangle
        plots_legend.FigureLegend(fig, [Rectangle((0, 0), 1, 1)], ["a"], anchor=(0.5, 1.0))
    plt.close(fig)
