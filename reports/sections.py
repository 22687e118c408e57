"""Extension hook: sections other work streams add to the run report without editing build.py.

Write a module ``reports/<topic>.py`` with one or more functions decorated by
``@section_builder(order=...)``; each takes the report's runs and returns a
reports.document.Section, or None when it has nothing to say about these runs::

    from reports.document import Section, Table
    from reports.sections import section_builder

    @section_builder(order=40)
    def identified_derivatives(runs):
        rows = [...]                      # from r["info"], r["df"], r["path"] / "ident.csv", ...
        return Section("Identified derivatives", [Table(["derivative", "truth", "identified"], rows)]) \
            if rows else None

Each run is a dict (reports.runs.load_run plus the case keys): "path", "info" (run.json),
"df" (history.csv), "modes" (modes.csv), "metrics" (metrics.json), "scenario", "plant",
"label" (display name of the configuration), "case_index". Figures: reports.plots
(make_series, overlay, png_b64) and document.Figure. The builders' sections go after the
scenario sections and before the appendices, sorted by (order, module, function name); every module
in the reports package is imported to find them. A builder that raises is reported in the
document as a section saying so (the rest of the report is still built). Each builder runs as a task
of its own in the report's figure processes (reports.pool: builder_keys, run_builder), beside the
scenarios' figures: what it returns is the section; a change it makes to the runs does not reach the
rest of the report.
"""

from __future__ import annotations

import importlib
import pkgutil
import traceback
from typing import Callable

from reports.document import Section

BUILDERS: list[tuple[int, str, Callable]] = []
CORE_MODULES = {"build", "cases", "comparison", "document", "figures", "front", "marks", "plots", "provenance",
                "render", "runs", "scenario_page", "sections", "verdicts"}


def section_builder(order: int = 50):
    """Register fn(runs) -> Section | None as an extension section of the run report."""
    def register(fn):
        key = f"{fn.__module__}.{fn.__qualname__}"
        if key not in {k for _, k, _ in BUILDERS}:
            BUILDERS.append((order, key, fn))
        return fn
    return register


def discover() -> list[Section]:
    """Import every module of the reports package so their builders register; a module that
    fails to import becomes a section saying so (returned), not a failed report."""
    import reports
    failed = []
    for mod in pkgutil.iter_modules(reports.__path__):
        if mod.name not in CORE_MODULES:
            try:
                importlib.import_module(f"reports.{mod.name}")
            except Exception as exc:
                last = traceback.format_exception_only(type(exc), exc)[-1].strip()
                failed.append(Section(f"reports.{mod.name}: module failed to import",
                                      [f"Its sections are missing from this report: {last}."]))
    return failed


def builder_keys() -> tuple[list[Section], list[str]]:
    """(the sections of modules that failed to import, every builder's key in the order its section goes)."""
    failed = discover()
    return failed, [key for _, key, _ in sorted(BUILDERS, key=lambda b: (b[0], b[1]))]


def run_builder(runs: list[dict], key: str) -> Section | None:
    """The section of the builder registered as ``key`` (its order set), None if it has nothing to say, or
    a section saying that it raised."""
    order, _, fn = next(b for b in BUILDERS if b[1] == key)
    try:
        section = fn(runs)
    except Exception as exc:  # an extension's bug must not cost the whole report
        last = traceback.format_exception_only(type(exc), exc)[-1].strip()
        section = Section(f"{key}: section failed", [f"The section builder {key} raised {last}."])
    if section is not None:
        section.order = order
    return section


def extension_sections(runs: list[dict]) -> list[Section]:
    failed, keys = builder_keys()
    return failed + [s for s in (run_builder(runs, key) for key in keys) if s is not None]
