"""The words and numbers a campaign report shares with the terminal (``vvroll campaign`` prints the
same counts): what each row's outcome is called, parameter values for people, map-cell labels that
never round a FAIL onto its threshold, and a pass rate's 95 % Wilson interval. No plotting here.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pandas as pd

# a row's outcome, in the order the banner and the terminal list them
PASS_ALL = "pass every criterion"
PASS_GATING = "pass every gating criterion (a non-gating one fails)"
FAIL_GATING = "fail a gating criterion"
OUTCOMES = (PASS_ALL, PASS_GATING, FAIL_GATING)
Z_95 = 1.959963984540054  # the standard normal's 97.5 % quantile


def row_outcome(verdict: str, criteria) -> str:
    """One campaign row's outcome: PASS_ALL, PASS_GATING, FAIL_GATING from its verdict (harness's
    campaign task: FAIL when a gating criterion fails) and its criteria (dicts with "verdict"); else
    the verdict itself in lower case ("untrimmable", "diverged", "error", "not evaluated", ...)."""
    if verdict == "FAIL":
        return FAIL_GATING
    if verdict == "PASS":
        failed = any(c["verdict"] == "FAIL" for c in (criteria if criteria is not None else []))
        return PASS_GATING if failed else PASS_ALL
    return str(verdict).lower()


def outcome_counts(df: pd.DataFrame) -> dict:
    """{outcome: rows} over a campaign table (columns verdict, criteria), the three OUTCOMES first
    (zero counts kept), then the rest in alphabetical order."""
    got = pd.Series([row_outcome(v, c) for v, c in zip(df.verdict, df.criteria)], dtype=object).value_counts()
    counts = {k: int(got.get(k, 0)) for k in OUTCOMES}
    counts.update({k: int(v) for k, v in sorted(got.items()) if k not in OUTCOMES})
    return counts


def outcome_text(counts: dict) -> str:
    """"22 pass every criterion, 4 pass every gating criterion (...), 3 fail a gating criterion, 1 untrimmable"."""
    return ", ".join(f"{n} {k}" for k, n in counts.items() if n or k in OUTCOMES)


def wilson_interval(passed: int, n: int, z: float = Z_95) -> tuple[float, float]:
    """The Wilson score interval of a pass rate (passed of n runs), 95 % by default; (nan, nan) for n = 0."""
    if n <= 0:
        return math.nan, math.nan
    p = passed / n
    denom = 1.0 + z * z / n
    centre = (p + z * z / (2 * n)) / denom
    half = z * math.sqrt(p * (1.0 - p) / n + z * z / (4.0 * n * n)) / denom
    return max(0.0, centre - half), min(1.0, centre + half)


def param_text(path: str, value) -> str:
    """A parameter's value for people: altitude 15,000 ft, Mach 0.70, other numbers to 4 figures."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, float, np.integer, np.floating)):
        return str(value)
    leaf = path.rsplit(".", 1)[-1]
    if leaf == "altitude_ft":
        return f"{value:,.0f} ft"
    if leaf == "mach":
        return f"M {value:.2f}"
    if leaf.endswith("_deg"):
        return f"{value:.4g} deg"
    return f"{value:.4g}"


def params_text(params_json: str) -> str:
    """A row's parameters (its params_json) for people: condition.altitude_ft = 15,000 ft, condition.mach = M 0.70."""
    return ", ".join(f"{k} = {param_text(k, v)}" for k, v in json.loads(params_json).items())


def axis_value_text(path: str, value) -> str:
    """A grid axis' tick: 15,000 (the axis says ft), 0.70."""
    leaf = path.rsplit(".", 1)[-1]
    if leaf == "altitude_ft":
        return f"{value:,.0f}"
    if leaf == "mach":
        return f"{value:.2f}"
    return f"{value:g}" if isinstance(value, float) else str(value)


def _passes(x: float, op: str, threshold: float) -> bool:
    return {">=": x >= threshold, ">": x > threshold, "<=": x <= threshold, "<": x < threshold}[op]


def cell_text(value: float, threshold: float | None = None, op: str | None = None, decimals: int = 2) -> str:
    """A map cell's number with ``decimals`` decimals, more when rounding would carry it across its
    threshold (0.0983 against >= 0.1 reads "0.098", never "0.10"): the text, read as a number, passes
    exactly when the value does. Past 6 decimals: "<0.1" / ">0.1" on the failing side."""
    if threshold is None or op is None or not math.isfinite(value):
        return f"{value:.{decimals}f}"
    verdict = _passes(value, op, threshold)
    for d in range(decimals, 7):
        text = f"{value:.{d}f}"
        if _passes(float(text), op, threshold) == verdict:
            return text
    return ("<" if value < threshold else ">") + f"{threshold:g}"
