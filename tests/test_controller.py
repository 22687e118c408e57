"""Controller: linearization, discretization, horizon LQ vs an independent QP, limiter vs linprog,
prefilters, and closed-loop integral action on the truth model."""

import dataclasses
import math

import cvxpy as cp
import numpy as np
import pytest
from scipy.optimize import linprog
from scipy.signal import cont2discrete

from aircraft import reduced_model
from aircraft.damage import Damage
from aircraft.truth_plant import TruthModelPlant
from controller.analysis import closed_loop_matrix, first_move_gains, frozen_closed_loop
from controller.design_model import continuous_augmented, discretize
from controller.law import PilotCommand, RecedingHorizonController
from controller.limiter import CommandLimiter, LimiterError
from controller.linearization import jacobian_fast, linearize
from controller.lq import HorizonLQ
from controller.prefilters import FirstOrderFilter, RollFlyingQualitiesFilter
from controller.settings import ControllerSettings, LimiterSettings, Weights


def _random_states(n=8, seed=3):
    rng = np.random.default_rng(seed)
    for _ in range(n):
        x = np.array([rng.uniform(-2.5, 2.5), rng.uniform(-0.5, 0.5), rng.uniform(-0.8, 0.8),
                      rng.uniform(-0.2, 0.2), rng.uniform(-0.15, 0.15)])
        yield x, rng.uniform(-0.5, 0.5), rng.uniform(-2.0, 2.0), rng.uniform(-0.2, 0.2, 3)


def test_jacobian_matches_numerical(derivatives):
    for x, theta, phi, u in _random_states():
        a = jacobian_fast(derivatives, x)
        num = np.zeros((5, 5))
        for j in range(5):
            h = 1e-6
            xp, xm = x.copy(), x.copy()
            xp[j] += h
            xm[j] -= h
            num[:, j] = (reduced_model.fast_dynamics(derivatives, xp, theta, phi, u)
                         - reduced_model.fast_dynamics(derivatives, xm, theta, phi, u)) / (2 * h)
        assert np.allclose(a, num, rtol=1e-6, atol=1e-7), np.abs(a - num).max()


def test_intercept_reproduces_model_at_linearization_point(derivatives):
    for x, theta, phi, u in _random_states():
        lin = linearize(derivatives, x, theta, phi)
        f = reduced_model.fast_dynamics(derivatives, x, theta, phi, u)
        assert np.allclose(lin.a @ x + lin.b @ u + lin.c, f, atol=1e-12)


def test_paper_printed_a_is_small_angle_form(derivatives):
    """At alpha = beta = 0 our exact Jacobian equals the paper's printed A entry by entry."""
    p0, q0, r0 = 1.3, 0.12, 0.04
    d = derivatives
    a = jacobian_fast(d, (p0, q0, r0, 0.0, 0.0))
    paper = np.array([
        [d.c_l_pq * q0 + d.c_l_p, d.c_l_pq * p0 + d.c_l_qr * r0, d.c_l_qr * q0 + d.c_l_r, 0, d.c_l_beta],
        [d.c_m_pr * r0 - 2 * d.c_m_p2 * p0, d.c_m_q, d.c_m_pr * p0 + 2 * d.c_m_p2 * r0, d.c_m_alpha, 0],
        [d.c_n_pq * q0 + d.c_n_p, d.c_n_pq * p0 - d.c_l_pq * r0, d.c_n_r - d.c_l_pq * q0, 0, d.c_n_beta],
        [0.0, 1 + d.c_z_q, 0, d.c_z_alpha, -p0],
        [d.c_y_p, 0, d.c_y_r - 1, p0, d.c_y_beta],
    ])
    assert np.allclose(a, paper)


def test_zoh_discretization_matches_cont2discrete(derivatives):
    x, theta, phi, _ = next(_random_states())
    lin = linearize(derivatives, x, theta, phi)
    ac, bc, cc = continuous_augmented(lin, (0.05, 0.05, 0.05))
    ad, bd_all, *_ = cont2discrete((ac, np.column_stack([bc, cc]), np.eye(8), np.zeros((8, 4))), 0.01, "zoh")
    m = discretize(lin, (0.05, 0.05, 0.05), 0.01)
    assert np.allclose(m.ad, ad, atol=1e-12)
    assert np.allclose(m.bd, bd_all[:, :3], atol=1e-12)
    assert np.allclose(m.cd, bd_all[:, 3], atol=1e-12)


def _qp_first_move(settings, lin, model, xi0, z0, r):
    """The same horizon cost posed directly with state variables in CVXPY."""
    n, dt, w = settings.horizon_steps, settings.dt_s, settings.weights
    xi = cp.Variable((n + 1, 8))
    u = cp.Variable((n, 3))
    z = cp.Variable((n + 1, 3))
    scale = dt ** 2 if w.rate_penalty_form == "per_step" else 1.0
    qa = np.sqrt(np.array([w.q_pdot_s4, w.q_qdot_s4, w.q_rdot_s4, w.q_alphadot_s2, w.q_betadot_s2]) * scale)
    qt = np.sqrt([w.q_p_s2, w.q_alpha, w.q_beta])
    qi = np.sqrt([w.q_int_p, w.q_int_alpha_1_s2, w.q_int_beta_1_s2])
    rd = np.sqrt([w.r_elevator, w.r_aileron, w.r_rudder])
    aa = np.hstack([lin.a, lin.b])
    cons = [xi[0] == xi0, z[0] == z0]
    cost = 0
    for k in range(n):
        cons.append(xi[k + 1] == model.ad @ xi[k] + model.bd @ u[k] + model.cd)
        e = (r if r.ndim == 1 else r[k]) - xi[k + 1][[0, 3, 4]]
        cons.append(z[k + 1] == z[k] + dt * e)
        cost += cp.sum_squares(cp.multiply(qt, e)) + cp.sum_squares(cp.multiply(qi, z[k + 1]))
        cost += cp.sum_squares(cp.multiply(qa, aa @ xi[k + 1] + lin.c))
        cost += cp.sum_squares(cp.multiply(rd, xi[k + 1][5:] - xi[k][5:]))
    cp.Problem(cp.Minimize(cost), cons).solve(solver="CLARABEL", tol_gap_abs=1e-12, tol_gap_rel=1e-12,
                                              tol_feas=1e-12)
    return u.value


@pytest.mark.parametrize("form", ["per_step", "continuous"])
def test_first_lq_move_equals_independent_qp(derivatives, form):
    settings = ControllerSettings(weights=Weights(rate_penalty_form=form))
    lq = HorizonLQ(settings)
    for x, theta, phi, u in list(_random_states(3, seed=11)):
        lin = linearize(derivatives, x, theta, phi)
        model = discretize(lin, settings.actuator_tau_s, settings.dt_s)
        xi0 = np.concatenate([x, u])
        z0 = np.array([0.01, -0.002, 0.001])
        r = np.array([-1.5, 0.02, -0.01])
        ours = lq.solve(model, lin, xi0, z0, r, roll_stick=True)
        ref = _qp_first_move(settings, lin, model, xi0, z0, r)
        assert np.allclose(ours.u_rad[0], ref[0], rtol=1e-4, atol=1e-6), (ours.u_rad[0], ref[0])
        # affine in the reference: the sensitivity predicts a re-solve exactly
        eps = np.array([0.3, -0.01, 0.005])
        again = lq.solve(model, lin, xi0, z0, r + eps, roll_stick=True)
        shifted = ours.shifted(eps)
        assert np.allclose(shifted.u_rad, again.u_rad, atol=1e-9)
        assert np.allclose(shifted.rates_rad_s, again.rates_rad_s, atol=1e-8)
        assert np.allclose(shifted.deflections_rad, again.deflections_rad, atol=1e-9)


def test_lq_with_reference_trajectory_equals_independent_qp(derivatives):
    """A previewed reference r_1..r_N (here a first-order rise) against the CVXPY QP; and a
    trajectory that is constant gives the same answer as the held (3,) reference."""
    settings = ControllerSettings()
    lq = HorizonLQ(settings)
    n = settings.horizon_steps
    x, theta, phi, u = next(_random_states(1, seed=12))
    lin = linearize(derivatives, x, theta, phi)
    model = discretize(lin, settings.actuator_tau_s, settings.dt_s)
    xi0, z0 = np.concatenate([x, u]), np.array([0.0, 0.003, -0.001])
    rise = 1 - np.exp(-0.01 * np.arange(1, n + 1) / 0.5)
    traj = np.column_stack([-1.0 * rise, 0.1 * rise, 0.02 * rise])
    ours = lq.solve(model, lin, xi0, z0, traj, roll_stick=False)
    ref = _qp_first_move(dataclasses.replace(settings, weights=dataclasses.replace(
        settings.weights, q_qdot_s4=settings.weights.q_qdot_s4 * settings.weights.qdot_scale_without_roll_stick,
        q_rdot_s4=settings.weights.q_rdot_s4 * settings.weights.rdot_scale_without_roll_stick)),
        lin, model, xi0, z0, traj)
    assert np.allclose(ours.u_rad[0], ref[0], rtol=1e-4, atol=1e-6), (ours.u_rad[0], ref[0])
    held = np.array([-1.5, 0.02, -0.01])
    a = lq.solve(model, lin, xi0, z0, held, roll_stick=True)
    b = lq.solve(model, lin, xi0, z0, np.tile(held, (n, 1)), roll_stick=True)
    assert np.allclose(a.u_rad, b.u_rad, atol=1e-12)


def _violating_case(seed=5):
    rng = np.random.default_rng(seed)
    v = rng.normal(size=(60, 3))
    eps_star = np.array([0.4, -0.01, 0.02])
    rates0 = rng.uniform(-0.6, 0.6, 60) - v @ eps_star  # eps = eps_star is feasible, eps = 0 is not
    return rates0, v


def test_limiter_relaxes_to_feasibility_and_matches_linprog():
    settings = LimiterSettings()
    lim = CommandLimiter(settings, 20)
    rates0, v = _violating_case()
    ref = np.array([-1.8, 0.0, 0.003])
    assert np.max(np.abs(rates0)) > 1.0
    res = lim.solve(rates0, v, ref, t_s=0.5)
    assert res.status == "optimal"
    assert np.max(np.abs(rates0 + v @ res.eps)) <= 1.0 + 1e-6
    w = 1.0 / np.maximum(np.abs(ref), settings.command_floor)
    # independent LP in (eps, x): min w.x, |rates0 + V eps| <= 1, -x <= eps <= x
    c = np.concatenate([np.zeros(3), w])
    a_ub = np.vstack([np.hstack([v, np.zeros((60, 3))]), np.hstack([-v, np.zeros((60, 3))]),
                      np.hstack([np.eye(3), -np.eye(3)]), np.hstack([-np.eye(3), -np.eye(3)])])
    b_ub = np.concatenate([1 - rates0, 1 + rates0, np.zeros(6)])
    box = np.maximum(np.abs(ref), settings.command_floor) * settings.max_relaxation  # our bound on |eps|
    ref_lp = linprog(c, A_ub=a_ub, b_ub=b_ub, bounds=[(-m, m) for m in box] + [(0, m) for m in box],
                     method="highs")
    assert a_ub.shape[0] == 126
    assert float(w @ np.abs(res.eps)) == pytest.approx(ref_lp.fun, rel=1e-5, abs=1e-7)


def test_limiter_inactive_when_nothing_violated():
    lim = CommandLimiter(LimiterSettings(), 20)
    rng = np.random.default_rng(2)
    res = lim.solve(rng.uniform(-0.9, 0.9, 60), rng.normal(size=(60, 3)), np.array([1.0, 0.0, 0.0]), 0.0)
    assert res.status == "inactive" and np.all(res.eps == 0.0)


def test_limiter_infeasible_returns_least_violation():
    lim = CommandLimiter(LimiterSettings(), 20)
    v = np.zeros((60, 3))
    v[:, 0] = 1.0  # every rate moves together with eps_P ...
    rates0 = np.zeros(60)
    rates0[0], rates0[1] = 1.5, -1.5  # ... so +1.5 and -1.5 cannot both be brought within 1
    res = lim.solve(rates0, v, np.array([-2.0, 0.0, 0.0]), t_s=1.23)
    assert res.status == "least_violation"
    assert res.max_violation_rad_s == pytest.approx(0.5, abs=1e-6)


def test_least_violation_loosens_only_the_rows_eps_cannot_fix():
    """Row 0 is out of eps's reach (1.5 rad/s whatever eps); row 1 (1.4 rad/s) is fixable with
    eps_P = -0.4. Per-row least violation keeps row 1 at the limit instead of at 1.5."""
    lim = CommandLimiter(LimiterSettings(), 20)
    v = np.zeros((60, 3))
    v[1, 0] = 1.0
    rates0 = np.zeros(60)
    rates0[0], rates0[1] = 1.5, 1.4
    res = lim.solve(rates0, v, np.array([-2.0, 0.0, 0.0]), t_s=0.3)
    assert res.status == "least_violation"
    after = rates0 + v @ res.eps
    assert after[0] == pytest.approx(1.5) and after[1] <= 1.0 + 1e-5
    assert res.eps[0] == pytest.approx(-0.4, abs=1e-5)


def test_relaxation_bound_holds_over_the_horizon_and_is_lifted_for_the_first_step():
    """|eps_i| <= max_relaxation * max(|r_i|, floor_i) in the horizon's LP and the first step's: fixing a
    rate that needs eps_alpha = -0.05 rad against a 1-deg alpha command is beyond it. At step 1 the
    fallback then leaves the row (first_step, eps = 0); at step 0 (the move applied) the first step's
    rows are met without the bound (first_step_unbounded)."""
    settings = LimiterSettings()
    lim = CommandLimiter(settings, 20)
    alpha_cmd = math.radians(1.0)
    for row, status, eps_alpha in ((3, "first_step", 0.0), (0, "first_step_unbounded", -0.05)):
        v = np.zeros((60, 3))
        v[row, 1] = 20.0  # rad/s per rad of alpha relaxation
        rates0 = np.zeros(60)
        rates0[row] = 2.0
        res = lim.solve(rates0, v, np.array([0.0, alpha_cmd, 0.0]), t_s=0.7)
        assert res.status == status
        assert res.eps[1] == pytest.approx(eps_alpha, abs=1e-7)
        assert abs(res.eps[0]) < 1e-12 and abs(res.eps[2]) < 1e-12
        assert res.max_violation_rad_s == pytest.approx(1.0 if row == 3 else 0.0, abs=1e-6)


def test_limiter_nan_is_a_clear_error():
    lim = CommandLimiter(LimiterSettings(), 20)
    rates0 = np.full(60, 2.0)
    rates0[7] = np.nan
    with pytest.raises(LimiterError, match="t=0.420"):
        lim.solve(rates0, np.ones((60, 3)), np.zeros(3), t_s=0.42)


def test_prefilter_step_responses_match_closed_form():
    f = FirstOrderFilter(0.25)
    ys = [f.step(1.0, 0.01) for _ in range(100)]
    t = 0.01 * np.arange(1, 101)
    assert np.allclose(ys, 1 - np.exp(-t / 0.25), atol=1e-12)
    roll = RollFlyingQualitiesFilter(0.8, 0.4)
    ys = [roll.step(2.1 if k < 150 else 0.0, 0.01) for k in range(300)]
    t = 0.01 * np.arange(1, 301)
    p15 = 2.1 * (1 - math.exp(-1.5 / 0.8))
    expect = np.where(t <= 1.5 + 1e-9, 2.1 * (1 - np.exp(-t / 0.8)), p15 * np.exp(-(t - 1.5) / 0.4))
    assert np.allclose(ys, expect, atol=1e-12)
    # the filtered pulse integrates to ~140 deg (paper: a 144 deg bank change)
    closed_form = 2.1 * 1.5 - 0.8 * p15 + 0.4 * p15  # rad
    assert math.degrees(closed_form) == pytest.approx(139.7, abs=0.1)
    # preview: the next outputs for a held input, state untouched, equal to stepping
    f = FirstOrderFilter(0.5, initial=0.2)
    ahead = f.preview(1.0, 20, 0.01)
    assert f.y == 0.2
    assert np.allclose(ahead, [FirstOrderFilter(0.5, 0.2).step(1.0, 0.01 * (k + 1)) for k in range(20)], atol=1e-12)
    roll = RollFlyingQualitiesFilter(0.8, 0.4, initial_rad_s=-0.05)  # reversing: arrest, then apply
    ahead = roll.preview(1.0, 30, 0.01)
    assert roll.y == -0.05
    assert np.allclose(ahead, [roll.step(1.0, 0.01) for _ in range(30)], atol=1e-15)
    fresh = RollFlyingQualitiesFilter(0.8, 0.4)
    integral = sum(fresh.step(2.1 if k < 1500 else 0.0, 0.001) * 0.001 for k in range(15000))
    assert integral == pytest.approx(closed_form, rel=2e-3)


def _closed_loop(derivatives_for, trim, pilot_of_t, seconds):
    plant = TruthModelPlant(derivatives_for)
    s = plant.reset(trim)
    ctl = RecedingHorizonController(ControllerSettings(), derivatives_for)
    ctl.reset(s, pilot_of_t(0.0, s))
    out = []
    for k in range(int(round(seconds / 0.01))):
        step = ctl.step(s, pilot_of_t(k * 0.01, s))
        s = plant.step(step.command, 0.01)
        out.append(s)
    return out


def test_truth_model_loop_stable_from_trim_without_command(trim, derivatives_for):
    hist = _closed_loop(derivatives_for, trim, lambda t, s: PilotCommand(0.0, 0.0, trim.beta_rad), 3.0)
    assert max(abs(s.p_stab_rad_s) for s in hist) < 0.01
    assert max(abs(s.alpha_stab_rad) for s in hist) < math.radians(0.1)
    assert abs(hist[-1].q_stab_rad_s - hist[0].q_stab_rad_s) < 0.005


def test_constant_alpha_command_zero_steady_state_error(trim, derivatives_for):
    target = math.radians(2.0)
    hist = _closed_loop(derivatives_for, trim, lambda t, s: PilotCommand(0.0, target, 0.0), 5.0)
    final = np.array([s.alpha_stab_rad for s in hist[-50:]])
    assert np.max(np.abs(final - target)) < math.radians(0.02)


def test_closed_loop_matrix_predicts_one_step_of_the_law(derivatives, derivatives_for):
    """The frozen-time closed loop equals: law's first move, plant model step, integrator update."""
    settings = ControllerSettings()
    lq = HorizonLQ(settings)
    dt = settings.dt_s
    x, theta, phi, u = next(_random_states(1, seed=21))
    lin = linearize(derivatives, x, theta, phi)
    model = discretize(lin, settings.actuator_tau_s, dt)
    plant = discretize(linearize(derivatives_for(Damage(rudder=0.5)), x, theta, phi), settings.actuator_tau_s, dt)
    f, fz = first_move_gains(lq, model, lin, roll_stick=True)
    acl = closed_loop_matrix(f, fz, plant, dt)
    r = np.array([-0.5, 0.01, 0.0])

    def one_step(xi, z):
        u0 = lq.solve(model, lin, xi, z, r, roll_stick=True).u_rad[0]
        xi_next = plant.ad @ xi + plant.bd @ u0 + plant.cd
        return np.concatenate([xi_next, z + dt * (r - xi_next[[0, 3, 4]])])

    rng = np.random.default_rng(4)
    s0 = np.concatenate([x, u, [0.01, -0.02, 0.005]])
    for _ in range(3):
        ds = rng.normal(scale=0.01, size=11)
        assert np.allclose(one_step(*np.split(s0 + ds, [8])) - one_step(*np.split(s0, [8])), acl @ ds, atol=1e-10)


def test_closed_loop_analysis_flags_the_lateral_divergence_we_flew(derivatives_for):
    """After the roll with 50 % rudder loss (controller told), lowering the yaw-acceleration penalty
    off the roll stick to a tenth made a ~5 rad/s lateral oscillation grow on the truth model (beta
    peak-to-peak 0.44 -> 0.78 deg over 8 s). The frozen-time analysis must see that, and see the
    default settings damped."""
    damaged = derivatives_for(Damage(rudder=0.5))
    x, theta, phi = np.zeros(5), 0.0, math.radians(-72.0)
    results = {}
    for rdot_scale in (0.1, Weights().rdot_scale_without_roll_stick):
        settings = ControllerSettings(weights=Weights(rdot_scale_without_roll_stick=rdot_scale))
        lin = linearize(damaged, x, theta, phi)
        model = discretize(lin, settings.actuator_tau_s, settings.dt_s)
        results[rdot_scale] = frozen_closed_loop(HorizonLQ(settings), model, lin, model, roll_stick=False)
    low = results[0.1]
    assert low.min_damping < 0 and low.max_real_s_1_s > 0 and low.unstable_modes == 2
    assert 4.0 < low.least_damped_freq_rad_s < 6.0  # the ~1.3-s period seen in the time history
    default = results[Weights().rdot_scale_without_roll_stick]
    assert default.min_damping >= 0.1 and default.max_real_s_1_s < 0 and default.unstable_modes == 0


def test_a_dead_surface_held_at_lambda_one_is_set_apart_with_the_integrators(derivatives):
    """Whole rudder lost, told: two poles at lambda = 1 (the beta integrator and the dead rudder held
    where it is), neither moving the aircraft. Their split between 'integrator' and 'other' was
    arbitrary (0.0 vs -7e-14 1/s flipped a '< 0' verdict between two builds); both are set apart now."""
    dead = dataclasses.replace(derivatives, c_n_dr=0.0, c_l_dr=0.0, c_y_dr=0.0)
    settings = ControllerSettings()
    lq = HorizonLQ(settings)
    for x in ([-1.0, 0.1, 0.05, 0.05, 0.01], [0.0, 0.0, 0.0, 0.0, 0.0]):
        lin = linearize(dead, np.array(x), 0.1, 0.5)
        model = discretize(lin, settings.actuator_tau_s, settings.dt_s)
        modes = frozen_closed_loop(lq, model, lin, model, True)
        assert np.sum(np.abs(modes.eigenvalues - 1.0) < 1e-9) == 2
        assert modes.max_real_non_integrator_s_1_s < -1e-3  # the aircraft's own slowest mode, not rounding
        assert abs(modes.max_real_integrator_s_1_s) < 1e-9
