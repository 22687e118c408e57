"""The report's figure and axes classes: each axis' ticks computed once per draw.

matplotlib 3.11 computes an axis' ticks (its locator's positions, its formatter's labels, every tick
moved and relabelled: ``Axis._update_ticks``) three times each time it draws the axis: for the ticks
it draws, again for its label's position (``_get_tick_boxes_siblings``, which also measures every tick
label again) and a third time for the spine's extent under that label. Within one draw nothing of what
the ticks depend on changes (the view limits, the axes' place on the canvas, the locator and formatter),
so :class:`ReportFigure` gives each draw a token and the axes of :class:`ReportAxes` compute their ticks
and measure their tick labels once per token: the same ticks, the same label boxes, the same pixels
(tests/test_plots_agg.py), a tenth less CPU a report figure (docs/performance.md). Outside a draw
(``tight_layout``, ``get_tightbbox``) the axes compute as matplotlib's do.
"""

from __future__ import annotations

from matplotlib.axes import Axes
from matplotlib.axis import XAxis, YAxis
from matplotlib.figure import Figure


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
