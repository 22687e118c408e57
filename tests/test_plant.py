"""Plant realism: hardware rate limits, the plant configuration ([plant]), the variant cache."""

import dataclasses
import math
import re

import numpy as np
import pandas as pd
import pytest

from aircraft import f16_variant, jsbsim_fdm
from aircraft.actuators import Actuators, ActuatorSettings
from aircraft.condition import FlightCondition, SurfaceCommand
from aircraft.config import CONTROL_POWER_TABLES, AircraftConfig, ActuatorConfig, ConfigError
from aircraft.extraction import extract
from aircraft.jsbsim_plant import JSBSimPlant
from aircraft.trim import trim_level_turn
from aircraft.truth_plant import TruthModelPlant
from harness import scenario
from harness.cli import main
from harness.run import run_scenario

DT = 0.01
RATE_LIMITS_RAD_S = np.radians([60.0, 80.0, 120.0])


def test_actuator_rate_limit_and_flags():
    act = Actuators(ActuatorSettings())
    act.reset((0.0, 0.0, 0.0))
    act.set_command((math.radians(20.0), math.radians(-20.0), math.radians(1.0)))
    prev = act.position.copy()
    for _ in range(8):
        new = act.step(1.0 / 400.0)
        assert np.all(np.abs(new - prev) <= RATE_LIMITS_RAD_S / 400.0 * (1 + 1e-12))
        prev = new.copy()
    # elevator and aileron asked for 400 deg/s: on the limit; rudder asked for 20 deg/s: free
    assert act.rate_limited.tolist() == [True, True, False]
    np.testing.assert_allclose(act.position[:2], [math.radians(60.0) * 0.02, -math.radians(80.0) * 0.02])
    off = Actuators(ActuatorSettings(rate_limits_rad_s=None))
    off.set_command((math.radians(20.0), 0.0, 0.0))
    off.step(0.02)
    assert off.position[0] > math.radians(60.0) * 0.02 and not off.rate_limited.any()


@pytest.mark.parametrize("plant_name", ["truth", "jsbsim"])
def test_plant_deflection_history_honours_rate_limits(plant_name, trim, derivatives_for):
    """A 10-deg aileron / 5-deg elevator step (200 and 100 deg/s asked of the lag) on each plant."""
    plant = TruthModelPlant(derivatives_for) if plant_name == "truth" else JSBSimPlant()
    state = plant.reset(trim)
    start = np.array(state.surfaces_rad)
    cmd = SurfaceCommand(start[0] + math.radians(5.0), start[1] + math.radians(10.0), start[2])
    history = [start]
    flags = []
    for _ in range(20):
        state = plant.step(cmd, DT)
        history.append(np.array(state.surfaces_rad))
        flags.append(state.rate_limited)
    rates = np.abs(np.diff(np.array(history), axis=0)) / DT
    assert np.all(rates <= RATE_LIMITS_RAD_S * (1 + 1e-9))
    assert rates[0, 0] == pytest.approx(RATE_LIMITS_RAD_S[0], rel=1e-9)
    assert rates[0, 1] == pytest.approx(RATE_LIMITS_RAD_S[1], rel=1e-9)
    assert flags[0] == (True, True, False) and flags[-1] == (False, False, False)


def test_run_history_records_rate_limited_surfaces(tmp_path):
    """The roll without the LP limiter puts the aileron on its 80 deg/s limit; the history says when."""
    raw = scenario.to_raw(scenario.resolve("vv-roll-rudder-failure"))
    raw.update(duration_s=1.0)
    raw["commands"]["beta_deg"] = []
    raw["failures"] = []
    raw["controller"]["limiter"] = False
    run_scenario(scenario.from_dict(raw), "truth", tmp_path)
    df = pd.read_csv(tmp_path / "history.csv")
    assert df["da_rate_limited"].sum() > 0
    actual_rate_deg_s = np.abs(np.diff(df["da_deg"].values)) / DT
    assert actual_rate_deg_s.max() <= 80.0 * (1 + 1e-6)
    # a row flags the step that ended at it: where the aileron moved at the limit, the flag is set
    at_limit = actual_rate_deg_s > 80.0 * (1 - 1e-6)
    assert np.all(df["da_rate_limited"].values[1:][at_limit] == 1)


def test_extracted_derivative_is_affine_in_a_group_scale(trim):
    """At one state point, scaling a group by k moves each derivative by (k - 1) x that group's share:
    c(k) - c(1) = (k - 1)(c(1) - c(0)), to 1e-9 relative. Clb and Cnb together scale the primed
    dihedral and weathercock derivatives by exactly k."""
    base = extract(trim).coefficients()
    zero = extract(dataclasses.replace(trim, config=AircraftConfig(aero_scale=(("Clb", 0.0),)))).coefficients()
    k12 = extract(dataclasses.replace(trim, config=AircraftConfig(aero_scale=(("Clb", 1.2),)))).coefficients()
    for name in ("c_l_beta", "c_n_beta"):
        assert k12[name] - base[name] == pytest.approx(0.2 * (base[name] - zero[name]), rel=1e-9)
    both = extract(dataclasses.replace(trim, config=AircraftConfig(
        aero_scale=(("Clb", 0.0), ("Cnb", 0.0))))).coefficients()
    both12 = extract(dataclasses.replace(trim, config=AircraftConfig(
        aero_scale=(("Clb", 1.2), ("Cnb", 1.2))))).coefficients()
    for name in ("c_l_beta", "c_n_beta"):
        assert both12[name] - base[name] == pytest.approx(0.2 * (base[name] - both[name]), rel=1e-9)
    assert both12["c_y_beta"] == pytest.approx(base["c_y_beta"], rel=1e-12)
    cmq = extract(dataclasses.replace(trim, config=AircraftConfig(aero_scale=(("Cmq", 1.5),)))).coefficients()
    cmq0 = extract(dataclasses.replace(trim, config=AircraftConfig(aero_scale=(("Cmq", 0.0),)))).coefficients()
    assert cmq["c_m_q"] - base["c_m_q"] == pytest.approx(0.5 * (base["c_m_q"] - cmq0["c_m_q"]), rel=1e-9)


def test_pitch_table_split_scales_stiffness_and_elevator_power(trim):
    """Cma and Cmde scale the CmDh table's alpha and elevator increments (affine in k: the lift's
    moment about the CG, 2.4 in ahead of the aero reference point, is not in the table)."""
    cfg = lambda **kw: dataclasses.replace(trim, config=AircraftConfig(aero_scale=tuple(kw.items())))
    base = extract(trim)
    cma, cma0 = extract(cfg(Cma=1.3)), extract(cfg(Cma=0.0))
    assert cma.c_m_alpha - base.c_m_alpha == pytest.approx(0.3 * (base.c_m_alpha - cma0.c_m_alpha), rel=1e-9)
    assert cma.c_m_de == pytest.approx(base.c_m_de, rel=1e-2)
    cmde, cmde0 = extract(cfg(Cmde=0.7)), extract(cfg(Cmde=0.0))
    assert cmde.c_m_de - base.c_m_de == pytest.approx(-0.3 * (base.c_m_de - cmde0.c_m_de), rel=1e-9)
    # the tail's lift acting on the CG-to-reference-point arm is the small rest
    assert abs(cmde0.c_m_de) < 0.01 * abs(base.c_m_de)


def test_mass_properties(trim):
    fdm = jsbsim_fdm.new_fdm(config=AircraftConfig(gross_weight_lb=25000.0, cg_x_shift_in=3.0))
    fdm.run_ic()
    ref = jsbsim_fdm.new_fdm()
    ref.run_ic()
    assert fdm["inertia/weight-lbs"] == pytest.approx(25000.0, abs=1e-6)
    assert fdm["inertia/cg-x-in"] - ref["inertia/cg-x-in"] == pytest.approx(3.0, abs=1e-9)
    scaled = jsbsim_fdm.new_fdm(config=AircraftConfig(inertia_scale=(1.1, 1.25, 0.9)))
    scaled.run_ic()
    for axis, k in zip(("ixx", "iyy", "izz"), (1.1, 1.25, 0.9)):
        assert scaled[f"inertia/{axis}-slugs_ft2"] == pytest.approx(k * ref[f"inertia/{axis}-slugs_ft2"], rel=1e-12)
    # at one state point: pitch derivatives / Iyy, force derivatives / mass
    base = extract(trim)
    iyy = extract(dataclasses.replace(trim, config=AircraftConfig(inertia_scale=(1.0, 1.25, 1.0))))
    for name in ("c_m_alpha", "c_m_q", "c_m_de"):
        assert getattr(iyy, name) == pytest.approx(getattr(base, name) / 1.25, rel=1e-9)
    assert iyy.c_l_p == pytest.approx(base.c_l_p, rel=1e-12)
    heavy = extract(dataclasses.replace(trim, config=AircraftConfig(gross_weight_lb=25000.0)))
    for name in ("c_z_alpha", "c_y_beta", "c_z_de"):
        assert getattr(heavy, name) == pytest.approx(getattr(base, name) * 20630.0 / 25000.0, rel=1e-6)


def test_weight_changes_trim_alpha():
    light = trim_level_turn(FlightCondition())
    heavy = trim_level_turn(FlightCondition(), AircraftConfig(gross_weight_lb=24000.0))
    assert heavy.config.gross_weight_lb == 24000.0
    assert math.degrees(heavy.alpha_body_rad) > math.degrees(light.alpha_body_rad) + 0.5
    assert heavy.mass_slug == pytest.approx(light.mass_slug * 24000.0 / 20630.0, rel=1e-9)


def test_corrected_control_power_scales_exactly_the_six_tables(trim):
    stock, corr = jsbsim_fdm.new_fdm(), jsbsim_fdm.new_fdm(config=AircraftConfig(control_power="corrected"))
    for fdm in (stock, corr):
        jsbsim_fdm.set_state(fdm, trim.body, (trim.elevator_rad, math.radians(5.0), math.radians(5.0)),
                             trim.throttle_cmd_norm)
    for fn, factor in CONTROL_POWER_TABLES.items():
        assert corr[fn] == pytest.approx(factor * stock[fn], rel=1e-12), fn
    assert CONTROL_POWER_TABLES["aero/coefficient/Clda"] == pytest.approx(1.0 / math.radians(20.0))
    for fn in ("aero/coefficient/Clda_M", "aero/coefficient/Cndr_M", "aero/coefficient/Clb"):
        assert corr[fn] == pytest.approx(stock[fn], rel=1e-12), fn
    base = extract(trim)
    c = extract(dataclasses.replace(trim, config=AircraftConfig(control_power="corrected")))
    assert c.c_y_dr == pytest.approx(base.c_y_dr / math.radians(30.0), rel=1e-9)  # CYdr alone feeds Y_dr


def test_variant_cache_one_file_per_content(tmp_path, monkeypatch):
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    a = f16_variant.variant_root(AircraftConfig())
    b = f16_variant.variant_root(AircraftConfig(actuators=ActuatorConfig(rate_limits_on=False)))
    c = f16_variant.variant_root(AircraftConfig(aero_scale=(("Clp", 0.9),)))
    assert a == b != c  # actuators do not change the airframe file
    assert a.parent == tmp_path / "vvroll" / "f16-variants"
    assert sorted(p.name for p in a.parent.iterdir()) == sorted({a.name, c.name})
    f16_variant._BUILT.clear()  # a new process finds the file and writes nothing
    before = (a / "f16vv" / "f16vv.xml").stat().st_mtime_ns
    assert f16_variant.variant_root(AircraftConfig()) == a
    assert (a / "f16vv" / "f16vv.xml").stat().st_mtime_ns == before


def test_ground_contacts_are_left_out_and_change_nothing_aloft(trim, tmp_path):
    """The variant has no contact points (aircraft.f16_variant): with the stock model's 10 put back,
    the same surface doublet from the 3-g trim flies the same state, bit for bit."""
    import xml.etree.ElementTree as ET

    import jsbsim
    tree = f16_variant.build_variant_tree(trim.config)
    ground = tree.getroot().find("ground_reactions")
    assert ground is not None and ground.findall("contact") == []
    stock = ET.parse(f16_variant.stock_model_path()).getroot().find("ground_reactions")
    assert len(stock.findall("contact")) == 10
    for contact in stock.findall("contact"):
        ground.append(contact)
    with_contacts = tmp_path / "with-contacts"
    (with_contacts / f16_variant.MODEL_NAME).mkdir(parents=True)
    tree.write(with_contacts / f16_variant.MODEL_NAME / f"{f16_variant.MODEL_NAME}.xml")
    states = []
    for root in (f16_variant.variant_root(trim.config), with_contacts):
        fdm = jsbsim.FGFDMExec(str(jsbsim.get_default_root_dir()))
        fdm.set_debug_level(0)
        fdm.set_aircraft_path(str(root))
        assert fdm.load_model(f16_variant.MODEL_NAME)
        fdm.set_dt(1.0 / 400.0)
        fdm["gear/gear-cmd-norm"] = 0.0
        fdm["propulsion/set-running"] = -1
        jsbsim_fdm.set_state(fdm, trim.body, trim.surfaces_rad, trim.throttle_cmd_norm)
        jsbsim_fdm.engine_steady_state(fdm)
        rows = []
        for k in range(800):
            de, da, dr = trim.surfaces_rad
            kick = 0.05 if 100 <= k < 200 else -0.05 if 200 <= k < 300 else 0.0
            jsbsim_fdm.set_surfaces(fdm, (de + kick, da + kick, dr - kick))
            fdm.run()
            rows.append([fdm[name] for name in jsbsim_fdm.STATE_PROPERTIES])
        states.append(rows)
    assert len(states[1][0]) == len(jsbsim_fdm.STATE_PROPERTIES)
    assert states[0] == states[1]
    assert states[0][-1] != states[0][0]  # it moved


def test_first_row_nz_is_the_trims(trim):
    state = JSBSimPlant().reset(trim)
    assert state.nz_g == pytest.approx(trim.nz_g, abs=1e-9)
    assert trim.nz_g == pytest.approx(3.2227, abs=5e-4)


def test_plant_table_round_trips_and_reaches_run_json(tmp_path):
    raw = scenario.to_raw(scenario.resolve("alpha-pulse"))
    raw["plant"] = {"control_power": "corrected", "gross_weight_lb": 21000.0, "cg_x_shift_in": -1.5,
                    "inertia_scale": [1.0, 1.1, 1.0], "aero_scale": {"Cnb": 0.9, "Clp": 1.1},
                    "actuators": {"rate_limits_deg_s": [50.0, 70.0, 100.0], "rate_limits_on": True}}
    raw["duration_s"] = 0.05
    s = scenario.from_dict(raw)
    assert s.plant.aero_scale == (("Clp", 1.1), ("Cnb", 0.9))
    assert scenario.from_dict(scenario.to_raw(s)) == dataclasses.replace(s, source="<scenario>")
    run_scenario(s, "truth", tmp_path)
    import json
    info = json.loads((tmp_path / "run.json").read_text())
    assert info["plant_config"]["control_power"] == "corrected"
    assert info["plant_config"]["actuators"]["rate_limits_deg_s"] == [50.0, 70.0, 100.0]
    assert info["trim"]["config"]["gross_weight_lb"] == 21000.0


BAD_PLANT = {
    "control_power = \"doubled\"": "plant.control_power: expected one of stock, corrected",
    "trim = \"level\"": "plant.trim: expected one of turn, paper-weighted",
    "pitch_stiffness = \"cubic\"": "plant.pitch_stiffness: expected one of secant, local, piecewise",
    "gross_weight_lb = 5.0": "plant.gross_weight_lb: expected a weight within",
    "gross_weight_lb = \"heavy\"": "plant.gross_weight_lb: expected a weight within",
    "cg_x_shift_in = 50.0": "plant.cg_x_shift_in: expected a shift within",
    "inertia_scale = [1.0, 1.0]": "plant.inertia_scale: expected a list of three numbers",
    "inertia_scale = [1.0, 9.0, 1.0]": "plant.inertia_scale: each must be within",
    "wingspan_ft = 30.0": "plant.wingspan_ft: unknown key",
    "aero_scale = {Cxx = 1.0}": "plant.aero_scale.Cxx: unknown coefficient group",
    "aero_scale = {Clb = -1.0}": "plant.aero_scale.Clb: expected a factor within [0, 5]",
    "aero_scale = {Clb = true}": "plant.aero_scale.Clb: expected a number",
    "aero_scale = 2.0": "plant.aero_scale: expected a table",
    "actuators = {rate_limits_deg_s = [60.0, 80.0]}": "plant.actuators.rate_limits_deg_s: expected a list of three",
    "actuators = {rate_limits_deg_s = [60.0, 0.0, 120.0]}": "plant.actuators.rate_limits_deg_s: each must be",
    "actuators = {rate_limits_on = \"yes\"}": "plant.actuators.rate_limits_on: expected true or false",
    "actuators = {tau_s = [0.05, -0.05, 0.05]}": "plant.actuators.tau_s: each must be",
    "actuators = {backlash_deg = 0.1}": "plant.actuators.backlash_deg: unknown key",
}


@pytest.mark.parametrize("line", sorted(BAD_PLANT))
def test_bad_plant_table_exit_2_one_line(line, tmp_path, capsys):
    path = tmp_path / "bad.toml"
    path.write_text(f'name = "x"\nduration_s = 1.0\n[plant]\n{line}\n')
    with pytest.raises(scenario.ScenarioError, match=re.escape(BAD_PLANT[line])):
        scenario.load(path)
    rc = main(["fly", str(path), "--plant", "truth", "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err
    assert rc == 2 and len(err.strip().splitlines()) == 1 and "Traceback" not in err and str(path) in err


def test_plant_table_not_a_table(tmp_path):
    with pytest.raises(scenario.ScenarioError, match=re.escape("plant: expected a table")):
        scenario.from_dict({"name": "x", "duration_s": 1.0, "plant": 3})
    with pytest.raises(ConfigError):
        AircraftConfig(inertia_scale=(1.0, 1.0))


def test_paper_weighted_trim_is_level_at_6_deg():
    from aircraft.trim import derivative_trim, paper_weighted_trim
    pw = paper_weighted_trim(FlightCondition())
    assert math.degrees(pw.alpha_body_rad) == pytest.approx(6.0, abs=1e-6)
    assert pw.condition.bank_deg == 0.0 and abs(pw.turn_rate_rad_s) < 1e-12
    assert max(abs(v) for v in pw.residuals) < 1e-9
    # about 3.5 x the default 20,630 lb (the paper: "three times the normal combat weight")
    assert 3.0 < pw.config.gross_weight_lb / 20630.0 < 4.0
    assert derivative_trim(FlightCondition(), AircraftConfig(trim="paper-weighted")) == pw
    assert derivative_trim(FlightCondition()).alpha_body_rad == pytest.approx(math.radians(4.8696), abs=1e-5)


@pytest.mark.parametrize("argv", [["derivatives", "--trim", "level"], ["trim", "--control-power", "double"]])
def test_bad_plant_flags_exit_2_one_line(argv, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err


def test_derivatives_cli_side_by_side(capsys):
    assert main(["derivatives", "--trim", "paper-weighted"]) == 0
    out = capsys.readouterr().out
    assert "paper-weighted" in out and "turn" in out
    row = next(line for line in out.splitlines() if line.startswith("c_z_alpha"))
    pw, turn, ratio = (float(v) for v in row.split()[1:4])
    assert ratio == pytest.approx(pw / turn, abs=1e-3) and 0.2 < ratio < 0.35  # Z/mU over ~3.5 x the mass


def _elevator_doublet_alpha(plant, trim, amplitude_rad, seconds=2.0):
    s0 = plant.reset(trim)
    base = np.array(s0.surfaces_rad)
    out = []
    for k in range(int(seconds / DT)):
        u = base.copy()
        u[0] += amplitude_rad if k * DT < 0.5 else (-amplitude_rad if k * DT < 1.0 else 0.0)
        out.append(plant.step(SurfaceCommand(*u), DT).alpha_stab_rad)
    return np.array(out)


def test_piecewise_pitch_stiffness_follows_jsbsim_across_the_kink(trim):
    """Nose-up-first 1-deg elevator doublet (alpha crosses the Cm breakpoint 0.115 deg above the
    trim): the piecewise M(alpha) cuts the truth model's alpha error against JSBSim to under half the
    secant's (measured over these 2 s: 3.7 % against 13.6 % of the excursion; "local" 21 %)."""
    amp = math.radians(-1.0)
    js = _elevator_doublet_alpha(JSBSimPlant(), trim, amp)
    err = {}
    for mode in ("secant", "piecewise"):
        d = extract(dataclasses.replace(trim, config=AircraftConfig(pitch_stiffness=mode)))
        tm = _elevator_doublet_alpha(TruthModelPlant(lambda s, d=d: d), trim, amp)
        err[mode] = np.max(np.abs(tm - js)) / np.max(np.abs(js))
    assert err["piecewise"] < 0.5 * err["secant"], err
    assert err["piecewise"] < 0.08, err


def test_piecewise_derivative_set(trim):
    from aircraft.derivatives import DerivativeSet
    from controller.linearization import jacobian_fast
    d = extract(dataclasses.replace(trim, config=AircraftConfig(pitch_stiffness="piecewise")))
    assert math.degrees(d.alpha_kink_stab_rad) == pytest.approx(math.degrees(0.087 - trim.alpha_body_rad), abs=1e-9)
    assert abs(d.c_m_alpha) < 0.05 and d.c_m_alpha_beyond < -1.0  # flat below the breakpoint, stiff above
    k = d.alpha_kink_stab_rad
    assert d.pitch_moment_alpha(k + 1e-9) == pytest.approx(d.pitch_moment_alpha(k - 1e-9), abs=1e-8)  # continuous
    assert d.pitch_moment_alpha(k + 0.01) == pytest.approx(d.c_m_alpha * k + d.c_m_alpha_beyond * 0.01, rel=1e-12)
    assert d.pitch_moment_alpha(-0.02) == pytest.approx(d.c_m_alpha * -0.02, rel=1e-12)
    assert jacobian_fast(d, (0.0, 0.0, 0.0, k + 0.01, 0.0))[1, 3] == d.c_m_alpha_beyond
    assert jacobian_fast(d, (0.0, 0.0, 0.0, 0.0, 0.0))[1, 3] == d.c_m_alpha
    back = DerivativeSet.from_json(d.to_json())
    assert back.alpha_kink_stab_rad == d.alpha_kink_stab_rad and back.c_m_alpha_beyond == d.c_m_alpha_beyond
    assert "alpha_kink_stab_rad" not in extract(trim).coefficients()  # the paper's constant set has none


def test_report_section_names_the_plant_options(tmp_path):
    from reports.build import load_run
    from reports.plant import plant_section
    raw = scenario.to_raw(scenario.resolve("alpha-pulse"))
    raw.update(duration_s=0.2)
    raw["plant"] = {"control_power": "corrected", "pitch_stiffness": "piecewise",
                    "actuators": {"rate_limits_on": False}}
    run_scenario(scenario.from_dict(raw), "truth", tmp_path)
    run = load_run(tmp_path)
    section = plant_section([run])
    table = next(b for b in section.blocks if hasattr(b, "rows"))
    row = [c if isinstance(c, str) else c.text for c in table.rows[0]]
    assert row[2:7] == ["corrected", "the flown turn", "piecewise", "default", "off"]


def test_variant_falls_back_when_the_cache_cannot_be_written(tmp_path, monkeypatch):
    blocker = tmp_path / "not-a-dir"
    blocker.write_text("")
    monkeypatch.setenv("XDG_CACHE_HOME", str(blocker))
    monkeypatch.setattr(f16_variant.tempfile, "tempdir", str(tmp_path / "tmp"))
    (tmp_path / "tmp").mkdir()
    f16_variant._BUILT.clear()
    base = f16_variant.variant_root(AircraftConfig())
    assert base.parent.parent == tmp_path / "tmp" and (base / "f16vv" / "f16vv.xml").exists()
    f16_variant._BUILT.clear()


def test_inertia_scale_moves_the_primed_derivatives_as_the_inertia_coefficients_say(trim):
    """Ixx x1.2, Izz x0.9: the raw moments L, N are unchanged, so the primed (c_l_p, c_n_p) follow
    from the stability-axis c3, c4, c9 (Stevens & Lewis) of the two inertia tensors exactly."""
    from aircraft import frames
    from aircraft.extraction import inertia_coefficients
    cfg = AircraftConfig(inertia_scale=(1.2, 1.0, 0.9))
    base = extract(trim)
    scaled = extract(dataclasses.replace(trim, config=cfg))

    def coeffs(config):
        fdm = jsbsim_fdm.new_fdm(config=config)
        fdm.run_ic()
        c = inertia_coefficients(frames.inertia_body_to_stab(jsbsim_fdm.inertia_tensor_slugft2(fdm),
                                                             trim.alpha_body_rad))
        return np.array([[c["c3"], c["c4"]], [c["c4"], c["c9"]]])

    for l_name, n_name in (("c_l_p", "c_n_p"), ("c_l_beta", "c_n_beta"), ("c_l_da", "c_n_da")):
        raw = np.linalg.solve(coeffs(AircraftConfig()), [getattr(base, l_name), getattr(base, n_name)])
        expected = coeffs(cfg) @ raw
        assert getattr(scaled, l_name) == pytest.approx(expected[0], rel=1e-9)
        assert getattr(scaled, n_name) == pytest.approx(expected[1], rel=1e-9)
    assert scaled.c_l_p / base.c_l_p == pytest.approx(1 / 1.2, rel=0.02)  # dominated by 1/Ixx
