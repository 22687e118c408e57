"""Report section: the aircraft each run flew ([plant], run.json "plant_config") and the
actuators' hardware rate limits (history ``*_rate_limited``). Reads run folders only.

Time on the rate limit: number of 10-ms steps flagged times the step. Peak actual rate: the
largest deflection change over one step divided by the step (deg/s), what the hardware delivered,
against the ``*_rate_rad_s`` columns, which are the lag's demand.
"""

from __future__ import annotations

import numpy as np

from reports.document import FAIL, INFO, Cell, Section, Table, constant_columns_folded
from reports.sections import section_builder

SURFACES = (("de", "elevator"), ("da", "aileron"), ("dr", "rudder"))
ABLATION_SUFFIX = "-no-limiter"
DEFAULT_WEIGHT_LB = 20630.0


def _dt(run: dict) -> float:
    return float(run["info"].get("dt_s", 0.01))


def plant_options(info: dict) -> dict:
    """The options a run flew with, as display text (older runs: not recorded)."""
    cfg = info.get("plant_config")
    if cfg is None:
        return {"control power": "not recorded", "derivatives from": "not recorded", "M_alpha": "not recorded",
                "airframe": "not recorded", "rate limits": "not recorded"}
    act = cfg.get("actuators", {})
    d_trim = info.get("derivative_trim", {})
    if cfg.get("trim") == "paper-weighted":
        w = (d_trim.get("config") or {}).get("gross_weight_lb")
        source = f"paper's level trim, α 6°, {w:.0f} lb" if w else "paper's level trim"
    else:
        source = "the flown turn"
    airframe = []
    if cfg.get("gross_weight_lb") is not None:
        airframe.append(f"{cfg['gross_weight_lb']:.0f} lb")
    if cfg.get("cg_x_shift_in"):
        airframe.append(f"CG {cfg['cg_x_shift_in']:+.1f} in")
    if any(v != 1.0 for v in cfg.get("inertia_scale", [1.0, 1.0, 1.0])):
        airframe.append("I×" + "/".join(f"{v:g}" for v in cfg["inertia_scale"]))
    airframe += [f"{k}×{v:g}" for k, v in sorted(cfg.get("aero_scale", {}).items()) if v != 1.0]
    limits = "/".join(f"{v:g}" for v in act.get("rate_limits_deg_s", [])) + " °/s" \
        if act.get("rate_limits_on", False) else "off"
    return {"control power": cfg.get("control_power", "stock"), "derivatives from": source,
            "M_alpha": cfg.get("pitch_stiffness", "secant"), "airframe": ", ".join(airframe) or "default",
            "rate limits": limits}


def rate_limit_summary(run: dict) -> dict:
    """Seconds on the hardware rate limit and peak delivered rate (deg/s), per surface."""
    df, dt = run["df"], _dt(run)
    out = {}
    for col, name in SURFACES:
        flag = f"{col}_rate_limited"
        on_s = float(df[flag].sum()) * dt if flag in df else float("nan")
        defl = df[f"{col}_deg"].values if f"{col}_deg" in df else np.array([])
        peak = float(np.max(np.abs(np.diff(defl))) / dt) if defl.size > 1 else float("nan")
        out[name] = (on_s, peak)
    return out


def _p_tracking_rms(run: dict, t_end_s: float = 3.0) -> float:
    df = run["df"]
    if not {"p_stab_rad_s", "p_ref_rad_s", "t_s"} <= set(df):
        return float("nan")
    sel = df.t_s <= t_end_s
    return float(np.sqrt(np.mean((df.p_stab_rad_s[sel] - df.p_ref_rad_s[sel]) ** 2)))


@section_builder(order=30)
def plant_section(runs: list[dict]) -> Section | None:
    if not runs:
        return None
    rows = []
    for r in runs:
        opts = plant_options(r["info"])
        rl = rate_limit_summary(r)
        cells = [r.get("label", r["scenario"]), r["plant"], *opts.values()]
        for name in ("elevator", "aileron", "rudder"):
            on_s, peak = rl[name]
            txt = "–" if np.isnan(on_s) else f"{on_s:.2f} s / {peak:.0f}"
            cells.append(Cell(txt, FAIL if on_s and on_s > 0 else INFO, num=True))
        rows.append(cells)
    blocks = [
        "Which aircraft each run flew (scenario [plant], run.json plant_config; aircraft/config.py) and how long "
        "each surface sat on its hardware rate limit. The controller's design model is the paper's in every run "
        "(τ = 0.05 s, no rate limit); the plants' actuators carry the limits shown.",
        Table(["run", "plant", "control power", "derivatives from", "M_α", "airframe", "rate limits (e/a/r)",
               "elevator: on limit / peak °/s", "aileron", "rudder"], rows,
              caption="Plant options and time on the hardware rate limits"),
    ]
    blocks[-1].printed = constant_columns_folded(blocks[-1])
    by_key = {(r["scenario"], r["plant"]): r for r in runs}
    ablation = []
    for (name, plant), r in sorted(by_key.items()):
        if not name.endswith(ABLATION_SUFFIX):
            continue
        base = by_key.get((name[: -len(ABLATION_SUFFIX)], plant))
        on_a = rate_limit_summary(r)["aileron"][0]
        line = (f"{name} on {plant}: aileron on its rate limit {on_a:.2f} s; P tracking RMS over 0–3 s "
                f"{_p_tracking_rms(r):.3f} rad/s")
        if base is not None:
            line += f" against {_p_tracking_rms(base):.3f} with the limiter"
        ablation.append(line + f"; status {r['metrics'].get('status', r['info'].get('status', '?'))}.")
    if ablation:
        blocks.append("Without the LP limiter the hardware limits, not the law, bound the surface rates:")
        blocks.append(" ".join(ablation))
    return Section("Plant configuration and actuator rate limits", blocks)

