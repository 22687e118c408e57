"""Judging a run record once: the paper's claims (harness.metrics), the general criteria
(harness.criteria) and the run's summary, from the record's tables and its run.json dict.

How a verdict counts (PASS, FAIL, finding, info, expected by the limiter ablation, NOT EVALUATED) is
one rule, harness.verdict_kinds.kind: :func:`counted` here for validate's terminal, reports.verdicts for
the report, on the same metrics.json verdicts (tests/test_verdict_kinds.py: the same counts).

One code path for a live run (harness.run: the record the loop filled, judged before anything but
its tables is written) and a run folder read back (harness.reader.read_record): the same
DataFrames (harness.record.LiveTable.frame is what pandas reads from the written CSV), the same
verdicts (tests/test_record.py).
"""

from __future__ import annotations

from pathlib import Path

import pandas as pd

from harness import criteria, law_needs, metrics, verdict_kinds
from harness.metrics import ClaimResult
from harness.record import RunRecord


def claim_set(info: dict) -> tuple[str | None, bool]:
    """(the paper's claim set to judge or None, whether its FAILs gate) for a run.json dict."""
    scen = info.get("scenario") or {}
    choice = scen.get("criteria") or {}
    groups = choice.get("groups", criteria.GROUPS)
    return (scen.get("claims") if "paper" in groups else None,
            scen.get("group") == "paper" and bool(choice.get("gate", True)))


def _object_columns(df: pd.DataFrame) -> pd.DataFrame:
    """``df`` with its column labels in an object Index (the same values and labels, no data copied):
    pandas 3 labels the columns of a frame built from a dict or read from a CSV with a "str" Index,
    in which each ``df[name]`` the criteria make (~180 per run) costs about twice as much as in an
    object Index (31 against 14 us a lookup, timeit, pandas 3.0)."""
    if df.columns.dtype == object:
        return df
    return df.set_axis(pd.Index(df.columns.tolist(), dtype=object), axis=1)


def judge(record: RunRecord) -> RunRecord:
    """Fill ``record.claims``, ``record.criteria``, ``record.summary`` (with the verdict counts) and
    ``record.controller_ms`` (the timing summary, kept out of metrics.json: not deterministic).
    Returns the record."""
    history, modes = _object_columns(record.history.frame()), _object_columns(record.modes.frame())
    timing = _object_columns(record.timing.frame()) if record.timing is not None else None
    claims, gating = claim_set(record.info)
    record.claims = metrics.evaluate_tables(history, modes, claims, gating=gating)
    record.criteria = criteria.judge_info(history, modes, timing, record.info)
    # what the law that flew did not produce is NOT EVALUATED, saying so (issue 22)
    record.claims = law_needs.not_produced(record.claims, history, record.info)
    record.criteria = law_needs.not_produced(record.criteria, history, record.info)
    summary = metrics.summary_tables(history, timing)
    record.controller_ms = summary.pop("controller_ms", {})
    summary["verdicts"] = criteria.verdict_counts(record.claims, record.criteria)
    record.summary = summary
    return record


def judge_folder(folder: str | Path) -> RunRecord:
    """The record of a run folder, judged again from its tables (metrics.json is not read)."""
    from harness.reader import read_record
    return judge(read_record(folder, verdicts=False))


def ablation_claim(history: pd.DataFrame) -> ClaimResult:
    """The limiter ablation's own claim (paper Fig. 6: the same roll without the limiter exceeds 1 rad/s
    somewhere) on its history; it gates, as nothing else of the ablation does."""
    return metrics.LIMITER_MATTERS.judge(history)


def counted(verdicts, *, ablation: bool = False, values: dict | None = None) -> list[tuple[ClaimResult, str]]:
    """Each verdict (ClaimResults: a run's claims, criteria and, for the ablation, its own claim) with its
    kind (harness.verdict_kinds.kind). ablation, values: verdict_kinds.is_ablation and criteria_values of
    the run's run.json dict."""
    return [(c, verdict_kinds.kind(c.verdict or ("PASS" if c.passed else "FAIL"), c.gating, c.claim_id, c.figure,
                                   is_claim=c.group == "paper", ablation=ablation, values=values))
            for c in verdicts]
