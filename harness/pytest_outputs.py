"""What the pytest plugin writes besides pass/fail (harness.pytest_plugin; docs/pytest.md).

* JUnit XML: pytest's default family, xunit2, has no per-test-case ``<properties>`` (pytest's
  ``record_property`` warns for that reason), and its default ``junit_logging = no`` writes no
  captured output. The plugin appends its own ``<system-out>`` to each vvroll test case: one line
  per verdict with its measured value at full precision, unit, operator, threshold, gating and note,
  after the run's status and folder. CI tools (Jenkins, GitLab, Azure DevOps) show a test case's
  system-out beside its result.
* ``<xml stem>.vvroll.csv`` beside the XML (``--junitxml=j.xml`` -> ``j.vvroll.csv``): every
  verdict of the session, one row each, with node id, plant, label, status and run folder (for a
  dashboard; the columns of harness.api.Result.verdicts() plus those).
* ``<--vvroll-out>/vvroll-session.json``: the runs of the last session into that folder.
* ``--vvroll-report DIR``: one report (report.html, report.pdf) of the session's runs.
"""

from __future__ import annotations

import csv
import datetime as dt
import json
import math
import xml.etree.ElementTree as ET
from pathlib import Path

VERDICT_COLUMNS = ("claim_id", "figure", "description", "value", "unit", "op", "threshold", "passed", "verdict",
                   "group", "gating", "note")
CSV_COLUMNS = ("nodeid", "kind", "plant", "label", "status", "run_dir") + VERDICT_COLUMNS


def _value(v) -> str:
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return "nan"
    return repr(float(v)) if isinstance(v, (int, float)) and not isinstance(v, bool) else str(v)


def system_out_text(record: dict) -> str:
    """The test case's system-out: status, folder, then ``VERDICT group claim_id = value unit (op
    threshold; gating) note`` per verdict."""
    message = record["message"] if record["message"] != record["status"] else ""
    lines = [f"vvroll {record['kind']}: {record['label']} on {record['plant']}: {record['status']}"
             f"{': ' + message if message else ''}", f"run folder: {record['run_dir']}"]
    for c in record["verdicts"]:
        unit = "" if c["unit"] in ("", "-") else f" {c['unit']}"
        gate = "gating" if c["gating"] else "not gating"
        note = f"  {c['note']}" if c.get("note") else ""
        lines.append(f"{c['verdict']} {c['group']} {c['claim_id']} = {_value(c['value'])}{unit} "
                     f"({c['op']} {_value(c['threshold'])}; {gate}){note}")
    return "\n".join(lines) + "\n"


def _junit(config):
    """pytest's JUnit XML writer of this session, or None (no --junitxml, or its internals moved)."""
    try:
        from _pytest.junitxml import xml_key
    except ImportError:  # pragma: no cover
        return None
    return config.stash.get(xml_key, None)


def add_system_out(config, report, record: dict) -> None:
    xml = _junit(config)
    if xml is None:
        return
    node = ET.Element("system-out")
    node.text = system_out_text(record)
    xml.node_reporter(report).append(node)


def companion_csv_path(config) -> Path | None:
    xmlpath = getattr(config.option, "xmlpath", None)
    if not xmlpath or _junit(config) is None:
        return None
    p = Path(xmlpath).resolve()
    return p.with_name(p.stem + ".vvroll.csv")


def write_companion_csv(config, records: list[dict]) -> None:
    path = companion_csv_path(config)
    if path is None:
        return
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "w", newline="", encoding="utf-8") as fh:
        w = csv.writer(fh)
        w.writerow(CSV_COLUMNS)
        for r in records:
            for c in r["verdicts"]:
                w.writerow([r[k] for k in CSV_COLUMNS[:6]] + [_value(c.get(k)) if k in ("value", "threshold")
                                                             else c.get(k) for k in VERDICT_COLUMNS])


def write_session_file(path: Path, records: list[dict]) -> None:
    from harness.rundir import write_atomic
    path.parent.mkdir(parents=True, exist_ok=True)
    runs = [{"nodeid": r["nodeid"], "kind": r["kind"], "plant": r["plant"], "label": r["label"], "status": r["status"],
             "run_dir": r["run_dir"], "gating_failed": sum(c["verdict"] == "FAIL" and c["gating"] for c in r["verdicts"])}
            for r in records]
    write_atomic(path, json.dumps({"written": dt.datetime.now(dt.timezone.utc).isoformat(timespec="seconds"),
                                   "runs": runs}, indent=2))


def build_session_report(records: list[dict], out: Path) -> tuple[tuple, str, list[str]]:
    """(paths built, "" or why not, the warnings the build raised): the report of every run folder of
    the session. Warnings (e.g. a library's deprecation warning) are recorded, not raised,
    so ``-W error`` cannot cost the report, and the summary shows them."""
    import warnings
    run_dirs = [Path(r["run_dir"]) for r in records if r["kind"] == "run" and (Path(r["run_dir"]) / "run.json").is_file()]
    if not run_dirs:
        return (), "no run folder to report on", []
    from harness.cli.runs import build_report_into
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            built, why = tuple(p for p in build_report_into(run_dirs, out) if p is not None), ""
        except Exception as exc:  # the tests' outcome stands; the summary says why there is no report
            built, why = (), f"{type(exc).__name__}: {exc}"
    said = list(dict.fromkeys(f"{w.category.__name__}: {w.message}" for w in caught))
    return built, why, said


def summary_lines(state) -> tuple[list[str], list[str]]:
    """(findings: one line per non-gating FAIL, tail: counts, where the runs and outputs are)."""
    from harness.verdict_text import findings, verdict_line
    found = [f"{r['nodeid']}: {verdict_line(c)}" for r in state.records for c in findings(r["verdicts"])]
    found += [f"{r['nodeid']}: {line}" for r in state.records for line in r.get("findings", [])]  # campaign rows
    n_fail = sum(1 for r in state.records if r["status"] != "completed" or
                 any(c["verdict"] == "FAIL" and c["gating"] for c in r["verdicts"]))
    from collections import Counter
    kinds = Counter(r["kind"] for r in state.records)
    judged = ", ".join(f"{n} {k}{'s' if n != 1 else ''}" for k, n in sorted(kinds.items())) or "0 runs"
    tail = [f"vvroll: {judged} judged, {n_fail} failed, "
            f"{len(found)} finding{'s' if len(found) != 1 else ''} (non-gating FAILs)"]
    if state.records:
        import os
        tail.append(f"runs in {state.given_out or os.path.commonpath([r['run_dir'] for r in state.records])}")
    csv_path = companion_csv_path(state.config)
    if csv_path is not None:
        tail.append(f"verdicts (measured values) in the JUnit XML's system-out and {csv_path}")
    if state.report is not None:
        tail.append(f"report: {', '.join(str(p) for p in state.built)}" if state.built else
                    f"report NOT written to {state.report}: {state.report_error}")
        tail += [f"  while building the report: {w}" for w in state.report_warnings]
    return found, tail
