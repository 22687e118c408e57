"""A verdict of a general criterion (harness.metrics.ClaimResult, group "general") and counting them."""

from __future__ import annotations

import math
from dataclasses import asdict

from harness.metrics import NOT_EVALUATED, ClaimResult
from harness.targets import Target


def _result(cid, category, description, value, unit, op, threshold, note="", gating=True,
            target: Target | None = None) -> ClaimResult:
    """A verdict: value <op> threshold; NOT EVALUATED when value is None or NaN. target: what was
    judged, as the report draws it (harness.targets)."""
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return ClaimResult(cid, category, description, float("nan"), unit, op, float(threshold), False,
                           NOT_EVALUATED, group="general", gating=gating, note=note, target=target)
    ok = {"<=": value <= threshold, ">=": value >= threshold, "<": value < threshold}[op]
    passed = bool(ok and not math.isnan(value))
    return ClaimResult(cid, category, description, float(value), unit, op, float(threshold), passed,
                       "PASS" if passed else "FAIL", group="general", gating=gating, note=note, target=target)


def _not_evaluated(cid, category, description, unit, op, threshold, note, gating=True,
                   target: Target | None = None) -> ClaimResult:
    return _result(cid, category, description, None, unit, op, threshold if threshold is not None else float("nan"),
                   note, gating, target)


def gating_failures(results) -> list[ClaimResult]:
    """The FAILs that count against a run (ClaimResults or their dicts from metrics.json)."""
    def get(c, k, default=None):
        return c.get(k, default) if isinstance(c, dict) else getattr(c, k, default)
    return [c for c in results if get(c, "verdict") == "FAIL" and get(c, "gating", True)]


def as_dicts(results) -> list[dict]:
    return [asdict(c) for c in results]


def verdict_counts(claims, general) -> dict:
    """{"paper"|"general": {"PASS": n, "FAIL": n, "NOT EVALUATED": n}, "gating_failed": n}."""
    out = {}
    for name, rs in (("paper", claims), ("general", general)):
        counts = {"PASS": 0, "FAIL": 0, NOT_EVALUATED: 0}
        for c in rs:
            counts[c.verdict] = counts.get(c.verdict, 0) + 1
        out[name] = counts
    out["gating_failed"] = len(gating_failures(list(claims) + list(general)))
    return out
