"""Judging follows the commands (issue 19): roll legs, alpha/beta steps, holds, coupling, named surfaces,
each FAIL in words; the command elements (bank_capture, alpha_target), roll_legs and the dry run."""

import math
import re

import numpy as np
import pandas as pd
import pytest

from harness import scenario
from harness.criteria import CriteriaChoice, RollLegTarget, judge
from harness.run import COLUMNS
from harness.scenario import commands

DT = 0.01


def _history(duration_s=7.0, phi0=72.0, roll=(), alpha=(), beta0=0.02, bank_gain=1.0, alpha_gain=1.0):
    """A synthetic run: roll pulses (amplitude rad/s, start s, duration s) through the controller's roll
    prefilter, P = the prefiltered command and the bank its integral times bank_gain; alpha steps (value deg,
    start s) through a first-order HQ model (tau 0.5 s), alpha_stab = alpha_gain x the model; in bounds."""
    t = np.arange(int(round(duration_s / DT))) * DT
    p = np.zeros_like(t)
    for amp, start, dur in roll:
        p += np.where((t >= start - 1e-9) & (t < start + dur - 1e-9), amp, 0.0)
    pre = commands.prefiltered(p)
    phi = phi0 + bank_gain * np.degrees(np.concatenate([[0.0], np.cumsum(pre)[:-1]]) * DT)
    a_cmd = np.zeros_like(t)
    for value, start in alpha:
        a_cmd = np.where(t >= start - 1e-9, value, a_cmd)
    hq = np.zeros_like(t)
    for k in range(1, len(t)):
        hq[k] = hq[k - 1] + (1 - math.exp(-DT / 0.5)) * (a_cmd[k - 1] - hq[k - 1])
    df = pd.DataFrame({c: np.zeros_like(t) for c in COLUMNS})
    df["t_s"], df["p_pilot_rad_s"], df["p_prefilt_rad_s"], df["p_ref_rad_s"] = t, p, pre, pre
    df["phi_deg"], df["p_stab_rad_s"] = phi, bank_gain * pre
    df["alpha_pilot_deg"], df["alpha_hq_deg"], df["alpha_stab_deg"] = a_cmd, hq, alpha_gain * hq
    df["alpha_body_deg"], df["nz_g"] = 4.87 + alpha_gain * hq, 3.2
    df["beta_deg"] = df["beta_pilot_deg"] = df["beta_hq_deg"] = beta0
    df["lp_status"] = "inactive"
    return df


def _modes(t_end=7.0):
    t = np.arange(0.0, t_end, 0.1)
    return pd.DataFrame({"t_s": t, "spectral_radius": 0.99, "max_real_s_1_s": -0.5, "unstable_modes": 0,
                         "min_damping": 0.3, "least_damped_freq_rad_s": 4.0, "max_real_non_integrator_s_1_s": -0.5,
                         "max_real_integrator_s_1_s": -0.003})


def _judge(df, **kw):
    kw.setdefault("status", "completed")
    return {c.claim_id: c for c in judge(df, _modes(float(df.t_s.values[-1]) + DT), None, **kw)}


# -- roll legs ----------------------------------------------------------------------------------------

@pytest.mark.parametrize("phi0,amp", [(72.0, -2.1), (-72.0, 2.1)])
def test_one_leg_left_or_right_keeps_the_plain_ids_and_says_where_it_ended(phi0, amp):
    df = _history(5.0, phi0, roll=[(amp, 0.0, 1.5)])
    res = _judge(df)
    assert {"roll_bank_capture", "roll_overshoot", "roll_residual_p", "roll_beta_excursion"} <= set(res)
    assert not any("_leg" in k for k in res)
    cap = res["roll_bank_capture"]
    assert cap.verdict == "PASS" and cap.target.value == pytest.approx(
        phi0 + math.degrees(np.sum(df.p_prefilt_rad_s.values) * DT))
    assert cap.target.signal == "phi_deg" and cap.target.tol == 6.0 and cap.target.deadline_s == pytest.approx(3.0)
    # the scenario's target beyond reach: not captured, how far short, in words
    far = -phi0 * 1.25
    res = _judge(df, choice=CriteriaChoice(values=(("target_bank_deg", far),)))
    cap = res["roll_bank_capture"]
    assert cap.verdict == "FAIL" and cap.value == math.inf and cap.target.value == far
    final = float(df.phi_deg.values[-1])
    assert cap.note.startswith(f"not captured: final phi {final:+.1f} deg at 4.99 s (the run's end), "
                               f"{abs(final - far):.1f} deg short of {far:+.1f} deg"), cap.note


def test_two_legs_each_get_their_own_target_deadline_and_verdicts():
    """+72 -> -72 -> +72: two pulses, two capture verdicts with distinct targets (derived from the command,
    then given by roll_legs); the first leg is judged up to the second's start."""
    df = _history(7.0, 72.0, roll=[(-2.1, 0.0, 1.5), (2.1, 3.0, 1.5)])
    res = _judge(df)
    for cid in ("roll_bank_capture", "roll_overshoot", "roll_residual_p", "roll_beta_excursion"):
        assert cid not in res and f"{cid}_leg1" in res and f"{cid}_leg2" in res
    one, two = res["roll_bank_capture_leg1"], res["roll_bank_capture_leg2"]
    cum = 72.0 + np.degrees(np.cumsum(df.p_prefilt_rad_s.values) * DT)
    assert one.target.value == pytest.approx(cum[299]) and two.target.value == pytest.approx(cum[-1])
    assert one.target.value < -60.0 < 60.0 < two.target.value  # distinct, opposite
    assert one.target.deadline_s == pytest.approx(3.0) and two.target.deadline_s == pytest.approx(6.0)
    assert one.verdict == two.verdict == "PASS"
    assert one.description.startswith("roll leg 1: ") and "roll leg 2" in two.target.label
    assert res["roll_residual_p_leg1"].verdict == "NOT EVALUATED"  # the next leg starts at the deadline
    # explicit targets: the paper's bank each way; the second leg's change runs from the first's target
    legs = (RollLegTarget(-72.0, 3.0), RollLegTarget(72.0, 6.5))
    res = _judge(df, choice=CriteriaChoice(roll_legs=legs))
    assert res["roll_bank_capture_leg1"].target.value == -72.0 and res["roll_bank_capture_leg2"].target.value == 72.0
    assert res["roll_bank_capture_leg2"].threshold == 6.5
    assert "144.0-deg bank change" in res["roll_overshoot_leg2"].description
    # a leg that falls short fails alone, saying so
    res = _judge(_history(7.0, 72.0, roll=[(-2.1, 0.0, 1.5), (1.0, 3.0, 1.5)]), choice=CriteriaChoice(roll_legs=legs))
    assert res["roll_bank_capture_leg1"].verdict == "PASS" and res["roll_bank_capture_leg2"].verdict == "FAIL"
    assert "short of +72.0 deg" in res["roll_bank_capture_leg2"].note
    # disable names a criterion (every leg) or one leg
    res = _judge(df, choice=CriteriaChoice(disable=("roll_overshoot", "roll_residual_p_leg2")))
    assert res["roll_overshoot_leg1"].verdict == res["roll_overshoot_leg2"].verdict == "NOT EVALUATED"
    assert res["roll_residual_p_leg2"].verdict == "NOT EVALUATED" and res["roll_bank_capture_leg2"].verdict == "PASS"


def test_a_sign_change_without_return_to_zero_starts_a_leg():
    df = _history(6.0, 72.0, roll=[(-1.0, 0.0, 1.0), (1.0, 1.0, 1.0)])  # a doublet
    assert {"roll_bank_capture_leg1", "roll_bank_capture_leg2"} <= set(_judge(df))


# -- alpha steps, holds, coupling -------------------------------------------------------------------------

def test_an_alpha_step_reached_and_not_reached():
    res = _judge(_history(5.0, alpha=[(4.0, 0.5)]))
    for cid in ("alpha_tracking_rms", "alpha_tracking_peak", "alpha_capture", "alpha_settling", "alpha_overshoot",
                "alpha_coupling_p", "alpha_coupling_r", "bank_hold", "beta_hold"):
        assert res[cid].verdict == "PASS", (cid, res[cid].value, res[cid].note)
    cap = res["alpha_capture"]
    # the HQ model (tau 0.5 s) is within 10 % of the 4-deg step after 0.5 ln(10) = 1.15 s
    assert cap.value == pytest.approx(0.5 + 1.16, abs=0.02) and cap.threshold == pytest.approx(2.5)
    assert cap.target.signal == "alpha_stab_deg" and cap.target.value == 4.0 and cap.target.tol == pytest.approx(0.4)
    assert "alpha_hold" not in res  # alpha is commanded
    # alpha stuck at 80 % of the command: not reached, said in words (stability and body axes)
    res = _judge(_history(5.0, alpha=[(4.0, 0.5)], alpha_gain=0.8))
    cap = res["alpha_capture"]
    assert cap.verdict == "FAIL" and cap.value == math.inf
    assert re.search(r"not reached: alpha reached \+3\.2\d deg of the commanded \+4\.00 deg", cap.note), cap.note
    assert "alpha_body 8.1 deg of 8.9 deg" in cap.note
    assert res["alpha_settling"].verdict == "FAIL" and res["alpha_tracking_rms"].verdict == "FAIL"
    # overshooting by 20 %
    res = _judge(_history(5.0, alpha=[(4.0, 0.5)], alpha_gain=1.2))
    assert res["alpha_overshoot"].verdict == "FAIL" and res["alpha_overshoot"].value == pytest.approx(20.0, abs=0.5)


def test_a_pulse_is_two_steps_and_a_small_step_has_no_overshoot():
    res = _judge(_history(5.0, alpha=[(6.0, 0.0), (0.0, 2.0)]))
    assert {"alpha_capture_step1", "alpha_capture_step2", "alpha_settling_step2"} <= set(res)
    assert res["alpha_capture_step1"].target.value == 6.0 and res["alpha_capture_step2"].target.value == 0.0
    res = _judge(_history(5.0, alpha=[(0.5, 0.5)]))
    assert res["alpha_overshoot"].verdict == "NOT EVALUATED" and "too small" in res["alpha_overshoot"].note
    # a pulse shorter than the capture time (2 s), not reached before the pilot lets go: the command did not
    # ask for it, so not a FAIL (its tracking judges it); reached, it passes
    res = _judge(_history(5.0, alpha=[(6.0, 0.0), (0.0, 1.0)], alpha_gain=0.8))
    assert res["alpha_capture_step1"].verdict == "NOT EVALUATED"
    assert res["alpha_capture_step1"].note.startswith("the command changes at 1.00 s, 1.00 s after the step")
    assert _judge(_history(5.0, alpha=[(1.0, 0.0), (0.0, 1.5)]))["alpha_capture_step1"].verdict == "PASS"


def test_a_hold_with_and_without_drift():
    df = _history(6.0)  # nothing commanded: the three holds, no roll or channel verdicts
    res = _judge(df)
    assert {"bank_hold", "alpha_hold", "beta_hold"} <= set(res)
    assert not any(k.startswith(("roll_", "alpha_capture", "beta_capture", "alpha_coupling")) for k in res)
    assert all(res[k].verdict == "PASS" for k in ("bank_hold", "alpha_hold", "beta_hold"))
    df["phi_deg"] = 72.0 + np.linspace(0.0, 7.5, len(df))  # a failure rolls the aircraft: 72 -> 79.5 deg
    hold = _judge(df)["bank_hold"]
    assert hold.verdict == "FAIL" and hold.value == pytest.approx(7.5, abs=1e-9)
    assert hold.note.startswith("phi +79.50 deg at 5.99 s (+7.50 deg from +72.00 deg); no roll commanded")
    assert (hold.target.value, hold.target.tol) == (72.0, 6.0)
    # overridable
    assert _judge(df, choice=CriteriaChoice(values=(("bank_hold_deg", 8.0),)))["bank_hold"].verdict == "PASS"
    df["beta_deg"] = 0.02 + np.where(df.t_s.values > 3.0, 2.0, 0.0)
    assert _judge(df)["beta_hold"].verdict == "FAIL"


def test_off_axis_coupling_of_an_alpha_command():
    df = _history(5.0, alpha=[(4.0, 0.5)])
    df["p_stab_rad_s"] = np.where(df.t_s.values > 2.0, 0.08, 0.0)
    res = _judge(df)
    assert res["alpha_coupling_p"].verdict == "FAIL" and res["alpha_coupling_p"].value == pytest.approx(0.08)
    assert "P +0.080 rad/s at 2.01 s" in res["alpha_coupling_p"].note
    assert res["alpha_coupling_r"].verdict == "PASS"


# -- surfaces -----------------------------------------------------------------------------------------

def test_saturation_names_the_surface_and_when():
    df = _history(5.0)
    at = (df.t_s.values >= 3.92 - 1e-9)
    df["da_deg"] = np.where(at, 21.5, 3.0)
    df["surfaces_saturated"] = np.cumsum(at) * 4  # the plant's cumulative clip count
    sat = _judge(df)["surfaces_saturation_time"]
    assert sat.verdict == "FAIL" and sat.value == pytest.approx(1.08)
    assert sat.note == "aileron at its position limit (+/-21.5 deg) for 1.08 s (3.92-5.00 s)"
    # the limits follow the run's actuators: a 30-deg aileron limit is not reached by 21.5 deg
    c = CriteriaChoice(values=(("aileron_limit_deg", 30.0),))
    assert "aileron" not in _judge(df, choice=c)["surfaces_saturation_time"].note


# -- the scenario: elements, roll_legs ---------------------------------------------------------------------

BASE = 'name = "x"\nduration_s = 7.0\n'
TWO = '[commands]\nroll_rate_rad_s = [{kind = "pulse", amplitude = -2.1, start_s = 0.0, duration_s = 1.5}, ' \
      '{kind = "pulse", amplitude = 2.1, start_s = 3.0, duration_s = 1.5}]\n'


def _load(text):
    return scenario.from_dict(scenario.tomllib.loads(BASE + text))


@pytest.mark.parametrize("sized", [(90.0, 1.0, 0.0), (-144.0, 2.1, 72.0), (30.0, 0.3, -20.0)])
def test_bank_capture_is_sized_through_the_prefilter_to_its_bank(sized):
    target, rate, phi0 = sized
    s = _load(f'[condition]\nbank_deg = {phi0}\n[commands]\nroll_rate_rad_s = [{{kind = "bank_capture", '
              f'target_bank_deg = {target}, start_s = 0.5, rate = {rate}}}]\n')
    (e,) = s.roll_rate_rad_s
    assert abs(e.amplitude) <= rate and math.copysign(1, e.amplitude) == math.copysign(1, target - phi0)
    # an independent check: the prefiltered command (the law's filter, stepped as the law steps it) over a
    # long run integrates to the target
    t = np.arange(6000) * DT
    p = np.array([e.value(x, 0.0) for x in t])
    assert phi0 + math.degrees(np.sum(commands.prefiltered(p)) * DT) == pytest.approx(target, abs=1e-6)
    # the criteria judge against it: the leg's target is the element's bank
    assert s.criteria.leg_targets() == (RollLegTarget(target),)
    # the hand-sized pulse the issue tried (1 rad/s for pi/2 s) does not reach 90 deg
    assert math.degrees(commands.pulse_integral_rad(1.0, 157)) == pytest.approx(70.26, abs=0.01)
    assert scenario.from_dict(scenario.to_raw(s)) == s.__class__(**{**s.__dict__, "source": "<scenario>",
                                                                   "group": "custom"})


def test_alpha_target_in_body_axes_needs_no_trim_arithmetic():
    s = _load('[commands]\nalpha_deg = [{kind = "alpha_target", alpha_deg = 10.0, axes = "body", start_s = 1.0}]\n')
    trim_body = math.radians(4.87)
    assert math.degrees(s.pilot(0.5, 0.0, trim_body)[1]) == 0.0
    assert math.degrees(s.pilot(1.0, 0.0, trim_body)[1]) == pytest.approx(5.13)
    s = _load('[commands]\nalpha_deg = [{kind = "alpha_target", alpha_deg = 3.0, axes = "stability", start_s = 1.0}]\n')
    assert math.degrees(s.pilot(2.0, 0.0, trim_body)[1]) == pytest.approx(3.0)  # stability axes: 0 at the trim


def test_roll_legs_round_trip_and_match_the_command():
    s = _load(TWO + '[criteria]\nroll_legs = [{target_bank_deg = -72.0, by_s = 3.0}, {target_bank_deg = 72.0}]\n')
    assert s.criteria.roll_legs == (RollLegTarget(-72.0, 3.0), RollLegTarget(72.0))
    assert scenario.from_dict(scenario.to_raw(s)).criteria == s.criteria


BAD = {
    "legs_count": (TWO + "[criteria]\nroll_legs = [{target_bank_deg = -72.0}]\n",
                   "criteria.roll_legs: 1 targets for a roll command of 2 legs (0.00-1.50 s, 3.00-4.50 s)"),
    "legs_late": (TWO + "[criteria]\nroll_legs = [{target_bank_deg = -72.0, by_s = 3.5}, {target_bank_deg = 72.0}]\n",
                  "criteria.roll_legs[0].by_s: 3.5 s is after leg 2 starts (3.00 s)"),
    "legs_key": ("[criteria]\nroll_legs = [{target = -72.0}]\n", "criteria.roll_legs[0].target: unknown key"),
    "legs_missing": ("[criteria]\nroll_legs = [{by_s = 2.0}]\n", "criteria.roll_legs[0].target_bank_deg: missing"),
    "legs_not_list": ("[criteria]\nroll_legs = 3\n", "criteria.roll_legs: expected a list"),
    "legs_and_target": ("[criteria]\nroll_legs = [{target_bank_deg = 1.0}]\ntarget_bank_deg = 2.0\n",
                        "not both"),
    "one_target_two_legs": (TWO + "[criteria]\ntarget_bank_deg = 72.0\n",
                            "criteria.target_bank_deg: one target for a roll command of 2 legs"),
    "capture_channel": ('[commands]\nalpha_deg = [{kind = "bank_capture", target_bank_deg = 9.0, start_s = 0.0}]\n',
                        "commands.alpha_deg[0].kind: bank_capture is a roll_rate_rad_s element"),
    "capture_rate": ('[commands]\nroll_rate_rad_s = [{kind = "bank_capture", target_bank_deg = 9.0, start_s = 0.0, '
                     'rate = 0.0}]\n', "commands.roll_rate_rad_s[0].rate: the roll-rate magnitude"),
    "capture_no_roll": ('[commands]\nroll_rate_rad_s = [{kind = "bank_capture", target_bank_deg = 72.0, '
                        'start_s = 0.0}]\n', "72 deg is the bank it starts from"),
    "capture_too_long": ('[commands]\nroll_rate_rad_s = [{kind = "bank_capture", target_bank_deg = -180.0, '
                         'start_s = 6.5, rate = 0.5}]\n', "the run ends at 7 s"),
    "alpha_axes": ('[commands]\nalpha_deg = [{kind = "alpha_target", alpha_deg = 9.0, start_s = 0.0, axes = "wind"}]\n',
                   "commands.alpha_deg[0].axes: expected \"body\" or \"stability\""),
    "alpha_range": ('[commands]\nalpha_deg = [{kind = "alpha_target", alpha_deg = 40.0, start_s = 0.0, '
                    'axes = "body"}]\n', "must be within [-5, 25] deg"),
    "alpha_two": ('[commands]\nalpha_deg = [{kind = "alpha_target", alpha_deg = 9.0, start_s = 0.0, axes = "body"}, '
                  '{kind = "alpha_target", alpha_deg = 8.0, start_s = 1.0, axes = "body"}]\n', "at most one"),
    "disable_leg": ("[criteria]\ndisable = [\"roll_overshoot_legx\"]\n", "is not a criterion"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_commands_and_roll_legs_exit_2_one_line(case, tmp_path, capsys):
    from harness.cli import main
    text, expect = BAD[case]
    path = tmp_path / f"{case}.toml"
    path.write_text(BASE + text)
    with pytest.raises(scenario.ScenarioError, match=re.escape(expect)):
        scenario.load(path)
    assert main(["fly", str(path), "--plant", "truth", "--out", str(tmp_path / "out"), "--dry-run"]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and str(path) in err and "Traceback" not in err


def test_dry_run_says_which_bank_a_command_reaches(tmp_path, capsys):
    from harness.cli import main
    path = tmp_path / "capture.toml"
    path.write_text('name = "c"\nduration_s = 5.0\n[condition]\naltitude_ft = 15000.0\nmach = 0.6\nbank_deg = 0.0\n'
                    '[commands]\nroll_rate_rad_s = [{kind = "pulse", amplitude = 1.0, start_s = 0.0, '
                    'duration_s = 1.5708}]\n[criteria]\ntarget_bank_deg = 90.0\n')
    assert main(["fly", str(path), "--dry-run", "--out", str(tmp_path / "out")]) == 0
    out = capsys.readouterr().out
    assert "dry run, nothing flown" in out and not (tmp_path / "out").exists()
    assert "roll: command 0.00-1.58 s reaches +70.8 deg" in out and "target +90.0 deg (the scenario's): 19.2 deg short" in out


def test_the_terminal_shows_findings_and_info_apart_from_gating_fails(capsys, monkeypatch):
    """A FAIL that does not gate prints FIND, a machine-dependent one INFO, never FAIL; beneath each, its note."""
    from harness.cli.printing import print_verdicts
    from harness.metrics import ClaimResult
    monkeypatch.delenv("NO_COLOR", raising=False)
    rows = [ClaimResult("roll_bank_capture", "roll", "captured", math.inf, "s", "<=", 3.0, False, "FAIL",
                        group="general", note="not captured: final phi +71.3 deg, 18.7 deg short of +90.0 deg"),
            ClaimResult("roll_overshoot", "roll", "overshoot", 20.0, "%", "<=", 10.0, False, "FAIL", group="general",
                        gating=False, note="phi went 14 deg past"),
            ClaimResult("real_time_margin", "real time", "p99", 8.0, "ms", "<=", 5.0, False, "FAIL", group="general",
                        gating=False, note="median 0.1 ms")]
    print_verdicts(rows)
    out = capsys.readouterr().out.splitlines()
    assert [line.split()[0] for line in out[::2]] == ["FAIL", "FIND", "INFO"]
    assert out[1].strip() == "not captured: final phi +71.3 deg, 18.7 deg short of +90.0 deg"
    assert "(not gating)" not in "\n".join(out) and "\033[" not in "\n".join(out)  # no colour into a pipe


def test_the_lp_step_counts_are_value_counts():
    """metrics.summary_tables' lp_steps (collections.Counter) hold what Series.value_counts gives: the
    same counts, NA left out, most frequent first; on a str column and on an object one with NaN."""
    import io

    import pandas as pd

    from harness.metrics import _counts
    text = "lp_status\n" + "\n".join(["inactive"] * 7 + ["optimal"] * 3 + [""] * 2 + ["least_violation"] * 3) + "\n"
    for col in (pd.read_csv(io.StringIO(text)).lp_status, pd.Series(["a", None, "b", "a", float("nan")], dtype=object),
                pd.Series(pd.array(["x", "y", "x"], dtype="str"))):
        want = {k: int(v) for k, v in col.value_counts().items()}
        got = _counts(col)
        assert sorted(got.items()) == sorted(want.items()) and list(got.values()) == sorted(got.values(), reverse=True)
        assert all(type(v) is int for v in got.values())
    assert _counts(pd.Series([], dtype=object)) == {}
