"""Build the validation report from run folders (reads results; never runs physics).

Structure (verdict first): a banner with one line per verdict group (paper claims, general
criteria, beyond-the-paper findings, runs' status), a table of contents, then the details:
the verdict tables (reports.verdicts), one section per scenario (figures from
reports.figures, plant agreement, and, when several configurations of one scenario are given,
each run's verdicts and a difference table against the first), the limiter ablation, the
extension sections, and provenance last (versions, runs, every setting run.json records,
trim, derivatives, timing).

Runs are grouped into cases: one case per run label (run.json "label"; for older runs the
scenario name, plus a digest of the settings that differ when several runs share a name), each
flown on one or more plants. Series in the plots are (case, plant).

Data flow: load_run (one dict per folder) -> cases -> reports.document.Document ->
reports.render.render_document (one Jinja2 template -> self-contained HTML; WeasyPrint -> PDF of
the same HTML, with outline, page numbers, numbered figures and tables).

Extending: add a module reports/<topic>.py with a function decorated
``@reports.sections.section_builder(order=...)`` taking the runs and returning a
reports.document.Section (or None); it is found and placed before provenance without editing
this file (see reports/sections.py). Another report (e.g. a campaign's) builds its own
Document and calls reports.render.render_document.
"""

from __future__ import annotations

import datetime as dt
import hashlib
import json
import math
import platform
from pathlib import Path

import numpy as np
import pandas as pd

from reports import figures, pool, sections, verdicts
from reports.document import FAIL, PASS, BulletList, Cell, Document, Section, Table
from reports.render import render_document
from reports.verdicts import fmt as _fmt

ABLATION_SUFFIX = "-no-limiter"
GROUP_ORDER = ("paper", "beyond the paper", "custom")
PLANT_ORDER = ("truth", "jsbsim")
# run.json keys shown elsewhere (or too bulky for the settings tables)
NOT_SETTINGS = {"trim", "derivatives", "initial_state", "versions", "scenario", "traceback", "label", "message",
                "status", "wall_s", "scenario_sha256", "plant"}
SCENARIO_NOT_SETTINGS = {"name", "description", "source", "group"}


class ReportInputError(ValueError):
    """A folder given to the report is not a run folder."""


# history.csv columns the report reads (numeric except lp_status); a table without them is foreign
HISTORY_COLUMNS = ("t_s", "phi_deg", "p_stab_rad_s", "q_rad_s", "r_stab_rad_s", "alpha_stab_deg", "beta_deg",
                   "de_rate_rad_s", "da_rate_rad_s", "dr_rate_rad_s", "p_pilot_rad_s", "p_prefilt_rad_s",
                   "p_ref_rad_s", "alpha_pilot_deg", "alpha_hq_deg", "alpha_ref_deg", "beta_pilot_deg",
                   "beta_hq_deg", "beta_ref_deg", "eps_p", "eps_alpha", "eps_beta")
MODES_COLUMNS = ("t_s", "min_damping")


def _read_json(path: Path, what: str) -> dict:
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except UnicodeDecodeError:
        raise ReportInputError(f"{path}: {what} is not UTF-8 text") from None
    except json.JSONDecodeError as exc:
        raise ReportInputError(f"{path}: {what} is not valid JSON (truncated or damaged? {exc.msg} at line "
                               f"{exc.lineno})") from None
    if not isinstance(data, dict):
        raise ReportInputError(f"{path}: {what} is not a JSON object")
    return data


def _read_table(path: Path, columns: tuple, what: str) -> pd.DataFrame:
    if not path.exists() or not path.stat().st_size:
        return pd.DataFrame()
    try:
        df = pd.read_csv(path, encoding="utf-8")
    except UnicodeDecodeError:
        raise ReportInputError(f"{path}: {what} is not UTF-8 text (binary or damaged)") from None
    except (pd.errors.ParserError, pd.errors.EmptyDataError, ValueError) as exc:
        raise ReportInputError(f"{path}: {what} is not a readable CSV table "
                               f"({str(exc).splitlines()[0] if str(exc) else type(exc).__name__})") from None
    missing = [c for c in columns if c not in df.columns]
    if missing:
        raise ReportInputError(f"{path}: {what} lacks column {missing[0]!r} (not a vvroll table?)")
    if df.empty:  # a header only (modes.csv of a law with no frozen-time analysis): no text to refuse
        return df.astype({c: float for c in columns})
    bad = [c for c in columns if not pd.api.types.is_numeric_dtype(df[c])]
    if bad:
        raise ReportInputError(f"{path}: {what} column {bad[0]!r} is not numeric (damaged?)")
    return df


def load_run(path: Path) -> dict:
    """One run folder as the report needs it; ReportInputError naming the file and what is wrong
    (missing, not UTF-8, not JSON, truncated, foreign columns) for a folder that is not a usable run.
    Timing (timing.json; older runs held it in metrics.json) goes into ``metrics["summary"]``."""
    path = Path(path)
    run_json = path / "run.json"
    if not run_json.is_file():
        raise ReportInputError(f"{path}: not a run folder (no run.json)")
    try:
        info = _read_json(run_json, "run.json")
        scen = info.get("scenario")
        if not (isinstance(scen, dict) and isinstance(scen.get("name"), str) and isinstance(info.get("plant"), str)
                and isinstance(info.get("controller_settings"), dict) and isinstance(info.get("derivatives"), dict)):
            raise ReportInputError(f"{run_json}: not a vvroll run.json (no scenario name, plant, settings or "
                                   "derivatives)")
        df = _read_table(path / "history.csv", HISTORY_COLUMNS, "history.csv")
        metrics = _read_json(path / "metrics.json", "metrics.json") if (path / "metrics.json").exists() else {}
        claims = metrics.get("claims", [])
        if not (isinstance(claims, list) and all(isinstance(c, dict) and isinstance(c.get("claim_id"), str)
                                                 and "passed" in c and "value" in c for c in claims)
                and isinstance(metrics.get("summary", {}), dict)):
            raise ReportInputError(f"{path / 'metrics.json'}: not a vvroll metrics.json (claims or summary malformed)")
        modes = _read_table(path / "modes.csv", MODES_COLUMNS, "modes.csv")
        timing_json = path / "timing.json"
        if timing_json.is_file():
            try:
                timing = _read_json(timing_json, "timing.json").get("controller_ms")
            except ReportInputError:
                timing = None  # timing is informative only; its table just lacks this run
            if isinstance(timing, dict):
                metrics.setdefault("summary", {})["controller_ms"] = timing
    except OSError as exc:
        raise ReportInputError(f"{exc.filename or path}: cannot read: {exc.strerror or exc}") from None
    return {"path": path, "info": info, "df": df, "modes": modes, "metrics": metrics,
            "scenario": info["scenario"]["name"], "plant": info["plant"]}


def flatten(tree, prefix: str = "") -> list[tuple[str, str]]:
    """Nested settings -> ("controller_settings.weights.q_alpha", "5000.0") rows, in field order."""
    rows = []
    if isinstance(tree, dict):
        for key, value in tree.items():
            if isinstance(value, dict) and value:
                rows += flatten(value, f"{prefix}{key}.")
            else:
                rows.append((f"{prefix}{key}", value if isinstance(value, str) else json.dumps(value)))
    return rows


def settings_of(info: dict) -> dict[str, str]:
    """Every setting run.json records for a run, flattened: the scenario (condition, commands,
    failures, controller, plant, sensors, atmosphere, criteria, ...) and any other setting table
    of run.json (controller_settings, and whatever other streams add), not results."""
    tree = {"scenario": {k: v for k, v in info.get("scenario", {}).items() if k not in SCENARIO_NOT_SETTINGS}}
    tree.update({k: v for k, v in info.items() if k not in NOT_SETTINGS and isinstance(v, dict)})
    return dict(flatten(tree))


def _compact(value: str) -> str:
    """A flattened setting's JSON text made short for a label: no quotes, spaces or braces."""
    return value.translate(str.maketrans("", "", "\"{} "))


def _plant_key(p: str):
    return (PLANT_ORDER.index(p) if p in PLANT_ORDER else len(PLANT_ORDER), p)


def assign_cases(runs: list[dict]) -> list[dict]:
    """Give every run its "label" and "case_index"; return the cases in order of first appearance.
    A case: {"label", "scenario", "group", "description", "runs": {plant: run}}."""
    first_of = {}
    for r in runs:
        first_of.setdefault(r["scenario"], r)
    for r in runs:
        label = r["info"].get("label")
        if not label:
            base = settings_of(first_of[r["scenario"]]["info"])
            mine = settings_of(r["info"])
            # settings both runs record first: a key only one has is usually a newer version's default
            differ = [f"{k.split('.')[-1]}={_compact(v)}" for k, v in mine.items() if k in base and base[k] != v] \
                or [f"{k.split('.')[-1]}={_compact(v)}" for k, v in mine.items() if base.get(k) != v] \
                + [f"-{k.split('.')[-1]}" for k in base if k not in mine]
            label = r["scenario"]
            if differ:
                text = ",".join(differ)
                label += "+" + (text if len(text) <= 60 else hashlib.sha1(text.encode()).hexdigest()[:8])
        r["label"] = label
    cases: list[dict] = []
    for r in runs:
        case = next((c for c in cases if c["label"] == r["label"] and r["plant"] not in c["runs"]), None)
        if case is None:
            taken = sum(c["label"].split(" (")[0] == r["label"] for c in cases)
            if taken:
                r["label"] = f"{r['label']} ({taken + 1})"  # the same configuration given twice
            sc = r["info"]["scenario"]
            case = {"label": r["label"], "scenario": r["scenario"], "group": sc.get("group", "custom"),
                    "description": sc.get("description", ""), "runs": {}}
            cases.append(case)
        case["runs"][r["plant"]] = r
        r["case_index"] = [c["label"] for c in cases if c["scenario"] == r["scenario"]].index(case["label"])
        r["ablation"] = r["scenario"].endswith(ABLATION_SUFFIX) and sc_limiter_off(r["info"])
    return cases


def sc_limiter_off(info: dict) -> bool:
    return info["scenario"].get("controller", {}).get("limiter") is False


def _agreement(truth: dict, jsb: dict) -> Table:
    rows = []
    for col, label in figures.DIFF_CHANNELS:
        t, d = figures.diff_series(truth["df"], jsb["df"], col)
        if len(d):
            i = int(np.argmax(np.abs(d)))
            rows.append([_plain(label), Cell(_fmt(math.sqrt(float(np.mean(d * d)))), num=True),
                         Cell(_fmt(abs(d[i])), num=True), Cell(f"{t[i]:.2f}", num=True)])
    return Table(["channel", "RMS difference", "max |difference|", "time of max (s)"], rows,
                 f"Plant agreement, JSBSim − truth ({truth['label']}).")


def _plain(mathtext: str) -> str:
    """A figure label without matplotlib's mathtext markup, for tables."""
    for a, b in ((r"$\phi$", "φ"), (r"$P_{stab}$", "P_stab"), (r"$Q$", "Q"), (r"$R_{stab}$", "R_stab"),
                 (r"$\alpha_{stab}$", "α_stab"), (r"$\beta$", "β")):
        mathtext = mathtext.replace(a, b)
    return mathtext


def _comparison(scen_cases: list[dict], plants: list[str]) -> Section:
    """Several configurations of one scenario: each run's verdicts, and differences from the first."""
    base = scen_cases[0]
    sec = Section("Comparison of the runs", [
        f"{len(scen_cases)} configurations of this scenario; baseline = the first, {base['label']}."])
    series = [(c, p, c["runs"][p]) for c in scen_cases for p in plants if p in c["runs"]]
    ids = []
    for _, _, r in series:
        for key in ("claims", "criteria"):
            for x in verdicts.judged(r, key):
                if (key, x["claim_id"]) not in [(k, i["claim_id"]) for k, i in ids]:
                    ids.append((key, x))
    rows = []
    for key, c in ids:
        row = [c["claim_id"], "paper claim" if key == "claims" else "general criterion"]
        for _, _, r in series:
            found = next((x for x in verdicts.judged(r, key) if x["claim_id"] == c["claim_id"]), None)
            if found is None:
                row.append(Cell("—"))
            else:
                _, text, css = verdicts.shown(found, verdicts.gates(found))  # a finding is not a red FAIL
                row.append(Cell(f"{_fmt(found.get('value'))} {text}", css))
        row.append(f"{c.get('op', '')} {_fmt(c.get('threshold'))} {c.get('unit', '')}")
        rows.append(row)
    sec.add(Table(["claim", "group"] + [f"{c['label']} · {p}" for c, p, _ in series] + ["threshold"], rows,
                  "Each run's verdicts (measured value and verdict)."))
    setting_plants, value_rows = {}, []  # (run, setting, baseline, this) -> plants
    for case in scen_cases[1:]:
        for p in plants:
            a, b = base["runs"].get(p), case["runs"].get(p)
            if a is None or b is None:
                continue
            sa, sb = settings_of(a["info"]), settings_of(b["info"])
            for k in list(dict.fromkeys(list(sa) + list(sb))):
                if sa.get(k) != sb.get(k):
                    key = (case["label"], k, sa.get(k, "—"), sb.get(k, "—"))
                    setting_plants.setdefault(key, []).append(p)
            for key, c in ids:
                va = next((x.get("value") for x in verdicts.judged(a, key) if x["claim_id"] == c["claim_id"]), None)
                vb = next((x.get("value") for x in verdicts.judged(b, key) if x["claim_id"] == c["claim_id"]), None)
                if va is None and vb is None:
                    continue
                try:
                    delta = _fmt(float(vb) - float(va))
                except (TypeError, ValueError):
                    delta = "—"
                value_rows.append([case["label"], p, f"{c['claim_id']} ({c.get('unit', '')})",
                                   Cell(_fmt(va), num=True), Cell(_fmt(vb), num=True), Cell(delta, num=True)])
            if not a["df"].empty and not b["df"].empty:
                for col, label in figures.DIFF_CHANNELS:
                    t, d = figures.diff_series(a["df"], b["df"], col)
                    if len(d):
                        value_rows.append([case["label"], p, f"{_plain(label)}: RMS / max |Δ| over time",
                                           Cell("trace", num=True), Cell("trace", num=True),
                                           Cell(f"{_fmt(math.sqrt(float(np.mean(d * d))))} / "
                                                f"{_fmt(float(np.max(np.abs(d))))}", num=True)])
    setting_rows = [[label, "/".join(ps), k, a, b] for (label, k, a, b), ps in setting_plants.items()]
    sec.add(Table(["run", "plant", "setting", f"baseline ({base['label']})", "this run"],
                  setting_rows or [["—", "—", "no setting differs", "", ""]],
                  "Settings that differ from the baseline (run.json)."))
    sec.add(Table(["run", "plant", "quantity", "baseline", "this run", "Δ (this − baseline)"], value_rows,
                  f"Difference table against the baseline {base['label']}: verdict values and time histories."))
    return sec


def _scenario_runs(scen_cases: list[dict], plants: list[str]) -> list[dict]:
    return [r for c in scen_cases for p in plants for r in [c["runs"].get(p)] if r is not None]


def _scenario_section(name: str, scen_cases: list[dict], plants: list[str], figs=None) -> Section:
    """figs: the scenario's figures when drawn already (build_document draws them in parallel)."""
    runs = _scenario_runs(scen_cases, plants)
    info = runs[0]["info"]
    sc = info["scenario"]
    label = scen_cases[0]["label"]
    title = f"{name} ({len(scen_cases)} configurations)" if len(scen_cases) > 1 else \
        (label if label.startswith(name) else f"{label} (scenario {name})")
    sec = Section(title, [sc.get("description", "") or "(no description)"])
    facts = [f"group: {sc.get('group', 'custom')}; claim set: {sc.get('claims') or 'none'}; "
             f"duration {sc.get('duration_s')} s; plants: {', '.join(sorted({r['plant'] for r in runs}, key=_plant_key))}"]
    for f in sc.get("failures", []) or []:
        facts.append(f"failure: {f.get('surface')} to {f.get('fraction')} at t = {f.get('t_s')} s "
                     f"(controller: {sc.get('controller', {}).get('failure_knowledge', 'switch')})")
    if len(scen_cases) > 1:
        facts += [f"configuration {i + 1}: {c['label']}" + (" (baseline)" if i == 0 else "")
                  for i, c in enumerate(scen_cases)]
    sec.add(BulletList(facts))
    if figs is None:
        figs = figures.scenario_figures(runs, by_case=len(scen_cases) > 1)
    if sc_limiter_off(info):
        for f in figs:
            f.caption += " Flown without the LP limiter (the ablation of paper Fig. 6)."
    sec.add(*figs)
    for case in scen_cases:
        t, j = case["runs"].get("truth"), case["runs"].get("jsbsim")
        if t is not None and j is not None and not t["df"].empty and not j["df"].empty:
            sec.add(_agreement(t, j))
    sec.add(verdicts.scenario_verdicts(scen_cases, plants))
    if len(scen_cases) > 1:
        sec.add(_comparison(scen_cases, plants))
    return sec


def _ablation_section(cases: list[dict], plants: list[str]) -> Section | None:
    rows = []
    for case in cases:
        for p in plants:
            r = case["runs"].get(p)
            if r is None or r["df"].empty or (case["scenario"] + ABLATION_SUFFIX not in
                                               {c["scenario"] for c in cases} and not r["ablation"]):
                continue
            peaks = [Cell(_fmt(np.max(np.abs(r["df"][c].values)), ".3f"), num=True)
                     for c in ("de_rate_rad_s", "da_rate_rad_s", "dr_rate_rad_s")]
            rows.append([case["label"], p, "off" if r["ablation"] else "on", *peaks])
    if not rows:
        return None
    return Section("Limiter ablation", [
        "The roll with and without the LP command limiter: peak surface rates against the 1 rad/s bound "
        "(paper Fig. 6: without the limiter the bound must break, or the limiter does nothing).",
        Table(["run", "plant", "limiter", "peak elevator rate (rad/s)", "peak aileron rate (rad/s)",
               "peak rudder rate (rad/s)"], rows, "Peak surface rates with and without the limiter.")])


def _provenance_section(runs: list[dict], cases: list[dict], plants: list[str]) -> Section:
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
    sec.add(Section("Versions and runs", [Table(["", "value"], prov, "Software versions recorded by the runs."),
                                          Table(["run", "plant", "status", "wall time (s)", "scenario source",
                                                 "scenario SHA-256", "folder"], run_rows, "The runs.")]))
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
        Table(["setting", "value"], common, "Settings common to all runs in this report."),
        Table(["setting", "value", "runs"], differ or [["—", "no setting differs between the runs", "—"]],
              "Settings that differ between the runs.")]))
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
                                                    "Controller timing per step (wall ms, from the runs).")]))
    return sec


def _draw(state: dict, key: tuple):
    """One task of build_document's parallel part: a scenario's figures, or the extension sections."""
    kind, name = key
    if kind == "extensions":
        return sorted(sections.extension_sections(state["runs"]), key=lambda s: s.order)
    scen_cases = state["by_name"][name]
    return figures.scenario_figures(_scenario_runs(scen_cases, state["plants"]), by_case=len(scen_cases) > 1)


def _draw_cost(state: dict, key: tuple) -> float:
    """Rows of history a task plots (the extension sections first: several identification figures)."""
    kind, name = key
    if kind == "extensions":
        return float("inf")
    return float(sum(len(r["df"]) for r in _scenario_runs(state["by_name"][name], state["plants"])))


def build_document(runs: list[dict], generated: str, workers: int = 1) -> Document:
    """The report as a Document; its figures (the slow part) drawn by ``workers`` processes
    (reports.pool: the same bytes whatever the count)."""
    cases = assign_cases(runs)
    plants = sorted({r["plant"] for r in runs}, key=_plant_key)
    cases.sort(key=lambda c: GROUP_ORDER.index(c["group"]) if c["group"] in GROUP_ORDER else len(GROUP_ORDER))
    banner, verdict_section = verdicts.verdict_sections(cases, plants)
    scen_names = list(dict.fromkeys(c["scenario"] for c in cases))
    state = {"runs": runs, "plants": plants,
             "by_name": {name: [c for c in cases if c["scenario"] == name] for name in scen_names}}
    keys = [("scenario", name) for name in scen_names] + [("extensions", None)]
    drawn = dict(zip(keys, pool.run_ordered(_draw, keys, state, workers, cost=lambda k: _draw_cost(state, k))))
    scenario_secs = Section("Scenarios", ["One section per scenario: its description, the figures (paper runs: the "
                                          "paper's figure numbers and reference lines), plant agreement, and "
                                          "comparisons when several configurations were given."], anchor="scenarios")
    for name in scen_names:
        scenario_secs.add(_scenario_section(name, state["by_name"][name], plants, drawn[("scenario", name)]))
    doc = Document(
        "vvroll validation report",
        ["Paper: Maneuvering Flight Control (receding-horizon LQ with pointwise relinearization and LP command "
         "limiting), flown on the paper's 7-state model (\"truth\") and on the full JSBSim F-16 (\"jsbsim\")."],
        banner, [verdict_section, scenario_secs], generated)
    ablation = _ablation_section(cases, plants)
    if ablation:
        doc.sections.append(ablation)
    doc.sections += drawn[("extensions", None)]
    doc.sections.append(_provenance_section(runs, cases, plants))
    return doc


def build_report(run_dirs: list[Path], out_dir: Path, generated: str | None = None,
                 workers: int | None = None, pdf: bool = True, progress=None) -> tuple[Path, Path | None]:
    """Write report.html and report.pdf into out_dir; return their paths (pdf None if WeasyPrint
    cannot run on this machine, the reason on stderr, or if ``pdf`` is False). ``workers``: processes
    drawing the figures and laying the PDF out (default: the CPUs this process may use; the HTML's bytes
    and the PDF's pages do not depend on it). ``progress``: called with a line as each stage starts
    (loading, figures, HTML, PDF), or None."""
    say = progress or (lambda line: None)
    if not run_dirs:
        raise ReportInputError("no run folders given")
    say(f"loading {len(run_dirs)} run folders")
    runs = [load_run(Path(p)) for p in run_dirs]
    generated = generated or dt.datetime.now().strftime("%Y-%m-%d %H:%M")
    workers = pool.default_workers() if workers is None else workers
    say(f"drawing the figures ({workers} worker process{'es' if workers > 1 else ''})")
    doc = build_document(runs, generated, workers)
    return render_document(doc, Path(out_dir), "report", workers, pdf=pdf, progress=say)
