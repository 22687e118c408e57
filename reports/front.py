"""The report's first page: one overall verdict line, one summary matrix, what did not pass in full.

The overall line: FAIL when any verdict that gates fails (a paper claim of a paper scenario, a gating
general criterion, the ablation's limiter_matters) or a run did not complete; else PASS, with the
findings (FAILs that do not gate), the FAILs expected by the limiter ablation, info (machine-dependent) and
NOT EVALUATED counted apart, by the rule validate's terminal counts by (harness.verdict_kinds). Its detail
lines are the groups' counts (reports.verdicts.banner_line headlines).

The matrix: one row per case (run label), one column per criterion group (the paper's claims, then the
general criteria's categories gathered into groups), both plants in each cell: the group's worst mark
(✓ PASS, ✗ FAIL, ▲ finding, ◇ expected by the ablation, ○ NOT EVALUATED, i info), how many of its verdicts pass, and every verdict
that did not pass with its measured value on each plant ("disk_gain_margin 1.92 | 1.85 dB").

Below it, every verdict that did not pass, grouped by verdict: its kind, what it needs, and each run
with its measured values, in full (never cut off).
"""

from __future__ import annotations

from reports import marks, verdicts
from reports.document import FAIL, PASS, WARN, BannerLine, BulletList, Cell, Table
from reports.verdicts import fmt

# general criteria categories (metrics.json "figure" of a criterion) -> the matrix's groups
GROUPS = (("run & departure", ("run", "departure")), ("stability & margins", ("stability", "margins")),
          ("handling qualities", ("handling qualities",)), ("tracking", ("roll", "alpha", "beta", "p", "hold",
                                                                          "coupling")),
          ("surfaces", ("surfaces",)), ("other", ()))
PAPER_GROUP = "paper claims"
WIDTH = {"run": 10, PAPER_GROUP: 14, "run & departure": 6.5, "stability & margins": 18, "handling qualities": 10,
         "tracking": 20, "surfaces": 9, "other": 12}  # relative column widths of the matrix


def group_of(key: str, c: dict) -> str:
    if key == "claims":
        return PAPER_GROUP
    category = c.get("figure", "")
    return next((g for g, cats in GROUPS if category in cats), GROUPS[-1][0])


def _judged(case: dict, plants: list[str]):
    """(group, plant, kind, verdict) of every verdict of the case's runs."""
    for p in plants:
        r = case["runs"].get(p)
        if r is None:
            continue
        for key in ("claims", "criteria"):
            for c in verdicts.judged(r, key):
                yield group_of(key, c), p, verdicts.kind_of(r, key, c), verdicts.effective(r, key, c)


def matrix(cases: list[dict], plants: list[str]) -> Table:
    """The summary matrix: case x criterion group, both plants per cell, failing values in the cell."""
    groups = [PAPER_GROUP] + [g for g, _ in GROUPS]
    seen = {g: False for g in groups}
    rows = []
    for case in cases:
        cells = {g: [] for g in groups}
        for g, p, kind, c in _judged(case, plants):
            cells[g].append((p, kind, c))
            seen[g] = True
        status = [r["info"].get("status") for r in case["runs"].values()]
        label = case["label"] + ("" if all(s == "completed" for s in status) else
                                 " (" + ", ".join(f"{p}: {r['info'].get('status')}" for p, r in case["runs"].items()
                                                  if r["info"].get("status") != "completed") + ")")
        row = [Cell(label, FAIL if any(s != "completed" for s in status) else "")]
        for g in groups:
            row.append(_cell(cells[g], plants))
        rows.append(row)
    shown = [g for g in groups if seen[g]]
    keep = [0] + [1 + groups.index(g) for g in shown]
    plant_note = " | ".join(plants)
    total = sum(WIDTH[h] for h in ["run"] + shown)
    return Table(["run"] + shown, [[row[i] for i in keep] for row in rows],
                 f"Every run's verdicts by group ({plant_note} in each cell): the worst mark, how many pass, each "
                 "verdict that did not pass with its measured value.",
                 "✓ PASS · ✗ FAIL (gates) · ▲ finding (a FAIL that does not gate) · ◇ expected by the limiter "
                 "ablation (a FAIL of what the removed limiter guards) · ○ NOT EVALUATED · "
                 "i info (machine-dependent, not gating). Each case's verdicts in full: its page in Scenarios.",
                 css="matrix", widths=[round(100 * WIDTH[h] / total, 1) for h in ["run"] + shown])


def _values(c_by_plant: dict, plants: list[str]) -> str:
    """'1.92 dB' when the plants agree to the shown digits, else '1.92 | 1.85 dB' (plants in order)."""
    texts = [fmt(c_by_plant[p].get("value"), ".3g") if p in c_by_plant else "—" for p in plants]
    if len(set(texts)) == 1:
        texts = texts[:1]
    unit = next(iter(c_by_plant.values())).get("unit", "")
    return " | ".join(texts) + ("" if unit in ("", "-") else f" {unit}")


def _cell(items: list, plants: list[str]) -> Cell:
    """A matrix cell: the worst mark and the count passing, then each verdict that did not pass with its
    measured value(s) (NOT EVALUATED: its id only; it has no value)."""
    if not items:
        return Cell("—")
    kind = marks.worst(k for _, k, _ in items)
    npass = sum(k == "PASS" for _, k, _ in items)
    bad = {}  # (claim, kind) -> {plant: verdict}
    for p, k, c in items:
        if k != "PASS":
            bad.setdefault((c["claim_id"], k), {})[p] = c
    here = [p for p in plants if any(p == q for q, _, _ in items)]
    parts = []
    for (cid, k), by_plant in sorted(bad.items(), key=lambda kv: -marks.SEVERITY.get(kv[0][1], 2)):
        parts.append(f"{marks.SYMBOL[k]}\u00a0{cid}" + ("" if k == verdicts.NOT_EVALUATED else
                                                   f" {_values(by_plant, here)}"))
    return Cell(f"{marks.SYMBOL[kind]}\u00a0{npass}/{len(items)}" + ("\n" + "; ".join(parts) if parts else ""),
                marks.CSS[kind])


def overall_line(cases: list[dict], plants: list[str], group_lines: list[BannerLine]) -> BannerLine:
    """One line: PASS or FAIL over every gating verdict and every run's completion, with the groups'
    headlines as its details."""
    counts = {k: 0 for k in ("FAIL", verdicts.FINDING, verdicts.EXPECTED, verdicts.INFO_WORD, verdicts.NOT_EVALUATED,
                             "PASS")}
    gated = []
    for case in cases:
        for g, p, kind, c in _judged(case, plants):
            counts[kind if kind in counts else verdicts.NOT_EVALUATED] += 1
            if kind == "FAIL":
                gated.append(f"{case['label']} on {p}: {c['claim_id']} {verdicts.value_text(c)} "
                             f"(needs {verdicts.needs_text(c)})")
    runs = [r for c in cases for r in c["runs"].values()]
    incomplete = [r for r in runs if r["info"].get("status") != "completed"]
    not_gating = (f"not gating: {counts[verdicts.FINDING]} findings, "
                  + (f"{counts[verdicts.EXPECTED]} expected by the ablation, " if counts[verdicts.EXPECTED] else "")
                  + f"{counts[verdicts.INFO_WORD]} info, {counts[verdicts.NOT_EVALUATED]} not evaluated")
    where = {1: f"on {plants[0]}", 2: "on both plants"}.get(len(plants), f"on all {len(plants)} plants")
    if gated or incomplete:
        what = ([f"{len(gated)} gating FAIL{'s' * (len(gated) != 1)}"] if gated else []) + \
            ([f"{len(incomplete)} run{'s' * (len(incomplete) != 1)} did not complete"] if incomplete else [])
        headline = f"FAIL — {', '.join(what)} ({len(runs)} runs; {not_gating})"
        css = FAIL
    else:
        headline = (f"PASS — every gating verdict passes {where}, all {len(runs)} runs completed "
                    f"({counts['PASS']} verdicts PASS; {not_gating})")
        css = PASS if not counts[verdicts.FINDING] else WARN
    details = gated + [" · ".join(f"{line.group}: {line.headline}" for line in group_lines)]
    return BannerLine("overall verdict", headline, css, "", details)


def not_passing(cases: list[dict], plants: list[str]) -> BulletList:
    """Every verdict that did not pass, by verdict and kind, each run named with its values, in full (what
    happened in words, the verdict's note: in the scenario's table)."""
    by_claim = {}  # (claim, kind) -> (verdict, [text])
    for case in cases:
        per = {}
        for g, p, kind, c in _judged(case, plants):
            if kind != "PASS":
                per.setdefault((c["claim_id"], kind), (c, {}))[1][p] = c
        for key, (c, found) in per.items():
            values = "" if key[1] == verdicts.NOT_EVALUATED else " " + _values(found, plants)
            by_claim.setdefault(key, (c, []))[1].append(f"{case['label']}{values}")
    items = []
    for (cid, kind), (c, where) in sorted(by_claim.items(), key=lambda kv: (-marks.SEVERITY.get(kv[0][1], 2),
                                                                            kv[0][0])):
        items.append(f"{marks.SYMBOL[kind]} {cid} — {marks.WORD[kind]}, needs {verdicts.needs_text(c)} "
                     f"({' | '.join(plants)}), on {len(where)} run{'s' * (len(where) != 1)}: " + "; ".join(where))
    return BulletList(items or ["Every verdict of every run passes."], css="not-passing")
