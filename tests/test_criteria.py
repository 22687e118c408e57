"""General criteria (harness.criteria) on synthetic histories, the [criteria] table, and the
direction-aware paper roll claims."""

import dataclasses
import json
import math
import re

import numpy as np
import pandas as pd
import pytest

from harness import criteria, metrics, scenario
from harness.criteria import CriteriaChoice, judge
from harness.run import COLUMNS

DT = 0.01


def _history(duration_s=5.0, phi0=72.0, amplitude=-2.1, pulse_s=1.5, bank_gain=1.0, beta_wobble=0.0):
    """A roll: pilot pulse, first-order prefilter (tau 0.4 s), P = prefiltered command, bank its
    integral times bank_gain (>1 overshoots the command's target), intact and in bounds."""
    t = np.arange(int(round(duration_s / DT))) * DT
    pilot = np.where(t < pulse_s, amplitude, 0.0) if amplitude else np.zeros_like(t)
    pre = np.zeros_like(t)
    for k in range(1, len(t)):
        pre[k] = pre[k - 1] + DT / 0.4 * (pilot[k - 1] - pre[k - 1])
    phi = phi0 + bank_gain * np.degrees(np.concatenate([[0.0], np.cumsum(pre)[:-1]]) * DT)
    df = pd.DataFrame({c: np.zeros_like(t) for c in COLUMNS})
    df["t_s"], df["p_pilot_rad_s"], df["p_prefilt_rad_s"], df["p_ref_rad_s"] = t, pilot, pre, pre
    df["phi_deg"], df["p_stab_rad_s"] = phi, bank_gain * pre
    df["alpha_body_deg"], df["nz_g"] = 4.9, 3.2
    df["beta_deg"] = beta_wobble * np.sin(3.0 * t)
    df["lp_status"] = "inactive"
    df["r_stab_rad_s"] = 0.2 * np.sign(phi)  # the turn's yaw rate follows the bank
    return df


def _modes(max_real=-0.5, integrator=-0.003, damping=0.3, t_end=5.0, old=False):
    t = np.arange(0.0, t_end, 0.1)
    m = pd.DataFrame({"t_s": t, "spectral_radius": 0.99, "max_real_s_1_s": max(max_real, integrator),
                      "unstable_modes": 0, "min_damping": damping, "least_damped_freq_rad_s": 4.0,
                      "max_real_non_integrator_s_1_s": max_real, "max_real_integrator_s_1_s": integrator})
    return m.drop(columns=["max_real_non_integrator_s_1_s", "max_real_integrator_s_1_s"]) if old else m


def _by_id(results):
    return {c.claim_id: c for c in results}


def _judge(df, modes, **kw):
    kw.setdefault("status", "completed")
    return _by_id(judge(df, modes, None, **kw))


def test_stable_run_passes_every_general_criterion():
    res = _judge(_history(), _modes())
    failed = {k: (c.value, c.threshold) for k, c in res.items() if c.verdict == "FAIL"}
    assert not failed
    assert res["closed_loop_stable"].value == pytest.approx(-0.5)
    assert res["real_time_margin"].verdict == metrics.NOT_EVALUATED  # no timing.csv given


def test_unstable_closed_loop_fails_and_counts_as_gating():
    res = _judge(_history(beta_wobble=1.8), _modes(max_real=0.081, damping=-0.027))
    assert res["closed_loop_stable"].verdict == "FAIL" and res["closed_loop_stable"].value == pytest.approx(0.081)
    assert res["closed_loop_damped"].verdict == "FAIL" and res["closed_loop_damped"].value == pytest.approx(-0.027)
    assert {c.claim_id for c in criteria.gating_failures(res.values())} >= {"closed_loop_stable",
                                                                             "closed_loop_damped"}
    # the same in a "beyond the paper" scenario: shown as FAIL, a finding, not gating
    res = _judge(_history(), _modes(max_real=0.081), gating=False)
    assert res["closed_loop_stable"].verdict == "FAIL" and not criteria.gating_failures(res.values())


def test_integrator_pole_at_zero_is_tolerated_and_said_so():
    res = _judge(_history(), _modes(max_real=-0.4, integrator=8.9e-14))
    c = res["closed_loop_stable"]
    assert c.verdict == "PASS" and c.value == pytest.approx(-0.4)
    assert "integrator pole" in c.note and "tolerated" in c.note
    # an integrator's pole beyond the tolerance diverges: not tolerated
    c = _judge(_history(), _modes(max_real=-0.4, integrator=0.01))["closed_loop_stable"]
    assert c.verdict == "FAIL" and c.value == pytest.approx(0.01)
    # a modes.csv written before the integrators were identified: the tolerance alone decides
    assert _judge(_history(), _modes(max_real=8.9e-14, old=True))["closed_loop_stable"].verdict == "PASS"
    assert _judge(_history(), _modes(max_real=0.01, old=True))["closed_loop_stable"].verdict == "FAIL"


def test_integrator_on_a_dead_rudder_is_identified_by_its_eigenvector(derivatives_for):
    """The real analysis: the beta integrator driving a rudder with no area is a pole at s = 0
    whose participation is entirely on the integrator states; intact, no integrator sits at 0."""
    from aircraft.damage import INTACT
    from aircraft.truth_plant import TruthModelPlant
    from aircraft.trim import trim_level_turn
    from aircraft.condition import FlightCondition
    from controller.analysis import frozen_closed_loop
    from controller.design_model import discretize
    from controller.law import PilotCommand, RecedingHorizonController
    from controller.linearization import linearize
    from harness.run import controller_settings
    s = scenario.resolve("vv-roll-rudder-loss-unknown")
    state = TruthModelPlant(derivatives_for).reset(trim_level_turn(FlightCondition()))
    ctl = RecedingHorizonController(controller_settings(s), derivatives_for)
    ctl.reset(state, PilotCommand(state.p_stab_rad_s, state.alpha_stab_rad, state.beta_rad))
    x, st = np.array(state.fast_state), ctl.settings
    lin = linearize(ctl.derivatives, x, state.theta_stab_rad, state.phi_stab_rad)
    model = discretize(lin, st.actuator_tau_s, st.dt_s)
    for damage, dead in ((INTACT.with_surface("rudder", 0.0), True), (INTACT, False)):
        plant = discretize(linearize(derivatives_for(damage), x, state.theta_stab_rad, state.phi_stab_rad),
                           st.actuator_tau_s, st.dt_s)
        modes = frozen_closed_loop(ctl.lq, model, lin, plant, roll_stick=False)
        i = int(np.argmax(modes.s_1_s.real))
        if dead:
            assert abs(modes.max_real_integrator_s_1_s) < 1e-9 and modes.integrator_share[i] > 0.99
        else:
            assert modes.max_real_integrator_s_1_s < -1e-3
        assert modes.max_real_non_integrator_s_1_s < -0.1


@pytest.mark.parametrize("phi0,amplitude", [(72.0, -2.1), (-72.0, 2.1)])
def test_roll_criteria_are_direction_aware(phi0, amplitude):
    df = _history(phi0=phi0, amplitude=amplitude)
    res = _judge(df, _modes())
    plan = criteria.roll_plan(df, criteria.Limits())
    integral = math.degrees(np.sum(df.p_prefilt_rad_s) * DT)
    assert plan.target_deg == pytest.approx(phi0 + integral) and math.copysign(1, integral) == -math.copysign(1, phi0)
    assert plan.deadline_s == pytest.approx(3.0)  # pulse ends at 1.5 s, + 1.5 s
    for cid in ("roll_bank_capture", "roll_overshoot", "roll_residual_p", "roll_beta_excursion"):
        assert res[cid].verdict == "PASS", (cid, res[cid].value)
    assert 1.0 < res["roll_bank_capture"].value < 3.0
    # the same roll overshooting its target by 20 %: caught whichever way it rolls
    res = _judge(_history(phi0=phi0, amplitude=amplitude, bank_gain=1.2), _modes())
    assert res["roll_overshoot"].verdict == "FAIL" and res["roll_overshoot"].value == pytest.approx(20.0, abs=0.5)
    # an explicit target the roll never reaches
    res = _judge(df, _modes(), choice=CriteriaChoice(values=(("target_bank_deg", -phi0 * 2.0),)))
    assert res["roll_bank_capture"].verdict == "FAIL" and res["roll_bank_capture"].value == math.inf


def test_no_roll_command_no_roll_criteria_and_a_short_run_is_not_evaluated():
    assert "roll_bank_capture" not in _judge(_history(amplitude=0.0), _modes())
    res = _judge(_history(duration_s=2.0), _modes(t_end=2.0))
    assert res["roll_bank_capture"].verdict == metrics.NOT_EVALUATED and "before the deadline" in res[
        "roll_bank_capture"].note


def test_departure_and_divergence_fail():
    df = _history()
    df.loc[300:, "alpha_body_deg"] = 31.0
    df.loc[300:, "q_rad_s"] = 1.4
    res = _judge(df, _modes(), status="diverged", message="diverged at t=3.000 s: alpha 31 deg")
    assert res["run_completed"].verdict == "FAIL" and "diverged" in res["run_completed"].note
    assert res["alpha_in_bounds"].verdict == "FAIL" and res["alpha_in_bounds"].value == pytest.approx(-6.0)
    assert res["q_in_bounds"].verdict == "FAIL"


def test_surfaces_saturation_time_from_the_cumulative_clip_count():
    df = _history()
    df["surfaces_saturated"] = np.concatenate([np.zeros(100), np.arange(1, 61) * 4, np.full(len(df) - 160, 240)])
    res = _judge(df, _modes())
    assert res["surfaces_saturation_time"].value == pytest.approx(0.6)  # 60 steps grew the count
    assert res["surfaces_saturation_time"].verdict == "FAIL"
    df["da_rate_rad_s"] = 1.5
    assert _judge(df, _modes())["aileron_rate_peak"].verdict == "FAIL"


def test_real_time_margin_shown_not_gating_unless_asked():
    timing = pd.DataFrame({"controller_ms": np.r_[np.full(980, 2.0), np.full(20, 12.0)]})
    c = _by_id(judge(_history(), _modes(), timing, status="completed"))["real_time_margin"]
    assert c.verdict == "FAIL" and not c.gating and c.value == pytest.approx(12.0)
    c = _by_id(judge(_history(), _modes(), timing, status="completed",
                     choice=CriteriaChoice(values=(("gate_real_time", True),))))["real_time_margin"]
    assert c.gating


def test_disabled_and_group_choice():
    res = _judge(_history(), _modes(max_real=0.1), choice=CriteriaChoice(disable=("closed_loop_stable",)))
    assert res["closed_loop_stable"].verdict == metrics.NOT_EVALUATED and "disabled" in res["closed_loop_stable"].note
    assert judge(_history(), _modes(), None, status="completed", choice=CriteriaChoice(groups=("paper",))) == []


BASE = 'name = "x"\nduration_s = 2.0\n'
BAD_CRITERIA = {
    "unknown": ("[criteria]\nmin_dampingg = 0.1\n", "criteria.min_dampingg: unknown key"),
    "bad_value": ("[criteria]\nmin_damping = \"high\"\n", "criteria.min_damping: expected a number"),
    "negative": ("[criteria]\nbank_tol_deg = -1.0\n", "criteria.bank_tol_deg: must be >= 0"),
    "bad_group": ("[criteria]\ngroups = [\"mine\"]\n", "criteria.groups: expected a list"),
    "bad_disable": ("[criteria]\ndisable = [\"nope\"]\n", "criteria.disable: 'nope' is not a criterion"),
    "bad_bool": ("[criteria]\ngate_real_time = 1\n", "criteria.gate_real_time: expected true or false"),
    "bad_gate": ("[criteria]\ngate = \"no\"\n", "criteria.gate: expected true or false"),
    "bad_target": ("[criteria]\ntarget_bank_deg = 400.0\n", "criteria.target_bank_deg: must be within"),
    "not_table": ("criteria = 3\n", "criteria: expected a table"),
    "bad_label": ("label = 3\n", "label: expected a string"),
}


@pytest.mark.parametrize("case", sorted(BAD_CRITERIA))
def test_bad_criteria_table_exits_2_one_line(case, tmp_path, capsys):
    from harness.cli import main
    text, expect = BAD_CRITERIA[case]
    path = tmp_path / f"{case}.toml"
    path.write_text(BASE + text)
    with pytest.raises(scenario.ScenarioError, match=re.escape(expect)):
        scenario.load(path)
    assert main(["fly", str(path), "--plant", "truth", "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and str(path) in err and "Traceback" not in err


def test_criteria_table_round_trips():
    s = scenario.from_dict(scenario.tomllib.loads(
        BASE + 'label = "x+mach=0.6"\n[criteria]\ngroups = ["general"]\ndisable = ["real_time_margin"]\n'
               'target_bank_deg = 30.0\ncapture_time_s = 1.5\nmin_damping = 0.1\ngate_real_time = true\n'
               'gate = false\n'))
    assert not s.criteria.gate
    assert s.criteria.limits().target_bank_deg == 30.0 and s.criteria.groups == ("general",)
    assert s.label == "x+mach=0.6"
    assert scenario.from_dict(scenario.to_raw(s), s.source) == dataclasses.replace(s, group="custom")


def _write_run(tmp_path, df, claims="roll"):
    df.to_csv(tmp_path / "history.csv", index=False)
    _modes().to_csv(tmp_path / "modes.csv", index=False)
    return metrics.evaluate_run(tmp_path, claims)


def test_paper_roll_claims_mirrored_for_a_left_roll(tmp_path):
    """The issue's bug: a roll from -72 deg showed 'bank passes -60 deg by 2.5 s: 0.0000 s PASS'."""
    right = _by_id(_write_run(tmp_path, _history(phi0=72.0, amplitude=-2.1, bank_gain=1.03)))
    left = _by_id(_write_run(tmp_path, _history(phi0=-72.0, amplitude=2.1, bank_gain=1.03)))
    assert left["bank_passes_-60_by_2.5s"].value == pytest.approx(right["bank_passes_-60_by_2.5s"].value)
    assert left["bank_passes_-60_by_2.5s"].value > 1.0
    assert "+60 deg" in left["bank_passes_-60_by_2.5s"].description
    assert left["bank_held_after_3s"].value == pytest.approx(right["bank_held_after_3s"].value)
    assert "mirror" in left["bank_held_after_3s"].note


def test_paper_roll_claims_not_evaluated_off_the_paper_geometry(tmp_path):
    res = _write_run(tmp_path, _history(phi0=60.0, amplitude=-1.8))
    assert all(c.verdict == metrics.NOT_EVALUATED for c in res)
    assert "starts at +60.0 deg" in res[0].note
    # rolling the wrong way (further into the turn) from +72: not the paper's roll either
    res = _write_run(tmp_path, _history(phi0=72.0, amplitude=0.3))
    assert all(c.verdict == metrics.NOT_EVALUATED for c in res)


def test_metrics_json_of_a_real_run_has_criteria_and_label(tmp_path):
    """A 1.3-s flight of the paper's roll: paper claims and general criteria with their groups."""
    from harness.run import run_scenario
    s = scenario.from_dict({**scenario.to_raw(scenario.resolve("vv-roll-rudder-failure")), "duration_s": 1.3,
                            "label": "vv-roll-rudder-failure+duration=1.3"})
    run_scenario(s, "truth", tmp_path)
    m = json.loads((tmp_path / "metrics.json").read_text())
    assert m["label"] == json.loads((tmp_path / "run.json").read_text())["label"] == s.label
    assert {c["group"] for c in m["claims"]} == {"paper"} and {c["group"] for c in m["criteria"]} == {"general"}
    assert not any(c["gating"] for c in m["claims"])  # a custom run: the paper's thresholds do not gate
    assert set(m["summary"]["verdicts"]) == {"paper", "general", "gating_failed"}
    cl = next(c for c in m["criteria"] if c["claim_id"] == "closed_loop_stable")
    assert cl["verdict"] == "PASS"


def test_paper_closed_loop_claim_tolerates_a_pure_integrator():
    """The issue's bug: closed_loop_stable FAIL at 8.9e-14 1/s (a pure integrator against < 0)."""
    claim = next(c for c in metrics.CLOSED_LOOP if c.claim_id == "closed_loop_stable")
    assert claim.judge(_modes(max_real=-0.4, integrator=8.9e-14)).verdict == "PASS"
    assert claim.judge(_modes(max_real=8.9e-14, old=True)).verdict == "PASS"
    assert claim.judge(_modes(max_real=-0.4, integrator=0.02)).verdict == "FAIL"
    assert claim.judge(_modes(max_real=0.08)).verdict == "FAIL"


def test_run_label_names_what_differs_from_the_built_in():
    from harness.labels import run_label
    s = scenario.resolve("alpha-pulse")
    assert run_label(s) == "alpha-pulse"
    raw = scenario.to_raw(s)
    raw["condition"]["mach"] = 0.6
    changed = scenario.from_dict(raw)
    assert run_label(changed) == "alpha-pulse+condition.mach=0.6"
    assert run_label(dataclasses.replace(changed, label="mine")) == "mine"
    assert run_label(scenario.from_dict({"name": "my-own", "duration_s": 1.0})) == "my-own"


def test_run_label_reads_a_changed_built_in_again(tmp_path, monkeypatch):
    """The built-in's settings are kept per process and version of its file (harness.labels)."""
    from harness import labels
    from harness.scenario import loader
    src = loader.BUILTIN_DIR / "alpha-pulse.toml"
    monkeypatch.setattr(loader, "BUILTIN_DIR", tmp_path)
    monkeypatch.setattr(scenario, "BUILTIN_DIR", tmp_path)
    monkeypatch.setattr(labels, "_BUILTIN_SETTINGS", {})
    (tmp_path / "alpha-pulse.toml").write_text(src.read_text())
    s = scenario.resolve("alpha-pulse")
    raw = scenario.to_raw(s)
    raw["condition"]["mach"] = 0.6
    changed = scenario.from_dict(raw)
    assert labels.run_label(changed) == "alpha-pulse+condition.mach=0.6"
    assert labels.run_label(changed) == "alpha-pulse+condition.mach=0.6"  # from the kept settings
    assert "[condition]" not in src.read_text()
    (tmp_path / "alpha-pulse.toml").write_text(src.read_text() + "\n[condition]\nmach = 0.6\n")
    assert labels.run_label(changed) == "alpha-pulse"  # the file changed: read again


def test_surface_rate_bounds_follow_the_scenarios_actuators(tmp_path):
    df = _history()
    df["de_rate_rad_s"] = 0.9  # 51.6 deg/s: inside the F-16's 60 deg/s, outside a 40 deg/s actuator
    df.to_csv(tmp_path / "history.csv", index=False)
    _modes().to_csv(tmp_path / "modes.csv", index=False)
    info = {"status": "completed", "scenario": {"group": "custom", "failures": [], "criteria": None,
                                                "plant": {"actuators": {"rate_limits_deg_s": [40.0, 80.0, 120.0]}}}}
    (tmp_path / "run.json").write_text(json.dumps(info))
    c = _by_id(criteria.judge_run_dir(tmp_path))["elevator_rate_peak"]
    assert c.verdict == "FAIL" and c.threshold == pytest.approx(math.radians(40.0))
    info["scenario"]["criteria"] = {"values": [["elevator_rate_max_rad_s", 1.0]]}
    (tmp_path / "run.json").write_text(json.dumps(info))
    assert _by_id(criteria.judge_run_dir(tmp_path))["elevator_rate_peak"].verdict == "PASS"


def test_limiter_ablation_is_a_demonstration_not_a_gate(tmp_path):
    from harness.cli.validate import without_limiter
    from harness.run import run_scenario
    s = without_limiter(scenario.resolve("vv-roll-rudder-failure"))
    assert not s.criteria.gate and s.group == "paper"
    s = scenario.from_dict({**scenario.to_raw(s), "duration_s": 1.3, "group": "paper"})
    result = run_scenario(s, "truth", tmp_path)
    assert any(c.verdict == "FAIL" for c in result.criteria + result.claims)  # rates beyond the hardware
    assert not criteria.gating_failures(list(result.criteria) + list(result.claims))
