"""The report's provenance appendix: versions, the runs, every setting run.json records (common and
differing), the trims, the derivative set and the controller's timing. The settings and timing tables
(~1,900 cells, ~18 pages, ~5 s of the PDF's CPU) are in the HTML only: the PDF names them and says so."""

from __future__ import annotations

import math
import platform

from reports.document import FAIL, PASS, Cell, Section, Table, constant_columns_folded
from reports.runs import settings_of
from reports.verdicts import fmt as _fmt


def provenance_section(runs: list[dict], cases: list[dict], plants: list[str]) -> Section:
    sec = Section("Provenance", anchor="provenance")
    prov = []  # as recorded by the runs; several values mean the runs came from different set-ups
    for label, key in [("vvroll", "vvroll"), ("git commit", "git_commit"), ("jsbsim", "jsbsim"), ("cvxpy", "cvxpy"),
                       ("numpy", "numpy"), ("machine (runs)", "machine")]:
        seen = sorted({str(r["info"].get("versions", {}).get(key, "unknown")) for r in runs})
        prov.append([label, seen[0] if len(seen) == 1 else "MIXED: " + " | ".join(seen)])
    prov.append(["report built on", f"{platform.machine()}, {platform.system()}, python {platform.python_version()}"])
    run_rows = [[r["label"], r["plant"],
                 Cell(r["info"].get("message", r["info"].get("status")),
                      PASS if r["info"].get("status") == "completed" else FAIL),
                 Cell(_fmt(r["info"].get("wall_s", float("nan")), ".2f"), num=True),
                 r["info"]["scenario"].get("source", ""), r["info"].get("scenario_sha256", "")[:12], str(r["path"])]
                for r in runs]
    runs_table = Table(["run", "plant", "status", "wall time (s)", "scenario source", "scenario SHA-256", "folder"],
                       run_rows, "The runs.")
    runs_table.printed = constant_columns_folded(runs_table)
    sec.add(Section("Versions and runs", [Table(["", "value"], prov, "Software versions recorded by the runs."),
                                          runs_table]))
    per_run = [(r, settings_of(r["info"])) for r in runs]
    keys = list(dict.fromkeys(k for _, s in per_run for k in s))
    common, differ = [], []
    for k in keys:
        vals = [s.get(k, "—") for _, s in per_run]
        if len(set(vals)) == 1:
            common.append([k, vals[0]])
            continue
        for v in dict.fromkeys(vals):  # one row per value: which runs have it
            having = [r for r, s in per_run if s.get(k, "—") == v]
            names = []
            for case in cases:
                mine = [r for r in having if r["label"] == case["label"]]
                if mine:
                    names.append(case["label"] if len(mine) == len(case["runs"]) else
                                 f"{case['label']} · " + "/".join(r["plant"] for r in mine))
            differ.append([k, v, ", ".join(names)])
    sec.add(Section("Settings", [
        "Every setting the runs' run.json records (scenario: condition, commands, failures, controller, plant, "
        "sensors, atmosphere, criteria; the controller's resolved settings; other streams' tables), flattened.",
        Table(["setting", "value"], common, "Settings common to all runs in this report.", widths=[38, 62],
              in_print=False),
        Table(["setting", "value", "runs"], differ or [["—", "no setting differs between the runs", "—"]],
              "Settings that differ between the runs.", widths=[30, 30, 40], in_print=False)]))
    trim_cols = []  # distinct trims: (header, info)
    for r in runs:
        if r["info"].get("trim") and not any(r["info"]["trim"] == i["trim"] and r["plant"] == p
                                             for _, i, p in trim_cols):
            trim_cols.append((f"{r['label']} · {r['plant']}", r["info"], r["plant"]))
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
    trim_rows = []
    for label, fn in keys:
        row = [label]
        for _, i, _ in trim_cols:
            try:
                row.append(Cell(_fmt(fn(i), ".5g"), num=True))
            except (KeyError, TypeError):
                row.append(Cell("—"))
        trim_rows.append(row)
    sec.add(Section("Flight condition and trim", [
        Table(["quantity"] + [h for h, _, _ in trim_cols], trim_rows,
              "Trim and initial state (one column per distinct trim; the first run that has it named).")]))
    ds = runs[0]["info"].get("derivatives")
    if ds:
        sec.add(Section("Derivative set", [
            Table(["derivative", "value", "unit"],
                  [[k, Cell(_fmt(v, ".6g"), num=True), ds.get("units", {}).get(k, "")]
                   for k, v in sorted(ds.get("derivatives", {}).items())],
                  f"Derivative set extracted from JSBSim at the trim point, as used in {runs[0]['label']} "
                  f"on {runs[0]['plant']}.")]))
    timing = []
    for r in runs:
        for stage, st in r["metrics"].get("summary", {}).get("controller_ms", {}).items():
            timing.append([r["label"], r["plant"], stage, Cell(_fmt(st["median"], ".3f"), num=True),
                           Cell(_fmt(st["p95"], ".3f"), num=True), Cell(_fmt(st["max"], ".3f"), num=True)])
    if timing:
        sec.add(Section("Controller timing", [Table(["run", "plant", "stage", "median", "p95", "max"], timing,
                                                    "Controller timing per step (wall ms, from the runs).",
                                                    in_print=False)]))
    return sec


