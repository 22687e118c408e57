"""The plant-difference figure of a scenario: JSBSim - truth of six channels, for each configuration flown on both
plants (reports.figures draws it among the scenario's figures; reports.scenario_page tabulates the same differences)."""

from __future__ import annotations

import numpy as np

from reports import plots

DIFF_CHANNELS = [("phi_deg", r"bank $\phi$ (deg)"), ("p_stab_rad_s", r"$P_{stab}$ (rad/s)"),
                 ("q_rad_s", r"$Q$ (rad/s)"), ("r_stab_rad_s", r"$R_{stab}$ (rad/s)"),
                 ("alpha_stab_deg", r"$\alpha_{stab}$ (deg)"), ("beta_deg", r"$\beta$ (deg)")]


def diff_series(a, b, col: str) -> tuple[np.ndarray, np.ndarray]:
    """b - a on the common rows; bank differences wrapped to [-180, 180)."""
    n = min(len(a), len(b))
    t = a.t_s.values[:n]
    d = b[col].values[:n] - a[col].values[:n]
    if col == "phi_deg":
        d = (d + 180.0) % 360.0 - 180.0
    return t, d


DIFF_LEFT_IN = 0.7  # the differences' tick labels are long (-0.0025): at the overlays' 0.55 in, Q's label was cut


def difference_figure(pairs: list[tuple[str, dict, dict, str]], title: str):
    """JSBSim - truth of the six channels, two columns of three panels, at the printed size of the others
    (this process's figure of that layout, plots.reused_axes: encode it before the next call). ``pairs``: (run label,
    truth run, JSBSim run, colour) of each configuration flown on both plants: one, in black; several (a comparison),
    each in its run's colour with a legend naming them (they were a figure each)."""
    import matplotlib
    from matplotlib.lines import Line2D
    width, panel, fontsize = plots.FIG_WIDTH_IN, 0.8, plots.COMPACT_FONTS["axes.titlesize"]
    lines = plots.title_lines(f"{title}: JSBSim − truth (angles wrapped)", width, fontsize)
    title_in = plots.TITLE_IN + 0.1 + (len(lines) - 1) * 1.2 * fontsize / 72.0  # a title line more: its height
    labels, ncol, rows = plots._legend_layout([plots.escape(label) for label, *_ in pairs]) if len(pairs) > 1 else \
        ([], 1, 0)
    top_in = title_in + plots.LEGEND_ROW_IN * rows
    height = top_in + 3 * panel + 2 * 0.12 + plots.BOTTOM_IN
    with matplotlib.rc_context(plots.COMPACT_FONTS):
        fig, axes = plots.reused_axes(("difference", width), lambda: plots.new_axes(3, 2, width))
        fig.set_size_inches(width, height)
        for ax, (col, label) in zip(axes, DIFF_CHANNELS):
            for _, truth, jsb, colour in pairs:
                t, d = diff_series(truth["df"], jsb["df"], col)
                ax.plot(t, d, color=colour if len(pairs) > 1 else "k", lw=0.9)
            ax.set_ylabel(label)
            plots.grid_on(ax)
        for ax in axes[-2:]:
            ax.set_xlabel("time t (s)")
        fig.subplots_adjust(left=DIFF_LEFT_IN / width, right=1 - plots.RIGHT_IN / width, wspace=0.62,
                            bottom=plots.BOTTOM_IN / height, top=1 - top_in / height, hspace=0.12 / panel)
        if labels:
            plots.FigureLegend(fig, [Line2D([], [], color=colour, lw=0.9) for *_, colour in pairs], labels,
                               anchor=(0.5, 1 - (title_in - 0.1) / height), ncol=ncol, borderaxespad=0.1,
                               handlelength=2.0, columnspacing=1.0, labelspacing=0.25)
        fig.suptitle(plots.escape("\n".join(lines)), y=1 - 0.04 / height, va="top", fontsize=fontsize)
    return fig


def plant_difference(flown: list[dict], name: str) -> tuple | None:
    """(the figure, its caption) of scenario ``name``'s runs (dicts with "label", "plant", "case_index", "df"), or None
    when no configuration was flown on both plants: one configuration's in black; a comparison's configurations in
    one figure, each in its run's colour (plots.CASE_COLORS, as in the scenario's other figures)."""
    cases = {}
    for r in flown:
        cases.setdefault(r["label"], {})[r["plant"]] = r
    pairs = [(label, by_plant["truth"], by_plant["jsbsim"],
              plots.CASE_COLORS[by_plant["truth"]["case_index"] % len(plots.CASE_COLORS)])
             for label, by_plant in cases.items() if {"truth", "jsbsim"} <= set(by_plant)]
    if not pairs:
        return None
    if len(pairs) == 1:
        return difference_figure(pairs, pairs[0][0]), f"Plant difference JSBSim − truth, {pairs[0][0]}."
    return difference_figure(pairs, name), (f"Plant difference JSBSim − truth of the {len(pairs)} configurations, each "
                                            f"in its colour: {', '.join(label for label, *_ in pairs)}.")
