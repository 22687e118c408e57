"""One scenario's page in the report's body, and its figures that go to the appendix.

The page: the description and what was flown, the key figures (the manoeuvre's own, plus any other
figure whose verdicts did not all pass, up to reports.figures.KEY_COUNT; each with its verdict mark),
then the scenario's verdicts (rows passing on every plant folded), the plant agreement and, with several
configurations, the comparison (reports.comparison). The remaining figures (LP relaxation, closed
loop, margins, plant difference, ...) go to the appendix under the scenario's name.
"""

from __future__ import annotations

import math

import numpy as np

from reports import figures, verdicts
from reports.cases import ABLATION_SUFFIX, plant_key, sc_limiter_off
from reports.comparison import _plain, comparison_section
from reports.document import Cell, Section, Table
from reports.verdicts import fmt as _fmt


def agreement_table(truth: dict, jsb: dict) -> Table:
    rows, channels, largest = [], [], []
    for col, label in figures.DIFF_CHANNELS:
        t, d = figures.diff_series(truth["df"], jsb["df"], col)
        if len(d):
            i = int(np.argmax(np.abs(d)))
            rows.append([_plain(label), Cell(_fmt(math.sqrt(float(np.mean(d * d)))), num=True),
                         Cell(_fmt(abs(d[i])), num=True), Cell(f"{t[i]:.2f}", num=True)])
            channels.append(_plain(label))
            largest.append(Cell(f"{_fmt(abs(d[i]))} ({t[i]:.2f} s)", num=True))
    # in print one row: each channel's largest difference and its time (the RMS in the HTML)
    printed = Table(channels, [largest], note="In print: each channel's largest |difference| and its time; the RMS "
                    "differences in the HTML report.") if rows else None
    return Table(["channel", "RMS difference", "max |difference|", "time of max (s)"], rows,
                 f"Plant agreement, JSBSim − truth ({truth['label']}).", printed=printed)


def scenario_runs(scen_cases: list[dict], plants: list[str]) -> list[dict]:
    return [r for c in scen_cases for p in plants for r in [c["runs"].get(p)] if r is not None]


def title_of(name: str, scen_cases: list[dict]) -> str:
    label = scen_cases[0]["label"]
    return f"{name} ({len(scen_cases)} configurations)" if len(scen_cases) > 1 else \
        (label if label.startswith(name) else f"{label} (scenario {name})")


def scenario_pages(name: str, scen_cases: list[dict], plants: list[str], figs=None) -> tuple[Section, Section | None]:
    """(the scenario's section in the body, its appendix section of the other figures or None).
    figs: the scenario's figures when drawn already (build_document draws them in parallel)."""
    runs = scenario_runs(scen_cases, plants)
    info = runs[0]["info"]
    sc = info["scenario"]
    title = title_of(name, scen_cases)
    facts = [f"group: {sc.get('group', 'custom')}; claim set: {sc.get('claims') or 'none'}; "
             f"duration {sc.get('duration_s')} s; plants: {', '.join(sorted({r['plant'] for r in runs}, key=plant_key))}"]
    for f in sc.get("failures", []) or []:
        facts.append(f"failure: {f.get('surface')} to {f.get('fraction')} at t = {f.get('t_s')} s "
                     f"(controller: {sc.get('controller', {}).get('failure_knowledge', 'switch')})")
    if len(scen_cases) > 1:
        facts += [f"configuration {i + 1}: {c['label']}" + (" (baseline)" if i == 0 else "")
                  for i, c in enumerate(scen_cases)]
    sec = Section(title, [sc.get("description", "") or "(no description)", "; ".join(facts) + "."], css="page")
    if figs is None:
        figs = figures.scenario_figures(runs, by_case=len(scen_cases) > 1)
    if sc_limiter_off(info):
        for f in figs:
            f.caption += " Flown without the LP limiter (the ablation of paper Fig. 6)."
    key = [f for f in figs if f.key]
    rest = [f for f in figs if not f.key]
    sec.add(*key)
    if rest:
        sec.add(f"Further figures of this scenario ({len(rest)}): in the appendix, under {title}.")
    sec.add(verdicts.scenario_verdicts(scen_cases, plants))
    for case in scen_cases:
        t, j = case["runs"].get("truth"), case["runs"].get("jsbsim")
        if t is not None and j is not None and not t["df"].empty and not j["df"].empty:
            sec.add(agreement_table(t, j))
    if len(scen_cases) > 1:
        sec.add(comparison_section(scen_cases, plants))
    appendix = Section(title, list(rest)) if rest else None
    return sec, appendix


def ablation_section(cases: list[dict], plants: list[str]) -> Section | None:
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
