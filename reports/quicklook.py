"""``vvroll plot``: a quick look at one or more run folders, without building a report.

One panel per signal, stacked over time; one series per run (labelled "label · plant"), the
commanded reference of P, alpha and beta dotted in the same colour. Signals are history.csv
columns or the short names of SIGNALS.
"""

from __future__ import annotations

import json
from pathlib import Path

import pandas as pd

from reports.plots import drop_spent_layout, escape

# short name -> (history.csv column, axis label, reference column drawn dotted or None)
SIGNALS = {
    "phi": ("phi_deg", "φ (deg)", None),
    "theta": ("theta_deg", "θ (deg)", None),
    "p": ("p_stab_rad_s", "P (rad/s)", "p_ref_rad_s"),
    "q": ("q_rad_s", "Q (rad/s)", None),
    "r": ("r_stab_rad_s", "R (rad/s)", None),
    "alpha": ("alpha_stab_deg", "α_stab (deg)", "alpha_hq_deg"),
    "beta": ("beta_deg", "β (deg)", "beta_hq_deg"),
    "nz": ("nz_g", "nz (g)", None),
    "de": ("de_deg", "δe (deg)", None),
    "da": ("da_deg", "δa (deg)", None),
    "dr": ("dr_deg", "δr (deg)", None),
    "mach": ("mach", "Mach", None),
}
DEFAULT_SIGNALS = ("phi", "p", "alpha", "beta", "de", "da", "dr")


class PlotInputError(ValueError):
    """A run folder or signal name that cannot be plotted (one line, exit 2)."""


def _read(run_dir: Path) -> tuple[str, pd.DataFrame]:
    info_path, hist = run_dir / "run.json", run_dir / "history.csv"
    if not info_path.exists() or not hist.exists():
        raise PlotInputError(f"{run_dir}: not a run folder (needs run.json and history.csv)")
    info = json.loads(info_path.read_text())
    label = info.get("label") or info.get("scenario", {}).get("name", run_dir.name)
    df = pd.read_csv(hist)
    if df.empty:
        raise PlotInputError(f"{run_dir}: history.csv has no rows")
    return f"{label} · {info.get('plant', '?')}", df


def resolve_signals(spec: str | None, columns) -> list[tuple[str, str, str | None]]:
    """[(column, axis label, reference column or None)] for a comma-separated signal list."""
    names = [n.strip() for n in spec.split(",")] if spec else list(DEFAULT_SIGNALS)
    out = []
    for n in names:
        if n in SIGNALS:
            out.append(SIGNALS[n])
        elif n in columns:
            out.append((n, n, None))
        else:
            raise PlotInputError(f"--signals: unknown signal {n!r}; expected one of {', '.join(SIGNALS)} "
                                 "or a history.csv column")
    if not out:
        raise PlotInputError("--signals: expected at least one signal")
    return out


def plot_runs(run_dirs, out: Path, signals: str | None = None) -> Path:
    """Draw the runs into ``out`` (PNG, or any format matplotlib knows by the suffix)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    runs = [_read(Path(d)) for d in run_dirs]
    sigs = resolve_signals(signals, runs[0][1].columns)
    fig, axes = plt.subplots(len(sigs), 1, sharex=True, figsize=(9, 1.9 * len(sigs) + 0.6), squeeze=False)
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    styles = ["-", "--", "-.", ":"]
    for i, (label, df) in enumerate(runs):
        color, style = colors[i % len(colors)], styles[(i // len(colors)) % len(styles)]
        for ax, (col, _, ref) in zip(axes[:, 0], sigs):
            if col not in df:
                continue
            ax.plot(df.t_s, df[col], style, color=color, lw=1.4, label=escape(label))
            if ref and ref in df:
                ax.plot(df.t_s, df[ref], ":", color=color, lw=1.0,
                        label=escape(f"{label}: command") if len(runs) == 1 else None)
    for ax, (_, axis_label, _) in zip(axes[:, 0], sigs):
        ax.set_ylabel(axis_label)
        ax.grid(alpha=0.3)
    axes[0, 0].legend(fontsize=8, loc="best")
    axes[-1, 0].set_xlabel("t (s)")
    fig.tight_layout()
    drop_spent_layout(fig)
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out
