"""The report's figure and axes classes: each axis' ticks computed once per draw.

matplotlib 3.11 computes an axis' ticks (its locator's positions, its formatter's labels, every tick
moved and relabelled: ``Axis._update_ticks``) three times each time it draws the axis: for the ticks
it draws, again for its label's position (``_get_tick_boxes_siblings``, which also measures every tick
label again) and a third time for the spine's extent under that label. Within one draw nothing of what
the ticks depend on changes (the view limits, the axes' place on the canvas, the locator and formatter),
so :class:`ReportFigure` gives each draw a token and the axes of :class:`ReportAxes` compute their ticks
and measure their tick labels once per token: the same ticks, the same label boxes, the same pixels
(tests/test_plots_agg.py), a tenth less CPU a report figure (docs/performance.md). Outside a draw
(``get_tightbbox``) the axes compute as matplotlib's do; ``tight_layout`` measures under a token of its own.

:func:`reused_axes` keeps one such figure per layout for this process and empties it for the next figure.
"""

from __future__ import annotations

import numpy as np
from matplotlib.axes import Axes
from matplotlib.axis import XAxis, YAxis
from matplotlib.figure import Figure
from matplotlib.transforms import Bbox

from reports.plots_agg import AggCanvas


class ReportFigure(Figure):
    """A Figure whose draw carries a token (``_draw_token``, None outside a draw) for its axes' memos."""

    _draw_token = None
    ticks_once = True  # False: the axes compute their ticks as matplotlib's do (tests compare the pixels)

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
        boxes = super()._get_ticklabel_bboxes(ticks, renderer)
        self._bboxes_memo = (key, boxes) if key is not None else None
        return boxes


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


def new_axes(rows: int, cols: int, width_in: float, height_in: float = 1.0, sharex: bool = True
             ) -> tuple[Figure, np.ndarray]:
    """A figure on the report's canvas with rows x cols panels (sharing the time axis unless ``sharex`` is
    False; the axes, flat); its axes compute their ticks once per draw."""
    fig = ReportFigure(figsize=(width_in, height_in))
    AggCanvas(fig)
    return fig, fig.subplots(rows, cols, sharex=sharex, squeeze=False, subplot_kw={"axes_class": ReportAxes}).ravel()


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
        ax.set_xlim(0, 1, auto=True)  # shared ones: every panel's
    return fig, axes


def _forget_reused() -> None:
    _REUSED.clear()  # (a forked worker keeps the figures: they hold no font; reports.plots_agg keeps its text)
