"""What a verdict judged, as a figure draws it: one object, made by the criteria, read by the report.

A verdict (harness.metrics.ClaimResult) carries the Target it judged (``target``), so metrics.json
holds it beside the verdict, and the report (reports/figures.py, which reads run folders only)
draws exactly that: on the panel of ``signal``, a band ``value +/- tol`` (or one line at ``value``
when ``tol`` is None, a bound), following the column ``about`` when one is named (e.g. beta within
2 deg of beta_HQ), over the window ``t0_s``..``t1_s`` (None: the run's start / end), and a
vertical line at ``deadline_s``. Units: those of the signal's column (history.csv or modes.csv).
"""

from __future__ import annotations

from dataclasses import dataclass

TABLES = ("history", "modes")


@dataclass(frozen=True)
class Target:
    """signal: the judged column of ``table`` ("history" or "modes"), e.g. "phi_deg";
    label: the legend's words (e.g. "roll leg 1: target +90.0° ±6° by 3.08 s");
    value: the band's centre or the bound (the column's unit), an offset from ``about`` when given;
    tol: half-width of the band (same unit), None for a bound drawn as one line;
    t0_s, t1_s: the window judged (run time, s; None: the run's start / end);
    deadline_s: a time the verdict is judged against (run time, s), drawn as a vertical line."""

    signal: str
    label: str
    value: float
    tol: float | None = None
    about: str = ""
    t0_s: float | None = None
    t1_s: float | None = None
    deadline_s: float | None = None
    table: str = "history"

    @classmethod
    def from_dict(cls, d: dict | None) -> "Target | None":
        """A Target from its metrics.json form (None stays None)."""
        if not d:
            return None
        return cls(**{k: d[k] for k in cls.__dataclass_fields__ if k in d})
