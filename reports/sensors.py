"""Report section: which runs flew through sensors and turbulence, and what the controller saw.

Reads run.json ("sensors", "atmosphere", "atmosphere_flown") and history.csv (true columns and
their ``*_meas`` twins); older runs without these keys are "ideal sensors, still air".
"""

from __future__ import annotations

import matplotlib
import numpy as np
from matplotlib.figure import Figure as MplFigure

from reports.document import Figure, Section, Table
from reports.plots import FONTS, PLANT_COLOR, AggCanvas, escape, png_b64
from reports.sections import section_builder

# (true column, measured column, label with unit) for the error table
CHANNELS = (("p_stab_rad_s", "P (rad/s)"), ("q_rad_s", "Q (rad/s)"), ("alpha_stab_deg", "α (deg)"),
            ("beta_deg", "β (deg)"), ("phi_deg", "φ (deg)"), ("de_deg", "δe (deg)"))


def _sensor_summary(sensors: dict) -> str:
    if not sensors or not sensors.get("active"):
        return "ideal (true state)"
    ch = sensors["channels"]
    delays = sorted({c["delay_steps"] for c in ch.values()})
    lags = sorted({c["tau_s"] for c in ch.values() if c["tau_s"]})
    biased = [n for n, c in ch.items() if c["bias"]]
    noisy = [n for n, c in ch.items() if c["noise_sigma"]]
    parts = [f"delay {'/'.join(str(d) for d in delays)} steps", f"noise on {len(noisy)} channels"]
    if lags:
        parts.append(f"lag {'/'.join(f'{t:g}' for t in lags)} s")
    if biased:
        parts.append("bias on " + ", ".join(biased))
    return "; ".join(parts)


def _rms(df, col: str) -> str:
    meas = col + "_meas"
    if meas not in df or col not in df or df.empty:
        return "—"
    d = (df[meas] - df[col]).to_numpy()
    return f"{float(np.sqrt(np.mean(d * d))):.3g}"


@section_builder(order=60)
def sensors_and_atmosphere(runs):
    """One row per run that used sensors or turbulence; RMS(measured − true) per channel."""
    chosen = [r for r in runs if r["info"].get("sensors", {}).get("active")
              or r["info"].get("atmosphere", {}).get("active")]
    if not chosen:
        return None
    rows = [[escape(r["label"]), r["plant"], _sensor_summary(r["info"].get("sensors", {})),
             r["info"].get("atmosphere_flown", "still air"), str(r["info"].get("seed", "—"))]
            + [_rms(r["df"], c) for c, _ in CHANNELS] for r in chosen]
    sec = Section("Sensors and atmosphere", order=60)
    sec.add(Table(["run", "plant", "sensors", "atmosphere flown", "seed"] + [f"RMS meas−true {lab}" for _, lab in CHANNELS],
                  rows, caption="Runs with a sensor model or turbulence: what each plant flew and how far the "
                                "controller's measurements were from the true state (the metrics judge the true state)."))
    fig = _alpha_figure(chosen)
    if fig is not None:
        sec.add(fig)
    return sec


def _alpha_figure(runs) -> Figure | None:
    """True and measured alpha and beta of the first run with active sensors, both plants."""
    first = next((r for r in runs if r["info"].get("sensors", {}).get("active") and not r["df"].empty), None)
    if first is None:
        return None
    same = [r for r in runs if r["label"] == first["label"] and not r["df"].empty]
    with matplotlib.rc_context(FONTS):
        fig = MplFigure(figsize=(10, 5))
        AggCanvas(fig)
        axes = fig.subplots(2, 1, sharex=True)
        for ax, col, lab in ((axes[0], "alpha_stab_deg", r"$\alpha$ (deg)"), (axes[1], "beta_deg", r"$\beta$ (deg)")):
            for r in same:
                c = PLANT_COLOR.get(r["plant"], "k")
                ax.plot(r["df"].t_s, r["df"][col], color=c, lw=1.2, label=f"{r['plant']} true")
                ax.plot(r["df"].t_s, r["df"][col + "_meas"], color=c, lw=0.7, alpha=0.6, ls=":",
                        label=f"{r['plant']} measured")
            ax.set_ylabel(lab)
            ax.grid(alpha=0.3)
        axes[0].legend(loc="best", ncol=2)
        axes[1].set_xlabel("time t (s)")
        axes[0].set_title(escape(first["label"]))
        fig.tight_layout()
    return Figure(png_b64(fig), f"True and measured (what the controller read) α and β, {escape(first['label'])}.",
                  alt="true and measured alpha and beta")
