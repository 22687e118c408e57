"""What the commands print about a run: its verdicts, one line each (what happened beneath every
verdict that did not pass), and the gating FAILs; validate's one line per run (run_line), its
scenario x plant summary (summary_cell, summary_table), the overall line of fly and validate
(overall_line), and the report phase's stage lines (report_progress).

Words (and colours on a terminal; NO_COLOR=1 turns them off), one per kind of harness.verdict_kinds (the
rule the report counts by too): PASS; FAIL, a gating verdict that failed; FIND, a finding: a FAIL that
does not gate (a "beyond the paper" run, a demonstration, or a paper claim off the paper's scenarios);
INFO, a machine-dependent measurement (the real-time margin) off its threshold, never gating unless the
scenario asks; EXPT, a FAIL of the limiter ablation expected by it (what the removed limiter guards);
N/A, not evaluated (the reason given).
"""

from __future__ import annotations

import os
import sys
import time

from harness import verdict_kinds as vk

COLOURS = {"PASS": "32", "FAIL": "1;31", "FIND": "33", "INFO": "36", "EXPT": "34", "N/A ": "2"}
MARK = {vk.PASS: "PASS", vk.FAIL: "FAIL", vk.FINDING: "FIND", vk.INFO: "INFO", vk.EXPECTED: "EXPT",
        vk.NOT_EVALUATED: "N/A "}


def listing_lines(rows, width: int | None = None) -> list[str]:
    """`vvroll list` and `vvroll campaign list`: rows of (name, middle, description) as lines with
    the names padded to the longest, so every description starts in one column; a description is
    its words on one line, cut at a word to fit `width` (the terminal's, 120 when not a terminal)
    with "..." where it was cut, never in the middle of a word without saying so."""
    import shutil
    if width is None:
        width = shutil.get_terminal_size((120, 24)).columns
    rows = list(rows)
    name_w = max((len(r[0]) for r in rows), default=0)
    mid_w = max((len(r[1]) for r in rows), default=0)
    lines = []
    for name, middle, description in rows:
        head = f"{name:{name_w}s}  {middle:>{mid_w}s}  "
        text = " ".join((description or "").split())
        room = max(width - len(head), 20)
        if len(text) > room:
            cut = text[:room - 3]
            cut = cut[:cut.rfind(" ")] if " " in cut else cut
            text = cut.rstrip(" ,;:.") + "..."
        lines.append((head + text).rstrip())
    return lines


def progress_line(plant, t, total):
    print(f"  [{plant}] t = {t:4.1f} / {total:.1f} s", file=sys.stderr, flush=True)


def word(c) -> str:
    """PASS, FAIL (gating), FIND (a FAIL that does not gate), INFO (machine-dependent) or N/A of a verdict
    of a run that is not the limiter ablation (validate counts that one by harness.judging.counted)."""
    return MARK[vk.kind(c.verdict or ("PASS" if c.passed else "FAIL"), c.gating, c.claim_id, c.figure,
                        is_claim=c.group == "paper")]


def _paint(mark: str, stream) -> str:
    if os.environ.get("NO_COLOR") or not getattr(stream, "isatty", lambda: False)():
        return mark
    return f"\033[{COLOURS[mark]}m{mark}\033[0m"


def print_verdicts(results, brief: bool = False, marks=None) -> None:
    """One line per verdict (brief: the ones that did not pass); beneath a FAIL, FIND, INFO or EXPT, its note
    (what happened, in words). marks: each verdict's word (default: word(c))."""
    for c, mark in zip(results, marks or [word(c) for c in results]):
        if brief and mark == "PASS":
            continue
        shown = _paint(mark, sys.stdout)
        note = getattr(c, "note", "") or ""
        if mark == "N/A ":
            print(f"  {shown}  {c.figure:9s} {c.description:58s} ({note or 'run ends before its window'})")
            continue
        print(f"  {shown}  {c.figure:9s} {c.description:58s} {c.value:10.4f} {c.unit:6s} {c.op} {c.threshold:g}")
        if mark != "PASS" and note:
            print(f"        {note}")


def print_claims(result, counted=None) -> None:
    """A run's verdicts: the paper's claims in full, the general criteria (the ones not passing in full,
    a count of the rest). counted: (verdict, kind) pairs (harness.judging.counted) to print instead of
    the run's claims and criteria as they are (validate --verbose: the ablation's own claim and kinds)."""
    label = getattr(result, "label", "") or result.scenario
    print(f"{label} on {result.plant}: {result.message}  ({result.out_dir})")
    if counted is None:
        counted = [(c, None) for c in list(result.claims) + list(getattr(result, "criteria", ()))]
    pairs = [(c, MARK[k] if k else word(c)) for c, k in counted]
    claims = [(c, m) for c, m in pairs if c.group == "paper"]
    general = [(c, m) for c, m in pairs if c.group != "paper"]
    if claims:
        print("  paper claims:")
        print_verdicts([c for c, _ in claims], marks=[m for _, m in claims])
    if general:
        marks = [m for _, m in general]
        extra = ", ".join(f"{marks.count(m)} {n}" for m, n in (("FAIL", "FAIL"), ("FIND", "finding"),
                                                              ("EXPT", "expected"), ("INFO", "info"),
                                                              ("N/A ", "not evaluated"))
                          if marks.count(m))
        print(f"  general criteria: {marks.count('PASS')}/{len(general)} PASS" + (f" ({extra})" if extra else ""))
        print_verdicts([c for c, _ in general], brief=True, marks=marks)


def gating_failures_of(result) -> list:
    from harness.criteria import gating_failures
    return gating_failures(list(result.claims) + list(getattr(result, "criteria", ())))


def say_failures(failures: list, where: str) -> None:
    """Loud, on stderr: how many gating verdicts failed (the exit status only says so with --strict)."""
    if failures:
        print(f"*** {len(failures)} gating criteria FAILED {where}: "
              f"{', '.join(sorted({c.claim_id for c in failures}))} ***", file=sys.stderr)


def _count_marks(counted) -> dict:
    marks = [MARK[k] for _, k in counted]
    return {m: marks.count(m) for m in MARK.values()}


def counts_text(counted) -> str:
    """"PASS 27  FAIL 2 [id, id]  findings 3  expected 2  info 1  n/e 2": the gating FAILs named, the rest
    counted. counted: a run's (verdict, kind) pairs (harness.judging.counted)."""
    n = _count_marks(counted)
    failed = sorted({c.claim_id for c, k in counted if k == vk.FAIL})
    parts = [f"PASS {n['PASS']}"] + ([f"{_paint('FAIL', sys.stdout)} {n['FAIL']} [{', '.join(failed)}]"] if failed else [])
    parts += [f"{label} {n[m]}" for m, label in (("FIND", "findings"), ("EXPT", "expected"), ("INFO", "info"),
                                                 ("N/A ", "n/e")) if n[m]]
    return "  ".join(parts)


def run_line(result, counted, name_width: int = 0) -> list[str]:
    """What `validate` prints as a run finishes: one line (scenario, plant, status, verdict counts and
    the gating FAILs' ids); a second, the run's message, when it did not complete."""
    label = getattr(result, "label", "") or result.scenario
    lines = [f"{label:{name_width}s}  {result.plant:6s}  {result.status:11s}  {counts_text(counted)}"]
    if result.status != "completed":
        lines.append(f"    {result.message}  ({result.out_dir})")
    return lines


def summary_cell(result, counted) -> str:
    """A run in validate's summary table: PASS, FAIL n (gating), the findings and expected FAILs counted;
    "no gate" for a run nothing of which gates (beyond the paper: findings only); or its status."""
    if result is None:
        return "not started"
    if result.status not in ("completed", "diverged"):
        return result.status
    n = _count_marks(counted)
    judged = [c for c, _ in counted if c.verdict in ("PASS", "FAIL")]
    more = (f", {_findings(n['FIND'])}" if n["FIND"] else "") + (f", {n['EXPT']} expected" if n["EXPT"] else "")
    if judged and not any(getattr(c, "gating", True) for c in judged):  # beyond the paper: findings only
        return f"no gate, {_findings(n['FIND'])}" + ("" if result.status == "completed" else " (diverged)")
    cell = f"FAIL {n['FAIL']}" if n["FAIL"] else ("PASS" if n["PASS"] else "nothing judged")
    cell += "" if result.status == "completed" else " (diverged)"
    return cell + more


def _findings(n: int) -> str:
    return f"{n} finding{'' if n == 1 else 's'}"


def summary_table(cells: dict, plants) -> list[str]:
    """cells: {(scenario label, plant): text} -> the lines of a scenario x plant table."""
    names = list(dict.fromkeys(name for name, _ in cells))
    width = max([len("scenario")] + [len(n) for n in names])
    cols = {p: max([len(p)] + [len(cells.get((n, p), "")) for n in names]) for p in plants}
    head = (f"{'scenario':{width}s}  " + "  ".join(f"{p:{cols[p]}s}" for p in plants)).rstrip()
    return [head, "-" * len(head)] + [(f"{n:{width}s}  " + "  ".join(f"{cells.get((n, p), '-'):{cols[p]}s}"
                                                                for p in plants)).rstrip() for n in names]


def overall_line(gating: list, runs: int, lost: list, interrupted: bool, where: str, note: str = "",
                 counts: dict | None = None) -> str:
    """The last line of `fly` and `validate`: PASS, FAIL or INCOMPLETE, and why (printed on stdout).
    gating: the gating FAILs; lost: the runs that did not complete ("label on plant: status");
    note: what a FAIL does to the exit status, e.g. "(exit 0 without --strict)"; counts: {kind: n} of every
    verdict (harness.verdict_kinds; validate), said as the report's overall line says them."""
    if interrupted:
        return f"overall: INCOMPLETE (interrupted) - {runs} run(s) finished {where}"
    if gating or lost:
        why = []
        if gating:
            why.append(f"{len(gating)} gating verdict(s) FAILED: {', '.join(sorted({c.claim_id for c in gating}))}")
        if lost:
            why.append(f"{len(lost)} run(s) did not complete: {', '.join(lost)}")
        return f"overall: {_paint('FAIL', sys.stdout)} - {'; '.join(why)} {where}" + (f" {note}" if note else "") + \
            (f"; {counts_line(counts)}" if counts else "")
    return f"overall: {_paint('PASS', sys.stdout)} - every gating verdict passes in {runs} run(s) {where}" + \
        (f"; {counts_line(counts)}" if counts else "")


def counts_line(counts: dict) -> str:
    """"1463 verdicts PASS; not gating: 242 findings (FIND), 4 expected by the limiter ablation (EXPT), 37 info
    (INFO), 60 not evaluated (N/A)": the numbers the report's overall line gives for the same runs."""
    n = {k: counts.get(k, 0) for k in vk.KINDS}
    return (f"{n[vk.PASS]} verdicts PASS; not gating: {n[vk.FINDING]} findings (FIND), "
            + (f"{n[vk.EXPECTED]} expected by the limiter ablation (EXPT), " if n[vk.EXPECTED] else "")
            + f"{n[vk.INFO]} info (INFO), {n[vk.NOT_EVALUATED]} not evaluated (N/A)")


def report_progress(t0: float):
    """The report phase of validate and report: a line on stderr as each stage starts, with the time since ``t0``
    (time.monotonic, s)."""

    def say(line: str) -> None:
        print(f"report [{time.monotonic() - t0:4.0f} s]: {line} ...", file=sys.stderr, flush=True)
    return say
