"""The report's figure and axes classes: each axis' ticks computed once per draw and drawn kind by kind.

matplotlib 3.11 computes an axis' ticks (its locator's positions, its formatter's labels, every tick
moved and relabelled: ``Axis._update_ticks``) three times each time it draws the axis: for the ticks
it draws, again for its label's position (``_get_tick_boxes_siblings``, which also measures every tick
label again) and a third time for the spine's extent under that label. Within one draw nothing of what
the ticks depend on changes (the view limits, the axes' place on the canvas, the locator and formatter),
so :class:`ReportFigure` gives each draw a token and the axes of :class:`ReportAxes` compute their ticks
and measure their tick labels once per token: the same ticks, the same label boxes, the same pixels
(tests/test_plots_agg.py), a tenth less CPU a report figure (docs/performance.md). Outside a draw
(``get_tightbbox``) the axes compute as matplotlib's do; ``tight_layout`` measures under a token of its own.
An axis then draws its ticks' grid lines as one line, their marks as one line's markers and their labels
through one graphics context (:func:`draw_ticks_together`), not tick by tick: the same pixels, ~9 % less CPU.

:func:`reused_axes` keeps one such figure per layout for this process and empties it for the next figure.
"""

from __future__ import annotations

import numpy as np
from matplotlib import colors as mcolors
from matplotlib.axes import Axes
from matplotlib.axis import XAxis, YAxis
from matplotlib.figure import Figure
from matplotlib.transforms import Bbox

from reports.plots_agg import AggCanvas


class ReportFigure(Figure):
    """A Figure whose draw carries a token (``_draw_token``, None outside a draw) for its axes' memos."""

    _draw_token = None
    ticks_once = True  # False: the axes compute their ticks as matplotlib's do (tests compare the pixels)
    ticks_together = True  # False: each tick drawn by itself, as matplotlib's axes do (tests compare the pixels)

    def draw(self, renderer):
        self._draw_token = object() if self.ticks_once else None
        try:
            return super().draw(renderer)
        finally:
            self._draw_token = None

    def tight_layout(self, *args, **kwargs):
        """matplotlib's, its measuring of every axes (ticks, labels: what a draw computes) under one token."""
        self._draw_token = object() if self.ticks_once else None
        try:
            return super().tight_layout(*args, **kwargs)
        finally:
            self._draw_token = None


LABELS_BY_TEXT = True  # an axis label without text neither placed nor drawn (False: as matplotlib, for the tests)
SHARED_LIMITS_ONCE = True  # reused_axes resets a shared x axis' limits once for its group (False: on every panel)
KEEP_LAYOUTS = True  # a tick label's layout made for its box kept for its draw (False: laid out again, as matplotlib)


class _TicksOncePerDraw:
    """An Axis whose ``_update_ticks`` and ``_get_ticklabel_bboxes`` are computed once per figure draw (keyed
    by the draw's token, the view limits and the axes' bounding box on the canvas)."""

    def _draw_key(self):
        token = getattr(self.get_figure(root=True), "_draw_token", None)
        if token is None:
            return None
        return token, tuple(self.get_view_interval()), self.axes.bbox.bounds

    def _update_ticks(self):
        key = self._draw_key()
        memo = self.__dict__.get("_ticks_memo")
        if key is not None and memo is not None and memo[0] == key:
            return memo[1]
        ticks = super()._update_ticks()
        self._ticks_memo = (key, ticks) if key is not None else None
        return ticks

    def _get_ticklabel_bboxes(self, ticks, renderer):
        key = self._draw_key()
        if key is not None:
            key += (id(renderer), tuple(map(id, ticks)))
        memo = self.__dict__.get("_bboxes_memo")
        if key is not None and memo is not None and memo[0] == key:
            return memo[1]
        if key is None or not KEEP_LAYOUTS:
            boxes = super()._get_ticklabel_bboxes(ticks, renderer)
        else:  # Text.get_window_extent's box, its layout kept for the draw (_draw_labels): laid out once a draw
            boxes = tuple([_label_box(getattr(t, name), renderer, key[0]) for t in ticks
                           if getattr(t, name).get_visible() and getattr(t, name).get_in_layout()]
                          for name in ("label1", "label2"))
        self._bboxes_memo = (key, boxes) if key is not None else None
        return boxes

    def draw(self, renderer):
        """matplotlib's Axis.draw with the ticks' parts drawn together (:func:`draw_ticks_together`)."""
        if not getattr(self.get_figure(root=True), "ticks_together", False):
            return super().draw(renderer)
        if not self.get_visible():
            return
        renderer.open_group("matplotlib.axis", gid=self.get_gid())
        ticks = self._update_ticks()
        tlb1, tlb2 = self._get_ticklabel_bboxes(ticks, renderer)
        draw_ticks_together(ticks, renderer)
        if self.label.get_text() or not LABELS_BY_TEXT:  # an empty label (a shared time axis' upper panels) draws
            self._update_label_position(renderer)  # nothing: its place (the tick boxes, the spine's extent) unneeded
            self.label.draw(renderer)
        self._update_offset_text_position(tlb1, tlb2)
        self.offsetText.set_text(self.major.formatter.get_offset())
        self.offsetText.draw(renderer)
        renderer.close_group("matplotlib.axis")
        self.stale = False


def _label_box(label, renderer, token):
    """``label.get_window_extent(renderer)`` (a visible label, at the figure's dpi), its layout kept on the label
    for this draw (``token``) and this text."""
    label._renderer = renderer
    if label.get_text() == "":
        return label.get_window_extent(renderer)
    layout = label._get_layout(renderer)
    label._report_layout = (token, id(renderer), label.get_text(), layout)
    x, y = label.get_transform().transform(label.get_unitless_position())
    return layout[0].translated(x, y)


_NO_LINE = ("None", "none", " ", "")


def _line_style(line) -> tuple:
    """What a tick's line (grid line or tick mark) is drawn with, but for its position."""
    return (line.get_visible(), line.get_color(), line.get_alpha(), line.get_linewidth(), line.get_linestyle(),
            line.get_antialiased(), line.get_marker(), line.get_markersize(), line.get_markeredgewidth(),
            str(line.get_markeredgecolor()), str(line.get_markerfacecolor()), line.get_drawstyle(), id(line.get_transform()),
            line.get_clip_on(), id(line.clipbox), id(line._clippath), line.get_snap(), line.get_gid(), line.get_url(),
            bool(line.get_path_effects()), line.get_sketch_params(), line.get_dash_capstyle(), line.get_solid_capstyle(),
            line.get_dash_joinstyle(), line.get_solid_joinstyle(), line.get_rasterized())


def _draw_lines_together(lines: list, renderer) -> None:
    """Lines alike but for their place drawn as one: the first one's data set to all of theirs (grid lines
    broken by NaN between them, tick marks as its markers at every point), drawn once and put back. The same
    pixels: each segment is snapped and stroked as alone, no two of them share a pixel (a tick's parts are
    apart from the next tick's), and the mask of their clip path is made once instead of once per line."""
    lines = [ln for ln in lines if ln.get_visible()]
    if not lines:
        return
    first = lines[0]
    style = _line_style(first)
    has_line = first.get_linestyle() not in _NO_LINE
    if len(lines) == 1 or first.get_path_effects() or (has_line and first.get_marker() not in _NO_LINE) or \
            any(_line_style(ln) != style for ln in lines[1:]):
        for ln in lines:
            ln.draw(renderer)
        return
    xs, ys = [], []
    for ln in lines:
        x, y = np.broadcast_arrays(*(np.asarray(v, float) for v in ln.get_data()))  # a grid line: (loc,), (0, 1)
        xs.append(x)
        ys.append(y)
        if has_line:  # a break between two lines
            xs.append(np.array([np.nan]))
            ys.append(np.array([np.nan]))
    saved = first.get_data()
    first.set_data(np.concatenate(xs), np.concatenate(ys))
    try:
        first.draw(renderer)
    finally:
        first.set_data(*saved)


def _draw_labels(labels: list, renderer) -> None:
    """Text.draw of one-line labels without a box, effects or TeX: the same layout, position and call to the
    renderer, one graphics context for all of them (the rest: matplotlib's own draw)."""
    gc = key = None
    for label in labels:
        if not label.get_visible() or label.get_text() == "":
            continue
        kept = label.__dict__.get("_report_layout")
        token = getattr(label.get_figure(root=True), "_draw_token", None)
        if kept is not None and token is not None and kept[:3] == (token, id(renderer), label.get_text()):
            bbox, info, _ = kept[3]  # laid out for this draw's boxes (_label_box): nothing changed since
        else:
            bbox, info, _ = label._get_layout(renderer)
        if len(info) != 1 or label._bbox_patch or label.get_path_effects() or label.get_usetex() or \
                label.get_gid() or label.get_url() or label.get_rasterized():
            label.draw(renderer)
            continue
        label._renderer = renderer
        this = (mcolors.to_rgba(label.get_color()), label.get_alpha(), label._antialiased, label.get_snap(),
                label._clipon, id(label.clipbox), id(label._clippath))
        if this != key:
            if gc is not None:
                gc.restore()
            gc, key = renderer.new_gc(), this
            gc.set_foreground(this[0], isRGBA=True)
            gc.set_alpha(label.get_alpha())
            gc.set_antialiased(label._antialiased)
            gc.set_snap(label.get_snap())
            label._set_gc_clip(gc)
        posx, posy = label.get_transform().transform((float(label.convert_xunits(label._x)),
                                                       float(label.convert_yunits(label._y))))
        if not (np.isfinite(posx) and np.isfinite(posy)):
            label.draw(renderer)  # matplotlib's own: its warning or nothing
            continue
        line, _, (x, y) = info[0]
        x, y = x + posx, y + posy
        if renderer.flipy():
            y = renderer.get_canvas_width_height()[1] - y
        clean, ismath = label._preprocess_math(line)
        renderer.draw_text(gc, x, y, clean, label._fontproperties, label.get_rotation(), ismath=ismath, mtext=label)
        label.stale = False
    if gc is not None:
        gc.restore()


def draw_ticks_together(ticks: list, renderer) -> None:
    """The ticks' grid lines, tick marks and labels, each kind drawn together (:func:`_draw_lines_together`,
    :func:`_draw_labels`) instead of tick by tick: matplotlib draws a tick's five artists one after the other,
    each through its own draw (a graphics context, transforms, the clip path's mask), ~60 a panel. Kind after
    kind draws what tick after tick draws: the grid lines lie inside the axes, the marks and labels outside it,
    and no two ticks' parts overlap (tests/test_plots_agg.py compares the pixels with matplotlib's)."""
    ticks = [t for t in ticks if t.get_visible()]
    if any(t.get_gid() or t.get_url() or t.get_rasterized() for t in ticks):
        for t in ticks:
            t.draw(renderer)
        return
    for name in ("gridline", "tick1line", "tick2line"):
        _draw_lines_together([getattr(t, name) for t in ticks], renderer)
    _draw_labels([t.label1 for t in ticks] + [t.label2 for t in ticks], renderer)
    for t in ticks:
        t.stale = False


class ReportXAxis(_TicksOncePerDraw, XAxis):
    pass


class ReportYAxis(_TicksOncePerDraw, YAxis):
    pass


class ReportAxes(Axes):
    """Axes with :class:`ReportXAxis` and :class:`ReportYAxis` (matplotlib's ``Axes._init_axis`` otherwise)."""

    def _init_axis(self):
        self.xaxis = ReportXAxis(self, clear=False)
        self.spines.bottom.register_axis(self.xaxis)
        self.spines.top.register_axis(self.xaxis)
        self.yaxis = ReportYAxis(self, clear=False)
        self.spines.left.register_axis(self.yaxis)
        self.spines.right.register_axis(self.yaxis)


_REUSED: dict = {}  # this process's figures by layout, for reused_axes


def new_axes(rows: int, cols: int, width_in: float, height_in: float = 1.0, sharex: bool = True,
             sharey: bool | str = False) -> tuple[Figure, np.ndarray]:
    """A figure on the report's canvas with rows x cols panels (sharing the time axis unless ``sharex`` is
    False; ``sharey`` as matplotlib's subplots, e.g. "row"; the axes, flat); its axes compute their ticks once per draw."""
    fig = ReportFigure(figsize=(width_in, height_in))
    AggCanvas(fig)
    return fig, fig.subplots(rows, cols, sharex=sharex, sharey=sharey, squeeze=False,
                             subplot_kw={"axes_class": ReportAxes}).ravel()


def reused_axes(key: tuple, make) -> tuple[Figure, np.ndarray]:
    """This process's figure for one layout (``key``; ``make()`` builds it the first time), emptied: every
    line, collection, patch and legend removed, the data limits and the colour cycle reset and the view
    limits autoscaled again, as a new figure's are. Building a figure's axes and their ticks was ~1/3 of its
    CPU (tick marks, grid lines and labels are artists of their own, made again for each figure); what is
    drawn on the emptied figure is the same pixels as on a new one (tests/test_plots_agg.py, and the
    report's figures compared byte for byte: docs/performance.md). Draw and encode it before the next
    call with the same key, which empties it again. Callers set every label, size and margin they use."""
    got = _REUSED.get(key)
    if got is None:
        fig, axes = make()
        _REUSED[key] = (fig, axes, tuple(fig.get_size_inches()), dict(vars(fig.subplotpars)))
        return fig, axes
    fig, axes, size_in, margins = got
    # the size and margins it was made with first: what the data limits of the collections added next are
    # computed through (display and back) is then the same transform as a new figure's, to the last bit
    fig.set_size_inches(size_in)
    fig.subplots_adjust(**margins)
    for legend in list(fig.legends):
        legend.remove()
    for ax in axes:
        for artist in list(ax.lines) + list(ax.collections) + list(ax.patches):
            artist.remove()
        if ax.legend_ is not None:
            ax.legend_.remove()
        ax.dataLim = Bbox.null()
        ax.ignore_existing_data_limits = True
        ax.set_prop_cycle(None)
        ax.set_ylim(0, 1, auto=True)
    done = set()
    for ax in axes:  # a shared x axis' limits are its group's: set once, its other panels follow (as setting each did)
        if ax not in done:
            ax.set_xlim(0, 1, auto=True)
            if SHARED_LIMITS_ONCE:
                done.update(ax.get_shared_x_axes().get_siblings(ax))
    return fig, axes


def grid_on(ax, alpha: float = 0.3) -> None:
    """``ax.grid(True, alpha=alpha)``, once for an axes: a reused figure's axes keep their grid (it is their ticks'
    settings), and setting it again set every tick's grid line anew (~1.5 ms a panel)."""
    if getattr(ax, "_report_grid_alpha", None) != alpha:
        ax.grid(True, alpha=alpha)
        ax._report_grid_alpha = alpha


def _forget_reused() -> None:
    _REUSED.clear()  # (a forked worker keeps the figures: they hold no font; reports.plots_agg keeps its text)
