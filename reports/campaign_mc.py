"""Campaign report, Monte Carlo: each criterion over the dispersions (min / median / max, its pass
rate with a 95 % Wilson interval), its histogram against the threshold, and the sensitivity plots:
the criterion's measured value against each dispersed parameter, one dot per run coloured by its
verdict. Reads the campaign table only (reports.campaign).
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
from matplotlib.figure import Figure as MplFigure
from matplotlib.lines import Line2D
from matplotlib.ticker import FuncFormatter

from reports.campaign_text import wilson_interval
from reports.document import FAIL, INFO, PASS, WARN, Cell, Figure, Section, Table
from reports.plots import escape, png_b64

SCATTER_CRITERIA = 8  # the failing criteria, then the closest to their threshold, up to this many per plant
SCATTER_PARAMS = 6
VERDICT_COLOURS = {"PASS": "tab:green", "FAIL": "tab:red", "FIND": "tab:orange"}


def dispersion_frame(camp: dict, crit: pd.DataFrame) -> tuple[pd.DataFrame, list[str]]:
    """The criteria of the Monte Carlo rows with each row's dispersed parameters as columns
    ``param.<path>``, and those paths (the numeric ones, in the campaign file's order)."""
    df = camp["df"]
    rows = df[df.kind == "dispersion"]
    paths = [d["path"] for d in camp["spec"].get("dispersions") or []
             if f"param.{d['path']}" in rows and pd.api.types.is_numeric_dtype(rows[f"param.{d['path']}"])]
    d = crit[crit.row_id.isin(rows.row_id)]
    return d.merge(rows[["row_id"] + [f"param.{p}" for p in paths]], on="row_id", how="left"), paths


def mark(verdict: str, gating) -> str:
    """PASS, FAIL (a gating criterion failed), FIND (a non-gating one failed) or N/E."""
    if verdict == "FAIL":
        return "FAIL" if gating is None or bool(gating) else "FIND"
    return "PASS" if verdict == "PASS" else "N/E"


def pass_rate_rows(d: pd.DataFrame) -> list[list]:
    """One row per (plant, criterion), the lowest pass rates first: pass if, min / median / max, passed /
    judged, the rate, its 95 % Wilson interval, not evaluated."""
    rows, keys = [], []
    for (plant, claim), g in d.groupby(["plant", "claim_id"], sort=True):
        vals = g.value[np.isfinite(g.value.astype(float))]
        judged = g[g.verdict.isin(["PASS", "FAIL"])]
        k, n = int((judged.verdict == "PASS").sum()), len(judged)
        lo, hi = wilson_interval(k, n)
        gating = bool(g.gating.iloc[0]) if g.gating.iloc[0] is not None else True
        css = PASS if k == n else (FAIL if gating else WARN)
        rows.append([plant, claim, "yes" if gating else "no", f"{g.op.iloc[0]} {g.threshold.iloc[0]:g} {g.unit.iloc[0]}",
                     f"{vals.min():.4g}" if len(vals) else "-", f"{vals.median():.4g}" if len(vals) else "-",
                     f"{vals.max():.4g}" if len(vals) else "-", Cell(f"{k} / {n}", css, True),
                     Cell(f"{100 * k / n:.1f} %" if n else "-", css, True),
                     Cell(f"{100 * lo:.1f} - {100 * hi:.1f} %" if n else "-", INFO, True),
                     Cell(str(len(g) - n), INFO, True)])
        keys.append((k / n if n else 2.0, plant, claim))
    return [row for _, row in sorted(zip(keys, rows), key=lambda t: t[0])]



def _closeness(g: pd.DataFrame) -> float:
    """The criterion's least margin over the runs, relative to its threshold (< 0: some run fails)."""
    m = g.margin.astype(float)
    m = m[np.isfinite(m)]
    if not len(m):
        return math.inf
    scale = abs(float(g.threshold.iloc[0])) or 1.0
    return float(m.min()) / scale


def scatter_criteria(d: pd.DataFrame) -> list[str]:
    """The criteria a plant's sensitivity figure shows: every one that fails in some run, then the
    closest to their thresholds, SCATTER_CRITERIA at most."""
    ranked = sorted(((_closeness(g), claim) for claim, g in d.groupby("claim_id")), key=lambda t: (t[0], t[1]))
    failing = [claim for close, claim in ranked if close < 0 or (d[d.claim_id == claim].verdict == "FAIL").any()]
    varies = {claim for claim, g in d.groupby("claim_id") if np.nanmax(g.value.astype(float).to_numpy(), initial=-np.inf)
              > np.nanmin(g.value.astype(float).to_numpy(), initial=np.inf)}  # a constant shows no sensitivity
    rest = [claim for close, claim in ranked if claim not in failing and math.isfinite(close) and claim in varies]
    return (failing + rest)[:SCATTER_CRITERIA]


def sensitivity_figure(d: pd.DataFrame, claims: list[str], paths: list[str]) -> MplFigure:
    """Rows: criteria; columns: dispersed parameters; a dot per run coloured by its verdict; the
    threshold dashed."""
    nr, nc = len(claims), len(paths)
    fig = MplFigure(figsize=(min(3.0 * nc, 15.0) + 0.5, 2.2 * nr + 0.6))
    for i, claim in enumerate(claims):
        g = d[d.claim_id == claim]
        marks = [mark(v, gt) for v, gt in zip(g.verdict, g.gating)]
        for j, path in enumerate(paths):
            ax = fig.add_subplot(nr, nc, i * nc + j + 1)
            for m, colour in VERDICT_COLOURS.items():
                sel = np.array([x == m for x in marks], dtype=bool)
                if sel.any():
                    ax.scatter(g[f"param.{path}"].to_numpy(float)[sel], g.value.to_numpy(float)[sel], s=9,
                               color=colour, label=m, linewidths=0)
            ax.axhline(float(g.threshold.iloc[0]), color="k", ls="--", lw=0.9)
            ax.tick_params(labelsize=6)
            if j == 0:
                ax.set_ylabel(escape(f"{claim}\n({g.unit.iloc[0]})"), fontsize=6.5)
            if path.endswith("altitude_ft"):  # 15,000 ft, as everywhere in the report
                ax.xaxis.set_major_formatter(FuncFormatter(lambda v, _pos: f"{v:,.0f}"))
            if i == nr - 1:
                ax.set_xlabel(escape(path), fontsize=7)
    handles = [Line2D([], [], marker="o", ls="none", color=c, label=lab)
               for lab, c in (("PASS", VERDICT_COLOURS["PASS"]), ("FAIL (gating)", VERDICT_COLOURS["FAIL"]),
                              ("FAIL (not gating)", VERDICT_COLOURS["FIND"]))]
    handles.append(Line2D([], [], color="k", ls="--", label="threshold"))
    fig.legend(handles=handles, loc="upper center", ncol=4, fontsize=7, frameon=False)
    fig.tight_layout(rect=(0, 0, 1, 1 - 0.35 / (2.2 * nr + 0.6)))
    return fig


def distributions_section(camp: dict, crit: pd.DataFrame) -> Section | None:
    df = camp["df"]
    if not (df.kind == "dispersion").any():
        return None
    d, paths = dispersion_frame(camp, crit)
    sec = Section("Distributions over the dispersions")
    sec.add(f"{int((df.kind == 'dispersion').sum())} Monte Carlo runs. The pass rate of each criterion is over "
            "the runs that judged it (PASS or FAIL), with its 95 % Wilson score interval: the range of true pass "
            "rates these runs do not rule out at the 5 % level. Gating: whether a FAIL counts against the run "
            "(--strict); a non-gating FAIL is a finding.")
    sec.add(Table(["plant", "criterion", "gating", "pass if", "min", "median", "max", "passed / judged",
                   "pass rate", "95 % interval (Wilson)", "not evaluated"], pass_rate_rows(d),
                  caption="Criteria over the dispersions: pass rate and its 95 % confidence interval"))
    claims = sorted(set(d.claim_id))
    for plant in sorted(set(d.plant)):
        dp = d[d.plant == plant]
        cols = 3
        rows_n = math.ceil(len(claims) / cols)
        fig = MplFigure(figsize=(10, 2.4 * rows_n))
        for k, claim in enumerate(claims):
            ax = fig.add_subplot(rows_n, cols, k + 1)
            g = dp[dp.claim_id == claim]
            vals = g.value[np.isfinite(g.value.astype(float))]
            if len(vals):
                ax.hist(vals, bins=20, color="tab:blue", alpha=0.8)
            if len(g):
                ax.axvline(float(g.threshold.iloc[0]), color="tab:red", lw=1.5)
            ax.set_title(escape(claim), fontsize=8)
            ax.tick_params(labelsize=7)
        fig.tight_layout()
        sec.add(Figure(png_b64(fig), f"Distribution of each criterion over the dispersions, {plant} "
                                     "(red: pass threshold)."))
        shown = scatter_criteria(dp)
        if shown and paths:
            fig = sensitivity_figure(dp, shown, paths[:SCATTER_PARAMS])
            sec.add(Figure(png_b64(fig), f"Sensitivity, {plant}: each criterion's measured value against each "
                                         "dispersed parameter, one dot per run, coloured by its verdict (dashed: "
                                         "the threshold). Shown: the criteria that fail in some run, then the "
                                         f"closest to their thresholds ({len(shown)} of {len(set(dp.claim_id))})."))
    return sec
