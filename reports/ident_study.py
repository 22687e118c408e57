"""Tables of the identification study (issue 24; docs/identification.md), from run folders only.

    python -m reports.ident_study DIR     # every run folder under DIR (python -m harness.ident_study DIR flies them)

A run is classified by its run.json: the failure (surface, fraction left), failure_knowledge and estimator,
the noise (clean: no sensors and still air; else the turbulence severity), the plant and the seed. Per
(failure, noise, mode, plant), over its seeds: paper claims passed (mean, min-max), least damping (the
minimum over seeds of modes.csv's least damping ratio), per key derivative the time after the failure from
which the estimate itself, and the law's value, stay within 10 % of the intact value around the plant's
(median, and how many seeds within 1.5 s), and the rudder's travel over the last 1.5 s of the run (deg,
max - min: does the law still drive a dead rudder). Then per seed: identified against never and against the lower
of never and the oracle (switch), paper claims; then every identified run below never: the claims it loses, with
never's and the oracle's values. Last, for the half elevator's noise-free runs, alpha_tracks_hq_model's RMS split by
window into the LP's part (eps_alpha = alpha_ref - alpha_HQ, the relaxation of the pilot's command) and the LQ's
(alpha - alpha_ref), with the steps the elevator is commanded at the rate bound (``alpha_parts``).
"""

from __future__ import annotations

import json
import math
import sys
from collections import defaultdict
from pathlib import Path

import numpy as np
import pandas as pd

from reports.identification import convergence_time_s, read_identification

KEY = {"rudder": ("c_n_dr", "c_l_dr", "c_n_beta"), "elevator": ("c_m_de", "c_z_de")}
WITHIN_S = 1.5


def classify(info: dict) -> dict:
    sc = info["scenario"]
    f = sc["failures"][0]
    ctl = sc["controller"]
    atm = sc.get("atmosphere", {})
    noisy = bool(info.get("sensors", {}).get("active")) or atm.get("turbulence", "none") != "none"
    sev = {3: "light", 4: "moderate", 6: "severe"}.get(atm.get("severity"), str(atm.get("severity")))
    mode = ctl["failure_knowledge"]
    if mode == "identified":
        mode += f" ({ctl.get('estimator', 'least_squares')})"
    return {"surface": f["surface"], "fraction": f["fraction"], "t_fail": f["t_s"], "mode": mode,
            "noise": sev if noisy else "clean", "plant": info["plant"], "seed": info.get("seed", 0)}


def run_row(d: Path) -> dict:
    info = json.loads((d / "run.json").read_text())
    row = classify(info)
    m = json.loads((d / "metrics.json").read_text())
    paper = [c for c in m.get("claims", []) if c.get("figure") != "analysis"]
    modes = pd.read_csv(d / "modes.csv")
    alpha = row["surface"] == "elevator" and row["noise"] == "clean"
    h = pd.read_csv(d / "history.csv", usecols=["t_s", "dr_deg"] + (list(ALPHA_COLUMNS) if alpha else []))
    late = h[h.t_s >= h.t_s.iloc[-1] - 1.5]
    if alpha:
        row["alpha_parts"] = alpha_parts(h)
    row.update(status=info.get("status"), claims=sum(bool(c["passed"]) for c in paper), of=len(paper),
               passed={c["claim_id"]: bool(c["passed"]) for c in paper},
               values={c["claim_id"]: c["value"] for c in paper},
               damping=float(np.nanmin(modes.min_damping.values)) if len(modes) else math.nan,
               dr_travel_deg=float(late.dr_deg.max() - late.dr_deg.min()))
    ident = read_identification(d)
    for n in KEY[row["surface"]]:
        row[n] = ((convergence_time_s(ident, n, row["t_fail"], column=n), convergence_time_s(ident, n, row["t_fail"]))
                  if ident is not None else (math.nan, math.nan))
    return row


ALPHA_COLUMNS = ("alpha_stab_deg", "alpha_hq_deg", "alpha_ref_deg", "de_rate_rad_s")
#: alpha_parts' windows (s, [start, end)); the last one runs to the end
ALPHA_WINDOWS_S = ((0.0, 0.5), (1.0, 1.5), (1.5, 2.0), (2.0, 2.5), (2.5, 3.0), (3.0, math.inf))
RATE_BOUND_RAD_S = 0.98  # a step "at the rate bound": commanded |elevator rate| above this (the LP's bound 1 rad/s)


def alpha_parts(h: pd.DataFrame) -> dict:
    """alpha_tracks_hq_model (RMS of alpha_stab - alpha_HQ over every row, deg) and per window of ALPHA_WINDOWS_S
    the RMS of the error, of the LP's part (alpha_ref - alpha_HQ: eps_alpha, the pilot's command relaxed) and of the
    LQ's (alpha_stab - alpha_ref), deg, and the steps whose commanded elevator rate is at the bound."""
    t = h.t_s.to_numpy()
    err = (h.alpha_stab_deg - h.alpha_hq_deg).to_numpy()
    lp = (h.alpha_ref_deg - h.alpha_hq_deg).to_numpy()
    lq = (h.alpha_stab_deg - h.alpha_ref_deg).to_numpy()
    rms = lambda x: float(np.sqrt(np.mean(np.square(x)))) if len(x) else math.nan
    out = {"rms_deg": rms(err), "windows": []}
    for a, b in ALPHA_WINDOWS_S:
        m = (t >= a - 1e-9) & (t < b - 1e-9)
        out["windows"].append({"t0_s": a, "t1_s": b, "err_deg": rms(err[m]), "lp_deg": rms(lp[m]), "lq_deg": rms(lq[m]),
                               "at_rate_bound": int(np.sum(np.abs(h.de_rate_rad_s.to_numpy()[m]) > RATE_BOUND_RAD_S)),
                               "steps": int(np.sum(m))})
    return out


def alpha_table(rows: list[dict]) -> str:
    """The half elevator's noise-free runs: alpha_parts per run (error / LP's part / LQ's part per window)."""
    runs = [r for r in rows if "alpha_parts" in r]
    if not runs:
        return ""
    heads = [f"{a:g}–{b:g} s" if math.isfinite(b) else f"{a:g} s–end" for a, b in ALPHA_WINDOWS_S]
    out = ["", "| half elevator, noise-free | plant | α RMS (°) | " + " | ".join(heads)
           + " | 2–2.5 s: steps at the rate bound |", "|" + "---|" * (4 + len(heads))]
    for r in sorted(runs, key=lambda r: (r["plant"], r["mode"])):
        ap = r["alpha_parts"]
        cells = [f"{w['err_deg']:.3f} / {w['lp_deg']:.3f} / {w['lq_deg']:.3f}" for w in ap["windows"]]
        pulse_end = next(w for w in ap["windows"] if w["t0_s"] == 2.0)
        out.append(f"| {r['mode']} | {r['plant']} | {ap['rms_deg']:.3f} | " + " | ".join(cells)
                   + f" | {pulse_end['at_rate_bound']} of {pulse_end['steps']} |")
    return "\n".join(out)


def failure_label(surface: str, fraction: float) -> str:
    return f"{surface} {'lost' if fraction == 0 else f'{100 * (1 - fraction):.0f} % lost'}"


def _conv_cell(values) -> str:
    v = np.array([x for x in values], dtype=float)
    if np.all(np.isnan(v)):
        return "—"
    ok = int(np.sum(v <= WITHIN_S + 1e-9))
    med = np.nanmedian(np.where(np.isnan(v), np.inf, v))
    return f"{'never' if math.isinf(med) else f'{med:.2f}'} ({ok}/{len(v)})"


def tables(rows: list[dict]) -> str:
    groups = defaultdict(list)
    for r in rows:
        groups[(r["surface"], r["fraction"], r["noise"], r["mode"], r["plant"])].append(r)
    order = {"clean": 0, "light": 1, "moderate": 2}
    mode_order = {"switch": 0, "never": 1, "identified (filter_error)": 2, "identified (least_squares)": 3}
    lines = []
    for surface in ("rudder", "elevator"):
        keys = KEY[surface]
        lines += ["", f"| failure | noise | knowledge | plant | seeds | paper claims | least damping | "
                  + " | ".join(f"{k} within 10 % after (s): estimate / law" for k in keys)
                  + " | rudder travel, last 1.5 s (°) |",
                  "|" + "---|" * (8 + len(keys))]
        for (s, frac, noise, mode, plant), g in sorted(groups.items(), key=lambda kv: (
                kv[0][1], order.get(kv[0][2], 9), mode_order.get(kv[0][3], 9), kv[0][4])):
            if s != surface:
                continue
            claims = [r["claims"] for r in g]
            cells = [failure_label(s, frac), noise, mode, plant, str(len(g)),
                     f"{np.mean(claims):.1f} ({min(claims)}–{max(claims)}) / {g[0]['of']}",
                     f"{min(r['damping'] for r in g):.3f}"]
            for k in keys:
                cells.append(f"{_conv_cell(r[k][0] for r in g)} / {_conv_cell(r[k][1] for r in g)}")
            cells.append(f"{np.median([r['dr_travel_deg'] for r in g]):.2f}")
            lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def against_never(rows: list[dict]) -> str:
    """Per (failure, noise, plant, estimator): in how many seeds identified passes at least never's claims, at
    least the lower of never's and the oracle's (switch: an estimator that identified the failure exactly would
    fly the oracle's law, so where the oracle is worse than never the shortfall is the law's, not the
    estimator's), and its least damping is at least never's minus 0.01."""
    by = {(r["surface"], r["fraction"], r["noise"], r["plant"], r["seed"], r["mode"]): r for r in rows}
    out = ["", "| failure | noise | plant | estimator | seeds with claims >= never's | seeds with claims >= "
           "min(never's, switch's) | seeds with least damping >= never's - 0.01 | claims identified − never per seed "
           "| identified − switch per seed |", "|---|---|---|---|---|---|---|---|---|"]
    keys = sorted({k[:4] for k in by}, key=lambda k: (k[0], k[1], k[2], k[3]))
    for s, frac, noise, plant in keys:
        for est in ("filter_error", "least_squares"):
            pairs = [(by[(s, frac, noise, plant, seed, f"identified ({est})")], by[(s, frac, noise, plant, seed, "never")])
                     for seed in sorted({k[4] for k in by if k[:4] == (s, frac, noise, plant)})
                     if (s, frac, noise, plant, seed, f"identified ({est})") in by
                     and (s, frac, noise, plant, seed, "never") in by]
            if not pairs:
                continue
            oracle = [by.get((s, frac, noise, plant, i["seed"], "switch")) for i, _ in pairs]
            c_ok = sum(i["claims"] >= n["claims"] for i, n in pairs)
            o_ok = sum(i["claims"] >= min(n["claims"], o["claims"] if o else n["claims"])
                       for (i, n), o in zip(pairs, oracle))
            d_ok = sum(i["damping"] >= n["damping"] - 0.01 for i, n in pairs)
            diffs = " ".join(f"{i['claims'] - n['claims']:+d}" for i, n in pairs)
            o_diffs = " ".join(f"{i['claims'] - o['claims']:+d}" if o else "?" for (i, _), o in zip(pairs, oracle))
            out.append(f"| {failure_label(s, frac)} | {noise} | {plant} | {est} | {c_ok}/{len(pairs)} | "
                       f"{o_ok}/{len(pairs)} | {d_ok}/{len(pairs)} | {diffs} | {o_diffs} |")
    return "\n".join(out)


def worse_than_never(rows: list[dict]) -> str:
    """Every identified run that passes fewer paper claims than never on the same seed: the claims it loses
    (its value, never's and the oracle's, with the oracle's verdict), so a shortfall is traced to a number."""
    by = {(r["surface"], r["fraction"], r["noise"], r["plant"], r["seed"], r["mode"]): r for r in rows}
    out = ["", "| failure | noise | plant | seed | estimator | claims identified / never / switch | lost: value "
           "(never; switch) |", "|---|---|---|---|---|---|---|"]
    for key in sorted(k for k in by if k[5].startswith("identified")):
        i = by[key]
        n, o = by.get(key[:5] + ("never",)), by.get(key[:5] + ("switch",))
        if n is None or i["claims"] >= n["claims"]:
            continue
        lost = [c for c in i["passed"] if n["passed"].get(c) and not i["passed"][c]]
        cells = "; ".join(f"{c} {i['values'][c]:.3g} ({n['values'][c]:.3g}; "
                          + (f"{o['values'][c]:.3g}{'' if o['passed'][c] else ' FAIL'}" if o else "?") + ")"
                          for c in lost)
        out.append(f"| {failure_label(key[0], key[1])} | {key[2]} | {key[3]} | {key[4]} | {i['mode'][12:-1]} | "
                   f"{i['claims']} / {n['claims']} / {o['claims'] if o else '?'} | {cells} |")
    return "\n".join(out)


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if len(argv) != 1 or not Path(argv[0]).is_dir():
        print("usage: python -m reports.ident_study DIR (a folder of run folders)", file=sys.stderr)
        return 2
    rows = [run_row(p.parent) for p in sorted(Path(argv[0]).rglob("metrics.json")) if (p.parent / "run.json").exists()]
    if not rows:
        print(f"{argv[0]}: no finished run folders under it", file=sys.stderr)
        return 2
    print(tables(rows))
    print(against_never(rows))
    print(worse_than_never(rows))
    print(alpha_table(rows))
    return 0


if __name__ == "__main__":
    sys.exit(main())
