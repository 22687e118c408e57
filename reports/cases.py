"""Runs grouped into cases: one case per run label (run.json "label"; for older runs the scenario
name, plus a digest of the settings that differ when several runs share a name), each flown on one
or more plants. Series in the plots are (case, plant); several cases of one scenario are compared.
"""

from __future__ import annotations

import hashlib

from harness.verdict_kinds import ABLATION_SUFFIX, is_ablation  # noqa: F401 (reports.build exports the suffix)
from reports.runs import settings_of

GROUP_ORDER = ("paper", "beyond the paper", "custom")
PLANT_ORDER = ("truth", "jsbsim")


def _compact(value: str) -> str:
    """A flattened setting's JSON text made short for a label: no quotes, spaces or braces."""
    return value.translate(str.maketrans("", "", "\"{} "))


def plant_key(p: str):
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
        r["ablation"] = is_ablation(r["info"])  # the rule validate counts by (harness.verdict_kinds)
    return cases


def sc_limiter_off(info: dict) -> bool:
    return info["scenario"].get("controller", {}).get("limiter") is False


