"""Build the validation report from run folders (reads results; never runs physics).

Data model (plain dicts and tuples built here) -> Jinja2 template -> one self-contained
HTML file (figures as data: URIs), and a PDF of the same figures and tables made with
matplotlib's PDF backend. Figures use the Agg backend on explicit Figure objects.
Angles are wrapped before differencing (NASA 6-DoF check-case practice).
"""

from __future__ import annotations

import base64
import datetime as dt
import io
import json
import math
import platform
from pathlib import Path

import jinja2
import numpy as np
import pandas as pd
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.backends.backend_pdf import PdfPages
from matplotlib.figure import Figure

PLANT_STYLE = {"truth": {"color": "tab:blue", "ls": "-"}, "jsbsim": {"color": "tab:red", "ls": "--"}}
ABLATION_SUFFIX = "-no-limiter"


class ReportInputError(ValueError):
    """A folder given to the report is not a run folder."""


def load_run(path: Path) -> dict:
    run_json = path / "run.json"
    if not run_json.exists():
        raise ReportInputError(f"{path}: not a run folder (no run.json)")
    info = json.loads(run_json.read_text())
    hist = path / "history.csv"
    df = pd.read_csv(hist) if hist.exists() and hist.stat().st_size else pd.DataFrame()
    metrics = json.loads((path / "metrics.json").read_text()) if (path / "metrics.json").exists() else {}
    modes_csv = path / "modes.csv"
    modes = pd.read_csv(modes_csv) if modes_csv.exists() and modes_csv.stat().st_size else pd.DataFrame()
    return {"path": path, "info": info, "df": df, "modes": modes, "metrics": metrics,
            "scenario": info["scenario"]["name"], "plant": info["plant"]}


def _png(fig: Figure) -> str:
    buf = io.BytesIO()
    FigureCanvasAgg(fig)
    fig.savefig(buf, format="png", dpi=90, metadata={"Software": None})
    return base64.b64encode(buf.getvalue()).decode("ascii")


def _overlay(runs: list[dict], panels: list[tuple], title: str) -> Figure:
    """panels: (ylabel, [(column, label, own_style?)], hlines)."""
    fig = Figure(figsize=(10, 2.3 * len(panels)))
    axes = fig.subplots(len(panels), 1, sharex=True, squeeze=False)[:, 0]
    for ax, (ylabel, columns, hlines) in zip(axes, panels):
        for run in runs:
            df, st = run["df"], PLANT_STYLE.get(run["plant"], {})
            if df.empty:
                continue
            for j, (col, label) in enumerate(columns):
                style = dict(st) if j == 0 else {"color": st.get("color"), "ls": [":", "-.", (0, (1, 3))][(j - 1) % 3],
                                                  "alpha": 0.8}
                ax.plot(df.t_s, df[col], lw=1.2, label=f"{label} ({run['plant']})", **style)
        for h in hlines:
            ax.axhline(h, color="k", lw=0.8, ls="--")
        ax.set_ylabel(ylabel)
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7, loc="best", ncol=2)
    axes[-1].set_xlabel("time t (s)")
    axes[0].set_title(title)
    fig.tight_layout()
    return fig


def _diff_series(a: pd.DataFrame, b: pd.DataFrame, col: str) -> tuple[np.ndarray, np.ndarray]:
    n = min(len(a), len(b))
    t = a.t_s.values[:n]
    d = b[col].values[:n] - a[col].values[:n]
    if col.endswith("_deg") and col.startswith("phi"):
        d = (d + 180.0) % 360.0 - 180.0
    return t, d


DIFF_CHANNELS = [("phi_deg", "bank phi (deg)"), ("p_stab_rad_s", "P stab (rad/s)"), ("q_rad_s", "Q (rad/s)"),
                 ("r_stab_rad_s", "R stab (rad/s)"), ("alpha_stab_deg", "alpha stab (deg)"), ("beta_deg", "beta (deg)")]


def _difference_figure(truth: dict, jsb: dict, name: str) -> Figure:
    fig = Figure(figsize=(10, 6))
    axes = fig.subplots(3, 2, sharex=True).ravel()
    for ax, (col, label) in zip(axes, DIFF_CHANNELS):
        t, d = _diff_series(truth["df"], jsb["df"], col)
        ax.plot(t, d, color="k", lw=1.0)
        ax.set_ylabel(label, fontsize=8)
        ax.grid(True, alpha=0.3)
    for ax in axes[-2:]:
        ax.set_xlabel("time t (s)")
    fig.suptitle(f"{name}: JSBSim − truth (angles wrapped)")
    fig.tight_layout()
    return fig


def _agreement(truth: dict, jsb: dict) -> list[tuple]:
    rows = []
    for col, label in DIFF_CHANNELS:
        t, d = _diff_series(truth["df"], jsb["df"], col)
        if len(d) == 0:
            continue
        i = int(np.argmax(np.abs(d)))
        rows.append((label, f"{math.sqrt(float(np.mean(d * d))):.4g}", f"{abs(d[i]):.4g}", f"{t[i]:.2f}"))
    return rows


def _scenario_figures(name: str, runs: list[dict]) -> list[tuple[str, Figure]]:
    kind = runs[0]["info"]["scenario"].get("claims")
    rates = ("surface rate (rad/s)", [("de_rate_rad_s", "de rate"), ("da_rate_rad_s", "da rate"),
                                      ("dr_rate_rad_s", "dr rate")], [1.0, -1.0])
    eps = ("LP relaxation eps", [("eps_p", "eps_P (rad/s)"), ("eps_alpha", "eps_alpha (rad)"),
                                 ("eps_beta", "eps_beta (rad)")], [])
    figs = []
    if kind == "roll" or kind is None:
        figs.append(("Fig. 2: roll-rate tracking: pilot, prefiltered, LP-relaxed reference and P", _overlay(runs, [
            ("P stab (rad/s)", [("p_stab_rad_s", "P"), ("p_pilot_rad_s", "pilot"), ("p_prefilt_rad_s", "prefiltered"),
                                ("p_ref_rad_s", "relaxed ref")], [])], f"{name}: roll rate")))
        figs.append(("Fig. 3: alpha and beta", _overlay(runs, [
            ("alpha stab (deg)", [("alpha_stab_deg", "alpha"), ("alpha_ref_deg", "ref")], []),
            ("beta (deg)", [("beta_deg", "beta"), ("beta_ref_deg", "ref")], [])], f"{name}: aerodynamic angles")))
        figs.append(("Fig. 4: bank angle", _overlay(runs, [("phi stab (deg)", [("phi_deg", "phi")], [72.0, -72.0])],
                                                       f"{name}: bank angle")))
        figs.append(("Fig. 5: pitch and yaw rates", _overlay(runs, [
            ("Q (rad/s)", [("q_rad_s", "Q")], []), ("R stab (rad/s)", [("r_stab_rad_s", "R")], [])],
            f"{name}: angular rates")))
    else:
        axis = "alpha" if kind == "alpha_pulse" else "beta"
        col = "alpha_stab_deg" if axis == "alpha" else "beta_deg"
        figs.append((f"{axis} command tracking vs the handling-qualities model", _overlay(runs, [
            (f"{axis} (deg)", [(col, axis), (f"{axis}_pilot_deg", "pilot"), (f"{axis}_hq_deg", "HQ model"),
                               (f"{axis}_ref_deg", "relaxed ref")], []),
            ("off-axis (deg)", [("beta_deg" if axis == "alpha" else "alpha_stab_deg", "off-axis angle")], [])],
            f"{name}: {axis} tracking")))
        figs.append(("angular rates", _overlay(runs, [
            ("P stab (rad/s)", [("p_stab_rad_s", "P")], []), ("R stab (rad/s)", [("r_stab_rad_s", "R")], []),
            ("Q (rad/s)", [("q_rad_s", "Q")], [])], f"{name}: angular rates")))
    figs.append(("surface deflection rates with the +/-1 rad/s limit; LP relaxation", _overlay(runs, [rates, eps],
                                                                                            f"{name}: rates and LP")))
    with_modes = [{**r, "df": r["modes"]} for r in runs if not r["modes"].empty]
    if with_modes:
        damping_min = [c["threshold"] for r in runs for c in r["metrics"].get("claims", [])
                       if c["claim_id"] == "closed_loop_damped"][:1]
        figs.append(("frozen-time closed loop every 0.1 s (the law around the reduced model of the aircraft as "
                     "damaged): least damping ratio and largest pole real part", _overlay(with_modes, [
                         ("least damping ratio (-)", [("min_damping", "zeta min")], damping_min),
                         ("max Re(s) (1/s)", [("max_real_s_1_s", "max Re s")], [0.0])],
                         f"{name}: frozen-time closed-loop poles")))
    by_plant = {r["plant"]: r for r in runs}
    if "truth" in by_plant and "jsbsim" in by_plant:
        figs.append(("difference plots, JSBSim − truth", _difference_figure(by_plant["truth"], by_plant["jsbsim"], name)))
    return figs


def _fmt(v, spec=".4g") -> str:
    try:
        return format(float(v), spec)
    except (TypeError, ValueError):
        return str(v)


GROUP_ORDER = ("paper", "beyond the paper", "custom")


def _group(runs_by_plant: dict) -> str:
    """The scenario's group as recorded in its run.json ("custom" for runs made before groups)."""
    run = next(iter(runs_by_plant.values()))
    return run["info"]["scenario"].get("group", "custom")


def _flatten_settings(tree: dict, prefix: str = "") -> list[tuple[str, str]]:
    """Nested settings -> ("weights.q_alpha", "5000.0") rows, one per field, in field order."""
    rows = []
    for key, value in tree.items():
        if isinstance(value, dict):
            rows += _flatten_settings(value, f"{prefix}{key}.")
        else:
            rows.append((f"{prefix}{key}", value if isinstance(value, str) else json.dumps(value)))
    return rows


def build_report(run_dirs: list[Path], out_dir: Path, generated: str | None = None) -> tuple[Path, Path]:
    """Write report.html and report.pdf into out_dir; return their paths."""
    if not run_dirs:
        raise ReportInputError("no run folders given")
    runs = [load_run(Path(p)) for p in run_dirs]
    out_dir.mkdir(parents=True, exist_ok=True)
    generated = generated or dt.datetime.now().strftime("%Y-%m-%d %H:%M")
    plants = sorted({r["plant"] for r in runs}, key=lambda p: ["truth", "jsbsim"].index(p) if p in ("truth", "jsbsim") else 9)
    first = runs[0]["info"]
    provenance = []  # as recorded by the runs; several values mean the runs came from different set-ups
    for label, key in [("vvroll", "vvroll"), ("git commit", "git_commit"), ("jsbsim", "jsbsim"), ("cvxpy", "cvxpy"),
                       ("numpy", "numpy"), ("machine (runs)", "machine")]:
        seen = sorted({str(r["info"].get("versions", {}).get(key, "unknown")) for r in runs})
        provenance.append((label, seen[0] if len(seen) == 1 else "MIXED: " + " | ".join(seen)))
    provenance.append(("report built on", f"{platform.machine()}, {platform.system()}, python {platform.python_version()}"))

    run_rows = [{"scenario": r["scenario"], "plant": r["plant"], "status": r["info"].get("status"),
                 "message": r["info"].get("message", r["info"].get("status")),
                 "wall": _fmt(r["info"].get("wall_s", float("nan")), ".2f"), "source": r["info"]["scenario"]["source"],
                 "sha": r["info"].get("scenario_sha256", "")[:12]}
                for r in runs]

    verdicts = []
    scen_names = []
    for r in runs:
        if r["scenario"] not in scen_names:
            scen_names.append(r["scenario"])
    for name in scen_names:
        if name.endswith(ABLATION_SUFFIX):
            continue  # judged by one claim below: without the limiter the rate bound must break
        group = {r["plant"]: r for r in runs if r["scenario"] == name}
        ids = []
        for r in group.values():
            for c in r["metrics"].get("claims", []):
                if c["claim_id"] not in [i["claim_id"] for i in ids]:
                    ids.append(c)
        for c in ids:
            cells = []
            for p in plants:
                found = next((x for x in group.get(p, {"metrics": {}})["metrics"].get("claims", [])
                              if x["claim_id"] == c["claim_id"]), None) if p in group else None
                if found is None:
                    cells.append({"value": "—", "verdict": "not run", "css": "warn"})
                else:
                    status = group[p]["info"].get("status")
                    verdict = found.get("verdict") or ("PASS" if found["passed"] else "FAIL")
                    css = "pass" if found["passed"] else ("warn" if verdict == "NOT EVALUATED" else "fail")
                    verdict += "" if status == "completed" else f" ({status})"
                    cells.append({"value": _fmt(found["value"]), "verdict": verdict, "css": css})
            verdicts.append({"group": _group(group), "scenario": name, "claim_id": c["claim_id"], "figure": c["figure"],
                             "description": c["description"], "cells": cells, "op": c["op"],
                             "threshold": c["threshold"], "unit": c["unit"]})
    # the ablation claim: the limiter must matter
    ablations = [r for r in runs if r["scenario"].endswith(ABLATION_SUFFIX)]
    if ablations:
        cells = []
        for p in plants:
            r = next((a for a in ablations if a["plant"] == p), None)
            if r is None or r["df"].empty:
                cells.append({"value": "—", "verdict": "not run", "css": "warn"})
                continue
            peak = float(np.max(np.abs(r["df"][["de_rate_rad_s", "da_rate_rad_s", "dr_rate_rad_s"]].values)))
            cells.append({"value": _fmt(peak), "verdict": "PASS" if peak >= 1.0 else "FAIL",
                          "css": "pass" if peak >= 1.0 else "fail"})
        verdicts.append({"group": _group({"": ablations[0]}), "scenario": ablations[0]["scenario"],
                         "claim_id": "limiter_matters", "figure": "Fig. 6",
                         "description": "same roll without the limiter exceeds 1 rad/s somewhere", "cells": cells,
                         "op": ">=", "threshold": 1.0, "unit": "rad/s"})
    verdicts.sort(key=lambda v: GROUP_ORDER.index(v["group"]) if v["group"] in GROUP_ORDER else len(GROUP_ORDER))

    trim_rows = []
    trim_by_plant = {r["plant"]: r["info"] for r in runs if not r["scenario"].endswith(ABLATION_SUFFIX)}
    keys = [("altitude (ft)", lambda i: i["trim"]["condition"]["altitude_ft"]),
            ("Mach", lambda i: i["trim"]["condition"]["mach"]),
            ("bank phi_stab (deg)", lambda i: math.degrees(i["initial_state"]["phi_stab_rad"])),
            ("alpha body at trim (deg)", lambda i: math.degrees(i["trim"]["alpha_body_rad"])),
            ("beta0 (deg)", lambda i: math.degrees(i["initial_state"]["beta_rad"])),
            ("elevator (deg)", lambda i: math.degrees(i["initial_state"]["elevator_rad"])),
            ("aileron (deg)", lambda i: math.degrees(i["initial_state"]["aileron_rad"])),
            ("rudder (deg)", lambda i: math.degrees(i["initial_state"]["rudder_rad"])),
            ("Q0 (rad/s)", lambda i: i["initial_state"]["q_stab_rad_s"]),
            ("R0 (rad/s)", lambda i: i["initial_state"]["r_stab_rad_s"]),
            ("load factor (g)", lambda i: i["initial_state"]["nz_g"]),
            ("qbar (psf)", lambda i: i["trim"]["qbar_psf"]),
            ("throttle command", lambda i: i["trim"]["throttle_cmd_norm"])]
    for label, fn in keys:
        trim_rows.append([label] + [_fmt(fn(trim_by_plant[p]), ".5g") if p in trim_by_plant else "—" for p in plants])

    ds = first["derivatives"]
    derivatives = [(k, _fmt(v, ".6g"), ds["units"].get(k, "")) for k, v in sorted(ds["derivatives"].items())]
    cs = first["controller_settings"]
    settings = _flatten_settings(cs)
    base = dict(settings)
    settings_note = f"as flown in {runs[0]['scenario']} on {runs[0]['plant']}"
    differing = []
    for r in runs[1:]:
        changed = [f"{k} = {v}" for k, v in _flatten_settings(r["info"]["controller_settings"]) if base.get(k) != v]
        if changed:
            differing.append(f"{r['scenario']} on {r['plant']}: " + ", ".join(changed))

    scenarios, scenario_figs = [], []
    for name in scen_names:
        group = [r for r in runs if r["scenario"] == name]
        figs = _scenario_figures(name, group)
        by_plant = {r["plant"]: r for r in group}
        agreement = _agreement(by_plant["truth"], by_plant["jsbsim"]) \
            if {"truth", "jsbsim"} <= set(by_plant) and not any(r["df"].empty for r in group) else []
        scenarios.append({"name": name, "description": group[0]["info"]["scenario"].get("description", ""),
                          "figures": [{"caption": c, "png": _png(f)} for c, f in figs], "agreement": agreement})
        scenario_figs.append(figs)

    ablation_rows = []
    roll_name = next((n for n in scen_names if n + ABLATION_SUFFIX in scen_names), None)
    for r in runs:
        if roll_name and r["scenario"] in (roll_name, roll_name + ABLATION_SUFFIX) and not r["df"].empty:
            peaks = [_fmt(np.max(np.abs(r["df"][c].values)), ".3f") for c in ("de_rate_rad_s", "da_rate_rad_s", "dr_rate_rad_s")]
            ablation_rows.append([r["plant"], "off" if r["scenario"].endswith(ABLATION_SUFFIX) else "on", *peaks])
    timing = []
    for r in runs:
        tm = r["metrics"].get("summary", {}).get("controller_ms", {})
        for stage, st in tm.items():
            timing.append([r["scenario"], r["plant"], stage, _fmt(st["median"], ".3f"), _fmt(st["p95"], ".3f"),
                           _fmt(st["max"], ".3f")])

    pdf_path = out_dir / "report.pdf"
    with PdfPages(pdf_path, metadata={"CreationDate": None, "ModDate": None, "Creator": "vvroll"}) as pdf:
        def tables(title, header, rows, colors=None, note=""):
            for fig in _table_pages(title, header, rows, colors, note):
                pdf.savefig(fig)

        tables("vvroll validation report", ["provenance", ""], [list(p) for p in provenance],
               note=f"Generated: {generated}")
        tables("Runs", ["scenario", "plant", "status", "wall time (s)", "scenario SHA-256"],
               [[r["scenario"], r["plant"], r["message"], r["wall"], r["sha"]] for r in run_rows])
        tables("Verdict summary", ["group", "scenario", "claim", "figure"] +
               [f"{p}: {h}" for p in plants for h in ("measured", "verdict")] + ["threshold"],
               [[v["group"], v["scenario"], v["claim_id"], v["figure"]] +
                [x for c in v["cells"] for x in (c["value"], c["verdict"])] + [f"{v['op']} {v['threshold']} {v['unit']}"]
                for v in verdicts],
               [[""] * 4 + [x for c in v["cells"] for x in ("", c["css"])] + [""] for v in verdicts])
        tables("Flight condition and trim", ["quantity"] + plants, [list(r) for r in trim_rows])
        tables("Derivative set (extracted from JSBSim at the trim point)", ["derivative", "value", "unit"],
               [list(d) for d in derivatives])
        tables("Controller settings", ["setting", "value"], [list(x) for x in settings] +
               [["differs in", d] for d in differing], note=settings_note)
        for sc, figs in zip(scenarios, scenario_figs):
            for _, f in figs:
                pdf.savefig(f)
            if sc["agreement"]:
                tables(f"{sc['name']}: plant agreement (JSBSim - truth)",
                       ["channel", "RMS difference", "max |difference|", "time of max (s)"],
                       [list(a) for a in sc["agreement"]])
        if ablation_rows:
            tables("Limiter ablation: peak surface rates (rad/s)", ["plant", "limiter", "elevator", "aileron", "rudder"],
                   ablation_rows)
        if timing:
            tables("Controller timing per step (wall ms)", ["scenario", "plant", "stage", "median", "p95", "max"], timing)

    env = jinja2.Environment(loader=jinja2.PackageLoader("reports", "templates"), autoescape=True)
    html = env.get_template("report.html").render(
        generated=generated, provenance=provenance, runs=run_rows, plants=plants, verdicts=verdicts,
        trim_rows=trim_rows, derivatives=derivatives, settings=settings, settings_note=settings_note,
        settings_differ=differing, scenarios=scenarios,
        ablation=ablation_rows, timing=timing)
    html_path = out_dir / "report.html"
    html_path.write_text(html, encoding="utf-8")
    return html_path, pdf_path


CELL_COLORS = {"pass": "#d9f2d9", "fail": "#f8d0d0", "warn": "#fff2cc", "": "white"}
ROWS_PER_PAGE = 32


def _table_pages(title: str, header: list[str], rows: list[list[str]], colors=None, note: str = "") -> list[Figure]:
    """A table on A4-landscape pages (ROWS_PER_PAGE rows each); colors: per-cell css class."""
    pages = []
    chunks = [rows[i:i + ROWS_PER_PAGE] for i in range(0, len(rows), ROWS_PER_PAGE)] or [[]]
    for n, chunk in enumerate(chunks):
        fig = Figure(figsize=(11.7, 8.3))
        FigureCanvasAgg(fig)
        fig.text(0.04, 0.96, title + (f" ({n + 1}/{len(chunks)})" if len(chunks) > 1 else ""), fontsize=14,
                 weight="bold", va="top")
        if note:
            fig.text(0.04, 0.92, note, fontsize=9, va="top")
        ax = fig.add_axes((0.04, 0.04, 0.92, 0.85))
        ax.axis("off")
        if chunk:
            base = n * ROWS_PER_PAGE
            cell_colours = [[CELL_COLORS.get(c, "white") for c in colors[base + i]] for i in range(len(chunk))] \
                if colors else None
            table = ax.table(cellText=[[str(v) for v in row] for row in chunk], colLabels=header,
                             cellColours=cell_colours, loc="upper left", cellLoc="left")
            table.auto_set_font_size(False)
            table.set_fontsize(7)
            table.auto_set_column_width(list(range(len(header))))
            for (r, _), cell in table.get_celld().items():
                cell.set_height(0.026)
                if r == 0:
                    cell.set_text_props(weight="bold")
                    cell.set_facecolor("#eeeeee")
        pages.append(fig)
    return pages
