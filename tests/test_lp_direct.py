"""The limiter's direct path (CVXPY canonical data once, DAQP each step) equals CVXPY's own
``problem.solve()`` on steps recorded in closed loop, including infeasible steps (the first step's
LP, least violation) and DAQP giving no verdict (fallback to problem.solve())."""

import dataclasses
import json
import pathlib
import subprocess
import sys

import cvxpy as cp
import numpy as np
import pytest

from controller import lp_canonical
from controller.limiter import FEASIBILITY_MARGIN, CommandLimiter, LimiterError
from controller.lp_canonical import CanonicalFormError, CanonicalLP
from controller.settings import LimiterSettings
from harness import run, scenario as scen

EPS_TOL = 1e-9  # rad/s, rad: against HiGHS's simplex through problem.solve() (a vertex, exact)
# the recording's limiter: a 0.5-rad/s bound, so that the horizon's LP is infeasible on many steps and
# the first step's within the relaxation bound on some (with 1 rad/s the run has one such step since the
# first-step fallback)
RECORDED = LimiterSettings(rate_limit_rad_s=0.5)


def _settings(**change) -> LimiterSettings:
    return dataclasses.replace(RECORDED, **change)


@pytest.fixture(scope="module")
def recorded_steps(tmp_path_factory):
    """Limiter inputs of every step where the LP ran, alpha pulse with half the elevator (truth),
    limiter bound 0.5 rad/s (RECORDED): optimal steps and infeasible ones (first step, first step
    without the relaxation bound)."""
    from harness import laws
    steps = []
    original = CommandLimiter.limit

    def recording(self, rates, sens, ref_horizon, t_s):
        result = original(self, rates, sens, ref_horizon, t_s)
        if result.status != "inactive":
            cmd = np.max(np.abs(np.atleast_2d(ref_horizon)), axis=0)  # the commands' infinity norms
            steps.append((np.array(rates, float).reshape(-1), np.array(sens, float), cmd, t_s, result.status))
        return result

    mp = pytest.MonkeyPatch()
    mp.setattr(CommandLimiter, "limit", recording)
    mp.setattr(laws, "LimiterSettings", lambda enabled: _settings(enabled=enabled))
    try:
        run.run_scenario(scen.resolve("alpha-pulse-elevator-failure"), "truth", tmp_path_factory.mktemp("rec"))
    finally:
        mp.undo()
    return steps


def test_recording_has_optimal_and_first_step_steps(recorded_steps):
    statuses = [s[4] for s in recorded_steps]
    assert statuses.count("optimal") >= 20 and statuses.count("first_step") >= 10
    assert statuses.count("first_step_unbounded") >= 10


def test_canonical_data_equals_cvxpy_data_at_random_parameters():
    lim = CommandLimiter(LimiterSettings(), 20)
    rng = np.random.default_rng(3)
    for problem, params, direct in ((lim.problem, lim.main_parameters, lim.main_direct),
                                    (lim.least_violation, lim.lv_parameters, lim.lv_direct)):
        values = [rng.uniform(0.1, 2.0, p.shape) for p in params]
        for p, v in zip(params, values):
            p.value = v
        data, _, _ = problem.get_problem_data(cp.CLARABEL)  # Clarabel's form: A x + s = b, s in K
        c, g, h = direct.data(values)
        assert np.allclose(g, data["A"].toarray(), atol=1e-14) and np.allclose(h, data["b"], atol=1e-14)
        assert np.allclose(c, data["c"], atol=1e-14)


def _set(params, values):
    for p, v in zip(params, values):
        p.value = v


def test_each_lp_direct_equals_problem_solve_on_recorded_steps(recorded_steps):
    lim = CommandLimiter(_settings(direct=False, solver="HIGHS"), 20)
    direct_main = CanonicalLP(lim.problem, lim.main_parameters, (lim.eps,))
    direct_first = CanonicalLP(lim.first_step, lim.first_parameters, (lim.eps_first,))
    direct_lv = CanonicalLP(lim.least_violation, lim.lv_parameters, (lim.slack, lim.eps_lv))
    direct_free = CanonicalLP(lim.first_step_unbounded, lim.free_parameters, (lim.eps_free,))
    s = lim.settings
    infeasible = {"main": 0, "first": 0}

    def same_optimum(problem, sol, eps, t_s):
        assert problem.status == cp.OPTIMAL and sol.verdict == "optimal", t_s
        assert np.max(np.abs(sol.values[eps] - eps.value)) < EPS_TOL, t_s
        assert float(lim.weights.value @ np.abs(sol.values[eps])) == pytest.approx(problem.value, abs=1e-8)

    for rates0, sens, cmd, t_s, _ in recorded_steps:
        norm = np.maximum(np.abs(cmd), s.command_floor)
        main_values = (sens, rates0, 1.0 / norm, np.full(rates0.size, s.rate_limit_rad_s), norm * s.max_relaxation)
        _set(lim.main_parameters, main_values)
        lim._solve(lim.problem, t_s)
        sol = direct_main.solve(main_values)
        if lim.problem.status != cp.INFEASIBLE:
            same_optimum(lim.problem, sol, lim.eps, t_s)
            continue
        infeasible["main"] += 1
        if sol.verdict != "infeasible":  # DAQP cycling on the horizon's LP (exit flag -2; 4 of 146): no verdict
            infeasible["no verdict"] = infeasible.get("no verdict", 0) + 1
            assert sol.verdict.startswith("no verdict"), t_s
        lv_values = (sens[:3], rates0[:3], main_values[3][:3], main_values[4])
        _set(lim.lv_parameters, lv_values)
        lim._solve(lim.least_violation, t_s)
        lv = direct_lv.solve(lv_values)
        assert lv.verdict == "optimal"
        assert lv.values[lim.slack].sum() == pytest.approx(lim.least_violation.value, abs=EPS_TOL)
        reached = np.abs(rates0[:3] + sens[:3] @ lv.values[lim.eps_lv]) - s.rate_limit_rad_s  # (eps: not unique)
        assert np.all(reached <= np.maximum(lv.values[lim.slack], 0.0) + 1e-9), t_s
        slack = lv.values[lim.slack]
        if slack.max() > FEASIBILITY_MARGIN:  # not within the relaxation bound: the first step without it
            infeasible["first"] += 1
            free_values = (sens[:3], rates0[:3], main_values[2], main_values[3][:3])
            _set(lim.free_parameters, free_values)
            lim._solve(lim.first_step_unbounded, t_s)
            same_optimum(lim.first_step_unbounded, direct_free.solve(free_values), lim.eps_free, t_s)
            continue
        first_values = (sens[:3], rates0[:3], main_values[2], main_values[3][:3], main_values[4])
        _set(lim.first_parameters, first_values)
        lim._solve(lim.first_step, t_s)
        same_optimum(lim.first_step, direct_first.solve(first_values), lim.eps_first, t_s)
    assert infeasible["main"] >= 20 and infeasible["first"] >= 10, infeasible
    assert infeasible.get("no verdict", 0) <= 0.05 * infeasible["main"], infeasible


@pytest.mark.parametrize("solver", ["HIGHS", "CLARABEL"])
def test_limiter_direct_equals_cvxpy_path_on_recorded_steps(recorded_steps, solver):
    """The whole limiter (main LP, first step's LP, least violation, refinement) against problem.solve().
    Optimal and first-step steps: the same eps (1e-9). Least-violation steps: the refinement re-solves within
    1e-6 rad/s of the least violation, on rows eps barely moves, so solvers' tolerances move eps
    there by up to ~1e-4 rad/s (measured: HiGHS 1.1e-4, Clarabel 1.0e-6) at no cost: the direct
    path must be no worse, neither in its cost nor in its violation."""
    direct = CommandLimiter(_settings(direct=True), 20)
    reference = CommandLimiter(_settings(direct=False, solver=solver), 20)
    floor = np.asarray(direct.settings.command_floor)
    cost_slack = 1e-9 if solver == "HIGHS" else 1e-6  # Clarabel stops ~1e-8 short of the LP optima
    for rates0, sens, cmd, t_s, status in recorded_steps:
        a = direct.solve(rates0, sens, cmd, t_s)
        b = reference.solve(rates0, sens, cmd, t_s)
        assert a.status == b.status == status, t_s
        if status in ("optimal", "first_step", "first_step_unbounded"):
            assert np.max(np.abs(a.eps - b.eps)) < (EPS_TOL if solver == "HIGHS" else 1e-6), t_s
        else:
            w = 1.0 / np.maximum(np.abs(cmd), floor)
            assert np.max(np.abs(a.eps - b.eps)) < 5e-4, t_s
            assert a.max_violation_rad_s <= b.max_violation_rad_s + max(cost_slack, 1e-9), t_s
            assert w @ np.abs(a.eps) <= w @ np.abs(b.eps) + 1e3 * cost_slack, t_s
    # the horizon's LP on 4 of its 146 infeasible steps, which DAQP does not prove infeasible (exit flag -2,
    # cycling); problem.solve() decides them (the same status and eps as the reference, checked above)
    assert direct.direct_fallbacks <= 0.05 * sum(status != "optimal" for *_, status in recorded_steps)


def test_no_daqp_verdict_falls_back_to_problem_solve(recorded_steps, monkeypatch):
    lim = CommandLimiter(_settings(direct=True), 20)
    reference = CommandLimiter(_settings(direct=False), 20)
    monkeypatch.setattr(lp_canonical.daqp, "solve", lambda *a, **k: (np.zeros(a[1].size), 0.0, -4, {"iterations": 0}))
    picked = [s for s in recorded_steps if s[4] == "first_step_unbounded"][:2] + \
             [s for s in recorded_steps if s[4] == "first_step"][:2] + \
             [s for s in recorded_steps if s[4] == "optimal"][:2]
    for rates0, sens, cmd, t_s, status in picked:
        a, b = lim.solve(rates0, sens, cmd, t_s), reference.solve(rates0, sens, cmd, t_s)
        assert a.status == b.status == status and np.allclose(a.eps, b.eps, atol=1e-12)
    # first step (with or without the bound): main, least violation, first step's LP; optimal: main
    assert lim.direct_fallbacks == 2 * 3 + 2 * 3 + 2


def test_direct_path_refuses_what_it_cannot_solve():
    x = cp.Variable(2)
    p = cp.Parameter(2)
    with pytest.raises(CanonicalFormError, match="cones"):
        CanonicalLP(cp.Problem(cp.Minimize(cp.norm(x - p, 2))), [p], [x])
    y = cp.Variable(2, nonneg=True)
    with pytest.raises(CanonicalFormError, match="canonical column"):
        CanonicalLP(cp.Problem(cp.Minimize(cp.sum(y)), [y >= p]), [p], [y])


def test_limit_from_the_horizon_equals_solve_from_the_norms(recorded_steps):
    """``limit`` (the law's call: (N, 3) rates, the reference over the horizon) gives what ``solve``
    gives with the commands' infinity norms, on LP steps and on an inactive one."""
    lim = CommandLimiter(RECORDED, 20)
    rng = np.random.default_rng(4)
    for rates0, sens, cmd, t_s, status in recorded_steps[::7]:
        ref_horizon = rng.uniform(-1.0, 1.0, (20, 3)) * cmd  # |.| <= cmd ...
        ref_horizon[rng.integers(20)] = -cmd  # ... reached once: the same infinity norms
        a = lim.limit(rates0.reshape(20, 3), sens, ref_horizon, t_s)
        b = lim.solve(rates0, sens, cmd, t_s)
        assert a.status == b.status == status and np.array_equal(a.eps, b.eps), t_s
        assert a.max_violation_rad_s == b.max_violation_rad_s
    quiet = 0.25 * recorded_steps[0][0] / np.max(np.abs(recorded_steps[0][0]))
    a = lim.limit(quiet.reshape(20, 3), recorded_steps[0][1], recorded_steps[0][2], 0.1)  # (3,) reference
    assert a.status == "inactive" and np.all(a.eps == 0.0) and a.max_violation_rad_s == pytest.approx(-0.25)
    assert not a.eps.flags.writeable  # shared by every inactive step


@pytest.mark.parametrize("bad", ["rates", "sensitivity", "reference"])
@pytest.mark.parametrize("value", [np.nan, np.inf, -np.inf])
def test_limit_refuses_non_finite_data_on_inactive_steps_too(bad, value):
    lim = CommandLimiter(LimiterSettings(), 20)
    rates, sens, ref = np.full((20, 3), 0.5), np.ones((60, 3)), np.full((20, 3), 0.1)
    {"rates": rates, "sensitivity": sens, "reference": ref}[bad][3, 1] = value
    with pytest.raises(LimiterError, match="non-finite limiter data at t=0.250"):
        lim.limit(rates, sens, ref, 0.25)


def test_limit_takes_huge_finite_data_for_finite():
    """Sums that overflow are not non-finite data: the entry-by-entry check decides."""
    lim = CommandLimiter(LimiterSettings(), 20)
    sens = np.full((60, 3), 1e307)
    with np.errstate(over="ignore"):
        res = lim.limit(np.full((20, 3), 0.5), sens, np.full((20, 3), 0.1), 0.25)
    assert res.status == "inactive"


def test_daqp_leaves_the_shared_bounds_and_senses_unchanged(recorded_steps):
    """The direct path hands DAQP the same lower-bound and sense arrays every step (no copies)."""
    lim = CommandLimiter(RECORDED, 20)
    kept = [(d._blower.copy(), d._sense.copy()) for d in lim.direct_problems]
    for rates0, sens, cmd, t_s, _ in recorded_steps:
        lim.solve(rates0, sens, cmd, t_s)
    assert len(lim.direct_problems) == 4
    for d, (blower, sense) in zip(lim.direct_problems, kept):
        assert np.array_equal(d._blower, blower) and np.array_equal(d._sense, sense)
    assert not lim.main_direct._sense2.any()  # the two-sided rows' senses: all inequalities, still


def _expand(c, a, bu, bl):
    """bl <= A x <= bu back to G x <= h (finite sides only), rows in a canonical order."""
    finite = bl > -1e29
    return c, np.vstack([a, -a[finite]]), np.concatenate([bu, -bl[finite]])


def test_two_sided_data_is_the_canonical_lp_at_random_parameters():
    """The main LP handed to DAQP as bl <= A x <= bu: its 60 mirrored pairs of rate rows folded
    (69 rows instead of 129); expanded back, the same rows as CVXPY's canonical data."""
    lim = CommandLimiter(LimiterSettings(), 20)
    d = lim.main_direct
    assert (d.m, d.m2) == (129, 69)
    rng = np.random.default_rng(6)
    for _ in range(3):
        values = [rng.uniform(-2.0, 2.0, p.shape) for p in lim.main_parameters]
        values[2], values[3], values[4] = np.abs(values[2]), np.abs(values[3]), np.abs(values[4])
        c, g, h = d.data(values)
        c2, g2, h2 = _expand(*d.data_two_sided(values))
        assert np.array_equal(c, c2)
        rows = {tuple(r) + (b,) for r, b in zip(g, h)}
        assert rows == {tuple(r) + (b,) for r, b in zip(g2, h2)} and g2.shape == g.shape


def test_two_sided_path_with_equalities_and_unpaired_rows_equals_highs():
    e = cp.Variable(3)
    a, b = cp.Parameter((4, 3)), cp.Parameter(4)
    problem = cp.Problem(cp.Minimize(cp.sum(e)), [a @ e <= b, a @ e >= -b, e[0] + e[1] == 0.3, e >= -2.0,
                                                  e[2] <= 1.5])
    rng = np.random.default_rng(9)
    lp = CanonicalLP(problem, (a, b), (e,))
    assert lp.n_eq == 1 and lp.m2 == lp.m - 5  # 4 pairs a e <= +-b, and e[2] <= 1.5 with -e[2] <= 2
    for _ in range(5):
        values = (rng.normal(size=(4, 3)), rng.uniform(0.5, 2.0, 4))
        _set((a, b), values)
        problem.solve(solver="HIGHS", output_flag=False)
        sol = lp.solve(values)
        assert sol.verdict == "optimal" and np.max(np.abs(sol.values[e] - e.value)) < 1e-9


def _box_lp(seed):
    """A random LP with what the presolve looks for: boxed eps (singleton rows), one slack per
    row (s >= 0, cost > 0), rows that are and are not reachable within the box."""
    rng = np.random.default_rng(seed)
    e, s = cp.Variable(3), cp.Variable(12)
    a, r, box = cp.Parameter((12, 3)), cp.Parameter(12), cp.Parameter(3, nonneg=True)
    cost = cp.Parameter(3)
    problem = cp.Problem(cp.Minimize(cp.sum(s) + cost @ e),
                         [a @ e + r <= 1 + s, a @ e + r >= -1 - s, e <= box, -box <= e, s >= 0])
    values = (rng.normal(size=(12, 3)), rng.normal(scale=1.5, size=12), rng.uniform(0.1, 1.0, 3),
              rng.normal(scale=0.1, size=3))
    return problem, (a, r, box, cost), (e, s), values


@pytest.mark.parametrize("seed", range(12))
def test_presolve_equals_highs_on_random_box_lps(seed):
    problem, params, variables, values = _box_lp(seed)
    _set(params, values)
    problem.solve(solver="HIGHS", output_flag=False)
    lp = CanonicalLP(problem, params, variables, presolve=True)
    sol = lp.solve(values)
    assert sol.verdict == "optimal" and lp.presolve_misses == 0
    e, s = variables
    value = float(np.sum(sol.values[s]) + values[3] @ sol.values[e])
    assert value == pytest.approx(problem.value, abs=1e-9)


def test_presolve_infeasible_and_refused_points(monkeypatch):
    """Infeasible after presolve is infeasible; a presolved point that misses a row of the full LP
    is not accepted: the full LP is solved instead, and counted."""
    e, t = cp.Variable(2), cp.Variable(1)
    lo = cp.Parameter(2)
    problem = cp.Problem(cp.Minimize(cp.sum(e) + cp.sum(t)),
                         [e >= -1.0, e <= 1.0, t >= 0.0, t <= 1.0, t + e[0] <= 5.0,  # t's row: unreachable
                          e[0] + e[1] >= lo[0], e[0] + e[1] <= lo[1]])
    lp = CanonicalLP(problem, (lo,), (e, t), presolve=True)
    calls = []
    original = lp_canonical.daqp.solve

    def counting(*args, **kwargs):
        calls.append(args[2].shape)
        return original(*args, **kwargs)

    monkeypatch.setattr(lp_canonical.daqp, "solve", counting)
    assert lp.solve((np.array([1.5, -1.5]),)).verdict == "infeasible"
    assert len(calls) == 1 and calls[0][1] == 2  # decided on e alone: t fixed at 0, its rows gone
    good = lp.solve((np.array([-1.5, 1.5]),))
    assert good.verdict == "optimal" and good.values[e].sum() == pytest.approx(-1.5, abs=1e-9)
    assert good.values[t] == pytest.approx(0.0, abs=1e-12) and lp.presolve_misses == 0
    calls.clear()

    def wrong_when_presolved(*args, **kwargs):
        x, f, flag, info = counting(*args, **kwargs)
        return (x + 5.0 if args[2].shape[0] < lp.m else x), f, flag, info

    monkeypatch.setattr(lp_canonical.daqp, "solve", wrong_when_presolved)
    again = lp.solve((np.array([-1.5, 1.5]),))
    assert again.verdict == "optimal" and again.values[e].sum() == pytest.approx(-1.5, abs=1e-9)
    assert lp.presolve_misses == 1 and len(calls) == 2 and calls[1][0] == lp.m


def test_kernels_equal_the_numpy_expressions_they_replace():
    from controller import lp_kernels as k
    rng = np.random.default_rng(8)
    lim = CommandLimiter(LimiterSettings(), 20)
    for d in (lim.main_direct, lim.lv_direct):
        theta = rng.normal(size=d._theta.size)
        out = np.empty(d._size)
        k.scatter(theta, d._source, d._coef, d._target, out)
        assert np.array_equal(out, np.bincount(d._target, weights=d._coef * theta[d._source], minlength=d._size))
    g, x, h = rng.normal(size=(129, 6)), rng.normal(size=6), rng.normal(size=129)
    assert k.max_excess(g, x, h) == pytest.approx(float(np.max(g @ x - h)), abs=1e-14)
    bl = h - 3.0
    assert k.max_excess_two_sided(g, x, h, bl) == pytest.approx(
        float(max(np.max(g @ x - h), np.max(bl - g @ x))), abs=1e-14)
    for bad in (np.nan, np.inf, -np.inf):
        xb = x.copy()
        xb[2] = bad
        assert np.isnan(k.max_excess(g, xb, h)) and np.isnan(k.max_excess_two_sided(g, xb, h, bl))
    r, v, e = rng.normal(size=60), rng.normal(size=(60, 3)), rng.normal(size=3)
    assert k.max_abs_affine(r, v, e) == pytest.approx(float(np.max(np.abs(r + v @ e))), abs=1e-14)
    r[7] = np.nan
    assert np.isnan(k.max_abs_affine(r, v, e))
    rates, ref = rng.normal(size=(20, 3)), rng.normal(size=(20, 3))
    peak, finite = k.max_abs_and_finite(rates, v, ref)
    assert peak == float(np.max(np.abs(rates))) and finite
    assert k.max_abs_and_finite(rates, v, ref[0])[1]  # a (3,) reference (no preview)
    for which in range(3):
        arrays = [rates.copy(), v.copy(), ref.copy()]
        arrays[which][4, 1] = np.nan
        peak, finite = k.max_abs_and_finite(*arrays)
        assert (np.isnan(peak) if which == 0 else not finite)


def test_kernels_are_compiled_when_the_limiter_is_built():
    """No control step compiles: in a fresh process, building the limiter compiles (or loads) every
    kernel, and LP steps (optimal, least violation, inactive, no preview) add no specialization."""
    code = """
import numpy as np
from controller import lp_kernels as k
from controller.limiter import CommandLimiter
from controller.settings import LimiterSettings
names = ("scatter", "max_excess", "max_excess_two_sided", "max_abs_affine", "max_abs_and_finite")
lim = CommandLimiter(LimiterSettings(), 20)
built = [len(getattr(k, n).kernel.signatures) for n in names]
rng = np.random.default_rng(5)
v = rng.normal(size=(60, 3))
rates = rng.uniform(-0.6, 0.6, 60) - v @ np.array([0.4, -0.01, 0.02])
statuses = {lim.limit(rates.reshape(20, 3), v, np.tile([-1.8, 0.0, 0.003], (20, 1)), 0.5).status,
            lim.limit(0.1 * rates.reshape(20, 3), v, np.array([-1.8, 0.0, 0.003]), 0.6).status}
w = np.zeros((60, 3)); w[:, 0] = 1.0
r = np.zeros(60); r[0], r[1] = 1.5, -1.5
statuses.add(lim.limit(r.reshape(20, 3), w, np.tile([-2.0, 0.0, 0.0], (20, 1)), 0.7).status)
import json
print(json.dumps([sorted(statuses), built, [len(getattr(k, n).kernel.signatures) for n in names]]))
"""
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                         cwd=str(pathlib.Path(__file__).resolve().parents[1])).stdout
    statuses, built, after = json.loads(out)
    assert statuses == ["inactive", "least_violation", "optimal"]
    assert all(n >= 1 for n in built) and after == built
