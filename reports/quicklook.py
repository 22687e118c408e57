"""``vvroll plot``: a quick look at one or more run folders, without building a report.

One panel per signal, stacked over time; one series per run (labelled "label · plant"), the
commanded reference of P, alpha and beta dotted in the same colour. Signals are history.csv
columns or the short names of SIGNALS, at most MAX_SIGNALS panels.

Folders are read as the report reads them (reports.build.load_run): a damaged or foreign one is
refused in one line naming the file and what is wrong (PlotInputError, exit 2), as is a campaign
folder, an unknown signal or an image format matplotlib does not write. The image is written
whole (a temporary file beside it, renamed: a link at ``--out`` is replaced, not followed).
"""

from __future__ import annotations

import os
import tempfile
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
MAX_SIGNALS = 16  # panels of 1.9 in each: a figure a screen or a page can still show


class PlotInputError(ValueError):
    """A run folder or signal name that cannot be plotted (one line, exit 2)."""


def _read(run_dir: Path) -> tuple[str, pd.DataFrame]:
    from reports.build import ReportInputError, load_run
    if (run_dir / "campaign.json").exists() and not (run_dir / "run.json").exists():
        raise PlotInputError(f"{run_dir}: a campaign folder; plot draws run folders (`vvroll report {run_dir}` "
                             "draws a campaign)")
    try:
        run = load_run(run_dir)
    except ReportInputError as exc:
        raise PlotInputError(str(exc)) from None
    if run["df"].empty:
        raise PlotInputError(f"{run_dir / 'history.csv'}: no rows")
    info = run["info"]
    label = info.get("label") or info["scenario"]["name"]
    return f"{label} · {info['plant']}", run["df"]


def image_format(out: Path) -> str:
    """The format matplotlib writes for ``out``'s suffix; PlotInputError if it writes none."""
    from matplotlib.figure import Figure
    known = sorted(Figure().canvas.get_supported_filetypes())
    fmt = Path(out).suffix.lower().lstrip(".")
    if fmt not in known:
        got = f"unknown image format {Path(out).suffix!r}" if fmt else "no image format suffix"
        raise PlotInputError(f"--out {out}: {got}; expected one of .{', .'.join(known)}")
    if Path(out).is_dir():
        raise PlotInputError(f"--out {out}: is a folder; give an image file, e.g. {Path(out) / 'plot.png'}")
    return fmt


def resolve_signals(spec: str | None, columns) -> list[tuple[str, str, str | None]]:
    """[(column, axis label, reference column or None)] for a comma-separated signal list."""
    if spec is None:
        names = list(DEFAULT_SIGNALS)
    else:
        names = [n.strip() for n in spec.split(",")]
        if not any(names):
            raise PlotInputError("--signals: expected at least one signal name (leave --signals out for the "
                                 f"defaults {','.join(DEFAULT_SIGNALS)})")
        if not all(names):
            raise PlotInputError(f"--signals: an empty name in {spec!r} (names are separated by single commas)")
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
    if len(out) > MAX_SIGNALS:
        raise PlotInputError(f"--signals: {len(out):,} signals; at most {MAX_SIGNALS} panels (plot fewer at a time)")
    return out


def plot_runs(run_dirs, out: Path, signals: str | None = None) -> Path:
    """Draw the runs into ``out`` (PNG, or any format matplotlib knows by the suffix)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fmt = image_format(Path(out))
    if signals is not None and len(signals) > 100_000:
        raise PlotInputError(f"--signals: {len(signals):,} characters; not a list of signal names")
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
    fd, tmp = tempfile.mkstemp(dir=out.parent, prefix=f".{out.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as fh:
            fig.savefig(fh, dpi=110, format=fmt)
        os.chmod(tmp, 0o644)
        os.replace(tmp, out)
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise
    finally:
        plt.close(fig)
    return out
