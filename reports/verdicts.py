"""Verdict tables and the banner: claims and criteria of each run, grouped as the gates are.

Groups: the paper's claims on the paper scenarios (plus the limiter ablation, paper Fig. 6's
claim that the limiter matters); the general criteria of every run (metrics.json "criteria",
harness.metrics, group "general"; a run made before they existed has none and says so);
"beyond the paper" demonstrations, counted as findings, not gates; custom runs' claim sets.
A case is one configuration (run label) of a scenario flown on one or more plants.
"""

from __future__ import annotations

import dataclasses
import math

from harness import verdict_kinds as vk
from harness.metrics import LIMITER_MATTERS
from reports.document import FAIL, INFO, PASS, WARN, BannerLine, Cell, Section, Table

NOT_EVALUATED = vk.NOT_EVALUATED
MACHINE_DEPENDENT = vk.MACHINE_DEPENDENT
FINDING, INFO_WORD, EXPECTED = vk.FINDING, vk.INFO, vk.EXPECTED  # FAILs that do not gate (harness.verdict_kinds)
GATES = {"paper claims": "gates with --strict", "general criteria": "gates with --strict",
         "beyond the paper": "findings, not gates", "custom runs' claims": "gates with --strict"}
# each kind as the tables show it: its words and its colour
TEXT = {"PASS": "PASS", "FAIL": "FAIL", FINDING: "finding (FAIL, not gating)",
        INFO_WORD: "info (machine-dependent, not gating)", EXPECTED: "expected by the ablation (FAIL, not gating)",
        NOT_EVALUATED: NOT_EVALUATED}
CSS = {"PASS": PASS, "FAIL": FAIL, FINDING: WARN, INFO_WORD: INFO, EXPECTED: INFO, NOT_EVALUATED: WARN}


def fmt(v, spec=".4g") -> str:
    try:
        f = float(v)
    except (TypeError, ValueError):
        return str(v)
    return "—" if math.isnan(f) else format(f, spec)


def gates(c: dict) -> bool:
    """Whether a FAIL of this item counts against the run (metrics.json "gating"; older runs: yes)."""
    return bool(c.get("gating", True))


def verdict_of(c: dict) -> str:
    return c.get("verdict") or ("PASS" if c.get("passed") else "FAIL")


def css_of(verdict: str) -> str:
    return {"PASS": PASS, "FAIL": FAIL}.get(verdict, WARN)


def shown(c: dict, gating: bool) -> tuple[str, str, str]:
    """(kind, text, css) of a verdict of a run that is not the limiter ablation (kind_of: any run): a FAIL
    that gates is a red FAIL; one that does not is a "finding" (amber), or "info" (plain) when
    machine-dependent; PASS and NOT EVALUATED as they are."""
    kind = vk.kind(verdict_of(c), gating, c.get("claim_id", ""), c.get("figure", ""), is_claim=False)
    return kind, TEXT[kind], CSS[kind]


def limiter_matters(run: dict) -> dict:
    """The ablation's own claim (paper Fig. 6: the same roll without the limiter exceeds 1 rad/s somewhere),
    judged on its history as validate judges it (harness.metrics.LIMITER_MATTERS)."""
    return dataclasses.asdict(LIMITER_MATTERS.judge(run["df"]))


def judged(run: dict, key: str) -> list[dict]:
    """The run's verdicts of one kind: "claims" (the ablation's own claim first) or "criteria"."""
    items = list(run["metrics"].get(key, []) or [])
    if key == "claims" and run.get("ablation"):
        items = [limiter_matters(run)] + items
    return items


def effective(run: dict, key: str, c: dict) -> dict:
    """A verdict as it counts in this report: the ablation gates on its own claim alone (as vvroll validate)."""
    if run.get("ablation") and gates(c) != (c.get("claim_id") == vk.ABLATION_CLAIM):
        return dict(c, gating=not gates(c))
    return c


def kind_of(run: dict, key: str, c: dict) -> str:
    """PASS, FAIL (gating), finding, info, expected (by the limiter ablation) or NOT EVALUATED: the kind of
    one verdict of a run (harness.verdict_kinds.kind, the rule validate's terminal counts by)."""
    ablation = bool(run.get("ablation"))
    return vk.kind(verdict_of(c), gates(c), c.get("claim_id", ""), c.get("figure", ""), is_claim=key == "claims",
                   ablation=ablation, values=vk.criteria_values(run["info"]) if ablation else None)


def value_text(c: dict) -> str:
    """The measured value with its unit, as the tables show it ("1.918 dB")."""
    unit = c.get("unit", "")
    return f"{fmt(c.get('value'))}{'' if unit in ('', '-') else ' ' + unit}"


def needs_text(c: dict) -> str:
    unit = c.get("unit", "")
    return f"{c.get('op', '')} {fmt(c.get('threshold'))}{'' if unit in ('', '-') else ' ' + unit}".strip()


def rows_for(cases: list[dict], plants: list[str], key: str) -> list[dict]:
    """One row per (case, claim): the claim and a cell per plant (value, verdict, css)."""
    rows = []
    for case in cases:
        ids = []
        for r in case["runs"].values():
            for c in judged(r, key):
                if c["claim_id"] not in [i["claim_id"] for i in ids]:
                    ids.append(c)
        for c in ids:
            cells = {}
            for p in plants:
                r = case["runs"].get(p)
                found = next((x for x in judged(r, key) if x["claim_id"] == c["claim_id"]), None) if r else None
                if found is None:
                    cells[p] = None
                    continue
                v = verdict_of(found)
                status = r["info"].get("status")
                kind = kind_of(r, key, found)
                text, css = TEXT[kind], CSS[kind]
                found = effective(r, key, found)
                cells[p] = {"value": found.get("value"), "verdict": v, "kind": kind, "css": css,
                            "gating": gates(found), "note": found.get("note", ""),
                            "text": text + ("" if status == "completed" else f" ({status})")}
            rows.append({"case": case, "claim": c, "cells": cells})
    return rows


def all_pass(row: dict) -> bool:
    return all(cell is None or cell["verdict"] == "PASS" for cell in row["cells"].values()) and \
        any(cell is not None for cell in row["cells"].values())


def folds(row: dict) -> bool:
    """Whether a verdict row folds into its table's "PASS on every plant" line: it passes everywhere and is not
    the limiter ablation's own claim (the evidence the ablation is there for: always a row of its own)."""
    return all_pass(row) and row["claim"].get("claim_id") != vk.ABLATION_CLAIM


def table_for(rows: list[dict], plants: list[str], caption: str, with_figure: bool, fold: bool = False) -> Table:
    """One row per (run, verdict): the measured value and verdict on each plant beside each other, the
    threshold, then what is judged and what happened (the verdict's note) in one text column. with_figure:
    the claim's paper figure column (for general criteria: their category). fold: the rows that PASS on
    every plant become one row per run naming each with its measured values (nothing is dropped: a
    reviewer reads what did not pass first). The run column only when the rows hold several runs. With
    fold, a print form (Table.printed): each plant's value and verdict in one cell, the figure or category
    beside the claim, the folded rows as a line naming them (their values in the HTML)."""
    several = len({id(row["case"]) for row in rows}) > 1
    header = (["run"] if several else []) + ["claim"] + \
        (["paper figure" if with_figure is True else "category"] if with_figure else []) + \
        [f"{p}: {h}" for p in plants for h in ("measured", "verdict")] + ["threshold", "what is judged: what happened"]
    body = []
    folded = {}  # case label -> ["id 1.2 | 1.3 s", ...]
    names = {}  # case label -> [id, ...]: the print's fold (values in the HTML)
    if fold:
        for row in rows:
            if folds(row):
                c = row["claim"]
                values = " | ".join(fmt(cell["value"]) if cell else "—" for cell in row["cells"].values())
                unit = c.get("unit", "")
                folded.setdefault(row["case"]["label"], []).append(
                    f"{c['claim_id']} {values}{'' if unit in ('', '-') else ' ' + unit}")
                names.setdefault(row["case"]["label"], []).append(c["claim_id"])
        rows = [row for row in rows if not folds(row)]
    for row in rows:
        c = row["claim"]
        line = ([row["case"]["label"]] if several else []) + [c["claim_id"]] + \
            ([c.get("figure", "")] if with_figure else [])
        for p in plants:
            cell = row["cells"][p]
            line += [Cell("—", WARN, True), Cell("not run", WARN)] if cell is None else \
                [Cell(fmt(cell["value"]), INFO, True), Cell(cell["text"], cell["css"])]
        line.append(f"{c.get('op', '')} {fmt(c.get('threshold'))} {c.get('unit', '')}")
        notes = list(dict.fromkeys(f"{p}: {cell['note']}" if len(plants) > 1 else cell["note"]
                                   for p, cell in row["cells"].items() if cell and cell.get("note")))
        line.append(c.get("description", "") + (": " + "; ".join(notes) if notes else ""))
        body.append(line)
    printed = [_condensed(line, several, bool(with_figure), len(plants)) for line in body]
    fold_lines = []
    for label, items in folded.items():
        text = f"{len(items)} PASS on every plant ({' | '.join(plants)})" + (f", {label}" if several else "")
        body.append(([label] if several else []) + [Cell("folded", PASS)] + [""] * (len(header) - 2 - several) +
                    [Cell(f"{text}: " + "; ".join(items), PASS)])
        fold_lines.append(f"{text}: " + ", ".join(names[label]) + ".")
    widths = ([10] if several else []) + [16] + ([7] if with_figure else []) + [6, 8] * len(plants) + [8]
    widths.append(max(20, 100 - sum(widths)))
    if not fold:
        return Table(header, body, caption, widths=widths)
    print_header = (["run"] if several else []) + ["claim"] + [f"{p}: measured, verdict" for p in plants] + \
        ["threshold", "what is judged: what happened"]
    print_widths = ([12] if several else []) + [17] + [13] * len(plants) + [8]
    print_widths.append(100 - sum(print_widths))
    return Table(header, body, caption, widths=widths,
                 printed=Table(print_header, printed, widths=print_widths,
                               note=" ".join(["Folded (their values in the HTML report):"] + fold_lines)
                               if fold_lines else ""))


def _condensed(line: list, several: bool, with_figure: bool, n_plants: int) -> list:
    """A verdict row in print: the paper figure (or category) beside the claim's name, each plant's
    measured value and verdict in one cell (the same words), the threshold and what happened."""
    at = int(several)
    claim, figure = line[at], (line[at + 1] if with_figure else "")
    plant_cells = line[at + 1 + with_figure:at + 1 + with_figure + 2 * n_plants]
    merged = [Cell(f"{value.text} {verdict.text}" if value.text != "—" else verdict.text, verdict.css)
              for value, verdict in zip(plant_cells[::2], plant_cells[1::2])]
    return line[:at] + [f"{claim} ({figure})" if figure else claim] + merged + line[-2:]


def banner_line(group: str, rows: list[dict], plants: list[str]) -> BannerLine:
    """'27/27 PASS on both plants' or per-plant counts, with the gating FAILs, findings (FAILs that do
    not gate), info (machine-dependent) and not evaluated counted apart; each listed as a detail line."""
    counts = {}
    gated, others = [], {}
    for row in rows:
        for p, cell in row["cells"].items():
            if cell is None:
                continue
            n = counts.setdefault(p, {"PASS": 0, "FAIL": 0, FINDING: 0, EXPECTED: 0, INFO_WORD: 0, NOT_EVALUATED: 0,
                                      "total": 0})
            n["total"] += 1
            kind = cell.get("kind") or (cell["verdict"] if cell["verdict"] != "FAIL" or cell["gating"] else FINDING)
            n[kind if kind in n else NOT_EVALUATED] += 1
            if kind != "PASS":
                c = row["claim"]
                where = f"{row['case']['label']} on {p}"
                if kind == "FAIL":
                    gated.append(f"{where}: {c['claim_id']} {cell['text']} ({fmt(cell['value'])} "
                                 f"{c.get('unit', '')}, needs {c.get('op', '')} {fmt(c.get('threshold'))})"
                                 + (f": {cell['note']}" if cell.get("note") else ""))
                else:  # not evaluated, a finding, expected or info: one line per claim
                    others.setdefault(f"{c['claim_id']} {cell['text']}", []).append(where)
    if not counts:
        return BannerLine(group, "none in these runs", WARN, GATES.get(group, ""))
    # gating FAILs one by one first; the rest grouped by claim ("real_time_margin info ... on 14 runs")
    details = gated[:12] + ([f"… and {len(gated) - 12} more gating FAILs (see the verdict tables)"]
                            if len(gated) > 12 else [])
    for what, wheres in others.items():
        names = ", ".join(wheres[:3]) + (f", … ({len(wheres) - 3} more)" if len(wheres) > 3 else "")
        details.append(f"{what} on {len(wheres)} run{'s' * (len(wheres) != 1)}: {names}")
    shown_plants = [p for p in plants if p in counts]
    pairs = {(counts[p]["PASS"], counts[p]["total"]) for p in shown_plants}
    if len(pairs) == 1:
        npass, total = pairs.pop()
        where = {1: f"on {shown_plants[0]}", 2: "on both plants"}.get(len(shown_plants),
                                                                      f"on all {len(shown_plants)} plants")
        headline = f"{npass}/{total} PASS {where}"
    else:
        headline = ", ".join(f"{p} {counts[p]['PASS']}/{counts[p]['total']} PASS" for p in shown_plants)
    total_of = {k: sum(counts[p][k] for p in shown_plants) for k in ("FAIL", FINDING, EXPECTED, INFO_WORD, NOT_EVALUATED)}
    extra = [f"{total_of['FAIL']} FAIL"] * bool(total_of["FAIL"]) + \
        [f"{total_of[FINDING]} finding{'s' * (total_of[FINDING] != 1)}"] * bool(total_of[FINDING]) + \
        [f"{total_of[EXPECTED]} expected by the ablation"] * bool(total_of[EXPECTED]) + \
        [f"{total_of[INFO_WORD]} info"] * bool(total_of[INFO_WORD]) + \
        [f"{total_of[NOT_EVALUATED]} not evaluated"] * bool(total_of[NOT_EVALUATED])
    if extra:
        headline += " (" + ", ".join(extra) + ")"
    css = FAIL if total_of["FAIL"] else (WARN if total_of[FINDING] or total_of[NOT_EVALUATED] else PASS)
    return BannerLine(group, headline, css, GATES.get(group, ""), details)


def scenario_verdicts(cases: list[dict], plants: list[str]) -> Section:
    """Every verdict of one scenario's runs: its claims and its general criteria, the rows that pass on
    every plant folded (named, with their values, in one row per run)."""
    sec = Section("Verdicts of this scenario")
    claims = rows_for(cases, plants, "claims")
    if claims:
        sec.add(table_for(claims, plants, "Claims of this scenario's runs (rows passing on every plant folded).",
                          True, fold=True))
    crit = rows_for(cases, plants, "criteria")
    sec.add(table_for(crit, plants, "General criteria of this scenario's runs (rows passing on every plant folded).",
                      "category", fold=True) if crit else
            "These runs carry no general criteria (their metrics.json predates them).")
    return sec


def findings_line(cases: list[dict], plants: list[str]) -> BannerLine:
    """Beyond-the-paper demonstrations: how many, and whether any of their verdicts failed (findings)."""
    failed = sorted({row["claim"]["claim_id"] for case in cases
                     for row in rows_for([case], plants, "claims") + rows_for([case], plants, "criteria")
                     for c in row["cells"].values() if c is not None and c["verdict"] == "FAIL"})
    n = len(cases)
    return BannerLine("beyond the paper", f"{n} demonstration{'s' * (n != 1)}" +
                      (f", {len(failed)} verdicts with findings" if failed else ", every verdict PASS"),
                      WARN if failed else INFO, GATES["beyond the paper"])


def runs_line(runs: list[dict]) -> BannerLine:
    bad = [r for r in runs if r["info"].get("status") != "completed"]
    plants = list(dict.fromkeys(r["plant"] for r in sorted(runs, key=lambda r: r["plant"] != "truth")))
    if not bad:
        return BannerLine("runs", f"{len(runs)} run{'s' * (len(runs) != 1)} on {', '.join(plants)}, all completed",
                          PASS)
    return BannerLine("runs", f"{len(bad)} of {len(runs)} runs did not complete", FAIL, "",
                      [f"{r['label']} on {r['plant']}: {r['info'].get('message', r['info'].get('status'))}"
                       for r in bad])


def banner_lines(cases: list[dict], plants: list[str]) -> list[BannerLine]:
    """One line per verdict group: the paper's claims (paper scenarios), the general criteria (every run),
    the beyond-the-paper demonstrations, custom runs' claim sets, and the runs' completion."""
    by_group = {g: [c for c in cases if c["group"] == g] for g in ("paper", "beyond the paper", "custom")}
    banner = []
    if by_group["paper"]:
        banner.append(banner_line("paper claims", rows_for(by_group["paper"], plants, "claims"), plants))
    crit_rows = rows_for(cases, plants, "criteria")
    banner.append(banner_line("general criteria", crit_rows, plants) if crit_rows else
                  BannerLine("general criteria", "not evaluated: these runs' metrics.json has no \"criteria\" (made "
                             "before the general criteria existed)", WARN, GATES["general criteria"]))
    if by_group["beyond the paper"]:
        banner.append(findings_line(by_group["beyond the paper"], plants))
    custom_rows = rows_for(by_group["custom"], plants, "claims")
    if custom_rows:
        banner.append(banner_line("custom runs' claims", custom_rows, plants))
    banner.append(runs_line([r for c in cases for r in c["runs"].values()]))
    return banner
