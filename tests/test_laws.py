"""Laws as plug-ins (issue 22): the protocol's contract, the paper's law's linearization variants,
the LQR baseline, a user's law, the loading errors, and a misbehaving law ending its run as error."""

import dataclasses
import json
import math

import numpy as np
import pytest

from aircraft import reduced_model
from aircraft.condition import SurfaceCommand
from aircraft.damage import INTACT
from aircraft.truth_plant import TruthModelPlant
from controller.design_model import affine_input_map, discretize
from controller.law import RecedingHorizonController
from controller.linearization import linearize
from controller.lq import HorizonLQ
from controller.lqr_servo import LQRServo
from controller.protocol import FrozenTimeGains, Law, LawStep, PilotCommand
from controller.settings import ControllerSettings
from harness import laws, law_needs, metrics, scenario
from harness.cli import main
from harness.run import fly_record, run_scenario

ROLL = "vv-roll-rudder-failure"


def _start(derivatives_for, trim):
    state = TruthModelPlant(derivatives_for).reset(trim)
    return state, PilotCommand(state.p_stab_rad_s, state.alpha_stab_rad, state.beta_rad)


def _moved(state, **changes):
    return dataclasses.replace(state, **changes)


# ---- the protocol's contract: every built-in law is a Law and answers in its types

@pytest.mark.parametrize("make", [
    lambda d: RecedingHorizonController(ControllerSettings(), d),
    lambda d: RecedingHorizonController(ControllerSettings(linearization="frozen"), d),
    lambda d: RecedingHorizonController(ControllerSettings(linearization="frozen-jacobian"), d),
    lambda d: LQRServo(ControllerSettings(), d),
])
def test_built_in_laws_keep_the_protocol(make, derivatives_for, trim):
    law = make(derivatives_for)
    assert isinstance(law, Law) and laws.offers_frozen_time(law)
    state, pilot = _start(derivatives_for, trim)
    law.reset(state, pilot)
    roll = PilotCommand(-2.1, pilot.alpha_stab_rad, pilot.beta_rad)
    step = laws.checked_step(law.step(state, roll), "x", 0.0)
    assert isinstance(step, LawStep) and isinstance(step.command, SurfaceCommand)
    assert np.shape(step.reference_prefiltered) == (3,) and np.shape(step.reference_relaxed) == (3,)
    gains = law.frozen_time_gains(state, roll)
    assert isinstance(gains, FrozenTimeGains) and gains.f.shape == (3, 8) and gains.f_z.shape == (3, 3)
    law.notify_failure(0.01, INTACT.with_surface("rudder", 0.5))
    later = _moved(state, t_s=0.01)
    assert law.step(later, roll).model_failed is True  # failure_knowledge "switch": learnt at once


def test_the_variants_agree_at_trim_and_differ_away_from_it(derivatives_for, trim):
    """At the trim state pointwise = frozen = frozen-jacobian (the same design model); off it the
    frozen law's model stays the trim's while frozen-jacobian's affine term is the current f(x)."""
    state, pilot = _start(derivatives_for, trim)
    roll = PilotCommand(-2.1, pilot.alpha_stab_rad, pilot.beta_rad)
    cmds = {}
    for lin in ("pointwise", "frozen", "frozen-jacobian"):
        law = RecedingHorizonController(ControllerSettings(linearization=lin), derivatives_for)
        law.reset(state, pilot)
        cmds[lin] = np.array(law.step(state, roll).command.as_tuple())
    assert np.allclose(cmds["frozen"], cmds["pointwise"], rtol=0, atol=1e-10)
    assert np.allclose(cmds["frozen-jacobian"], cmds["pointwise"], rtol=0, atol=1e-10)

    off = _moved(state, p_stab_rad_s=-1.5, r_stab_rad_s=0.1, beta_rad=0.02, phi_stab_rad=0.3)
    d = derivatives_for(INTACT)
    x = np.array(off.fast_state)
    frozen = RecedingHorizonController(ControllerSettings(linearization="frozen"), derivatives_for)
    frozen.reset(state, pilot)
    fj = RecedingHorizonController(ControllerSettings(linearization="frozen-jacobian"), derivatives_for)
    fj.reset(state, pilot)
    at_trim = linearize(d, np.array(state.fast_state), state.theta_stab_rad, state.phi_stab_rad)
    lin_f, model_f = frozen._frozen_model(off)
    assert np.allclose(lin_f.a, at_trim.a, atol=1e-12) and np.allclose(lin_f.c, at_trim.c, atol=1e-12)
    lin_j, model_j = fj._frozen_model(off)
    f_here = reduced_model.fast_dynamics(d, x, off.theta_stab_rad, off.phi_stab_rad, (0.0, 0.0, 0.0))
    assert np.allclose(lin_j.a, at_trim.a, atol=1e-12)
    assert np.allclose(lin_j.a @ x + lin_j.c, f_here, atol=1e-12)  # the model's f at x_k is the true one
    assert np.allclose(model_j.cd, discretize(lin_j, (0.05,) * 3, 0.01).cd, rtol=1e-10, atol=1e-14)
    assert not np.allclose(lin_j.c, at_trim.c, atol=1e-3)  # and it moved with the state
    pointwise = linearize(d, x, off.theta_stab_rad, off.phi_stab_rad)
    assert not np.allclose(pointwise.a, at_trim.a, atol=1e-3)  # (the Jacobian did move)


def test_affine_input_map_is_the_zero_order_hold_of_c(derivatives_for):
    rng = np.random.default_rng(4)
    d = derivatives_for(INTACT)
    lin = linearize(d, np.array([0.8, 0.1, -0.05, 0.03, 0.01]), 0.05, 1.0)
    gc = affine_input_map(lin, (0.05, 0.05, 0.05), 0.01)
    for _ in range(3):
        c = rng.normal(size=5)
        ref = discretize(dataclasses.replace(lin, c=c), (0.05, 0.05, 0.05), 0.01).cd
        assert np.allclose(gc @ c, ref, rtol=1e-12, atol=1e-15)


def test_frozen_time_gains_of_the_variants(derivatives_for, trim):
    """The frozen variants' gains are the trim design's wherever the state is (they do not depend on
    the affine term); pointwise's follow the state."""
    state, pilot = _start(derivatives_for, trim)
    off = _moved(state, p_stab_rad_s=-1.8, beta_rad=0.03)
    g = {}
    for lin in ("pointwise", "frozen", "frozen-jacobian"):
        law = RecedingHorizonController(ControllerSettings(linearization=lin), derivatives_for)
        law.reset(state, pilot)
        g[lin] = (law.frozen_time_gains(state, pilot).f, law.frozen_time_gains(off, pilot).f)
    assert np.allclose(g["frozen"][1], g["frozen"][0], rtol=0, atol=1e-12)
    assert np.allclose(g["frozen-jacobian"][1], g["frozen"][0], rtol=0, atol=1e-12)
    assert np.allclose(g["pointwise"][0], g["frozen"][0], rtol=1e-9, atol=1e-12)
    assert not np.allclose(g["pointwise"][1], g["frozen"][0], rtol=1e-3, atol=1e-6)


# ---- the LQR baseline

def test_lqr_gain_is_the_infinite_horizon_first_move(derivatives_for, trim):
    """Principle of optimality: the servo's DARE gain is the paper's law's first-move gain with the
    DARE terminal weight, at the trim design model, for both roll-stick weight sets."""
    state, pilot = _start(derivatives_for, trim)
    lqr = LQRServo(ControllerSettings(), derivatives_for)
    lqr.reset(state, pilot)
    settings = ControllerSettings(terminal_cost="dare")
    lq = HorizonLQ(settings)
    d = derivatives_for(INTACT)
    lin = linearize(d, np.array(state.fast_state), state.theta_stab_rad, state.phi_stab_rad)
    model = discretize(lin, settings.actuator_tau_s, settings.dt_s)
    for roll_stick in (True, False):
        f, fz = lq.first_move_gains(model, lin, roll_stick)
        k = lqr.servo.gains[roll_stick]
        assert np.allclose(k[:, :8], f, rtol=1e-6, atol=1e-9) and np.allclose(k[:, 8:], fz, rtol=1e-6, atol=1e-9)


def test_lqr_holds_the_trim_where_the_model_is_exact(derivatives_for, trim):
    """At the trim state with the trim's commands and no integrator error, the servo's command is the
    trim's surfaces (the design model's equilibrium is the trim: the reduced model is exact there)."""
    state, pilot = _start(derivatives_for, trim)
    lqr = LQRServo(ControllerSettings(), derivatives_for)
    lqr.reset(state, pilot)
    u = np.array(lqr.step(state, pilot).command.as_tuple())
    assert np.allclose(u, state.surfaces_rad, rtol=0, atol=1e-7), (u, state.surfaces_rad)


def test_lqr_refuses_identified(derivatives_for):
    with pytest.raises(ValueError, match="identified"):
        LQRServo(ControllerSettings(failure_knowledge="identified"), derivatives_for)
    s = _with(scenario.resolve(ROLL), law="lqr", failure_knowledge="identified")
    with pytest.raises(laws.LawLoadError, match="controller.failure_knowledge: law lqr"):
        laws.check(s)


# ---- each built-in variant flown: the table (truth plant, the paper's roll)

def _with(s, **controller):
    raw = scenario.to_raw(s)
    raw["controller"].update(controller)
    raw["group"] = s.group
    return scenario.from_dict(raw, s.source)


def _verdicts(rec):
    return {c.claim_id: c for c in rec.claims}


@pytest.mark.parametrize("plant", ["truth", pytest.param("jsbsim", marks=pytest.mark.slow)])
@pytest.mark.parametrize("variant", ["frozen", "frozen-jacobian"])
def test_variants_on_the_paper_roll(variant, plant):
    """Issue 22's table, as validate flies it (harness.cli.validate.law_variant): both frozen variants pass
    the 13 claims (truth: bank error after 3 s 4.63 deg everything frozen, 4.31 deg the Jacobian frozen, the
    pointwise law's 4.20; docs/laws.md). Everything frozen failed 3 of them (14.5 deg, 6.2 rad/s) through the
    limiter's fallback before session 10's first-step rows (controller/limiter.py), whose step with the
    relaxation bound lifted it flies (`first_step_unbounded`). Findings: no FAIL gates."""
    from harness.cli.validate import law_variant
    rec = fly_record(law_variant(scenario.resolve(ROLL), "linearization", variant), plant)
    assert rec.status == "completed" and rec.info["law"]["name"] == f"rh-lq ({variant})"
    assert rec.info["label"] == f"{ROLL}+linearization={variant}"
    v = _verdicts(rec)
    assert len(v) == 13 and all(c.verdict == "PASS" for c in v.values()), {k: c.verdict for k, c in v.items()}
    assert not any(c.gating for c in rec.claims + rec.criteria if c.verdict == "FAIL")
    bank = v["bank_held_after_3s"].value
    assert 4.2 < bank < 5.0  # worse than the pointwise law's 4.20 deg on truth, 4.14 on JSBSim (frozen: 4.63, 4.37)
    if variant == "frozen":
        assert "first_step_unbounded" in set(rec.history.frame()["lp_status"])
    assert rec.modes.frame().shape[0] == 50  # the frozen-time analysis asked of the variant


def test_validate_flies_the_law_variants_beside_the_paper_law(tmp_path):
    """validate's 32 runs of the paper's law are the scenarios they were (same folders, same
    settings); the 10 added are the paper's scenarios under their own label and folder, non-gating."""
    from harness.cli.validate import LAW_VARIANTS, validate_jobs
    from harness.labels import run_label
    jobs = validate_jobs(tmp_path)
    assert len(jobs) == 42
    paper, variants = jobs[:32], jobs[32:]
    for j in paper:
        assert j.scenario.controller.law == "rh-lq" and j.scenario.controller.linearization == "pointwise"
        assert j.out_dir == tmp_path / "runs" / j.scenario.name / j.plant and not j.scenario.label
    assert [(j.scenario.name, j.plant) for j in variants] == [(n, p) for n, _, _ in LAW_VARIANTS
                                                               for p in scenario.PLANTS]
    for j in variants:
        base = scenario.resolve(j.scenario.name)
        raw, raw_base = scenario.to_raw(j.scenario), scenario.to_raw(base)
        key = "law" if j.scenario.controller.law != "rh-lq" else "linearization"
        value = raw["controller"].pop(key)
        raw_base["controller"].pop(key, None)
        assert raw.pop("label") == run_label(j.scenario) == f"{j.scenario.name}+{key}={value}"
        assert raw.pop("criteria") == {**raw_base.pop("criteria", {}), "gate": False}
        assert raw == raw_base  # nothing else changed
        assert j.scenario.group == "paper" and j.out_dir == tmp_path / "runs" / run_label(j.scenario) / j.plant


def test_lqr_on_the_paper_roll_is_judged_like_any_run():
    """No LP: the textbook servo passes the roll's tracking claims but exceeds the 1-rad/s rate bound."""
    rec = fly_record(_with(scenario.resolve(ROLL), law="lqr"), "truth")
    v = _verdicts(rec)
    assert rec.status == "completed" and len(v) == 13
    assert v["surface_rates_limited"].verdict == "FAIL" and v["surface_rates_limited"].value > 2.0
    assert v["bank_held_after_3s"].verdict == "PASS" and v["closed_loop_stable"].verdict == "PASS"
    h = rec.history.frame()
    assert h.eps_p.isna().all() and (h.p_ref_rad_s == h.p_prefilt_rad_s).all()  # no limiter, no eps
    assert (h.lp_status.isna() | (h.lp_status == "")).all()


# ---- a user's law: examples/roll_pi_law.py, loaded from python:...

USER = "python:examples.roll_pi_law:RollRatePI"


def test_user_law_flies_and_gets_the_simulation_criteria_only(tmp_path, monkeypatch):
    monkeypatch.chdir(__file__.rsplit("/tests/", 1)[0])  # examples/ is found from the repository's root
    rc = main(["fly", ROLL, "--plant", "truth", "--law", USER, "--out", str(tmp_path)])
    assert rc == 0
    info = json.loads((tmp_path / "truth" / "run.json").read_text())
    assert info["status"] == "completed" and info["law"]["frozen_time_analysis"] is False
    assert info["label"] == f"{ROLL}+law={USER}"
    m = json.loads((tmp_path / "truth" / "metrics.json").read_text())
    by_id = {(c["group"], c["claim_id"]): c for c in m["claims"] + m["criteria"]}
    for cid in law_needs.FROZEN_TIME & {k for _, k in by_id}:
        for group in ("paper", "general"):
            if (group, cid) in by_id:
                c = by_id[(group, cid)]
                assert c["verdict"] == "NOT EVALUATED" and "offers no frozen-time analysis" in c["note"]
    assert by_id[("paper", "p_tracking_rms_0_3s")]["verdict"] in ("PASS", "FAIL")  # it gives its references
    assert by_id[("general", "roll_bank_capture")]["verdict"] in ("PASS", "FAIL")
    modes = (tmp_path / "truth" / "modes.csv").read_text().splitlines()
    assert len(modes) == 1  # the header only
    h = metrics.read_history(tmp_path / "truth")
    assert h.eps_p.isna().all() and h.lp_max_violation_rad_s.isna().all() and len(h) == 500


def test_user_law_beside_its_scenario_file():
    """examples/roll-pi-law.toml names python:roll_pi_law:RollRatePI: found beside the file."""
    s = scenario.load(__file__.rsplit("/tests/", 1)[0] + "/examples/roll-pi-law.toml")
    laws.check(s)
    rec = fly_record(dataclasses.replace(s, duration_s=0.5), "truth")
    assert rec.status == "completed" and rec.info["law"]["class"] == "roll_pi_law.RollRatePI"


# ---- loading errors: exit 2, one line, nothing flown

LAW_SOURCE = {
    "bad_syntax.py": "def oops(:\n",
    "raises_on_import.py": "raise RuntimeError('no such hardware')\n",
    "not_a_law.py": "class Thing:\n    def step(self, m, p):\n        return (0, 0, 0)\n",
    "picky.py": ("class Picky:\n    def __init__(self, context, gain=1.0):\n        if gain <= 0:\n"
                 "            raise ValueError(f'gain must be > 0, got {gain}')\n"
                 "    def reset(self, trim, pilot): pass\n    def notify_failure(self, t, d): pass\n"
                 "    def step(self, m, p): return (0.0, 0.0, 0.0)\n"),
}


@pytest.mark.parametrize("law, params, expected", [
    ("python:no_such_module:Law", {}, "controller.law: no module named 'no_such_module'"),
    ("python:picky:Nope", {}, "controller.law: module 'picky' ("),
    ("python:bad_syntax:X", {}, "controller.law: module 'bad_syntax' failed to import: SyntaxError"),
    ("python:raises_on_import:X", {}, "failed to import: RuntimeError: no such hardware"),
    ("python:not_a_law:Thing", {}, "is not a law: it lacks reset(), notify_failure()"),
    ("python:picky:Picky", {"gian": 2.0}, "controller.params: python:picky:Picky does not take them"),
    ("python:picky:Picky", {"gain": -1.0}, "controller.params: python:picky:Picky refused them: gain must be > 0"),
    ("python:", {}, "controller.law: expected rh-lq, lqr or python:package.module:ClassName"),
    ("lqr", {"gain": 1.0}, "controller.params: the built-in law 'lqr' takes no params"),
])
def test_loading_errors_exit_2_with_one_line(tmp_path, capsys, law, params, expected):
    for name, text in LAW_SOURCE.items():
        (tmp_path / name).write_text(text)
    params_toml = "".join(f"{k} = {v}\n" for k, v in params.items())
    f = tmp_path / "s.toml"
    f.write_text(f'name = "s"\nduration_s = 0.5\n[controller]\nlaw = "{law}"\n'
                 + (f"[controller.params]\n{params_toml}" if params else ""))
    rc = main(["fly", str(f), "--plant", "truth", "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1 and expected in err[0], err
    assert not (tmp_path / "out").exists()  # refused before anything is written


def test_bad_law_flags_exit_2(tmp_path, capsys):
    for args, expected in ((["--law", "nope"], "controller.law: expected rh-lq, lqr"),
                           (["--linearization", "sometimes"], "invalid choice: 'sometimes'"),
                           (["--law", "lqr", "--linearization", "frozen"], "is a variant of the paper's law")):
        assert main(["fly", "alpha-pulse", "--plant", "truth", "--out", str(tmp_path / "o"), *args]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and expected in err[0], err


# ---- a law that misbehaves mid-run ends it as error, its rows kept

MISBEHAVING = """
import numpy as np
from aircraft.condition import SurfaceCommand
from controller.protocol import LawStep


class Law:
    def __init__(self, context, mode="raise"):
        self.mode = mode

    def reset(self, trim, pilot):
        self.trim = np.array(trim.surfaces_rad)

    def notify_failure(self, t_s, damage):
        pass

    def step(self, measured, pilot):
        if measured.t_s >= 0.3 - 1e-9:
            if self.mode == "raise":
                raise ZeroDivisionError("gain schedule empty")
            if self.mode == "nan":
                return SurfaceCommand(float("nan"), 0.0, 0.0)
            if self.mode == "shape":
                return np.zeros(2)
            if self.mode == "gains":
                return LawStep(command=SurfaceCommand(*self.trim))
        return self.trim.copy()  # 3 numbers are a command too

    def frozen_time_gains(self, measured, pilot):
        if self.mode == "gains" and measured.t_s >= 0.3 - 1e-9:
            return np.zeros((3, 7)), np.zeros((3, 3))
        return None


class RecedingHorizonController(Law):  # a user's class may take the paper's class's name
    pass
"""


@pytest.mark.parametrize("mode, expected", [
    ("raise", "crashed at t=0.30 s: ZeroDivisionError: gain schedule empty (in law python:test_laws_misbehaving:Law, "
              "step())"),
    ("nan", "returned a non-finite command (elevator, aileron, rudder) = (nan, 0.0, 0.0) rad at t=0.30 s"),
    ("shape", "returned a ndarray of shape (2,) at t=0.30 s; expected a LawStep, a SurfaceCommand or 3 numbers"),
    ("gains", "frozen_time_gains returned tuple at t=0.30 s, not FrozenTimeGains"),
])
def test_a_misbehaving_law_ends_the_run_as_error(tmp_path, monkeypatch, mode, expected):
    (tmp_path / "test_laws_misbehaving.py").write_text(MISBEHAVING)
    monkeypatch.chdir(tmp_path)
    s = _with(dataclasses.replace(scenario.resolve("alpha-pulse"), duration_s=1.0),
              law="python:test_laws_misbehaving:Law", params={"mode": mode})
    result = run_scenario(s, "truth", tmp_path / "run")
    assert result.status == "error" and expected in result.message, result.message
    h = metrics.read_history(tmp_path / "run")
    rows = 30  # the step at 0.30 s cut short (its analysis comes before its rows: harness.run) is in no table
    assert len(h) == rows and h.t_s.values[-1] == pytest.approx(0.01 * (rows - 1))  # every row before it kept
    info = json.loads((tmp_path / "run" / "run.json").read_text())
    assert info["status"] == "error" and "traceback" in info
    assert json.loads((tmp_path / "run" / "metrics.json").read_text())["status"] == "error"


def test_a_users_law_named_as_the_papers_is_still_checked(tmp_path, monkeypatch):
    (tmp_path / "test_laws_misbehaving.py").write_text(MISBEHAVING)
    monkeypatch.chdir(tmp_path)
    s = _with(dataclasses.replace(scenario.resolve("alpha-pulse"), duration_s=1.0),
              law="python:test_laws_misbehaving:RecedingHorizonController", params={"mode": "nan"})
    result = run_scenario(s, "truth", tmp_path / "run")
    assert result.status == "error" and "returned a non-finite command" in result.message, result.message


# ---- what the verdicts need of a law: the lists in harness.law_needs are the judging code's

def _judged_changes(rec_a, rec_b):
    a = {(c.group, c.claim_id): (c.verdict, repr(c.value)) for c in rec_a.claims + rec_a.criteria}
    b = {(c.group, c.claim_id): (c.verdict, repr(c.value)) for c in rec_b.claims + rec_b.criteria}
    return {k[1] for k in a if a[k] != b.get(k)}


def test_law_needs_lists_every_verdict_that_reads_the_laws_outputs():
    """Emptying modes.csv changes only FROZEN_TIME verdicts; emptying one of the law's history columns
    changes only the NEEDS_COLUMN verdicts that name it (and the roll target's, from p_prefilt, only
    when the scenario sets none): a criterion added on them without a line in harness.law_needs fails."""
    from harness import judging
    from harness.record import FrameTable
    for name in (ROLL, "alpha-pulse", "beta-pulse"):
        s = scenario.resolve(name)
        rec = fly_record(dataclasses.replace(s, duration_s=s.duration_s), "truth")
        base = judging.judge(rec)
        bare = dataclasses.replace(base)
        bare.modes = FrameTable(rec.modes.frame().iloc[:0])
        bare.info = {**rec.info, "law": {"name": "x", "frozen_time_analysis": True}}
        changed = _judged_changes(base, judging.judge(bare))
        assert changed <= law_needs.FROZEN_TIME, changed - law_needs.FROZEN_TIME
        for col in law_needs.LAW_COLUMNS:
            df = rec.history.frame().copy()
            df[col] = np.nan
            emptied = dataclasses.replace(base)
            emptied.modes = rec.modes
            emptied.history = FrameTable(df)
            changed = _judged_changes(base, judging.judge(emptied))
            needs = {k for k, c in law_needs.NEEDS_COLUMN.items() if c == col}
            assert changed <= needs, (name, col, changed - needs)
            assert all(c.verdict == "NOT EVALUATED" for c in emptied.claims + emptied.criteria if c.claim_id in needs
                       and c.claim_id in changed)


# ---- a law that gives no references is judged on the paper's command models, run by the harness

BARE = """
import numpy as np


class HoldTrim:
    def __init__(self, context):
        pass

    def reset(self, trim, pilot):
        self.trim = np.array(trim.surfaces_rad)

    def notify_failure(self, t_s, damage):
        pass

    def step(self, measured, pilot):
        return self.trim.copy()  # 3 numbers: no references, no diagnostics
"""


def test_a_law_without_references_is_judged_on_the_papers_command_models(tmp_path, monkeypatch):
    """The HQ columns of a law that gives none are the paper's prefilters of the pilot command
    (controller.prefilters.HandlingQualitiesModels), the very numbers the paper's law records for the
    same scenario; so the HQ-model verdicts are judged, and only the law's own (relaxed) references
    stay empty."""
    (tmp_path / "test_laws_bare.py").write_text(BARE)
    monkeypatch.chdir(tmp_path)
    s = dataclasses.replace(scenario.resolve("alpha-pulse"), duration_s=2.5)
    paper = fly_record(s, "truth")
    bare = fly_record(_with(s, law="python:test_laws_bare:HoldTrim"), "truth")
    assert bare.status == "completed" and bare.info["law"]["hq_models"] == "harness"
    assert "hq_models" not in paper.info["law"]
    hp, hb = paper.history.frame(), bare.history.frame()
    for col in ("p_prefilt_rad_s", "alpha_hq_deg", "beta_hq_deg"):
        assert np.array_equal(hp[col].values, hb[col].values), col
    assert hb.alpha_ref_deg.isna().all() and hb.p_ref_rad_s.isna().all()
    v = {c.claim_id: c for c in bare.claims + bare.criteria}
    assert v["alpha_tracks_hq_model"].verdict in ("PASS", "FAIL") and math.isfinite(v["alpha_tracks_hq_model"].value)
    assert v["alpha_tracking_rms"].verdict in ("PASS", "FAIL")
    lqr = fly_record(_with(s, law="lqr"), "truth")  # a law giving its own: recorded as the law's
    assert lqr.info["law"]["hq_models"] == "law"
