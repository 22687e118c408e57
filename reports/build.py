"""Build the validation report from run folders (reads results; never runs physics).

Structure (verdict first, what a reviewer reads in its first pages, the rest out of the way):

- page 1 (reports.front): one overall verdict line (with each verdict group's count), one summary
  matrix (case x criterion group, both plants, each mark with the values that did not pass), then
  every verdict that did not pass, in full; the table of contents;
- the body: "Scenarios", one page per scenario (reports.scenario_page: its key figures, each with its
  verdict mark (reports.marks), its verdicts with the rows passing on every plant folded, plant
  agreement, comparisons of several configurations (reports.comparison)), the limiter ablation and the
  extension sections (reports.sections);
- the appendices: every other figure, per scenario; then provenance (reports.provenance). Both stay in
  the PDF and its outline.

Runs are grouped into cases (reports.cases): one per run label, each flown on one or more plants.
Data flow: reports.runs.load_run (one dict per folder) -> cases -> reports.document.Document ->
reports.render.render_document (one Jinja2 template -> self-contained HTML; Typst -> PDF of the
same Document, with outline, page numbers, numbered figures and tables). The figures (the slow part) are
drawn in parallel processes (reports.pool).

Extending: add a module reports/<topic>.py with a function decorated
``@reports.sections.section_builder(order=...)`` taking the runs and returning a
reports.document.Section (or None); it is found and placed after the scenarios without editing this
file (see reports/sections.py). Another report (e.g. a campaign's) builds its own Document and calls
reports.render.render_document.
"""

from __future__ import annotations

import datetime as dt
import gc
from pathlib import Path

from reports import figures, front, pool, sections, verdicts
from reports.cases import ABLATION_SUFFIX, GROUP_ORDER, PLANT_ORDER, assign_cases, plant_key, sc_limiter_off
from reports.document import Document, Section
from reports.provenance import provenance_section
from reports.render import prepare_pdf, render_document
from reports.runs import HISTORY_COLUMNS, MODES_COLUMNS, ReportInputError, flatten, load_run, settings_of
from reports.scenario_page import ablation_section, scenario_pages, scenario_runs

__all__ = ["ABLATION_SUFFIX", "GROUP_ORDER", "HISTORY_COLUMNS", "MODES_COLUMNS", "PLANT_ORDER", "ReportInputError",
           "assign_cases", "build_document", "build_report", "flatten", "load_run", "sc_limiter_off", "settings_of"]

INTRO = ("Paper: Maneuvering Flight Control (receding-horizon LQ with pointwise relinearization and LP command "
         "limiting), flown on the paper's 7-state model (\"truth\") and on the full JSBSim F-16 (\"jsbsim\").")


def _draw(state: dict, key: tuple):
    """One task of build_document's parallel part: a scenario's figures, or one extension section."""
    kind, name = key
    if kind == "extension":
        return sections.run_builder(state["runs"], name)
    scen_cases = state["by_name"][name]
    return figures.scenario_figures(scenario_runs(scen_cases, state["plants"]), by_case=len(scen_cases) > 1)


def _draw_cost(state: dict, key: tuple) -> float:
    """Rows of history a task plots (the extension sections first: several identification figures)."""
    kind, name = key
    if kind == "extension":
        return float("inf")
    return float(sum(len(r["df"]) for r in scenario_runs(state["by_name"][name], state["plants"])))


def _in_order(cases: list[dict]) -> list[dict]:
    return sorted(cases, key=lambda c: GROUP_ORDER.index(c["group"]) if c["group"] in GROUP_ORDER else len(GROUP_ORDER))


def draw_scenario(runs: list[dict], plants: list[str]) -> list:
    """The figures of one scenario from its runs alone (every run of it, in the report's order; ``plants``:
    the report's): those build_document draws for it among all the runs (reports.early: validate draws
    them while its other runs fly)."""
    name = runs[0]["scenario"]
    if any(r["scenario"] != name for r in runs):
        raise ValueError(f"draw_scenario: runs of several scenarios given ({name}, ...)")
    cases = _in_order(assign_cases(runs))
    return _draw({"runs": runs, "plants": plants, "by_name": {name: cases}}, ("scenario", name))


def build_document(runs: list[dict], generated: str, workers: int = 1, drawn: dict | None = None,
                   meanwhile=None) -> Document:
    """The report as a Document; its figures (the slow part) drawn by ``workers`` processes
    (reports.pool: the same bytes whatever the count). ``drawn``: scenario name -> (its run folders,
    its figures) drawn already (reports.early); used where the folders are exactly this report's
    runs of that scenario, in order. ``meanwhile``: called (no argument) in this process while the
    workers draw (after them without workers)."""
    cases = assign_cases(runs)
    plants = sorted({r["plant"] for r in runs}, key=plant_key)
    cases = _in_order(cases)
    overall = front.overall_line(cases, plants, verdicts.banner_lines(cases, plants))
    scen_names = list(dict.fromkeys(c["scenario"] for c in cases))
    state = {"runs": runs, "plants": plants,
             "by_name": {name: [c for c in cases if c["scenario"] == name] for name in scen_names}}
    ready = {}
    for name, (dirs, figs) in (drawn or {}).items():
        if name in state["by_name"] and list(dirs) == [Path(r["path"]) for r in runs if r["scenario"] == name]:
            ready[("scenario", name)] = figs
    failed, builders = sections.builder_keys()  # imported here, before the workers fork
    # each extension builder a task of its own (they were one: ~4 s in one process while the other idled)
    keys = [("scenario", name) for name in scen_names if ("scenario", name) not in ready] + \
        [("extension", key) for key in builders]
    gc.collect()  # the loaded runs (~130,000 objects) out of the collector's way while the figures are drawn:
    gc.freeze()  # each figure's collections (and the forked workers', which inherit the heap) skip them (~9 % CPU)
    try:
        drawn = dict(zip(keys, pool.run_ordered(_draw, keys, state, workers, cost=lambda k: _draw_cost(state, k),
                                                meanwhile=meanwhile and (lambda finished: meanwhile()))))
    finally:
        gc.unfreeze()
    drawn.update(ready)
    body = Section("Scenarios", ["One page per scenario: its key figures, each marked with the verdicts judged on "
                                 "what it draws (paper runs: the paper's figure numbers and reference lines), then "
                                 "its verdicts (rows passing on every plant folded), plant agreement, and comparisons "
                                 "when several configurations were given. Its other figures: Appendix A."],
                   anchor="scenarios")
    appendix = Section("Appendix A: further figures", ["The figures not on the scenarios' pages (LP relaxation, "
                                                      "frozen-time closed loop and margins, plant difference, ...), "
                                                      "per scenario, each with its verdict mark."],
                       anchor="appendix-figures", css="appendix")
    for name in scen_names:
        page, more = scenario_pages(name, state["by_name"][name], plants, drawn[("scenario", name)])
        body.add(page)
        appendix.add(more)
    doc = Document("vvroll validation report", [INTRO], [overall], [body], generated,
                   front=[front.matrix(cases, plants), "What did not pass, in full (by verdict; values "
                          + " | ".join(plants) + "):", front.not_passing(cases, plants)])
    ablation = ablation_section(cases, plants)
    if ablation:
        doc.sections.append(ablation)
    doc.sections += sorted(failed + [drawn[("extension", key)] for key in builders
                                     if drawn[("extension", key)] is not None], key=lambda s: s.order)
    if appendix.subsections():
        doc.sections.append(appendix)
    prov = provenance_section(runs, cases, plants)
    prov.title, prov.css = "Appendix B: provenance", "appendix"
    doc.sections.append(prov)
    return doc


def build_report(run_dirs: list[Path], out_dir: Path, generated: str | None = None,
                 workers: int | None = None, pdf: bool = True, progress=None, early=None) -> tuple[Path, Path | None]:
    """Write report.html and report.pdf into out_dir; return their paths (pdf None if Typst
    cannot make it, the reason on stderr, or if ``pdf`` is False). ``workers``: processes
    drawing the figures (default: the CPUs this process may use; the HTML's bytes and the PDF's do not
    depend on it). ``progress``: called with a line as each stage starts
    (loading, figures, HTML, PDF), or None. ``early``: a reports.early.Drawn (runs loaded and figures drawn
    while validate flew), or None."""
    say = progress or (lambda line: None)
    if not run_dirs:
        raise ReportInputError("no run folders given")
    loaded = early.runs if early else {}
    say(f"loading {sum(Path(p) not in loaded for p in run_dirs)} run folders")
    runs = [loaded[Path(p)] if Path(p) in loaded else load_run(Path(p)) for p in run_dirs]
    generated = generated or dt.datetime.now().strftime("%Y-%m-%d %H:%M")
    workers = pool.default_workers() if workers is None else workers
    ahead = f"; {len(early.figures)} scenarios drawn while the runs flew" if early and early.figures else ""
    say(f"drawing the figures ({workers} worker process{'es' if workers > 1 else ''}{ahead})")
    # the PDF's libraries loaded while the figures are drawn (~1 s of imports off the PDF's start)
    doc = build_document(runs, generated, workers, early.figures if early else None,
                         meanwhile=prepare_pdf if pdf else None)
    return render_document(doc, Path(out_dir), "report", workers, pdf=pdf, progress=say)
