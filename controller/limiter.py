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
The relaxation is bounded, |eps_i| <= max_relaxation * max(|r_i|, floor_i): the limiter may
attenuate a command (by default up to cancelling it), not replace it by an arbitrary one.
Without that bound (the paper states none), a 50 % elevator loss in the alpha pulse made
eps_alpha run away to -38 deg over 1.3 s and drove both plants out of the envelope.

If no eps satisfies the constraints over the horizon, the fallback keeps only the first step's
three rows, the rates of the move the law applies (status "first_step"):

    minimize   sum_i x_i / max(|r_i|, floor_i)
    subject to -L <= rates0_0 + V_0 eps <= L                 (3 actuators, step 0: 6 rows)
               -x <= eps <= x <= eps_max

The least violation of those three rows, min sum_j s_j s.t. |rates0_0 + V_0 eps|_j <= L + s_j,
s >= 0, |eps| <= eps_max, is solved first; where it is above zero (more than FEASIBILITY_MARGIN: the
first step's rates cannot be met within the relaxation bound) the same LP without the bound x <= eps_max
(status "first_step_unbounded"), and only if that is infeasible too (a surface's rate no eps reaches)
the bounded LP at the per-row bounds L + s_j* (status "least_violation"). The later steps' rows are not
enforced on such a step; max_violation_rad_s still reports the whole horizon's.

This departs from Sec. IV E, which enforces the rates "for the entire 20-step horizon" and says
nothing of the infeasible case. Measured (docs/results.md, alpha pulse with half the elevator, the
failure told): a constant eps moves the first step's elevator rate by -825 rad/s per rad of
eps_alpha and the second's and third's by -8.7 and +78, so when the LQ plans a ramp at the limit
over steps 1 and 2 no eps meets both; the least violation of all 60 rows (the fallback before) then
pinned eps_alpha where steps 1 and 2 sit on the limit, which put the applied move at ~0 rad/s, step
after step (the elevator held for 0.2 s while alpha fell through its model), and borrowed eps_P and
eps_beta to their bounds for ~1e-3 rad/s of step 1's rate (roll coupling 0.064 rad/s); the LQ's
unrelaxed first move grew to -26 rad/s until eps_alpha reached its bound and the held demand came
out (commanded elevator rate -6.3 rad/s). Keeping the rows of steps 0 and 1 did worse (90.8 rad/s),
of steps 0-4 the same as all 20. The first step's rows alone let the LQ's move through now, rate-limited
(the elevator at -1 rad/s from 2.41 s, 1.00 rad/s peak); the horizon is re-planned at the next step.
The bound is lifted for the first step only: with it, in moderate turbulence (seed 6) eps_alpha sat on
|alpha's command| (decayed toward 0 after the pulse) while the LQ's first move asked up to 27 rad/s, and
the bounded least violation put eps_P and eps_beta on their bounds for ~0.2 rad/s of it: 27.2 rad/s
commanded; without it 1.02 rad/s, eps_P 0, eps_alpha within -1.9..+2.9 deg. (Over the horizon the bound
stays: without it eps_alpha ran away to -38 deg, above.)

Solving (settings.direct, default): the four problems are taken to CVXPY's canonical data once
(controller.lp_canonical) and each step is solved by DAQP's own API; when DAQP gives no verdict,
``problem.solve()`` with settings.solver (then HiGHS) decides, counted in ``direct_fallbacks``.
direct=False: ``problem.solve()`` only. The law calls ``limit`` (the inactive test first, on the
(N, 3) rates; the commands' norms only when the LP is needed).
"""

from __future__ import annotations

import math
import time
import warnings
from dataclasses import dataclass

import cvxpy as cp
import numpy as np

from controller import lp_kernels
from controller.lp_canonical import CanonicalLP
from controller.settings import LimiterSettings

FEASIBILITY_MARGIN = 1e-6  # rad/s added to the least-violation bounds for the re-solve
NO_RELAXATION = np.zeros(3)  # eps of every step without a solve; shared, so read-only
NO_RELAXATION.setflags(write=False)
CONCLUSIVE = (cp.OPTIMAL, cp.OPTIMAL_INACCURATE, cp.INFEASIBLE, cp.INFEASIBLE_INACCURATE)


class LimiterError(RuntimeError):
    """The limiter could not produce an answer (solver failure, NaN in its data)."""


@dataclass(frozen=True)
class LimiterResult:
    """eps: (3,) change to the reference (P rad/s, alpha rad, beta rad).
    status: "disabled", "inactive" (eps = 0 feasible), "optimal" (the horizon's rates met), "first_step"
    (no eps meets the horizon's: the first step's met), "first_step_unbounded" (the first step's met
    beyond the relaxation bound) or "least_violation" (not even the first step's).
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
        self.fallbacks = 0  # solves handed to HiGHS because the configured solver gave no verdict
        self.direct_fallbacks = 0  # direct (DAQP) solves without a verdict, handed to problem.solve()
        rows = self.rows = 3 * horizon_steps
        self.v = cp.Parameter((rows, 3), name="rate_sensitivity")
        self.rates0 = cp.Parameter(rows, name="predicted_rates")
        self.weights = cp.Parameter(3, nonneg=True, name="cost_weights")
        self.bounds = cp.Parameter(rows, nonneg=True, name="rate_bounds")
        self.eps_max = cp.Parameter(3, nonneg=True, name="relaxation_bounds")
        self.eps = cp.Variable(3, name="eps")
        self.x = cp.Variable(3, name="x")
        pred = self.rates0 + self.v @ self.eps
        self.problem = cp.Problem(cp.Minimize(self.weights @ self.x),
                                  [pred <= self.bounds, pred >= -self.bounds, self.eps <= self.x, -self.x <= self.eps,
                                   self.x <= self.eps_max])
        assert self.problem.is_dcp(dpp=True)
        # the fallback (module docstring): the first step's three rows, parameters of their own
        self.v_first = cp.Parameter((3, 3), name="rate_sensitivity_first_step")
        self.rates0_first = cp.Parameter(3, name="predicted_rates_first_step")
        self.bounds_first = cp.Parameter(3, nonneg=True, name="rate_bounds_first_step")
        self.eps_first = cp.Variable(3, name="eps_first_step")
        self.x_first = cp.Variable(3, name="x_first_step")
        pred_first = self.rates0_first + self.v_first @ self.eps_first
        self.first_step = cp.Problem(cp.Minimize(self.weights @ self.x_first),
                                     [pred_first <= self.bounds_first, pred_first >= -self.bounds_first,
                                      self.eps_first <= self.x_first, -self.x_first <= self.eps_first,
                                      self.x_first <= self.eps_max])
        assert self.first_step.is_dcp(dpp=True)
        # the same without the relaxation bound: where the first step cannot be met within it
        self.eps_free = cp.Variable(3, name="eps_first_step_unbounded")
        self.x_free = cp.Variable(3, name="x_first_step_unbounded")
        pred_free = self.rates0_first + self.v_first @ self.eps_free
        self.first_step_unbounded = cp.Problem(cp.Minimize(self.weights @ self.x_free),
                                               [pred_free <= self.bounds_first, pred_free >= -self.bounds_first,
                                                self.eps_free <= self.x_free, -self.x_free <= self.eps_free])
        assert self.first_step_unbounded.is_dcp(dpp=True)
        self.slack = cp.Variable(3, name="violation")  # s >= 0 as a constraint: keeps its canonical column
        self.eps_lv = cp.Variable(3, name="eps_least_violation")
        pred_lv = self.rates0_first + self.v_first @ self.eps_lv
        self.least_violation = cp.Problem(cp.Minimize(cp.sum(self.slack)),
                                          [pred_lv <= self.bounds_first + self.slack,
                                           pred_lv >= -self.bounds_first - self.slack,
                                           self.eps_lv <= self.eps_max, -self.eps_max <= self.eps_lv, self.slack >= 0])
        assert self.least_violation.is_dcp(dpp=True)
        self.main_parameters = (self.v, self.rates0, self.weights, self.bounds, self.eps_max)
        self.first_parameters = (self.v_first, self.rates0_first, self.weights, self.bounds_first, self.eps_max)
        self.lv_parameters = (self.v_first, self.rates0_first, self.bounds_first, self.eps_max)
        self.free_parameters = (self.v_first, self.rates0_first, self.weights, self.bounds_first)
        self._floor = np.asarray(settings.command_floor, dtype=float)
        self._limit_bounds = np.full(rows, settings.rate_limit_rad_s)  # the main LP's bounds, shared: read-only
        self._limit_bounds.setflags(write=False)
        self._limit_first = np.full(3, settings.rate_limit_rad_s)  # the first-step LP's bounds: read-only
        self._limit_first.setflags(write=False)
        self._warm_up(rows)
        lp_kernels.warm_up()
        self.main_direct = CanonicalLP(self.problem, self.main_parameters, (self.eps,)) if settings.direct else None
        self.first_direct = CanonicalLP(self.first_step, self.first_parameters, (self.eps_first,)) \
            if settings.direct else None
        self.lv_direct = CanonicalLP(self.least_violation, self.lv_parameters, (self.slack, self.eps_lv)) \
            if settings.direct else None
        self.free_direct = CanonicalLP(self.first_step_unbounded, self.free_parameters, (self.eps_free,)) \
            if settings.direct else None
        self.main_slices = self.main_direct.slices((self.eps,)) if settings.direct else None
        self.first_slices = self.first_direct.slices((self.eps_first,)) if settings.direct else None
        self.lv_slices = self.lv_direct.slices((self.slack, self.eps_lv)) if settings.direct else None
        self.free_slices = self.free_direct.slices((self.eps_free,)) if settings.direct else None
        self.direct_problems = tuple(d for d in (self.main_direct, self.first_direct, self.lv_direct,
                                                 self.free_direct) if d is not None)

    def _warm_up(self, rows: int) -> None:
        """Solve both problems once so CVXPY's one-time compilation is not paid in the loop."""
        self.v.value = np.eye(rows, 3)
        self.rates0.value = np.zeros(rows)
        self.weights.value = np.ones(3)
        self.bounds.value = np.ones(rows)
        self.eps_max.value = np.ones(3)
        self.v_first.value = np.eye(3)
        self.rates0_first.value = np.zeros(3)
        self.bounds_first.value = np.ones(3)
        for problem in (self.problem, self.first_step, self.least_violation, self.first_step_unbounded):
            self._solve(problem, 0.0)

    def _solve(self, problem: cp.Problem, t_s: float) -> None:
        """Solve with the configured solver; if it fails or ends without a verdict (iteration
        limit, numerical trouble: an interior-point method on a near-degenerate LP), re-solve with
        HiGHS's simplex, as the paper's active-set method would. Counted in ``fallbacks``."""
        try:
            self._solve_with(problem, self.settings.solver)
            if problem.status in CONCLUSIVE:
                return
            why = f"ended {problem.status}"
        except cp.error.SolverError as exc:
            why = f"failed: {exc}"
        if self.settings.solver == "HIGHS":
            raise LimiterError(f"LP solver HIGHS {why} at t={t_s:.3f} s")
        self.fallbacks += 1
        try:
            self._solve_with(problem, "HIGHS")
        except cp.error.SolverError as exc:
            raise LimiterError(f"LP solvers {self.settings.solver} ({why}) and HIGHS ({exc}) failed "
                               f"at t={t_s:.3f} s") from None

    @staticmethod
    def _solve_with(problem: cp.Problem, solver: str) -> None:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # "solution may be inaccurate": judged by the status
            if solver == "HIGHS":
                problem.solve(solver="HIGHS", output_flag=False)  # HiGHS prints a banner otherwise
            else:
                problem.solve(solver=solver)

    def _run(self, problem: cp.Problem, direct: CanonicalLP | None, slices, parameters, values, variables,
             t_s: float) -> tuple[str, tuple | None]:
        """("optimal" | "infeasible" | CVXPY's status, the variables' values when optimal): DAQP on the
        canonical data when direct, else (or without a DAQP verdict) ``problem.solve()``."""
        if direct is not None:
            verdict, x, _, _ = direct.solve_point(values)
            if verdict == "optimal":
                return "optimal", tuple(x[sl] for sl in slices)
            if verdict == "infeasible":
                return "infeasible", None
            self.direct_fallbacks += 1
        for p, v in zip(parameters, values):
            p.value = v
        self._solve(problem, t_s)
        if problem.status in (cp.OPTIMAL, cp.OPTIMAL_INACCURATE):
            return "optimal", tuple(np.asarray(v.value, dtype=float) for v in variables)
        if problem.status in (cp.INFEASIBLE, cp.INFEASIBLE_INACCURATE):
            return "infeasible", None
        return str(problem.status), None

    def limit(self, rates_rad_s, rate_sensitivity, reference_horizon, t_s: float) -> LimiterResult:
        """The control law's call: ``solve`` with the commands' infinity norms taken from the
        reference over the horizon ((N, 3) or (3,): P rad/s, alpha rad, beta rad), computed only
        when the LP is needed. rates_rad_s: (N, 3) or (3N,) predicted rates."""
        peak, finite = lp_kernels.max_abs_and_finite(rates_rad_s, rate_sensitivity, reference_horizon)
        worst = peak - self.settings.rate_limit_rad_s  # NaN: not <= 0
        if worst <= 0.0 and finite:
            return LimiterResult(NO_RELAXATION, "inactive", worst, 0.0)
        if not (finite and math.isfinite(worst)):
            raise LimiterError(f"non-finite limiter data at t={t_s:.3f} s (predicted rates, sensitivity or command)")
        command_norm = np.abs(reference_horizon)
        if command_norm.ndim == 2:
            command_norm = command_norm.max(axis=0)
        return self._relax(np.reshape(rates_rad_s, -1), rate_sensitivity, command_norm, worst, t_s)

    def solve(self, rates0_rad_s, rate_sensitivity, command_inf_norm, t_s: float) -> LimiterResult:
        """rates0_rad_s: (3N,) predicted rates; rate_sensitivity: (3N, 3), rad/s per unit eps;
        command_inf_norm: (3,) the commands' infinity norms over the horizon (P rad/s, alpha rad,
        beta rad), for the cost and the relaxation bound."""
        rates0 = np.asarray(rates0_rad_s, dtype=float).reshape(-1)
        sens = np.asarray(rate_sensitivity, dtype=float)
        cmd_norm = np.asarray(command_inf_norm, dtype=float)
        limit = self.settings.rate_limit_rad_s
        worst = float(np.abs(rates0).max()) - limit  # NaN compares False: checked below
        if not (math.isfinite(worst) and np.isfinite(sens).all() and np.isfinite(cmd_norm).all()):
            raise LimiterError(f"non-finite limiter data at t={t_s:.3f} s (predicted rates, sensitivity or command)")
        if worst <= 0.0:
            return LimiterResult(NO_RELAXATION, "inactive", worst, 0.0)
        return self._relax(rates0, sens, np.abs(cmd_norm), worst, t_s)

    def _relax(self, rates0, sens, cmd_norm, worst: float, t_s: float) -> LimiterResult:
        """The LP step, on checked data: (3N,) rates, (3N, 3) sensitivity, (3,) norms >= 0, worst > 0."""
        limit = self.settings.rate_limit_rad_s
        start = time.perf_counter()
        norm = np.maximum(cmd_norm, self._floor)
        weights, eps_max = 1.0 / norm, norm * self.settings.max_relaxation
        bounds = self._limit_bounds if rates0.size == self._limit_bounds.size else np.full(rates0.size, limit)
        verdict, found = self._run(self.problem, self.main_direct, self.main_slices, self.main_parameters,
                                   (sens, rates0, weights, bounds, eps_max), (self.eps,), t_s)
        status = "optimal"
        if verdict == "infeasible":  # no eps meets the horizon's rows: the first step's (module docstring)
            rates_first, sens_first = rates0[:3], sens[:3]  # (3N,) is step-major: step 0's de, da, dr
            # the least violation first: always feasible, so DAQP never has to prove the first step's LP
            # infeasible (it cycled on 2 of 21 such steps recorded; tests/test_lp_direct.py)
            verdict_lv, found_lv = self._run(self.least_violation, self.lv_direct, self.lv_slices, self.lv_parameters,
                                             (sens_first, rates_first, self._limit_first, eps_max),
                                             (self.slack, self.eps_lv), t_s)
            if verdict_lv != "optimal":
                raise LimiterError(f"least-violation LP ended {verdict_lv} at t={t_s:.3f} s")
            slack, eps_lv = found_lv
            if float(slack.max()) <= FEASIBILITY_MARGIN:
                status, bounds_first = "first_step", self._limit_first
            else:  # not within the relaxation bound: without it, if the rows can be met at all
                verdict, found = self._run(self.first_step_unbounded, self.free_direct, self.free_slices,
                                           self.free_parameters, (sens_first, rates_first, weights, self._limit_first),
                                           (self.eps_free,), t_s)
                if verdict == "optimal":
                    eps = found[0]
                    achieved = lp_kernels.max_abs_affine(rates0, sens, eps) - limit
                    return LimiterResult(eps, "first_step_unbounded", achieved, 1e3 * (time.perf_counter() - start))
                status, bounds_first = "least_violation", limit + np.maximum(slack, 0.0) + FEASIBILITY_MARGIN
            verdict, found = self._run(self.first_step, self.first_direct, self.first_slices, self.first_parameters,
                                       (sens_first, rates_first, weights, bounds_first, eps_max), (self.eps_first,),
                                       t_s)
            if verdict != "optimal":
                # the refinement missed the least-violation set by solver tolerance: keep its point
                achieved = lp_kernels.max_abs_affine(rates0, sens, eps_lv) - limit
                return LimiterResult(eps_lv, status, achieved, 1e3 * (time.perf_counter() - start))
        if verdict != "optimal":
            raise LimiterError(f"LP ended {verdict} at t={t_s:.3f} s")
        eps = found[0]
        achieved = lp_kernels.max_abs_affine(rates0, sens, eps) - limit
        return LimiterResult(eps, status, achieved, 1e3 * (time.perf_counter() - start))
