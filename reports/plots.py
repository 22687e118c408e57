"""Time-history plots of one or more run series (matplotlib, Agg, explicit Figure objects).

A Series is one run drawn in one style: colour by plant when the report holds one configuration
of a scenario, by configuration (run label) when it compares several; line style and hollow
markers by plant (truth solid with circles, JSBSim dashed with crosses, markers offset so both
survive where the traces overlap). Commands (pilot, prefiltered, handling-qualities model) are
drawn once unless a series' command differs. The failure onset (first row with
failure_active = 1) is a vertical line on every panel. All user text (scenario names, labels)
goes through escape() so matplotlib never parses it as mathtext; our own labels use mathtext
for the Greek symbols (alpha, beta, phi, epsilon).
"""

from __future__ import annotations

import base64
import io
import re
from dataclasses import dataclass, field

import matplotlib
import numpy as np
import pandas as pd
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.layout_engine import PlaceHolderLayoutEngine

from reports.plots_agg import PNG_COMPRESS_LEVEL, AggCanvas, encode_png, title_lines  # noqa: F401  (re-exported)
from reports import plots_lines
from reports.plots_legend import FigureLegend
from reports.plots_lines import _hline, _line, _vline
from reports.plots_axes import _REUSED, _forget_reused, grid_on, new_axes, reused_axes  # noqa: F401  (re-exported)

PLANT_COLOR = {"truth": "tab:blue", "jsbsim": "tab:red"}
PLANT_LINE = {"truth": ("-", "o"), "jsbsim": ("--", "x")}  # (line style, marker)
OTHER_LINE = ("-.", "s")
CASE_COLORS = ("tab:blue", "tab:orange", "tab:green", "tab:purple", "tab:brown", "tab:pink", "tab:olive",
               "tab:cyan", "tab:gray")
PLANT_NAME = {"truth": "truth", "jsbsim": "JSBSim"}
MARK_EVERY = 50  # samples between markers (0.5 s at 10 ms)
FONTS = {"font.size": 10, "axes.labelsize": 10, "axes.titlesize": 11, "legend.fontsize": 8,
         "xtick.labelsize": 9, "ytick.labelsize": 9}  # the extension sections' full-width figures
# the scenario figures (overlay): drawn at their printed size (two to an A4 row), fonts in points as printed
FIG_WIDTH_IN = 3.65
COMPACT_FONTS = {"font.size": 6.5, "axes.labelsize": 6.5, "axes.titlesize": 7.5, "legend.fontsize": 5.5,
                 "xtick.labelsize": 6, "ytick.labelsize": 6, "lines.linewidth": 1.0}
LEFT_IN, RIGHT_IN, BOTTOM_IN, TITLE_IN, LEGEND_ROW_IN, PANEL_IN, GAP_IN = 0.55, 0.08, 0.32, 0.2, 0.105, 0.8, 0.07


COMMAND_STYLE = {"pilot": {"color": "k", "ls": "-", "lw": 0.9, "drawstyle": "steps-post"},
                 "prefiltered": {"color": "0.45", "ls": (0, (5, 2)), "lw": 1.1},
                 "HQ model": {"color": "0.45", "ls": (0, (5, 2)), "lw": 1.1},
                 "relaxed ref": {"ls": ":", "lw": 1.3}}  # colour: the series'
FAILURE_STYLE = {"color": "darkred", "ls": (0, (2, 2)), "lw": 1.0}
REF_STYLE = {"ls": (0, (6, 3)), "lw": 0.9, "alpha": 0.8}
REF_COLORS = ("0.15", "tab:green", "tab:purple", "tab:olive", "tab:brown")  # one per distinct reference


def escape(text) -> str:
    """User text made literal for matplotlib: an unescaped '$' would start mathtext."""
    return str(text).replace("$", r"\$")


COLUMNS_KEPT = True  # a Series' column arrays taken from its DataFrame once (False: each time, for the tests)


@dataclass(frozen=True)
class Series:
    df: pd.DataFrame
    name: str  # legend text (user text: escaped when drawn)
    plant: str
    color: str
    ls: object
    marker: str
    mark_offset: int = 0
    _columns: dict = field(default_factory=dict, init=False, compare=False, repr=False)  # col(): arrays taken from df

    def col(self, name: str) -> np.ndarray:
        """``df[name].values``, taken from the DataFrame once (a scenario's figures ask for t_s and each signal
        several times; a DataFrame column lookup is ~50 µs)."""
        got = self._columns.get(name) if COLUMNS_KEPT else None
        if got is None:
            got = self._columns[name] = self.df[name].values
        return got

    def has(self, name: str) -> bool:
        """Whether ``df`` holds column ``name`` and at least one row."""
        return name in self.df and len(self.df) > 0  # a column-index lookup: cheap, and never stale for an empty df


def make_series(runs: list[dict], by_case: bool, table: str = "df") -> list[Series]:
    """runs: dicts with "plant", "label", "case_index" and the table (history "df" or "modes")."""
    out = []
    for r in runs:
        ls, marker = PLANT_LINE.get(r["plant"], OTHER_LINE)
        plant = PLANT_NAME.get(r["plant"], r["plant"])
        if by_case:
            color, name = CASE_COLORS[r["case_index"] % len(CASE_COLORS)], f"{r['label']} · {plant}"
        else:
            color, name = PLANT_COLOR.get(r["plant"], "tab:green"), plant
        offset = (MARK_EVERY // 2) if r["plant"] == "jsbsim" else 0
        out.append(Series(r[table], name, r["plant"], color, ls, marker, offset))
    return out


@dataclass(frozen=True)
class Ref:
    """A reference line: horizontal at y (from t0 to t1 when given) or, with t set, vertical; with
    ``about`` a history column, the line follows it: that column (of the first series holding it) + y.
    ``key``: what the line means (default: its label); the lines of one key get one colour and one legend
    entry, e.g. each plant's own "β step 1: +6.01° ±0.60°" and "+5.98° ±0.60°" (one criterion, two runs)."""

    label: str
    y: float | None = None
    t: float | None = None
    t0: float | None = None
    t1: float | None = None
    about: str = ""
    key: str = ""


@dataclass(frozen=True)
class Panel:
    ylabel: str
    signal: tuple[str, str]  # (column, legend name)
    commands: tuple = ()  # ((column, kind in COMMAND_STYLE), ...)
    refs: tuple = field(default_factory=tuple)
    scale: float = 1.0  # multiply the data (e.g. rad -> deg for eps)


def failure_onsets(series: list[Series]) -> list[float]:
    times = set()
    for s in series:
        if s.has("failure_active"):
            on = np.flatnonzero(s.col("failure_active") > 0)
            if len(on):
                times.add(round(float(s.col("t_s")[on[0]]), 4))
    return sorted(times)


def _ref_key(ref: Ref) -> str:
    return ref.key or ref.label


def _ref_colours(panels: list[Panel]) -> dict[str, str]:
    """One colour per distinct reference (its key: what it means) over the whole figure (its shared legend
    names each once)."""
    keys = list(dict.fromkeys(_ref_key(ref) for p in panels for ref in p.refs))
    return {k: REF_COLORS[i % len(REF_COLORS)] for i, k in enumerate(keys)}


_NUMBER = re.compile(r"[+\-−]?\d+(?:\.\d+)?")


def _merged_label(labels: list[str]) -> str:
    """One legend text for the lines of one meaning whose labels differ only in their numbers (each run's own
    target: "β step 1: +6.01° ±0.60°" and "β step 1: +5.98° ±0.60°" -> "β step 1: +6.01/+5.98° ±0.60°"; three
    or more values as their range "+5.97…+6.01°"); labels that differ in words are joined with " / "."""
    labels = list(dict.fromkeys(labels))
    if len(labels) == 1:
        return labels[0]
    skeletons = [_NUMBER.split(lab) for lab in labels]
    numbers = [_NUMBER.findall(lab) for lab in labels]
    if any(sk != skeletons[0] for sk in skeletons):
        return " / ".join(labels)
    merged = []
    for column in zip(*numbers):
        values = {}
        for text in column:
            values.setdefault(float(text.replace("−", "-")), text)
        if len(values) == 1:
            merged.append(column[0])
        elif len(values) == 2:
            merged.append("/".join(values.values()))
        else:
            merged.append(f"{values[min(values)]}…{values[max(values)]}")
    out = skeletons[0][0]
    for number, rest in zip(merged, skeletons[0][1:]):
        out += number + rest
    return out


def _series_label(s: Series, series: list[Series], by_case: bool) -> str:
    """A trace's legend text: the plant (one configuration), or nothing when the figure compares runs (its
    legend then names each run once by colour and each plant once by line style: proxies, not traces)."""
    if by_case:
        return "_nolegend_"
    return escape(s.name)


def _draw_panel(ax, series: list[Series], panel: Panel, onsets: list[float], ref_colour: dict, by_case: bool):
    col, name = panel.signal
    for s in series:
        if not s.has(col):
            continue
        _line(ax, s.col("t_s"), s.col(col) * panel.scale, color=s.color, ls=s.ls, lw=1.1, marker=s.marker,
              ms=3.2, mfc="none", markevery=(s.mark_offset, MARK_EVERY), label=_series_label(s, series, by_case))
    for ccol, kind in panel.commands:
        drawn = []
        for s in series:
            if not s.has(ccol):
                continue
            y = s.col(ccol) * panel.scale
            if any(len(d) == len(y) and np.allclose(d, y, atol=1e-9, equal_nan=True) for d in drawn):
                continue  # the same command as a series already drawn: one legend entry
            style = dict(COMMAND_STYLE[kind])
            style.setdefault("color", s.color)
            if kind == "relaxed ref":  # one entry: dotted, in each trace's colour
                label = "relaxed ref (dotted, trace colour)" if len(series) > 1 else kind
            else:
                label = kind if not drawn or len(series) == 1 else f"{kind} ({escape(s.name)})"
            line = _line(ax, s.col("t_s"), y, label=label, **style)
            if "color" in COMMAND_STYLE[kind]:  # drawn alike for every series: one legend entry, the kind's
                line.set_gid(f"{LEGEND_GROUP}command:{kind}")
            drawn.append(y)
    for ref in panel.refs:
        key = _ref_key(ref)
        style = dict(REF_STYLE, color=ref_colour[key], gid=LEGEND_GROUP + "ref:" + key)
        if ref.t is not None:
            _vline(ax, ref.t, label=escape(ref.label), **style)
        elif ref.about:
            df = next((s.df for s in series if ref.about in s.df and len(s.df)), None)
            if df is None:
                continue
            t = df.t_s.values
            m = np.ones(len(t), dtype=bool)
            if ref.t0 is not None:
                m &= t >= ref.t0 - 1e-9
            if ref.t1 is not None:
                m &= t <= ref.t1 + 1e-9
            _line(ax, t[m], (df[ref.about].values[m] + ref.y) * panel.scale, label=escape(ref.label), **style)
        elif ref.t0 is None and ref.t1 is None:
            _hline(ax, ref.y, label=escape(ref.label), **style)
        else:
            t_end = max((float(s.col("t_s")[-1]) for s in series if len(s.df)), default=1.0)
            t0 = ref.t0 if ref.t0 is not None else 0.0
            t1 = ref.t1 if ref.t1 is not None else t_end
            if plots_lines.FAST_REFS:  # one Line2D in data coordinates (hlines: a LineCollection of one segment)
                _line(ax, [t0, t1], [ref.y, ref.y], label=escape(ref.label), **style)
            else:
                ax.hlines(ref.y, t0, t1, label=escape(ref.label), **style)
    for t in onsets:
        _vline(ax, t, label=f"failure onset ({t:.2f} s)", **FAILURE_STYLE)
    ax.set_ylabel(panel.ylabel)
    grid_on(ax)


FAST_LEGEND = True  # the figure legend drawn by reports.plots_legend (False: matplotlib's Legend)
LEGEND_GROUP = "legend:"  # an artist's gid: the legend entry it shares with the artists of the same gid


def _legend_entries(series: list[Series], axes, by_case: bool) -> dict:
    """The figure legend's {text: handle}: a comparison's run and plant proxies first, then the panels'
    artists, one entry per meaning (artists of one legend group: a command drawn alike for every series, a
    reference line of one key) under one text (:func:`_merged_label`), and one per text (several refs share
    one)."""
    groups = {}
    for ax in axes:
        for h, lab in zip(*ax.get_legend_handles_labels()):
            gid = h.get_gid() or ""
            group = gid if gid.startswith(LEGEND_GROUP) else "label:" + lab
            groups.setdefault(group, (h, []))[1].append(lab)
    entries = {}
    for h, lab in (_proxies(series) if by_case else []):
        entries.setdefault(lab, h)
    for group, (h, labels) in groups.items():
        if group.startswith(LEGEND_GROUP + "command:") and len(set(labels)) > 1:
            text = group.removeprefix(LEGEND_GROUP + "command:")
        else:
            text = _merged_label(labels)
        entries.setdefault(text, h)
    return entries


def _proxies(series: list[Series]) -> list[tuple]:
    """A comparison's legend: each run once (its colour, solid) and each plant once (its line style and
    marker, black) instead of one entry per (run, plant) trace."""
    from matplotlib.lines import Line2D
    runs, plants = {}, {}
    for s in series:
        runs.setdefault(s.name.rsplit(" · ", 1)[0], s.color)
        plants.setdefault(s.plant, (s.ls, s.marker))
    out = [(Line2D([], [], color=c, lw=2.0), escape(name)) for name, c in runs.items()]
    out += [(Line2D([], [], color="k", ls=ls, marker=mk, mfc="none", ms=3.2, lw=1.1), PLANT_NAME.get(p, p))
            for p, (ls, mk) in plants.items()]
    return out


def _legend_layout(labels: list[str]) -> tuple[list[str], int, int]:
    """(labels, columns, text lines) of a figure legend: as many columns as the longest label allows in the
    figure's width; a label longer than one column is wrapped (never cut)."""
    import textwrap
    longest = max((len(lab) for lab in labels), default=0)
    ncol = 3 if longest <= 24 else 2
    width = {3: 24, 2: 38}[ncol]
    wrapped = [lab if len(lab) <= width or "$" in lab else "\n".join(textwrap.wrap(lab, width)) for lab in labels]
    lines = [w.count("\n") + 1 for w in wrapped]
    per_col = -(-len(lines) // ncol)  # matplotlib fills the columns first (the first ones one longer)
    rows = max([1] + [sum(lines[i:i + per_col]) for i in range(0, len(lines), per_col)])
    return wrapped, ncol, rows


def overlay(series: list[Series], panels: list[Panel], title: str, width_in: float = FIG_WIDTH_IN,
            reuse: bool = False) -> Figure:
    """One figure, one panel per Panel, sharing the time axis; title is user text (escaped). The legend is
    the figure's, above the panels (it never covers a trace), each label once; the layout is fixed (margins
    in inches), not searched (tight_layout and a legend's "best" place were most of a figure's time).
    reuse: draw into this process's figure of that many panels (:func:`reused_axes`) instead of a new one;
    the figure returned is then emptied by the next such call: encode it (png_b64) before that."""
    by_case = any(" · " in s.name for s in series)
    with matplotlib.rc_context(COMPACT_FONTS):
        ref_colour = _ref_colours(panels)
        onsets = failure_onsets(series)
        fig, axes = reused_axes(("overlay", len(panels), width_in), lambda: new_axes(len(panels), 1, width_in)) \
            if reuse else new_axes(len(panels), 1, width_in)
        for ax, panel in zip(axes, panels):
            _draw_panel(ax, series, panel, onsets, ref_colour, by_case)
        entries = _legend_entries(series, axes, by_case)
        labels, ncol, rows = _legend_layout(list(entries.keys()))
        fontsize = COMPACT_FONTS["axes.titlesize"]
        lines = title_lines(str(title), width_in, fontsize)
        title_in = TITLE_IN + (len(lines) - 1) * 1.2 * fontsize / 72.0  # a line more: its height more
        top_in = title_in + LEGEND_ROW_IN * rows
        height = top_in + PANEL_IN * len(panels) + GAP_IN * (len(panels) - 1) + BOTTOM_IN
        fig.set_size_inches(width_in, height)
        fig.subplots_adjust(left=LEFT_IN / width_in, right=1 - RIGHT_IN / width_in, bottom=BOTTOM_IN / height,
                            top=1 - top_in / height, hspace=GAP_IN / PANEL_IN)
        if FAST_LEGEND:
            FigureLegend(fig, list(entries.values()), labels, anchor=(0.5, 1 - title_in / height), ncol=ncol,
                         borderaxespad=0.1, handlelength=2.0, columnspacing=1.0, labelspacing=0.25)
        else:  # matplotlib's own (tests compare)
            fig.legend(list(entries.values()), labels, loc="upper center", ncol=ncol, frameon=False,
                       bbox_to_anchor=(0.5, 1 - title_in / height), borderaxespad=0.1, handlelength=2.0,
                       columnspacing=1.0, labelspacing=0.25)
        axes[-1].set_xlabel("time t (s)")
        fig.suptitle(escape("\n".join(lines)), y=1 - 0.04 / height, va="top", fontsize=fontsize)
    return fig


def drop_spent_layout(fig: Figure) -> None:
    """Forget the placeholder that ``fig.tight_layout()`` leaves as the figure's layout engine: with any
    engine set, savefig first draws the whole figure once more with drawing disabled (for an engine that
    lays out at draw time), which for a placeholder computes nothing — it was ~40 % of the report's
    savefig time (ticks, text, legend placement all computed twice). The pixels are the same."""
    if isinstance(fig.get_layout_engine(), PlaceHolderLayoutEngine):
        fig.set_layout_engine(None)


def png_b64(fig: Figure, dpi: int = 100) -> str:
    """The figure as a base64 PNG (reports.plots_agg.encode_png): RGB, or RGBA if any pixel is transparent.
    Opaque figures drop the alpha channel: nothing is lost, and a PDF embeds the image as it is."""
    # the figure's own Agg canvas when it has one: its renderer (and the text and mathtext layouts it
    # cached during tight_layout) is reused instead of laid out again on a fresh canvas
    canvas = fig.canvas if isinstance(fig.canvas, FigureCanvasAgg) else AggCanvas(fig)
    drop_spent_layout(fig)
    raw = io.BytesIO()
    fig.savefig(raw, format="rgba", dpi=dpi)
    width, height = int(canvas.renderer.width), int(canvas.renderer.height)
    rgba = np.frombuffer(raw.getbuffer(), np.uint8).reshape(height, width, 4)
    return base64.b64encode(encode_png(rgba, dpi)).decode("ascii")
