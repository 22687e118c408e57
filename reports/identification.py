"""Report section: on-line identification (failure_knowledge = "identified") and the
switch / never / identified comparison of failure runs. Reads run folders only.

Convergence time of a derivative: the time after the failure onset from which a value stays within
TOLERANCE_FRACTION of the derivative's intact value around the plant's (damaged) value to the end of
the run; NaN if it never settles. Timed twice: for the estimate itself (``<name>``) and for the value
the law designs with (``<name>_used``). The two differ where the guard holds a set back, and where it
projects an estimate to exactly 0 (``<name>_projected``, a dead surface): a law's value that is a
projection is shown as such, never as an estimate.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pandas as pd

from reports.document import FAIL, PASS, Cell, Figure, Section, Table
from reports.cases import plant_key
from reports.plots import PLANT_NAME, escape, new_axes, png_b64, reused_axes
from reports.sections import section_builder

TOLERANCE_FRACTION = 0.10
#: failed surface -> the derivatives its damage changes most (plotted and timed)
FAILED_DERIVATIVES = {"rudder": ("c_n_dr", "c_l_dr", "c_y_dr", "c_n_beta"),
                      "elevator": ("c_m_de", "c_z_de"),
                      "aileron": ("c_l_da", "c_n_da")}
LABEL = {"c_n_dr": "C_n_dr (1/s²/rad)", "c_l_dr": "C_l_dr (1/s²/rad)", "c_y_dr": "C_y_dr (1/s/rad)",
         "c_n_beta": "C_n_β (1/s²)", "c_m_de": "C_m_de (1/s²/rad)", "c_z_de": "C_z_de (1/s/rad)",
         "c_l_da": "C_l_da (1/s²/rad)", "c_n_da": "C_n_da (1/s²/rad)"}


_READ: dict | None = None  # while identification_section builds: run folder -> its table, read once


def read_identification(run_dir) -> pd.DataFrame | None:
    """A run's identification.csv (None without one); read once per identification_section build, which
    asks for each run's table up to six times (~15 ms a read)."""
    if _READ is not None and Path(run_dir) in _READ:
        return _READ[Path(run_dir)]
    path = Path(run_dir) / "identification.csv"
    if not path.exists() or not path.stat().st_size:
        table = None
    else:
        table = pd.read_csv(path, keep_default_na=False, na_values=[""], dtype={"guard": str, "guard_reason": str})
    if _READ is not None:
        _READ[Path(run_dir)] = table
    return table


def convergence_time_s(ident: pd.DataFrame, name: str, t_fail_s: float,
                       tolerance_fraction: float = TOLERANCE_FRACTION, column: str | None = None) -> float:
    """Seconds after t_fail_s from which |value - true| <= tolerance x |intact| to the end (NaN: never);
    value: ``column`` of identification.csv (default ``<name>_used``, the law's; ``<name>``: the estimate)."""
    # on the three columns' arrays: selecting the rows of the whole table (~150 columns) copied all of them, ~4 ms a
    # call, 80 calls a validate report (the same numbers: the same float64 subtraction and comparison)
    true = ident[f"{name}_true"].to_numpy(dtype=float)
    intact = abs(float(true[0]))
    t = ident.t_s.to_numpy(dtype=float)
    after = t >= t_fail_s - 1e-9
    if not after.any():
        return float("nan")
    ok = np.abs(ident[column or f"{name}_used"].to_numpy(dtype=float)[after] - true[after]) <= tolerance_fraction * intact
    if not ok[-1]:
        return float("nan")
    bad = np.flatnonzero(~ok)
    first_ok = 0 if bad.size == 0 else bad[-1] + 1
    return float(t[after][first_ok] - t_fail_s)


def _failure(info: dict) -> tuple[str, float] | None:
    fails = info.get("scenario", {}).get("failures") or []
    return (fails[0]["surface"], float(fails[0]["t_s"])) if fails else None


def _knowledge(info: dict) -> str:
    return info.get("scenario", {}).get("controller", {}).get("failure_knowledge", "switch")


def run_summary(run: dict) -> dict:
    """Numbers of one run for the comparison table: claims passed, stability margins, identification."""
    claims = run["metrics"].get("claims", [])
    paper = [c for c in claims if c.get("figure") != "analysis"]
    modes = run["modes"]
    out = {"knowledge": _knowledge(run["info"]), "paper_passed": sum(bool(c["passed"]) for c in paper),
           "paper_total": len(paper),
           "failed_claims": [c["claim_id"] for c in paper if not c["passed"]],
           # general criteria (metrics.json "criteria"; absent in older runs): evaluated ones only
           "criteria_passed": sum(c.get("verdict") == "PASS" for c in run["metrics"].get("criteria", [])),
           "criteria_total": sum(c.get("verdict") in ("PASS", "FAIL") for c in run["metrics"].get("criteria", [])),
           "max_real_s_1_s": float(modes.max_real_s_1_s.max()) if "max_real_s_1_s" in modes else math.nan,
           "max_real_aircraft_s_1_s": float(modes.max_real_aircraft_s_1_s.max())
           if "max_real_aircraft_s_1_s" in modes else math.nan,
           "min_damping": float(np.nanmin(modes.min_damping.values)) if "min_damping" in modes and len(modes)
           else math.nan}
    ident = read_identification(run["path"])
    fail = _failure(run["info"])
    if ident is not None and fail:
        names = FAILED_DERIVATIVES[fail[0]]
        out["convergence_s"] = {n: convergence_time_s(ident, n, fail[1]) for n in names}
        out["estimate_convergence_s"] = {n: convergence_time_s(ident, n, fail[1], column=n) for n in names}
        # the law's value at the end is the guard's projection to 0, not an estimate (older runs: no column)
        out["projected_at_end"] = {n: bool(int(ident[f"{n}_projected"].iloc[-1])) if f"{n}_projected" in ident
                                   else False for n in names}
        out["rejected"] = int(ident.rejected.iloc[-1])
        out["accepted"] = int(ident.accepted.iloc[-1])
        out["resets"] = int(ident.resets.iloc[-1])
    return out


def _fmt(v: float, digits: int = 4) -> str:
    return "—" if v is None or (isinstance(v, float) and math.isnan(v)) else f"{v:.{digits}g}"


# the estimate figure's fixed layout (inches; tight_layout searched it for each figure): a column per plant, a row per
# derivative, the rows' y shared by the plants (the right column's tick labels are the left one's)
WIDTH_IN, ROW_IN, ROW_GAP_IN, COLUMN_GAP_IN = 10.0, 1.75, 0.15, 0.3
LEFT_IN, RIGHT_IN, TOP_IN, BOTTOM_IN = 0.85, 0.15, 0.88, 0.5
LEGEND_Y_IN = 0.3  # the legend's top below the figure's top


def _row_limits(columns: list[tuple], name: str) -> tuple[float, float]:
    """A derivative's y range over every plant's column: the plant's value and the law's with half their span
    (at least a fifth of the intact value) either side, so each column shows what the other shows."""
    true = np.concatenate([ident[f"{name}_true"].values for _, ident, _ in columns])
    used = np.concatenate([ident[f"{name}_used"].values for _, ident, _ in columns])
    span = max(np.ptp(np.concatenate([true, used])), 0.2 * abs(true[0]), 1e-6)
    return min(true.min(), used.min()) - 0.5 * span, max(true.max(), used.max()) + 0.5 * span


def _estimate_figure(columns: list[tuple[str, pd.DataFrame, float]], names, label: str) -> Figure:
    """One run label's identified derivatives, a column per plant ((plant name, identification.csv, failure onset
    s), in the report's plant order; the pair was a figure each), a row per derivative, one legend."""
    cols = len(columns)
    height_in = TOP_IN + ROW_IN * len(names) + ROW_GAP_IN * (len(names) - 1) + BOTTOM_IN
    fig, axes = reused_axes(("identification", len(names), cols),  # this process's, emptied (encoded before the next)
                            lambda: new_axes(len(names), cols, WIDTH_IN, height_in, sharey="row"))
    axes = axes.reshape(len(names), cols)
    entries = {}
    for c, (plant, ident, t_fail) in enumerate(columns):
        t = ident.t_s.values
        for r, name in enumerate(names):
            ax = axes[r, c]
            est, sd = ident[name].values, ident[f"{name}_sd"].values
            drawn = [ax.fill_between(t, est - 2 * sd, est + 2 * sd, color="tab:blue", alpha=0.18, lw=0,
                                     label="estimate ± 2 sd"),
                     ax.plot(t, est, color="tab:blue", lw=1.0, label="estimate")[0],
                     ax.plot(t, ident[f"{name}_used"].values, color="tab:orange", lw=1.2, ls="--",
                             label="used by the law")[0],
                     ax.plot(t, ident[f"{name}_true"].values, color="k", lw=1.0, drawstyle="steps-post",
                             label="plant (truth)")[0]]
            if f"{name}_projected" in ident and ident[f"{name}_projected"].any():
                drawn.append(ax.fill_between(t, 0, 1, where=ident[f"{name}_projected"].values > 0,
                                             transform=ax.get_xaxis_transform(), color="tab:red", alpha=0.12, lw=0,
                                             step="post", label="law's value projected to 0"))
            for artist in drawn:
                entries.setdefault(artist.get_label(), artist)
            ax.axvline(t_fail, color="darkred", ls=(0, (2, 2)), lw=1.0)
            ax.grid(alpha=0.3)
            if c == 0:
                ax.set_ylabel(LABEL.get(name, name), fontsize=8)
                ax.set_ylim(*_row_limits(columns, name))
        axes[0, c].set_title(escape(plant), fontsize=9)
        axes[-1, c].set_xlabel("t (s)")
    panel_w = (WIDTH_IN - LEFT_IN - RIGHT_IN - COLUMN_GAP_IN * (cols - 1)) / cols
    fig.subplots_adjust(left=LEFT_IN / WIDTH_IN, right=1 - RIGHT_IN / WIDTH_IN, bottom=BOTTOM_IN / height_in,
                        top=1 - TOP_IN / height_in, wspace=COLUMN_GAP_IN / panel_w, hspace=ROW_GAP_IN / ROW_IN)
    fig.legend(list(entries.values()), list(entries.keys()), loc="upper center", ncol=len(entries), frameon=False,
               fontsize=7, bbox_to_anchor=(0.5, 1 - LEGEND_Y_IN / height_in), borderaxespad=0.0)
    fig.suptitle(escape(f"{label}: identified derivatives"), fontsize=10, y=1 - 0.06 / height_in, va="top")
    return Figure(png_b64(fig), f"{label}: identified derivatives of the failed surface against the plant's, "
                                f"{' and '.join(p for p, _, _ in columns)} side by side (band: ± 2 sd; dashed: the set "
                                f"the guard let the law use; red line: failure onset; red shading: the law's value is "
                                f"the guard's projection to 0, not an estimate)")


@section_builder(order=45)
def identification_section(runs: list[dict]) -> Section | None:
    global _READ
    _READ = {}
    try:
        return _identification_section(runs)
    finally:
        _READ = None


def _identification_section(runs: list[dict]) -> Section | None:
    failure_runs = [r for r in runs if _failure(r["info"])]
    identified = [r for r in failure_runs if read_identification(r["path"]) is not None]
    if not identified:
        return None
    sec = Section("On-line identification of the damaged derivatives")
    sec.add("The controller is never told of the failure: controller/identification.py estimates the "
            "reduced model's derivatives from the measured state and surface positions (regularized "
            "least squares toward the intact set, residual-test reset), and controller/model_guard.py lets "
            "the law use an estimate only if it keeps the sign of the intact derivative and its frozen-time "
            f"closed loop is stable. Convergence: from when the law's value stays within "
            f"{100 * TOLERANCE_FRACTION:.0f} % of the intact value of the plant's, after the failure.")
    rows = []
    for r in identified:
        ident = read_identification(r["path"])
        surface, t_fail = _failure(r["info"])
        summ = run_summary(r)
        for name in FAILED_DERIVATIVES[surface]:
            conv, est_conv = summ["convergence_s"][name], summ["estimate_convergence_s"][name]
            law_end = _fmt(float(ident[f"{name}_used"].iloc[-1]))
            if summ["projected_at_end"][name]:
                law_end += " (projected)"
            excited = _fmt(float(ident[f"{name}_excited"].iloc[-1]), 2) if f"{name}_excited" in ident else "—"
            rows.append([r.get("label", r["scenario"]), r["plant"], LABEL.get(name, name),
                         Cell(_fmt(float(ident[f"{name}_true"].iloc[0])), num=True),
                         Cell(_fmt(float(ident[f"{name}_true"].iloc[-1])), num=True),
                         Cell(_fmt(float(ident[name].iloc[-1])), num=True),
                         Cell(_fmt(float(ident[f"{name}_sd"].iloc[-1]), 2), num=True),
                         Cell(excited, num=True),
                         Cell(law_end, num=True),
                         Cell(_fmt(est_conv, 3), PASS if not math.isnan(est_conv) else FAIL, num=True),
                         Cell(_fmt(conv, 3), PASS if not math.isnan(conv) else FAIL, num=True),
                         Cell(f"{summ['accepted']}/{summ['rejected']}", num=True), Cell(str(summ["resets"]), num=True)])
    sec.add(Table(["run", "plant", "derivative", "intact", "plant (end)", "estimate (end)", "sd (end)",
                   "excited (end)", "law (end)", "estimate within 10 % after (s)", "law's value within 10 % after (s)",
                   "accepted/rejected", "resets"], rows,
                  caption="Identified derivatives at the end of each run and convergence times after the failure: "
                          "of the estimate itself, and of the value the law designs with. \"(projected)\": the law's "
                          "value is the guard's projection of an estimate on the wrong side of zero to exactly 0 (a dead "
                          "surface), not an estimate. Excited: 1 − var/prior var (0: the data have taught nothing)."))
    info = _information_table(identified)
    if info is not None:
        sec.add(info)
    by_label: dict[str, list[dict]] = {}
    for r in identified:  # a run label's plants in one figure, side by side
        by_label.setdefault(r.get("label", r["scenario"]), []).append(r)
    for label, plant_runs in by_label.items():
        plant_runs = sorted(plant_runs, key=lambda r: plant_key(r["plant"]))
        surfaces = {_failure(r["info"])[0] for r in plant_runs}
        for surface in sorted(surfaces):  # one failed surface per label (a configuration flies one scenario)
            columns = [(PLANT_NAME.get(r["plant"], r["plant"]), read_identification(r["path"]), _failure(r["info"])[1])
                       for r in plant_runs if _failure(r["info"])[0] == surface]
            sec.add(_estimate_figure(columns, FAILED_DERIVATIVES[surface], label))
    comparison = _comparison_table(failure_runs)
    if comparison is not None:
        sec.add(comparison)
    return sec


ROW_LABEL = {"P": "roll moment (P row)", "R": "yaw moment (R row)", "Y": "side force (β row)",
             "Q": "pitch moment (Q row)", "Z": "normal force (α row)"}


def _information_table(runs: list[dict]) -> Table | None:
    """Per run and row (moment or force): the data's information on the row's derivatives just before the
    failure and at the end (bits; identification.csv info_<row>_bits, absent in older runs)."""
    rows = []
    for r in runs:
        ident = read_identification(r["path"])
        if "info_P_bits" not in ident:
            continue
        _, t_fail = _failure(r["info"])
        before = ident[ident.t_s < t_fail - 1e-9]
        cells = [r.get("label", r["scenario"]), r["plant"]]
        for row in ROW_LABEL:
            col = f"info_{row}_bits"
            b = float(before[col].iloc[-1]) if len(before) else math.nan
            cells.append(Cell(f"{_fmt(b, 3)} → {_fmt(float(ident[col].iloc[-1]), 3)}", num=True))
        rows.append(cells)
    if not rows:
        return None
    return Table(["run", "plant", *ROW_LABEL.values()], rows,
                 caption="Excitation per moment and force: the information the data carry on each row's derivatives "
                         "(0.5 log2 det(prior cov)/det(cov), bits; 0 = nothing beyond the intact prior), just before "
                         "the failure → at the end of the run")


def _comparison_table(runs: list[dict]) -> Table | None:
    """Failure runs of one maneuver (same condition, commands and failures, whatever the scenario's
    name) and plant flown with different failure_knowledge, side by side."""
    groups: dict[tuple[str, str], list[dict]] = {}
    for r in runs:
        sc = r["info"].get("scenario", {})
        key = json.dumps({k: sc.get(k) for k in ("condition", "roll_rate_rad_s", "alpha_deg", "beta_deg",
                                                 "failures", "duration_s")}, sort_keys=True, default=str)
        groups.setdefault((key, r["plant"]), []).append(r)
    rows = []
    for (_, plant), group in sorted(groups.items()):
        if len({_knowledge(r["info"]) for r in group}) < 2:
            continue
        for r in sorted(group, key=lambda r: _knowledge(r["info"])):
            s = run_summary(r)
            ok = s["paper_passed"] == s["paper_total"]
            rows.append([r["scenario"], plant, s["knowledge"],
                         Cell(f"{s['paper_passed']}/{s['paper_total']}", PASS if ok else FAIL, num=True),
                         ", ".join(s["failed_claims"]) or "—",
                         Cell(f"{s['criteria_passed']}/{s['criteria_total']}" if s["criteria_total"] else "—", num=True),
                         Cell(_fmt(s["max_real_s_1_s"], 3), num=True),
                         Cell(_fmt(s["max_real_aircraft_s_1_s"], 3), num=True),
                         Cell(_fmt(s["min_damping"], 3), num=True)])
    if not rows:
        return None
    return Table(["scenario", "plant", "failure knowledge", "paper claims", "failed", "general criteria",
                  "max Re s (1/s)",
                  "max Re s, aircraft modes (1/s)", "least damping"], rows,
                 caption="The same failure flown with the damage told at once (switch), never told, and identified")
