"""Campaign report, envelope maps: the first two grid axes (altitude x Mach when present), least
damping and the least disk gain margin as colour maps with each cell's value, pass / fail of every
criterion, untrimmable / diverged / lost cells shown as such, the base scenario's design point marked
in its cell's corner (its value stays readable). Reads the campaign table only (reports.campaign).
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
from matplotlib.colors import ListedColormap
from matplotlib.figure import Figure as MplFigure

from reports.campaign_text import axis_value_text, cell_text, param_text
from reports.document import Figure, Section
from reports.plots import escape, png_b64

STATUS_MARK = {"untrimmable": "U", "diverged": "D", "error": "E", "interrupted": "I"}
VERDICT_TEXT = {1.0: "PASS", 0.5: "FIND", 0.0: "FAIL"}  # a verdict map's cells: PASS, a non-gating FAIL, a gating one
MIN_DAMPING_THRESHOLD = 0.1  # harness.metrics.MIN_DAMPING; read from the rows' criteria when present


def grid_axes(spec: dict) -> tuple[str, str] | None:
    grid = list(spec.get("grid") or {})
    if len(grid) < 2:
        return None
    if "condition.mach" in grid and "condition.altitude_ft" in grid:
        return "condition.mach", "condition.altitude_ft"
    return grid[0], grid[1]


def axis_label(path: str) -> str:
    return {"condition.mach": "Mach", "condition.altitude_ft": "altitude (ft)"}.get(path, path)


def _map_figure(camp: dict, plant: str, values: dict, title: str, kind: str, vmin=None, vmax=None,
                threshold=None, unstable=None, label="least damping ratio (frozen-time closed loop)") -> MplFigure:
    """values: (x, y) -> (number or None, status). kind "damping" (colour scale; pass if >= threshold)
    or "verdict"."""
    fig = MplFigure(figsize=(7.2, 5.0))
    ax = fig.add_subplot(1, 1, 1)
    im = _draw_map(ax, camp, values, kind, vmin, vmax, unstable, threshold=threshold)
    cb = fig.colorbar(im, ax=ax)
    cb.set_label(label)
    if threshold is not None:
        cb.ax.axhline(threshold, color="k", lw=1.5)
    ax.set_title(escape(f"{title} — {plant}"))
    fig.tight_layout()
    return fig


def _verdict_figure(camp: dict, plant: str, claims: list[str], crit: pd.DataFrame) -> MplFigure:
    cols = 3
    nrows = math.ceil(len(claims) / cols)
    fig = MplFigure(figsize=(11, 3.3 * nrows))
    for k, claim in enumerate(claims):
        ax = fig.add_subplot(nrows, cols, k + 1)
        _draw_map(ax, camp, _cell_values(camp, plant, claim=claim, crit=crit), "verdict", small=True)
        ax.set_title(escape(claim), fontsize=9)
    fig.tight_layout()
    return fig


def _draw_map(ax, camp: dict, values: dict, kind: str, vmin=None, vmax=None, unstable=None, small=False,
              threshold=None):
    """Draw one map; a "damping" cell's number never reads across ``threshold`` (>=, campaign_text.cell_text)."""
    spec = camp["spec"]
    xa, ya = grid_axes(spec)
    xs, ys = list(spec["grid"][xa]), list(spec["grid"][ya])
    fs = 5.5 if small else 7
    z = np.full((len(ys), len(xs)), np.nan)
    for (x, y), (v, _) in values.items():
        if v is not None and np.isfinite(v):
            z[ys.index(y), xs.index(x)] = v
    extent = (-0.5, len(xs) - 0.5, -0.5, len(ys) - 0.5)
    if kind == "damping":
        im = ax.imshow(z, origin="lower", aspect="auto", cmap="RdYlGn", vmin=vmin, vmax=vmax, extent=extent)
    else:
        # 0: a gating FAIL (red), 0.5: a non-gating FAIL, a finding (amber), 1: PASS (green)
        im = ax.imshow(z, origin="lower", aspect="auto", cmap=ListedColormap(["#e8a0a0", "#f3d98b", "#a8d8a8"]),
                       vmin=-0.25, vmax=1.25, extent=extent)
    for (x, y), (v, status) in values.items():
        i, j = xs.index(x), ys.index(y)
        mark = f"\n{STATUS_MARK[status]}" if status in STATUS_MARK else ""
        if not (v is not None and np.isfinite(v)):
            ax.add_patch(_hatch(i, j))
            text = {"untrimmable": "untrim-\nmable", "diverged": "diverged", "error": "error"}.get(status, "n/e")
            ax.text(i, j, text, ha="center", va="center", fontsize=fs - 0.5)
        elif kind == "damping":
            ax.text(i, j, f"{cell_text(float(v), threshold, '>=')}{mark}", ha="center", va="center", fontsize=fs)
        else:
            ax.text(i, j, VERDICT_TEXT[v] + mark, ha="center", va="center", fontsize=fs)
    if unstable:
        from matplotlib.patches import Rectangle
        for n, (x, y) in enumerate(sorted(unstable)):
            ax.add_patch(Rectangle((xs.index(x) - 0.5, ys.index(y) - 0.5), 1, 1, fill=False, edgecolor="k", lw=2.2,
                                   label="unstable: largest pole real part >= 0" if n == 0 else None))
    _mark_design_point(ax, spec, xs, ys, small)
    ax.set_xticks(range(len(xs)), [axis_value_text(xa, x) for x in xs], fontsize=fs + 1)
    ax.set_yticks(range(len(ys)), [axis_value_text(ya, y) for y in ys], fontsize=fs + 1)
    ax.set_xlabel(escape(axis_label(xa)), fontsize=fs + 2)
    ax.set_ylabel(escape(axis_label(ya)), fontsize=fs + 2)
    return im


def _mark_design_point(ax, spec: dict, xs: list, ys: list, small: bool) -> None:
    """The base scenario's design point: a star in the upper-right corner of its cell (between cells
    where it falls between grid values), so the cell's own value stays readable."""
    dp = spec.get("design_point") or {}
    xa, ya = grid_axes(spec)
    key = {"condition.mach": "mach", "condition.altitude_ft": "altitude_ft"}
    if not (key.get(xa) in dp and key.get(ya) in dp):
        return
    px = float(np.interp(dp[key[xa]], xs, range(len(xs))))
    py = float(np.interp(dp[key[ya]], ys, range(len(ys))))
    on_cell = abs(px - round(px)) < 1e-9 and abs(py - round(py)) < 1e-9
    if on_cell:
        px, py = px + 0.34, py + 0.32
    ax.plot([px], [py], marker="*", ms=7 if small else 12, mfc="gold", mec="k", mew=0.8, ls="none",
            label=f"design point ({param_text(xa, dp[key[xa]])}, {param_text(ya, dp[key[ya]])})"
                  + (": the star is in its cell's corner" if on_cell else ""))
    if not small:
        ax.legend(loc="upper left", bbox_to_anchor=(0, -0.12), fontsize=8, frameon=False, ncol=2)


def _hatch(i, j):
    from matplotlib.patches import Rectangle
    return Rectangle((i - 0.5, j - 0.5), 1, 1, facecolor="0.85", edgecolor="0.5", hatch="///", lw=0.5)


def _cell_values(camp: dict, plant: str, column: str | None = None, claim: str | None = None,
                 crit: pd.DataFrame | None = None) -> dict:
    xa, ya = grid_axes(camp["spec"])
    df = camp["df"]
    out = {}
    for _, r in df[df.plant == plant].iterrows():
        key = (r[f"param.{xa}"], r[f"param.{ya}"])
        if column:
            v = r[column]
        else:
            c = crit[(crit.row_id == r.row_id) & (crit.claim_id == claim)]
            v = None if c.empty or c.verdict.iloc[0] not in ("PASS", "FAIL") else _verdict_value(c.iloc[0])
        out[key] = (None if v is None or (isinstance(v, float) and math.isnan(v)) else v, r.status)
    return out


def _verdict_value(c) -> float:
    """A criterion's verdict on a verdict map: 1 PASS, 0.5 a FAIL that does not gate (a finding), 0 a gating FAIL."""
    if c.verdict == "PASS":
        return 1.0
    return 0.0 if c.gating is None or bool(c.gating) else 0.5


def envelope_section(camp: dict, crit: pd.DataFrame) -> Section | None:
    if grid_axes(camp["spec"]) is None:
        return None
    df = camp["df"]
    sec = Section("Envelope maps")
    ld = df.least_damping[np.isfinite(df.least_damping)]
    vmin = min(float(ld.min()) if len(ld) else 0.0, 0.0)
    vmax = max(float(ld.max()) if len(ld) else 0.3, 0.3)
    sec.add("Each cell is one run from the cell's trimmed level turn. U: the turn could not be trimmed there "
            "(no run); D: the run diverged (values up to the divergence); E: the run was lost. The star, in its "
            "cell's corner, marks the base scenario's design point. Least damping is the minimum over the run of the least damping "
            f"ratio of the frozen-time closed loop (modes.csv every {camp['spec'].get('modes_every_s', 0.1):g} s); "
            f"the criterion closed_loop_damped asks >= {_damping_threshold(crit):g}, closed_loop_stable a "
            "largest pole real part < 0.")
    xa, ya = grid_axes(camp["spec"])
    for plant in camp["spec"]["plants"]:
        d = df[df.plant == plant]
        unstable = {(r[f"param.{xa}"], r[f"param.{ya}"]) for _, r in d[d.max_real_s_1_s >= 0.0].iterrows()}
        fig = _map_figure(camp, plant, _cell_values(camp, plant, column="least_damping"), "least damping", "damping",
                          vmin, vmax, _damping_threshold(crit), unstable)
        n_stable = int((d.max_real_s_1_s < 0).sum())
        sec.add(Figure(png_b64(fig), f"Least damping ratio over the grid, {plant}: black line on the colour bar = "
                                     f"pass threshold; outlined cells are unstable at some instant of the run "
                                     f"({len(unstable)} of {len(d)} cells; {n_stable} stable throughout)."))
        if "least_disk_margin_db" in d and np.isfinite(d.least_disk_margin_db.astype(float)).any():
            gm = d.least_disk_margin_db.astype(float)
            thr = _threshold(crit, "general:disk_gain_margin", 6.0)
            fig = _map_figure(camp, plant, _cell_values(camp, plant, column="least_disk_margin_db"),
                              "least disk gain margin", "damping", min(float(np.nanmin(gm)), 0.0),
                              max(float(np.nanmax(gm)), thr + 2.0), thr, unstable,
                              label="least disk gain margin (dB), one loop at a time at the actuators")
            sec.add(Figure(png_b64(fig), f"Least frozen-time disk gain margin over the grid, {plant}: the minimum "
                                         "over the run and over the elevator, aileron and rudder loops, each broken "
                                         "at its actuator command with the other two closed (controller.margins); "
                                         f"black line = the {thr:g}-dB criterion (MIL-F-9490D); 0 where the frozen-time "
                                         "loop is unstable. The LTI loop the law forms at each instant, not a margin "
                                         "of the nonlinear loop."))
        claims = sorted(set(crit[crit.plant == plant].claim_id))
        if claims:
            fig = _verdict_figure(camp, plant, claims, crit)
            sec.add(Figure(png_b64(fig), f"Pass / fail of every criterion over the grid, {plant}: FAIL (red) a gating criterion failed, "
                                         "FIND (amber) a non-gating one (a finding), n/e not evaluated."))
    return sec


def _threshold(crit: pd.DataFrame, claim_id: str, default: float) -> float:
    c = crit[crit.claim_id == claim_id]
    return float(c.threshold.iloc[0]) if len(c) else default


def _damping_threshold(crit: pd.DataFrame) -> float:
    c = crit[crit.claim_id == "closed_loop_damped"]
    return float(c.threshold.iloc[0]) if len(c) else MIN_DAMPING_THRESHOLD
