"""The scenario panels' lines added as matplotlib artists directly, not through ``Axes.plot``, ``axhline``,
``axvline`` or ``hlines`` (reports.plots._draw_panel): the same Line2D artists, in the same order; a report's
scenario figures took 0.85 of the CPU (docs/performance.md).

``plot``'s work for one line of floats in a given colour is parsing its arguments; :func:`_line` makes the
Line2D, adds it and asks both axes to autoscale, as plot does: the same artist, limits and pixels. A windowed
reference (``hlines``: a LineCollection of one segment) is a :func:`_line` too, with the same pixels.
``axhline``/``axvline`` autoscaled the view before each line (to decide whether the line extends it) and took
the line's limit through the display transform and back; :func:`_hline`/:func:`_vline` take the line's own
value as its limit and leave the view to be autoscaled once, at the draw, over every line. The pixels change
only where a reference line lay inside the traces' margin: axhline left the view fitted to the traces alone
(a bound 0.05 from the frame), now the view fits traces and references alike (tests/test_plots_lines.py).
"""

from __future__ import annotations

import matplotlib.axis
import numpy as np
from matplotlib.lines import Line2D

FAST_REFS = True  # the panels' lines added as Line2D artists directly (False: through plot/axhline/axvline/hlines)


def _line(ax, x, y, **style) -> Line2D:
    """``ax.plot(x, y, **style)`` for one line of floats whose colour is given: its Line2D added and both axes'
    autoscaling requested, as plot does (no colour cycle is used: the colour is given), without its argument
    parsing: the same artist, data limits and pixels."""
    if not FAST_REFS:
        return ax.plot(x, y, **style)[0]
    line = Line2D(np.asarray(x, dtype=float), np.asarray(y, dtype=float), **style)
    ax.add_line(line)
    ax._request_autoscale_view("x")
    ax._request_autoscale_view("y")
    return line


def _hline(ax, y: float, **style) -> Line2D:
    """A line across the panel at data y (``ax.axhline``'s artist: x in axes, y in data coordinates). Its data
    limit is y itself and the view is autoscaled at the draw, from every line's limits: axhline instead
    autoscaled the view before each line (the panel's ranges so far) and took the line's limit through the
    display transform and back (the two: ~8 % of a report figure's CPU)."""
    if not FAST_REFS:
        return ax.axhline(y, **style)
    line = Line2D([0.0, 1.0], [y, y], transform=ax.get_yaxis_transform(which="grid"), **style)
    ax.add_artist(line)
    line.get_path()._interpolation_steps = matplotlib.axis.GRIDLINE_INTERPOLATION_STEPS
    ax.update_datalim([(0.0, y)], updatex=False, updatey=True)
    ax._request_autoscale_view("y")
    return line


def _vline(ax, x: float, **style) -> Line2D:
    """A vertical line at data x over the panel's height (``ax.axvline``'s artist), as :func:`_hline`."""
    if not FAST_REFS:
        return ax.axvline(x, **style)
    line = Line2D([x, x], [0.0, 1.0], transform=ax.get_xaxis_transform(which="grid"), **style)
    ax.add_artist(line)
    line.get_path()._interpolation_steps = matplotlib.axis.GRIDLINE_INTERPOLATION_STEPS
    ax.update_datalim([(x, 0.0)], updatex=True, updatey=False)
    ax._request_autoscale_view("x")
    return line
