"""What the verdicts need of the law that flew (controller.protocol), and NOT EVALUATED when it
gives none of it: every law is judged alike, on what it produced.

Two things a law may not produce (and one a campaign may leave out):
  - the frozen-time analysis (controller.protocol frozen_time_gains; run.json "law":
    "frozen_time_analysis"): the verdicts judged on modes.csv (:data:`FROZEN_TIME`) are then NOT
    EVALUATED, saying the law offers none: the run gets the closed-loop simulation criteria only;
  - history columns of the paper's law's internals (references, prefilters, the LP's): a verdict
    of :data:`NEEDS_COLUMN` whose column is empty (all NaN) in the run is NOT EVALUATED, naming the
    column (a measured value the law could not be compared with is not a FAIL).
  - the disk margins, when a campaign file says ``margins = false`` (run.json "disk_margins": false;
    harness.campaign.spec): the margin verdicts (:data:`MARGINS`) are NOT EVALUATED, saying so.
tests/test_laws.py checks both lists against the judging code: emptying modes.csv, or one of
:data:`LAW_COLUMNS`, changes no verdict outside them.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pandas as pd

from harness.metrics import NOT_EVALUATED, ClaimResult

# the history's columns that come from the law's diagnostics (controller.protocol.LawStep)
LAW_COLUMNS = ("p_prefilt_rad_s", "p_ref_rad_s", "alpha_hq_deg", "alpha_ref_deg", "beta_hq_deg", "beta_ref_deg",
               "eps_p", "eps_alpha", "eps_beta", "lp_status", "lp_max_violation_rad_s", "model_failed")

# verdicts judged on modes.csv (the paper's closed-loop claims and the general stability, margin and
# Dutch-roll criteria)
FROZEN_TIME = frozenset({"closed_loop_stable", "closed_loop_damped", "closed_loop_damped_after_failure",
                         "disk_gain_margin", "disk_phase_margin", "disk_gain_margin_multiloop", "hq_dutch_roll_level",
                         "hq_dutch_roll_level_after_failure"})

MARGINS = frozenset({"disk_gain_margin", "disk_phase_margin", "disk_gain_margin_multiloop"})  # disk margins'
NEEDS_COLUMN = {  # verdict -> the law's column it compares with
    "p_tracking_rms_0_3s": "p_ref_rad_s", "p_tracking_rms_before_failure": "p_ref_rad_s",
    "p_tracking_rms_after_failure": "p_ref_rad_s", "beta_tracking": "beta_ref_deg",
    "alpha_tracks_hq_model": "alpha_hq_deg", "beta_tracks_hq_model": "beta_hq_deg",
    "roll_beta_excursion": "beta_hq_deg",
    "alpha_tracking_rms": "alpha_hq_deg", "alpha_tracking_peak": "alpha_hq_deg",
    "beta_tracking_rms": "beta_hq_deg", "beta_tracking_peak": "beta_hq_deg",
}


def law_of(info: dict) -> dict:
    """run.json's "law" (runs written before laws were selectable: the paper's law, with analysis)."""
    return info.get("law") or {"name": "rh-lq", "frozen_time_analysis": True}


def _empty(history: pd.DataFrame, column: str) -> bool:
    if column not in history or history.empty:
        return column not in history
    return bool(np.all(pd.isna(history[column].values)))


def not_produced(results: list[ClaimResult], history: pd.DataFrame, info: dict) -> list[ClaimResult]:
    """``results`` with the verdicts the law gave nothing to judge by NOT EVALUATED (module docstring)."""
    law = law_of(info)
    name = law.get("name", "?")
    out = []
    for c in results:
        note = None
        if c.claim_id in FROZEN_TIME and not law.get("frozen_time_analysis", True):
            note = (f"the law ({name}) offers no frozen-time analysis (controller.protocol frozen_time_gains): "
                    f"closed-loop simulation criteria only")
        elif c.claim_id in MARGINS and info.get("disk_margins") is False:
            note = ("disk margins not computed: the campaign file says margins = false (frozen-time poles "
                    "and damping still analysed; docs/campaigns.md)")
        elif c.claim_id in NEEDS_COLUMN and _empty(history, NEEDS_COLUMN[c.claim_id]):
            note = (f"needs {NEEDS_COLUMN[c.claim_id]}, which the law ({name}) does not produce "
                    f"(controller.protocol LawStep)")
        if note is not None and c.verdict != NOT_EVALUATED:
            c = dataclasses.replace(c, verdict=NOT_EVALUATED, passed=False, value=float("nan"), note=note)
        elif note is not None:
            c = dataclasses.replace(c, note=note)
        out.append(c)
    return out
