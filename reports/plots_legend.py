"""The scenario figures' legend: matplotlib's figure legend laid out with its own arithmetic, drawn with fewer artists.

A matplotlib Legend is a tree of artists: per entry a DrawingArea holding two handle lines (the line, then its
marker) made by copying the plotted artist, a TextArea holding a Text, an HPacker of the two, a VPacker per
column, an HPacker of the columns and a padded VPacker around them; each level lays out its children again
each time it is measured or drawn. It was a fifth of a report figure's CPU (docs/performance.md). :class:`FigureLegend`
keeps what is drawn (each entry's handle in the plotted artist's style, its text, the columns filled first)
and where: its layout is matplotlib's (the same packing functions, the same numbers: a handle box
``handlelength`` x 0.7 font sizes, ``handletextpad`` to the text, labels' baselines ``labelspacing`` apart,
columns ``columnspacing`` apart, ``borderpad`` around, anchored "upper center" at ``anchor`` less
``borderaxespad``), computed once a draw, from plain boxes. Each handle is one line (its marker drawn at its
middle by markevery) and the texts go through one graphics context (reports.plots_axes). It stands in
``fig.legends`` with ``get_texts()``, ``legend_handles`` and ``get_window_extent()`` as a Legend does; it is
drawn frameless, as the figures' legend was.
"""

from __future__ import annotations

import numpy as np
from matplotlib import rcParams
from matplotlib.artist import Artist
from matplotlib.collections import LineCollection
from matplotlib.font_manager import FontProperties
from matplotlib.lines import Line2D
from matplotlib.offsetbox import _get_aligned_offsets, _get_packed_offsets
from matplotlib.text import Text, _get_text_metrics_with_cache
from matplotlib.transforms import Bbox, IdentityTransform

from reports.plots_axes import _draw_labels


_HANDLES: dict = {}  # this process's handle lines by style (_handle_key): a report draws the same few styles


def _handle_key(orig) -> tuple | None:
    """What an entry's handle looks like (None: not kept, a new handle each time)."""
    if isinstance(orig, LineCollection):
        return ("collection", tuple(orig.get_colors()[0]), repr(orig._us_linestyles[0]), float(orig.get_linewidths()[0]))
    if not isinstance(orig, Line2D) or orig.get_path_effects() or orig.get_sketch_params() is not None:
        return None
    return ("line", repr(orig._color), orig._alpha, orig._linestyle, orig._linewidth, repr(orig._gapcolor),
            orig._markersize, repr(orig._markerfacecolor), repr(orig._markerfacecoloralt), repr(orig._markeredgecolor),
            orig._markeredgewidth, repr(orig._unscaled_dash_pattern), repr(orig._dash_pattern), orig._dashcapstyle,
            orig._dashjoinstyle, orig._solidcapstyle, orig._solidjoinstyle, repr(orig.get_marker()),
            orig.get_fillstyle(), orig._antialiased, orig.get_visible())


def _handle(orig, fig) -> Line2D:
    """The entry's handle: a line styled as the plotted artist (matplotlib's legend handlers' copy: a Line2D's
    properties, a LineCollection's first colour, width and dash), unclipped, its marker (if any) at its middle;
    kept for this process by its style (drawn with no figure: it needs none), made once."""
    key = _handle_key(orig)
    line = _HANDLES.get(key) if key is not None else None
    if line is not None:
        return line
    line = Line2D([], [])
    if isinstance(orig, LineCollection):
        line.set_color(orig.get_colors()[0])
        line.set_linestyle(orig._us_linestyles[0])
        line.set_linewidth(orig.get_linewidths()[0])
    elif isinstance(orig, Line2D):
        line.update_from(orig)
    else:
        raise TypeError(f"FigureLegend: no handle for a {type(orig).__name__}")
    if key is None:
        line.set_figure(fig)
    line.set_transform(IdentityTransform())
    line.set_clip_box(None)
    line.set_clip_path(None)
    line.set_drawstyle("default")
    line.set_markevery([1])
    if key is not None:
        _HANDLES[key] = line
    return line


class FigureLegend(Artist):
    """A frameless figure legend of line handles, ``ncol`` columns (the first ones one longer), at the figure
    fraction ``anchor`` (its top centre); lengths in font sizes as matplotlib's Legend takes them."""

    zorder = 5  # a Legend's

    def __init__(self, fig, handles: list, labels: list[str], anchor: tuple[float, float], ncol: int = 1,
                 borderaxespad: float = 0.5, handlelength: float = 2.0, columnspacing: float = 2.0,
                 labelspacing: float = 0.5, handletextpad: float = 0.8, borderpad: float = 0.4,
                 handleheight: float = 0.7):
        super().__init__()
        if len(handles) != len(labels):
            raise ValueError(f"FigureLegend: {len(handles)} handles for {len(labels)} labels")
        self.set_figure(fig)
        self.prop = FontProperties(size=rcParams["legend.fontsize"])
        self.fontsize = self.prop.get_size_in_points()
        self.texts = []
        for lab in labels:
            text = Text(0.0, 0.0, lab, fontproperties=self.prop, verticalalignment="baseline",
                        horizontalalignment="left")
            text.set_figure(fig)
            text.set_transform(IdentityTransform())
            self.texts.append(text)
        self.legend_handles = [_handle(h, fig) for h in handles]
        self.anchor, self.ncol = anchor, max(1, int(ncol))
        self.pads = dict(borderaxespad=borderaxespad, handlelength=handlelength, columnspacing=columnspacing,
                         labelspacing=labelspacing, handletextpad=handletextpad, borderpad=borderpad,
                         handleheight=handleheight)
        self._remove_method = fig.legends.remove
        fig.legends.append(self)

    def get_texts(self) -> list[Text]:
        return list(self.texts)

    def _layout(self, renderer):
        """(the legend's box in display pixels, each entry's (handle x0, x1, y), (text x, y)) as matplotlib's
        Legend packs them at this renderer's dpi."""
        p, fs = self.pads, self.fontsize
        k = renderer.points_to_pixels(1.0)
        dpi = self.get_figure(root=True).dpi
        _, lp_h, lp_d = _get_text_metrics_with_cache(renderer, "lp", self.prop, ismath=False, dpi=dpi)
        hb_w, hb_h = p["handlelength"] * fs * k, p["handleheight"] * fs * k  # the DrawingArea (no descent)
        items = []  # (item box, text x offset, text baseline shift)
        for text in self.texts:  # an HPacker of the handle box and the TextArea, on their baselines
            bbox, info, _ = text._get_layout(renderer)
            w, h = bbox.size
            last_descent, shift = info[-1][1][2], 0.0
            if len(info) > 1:  # TextArea(multilinebaseline=True)
                yd_new = 0.5 * h - 0.5 * (lp_h - lp_d)
                shift, last_descent = last_descent - yd_new, yd_new
            else:
                h = max(lp_h - lp_d, h - last_descent) + last_descent
            (y0, y1), _ = _get_aligned_offsets([(0.0, hb_h), (-last_descent, h - last_descent)], None, "baseline")
            width, xoffsets = _get_packed_offsets([hb_w, w], None, p["handletextpad"] * fs * k, "fixed")
            items.append((Bbox.from_bounds(0.0, y0, width, y1 - y0), xoffsets[1], shift))
        columns, col_boxes = [], []
        for column in filter(len, np.array_split(np.arange(len(items)), self.ncol)):  # VPackers, baseline
            boxes = [items[i][0] for i in column]
            (x0, x1), _ = _get_aligned_offsets([b.intervalx for b in boxes], None, "baseline")
            height, yoffsets = _get_packed_offsets([b.height for b in boxes], None, p["labelspacing"] * fs * k, "fixed")
            yoffsets = height - (yoffsets + [b.y1 for b in boxes])
            ydescent = yoffsets[0]
            columns.append((column, yoffsets - ydescent))
            col_boxes.append(Bbox.from_bounds(x0, -ydescent, x1 - x0, height))
        (y0, y1), _ = _get_aligned_offsets([b.intervaly for b in col_boxes], None, "baseline")  # the HPacker
        width, xoffsets = _get_packed_offsets([b.width for b in col_boxes], None, p["columnspacing"] * fs * k, "fixed")
        xoffsets = xoffsets - ([b.x0 for b in col_boxes] - col_boxes[0].x0)
        inner = Bbox.from_bounds(col_boxes[0].x0, y0, width, y1 - y0)
        # the padded VPacker around it (the empty title box is not packed), centred: the inner box at (0, 0)
        ydescent = inner.height - inner.y1
        box = Bbox.from_bounds(inner.x0, -ydescent, inner.width, inner.height).padded(p["borderpad"] * fs * k)
        # anchored "upper center" at the anchor point less borderaxespad (Legend._findoffset)
        fig = self.get_figure(root=True)
        ax, ay = fig.transSubfigure.transform(self.anchor)
        container = Bbox.from_bounds(ax, ay, 0.0, 0.0).padded(-p["borderaxespad"] * renderer.points_to_pixels(fs))
        x, y = Bbox.from_bounds(0.0, 0.0, box.width, box.height).anchored("N", container=container).p0
        px, py = x - box.x0, y - box.y0
        entries = {}
        for (column, yoffs), cx in zip(columns, xoffsets):
            for i, oy in zip(column, yoffs):
                ix, iy = px + cx, py + oy
                handle_y = iy + k * ((p["handleheight"] * fs) / 2)
                handle_w = p["handlelength"] * fs
                entries[i] = ((ix + k * 0.0, ix + k * (0.5 * handle_w), ix + k * handle_w, handle_y),
                              (ix + items[i][1], iy + items[i][2]))
        return box.translated(px, py), [entries[i] for i in range(len(items))]

    def get_window_extent(self, renderer=None):
        if renderer is None:
            renderer = self.get_figure(root=True)._get_renderer()
        return self._layout(renderer)[0]

    def get_tightbbox(self, renderer=None):
        return self.get_window_extent(renderer)

    def draw(self, renderer):
        if not self.get_visible():
            return
        renderer.open_group("legend", gid=self.get_gid())
        _, entries = self._layout(renderer)
        for line, text, ((x0, xc, x1, y), (tx, ty)) in zip(self.legend_handles, self.texts, entries):
            line.set_data([x0, xc, x1], [y, y, y])
            line.draw(renderer)
            text.set_position((tx, ty))
        _draw_labels(self.texts, renderer)
        renderer.close_group("legend")
        self.stale = False
