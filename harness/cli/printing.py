"""What the commands print about a run: its verdicts, one line each (what happened beneath every
verdict that did not pass), and the gating FAILs.

Words (and colours on a terminal; NO_COLOR=1 turns them off): PASS; FAIL, a gating verdict that failed;
FIND, a finding: a FAIL that does not gate (a "beyond the paper" run, a demonstration, or a paper claim
off the paper's scenarios); INFO, a machine-dependent measurement (the real-time margin) off its
threshold, never gating unless the scenario asks; N/A, not evaluated (the reason given).
"""

from __future__ import annotations

import os
import sys

from harness import metrics

COLOURS = {"PASS": "32", "FAIL": "1;31", "FIND": "33", "INFO": "36", "N/A ": "2"}


def progress_line(plant, t, total):
    print(f"  [{plant}] t = {t:4.1f} / {total:.1f} s", file=sys.stderr, flush=True)


def word(c) -> str:
    """PASS, FAIL (gating), FIND (a FAIL that does not gate), INFO (machine-dependent) or N/A."""
    from harness.criteria import MACHINE_DEPENDENT
    if c.verdict == metrics.NOT_EVALUATED:
        return "N/A "
    if c.passed:
        return "PASS"
    if getattr(c, "gating", True):
        return "FAIL"
    return "INFO" if c.claim_id in MACHINE_DEPENDENT else "FIND"


def _paint(mark: str, stream) -> str:
    if os.environ.get("NO_COLOR") or not getattr(stream, "isatty", lambda: False)():
        return mark
    return f"\033[{COLOURS[mark]}m{mark}\033[0m"


def print_verdicts(results, brief: bool = False) -> None:
    """One line per verdict (brief: the ones that did not pass); beneath a FAIL, FIND or INFO, its note
    (what happened, in words)."""
    for c in results:
        mark = word(c)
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


def print_claims(result) -> None:
    """A run's verdicts: the paper's claims in full, the general criteria (the ones not passing in full,
    a count of the rest)."""
    label = getattr(result, "label", "") or result.scenario
    print(f"{label} on {result.plant}: {result.message}  ({result.out_dir})")
    if result.claims:
        print("  paper claims:")
        print_verdicts(result.claims)
    general = getattr(result, "criteria", ())
    if general:
        marks = [word(c) for c in general]
        extra = ", ".join(f"{marks.count(m)} {n}" for m, n in (("FAIL", "FAIL"), ("FIND", "finding"),
                                                              ("INFO", "info"), ("N/A ", "not evaluated"))
                          if marks.count(m))
        print(f"  general criteria: {marks.count('PASS')}/{len(general)} PASS" + (f" ({extra})" if extra else ""))
        print_verdicts(general, brief=True)


def gating_failures_of(result) -> list:
    from harness.criteria import gating_failures
    return gating_failures(list(result.claims) + list(getattr(result, "criteria", ())))


def say_failures(failures: list, where: str) -> None:
    """Loud, on stderr: how many gating verdicts failed (the exit status only says so with --strict)."""
    if failures:
        print(f"*** {len(failures)} gating criteria FAILED {where}: "
              f"{', '.join(sorted({c.claim_id for c in failures}))} ***", file=sys.stderr)
