"""Turbulence and gusts (aircraft/atmosphere.py, [atmosphere]) on both plants."""

import dataclasses
import json
import math
import re

import numpy as np
import pytest

from aircraft import frames, jsbsim_fdm
from aircraft.atmosphere import AtmosphereSettings, Gust
from aircraft.turbulence import (WINGSPAN_FT, MilspecTurbulence, ReplayedTurbulence, dryden_parameters,
                                 turbulence_seed)
from aircraft.condition import SurfaceCommand
from aircraft.jsbsim_plant import JSBSimPlant
from aircraft.truth_plant import TruthModelPlant
from harness import metrics, scenario
from harness.cli import main
from harness.run import run_scenario

UP_GUST = AtmosphereSettings(gusts=(Gust(0.2, down_fps=-30.0, ramp_s=0.3, hold_s=0.2, decay_s=0.3),))


def _open_loop(plant, trim, atmosphere, seed=0, steps=120):
    """Surfaces held at the plant's trim; rows (alpha deg, beta deg, P, Q, R rad/s, nz g) every 10 ms."""
    plant.set_atmosphere(atmosphere, seed)
    st = plant.reset(trim)
    cmd = SurfaceCommand(*st.surfaces_rad)
    rows = []
    for _ in range(steps):
        rows.append((math.degrees(st.alpha_stab_rad), math.degrees(st.beta_rad), st.p_stab_rad_s, st.q_stab_rad_s,
                     st.r_stab_rad_s, st.nz_g))
        st = plant.step(cmd, 0.01)
    return np.array(rows)


def test_wingspan_is_the_jsbsim_models():
    assert jsbsim_fdm.new_fdm()["metrics/bw-ft"] == WINGSPAN_FT


def test_one_cosine_gust_profile_is_fgwinds():
    g = Gust(1.0, down_fps=-10.0, ramp_s=0.4, hold_s=0.2, decay_s=0.5)
    assert [g.factor(t) for t in (0.0, 0.2, 0.4, 0.5, 0.6, 0.85, 1.1, 1.2)] == pytest.approx(
        [0.0, 0.5, 1.0, 1.0, 1.0, 0.5, 0.0, 0.0], abs=1e-12)
    assert g.end_s == pytest.approx(2.1)


def test_an_up_gust_moves_both_plants_alike(trim, derivatives_for):
    """The equivalent disturbance: a 30 ft/s vertical gust in the 72-deg turn (mostly sideslip there)."""
    effect = {}
    for name, make in (("truth", lambda: TruthModelPlant(derivatives_for)), ("jsbsim", JSBSimPlant)):
        effect[name] = _open_loop(make(), trim, UP_GUST) - _open_loop(make(), trim, AtmosphereSettings())
    t, j = effect["truth"], effect["jsbsim"]
    assert np.abs(j[:20]).max() == 0.0  # nothing before the gust's start (0.2 s)
    for col, tol in ((0, 0.03), (1, 0.03), (2, 0.08)):  # alpha, beta, P: peak effects within 3-8 %
        assert np.abs(t[:, col]).max() == pytest.approx(np.abs(j[:, col]).max(), rel=tol)
    # 0.1 s into the gust (factor 0.25), before the aircraft responds: a vertical gust in a 72-deg bank shows
    # as alpha 0.25 * 30 cos(72)/U and beta 0.25 * 30 sin(72)/U (rad)
    u, phi = trim.vt_fps, trim.phi_stab_rad
    for plant in (t, j):
        assert plant[30, 0] == pytest.approx(math.degrees(0.25 * 30 * math.cos(phi) / u), rel=0.15)
        assert abs(plant[30, 1]) == pytest.approx(math.degrees(0.25 * 30 * math.sin(phi) / u), rel=0.15)


MODERATE = AtmosphereSettings("milspec", 4)
PLANT_DT_S = 1.0 / 400.0


def _span_filtered_rate(x, tau_s, gain_1_ft, dt_s=PLANT_DT_S):
    """Yeager's span filter of a gust velocity's change: y_k = (1 - T/tau) y_k-1 + gain (x_k - x_k-1),
    = (1/V) dx/dt low-passed at tau (gain = 1/(V tau))."""
    out, y, prev = np.zeros(len(x)), 0.0, 0.0
    for i, v in enumerate(x):
        y = (1.0 - dt_s / tau_s) * y + gain_1_ft * (v - prev)
        prev, out[i] = v, y
    return out


def _jsbsim_turbulence_path(trim, seed, steps):
    """JSBSim with surfaces held in moderate turbulence: per 400-Hz step its turbulence as the
    aerodynamics see it, wind (N, E, D ft/s) and rate gusts turned into NED (p about north, q about
    east, r about down, rad/s), and the true airspeed (ft/s)."""
    p = JSBSimPlant()
    p.set_atmosphere(MODERATE, seed)
    p.reset(trim)
    f, cmd, rows = p.fdm, SurfaceCommand(*trim.surfaces_rad), []
    psiw = f["atmosphere/psiw-rad"]
    for _ in range(steps):
        p.step(cmd, PLANT_DT_S)
        c = frames.dcm_ned_to_body(f["attitude/phi-rad"], f["attitude/theta-rad"], f["attitude/psi-rad"])
        vel, rates_body = jsbsim_fdm.turbulence_body(f)
        rows.append([*vel, *(c.T @ rates_body), f["velocities/vt-fps"]])
    return np.array(rows), psiw


def test_jsbsim_turbulence_in_a_still_steady_wind_at_azimuth_zero(trim):
    """The trim's initial condition left a rounding-size steady wind, so FGWinds turned its turbulence
    by atan2(east, north) of it (3.43 rad); now the wind is exactly zero and psi_w = 0."""
    p = JSBSimPlant()
    p.set_atmosphere(MODERATE, 1)
    p.reset(trim)
    for _ in range(3):
        p.step(SurfaceCommand(*trim.surfaces_rad), 0.01)
        assert p.fdm["atmosphere/psiw-rad"] == 0.0
        assert [p.fdm[f"atmosphere/wind-{a}-fps"] for a in ("north", "east", "down")] == [0.0, 0.0, 0.0]


def test_still_air_aero_rates_are_jsbsims_own(trim):
    """The variant's corrected aero rates (vvroll/[pqr]-aero-rad_sec) are JSBSim's own, bit for bit, in still
    air, including after run_ic (the trim and the derivative extraction read forces there)."""
    p = JSBSimPlant()
    p.reset(trim)
    for k in range(20):
        for a in "pqr":
            assert p.fdm[f"vvroll/{a}-aero-rad_sec"] == p.fdm[f"velocities/{a}-aero-rad_sec"]
        p.step(SurfaceCommand(trim.surfaces_rad[0], trim.surfaces_rad[1] + 0.01 * k, trim.surfaces_rad[2]), 0.01)


def test_rate_gust_signs_follow_the_derivation_on_both_plants(trim):
    """q_g = -dw_g/dx and r_g = +dv_g/dx (aircraft.atmosphere's docstring): in NED at psi_w = 0 the pitch gust
    (about east) is -(1/V) d(w_down)/dt and the yaw gust (about down) +(1/V) d(v_east)/dt, span-filtered.
    FGWinds alone (Yeager's signs) gives +, + and failed the first; JSBSim's own sample path is checked as the
    aerodynamics read it, the truth model's generator as it is."""
    b = WINGSPAN_FT
    jsb, _ = _jsbsim_turbulence_path(trim, 1, 1200)
    v = jsb[:, 6].mean()
    par = dryden_parameters(trim.condition.altitude_ft, 4, 0.0, v, PLANT_DT_S)
    truth, own = (np.array([np.concatenate(m.step()) for _ in range(1200)])
                  for m in (MilspecTurbulence(par, 1, "fgwinds"), MilspecTurbulence(par, 1, "numpy")))
    for name, x in (("jsbsim", jsb), ("truth", truth), ("truth, numpy", own)):
        q_expected = -_span_filtered_rate(x[:, 2], 4 * b / math.pi / v, math.pi / 4 / b)
        r_expected = _span_filtered_rate(x[:, 1], 3 * b / math.pi / v, math.pi / 3 / b)
        assert np.corrcoef(x[100:, 4], q_expected[100:])[0, 1] > 0.999, name
        assert np.corrcoef(x[100:, 5], r_expected[100:])[0, 1] > 0.999, name
        assert x[100:, 4].std() == pytest.approx(q_expected[100:].std(), rel=0.02), name


def test_truth_generator_draws_jsbsims_deviates_and_flies_its_sample_path(trim):
    """FGWindsNormal reproduces the deviates of JSBSim's turbulence for the same seed: its first sample to
    1e-7 (the filters' airspeed: JSBSim's moves with the aircraft), and 1 s of the path (wind and rates)
    within 1 % of sigma; numpy's generator is another path."""
    jsb, _ = _jsbsim_turbulence_path(trim, 2, 400)
    par = dryden_parameters(trim.condition.altitude_ft, 4, 0.0, trim.vt_fps, PLANT_DT_S)
    m = MilspecTurbulence(par, 2, "fgwinds")
    truth = np.array([np.concatenate(m.step()) for _ in range(400)])
    assert truth[0, :3] == pytest.approx(jsb[0, :3], rel=1e-7)
    for col in range(6):
        scale = jsb[:, col].std()
        assert np.abs(truth[:, col] - jsb[:, col]).max() < 0.01 * scale * 4, col
    other = MilspecTurbulence(par, 2, "numpy")
    own = np.array([np.concatenate(other.step()) for _ in range(400)])
    assert abs(np.corrcoef(own[:, 0], jsb[:, 0])[0, 1]) < 0.9


def test_jsbsims_sample_path_replayed_into_the_truth_model_moves_it_alike(trim, derivatives_for):
    """JSBSim's own turbulence (velocity and rate gusts) flown by the truth model sample by sample, surfaces
    held for 1.5 s: the turbulence's effect (turbulent minus still-air run of each plant) agrees in alpha, beta,
    P, Q, R and nz. Measured: correlation 0.999-1.000 (nz 0.985), RMS ratio truth/JSBSim 0.96 (R) to 1.01 (P 0.99;
    0.91 with the trim's airspeed derivatives, before speed_derivatives_at). Before the
    u-gust's airspeed terms (aircraft.atmosphere.speed_derivatives) Q correlated at 0.38 and nz lacked about
    half its response; with Yeager's pitch-gust sign on one plant only, Q correlated at -0.2."""
    steps = 600
    jsb, _ = _jsbsim_turbulence_path(trim, 3, steps)
    still_j = _open_loop(JSBSimPlant(), trim, AtmosphereSettings(), steps=steps // 4)
    turb_j = _open_loop(JSBSimPlant(), trim, MODERATE, seed=3, steps=steps // 4)
    truth = TruthModelPlant(derivatives_for)
    still_t = _open_loop(truth, trim, AtmosphereSettings(), steps=steps // 4)
    truth.replay = ReplayedTurbulence(jsb[:, :3], jsb[:, 3:6])
    turb_t = _open_loop(truth, trim, MODERATE, steps=steps // 4)
    ej, et = turb_j - still_j, turb_t - still_t
    for col, name in enumerate(("alpha", "beta", "P", "Q", "R", "nz")):
        corr = np.corrcoef(ej[:, col], et[:, col])[0, 1]
        ratio = et[:, col].std() / ej[:, col].std()
        print(f"{name}: correlation {corr:.3f}, RMS ratio {ratio:.2f}")
        assert corr > (0.98 if name == "nz" else 0.99) and 0.93 < ratio < 1.07, (name, corr, ratio)


def test_a_tail_gust_moves_both_plants_alike(trim, derivatives_for):
    """A 30-ft/s 1-cosine gust from behind (north, along the initial flight path), surfaces held: the airspeed
    drop's lift, nz and pitch effects (dynamic pressure, Mach tables, LEF law: the speed derivatives) agree."""
    gust = AtmosphereSettings(gusts=(Gust(0.2, north_fps=30.0, ramp_s=0.3, hold_s=0.6, decay_s=0.3),))
    effect = {}
    for name, make in (("truth", lambda: TruthModelPlant(derivatives_for)), ("jsbsim", JSBSimPlant)):
        effect[name] = _open_loop(make(), trim, gust) - _open_loop(make(), trim, AtmosphereSettings())
    t, j = effect["truth"][:120], effect["jsbsim"][:120]
    for col, name in ((0, "alpha"), (3, "Q"), (5, "nz")):
        assert np.abs(t[:, col]).max() == pytest.approx(np.abs(j[:, col]).max(), rel=0.08), name
    assert np.abs(j[:, 5]).max() > 0.3  # 0.36 g: 2 u_g/V of the turn's 3.2 g, and more (Mach, LEF)


def test_equivalent_turbulence_filter_has_the_milspec_intensities():
    par = dryden_parameters(10000.0, 4, 0.0, 754.0, 1 / 400)
    assert par["sig_w"] == pytest.approx(10.1 + (2500 / 7500) * (8.0 - 10.1))  # Fig. 7, curve 4, at 10,000 ft
    assert par["L_w"] == 1750.0 and par["sig_p"] == pytest.approx(1.9 / math.sqrt(1750 * 30) * par["sig_w"])
    m = MilspecTurbulence(par, 0)
    x = np.array([np.concatenate(m.step()) for _ in range(120_000)])  # 300 s, ~130 scale times
    assert x[:, 0].std() == pytest.approx(par["sig_u"], rel=0.15)
    assert x[:, 2].std() == pytest.approx(par["sig_w"], rel=0.15)
    assert x[:, 3].std() == pytest.approx(par["sig_p"], rel=0.05)


def test_jsbsim_turbulence_seeded_same_seed_same_path_other_seed_other(trim):
    def turb(seed):
        p = JSBSimPlant()
        p.set_atmosphere(AtmosphereSettings("milspec", 4), seed)
        p.reset(trim)
        out = []
        for _ in range(50):
            p.step(SurfaceCommand(*trim.surfaces_rad), 0.01)
            out.append(jsbsim_fdm.wind_ned_fps(p.fdm))
        return np.array(out)
    a, b, c = turb(1), turb(1), turb(2)
    assert np.array_equal(a, b) and not np.allclose(a, c)
    assert np.abs(a).max() > 0.5  # it blows
    assert turbulence_seed(1) != turbulence_seed(2)


ATMO = """name = "turbulent"
duration_s = 1.0
seed = 5
claims = "alpha_pulse"
[commands]
alpha_deg = [{kind = "pulse", amplitude = 3.0, start_s = 0.0, duration_s = 0.5}]
[atmosphere]
turbulence = "milspec"
severity = "moderate"
[[atmosphere.gusts]]
t_s = 0.3
east_fps = 10.0
down_fps = -20.0
ramp_s = 0.2
decay_s = 0.2
"""


def test_atmosphere_table_round_trips():
    s = scenario.from_dict(scenario.tomllib.loads(ATMO))
    assert s.atmosphere.severity == 4 and s.atmosphere.gusts[0].east_fps == 10.0
    back = scenario.from_dict(scenario.to_raw(s))
    assert dataclasses.replace(back, source=s.source, group=s.group) == s


BAD = {
    "model": ('turbulence = "dryden"\nseverity = 3\n', "atmosphere.turbulence: expected one of none"),
    "severity_name": ('turbulence = "milspec"\nseverity = "awful"\n', "atmosphere.severity: expected light"),
    "severity_range": ('turbulence = "milspec"\nseverity = 9\n', "atmosphere.severity: expected light"),
    "severity_missing": ('turbulence = "milspec"\n', "atmosphere.severity: give a severity"),
    "severity_alone": ('severity = 3\n', "atmosphere.severity: give a severity"),
    "wind20": ('turbulence = "milspec"\nseverity = 3\nwindspeed_20ft_fps = -1.0\n',
               "atmosphere.windspeed_20ft_fps: must be in"),
    "unknown": ('gale = 3\n', "atmosphere.gale: unknown key"),
    "gust_late": ('[[atmosphere.gusts]]\nt_s = 5.0\ndown_fps = 10.0\n', "atmosphere.gusts[0].t_s: must be within"),
    "gust_key": ('[[atmosphere.gusts]]\nt_s = 0.1\nup_fps = 10.0\n', "atmosphere.gusts[0].up_fps: unknown key"),
    "gust_still": ('[[atmosphere.gusts]]\nt_s = 0.1\n', "atmosphere.gusts[0]: peak wind 0.0 ft/s"),
    "gust_ramp": ('[[atmosphere.gusts]]\nt_s = 0.1\ndown_fps = 5.0\nramp_s = 0.0\n',
                  "atmosphere.gusts[0].ramp_s: must be > 0"),
    "gust_overlap": ('[[atmosphere.gusts]]\nt_s = 0.1\ndown_fps = 5.0\n[[atmosphere.gusts]]\nt_s = 0.5\ndown_fps = 5.0\n',
                     "atmosphere.gusts[1].t_s: gusts come one at a time"),
    "gust_type": ('[[atmosphere.gusts]]\nt_s = 0.1\ndown_fps = "strong"\n', "atmosphere.gusts[0].down_fps: expected a"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_atmosphere_input_exits_2_with_one_line(case, tmp_path, capsys):
    text, expect = BAD[case]
    path = tmp_path / f"{case}.toml"
    path.write_text('name = "x"\nduration_s = 2.0\n[atmosphere]\n' + text)
    with pytest.raises(scenario.ScenarioError, match=re.escape(expect)):
        scenario.load(path)
    rc = main(["fly", str(path), "--plant", "truth", "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err
    assert rc == 2 and len(err.strip().splitlines()) == 1 and "Traceback" not in err and str(path) in err


def _fly_atmo(tmp_path, plant, seed=None, text=ATMO):
    path = tmp_path / "atmo.toml"
    path.write_text(text)
    s = scenario.load(path)
    if seed is not None:
        s = dataclasses.replace(s, seed=seed)
    out = tmp_path / f"{plant}-{s.seed}-{len(list(tmp_path.iterdir()))}"
    result = run_scenario(s, plant, out)
    assert result.status == "completed", result.message
    return out


@pytest.mark.parametrize("plant", ["truth", pytest.param("jsbsim", marks=pytest.mark.slow)])
def test_turbulence_changes_the_run_is_recorded_and_is_deterministic_per_seed(plant, tmp_path):
    a, b, c = _fly_atmo(tmp_path, plant), _fly_atmo(tmp_path, plant), _fly_atmo(tmp_path, plant, seed=6)
    still = _fly_atmo(tmp_path, plant, text=ATMO.split("[atmosphere]")[0])
    ha, hs = (a / "history.csv").read_bytes(), (still / "history.csv").read_bytes()
    assert ha == (b / "history.csv").read_bytes()  # same seed, same bytes
    assert ha != (c / "history.csv").read_bytes()  # another seed, another history
    assert ha != hs
    da, ds = metrics.read_history(a), metrics.read_history(still)
    assert (da.beta_deg - ds.beta_deg).abs().max() > 0.1  # the lateral gust and the turbulence show in beta
    info = json.loads((a / "run.json").read_text())
    atm = info["atmosphere"]
    assert atm["active"] and atm["turbulence"] == "milspec" and atm["severity"] == 4 and len(atm["gusts"]) == 1
    assert ("JSBSim FGWinds" if plant == "jsbsim" else "vvroll equivalent") in info["atmosphere_flown"]
    assert json.loads((still / "run.json").read_text())["atmosphere_flown"] == "still air"


def test_tustin_on_the_truth_model_is_recorded_as_no_turbulence(tmp_path):
    out = _fly_atmo(tmp_path, "truth", text=ATMO.replace('"milspec"', '"tustin"').split("[[atmosphere.gusts]]")[0])
    info = json.loads((out / "run.json").read_text())
    assert info["atmosphere_flown"].startswith("no turbulence") and not info["atmosphere"]["truth_equivalent"]
    still = _fly_atmo(tmp_path, "truth", text=ATMO.split("[atmosphere]")[0])
    assert (out / "history.csv").read_bytes() == (still / "history.csv").read_bytes()


def test_aero_terms_are_the_aerodynamic_part_of_the_reduced_model(derivatives):
    """atmosphere.aero_terms + thrust_z_1_s = Eqs. (1)-(5) minus the same equations with every aerodynamic
    derivative zero (what is left: inertial coupling, kinematics, gravity, thrust), at random states."""
    from aircraft import reduced_model
    from aircraft.atmosphere import aero_terms, thrust_z_1_s
    aero = ("c_y_beta", "c_y_p", "c_y_r", "c_y_dr", "c_z_alpha", "c_z_q", "c_z_de", "c_l_beta", "c_l_p", "c_l_r",
            "c_l_da", "c_l_dr", "c_m_0", "c_m_alpha", "c_m_q", "c_m_de", "c_n_beta", "c_n_p", "c_n_r", "c_n_da",
            "c_n_dr")
    bare = dataclasses.replace(derivatives, **{k: 0.0 for k in aero})
    rng = np.random.default_rng(4)
    for _ in range(20):
        x = rng.normal(0, [0.3, 0.2, 0.2, 0.05, 0.03])
        u = rng.normal(0, 0.05, 3)
        th, ph = rng.normal(0, 0.3, 2)
        full = reduced_model.fast_dynamics(derivatives, x, th, ph, u)
        rest = reduced_model.fast_dynamics(bare, x, th, ph, u)
        # rest's Z row keeps thrust's constant and, through (1 + c_z_q) Q, the kinematic Q
        expected = aero_terms(derivatives, x, u)
        assert full - rest == pytest.approx(expected, abs=1e-12)
    assert thrust_z_1_s(derivatives) == pytest.approx(bare.z_intercept_1_s)  # what c_z_alpha = 0 leaves


@pytest.mark.parametrize("name, dx", [("roll", {0: -1.6, 6: math.radians(-16.5)}), ("sideslip", {4: math.radians(2.0)}),
                                      ("rudder", {7: math.radians(5.0)}), ("elevator", {5: math.radians(-3.0)})])
def test_airspeed_derivatives_follow_the_state_as_jsbsims_do(trim, derivatives, name, dx):
    """The u-gust's effect away from the trim: JSBSim's airspeed derivatives of L', M, N', Z, Y (central
    differences over +/-1 % airspeed at the state) against atmosphere.speed_derivatives_at. In the paper roll
    (P -1.6 rad/s, aileron -16.5 deg) JSBSim's dL'/dV is -0.0075 against the trim's -0.00015 (the constant set
    said so and the truth model missed the aileron's q-bar loss in a tail gust: seed 3's arrest, docs/results.md);
    the state expansion gives it within 1 %, and N', where a q-bar scaling of the linear terms is wrong in sign."""
    from aircraft.atmosphere import speed_derivatives, speed_derivatives_at
    from aircraft.extraction import _Evaluator
    ev = _Evaluator(jsbsim_fdm.new_fdm(config=trim.config), trim)
    x = np.array(derivatives.speed_reference)
    for i, v in dx.items():
        x[i] += v
    jsb = ((ev(*x, speed_scale=1.01) - ev(*x, speed_scale=0.99)) / (0.02 * trim.vt_fps))[[2, 3, 4, 1, 0]]
    ours = speed_derivatives_at(derivatives, x[:5], x[5:])
    scale = np.abs(jsb).max(), np.abs(jsb[[0, 2]]).max()
    assert ours == pytest.approx(jsb, abs=0.02 * scale[0])
    assert ours[[0, 2]] == pytest.approx(jsb[[0, 2]], abs=0.03 * scale[1])  # the lateral rows, at their own scale
    if name == "roll":
        assert abs(speed_derivatives(derivatives)[0] - jsb[0]) > 0.9 * abs(jsb[0])  # the constant misses it
    assert speed_derivatives_at(derivatives, np.array(derivatives.speed_reference[:5]),
                                np.array(derivatives.speed_reference[5:])) == pytest.approx(speed_derivatives(derivatives))


def test_derivative_set_keeps_its_airspeed_expansion_through_json(derivatives):
    from aircraft.derivatives import DerivativeSet
    back = DerivativeSet.from_json(derivatives.to_json())
    assert back == derivatives and len(back.speed_state_derivatives) == 40 and len(back.speed_reference) == 8
    assert "speed_state_derivatives" not in derivatives.coefficients()
    with pytest.raises(ValueError, match="speed_reference: expected 8 values, got 3"):
        dataclasses.replace(derivatives, speed_reference=(0.0, 1.0, 2.0))
