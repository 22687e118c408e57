"""Several configurations of one scenario compared: each run's verdicts side by side, the settings that
differ, and a wide difference table (one column per run) against the baseline, the first given.

What it expects (e.g. the laws' runs "+law=lqr", "+linearization=frozen"): runs whose run.json
scenario name is the same and whose run.json "label" differs (reports.cases makes one from the
differing settings when a run has none); every verdict any run has gets a row (a run without it
shows "—"); the time histories are differenced on their common rows.
"""

from __future__ import annotations

import math

import numpy as np

from reports import figures, verdicts
from reports.document import Cell, Section, Table
from reports.runs import settings_of
from reports.verdicts import fmt as _fmt


def _plain(mathtext: str) -> str:
    """A figure label without matplotlib's mathtext markup, for tables."""
    for a, b in ((r"$\phi$", "φ"), (r"$P_{stab}$", "P_stab"), (r"$Q$", "Q"), (r"$R_{stab}$", "R_stab"),
                 (r"$\alpha_{stab}$", "α_stab"), (r"$\beta$", "β")):
        mathtext = mathtext.replace(a, b)
    return mathtext


def _value(run: dict, key: str, claim_id: str):
    return next((x.get("value") for x in verdicts.judged(run, key) if x["claim_id"] == claim_id), None)


def _delta(vb, va) -> str:
    try:
        return _fmt(float(vb) - float(va))
    except (TypeError, ValueError):
        return "—"


def comparison_section(scen_cases: list[dict], plants: list[str]) -> Section:
    """Several configurations of one scenario: each run's verdicts, the settings that differ from the
    first (the baseline), and the difference table, one column per run."""
    base = scen_cases[0]
    others = scen_cases[1:]
    sec = Section("Comparison of the runs", [
        f"{len(scen_cases)} configurations of this scenario; baseline = the first, {base['label']}."])
    series = [(c, p, c["runs"][p]) for c in scen_cases for p in plants if p in c["runs"]]
    ids = []
    for _, _, r in series:
        for key in ("claims", "criteria"):
            for x in verdicts.judged(r, key):
                if (key, x["claim_id"]) not in [(k, i["claim_id"]) for k, i in ids]:
                    ids.append((key, x))
    rows, kept, folded = [], [], {}
    for key, c in ids:
        row = [c["claim_id"], "paper claim" if key == "claims" else "general criterion"]
        passed = True
        for _, _, r in series:
            found = next((x for x in verdicts.judged(r, key) if x["claim_id"] == c["claim_id"]), None)
            if found is None:
                row.append(Cell("—"))
                passed = False
            else:
                kind = verdicts.kind_of(r, key, found)
                text, css = verdicts.TEXT[kind], verdicts.CSS[kind]
                row.append(Cell(f"{_fmt(found.get('value'))} {text}", css))
                passed &= kind == "PASS"
        row.append(f"{c.get('op', '')} {_fmt(c.get('threshold'))} {c.get('unit', '')}")
        rows.append(row)
        if passed:
            folded.setdefault(_GROUP[key], []).append(c["claim_id"])
        else:
            kept.append(row)
    header = ["claim", "group"] + [f"{c['label']} · {p}" for c, p, _ in series] + ["threshold"]
    # in print not repeated: what did not pass is in the scenario's verdict tables (value, what happened) and
    # in the difference table (each run's value side by side); what passes everywhere is named under the latter
    n_kept, n_folded = len(kept), sum(len(v) for v in folded.values())
    note = "Not repeated in print: " + (
        f"the {n_kept} verdict{'s' * (n_kept != 1)} that did not pass on every run and plant are in this scenario's "
        "verdict tables above, with the measured values and what happened, and side by side in the difference "
        "table below" if n_kept else "no verdict failed") + \
        (f"; the {n_folded} that pass on every run and plant are named under the difference table." if n_folded
         else ".")
    sec.add(Table(header, rows, "Each run's verdicts (measured value and verdict).", printed=Table([], [], note=note)))
    setting_plants = {}  # (run, setting, baseline, this) -> plants
    for case in others:
        for p in plants:
            a, b = base["runs"].get(p), case["runs"].get(p)
            if a is None or b is None:
                continue
            sa, sb = settings_of(a["info"]), settings_of(b["info"])
            for k in list(dict.fromkeys(list(sa) + list(sb))):
                if sa.get(k) != sb.get(k):
                    setting_plants.setdefault((case["label"], k, sa.get(k, "—"), sb.get(k, "—")), []).append(p)
    setting_rows = [[label, "/".join(ps), k, a, b] for (label, k, a, b), ps in setting_plants.items()]
    sec.add(Table(["run", "plant", "setting", f"baseline ({base['label']})", "this run"],
                  setting_rows or [["—", "—", "no setting differs", "", ""]],
                  "Settings that differ from the baseline (run.json)."))
    sec.add(difference_table(base, others, plants, ids))
    return sec


_GROUP = {"claims": "paper claims", "criteria": "general criteria"}


def _folded_note(folded: dict, what: str) -> str:
    """'Folded in print: the N rows that pass on every run and plant (...): paper claims: a, b; general
    criteria: c.' (folded: group -> names)."""
    n = sum(len(v) for v in folded.values())
    return (f"Folded in print: the {n} {what}{'s' * (n != 1)} that pass on every run and plant (their values "
            "in the HTML report): " + "; ".join(f"{group}: {', '.join(names)}" for group, names in folded.items()) + ".")


def _passes_everywhere(runs: list[dict], key: str, claim_id: str) -> bool:
    """Whether every one of ``runs`` has the verdict and it is a PASS as the report counts it."""
    for r in runs:
        found = next((x for x in verdicts.judged(r, key) if x["claim_id"] == claim_id), None)
        if found is None or verdicts.kind_of(r, key, found) != "PASS":
            return False
    return True


def difference_table(base: dict, others: list[dict], plants: list[str], ids: list) -> Table:
    """One row per (quantity, plant), one column per run: the baseline's value, then each run's value
    and its difference from the baseline; the verdicts' values, then the time histories' RMS / max |Δ|.
    In print the verdicts that pass on every run and plant are folded to their names."""
    rows, kept, folded = [], [], {}
    runs = [r for case in [base] + others for r in case["runs"].values()]
    for key, c in ids:
        passing = _passes_everywhere(runs, key, c["claim_id"])
        if passing:
            folded.setdefault(_GROUP[key], []).append(c["claim_id"])
        for p in plants:
            a = base["runs"].get(p)
            va = _value(a, key, c["claim_id"]) if a is not None else None
            line = [f"{c['claim_id']} ({c.get('unit', '')})" + (", paper claim" if key == "claims" else ""), p,
                    Cell(_fmt(va), num=True)]
            any_value = va is not None
            for case in others:
                b = case["runs"].get(p)
                vb = _value(b, key, c["claim_id"]) if b is not None else None
                any_value |= vb is not None
                line.append(Cell("—" if vb is None else f"{_fmt(vb)} (Δ {_delta(vb, va)})", num=True))
            if any_value:
                rows.append(line)
                if not passing:
                    kept.append(line)
    for col, label in figures.DIFF_CHANNELS:
        for p in plants:
            a = base["runs"].get(p)
            if a is None or a["df"].empty:
                continue
            line = [f"{_plain(label)}: RMS / max |Δ| against the baseline", p, Cell("(baseline)", num=True)]
            for case in others:
                b = case["runs"].get(p)
                if b is None or b["df"].empty:
                    line.append(Cell("—", num=True))
                    continue
                _, d = figures.diff_series(a["df"], b["df"], col)
                line.append(Cell(f"{_fmt(math.sqrt(float(np.mean(d * d))))} / {_fmt(float(np.max(np.abs(d))))}"
                                 if len(d) else "—", num=True))
            rows.append(line)
            kept.append(line)
    header = ["quantity", "plant", f"baseline: {base['label']}"] + [f"{c['label']} (Δ vs baseline)" for c in others]
    return Table(header, rows, f"Difference table against the baseline {base['label']}, one column per run: verdict "
                 "values (value and Δ = this − baseline) and time histories (RMS / max |Δ| over time).",
                 printed=Table(header, kept, note=_folded_note(folded, "verdict")) if folded else None)
