"""The frozen-time closed loop (modes.csv): stability and damping."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pandas as pd

from harness.criteria.choice import Limits
from harness.criteria.verdict import _not_evaluated, _result
from harness.metrics import ClaimResult
from harness.targets import Target


# one damping threshold per meaning, its basis said where it is shown (the paper group's 0.1 is ours:
# harness.metrics MIN_DAMPING, between these two)
DAMPING_BASIS = "MIL-F-8785C Table VI Dutch roll, Level 1 Cat. A"
DAMPING_AFTER_FAILURE_BASIS = "MIL-F-8785C Level 2, 3.1.10: failure states"
_FIELD = {"closed_loop_damped": "min_damping", "closed_loop_damped_after_failure": "min_damping_after_failure"}


def _stability(modes: pd.DataFrame, failure_t_s: float | None, lim: Limits, gating: bool) -> list[ClaimResult]:
    desc = "frozen-time closed loop: largest pole real part (integrators' poles apart)"
    if modes.empty or "max_real_s_1_s" not in modes:
        return [_not_evaluated("closed_loop_stable", "stability", desc, "1/s", "<", 0.0, "no modes.csv", gating),
                _not_evaluated("closed_loop_damped", "stability", "least closed-loop damping ratio", "-", ">=",
                               lim.min_damping, "no modes.csv", gating)]
    out = []
    tolerated_unidentified = False
    if "max_real_non_integrator_s_1_s" in modes:
        other = float(modes.max_real_non_integrator_s_1_s.max())
        integ = float(modes.max_real_integrator_s_1_s.max())
        if integ > lim.integrator_tol_1_s:
            note = (f"an integrator's pole reaches {integ:+.3g} 1/s, beyond the {lim.integrator_tol_1_s:g} 1/s "
                    "tolerance: the integrator itself diverges")
            value = max(other, integ)
        elif integ >= 0.0:
            note = (f"integrator pole at {integ:+.2g} 1/s (on the integrator states), tolerated "
                    f"(|Re s| <= {lim.integrator_tol_1_s:g} 1/s: a pure integrator)")
            value = other
        else:
            note = f"integrators' poles stable (largest {integ:+.3g} 1/s)"
            value = other
    else:  # a run written before modes.csv held the integrators' share: the tolerance alone decides
        value = float(modes.max_real_s_1_s.max())
        note = "older modes.csv: integrators not identified"
        if 0.0 <= value <= lim.integrator_tol_1_s:
            note += (f"; largest real part {value:+.2g} 1/s within the integrator tolerance, "
                     "taken as an integrator pole, tolerated")
            tolerated_unidentified = True
    worst = modes.t_s.values[int(np.argmax(modes.max_real_s_1_s.values))]
    result = _result("closed_loop_stable", "stability", desc, value, "1/s", "<", 0.0,
                     note + (f"; worst at t = {worst:.1f} s" if value >= 0 and not tolerated_unidentified else ""),
                     gating, target=Target("max_real_s_1_s", "stable: Re s < 0 (integrators' poles apart)", 0.0,
                                           table="modes"))
    if tolerated_unidentified:
        result = replace(result, passed=True, verdict="PASS")
    out.append(result)
    t = modes.t_s.values
    after = (t >= failure_t_s - 1e-9) if failure_t_s is not None else np.zeros(len(t), dtype=bool)
    for cid, m, thr, what, basis in (
            ("closed_loop_damped", ~after, lim.min_damping, "before any failure", DAMPING_BASIS),
            ("closed_loop_damped_after_failure", after, lim.min_damping_after_failure, "after the failure's onset",
             DAMPING_AFTER_FAILURE_BASIS)):
        basis = basis if thr == getattr(Limits(), _FIELD[cid]) else "the scenario's [criteria]"
        desc = f"least closed-loop damping ratio, {what} (>= {thr:g}: {basis})"
        target = Target("min_damping", f"ζ ≥ {thr:g} {what} ({basis})",
                        thr, t0_s=failure_t_s if cid.endswith("after_failure") else None,
                        t1_s=failure_t_s if cid == "closed_loop_damped" else None, table="modes")
        if cid.endswith("after_failure") and failure_t_s is None:
            continue
        z = modes.min_damping.values[m]
        z = z[np.isfinite(z)]
        if len(z) == 0:
            out.append(_not_evaluated(cid, "stability", desc, "-", ">=", thr, "no oscillatory pole / no samples", gating,
                                      target=target))
            continue
        i = int(np.argmin(z))
        freq = modes.least_damped_freq_rad_s.values[m][np.isfinite(modes.min_damping.values[m])][i]
        out.append(_result(cid, "stability", desc, float(z[i]), "-", ">=", thr,
                           f"at {freq:.2f} rad/s, t = {modes.t_s.values[m][np.isfinite(modes.min_damping.values[m])][i]:.1f} s",
                           gating, target=target))
    return out
