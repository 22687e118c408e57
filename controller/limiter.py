"""LP command limiter, posed in CVXPY (paper Sec. IV E).

Decision variables eps = (eps_P [rad/s], eps_alpha, eps_beta [rad]), the changes to
the prefiltered pilot reference, and x = (x_P, x_alpha, x_beta) with -x <= eps <= x.

    minimize   sum_i x_i / max(|r_i|, floor_i)          (|r_i| = ||command_i||_inf over the horizon)
    subject to -L <= rates0 + V eps <= L                 (3 actuators x N steps, 2 sides: 120 rows)
               -x <= eps <= x                            (6 rows)

rates0 are the LQ-predicted actuator rates for the unmodified reference and V their
sensitivity to it (the optimal sequence is affine in the reference). The problem is
built once with cvxpy Parameters and is DPP, so each step only sets values.

If eps = 0 already satisfies every constraint it is the unique optimum (the cost is
nonnegative and zero only there) and the solve is skipped: status "inactive".
If no eps satisfies the constraints (the current state alone forces a violation),
the least-violation problem min t s.t. |rates0 + V eps| <= L + t is solved first and
the main LP is re-solved with the bound L + t*: status "least_violation", with t*.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import cvxpy as cp
import numpy as np

from controller.settings import LimiterSettings

FEASIBILITY_MARGIN = 1e-9  # rad/s added to the least-violation bound for the re-solve


class LimiterError(RuntimeError):
    """The limiter could not produce an answer (solver failure, NaN in its data)."""


@dataclass(frozen=True)
class LimiterResult:
    """eps: (3,) change to the reference (P rad/s, alpha rad, beta rad).
    status: "disabled", "inactive" (eps = 0 feasible), "optimal", "least_violation".
    max_violation_rad_s: max predicted |rate| - limit after relaxation (<= 0 when satisfied).
    solve_ms: wall time spent in CVXPY (0 when no solve was needed)."""

    eps: np.ndarray
    status: str
    max_violation_rad_s: float
    solve_ms: float


class CommandLimiter:
    """Built once per horizon length; ``solve`` per control step."""

    def __init__(self, settings: LimiterSettings, horizon_steps: int):
        self.settings = settings
        rows = 3 * horizon_steps
        self.v = cp.Parameter((rows, 3), name="rate_sensitivity")
        self.rates0 = cp.Parameter(rows, name="predicted_rates")
        self.weights = cp.Parameter(3, nonneg=True, name="cost_weights")
        self.bound = cp.Parameter(nonneg=True, name="rate_bound")
        self.eps = cp.Variable(3, name="eps")
        self.x = cp.Variable(3, name="x")
        pred = self.rates0 + self.v @ self.eps
        self.problem = cp.Problem(cp.Minimize(self.weights @ self.x),
                                  [pred <= self.bound, pred >= -self.bound, self.eps <= self.x, -self.x <= self.eps])
        assert self.problem.is_dcp(dpp=True)
        self.t = cp.Variable(nonneg=True, name="violation")
        self.eps_lv = cp.Variable(3, name="eps_least_violation")
        pred_lv = self.rates0 + self.v @ self.eps_lv
        self.least_violation = cp.Problem(cp.Minimize(self.t),
                                          [pred_lv <= self.bound + self.t, pred_lv >= -self.bound - self.t])
        assert self.least_violation.is_dcp(dpp=True)
        self._warm_up(rows)

    def _warm_up(self, rows: int) -> None:
        """Solve both problems once so CVXPY's one-time compilation is not paid in the loop."""
        self.v.value = np.eye(rows, 3)
        self.rates0.value = np.zeros(rows)
        self.weights.value = np.ones(3)
        self.bound.value = 1.0
        for problem in (self.problem, self.least_violation):
            self._solve(problem, 0.0)

    def _solve(self, problem: cp.Problem, t_s: float) -> None:
        try:
            if self.settings.solver == "HIGHS":
                problem.solve(solver="HIGHS", output_flag=False)  # HiGHS prints a banner otherwise
            else:
                problem.solve(solver=self.settings.solver)
        except cp.error.SolverError as exc:
            raise LimiterError(f"LP solver {self.settings.solver} failed at t={t_s:.3f} s: {exc}") from None

    def solve(self, rates0_rad_s, rate_sensitivity, reference, t_s: float) -> LimiterResult:
        """rates0_rad_s: (3N,) predicted rates; rate_sensitivity: (3N, 3); reference: (3,), the
        commands' infinity norms over the horizon (P rad/s, alpha rad, beta rad) for the cost."""
        rates0 = np.asarray(rates0_rad_s, dtype=float).reshape(-1)
        sens = np.asarray(rate_sensitivity, dtype=float)
        ref = np.asarray(reference, dtype=float)
        if not (np.all(np.isfinite(rates0)) and np.all(np.isfinite(sens)) and np.all(np.isfinite(ref))):
            raise LimiterError(f"non-finite limiter data at t={t_s:.3f} s (predicted rates, sensitivity or reference)")
        limit = self.settings.rate_limit_rad_s
        worst = float(np.max(np.abs(rates0))) - limit
        if worst <= 0.0:
            return LimiterResult(np.zeros(3), "inactive", worst, 0.0)
        start = time.perf_counter()
        self.v.value = sens
        self.rates0.value = rates0
        self.weights.value = 1.0 / np.maximum(np.abs(ref), np.asarray(self.settings.command_floor))
        self.bound.value = limit
        self._solve(self.problem, t_s)
        status = "optimal"
        if self.problem.status in (cp.INFEASIBLE, cp.INFEASIBLE_INACCURATE):
            self._solve(self.least_violation, t_s)
            if self.least_violation.status not in (cp.OPTIMAL, cp.OPTIMAL_INACCURATE):
                raise LimiterError(f"least-violation LP ended {self.least_violation.status} at t={t_s:.3f} s")
            self.bound.value = limit + float(self.t.value) + FEASIBILITY_MARGIN
            self._solve(self.problem, t_s)
            status = "least_violation"
        if self.problem.status not in (cp.OPTIMAL, cp.OPTIMAL_INACCURATE):
            raise LimiterError(f"LP ended {self.problem.status} at t={t_s:.3f} s")
        eps = np.asarray(self.eps.value, dtype=float)
        achieved = float(np.max(np.abs(rates0 + sens @ eps))) - limit
        return LimiterResult(eps, status, achieved, 1e3 * (time.perf_counter() - start))
