"""Paired campaigns (issue 22; docs/laws.md): a campaign whose [grid] has an axis on the law
(``controller.law``, ``controller.linearization``, ``controller.limiter``, ``controller.terminal_cost``,
``controller.failure_knowledge``, ``controller.estimator``) flies every other combination of its
values (grid cell, dispersion sample and seed, plant) under each value of that axis: the rows pair
up, and each criterion's per-case difference answers "where does pointwise relinearization (or
the LP, or the terminal weight) change a verdict?".

:func:`paired_frame` gives one row per (case, compared value, criterion) against the axis's first
value (the baseline); :func:`paired_section` the campaign report's section: per criterion, how
many pairs changed verdict (each way), the mean and the largest |difference| and where; then the
cases whose verdict changed and the ones that differ most. Reads the campaign table only.
"""

from __future__ import annotations

import json

import numpy as np
import pandas as pd

from reports.campaign_text import params_text
from reports.document import FAIL, INFO, PASS, Cell, Section, Table

COMPARED_AXES = ("controller.law", "controller.linearization", "controller.limiter", "controller.terminal_cost",
                 "controller.failure_knowledge", "controller.estimator")
MAX_ROWS = 30  # rows of the case tables


def compared_axis(spec: dict) -> str | None:
    """The grid axis the campaign pairs its runs on (the first of COMPARED_AXES in its grid), if any."""
    grid = spec.get("grid") or {}
    return next((a for a in COMPARED_AXES if a in grid and len(grid[a]) > 1), None)


def _criteria(crits) -> dict:
    """{"group:claim_id": (value, verdict)} of one row (paper claims "paper:...", general "general:...")."""
    out = {}
    for c in crits if crits is not None else []:
        v = c.get("value")
        out[f"{c.get('group', 'paper')}:{c['claim_id']}"] = (float(v) if v is not None else np.nan, c.get("verdict"),
                                                            c.get("unit", ""))
    return out


def paired_frame(camp: dict) -> pd.DataFrame:
    """One row per (case, compared value, criterion): the case (its other parameters, plant), the
    baseline's and this value's measured value and verdict, Δ = this − baseline, and whether the
    verdict changed. Empty when the campaign compares nothing (no law axis in its grid)."""
    cols = ["case", "plant", "compared", "baseline", "criterion", "unit", "value_baseline", "value", "delta",
            "verdict_baseline", "verdict", "changed", "status_baseline", "status", "row_baseline", "row"]
    axis = compared_axis(camp["spec"])
    df = camp["df"]
    if axis is None or df.empty:
        return pd.DataFrame(columns=cols)
    values = camp["spec"]["grid"][axis]
    base_value = values[0]

    def case_key(row) -> str:
        p = {k: v for k, v in json.loads(row["params_json"] or "{}").items() if k != axis}
        return json.dumps(p, sort_keys=True, default=str) + f"|{row['plant']}|{row['seed']}"
    df = df.assign(_key=[case_key(r) for _, r in df.iterrows()],
                   _value=[json.loads(r["params_json"] or "{}").get(axis) for _, r in df.iterrows()])
    base = {r["_key"]: r for _, r in df[df["_value"] == base_value].iterrows()}
    recs = []
    for _, r in df[df["_value"] != base_value].iterrows():
        b = base.get(r["_key"])
        if b is None:
            continue
        cb, cr = _criteria(b["criteria"]), _criteria(r["criteria"])
        case = params_text(json.dumps({k: v for k, v in json.loads(r["params_json"] or "{}").items() if k != axis}))
        for cid in list(dict.fromkeys(list(cb) + list(cr))):
            vb, verb, unit = cb.get(cid, (np.nan, None, ""))
            vr, verr, unit_r = cr.get(cid, (np.nan, None, unit))
            recs.append({"case": case or "(nominal)", "plant": r["plant"], "compared": str(r["_value"]),
                         "baseline": str(base_value), "criterion": cid, "unit": unit or unit_r,
                         "value_baseline": vb, "value": vr, "delta": vr - vb, "verdict_baseline": verb or "—",
                         "verdict": verr or "—", "changed": (verb or "—") != (verr or "—"),
                         "status_baseline": b["status"], "status": r["status"], "row_baseline": int(b["row_id"]),
                         "row": int(r["row_id"])})
    return pd.DataFrame(recs, columns=cols)


def _fmt(v) -> str:
    if v is None or (isinstance(v, float) and not np.isfinite(v)):
        return "—"
    return f"{v:.4g}"


def paired_section(camp: dict) -> Section | None:
    """The campaign report's section on the paired runs (module docstring); None if nothing pairs."""
    pf = paired_frame(camp)
    if pf.empty:
        return None
    axis = compared_axis(camp["spec"])
    base_value = pf["baseline"].iloc[0]
    n_cases = pf.groupby(["compared"])["row"].nunique()
    sec = Section(f"Paired comparison: {axis}", [
        f"Every case (grid cell, dispersion sample, plant) flown under each value of {axis}; baseline = "
        f"{base_value}. " + "; ".join(f"{v}: {n} pairs" for v, n in n_cases.items()) + ". "
        "Δ = value − baseline value, per case; a verdict change is PASS ↔ FAIL (or NOT EVALUATED) in the same case."])
    rows = []
    for (compared, crit), g in pf.groupby(["compared", "criterion"], sort=False):
        d = g["delta"].to_numpy(dtype=float)
        finite = np.isfinite(d)
        worst = g.iloc[int(np.nanargmax(np.abs(np.where(finite, d, 0.0))))] if finite.any() else None
        to_fail = int(((g["verdict_baseline"] == "PASS") & (g["verdict"] == "FAIL")).sum())
        to_pass = int(((g["verdict_baseline"] == "FAIL") & (g["verdict"] == "PASS")).sum())
        other = int(g["changed"].sum()) - to_fail - to_pass
        if not finite.any() and not g["changed"].any():
            continue
        rows.append([compared, crit, g["unit"].iloc[0], Cell(str(len(g)), num=True),
                     Cell(str(to_fail), FAIL if to_fail else INFO, num=True), Cell(str(to_pass), PASS if to_pass else INFO,
                                                                                 num=True),
                     Cell(str(other), num=True), Cell(_fmt(float(np.mean(d[finite])) if finite.any() else None), num=True),
                     Cell(_fmt(worst["delta"]) if worst is not None else "—", num=True),
                     f"{worst['case']} · {worst['plant']} (rows {worst['row_baseline']}/{worst['row']})"
                     if worst is not None else "—"])
    rows.sort(key=lambda r: (-(int(r[4].text) + int(r[5].text) + int(r[6].text)), r[1]))
    sec.add(Table([f"{axis}", "criterion", "unit", "pairs", "PASS → FAIL", "FAIL → PASS", "other change", "mean Δ",
                   "largest Δ", "where (case · plant, rows)"], rows,
                  f"Per criterion: verdict changes against the baseline {base_value} and the per-case differences."))
    changed = pf[pf["changed"]].head(MAX_ROWS)
    sec.add(Table(["case", "plant", f"{axis}", "criterion", f"baseline ({base_value})", "this", "Δ"],
                  [[r["case"], r["plant"], r["compared"], r["criterion"],
                    f"{_fmt(r['value_baseline'])} {r['verdict_baseline']}", f"{_fmt(r['value'])} {r['verdict']}",
                    Cell(_fmt(r["delta"]), num=True)] for _, r in changed.iterrows()]
                  or [["—", "—", "—", "no verdict changes", "", "", ""]],
                  f"The cases whose verdict changed (first {MAX_ROWS} of {int(pf['changed'].sum())})."))
    return sec
