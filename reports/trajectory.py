"""Report section: the trajectory of every run (history psi_deg ... longitude_deg, altitude_ft) and the
truth model's hypothesis (general criterion truth_model_hypothesis), plants compared. Reads run folders only.

The dynamic-pressure curve is the criterion's own quantity, computed here by the same formula
(harness/criteria/hypothesis.py; reports import nothing of ours, and a test checks that the curve's
largest change is the verdict's value): q-bar / q-bar_0 = (p(h) / p(h_0)) (M / M_0)^2, ISA pressure at
the geopotential altitude.
"""

from __future__ import annotations

import math

import matplotlib
import numpy as np

from reports.document import Cell, Figure, Section, Table
from reports.verdicts import shown
from reports.plots import FONTS, PLANT_COLOR, PLANT_NAME, escape, new_axes, png_b64, reused_axes
from reports.sections import section_builder

TRAJECTORY = (("psi_deg", "heading ψ (°)"), ("gamma_deg", "flight-path γ (°)"), ("tas_fps", "true airspeed (ft/s)"),
              ("altitude_ft", "altitude (ft)"), ("north_ft", "north (ft)"), ("east_ft", "east (ft)"))
CRITERION = "truth_model_hypothesis"
EARTH_RADIUS_FT = 6356766.0 / 0.3048
T0_K, LAPSE_K_PER_FT, TROPOPAUSE_FT = 288.15, 0.0065 * 0.3048, 36089.24
PRESSURE_EXPONENT, STRATOSPHERE_SCALE_FT = 5.255877, 20805.8


def qbar_change_pct(df) -> np.ndarray:
    """100 (q-bar / q-bar_0 - 1) per row: the criterion's quantity (module docstring)."""
    h = df.altitude_ft.to_numpy(dtype=float)
    h = h * EARTH_RADIUS_FT / (EARTH_RADIUS_FT + h)
    p = (1.0 - LAPSE_K_PER_FT * np.minimum(h, TROPOPAUSE_FT) / T0_K) ** PRESSURE_EXPONENT \
        * np.exp(-np.maximum(h - TROPOPAUSE_FT, 0.0) / STRATOSPHERE_SCALE_FT)
    m = df.mach.to_numpy(dtype=float)
    return 100.0 * (p / p[0] * (m / m[0]) ** 2 - 1.0)


def has_trajectory(run: dict) -> bool:
    df = run["df"]
    return not df.empty and all(c in df for c, _ in TRAJECTORY)


def _verdict(run: dict) -> dict | None:
    return next((c for c in run["metrics"].get("criteria", []) if c.get("claim_id") == CRITERION), None)


def _wrap_deg(d: np.ndarray) -> np.ndarray:
    return (d + 180.0) % 360.0 - 180.0


def _summary_row(run: dict) -> list:
    df = run["df"]
    dpsi = float(_wrap_deg(np.array([df.psi_deg.iloc[-1] - df.psi_deg.iloc[0]]))[0])
    dh = df.altitude_ft.to_numpy() - df.altitude_ft.iloc[0]
    dv = 100.0 * (df.tas_fps.to_numpy() / df.tas_fps.iloc[0] - 1.0)
    dist = math.hypot(df.north_ft.iloc[-1], df.east_ft.iloc[-1])
    v = _verdict(run)
    if v is None:
        crit = Cell("not judged (older run)")
    else:
        _, text, css = shown(v, bool(v.get("gating", True)))  # a finding (not gating) is not a red FAIL
        crit = Cell(f"{v.get('value', float('nan')):.2f} % {text}", css, num=True)
    return [escape(run["label"]), PLANT_NAME.get(run["plant"], run["plant"]), Cell(f"{dpsi:+.1f}", num=True),
            Cell(f"{dh[np.argmax(np.abs(dh))]:+.0f}", num=True), Cell(f"{dv[np.argmax(np.abs(dv))]:+.2f}", num=True),
            Cell(f"{dist:.0f}", num=True), crit]


def _agreement_rows(truth: dict, jsb: dict) -> list:
    a, b = truth["df"], jsb["df"]
    n = min(len(a), len(b))
    rows = []
    for col, label in TRAJECTORY:
        d = b[col].to_numpy()[:n] - a[col].to_numpy()[:n]
        if col == "psi_deg":
            d = _wrap_deg(d)
        i = int(np.argmax(np.abs(d)))
        rows.append([escape(truth["label"]), label, Cell(f"{math.sqrt(float(np.mean(d * d))):.4g}", num=True),
                     Cell(f"{abs(d[i]):.4g}", num=True), Cell(f"{a.t_s.to_numpy()[i]:.2f}", num=True)])
    dn = b.north_ft.to_numpy()[:n] - a.north_ft.to_numpy()[:n]
    de = b.east_ft.to_numpy()[:n] - a.east_ft.to_numpy()[:n]
    dist = np.hypot(dn, de)
    i = int(np.argmax(dist))
    rows.append([escape(truth["label"]), "horizontal position (ft)", Cell(f"{math.sqrt(float(np.mean(dist ** 2))):.4g}",
                                                                          num=True),
                 Cell(f"{dist[i]:.4g}", num=True), Cell(f"{a.t_s.to_numpy()[i]:.2f}", num=True)])
    return rows


# the figure's fixed layout (inches): tight_layout searched it for each figure (~40 % of its CPU, with the four
# panels' "best" legend places); the margins hold tick labels of six characters ("−10000") and the axis labels
WIDTH_IN, HEIGHT_IN = 10.0, 6.5
LEFT_IN, RIGHT_IN, COLUMN_GAP_IN, BOTTOM_IN, ROW_GAP_IN, TITLE_IN, LEGEND_IN = 0.85, 0.3, 0.95, 0.55, 0.65, 0.42, 0.3


def _figure(runs: list[dict], label: str, threshold_pct: float) -> Figure:
    """Altitude change, true airspeed, the dynamic-pressure change the criterion judges (its band shaded)
    and the ground track, both plants; one legend above the panels (each panel's was the same plants)."""
    with matplotlib.rc_context(FONTS):  # this process's figure of the layout, emptied (encoded before the next)
        fig, axes = reused_axes(("trajectory",), lambda: new_axes(2, 2, WIDTH_IN, HEIGHT_IN, sharex=False))
        ax = axes.reshape(2, 2)
        for r in runs:
            df, c = r["df"], PLANT_COLOR.get(r["plant"], "k")
            name = PLANT_NAME.get(r["plant"], r["plant"])
            ax[0, 0].plot(df.t_s, df.altitude_ft - df.altitude_ft.iloc[0], color=c, label=name)
            ax[0, 1].plot(df.t_s, df.tas_fps, color=c, label=name)
            ax[1, 0].plot(df.t_s, qbar_change_pct(df), color=c, label=name)
            ax[1, 1].plot(df.east_ft, df.north_ft, color=c, label=name)
            ax[1, 1].plot(df.east_ft.iloc[:1], df.north_ft.iloc[:1], "o", color=c, ms=4)
        band = ax[1, 0].axhspan(-threshold_pct, threshold_pct, color="tab:green", alpha=0.12,
                                label=f"±{threshold_pct:g} % (truth_model_hypothesis)")
        for a, (xl, yl) in zip(ax.flat, (("time t (s)", "altitude change (ft)"), ("time t (s)", "true airspeed (ft/s)"),
                                         ("time t (s)", r"$\bar{q}$ change from the trim (%)"), ("east (ft)", "north (ft)"))):
            a.set_xlabel(xl)
            a.set_ylabel(yl)
            a.grid(alpha=0.3)
        ax[1, 1].set_aspect("equal", adjustable="datalim")
        panel_w = (WIDTH_IN - LEFT_IN - RIGHT_IN - COLUMN_GAP_IN) / 2
        panel_h = (HEIGHT_IN - TITLE_IN - LEGEND_IN - BOTTOM_IN - ROW_GAP_IN) / 2
        fig.subplots_adjust(left=LEFT_IN / WIDTH_IN, right=1 - RIGHT_IN / WIDTH_IN, bottom=BOTTOM_IN / HEIGHT_IN,
                            top=1 - (TITLE_IN + LEGEND_IN) / HEIGHT_IN, wspace=COLUMN_GAP_IN / panel_w,
                            hspace=ROW_GAP_IN / panel_h)
        handles, labels = ax[0, 0].get_legend_handles_labels()
        fig.legend(handles + [band], labels + [band.get_label()], loc="upper center", ncol=len(handles) + 1,
                   frameon=False, bbox_to_anchor=(0.5, 1 - TITLE_IN / HEIGHT_IN), borderaxespad=0.0)
        fig.suptitle(escape(label) + ": trajectory", y=1 - 0.08 / HEIGHT_IN, va="top")
    return Figure(png_b64(fig), f"Trajectory of {escape(label)}: altitude change, true airspeed, the dynamic "
                                f"pressure's change from the trim (what truth_model_hypothesis judges, its "
                                f"±{threshold_pct:g} % band shaded) and the ground track (start marked).",
                  alt=f"trajectory of {label}")


@section_builder(order=32)
def trajectory_section(runs: list[dict]) -> Section | None:
    chosen = [r for r in runs if has_trajectory(r)]
    if not chosen:
        return None
    sec = Section("Trajectory and the truth model's hypothesis", [
        "Heading, altitude, airspeed and position of every run (history.csv; JSBSim's own on JSBSim, navigation "
        "kinematics with U constant on the truth model). The truth model holds the trim's airspeed and dynamic "
        "pressure; the general criterion truth_model_hypothesis (a finding, not gating) says how far a run's "
        "q̄ moved from the trim's, so a truth-vs-JSBSim comparison beyond it is known not to be like for like."])
    sec.add(Table(["run", "plant", "heading change (°)", "largest altitude change (ft)", "largest airspeed change (%)",
                   "distance from the start at the end (ft)", "q̄ change (truth_model_hypothesis)"],
                  [_summary_row(r) for r in chosen], caption="Trajectory of each run"))
    by_label: dict[str, dict] = {}
    for r in chosen:
        by_label.setdefault(r["label"], {})[r["plant"]] = r
    rows, largest = [], []
    for label, plants in by_label.items():
        if "truth" in plants and "jsbsim" in plants:
            agreement = _agreement_rows(plants["truth"], plants["jsbsim"])
            rows += agreement
            largest.append([agreement[0][0]] + [Cell(f"{row[3].text} ({row[4].text} s)") for row in agreement])
    if rows:
        channels = [label for _, label in TRAJECTORY] + ["horizontal position (ft)"]
        sec.add(Table(["run", "channel", "RMS difference", "max |difference|", "time of max (s)"], rows,
                      caption="Plant agreement along the trajectory, JSBSim − truth (heading wrapped)",
                      printed=Table(["run"] + [f"{c}: max |difference| (time)" for c in channels], largest,
                                    note="In print: one row per run, each channel's largest |difference| and its "
                                         "time; the RMS differences in the HTML report.")))
    # figures where a reviewer must look (a plant left the truth model's condition), or the one case given
    drawn = [label for label, plants in by_label.items()
             if len(by_label) == 1 or any((_verdict(r) or {}).get("verdict") == "FAIL" for r in plants.values())]
    if len(by_label) > 1:
        sec.add(f"Figures for the {len(drawn)} of {len(by_label)} runs where truth_model_hypothesis failed on a plant "
                "(the table above has every run).")
    for label in drawn:
        plants = by_label[label]
        v = next((_verdict(r) for r in plants.values() if _verdict(r)), None)
        sec.add(_figure(list(plants.values()), label, float(v["threshold"]) if v else 5.0))
    return sec
