"""Verdict marks on the figures: each figure carries the worst of the verdicts judged on what it draws.

A verdict is judged on a figure when the figure draws its target (metrics.json "target": the band,
bound or line on the judged signal; reports.figures draws exactly those), when it is a paper claim of
the paper figure the plot reproduces ("figure": "Fig. 4"), or when its category is one the figure
shows without a target (the margins figure: disk_gain_margin / disk_phase_margin and the multi-loop
margin, whose thresholds it draws). Severity, worst first: FAIL (gates), finding (a FAIL that does not gate),
NOT EVALUATED, info (machine-dependent), PASS. A figure on which nothing is judged has no mark.
"""

from __future__ import annotations

from reports import verdicts
from reports.document import FAIL, INFO, PASS, WARN, Figure, Mark
from reports.verdicts import EXPECTED, FINDING, INFO_WORD, NOT_EVALUATED

# expected: a FAIL of the limiter ablation that is the effect of what it removed (harness.verdict_kinds)
SEVERITY = {"FAIL": 4, FINDING: 3, NOT_EVALUATED: 2, EXPECTED: 1.5, INFO_WORD: 1, "PASS": 0}
SYMBOL = {"FAIL": "✗", NOT_EVALUATED: "○", FINDING: "▲", EXPECTED: "◇", INFO_WORD: "i", "PASS": "✓"}
CSS = {"FAIL": FAIL, NOT_EVALUATED: "ne", FINDING: WARN, EXPECTED: INFO, INFO_WORD: INFO, "PASS": PASS}
WORD = {"FAIL": "FAIL", NOT_EVALUATED: "NOT EVALUATED", FINDING: "finding (FAIL, not gating)",
        EXPECTED: "expected by the ablation (FAIL, not gating)", INFO_WORD: "info (machine-dependent)", "PASS": "PASS"}


def judged_on(fig: Figure, c: dict, key: str, paper_run: bool) -> bool:
    """Whether verdict c (of kind key: "claims" or "criteria") is judged on what fig draws."""
    if key == "claims" and fig.paper_figure and c.get("figure") == fig.paper_figure:
        return True
    t = c.get("target")
    if t and (key == "criteria" or paper_run) and (t.get("table", "history"), t.get("signal")) in fig.signals:
        return True
    return key == "criteria" and bool(fig.categories) and c.get("figure") in fig.categories


def worst(kinds) -> str:
    return max(kinds, key=lambda k: SEVERITY.get(k, SEVERITY[NOT_EVALUATED]), default="PASS")


def mark_of(fig: Figure, runs: list[dict], paper_run: bool) -> Mark | None:
    """The figure's mark from the runs it draws (their labels and plants name where a verdict failed)."""
    judged = []  # (kind, verdict, where)
    for r in runs:
        for key in ("claims", "criteria"):
            for c in verdicts.judged(r, key):
                if judged_on(fig, c, key, paper_run):
                    judged.append((verdicts.kind_of(r, key, c), c, f"{r.get('label', r['scenario'])} · {r['plant']}"
                                   if len({x.get('label') for x in runs}) > 1 else r["plant"]))
    if not judged:
        return None
    kind = worst(k for k, _, _ in judged)
    failing = {}  # (claim, kind) -> [(value, where)]
    for k, c, where in judged:
        if k != "PASS":
            failing.setdefault((c["claim_id"], k), (c, []))[1].append(f"{verdicts.value_text(c)} ({where})")
    items = [f"{cid} {WORD[k]}: {', '.join(values)}; needs {verdicts.needs_text(c)}"
             for (cid, k), (c, values) in sorted(failing.items(), key=lambda kv: -SEVERITY.get(kv[0][1], 2))]
    ids = list(dict.fromkeys(c["claim_id"] for _, c, _ in judged))
    npass = sum(k == "PASS" for k, _, _ in judged)
    headline = (f"{WORD[kind]}: {npass}/{len(judged)} verdicts judged on this figure pass"
                if kind != "PASS" else f"PASS: all {len(judged)} verdicts judged on this figure ({', '.join(ids)})")
    return Mark(kind, CSS[kind], SYMBOL[kind], headline, items)


def mark_figures(figs: list[Figure], runs: list[dict], paper_run: bool) -> list[Figure]:
    for f in figs:
        f.mark = mark_of(f, runs, paper_run)
    return figs
