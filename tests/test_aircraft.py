"""Aircraft: trim, derivative set vs JSBSim, both plants, damage, frames and signs."""

import json
import math

import numpy as np
import pytest

from aircraft import damage, frames, jsbsim_fdm, reduced_model
from aircraft.condition import EnvelopeError, FlightCondition, SurfaceCommand
from aircraft.damage import INTACT, Damage
from aircraft.derivatives import DerivativeSet
from aircraft.extraction import stab_body_state
from aircraft.jsbsim_plant import JSBSimPlant
from aircraft.trim import TrimError, trim_level_turn
from aircraft.truth_plant import TruthModelPlant


def test_qbar_at_paper_condition(trim):
    assert abs(trim.qbar_psf - 499.0) <= 1.0


def test_trim_residuals_and_turn_kinematics(trim):
    assert max(abs(v) for v in trim.residuals) < 1e-6
    phi = math.radians(72.0)
    assert trim.nz_g == pytest.approx(1.0 / math.cos(phi), rel=0.01)
    assert trim.turn_rate_rad_s == pytest.approx(32.168 * math.tan(phi) / trim.vt_fps, rel=1e-3)
    p, q, r = trim.rates_stab_rad_s
    # steady level turn: theta_dot = Q cos(phi) - R sin(phi) = 0
    assert abs(q * math.cos(trim.phi_stab_rad) - r * math.sin(trim.phi_stab_rad)) < 1e-4
    assert abs(math.degrees(trim.alpha_body_rad) - 5.0) < 1.0  # paper: ~6 deg body AOA at 3 g


def test_trim_holds_open_loop_for_two_seconds(trim):
    plant = JSBSimPlant()
    s0 = plant.reset(trim)
    hold = SurfaceCommand(*trim.surfaces_rad)
    for _ in range(200):
        s = plant.step(hold, 0.01)
    assert abs(s.altitude_ft - s0.altitude_ft) <= 10.0
    assert abs(math.degrees(s.phi_stab_rad - s0.phi_stab_rad)) <= 0.5


def test_untrimmable_condition_raises_clear_error():
    with pytest.raises(TrimError, match="cannot trim .*M=0.300.*best max residual"):
        trim_level_turn(FlightCondition(mach=0.3, load_factor_g=5.0))


@pytest.mark.parametrize("kw", [{"mach": 3.0}, {"bank_deg": 120.0}, {"altitude_ft": -5.0},
                                {"load_factor_g": 12.0}])
def test_out_of_envelope_condition_rejected(kw):
    with pytest.raises(EnvelopeError):
        FlightCondition(**kw)


def _jsbsim_fast_accelerations(fdm, trim, x_fast, surfaces):
    """JSBSim's (P_dot, Q_dot, R_dot, d(W/U)/dt, d(V/U)/dt) in stability axes."""
    p, q, r, alpha, beta = x_fast
    state = stab_body_state(trim, p, q, r, alpha, beta, trim.phi_stab_rad, trim.theta_stab_rad)
    jsbsim_fdm.set_state(fdm, state, surfaces, trim.throttle_cmd_norm)
    jsbsim_fdm.engine_steady_state(fdm)
    acc = jsbsim_fdm.body_accelerations(fdm)
    rm = frames.body_to_stab_matrix(trim.alpha_body_rad)
    uvw = rm @ np.array([state.u_fps, state.v_fps, state.w_fps])
    duvw = rm @ acc[:3]
    wdot = (duvw[2] * uvw[0] - uvw[2] * duvw[0]) / uvw[0] ** 2
    vdot = (duvw[1] * uvw[0] - uvw[1] * duvw[0]) / uvw[0] ** 2
    return np.concatenate([rm @ acc[3:], [wdot, vdot]])


PERTURBATIONS = [("P", 0, 0.05), ("Q", 1, 0.05), ("R", 2, 0.05), ("alpha", 3, math.radians(1.0)),
                 ("beta", 4, math.radians(1.0)), ("de", 5, math.radians(1.0)), ("da", 6, math.radians(1.0)),
                 ("dr", 7, math.radians(1.0))]
# Absolute floor per output (P_dot, Q_dot, R_dot [rad/s^2], alpha_dot, beta_dot [rad/s]): effects the
# paper's model has no term for (e.g. JSBSim's roll moment from alpha via Cndr(alpha) * trim rudder,
# 0.006 rad/s^2 per deg, ~2 % of one degree of aileron) must stay below it.
FLOORS = np.array([0.01, 0.01, 0.01, 1e-3, 1e-3])


@pytest.mark.parametrize("name,index,step", PERTURBATIONS)
def test_derivative_set_reproduces_jsbsim_accelerations(trim, derivatives, name, index, step):
    """Symmetric perturbations through JSBSim's full equations of motion (inertia tensor,
    body->stability rotation, gravity, kinematics) vs the 7-state model: within 5 % + floor."""
    fdm = jsbsim_fdm.new_fdm()
    p, q, r = trim.rates_stab_rad_s
    x0 = np.array([p, q, r, 0.0, trim.beta_rad, *trim.surfaces_rad])
    xp, xm = x0.copy(), x0.copy()
    xp[index] += step
    xm[index] -= step

    def model(x):
        return reduced_model.fast_dynamics(derivatives, x[:5], trim.theta_stab_rad, trim.phi_stab_rad, x[5:])

    def js(x):
        return _jsbsim_fast_accelerations(fdm, trim, x[:5], x[5:])

    d_js = 0.5 * (js(xp) - js(xm))
    d_model = 0.5 * (model(xp) - model(xm))
    scale = np.max(np.abs(d_js))
    err = np.abs(d_model - d_js)
    assert np.all(err <= 0.05 * scale + FLOORS), (
        f"{name}: JSBSim d(acc)={np.array2string(d_js, precision=5)} "
        f"model d(acc)={np.array2string(d_model, precision=5)}")


def test_model_is_at_equilibrium_at_jsbsim_trim(trim, derivatives):
    p, q, r = trim.rates_stab_rad_s
    acc = reduced_model.fast_dynamics(derivatives, (p, q, r, 0.0, trim.beta_rad), trim.theta_stab_rad,
                                      trim.phi_stab_rad, trim.surfaces_rad)
    assert np.max(np.abs(acc)) < 1e-3, acc


def _fly_open_loop(plant, trim, channel, amplitude_rad, seconds=2.0):
    s0 = plant.reset(trim)
    base = np.array(s0.surfaces_rad)
    out = []
    for k in range(int(seconds / 0.01)):
        t = k * 0.01
        u = base.copy()
        if t < 0.5:
            u[channel] += amplitude_rad
        elif t < 1.0:
            u[channel] -= amplitude_rad
        s = plant.step(SurfaceCommand(*u), 0.01)
        out.append([s.p_stab_rad_s, s.q_stab_rad_s, s.r_stab_rad_s, s.alpha_stab_rad, s.beta_rad, s.phi_stab_rad])
    return np.array(out)


@pytest.mark.parametrize("channel,amplitude_deg", [(1, 2.0), (0, 0.5)], ids=["aileron", "elevator"])
def test_open_loop_doublet_both_plants_agree(trim, derivatives_for, channel, amplitude_deg):
    """Tolerance: per signal, max |JSBSim - truth| <= 15 % of the signal's peak excursion + a floor
    (0.005 rad/s for rates, 0.1 deg for angles)."""
    js = _fly_open_loop(JSBSimPlant(), trim, channel, math.radians(amplitude_deg))
    tm = _fly_open_loop(TruthModelPlant(derivatives_for), trim, channel, math.radians(amplitude_deg))
    names = ["P", "Q", "R", "alpha", "beta", "phi"]
    floors = [0.005, 0.005, 0.005, math.radians(0.1), math.radians(0.1), math.radians(0.1)]
    problems = []
    for i, name in enumerate(names):
        excursion = np.max(np.abs(js[:, i] - js[0, i]))
        diff = np.max(np.abs(js[:, i] - tm[:, i]))
        if diff > 0.15 * excursion + floors[i]:
            problems.append(f"{name}: max diff {diff:.5f}, JSBSim excursion {excursion:.5f}")
    assert not problems, "; ".join(problems)


def test_rudder_damage_halves_yawing_moment(trim, derivatives_for):
    fdm = jsbsim_fdm.new_fdm()

    def yaw_moment(fraction, rudder):
        fdm[damage.RUDDER_AREA_PROPERTY] = fraction
        jsbsim_fdm.set_state(fdm, trim.body, (trim.elevator_rad, trim.aileron_rad, rudder), trim.throttle_cmd_norm)
        return jsbsim_fdm.aero_forces_moments(fdm)[5]

    dr = math.radians(5.0)
    intact = yaw_moment(1.0, dr) - yaw_moment(1.0, 0.0)
    damaged = yaw_moment(0.5, dr) - yaw_moment(0.5, 0.0)
    assert damaged / intact == pytest.approx(0.5, rel=1e-6)
    assert derivatives_for(Damage(rudder=0.5)).c_n_dr / derivatives_for(INTACT).c_n_dr == pytest.approx(0.5, rel=1e-3)
    # the fin share: directional stability drops, but not to zero. N'_beta = c4 L_beta + c9 N_beta
    # mixes the C_n_beta and C_l_beta scales, so the primed ratio lies between the two.
    ratio = derivatives_for(Damage(rudder=0.5)).c_n_beta / derivatives_for(INTACT).c_n_beta
    assert damage.fin_scale("Cnb", 0.5) < ratio < damage.fin_scale("Clb", 0.5)


def test_elevator_damage_is_a_less_effective_deflection(trim, derivatives_for):
    """Effectiveness e: the tail's tables see e * delta_e, so at e = 0.5 a deflection gives the
    pitching moment and lift that half of it gives intact; C_m_de halves in the derivative set."""
    fdm = jsbsim_fdm.new_fdm()

    def forces_moments(effectiveness, de):
        fdm[damage.ELEVATOR_EFFECTIVENESS_PROPERTY] = effectiveness
        jsbsim_fdm.set_state(fdm, trim.body, (de, trim.aileron_rad, trim.rudder_rad), trim.throttle_cmd_norm)
        return jsbsim_fdm.aero_forces_moments(fdm)

    de = math.radians(-6.0)
    damaged, intact_half = forces_moments(0.5, de), forces_moments(1.0, de / 2)
    assert damaged[4] == pytest.approx(intact_half[4], rel=1e-9)  # pitching moment
    assert damaged[2] == pytest.approx(intact_half[2], rel=1e-9)  # body Z force
    assert forces_moments(1.0, de)[4] != pytest.approx(damaged[4], rel=1e-3)
    ratio = derivatives_for(Damage(elevator=0.5)).c_m_de / derivatives_for(INTACT).c_m_de
    assert ratio == pytest.approx(0.5, rel=0.02)
    with pytest.raises(ValueError, match="unknown damaged surface"):
        INTACT.with_surface("canard", 0.5)


def test_damage_property_can_change_mid_run(trim):
    plant = JSBSimPlant()
    plant.reset(trim)
    cmd = SurfaceCommand(trim.elevator_rad, trim.aileron_rad, trim.rudder_rad + math.radians(3))
    plant.step(cmd, 0.2)
    plant.apply_failure("rudder", 0.5)
    assert plant.fdm[damage.RUDDER_AREA_PROPERTY] == 0.5
    plant.step(cmd, 0.01)  # the fin scales are FCS functions: they update on the next frame
    assert plant.fdm["damage/cnb-scale"] == pytest.approx(damage.fin_scale("Cnb", 0.5))
    with pytest.raises(ValueError, match="fraction"):
        plant.apply_failure("rudder", 1.5)


def test_derivative_set_json_round_trip(derivatives):
    text = derivatives.to_json()
    again = DerivativeSet.from_json(text)
    assert again == derivatives
    data = json.loads(text)
    assert data["units"]["c_l_p"] == "1/s"
    assert data["provenance"]["jsbsim_version"]


def test_frame_round_trips():
    rng = np.random.default_rng(0)
    for _ in range(20):
        a = rng.uniform(-0.3, 0.5)
        pqr = rng.uniform(-2, 2, 3)
        back = frames.rates_stab_to_body(*frames.rates_body_to_stab(*pqr, a), a)
        assert np.allclose(back, pqr)
        eul = (rng.uniform(-3, 3), rng.uniform(-1.2, 1.2), rng.uniform(-3, 3))
        back = frames.euler_stab_to_body(*frames.euler_body_to_stab(*eul, a), a)
        assert np.allclose(frames.wrap_angle_rad(np.array(back) - np.array(eul)), 0.0, atol=1e-9)


def test_stability_frame_signs():
    """Body x is above the velocity by alpha_ref: a purely body-x roll rate appears in
    stability axes as +P cos(a) and -P sin(a) of yaw; velocity along body x has alpha_stab = -a."""
    a = math.radians(5.0)
    p, q, r = frames.rates_body_to_stab(1.0, 0.0, 0.0, a)
    assert p == pytest.approx(math.cos(a)) and r == pytest.approx(-math.sin(a))
    alpha_s, beta = frames.aero_angles_stab(100.0, 0.0, 0.0, a)
    assert alpha_s == pytest.approx(-a) and beta == pytest.approx(0.0)
    alpha_s, beta = frames.aero_angles_stab(100.0, 10.0, 100.0 * math.tan(a), a)
    assert alpha_s == pytest.approx(0.0, abs=1e-12) and beta > 0


def test_surface_sign_conventions(trim):
    """Positive aileron rolls right (P > 0); positive elevator pitches nose down (Q drops);
    positive rudder yaws nose left (R drops). Pinned on JSBSim itself."""
    for channel, index, expect in [(1, 0, +1), (0, 1, -1), (2, 2, -1)]:
        plant = JSBSimPlant()
        s0 = plant.reset(trim)
        u = list(trim.surfaces_rad)
        u[channel] += math.radians(3.0)
        s = plant.step(SurfaceCommand(*u), 0.15)
        change = s.fast_state[index] - s0.fast_state[index]
        assert np.sign(change) == expect, (channel, change)


def test_derivative_signs_physical(derivatives):
    d = derivatives
    assert d.c_l_p < 0 and d.c_n_r < 0 and d.c_m_q < 0  # damping
    assert d.c_n_beta > 0  # weathercock stability
    assert d.c_l_beta < 0  # dihedral effect
    assert d.c_l_da > 0 and d.c_n_dr < 0 and d.c_m_de < 0
    assert d.c_z_alpha < 0  # lift slope
