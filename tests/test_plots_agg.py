"""The report's canvas (reports.plots_agg): text laid out and glyphs rasterised once per process, the
pixels exactly matplotlib's own renderer's."""

import io

import numpy as np
import pandas as pd
from matplotlib.backends.backend_agg import FigureCanvasAgg

from reports import plots, plots_agg, plots_axes
from reports.plots import Panel, Ref


def _series(shift: float) -> list[plots.Series]:
    t = np.arange(501) * 0.01
    out = []
    for plant, k in (("truth", 1.0), ("jsbsim", 1.1)):
        df = pd.DataFrame({"t_s": t, "p_stab_rad_s": shift + np.sin(k * t), "alpha_stab_deg": 3.0 + shift * k * t,
                           "p_pilot_rad_s": np.where(t > 1, 1.0, 0.0), "failure_active": (t > 2).astype(int)})
        ls, mk = plots.PLANT_LINE[plant]
        out.append(plots.Series(df, plant, plant, plots.PLANT_COLOR[plant], ls, mk))
    return out


def _figure(shift: float):
    panels = [Panel(r"$P_{stab}$ (rad/s)", ("p_stab_rad_s", "P"), commands=(("p_pilot_rad_s", "pilot"),),
                    refs=(Ref("paper: bound ±1.05", 1.05), Ref("paper: bound ±1.05", -1.05))),
              Panel(r"$\alpha_{stab}$ (deg)", ("alpha_stab_deg", r"$\alpha$"), refs=(Ref("deadline", t=3.1),))]
    fig = plots.overlay(_series(shift), panels, f"case {shift:g}: tracking")
    fig.text(0.3, 0.5, "rotated 30°, not antialiased", rotation=30, antialiased=False)
    fig.text(0.2, 0.3, r"rotated $\dot\delta_a$ 12°", rotation=12)
    return fig


def _pixels(fig, canvas_class) -> np.ndarray:
    canvas_class(fig)
    raw = io.BytesIO()
    fig.savefig(raw, format="rgba", dpi=150)
    w, h = int(fig.canvas.renderer.width), int(fig.canvas.renderer.height)
    return np.frombuffer(raw.getvalue(), np.uint8).reshape(h, w, 4)


def test_cached_text_draws_matplotlibs_own_pixels_cold_and_warm():
    plots_agg.CachedTextRenderer.forget()
    counts = []
    for shift in (0.0, 0.37, 0.37, -2.613):  # new tick labels and positions, then a figure drawn again (all hits)
        cached = _pixels(_figure(shift), plots.AggCanvas)
        counts.append(len(plots_agg.CachedTextRenderer.glyphs))
        own = _pixels(_figure(shift), FigureCanvasAgg)
        assert cached.shape == own.shape
        assert int(np.abs(cached.astype(int) - own).max()) == 0, f"shift {shift}"
    assert counts[0] < counts[1] == counts[2] < counts[3]  # the same figure again: every glyph from the cache
    assert plots_agg.CachedTextRenderer.layouts and plots_agg.CachedTextRenderer.metrics
    assert plots_agg.CachedTextRenderer.heights  # Text took the fonts' heights from the renderer
    assert any(not key[9] for key in plots_agg.CachedTextRenderer.glyphs)  # the non-antialiased text went through it


def test_a_figure_uses_the_cache():
    assert plots_agg.TEXT_CACHE_SUPPORTED  # the matplotlib installed here (3.11) has the text path it caches
    plots_agg.CachedTextRenderer.forget()
    fig = _figure(0.0)
    assert isinstance(fig.canvas.get_renderer(), plots_agg.CachedTextRenderer)
    _pixels(fig, plots.AggCanvas)
    layouts = dict(plots_agg.CachedTextRenderer.layouts)
    assert any(key[1] == "time t (s)" for key in layouts)
    drawn = []
    original = plots_agg.RendererAgg._prepare_font
    plots_agg.RendererAgg._prepare_font = lambda self, prop: (drawn.append(1), original(self, prop))[1]
    try:
        _pixels(_figure(0.0), plots.AggCanvas)
    finally:
        plots_agg.RendererAgg._prepare_font = original
    assert drawn == []  # every string's layout and metrics from the cache: FreeType not asked again


def _drawn_in_child(state, key):
    """In a forked worker: the caches it started with, then a figure the parent drew (every string's layout
    from before the fork) and one with new strings and glyph positions, each against matplotlib's own
    renderer, and whether any layout used still holds one of the parent's fonts."""
    started = (len(plots_agg.CachedTextRenderer.glyphs), len(plots_agg.CachedTextRenderer.layouts))
    same = []
    for shift in (0.0, key):
        plots.overlay(_series(shift), _panels(2), f"case {shift:g}", reuse=True)  # the parent's reused figure
        cached = _pixels(_figure(shift), plots.AggCanvas)
        own = _pixels(_figure(shift), FigureCanvasAgg)
        same.append(cached.shape == own.shape and int(np.abs(cached.astype(int) - own).max()) == 0)
    used = [items for fork, items in plots_agg.CachedTextRenderer.layouts.values() if fork == plots_agg._FORKS[0]]
    parents = any(ft is p for items in used for ft, *_ in items for p in state["parent_fonts"])
    return started, same, parents, plots.AggCanvas._mathtext is not state["parser"]


def test_a_forked_worker_keeps_the_text_caches_and_draws_with_its_own_fonts():
    """A figure worker forked after the parent drew (validate's early figures) starts with the parent's glyph
    bitmaps and layouts, and draws every layout with its own FreeType fonts (the parent's read their files
    through descriptors the fork shares), matplotlib's own pixels; its mathtext parser is its own."""
    from reports import pool
    plots.overlay(_series(0.0), _panels(2), "case 0", reuse=True)
    _pixels(_figure(0.0), plots.AggCanvas)
    glyphs, layouts = len(plots_agg.CachedTextRenderer.glyphs), len(plots_agg.CachedTextRenderer.layouts)
    assert glyphs and layouts
    fonts = [ft for _, items in plots_agg.CachedTextRenderer.layouts.values() for ft, *_ in items]
    state = {"parent_fonts": list({id(f): f for f in fonts}.values()), "parser": plots.AggCanvas._mathtext}
    got = pool.run_ordered(_drawn_in_child, [-2.613, 7.25], state, workers=2)
    for started, same, parents, own_parser in got:
        assert started[0] >= glyphs and started[1] >= layouts  # warm: what the parent had drawn
        assert same == [True, True] and not parents and own_parser


def _panels(k: int) -> list[Panel]:
    """Differing figures: the reference lines (axhline, hlines over a window: a collection, a vertical line),
    their ranges and the legend's rows (the figure's height) change from one to the next, so a stale limit or
    transform would show (an axhline's data limits go through the axes' display transform and back)."""
    lim = (1.05, 1.3962634015954636, 2.0943951023931953, 0.7)[k % 4]  # the actuators' rate limits (rad/s)
    p = Panel(r"$P_{stab}$ (rad/s)", ("p_stab_rad_s", "P"), commands=(("p_pilot_rad_s", "pilot"),),
              refs=(Ref(f"bound ±{lim:g}" + " (a longer label: more legend rows)" * (k // 3), lim),
                    Ref(f"bound ±{lim:g}" + " (a longer label: more legend rows)" * (k // 3), -lim),
                    Ref("window", lim, t0=1.0, t1=3.0 + k), Ref("window", -lim, t0=1.0, t1=3.0 + k),
                    Ref("deadline", t=2.5 + 0.3 * k)))
    a = Panel(r"$\alpha_{stab}$ (deg)", ("alpha_stab_deg", r"$\alpha$"), refs=(Ref("band", 3.0 + k, t0=0.5),))
    return [p, a, p][: 1 + k % 3]


def test_a_reused_figure_draws_a_new_figures_pixels():
    plots._REUSED.clear()
    figs = []
    for k in range(7):  # 1, 2, 3, 1, 2, 3, 1 panels: each layout reused with other data, ranges and legends
        series, panels = _series(0.5 * k - 1.0), _panels(k)
        reused = plots.overlay(series, panels, f"case {k}", reuse=True)
        figs.append(reused)
        got = _pixels(reused, plots.AggCanvas)
        fresh = plots.overlay(series, panels, f"case {k}")
        new = _pixels(fresh, plots.AggCanvas)
        assert got.shape == new.shape and int(np.abs(got.astype(int) - new).max()) == 0, f"figure {k}"
        # to the last bit (a limit 1 ulp off moves a line by a pixel now and then: it did in the report)
        assert [(ax.dataLim.bounds, ax.viewLim.bounds) for ax in reused.axes] == \
            [(ax.dataLim.bounds, ax.viewLim.bounds) for ax in fresh.axes], f"figure {k}"
    assert figs[0] is figs[3] is figs[6] and figs[1] is figs[4] and figs[0] is not figs[1]
    assert len(figs[6].legends) == 1 and len(figs[6].axes[0].lines) < 12  # emptied, not piled up


def _tick_computations(monkeypatch) -> dict:
    """Each axis' tick computations (its locator asked for positions), counted by the axis."""
    from matplotlib.axis import Axis
    counts, original = {}, Axis.get_majorticklocs

    def counted(self):
        counts[id(self)] = counts.get(id(self), 0) + 1
        return original(self)
    monkeypatch.setattr(Axis, "get_majorticklocs", counted)
    return counts


def _drawn_twice(fig) -> list[np.ndarray]:
    """The figure drawn, its panels' ranges changed (other ticks), drawn again."""
    first = _pixels(fig, plots.AggCanvas)
    for ax in fig.axes:
        ax.set_ylim(-4.0, 7.5)
    fig.axes[0].set_xlim(0.5, 4.0)
    return [first, _pixels(fig, plots.AggCanvas)]


def test_a_report_figure_computes_each_axis_ticks_once_per_draw_and_draws_matplotlibs_pixels(monkeypatch):
    counts = _tick_computations(monkeypatch)
    fig = _figure(0.37)
    assert isinstance(fig, plots_axes.ReportFigure) and all(isinstance(ax, plots_axes.ReportAxes) for ax in fig.axes)
    _pixels(fig, plots.AggCanvas)
    axes = [a for ax in fig.axes for a in (ax.xaxis, ax.yaxis)]
    assert [counts.get(id(a)) for a in axes] == [1] * len(axes)  # matplotlib's own: 3 each (draw, label, spine)
    counts.clear()
    once = _drawn_twice(_figure(0.37))
    assert len(counts) == 4 and set(counts.values()) == {2}  # each draw computed its own ticks: nothing stale
    monkeypatch.setattr(plots_axes.ReportFigure, "ticks_once", False)
    monkeypatch.setattr(plots_axes, "LABELS_BY_TEXT", False)  # matplotlib's own: the empty x label placed too
    counts.clear()
    every = _drawn_twice(_figure(0.37))
    assert set(counts.values()) == {6}
    for a, b in zip(once, every):
        assert a.shape == b.shape and int(np.abs(a.astype(int) - b).max()) == 0
    assert int(np.abs(once[0].astype(int) - once[1]).max()) > 0  # the second draw's other ticks did show


def test_without_matplotlib_3_11_s_text_path_the_canvas_draws_with_matplotlibs_own_renderer(monkeypatch):
    monkeypatch.setattr(plots_agg, "TEXT_CACHE_SUPPORTED", False)
    fig = _figure(0.0)
    plots.AggCanvas(fig)
    renderer = fig.canvas.get_renderer()
    assert type(renderer) is plots_agg.RendererAgg and renderer.mathtext_parser is plots.AggCanvas._mathtext


def test_the_plant_difference_figure_keeps_every_axis_label_inside_the_figure():
    from reports import figures
    t = np.arange(501) * 0.01
    truth = pd.DataFrame({"t_s": t, **{c: np.sin(t) for c, _ in figures.DIFF_CHANNELS}})
    jsb = truth.copy()
    for c, _ in figures.DIFF_CHANNELS:
        jsb[c] = truth[c] - 0.0045 * t / 5 + 0.001  # the longest tick labels: -0.0050, -0.0025, 0.0000
    fig = figures.difference_figure([("case", {"df": truth}, {"df": jsb}, "k")], "case")
    _pixels(fig, plots.AggCanvas)
    renderer = fig.canvas.get_renderer()
    for ax in fig.axes:
        box = ax.yaxis.label.get_window_extent(renderer)
        assert box.x0 >= 0, ax.get_ylabel()  # Q's label was cut at the figure's left edge


def test_a_comparisons_plant_differences_are_one_figure_each_configuration_in_its_colour():
    """Several configurations flown on both plants: one difference figure (they were one each), each configuration's
    six differences in its run's colour, named once in a legend above the panels; one configuration: black, no legend."""
    from reports import figures
    t = np.arange(201) * 0.01
    truth = pd.DataFrame({"t_s": t, **{c: np.sin(t) for c, _ in figures.DIFF_CHANNELS}})
    runs = [{"label": label, "plant": plant, "case_index": i, "df": truth + (0.0 if plant == "truth" else 0.01 * (i + 1))}
            for i, label in enumerate(("base", "base+law=lqr", "base+linearization=frozen")) for plant in ("truth", "jsbsim")]
    plots._REUSED.clear()
    fig, caption = figures.plant_difference(runs, "base")
    assert caption.startswith("Plant difference JSBSim − truth of the 3 configurations") and "base+law=lqr" in caption
    assert [t.get_text() for t in fig.legends[0].get_texts()] == ["base", "base+law=lqr", "base+linearization=frozen"]
    for ax in fig.axes:
        assert [ln.get_color() for ln in ax.lines] == list(plots.CASE_COLORS[:3])
        assert np.allclose([ln.get_ydata()[0] for ln in ax.lines], [0.01, 0.02, 0.03])
    _pixels(fig, plots.AggCanvas)
    renderer = fig.canvas.get_renderer()
    legend = fig.legends[0].get_window_extent(renderer)
    assert all(ax.get_tightbbox(renderer).y1 <= legend.y0 + 1 for ax in fig.axes)  # the legend above the panels
    fig, caption = figures.plant_difference(runs[:2] + [dict(runs[2], plant="other")], "base")
    assert caption == "Plant difference JSBSim − truth, base." and not fig.legends
    assert all([ln.get_color() for ln in ax.lines] == ["k"] for ax in fig.axes)
    assert figures.plant_difference([r for r in runs if r["plant"] == "truth"], "base") is None


def test_an_lp_relaxation_that_is_round_off_on_every_run_is_named_with_its_largest_value_not_drawn():
    """ε of ~1e-30 (the solver's round-off) filled its panel as if the LP relaxed that reference, its offset text
    over the legend: such a channel is left out and named with its largest |ε| in its unit; a relaxed channel, one
    relaxed on any run, and one no run has (a law without the LP) are drawn; at least one panel always is."""
    from reports import figures
    t = np.arange(101) * 0.01
    noise = 1e-30 * np.sin(50 * t)

    def series(**cols):
        df = pd.DataFrame({"t_s": t, "eps_p": noise, "eps_alpha": noise, "eps_beta": noise, **cols})
        return plots.Series(df, "truth", "truth", "tab:blue", "-", "o")
    drawn, words = figures.eps_panels([series(eps_alpha=0.02 * np.exp(-t)), series(eps_beta=np.full_like(t, np.nan))])
    assert [p.signal[0] for p in drawn] == ["eps_alpha"]
    assert "ε_P (largest 1e-30 rad/s)" in words and "ε_β (largest 5.7e-29 deg)" in words and "1e-9" in words
    drawn, words = figures.eps_panels([series(eps_beta=np.where(t > 0.5, 2e-9, 0.0)), series()])  # relaxed on one run
    assert [p.signal[0] for p in drawn] == ["eps_beta"] and "ε_α" in words and "ε_P" in words
    drawn, words = figures.eps_panels([series(eps_p=np.zeros_like(t), eps_alpha=np.zeros_like(t), eps_beta=np.zeros_like(t))])
    assert [p.signal[0] for p in drawn] == ["eps_p"] and "ε_α (largest 0 deg), ε_β (largest 0 deg)" in words
    nan = np.full_like(t, np.nan)
    drawn, words = figures.eps_panels([series(eps_p=nan, eps_alpha=nan, eps_beta=nan)])
    assert len(drawn) == 3 and words == ""


def test_the_margins_figure_s_axis_labels_stay_beside_their_own_panels_inside_the_figure():
    """validate's half-width margins figure: each y label (one line, taller than its 0.8-in panel) ran into the
    next panel's and "multi-loop disk gain margin (dB)" was cut at the figure's left edge."""
    from reports import figures
    t = np.arange(51) * 0.1
    modes = pd.DataFrame({"t_s": t, **{c: 6.0 + np.sin(t) for c in figures.SURFACE_GM},
                          **{c: 40.0 + 5 * np.cos(t) for c in figures.SURFACE_PM}, "disk_gm_multi_db": 5.5 + np.sin(t)})
    runs = [{"plant": p, "label": "case", "case_index": 0, "modes": modes, "metrics": {"criteria": []}}
            for p in ("truth", "jsbsim")]
    plots._REUSED.clear()
    figures.margins_figure(runs, False, "vv-roll-rudder-loss-unknown", runs)  # drawn on this process's figure
    fig = plots._REUSED[("overlay", 3, plots.FIG_WIDTH_IN)][0]
    renderer = fig.canvas.get_renderer()
    for ax in fig.axes:
        label, panel = ax.yaxis.label.get_window_extent(renderer), ax.get_window_extent(renderer)
        assert label.x0 >= 0, ax.get_ylabel()
        assert panel.y0 - 1 <= label.y0 and label.y1 <= panel.y1 + 1, (ax.get_ylabel(), label, panel)


def test_a_long_title_wraps_inside_its_figure_and_a_short_one_stays_one_line():
    """A title wider than its figure was cut at both edges (validate's report, a half-width figure:
    "...dder-loss-unknown: frozen-time stability margins at the actuator co..."): it wraps at words,
    each line inside the figure, the legend below it; a short title is one line as before."""
    panels = [Panel(r"$P_{stab}$ (rad/s)", ("p_stab_rad_s", "P"), commands=(("p_pilot_rad_s", "pilot"),))]
    long = "vv-roll-rudder-loss-unknown: frozen-time stability margins at the actuator commands"
    for title, n_lines in ((long, 2), ("case 0: tracking", 1)):
        fig = plots.overlay(_series(0.0), panels, title)
        canvas = FigureCanvasAgg(fig)
        canvas.draw()
        renderer = canvas.get_renderer()
        text = fig._suptitle
        box, figure_box = text.get_window_extent(renderer), fig.bbox
        assert text.get_text().count("\n") == n_lines - 1, text.get_text()
        assert figure_box.x0 <= box.x0 and box.x1 <= figure_box.x1, (box, figure_box)
        assert box.y1 <= figure_box.y1
        legend = fig.legends[0].get_window_extent(renderer)
        assert legend.y1 <= box.y0 + 1.0, (legend, box)  # the legend starts below the title's last line


def _tick_part_draws(monkeypatch, fig) -> tuple[int, int, np.ndarray]:
    """(draws of the ticks' grid lines and marks, draws of their labels by Text.draw, the pixels) of one draw."""
    from matplotlib.lines import Line2D
    from matplotlib.text import Text
    drawn = []
    for cls in (Line2D, Text):
        original = cls.draw
        monkeypatch.setattr(cls, "draw", lambda self, r, _o=original: (drawn.append(id(self)), _o(self, r))[1])
    pixels = _pixels(fig, plots.AggCanvas)
    monkeypatch.undo()
    ticks = [t for ax in fig.axes for axis in (ax.xaxis, ax.yaxis) for t in axis.majorTicks]
    lines = {id(getattr(t, n)) for t in ticks for n in ("gridline", "tick1line", "tick2line")}
    labels = {id(getattr(t, n)) for t in ticks for n in ("label1", "label2")}
    return sum(d in lines for d in drawn), sum(d in labels for d in drawn), pixels


def test_a_report_figure_draws_each_axis_grid_lines_and_tick_marks_at_once_and_matplotlibs_pixels(monkeypatch):
    lines, labels, together = _tick_part_draws(monkeypatch, _figure(0.37))
    assert lines == 2 * 4 and labels == 0  # 2 panels x 2 axes: its grid lines once, its tick marks once
    monkeypatch.setattr(plots_axes.ReportFigure, "ticks_together", False)
    lines, labels, apart = _tick_part_draws(monkeypatch, _figure(0.37))
    assert lines > 40 and labels > 10  # matplotlib's own: each tick's grid line, mark and label
    assert together.shape == apart.shape and int(np.abs(together.astype(int) - apart).max()) == 0
    # a tick unlike the others (its grid line red): that axis' ticks drawn one by one, the same pixels again
    odd = _figure(0.37)
    odd.axes[0].yaxis.get_major_ticks()[2].gridline.set_color("red")
    lines, _, together = _tick_part_draws(monkeypatch, odd)
    assert lines > 2 * 4
    monkeypatch.setattr(plots_axes.ReportFigure, "ticks_together", False)
    odd = _figure(0.37)
    odd.axes[0].yaxis.get_major_ticks()[2].gridline.set_color("red")
    _, _, apart = _tick_part_draws(monkeypatch, odd)
    assert int(np.abs(together.astype(int) - apart).max()) == 0 and int(np.abs(together.astype(int) - apart).max()) == 0


def test_a_reused_figure_sets_its_grid_once(monkeypatch):
    from matplotlib.axes import Axes
    plots._REUSED.clear()
    calls = []
    original = Axes.grid
    monkeypatch.setattr(Axes, "grid", lambda self, *a, **k: (calls.append(id(self)), original(self, *a, **k))[1])
    plots.overlay(_series(0.0), _panels(2), "case 0", reuse=True)
    assert len(set(calls)) == 3  # made: its three panels' grids set
    calls.clear()
    for k in (1, 2):
        fig = plots.overlay(_series(0.1 * k), _panels(2), f"case {k}", reuse=True)
    assert calls == []  # the same figure again: its panels' grids kept, not set again for each figure
    assert all(t.gridline.get_visible() and t.gridline.get_alpha() == 0.3 for ax in fig.axes for t in ax.yaxis.majorTicks)


def test_an_axis_label_without_text_is_not_placed_and_a_reused_figures_shared_time_axis_is_reset_once(monkeypatch):
    """The upper panels of a shared time axis have an empty x label: placing it (the tick boxes, the spine's extent)
    drew nothing; the same pixels without it. Emptying a reused figure resets the shared x limits once for the
    group (each panel's reset was propagated to the others again): the same pixels as a new figure's (above)."""
    from matplotlib.axes import Axes
    from matplotlib.axis import XAxis, YAxis
    placed = []
    for cls in (XAxis, YAxis):
        original = cls._update_label_position
        monkeypatch.setattr(cls, "_update_label_position",
                            lambda self, r, _o=original: (placed.append(self.label.get_text()), _o(self, r))[1])
    fig = plots.overlay(_series(0.2), _panels(2), "case")
    skipped = _pixels(fig, plots.AggCanvas)
    assert len(fig.axes) == 3 and len(placed) == 4 and "" not in placed  # 3 y labels, the bottom x label
    monkeypatch.setattr(plots_axes, "LABELS_BY_TEXT", False)
    placed.clear()
    every = _pixels(plots.overlay(_series(0.2), _panels(2), "case"), plots.AggCanvas)
    assert len(placed) == 6 and placed.count("") == 2
    assert skipped.shape == every.shape and int(np.abs(skipped.astype(int) - every).max()) == 0
    plots._REUSED.clear()
    plots.overlay(_series(0.0), _panels(2), "case 0", reuse=True)
    resets = []
    original = Axes.set_xlim
    monkeypatch.setattr(Axes, "set_xlim", lambda self, *a, **k: (resets.append(id(self)), original(self, *a, **k))[1])
    plots.overlay(_series(0.1), _panels(2), "case 1", reuse=True)
    once = len(resets)
    monkeypatch.setattr(plots_axes, "SHARED_LIMITS_ONCE", False)
    resets.clear()
    plots.overlay(_series(0.2), _panels(2), "case 2", reuse=True)
    assert len(resets) - once == 2  # one shared group of three panels: reset once, not on each (the others follow)


def test_a_series_takes_each_column_from_its_dataframe_once(monkeypatch):
    """A scenario's figures draw one set of series: t_s and each signal were looked up in the DataFrame for each
    panel, command and failure line (~50 µs each); the arrays are now taken once per series. The same pixels."""
    looked = []
    original = pd.DataFrame.__getitem__
    monkeypatch.setattr(pd.DataFrame, "__getitem__", lambda self, key: (looked.append(key), original(self, key))[1])
    series = _series(0.3)
    first = _pixels(plots.overlay(series, _panels(1), "case"), plots.AggCanvas)
    plots.overlay(series, _panels(2), "case")
    assert looked.count("t_s") == 2 and looked.count("p_stab_rad_s") == 2  # once per series (two series)
    monkeypatch.setattr(plots, "COLUMNS_KEPT", False)
    looked.clear()
    fresh = _series(0.3)
    every = _pixels(plots.overlay(fresh, _panels(1), "case"), plots.AggCanvas)
    assert looked.count("t_s") > 4
    assert first.shape == every.shape and int(np.abs(first.astype(int) - every).max()) == 0
