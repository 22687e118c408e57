"""How a verdict counts: the one rule `vvroll validate`'s terminal and the report both count by.

A verdict (metrics.json "claims" / "criteria", or the ablation's own claim) is one of six kinds:

  PASS           it passed;
  FAIL           a FAIL that gates (``--strict`` exits 1): the paper's claims of the paper's scenarios,
                 their general criteria, the limiter ablation's own claim (limiter_matters);
  info           a FAIL of a machine-dependent measurement (the real-time margin), never gating unless
                 the scenario asks;
  expected       a FAIL of the limiter ablation that is the expected effect of what it removed: a
                 verdict that would gate in the scenario it ablates (the paper's roll), e.g.
                 surface_rates_limited and aileron_rate_peak once the LP limiter is off;
  finding        any other FAIL that does not gate (a "beyond the paper" run, a law variant, the disk
                 margins, handling-qualities Levels and the truth-model hypothesis by their own rule:
                 findings on the ablation as on the paper's roll);
  NOT EVALUATED  not judged (its note says why).

Why "expected" apart (docs/criteria.md): an ablation's run is evidence for the ablation's claim. Its
FAILs of what the removed part guards are what the ablation shows, not defects of the law under test,
so they are neither findings nor dropped: they are counted and shown as expected. Its FAILs that are
findings on the unablated scenario too (the rudder loop's disk margins after the failure, the roll's
HQ Level 2) stay findings: removing the limiter is not why they fail.

Pure data (imports nothing of ours): reports/ imports it, as harness.judging does. Which general
criteria are findings by their own rule (``OWN_GATE``) is pinned against harness.criteria's judging by
tests/test_verdict_kinds.py.
"""

from __future__ import annotations

PASS, FAIL, FINDING, INFO, EXPECTED, NOT_EVALUATED = "PASS", "FAIL", "finding", "info", "expected", "NOT EVALUATED"
KINDS = (PASS, FAIL, FINDING, INFO, EXPECTED, NOT_EVALUATED)

ABLATION_SUFFIX = "-no-limiter"  # validate's limiter ablation: the paper's roll with [controller] limiter = false
ABLATION_CLAIM = "limiter_matters"  # its own claim (paper Fig. 6), judged on its history (harness.metrics)
MACHINE_DEPENDENT = ("real_time_margin",)  # measured wall time: differs run to run and machine to machine

# General criteria that do not gate even in a gating scenario unless its [criteria] sets the flag:
# by category (metrics.json "figure" of a criterion) and by id (harness.clearance, harness.criteria).
OWN_GATE_BY_CATEGORY = {"margins": "gate_disk_margins", "handling qualities": "gate_handling_qualities"}
OWN_GATE_BY_ID = {"real_time_margin": "gate_real_time", "truth_model_hypothesis": "gate_truth_hypothesis"}


def is_ablation(info: dict) -> bool:
    """Whether a run.json dict is validate's limiter ablation (its name, and the limiter off)."""
    scen = info.get("scenario") or {}
    return str(scen.get("name", "")).endswith(ABLATION_SUFFIX) and \
        (scen.get("controller") or {}).get("limiter") is False


def criteria_values(info: dict) -> dict:
    """The scenario's [criteria] overrides of a run.json dict ({"gate_disk_margins": True, ...})."""
    choice = (info.get("scenario") or {}).get("criteria") or {}
    return dict((k, v) for k, v in choice.get("values", ()))


def gates_when_gated(claim_id: str, category: str, is_claim: bool, values: dict) -> bool:
    """Whether a verdict gates in a gating paper scenario with these [criteria] values: every paper
    claim; a general criterion unless its own rule makes it a finding (OWN_GATE) and values leave it so."""
    if is_claim:
        return True
    flag = OWN_GATE_BY_ID.get(claim_id) or OWN_GATE_BY_CATEGORY.get(category)
    return flag is None or bool(values.get(flag, False))


def kind(verdict: str, gating: bool, claim_id: str, category: str, *, is_claim: bool,
         ablation: bool = False, values: dict | None = None) -> str:
    """The kind of one verdict (module docstring). verdict: "PASS", "FAIL" or "NOT EVALUATED"; gating:
    its metrics.json "gating"; category: its "figure" (a criterion's category); is_claim: a paper claim
    (metrics.json "claims") rather than a general criterion; ablation: the run is the limiter ablation."""
    if verdict == NOT_EVALUATED:
        return NOT_EVALUATED
    if verdict == PASS:
        return PASS
    if verdict != FAIL:
        raise ValueError(f"{claim_id}: verdict {verdict!r}: expected PASS, FAIL or {NOT_EVALUATED}")
    if ablation:  # the ablation gates on its own claim alone (its [criteria] say gate = false)
        gating = claim_id == ABLATION_CLAIM
    if gating:
        return FAIL
    if claim_id in MACHINE_DEPENDENT:
        return INFO
    if ablation and gates_when_gated(claim_id, category, is_claim, values or {}):
        return EXPECTED
    return FINDING
