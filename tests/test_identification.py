"""On-line identification (controller.identification) and its guard (controller.model_guard)."""

import dataclasses
import math

import numpy as np
import pandas as pd
import pytest

from aircraft import reduced_model
from aircraft.damage import INTACT
from aircraft.truth_plant import TruthModelPlant
from controller.identification import DERIVATIVES, OnlineIdentifier
from controller.law import PilotCommand, RecedingHorizonController
from controller.lq import HorizonLQ
from controller.model_guard import IdentifiedModel
from controller.settings import ControllerSettings
from harness import metrics, scenario
from harness.cli import main
from harness.run import DT_S, controller_settings, run_scenario


def _fly(derivatives_for, trim, name, mode, until_s=None):
    """Fly a built-in on the truth model with an estimator watching; return (identifier, damage)."""
    s = scenario.resolve(name)
    plant = TruthModelPlant(derivatives_for)
    state = plant.reset(trim)
    ctl = RecedingHorizonController(dataclasses.replace(controller_settings(s), failure_knowledge=mode),
                                    derivatives_for)
    beta0 = state.beta_rad
    ctl.reset(state, PilotCommand(state.p_stab_rad_s, state.alpha_stab_rad, beta0))
    ident = OnlineIdentifier(derivatives_for(INTACT), DT_S)
    damage = INTACT
    for k in range(int(round((until_s or s.duration_s) / DT_S))):
        t = k * DT_S
        for f in s.failures:
            if abs(t - f.t_s) < 1e-9:
                plant.apply_failure(f.surface, f.fraction)
                damage = damage.with_surface(f.surface, f.fraction)
                ctl.notify_failure(t, damage)
        ident.observe(t, state.fast_state, state.theta_stab_rad, state.phi_stab_rad, state.surfaces_rad)
        step = ctl.step(state, PilotCommand(*s.pilot(t, beta0)))
        state = plant.step(step.command, DT_S)
    return ident, damage


# (scenario, {derivative: tolerance as a fraction of its intact value}) -- the failed surface's
# derivatives, 2.5 s after the failure at 1 s. Measured errors there (truth model, noise-free, % of the
# intact value): 50 % rudder c_n_dr -0.07, c_l_dr +0.5, c_y_dr +7.4, c_n_beta -0.04; whole rudder
# -0.00, -0.2, +1.8, +0.01; half elevator c_m_de -0.02, c_z_de +0.1. C_y_dr is the weakest (the rudder's
# side force is 2.7 % of the beta row's sideslip term at 1 deg per deg).
@pytest.mark.parametrize("name,checks", [
    ("vv-roll-rudder-failure-unknown", {"c_n_dr": 0.03, "c_l_dr": 0.03, "c_y_dr": 0.10, "c_n_beta": 0.03}),
    ("vv-roll-rudder-loss-unknown", {"c_n_dr": 0.03, "c_l_dr": 0.03, "c_y_dr": 0.10, "c_n_beta": 0.03}),
    ("alpha-pulse-elevator-failure", {"c_m_de": 0.03, "c_z_de": 0.03}),
])
def test_estimates_converge_to_the_damaged_set(derivatives_for, trim, name, checks):
    ident, damage = _fly(derivatives_for, trim, name, "never", until_s=3.5)
    truth, intact = derivatives_for(damage), derivatives_for(INTACT)
    est = ident.estimate()
    assert ident.resets >= 1  # the residual test saw the failure
    for k, frac in checks.items():
        err = abs(est.values[k] - getattr(truth, k))
        assert err < frac * abs(getattr(intact, k)), (k, est.values[k], getattr(truth, k))


def test_unexcited_derivatives_stay_at_the_prior(derivatives):
    """Data with the rudder at 0 throughout (aileron square wave through a 0.05-s actuator) carry no
    information on the rudder derivatives: after 60 s they are still the prior's and their sd never
    exceeds the prior's (no covariance wind-up), while the excited aileron power is learnt."""
    dead = dataclasses.replace(derivatives, c_n_dr=0.0, c_l_dr=0.0, c_y_dr=0.0)
    ident = OnlineIdentifier(derivatives, DT_S)
    x7, da = np.zeros(7), 0.0
    sd0 = ident.estimate().sd
    worst_ratio = 0.0

    def f(x, surfaces):
        return reduced_model.derivative7(dead, x, surfaces)

    for k in range(6000):
        t = k * DT_S
        surfaces = (0.0, da, 0.0)
        ident.observe(t, (x7[0], x7[1], x7[2], math.atan(x7[4]), math.atan(x7[3])), x7[5], x7[6], surfaces)
        sd = ident.estimate().sd
        worst_ratio = max(worst_ratio, max(sd[n] / sd0[n] for n in ("c_n_dr", "c_l_dr", "c_y_dr")))
        cmd = math.radians(1.0) * math.copysign(1.0, math.sin(2 * math.pi * t / 2.0))
        h = 0.001
        for _ in range(10):  # RK4 at 1 ms; the aileron actuator is exact (first order)
            da_end = cmd + (da - cmd) * math.exp(-h / 0.05)
            mid = (0.0, 0.5 * (da + da_end), 0.0)
            k1 = f(x7, (0.0, da, 0.0))
            k2 = f(x7 + 0.5 * h * k1, mid)
            k3 = f(x7 + 0.5 * h * k2, mid)
            k4 = f(x7 + h * k3, (0.0, da_end, 0.0))
            x7 = x7 + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
            da = da_end
    est = ident.estimate()
    for n in ("c_n_dr", "c_l_dr", "c_y_dr"):
        assert est.values[n] == pytest.approx(getattr(derivatives, n), rel=1e-6), n
    assert worst_ratio <= 1.0 + 1e-9
    assert est.values["c_l_da"] == pytest.approx(derivatives.c_l_da, rel=0.01)
    assert est.sd["c_l_da"] < 0.1 * sd0["c_l_da"]


def test_guard_rejects_a_sign_flip_and_a_destabilizing_set(derivatives, trim, derivatives_for):
    state = TruthModelPlant(derivatives_for).reset(trim)
    settings = ControllerSettings(failure_knowledge="identified")
    model = IdentifiedModel(derivatives, HorizonLQ(settings), settings)
    values = {n: getattr(derivatives, n) for n in DERIVATIVES}
    sd = {n: 0.01 * abs(v) + 1e-6 for n, v in values.items()}
    flipped = dict(values, c_n_dr=-values["c_n_dr"])  # rudder working backwards, asserted with confidence
    d = model.offer(flipped, sd, state, roll_stick=True)
    assert not d.accepted and d.reason.startswith("lateral: sign: c_n_dr")
    assert model.accepted_set.c_n_dr == derivatives.c_n_dr and model.n_rejected == 1
    assert model.n_accepted == 1  # the pitch channel, unchanged, went through
    weak = dict(values, c_n_dr=0.05 * values["c_n_dr"])  # right sign, but its law overdrives the rudder
    d = model.offer(weak, sd, state, roll_stick=True)
    assert not d.accepted and d.reason.startswith("lateral: closed loop")
    assert model.accepted_set.c_n_dr == derivatives.c_n_dr and model.n_rejected == 2
    dead = dict(values, c_n_dr=0.01, c_l_dr=-0.02, c_y_dr=0.0)  # wrong side of 0 within 3 sd: dead rudder, fed as 0
    d = model.offer(dead, dict(sd, c_n_dr=0.1, c_l_dr=0.1), state, roll_stick=True)
    assert d.accepted and set(d.projected) == {"c_n_dr", "c_l_dr"}
    assert model.accepted_set.c_n_dr == 0.0 and model.accepted_set.c_l_dr == 0.0


def test_guard_plausibility_box_is_wider_for_the_airframe_than_for_the_controls(derivatives):
    """The plausibility box: an airframe derivative within 5 prior sd of its intact value is offered (JSBSim's
    stiffer pitch: the filter's C_m_alpha at 3.3x the secant's), beyond it refused; a control power beyond
    4 prior sd refused (a failure removes effectiveness, it does not multiply it)."""
    from controller.settings import ControllerSettings as CS
    settings = CS(failure_knowledge="identified")
    model = IdentifiedModel(derivatives, HorizonLQ(settings), settings)
    values = {n: getattr(derivatives, n) for n in DERIVATIVES}
    sd = {n: 0.01 * abs(v) + 1e-6 for n, v in values.items()}
    cma, cmde = derivatives.c_m_alpha, derivatives.c_m_de
    cand, d = model.candidate(dict(values, c_m_alpha=3.3 * cma), sd, "pitch")   # 4.6 prior sd
    assert d.accepted and cand.c_m_alpha == 3.3 * cma
    cand, d = model.candidate(dict(values, c_m_alpha=3.6 * cma), sd, "pitch")   # 5.2 prior sd
    assert cand is None and d.reason.startswith("pitch: implausible: c_m_alpha") and "more than 5 prior sd" in d.reason
    cand, d = model.candidate(dict(values, c_m_de=3.2 * cmde), sd, "pitch")     # a control power at 4.4 prior sd
    assert cand is None and d.reason.startswith("pitch: implausible: c_m_de") and "more than 4 prior sd" in d.reason
    assert model.candidate(dict(values, c_m_de=2.9 * cmde), sd, "pitch")[1].accepted  # 3.8 prior sd


def test_identified_z_slope_turns_the_law_z_row_about_the_trim_or_the_zero_lift_angle(derivatives, trim,
                                                                                       derivatives_for):
    """Both estimators fit the Z row as c_z_alpha alpha + b_Z, alpha from the trim and b_Z held at the prior's
    intercept: an identified slope turns their row about alpha_stab = 0. z_row_pivot "trim": the law's row turns
    there too (its W/U rate at the trim state is the intact set's, in the design kernel's packed set as well);
    "zero_lift": DerivativeSet's own c_z_alpha (alpha - alpha0l_stab), which moves it by -dc_z_alpha alpha0l_stab
    at the trim. A bad value is refused."""
    from controller import design_kernel
    from controller.ident_settings import IdentificationSettings
    state = TruthModelPlant(derivatives_for).reset(trim)
    settings = ControllerSettings(failure_knowledge="identified")
    values = {n: getattr(derivatives, n) for n in DERIVATIVES}
    sd = {n: 0.01 * abs(v) + 1e-6 for n, v in values.items()}
    dz = -0.2 * derivatives.c_z_alpha  # the JSBSim half elevator's filter: -0.93 against the intact -1.13
    x, th, ph, u = state.fast_state, state.theta_stab_rad, state.phi_stab_rad, state.surfaces_rad
    alpha6 = (x[0], x[1], x[2], x[3] + math.radians(6.0), x[4])
    assert x[3] == pytest.approx(0.0, abs=1e-12)  # the trim is alpha_stab = 0
    w_dot = {}
    for pivot in ("trim", "zero_lift"):
        model = IdentifiedModel(derivatives, HorizonLQ(settings), settings, IdentificationSettings(z_row_pivot=pivot))
        assert model.offer(dict(values, c_z_alpha=values["c_z_alpha"] + dz), sd, state, False, ("pitch",)).accepted
        law_set = model.accepted_set
        assert law_set.c_z_alpha == values["c_z_alpha"] + dz
        w_dot[pivot] = [reduced_model.fast_dynamics(law_set, xx, th, ph, u)[3]
                        - reduced_model.fast_dynamics(derivatives, xx, th, ph, u)[3] for xx in (x, alpha6)]
        packed = design_kernel.pack(law_set)[design_kernel.Z_INTERCEPT]
        assert packed == law_set.z_intercept_1_s
    assert derivatives.alpha0l_stab_rad < -0.05  # the zero-lift angle is well away from the trim
    assert w_dot["trim"][0] == 0.0
    assert w_dot["trim"][1] == pytest.approx(dz * math.radians(6.0), rel=1e-9)
    assert w_dot["zero_lift"][0] == pytest.approx(-dz * derivatives.alpha0l_stab_rad, rel=1e-9)
    assert w_dot["zero_lift"][1] == pytest.approx(dz * (math.radians(6.0) - derivatives.alpha0l_stab_rad), rel=1e-9)
    with pytest.raises(ValueError, match="z_row_pivot must be one of trim, zero_lift, got 'alpha0'"):
        IdentificationSettings(z_row_pivot="alpha0")
    # the default: "trim" with the filter error; the least squares, the baseline, kept as it was measured
    assert IdentificationSettings().z_row_pivot == "trim"
    assert IdentificationSettings(estimator="least_squares").z_row_pivot == "zero_lift"
    assert IdentificationSettings(estimator="least_squares", z_row_pivot="trim").z_row_pivot == "trim"


def test_identified_mode_round_trips_and_bad_mode_is_rejected(tmp_path, capsys):
    s = scenario.resolve("vv-roll-rudder-loss-unknown")
    raw = scenario.to_raw(s)
    raw["controller"]["failure_knowledge"] = "identified"
    again = scenario.from_dict(raw)
    assert again.controller.failure_knowledge == "identified"
    assert scenario.from_dict(scenario.to_raw(again)).controller == again.controller
    raw["controller"]["failure_knowledge"] = "oracle"
    with pytest.raises(scenario.ScenarioError, match="controller.failure_knowledge: expected one of .*identified"):
        scenario.from_dict(raw, "x.toml")
    rc = main(["fly", "alpha-pulse", "--failure-knowledge", "guessed", "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err
    assert rc == 2 and len(err.strip().splitlines()) == 1 and "identified" in err


_LOSS = {}


def _loss_run(plant, tmp_path_factory):
    if plant not in _LOSS:
        s = scenario.resolve("vv-roll-rudder-loss-identified")
        out = tmp_path_factory.mktemp(f"loss-identified-{plant}")
        _LOSS[plant] = (run_scenario(s, plant, out), out)
    return _LOSS[plant]


PLANTS = ["truth", pytest.param("jsbsim", marks=pytest.mark.slow)]


@pytest.mark.parametrize("plant", PLANTS)
def test_total_rudder_loss_identified_roll_claims_and_aircraft_modes(plant, tmp_path_factory):
    """Whole rudder lost, untold, identified: every paper roll claim passes and every closed-loop mode
    that moves the aircraft is stable; the identified rudder power is ~0 from 2 s on."""
    result, out = _loss_run(plant, tmp_path_factory)
    assert result.status == "completed"
    paper = [c for c in result.claims if c.figure != "analysis"]
    assert paper and all(c.passed for c in paper), [(c.claim_id, c.value) for c in paper if not c.passed]
    modes = metrics.read_modes(out)
    assert float(modes.max_real_aircraft_s_1_s.max()) < 0.0
    ident = pd.read_csv(out / "identification.csv")
    late = ident[ident.t_s >= 2.0]
    assert float(late.c_n_dr_used.abs().max()) < 0.05 * 3.381  # 5 % of the intact rudder power


@pytest.mark.parametrize("plant", PLANTS)
@pytest.mark.xfail(strict=True, reason=(
    "a dead rudder leaves a pole at lambda = 1 (s = 0 to 1e-12) whatever the controller knows: the rudder held "
    "where it is and the beta integrator that only the rudder could act on; measured max Re(s): switch 0.0000, "
    "never 0.0000, identified 0.0000 1/s on the truth model, the eigenvectors have no (P, Q, R, alpha, beta) part"))
def test_total_rudder_loss_identified_full_spectrum_stable(plant, tmp_path_factory):
    result, out = _loss_run(plant, tmp_path_factory)
    assert float(metrics.read_modes(out).max_real_s_1_s.max()) < 0.0


def test_report_section_times_the_convergence(tmp_path_factory):
    from reports.build import load_run
    from reports.identification import identification_section
    _, out = _loss_run("truth", tmp_path_factory)
    run = dict(load_run(out), label="loss+identified", case_index=0)
    sec = identification_section([run])
    table = next(b for b in sec.blocks if hasattr(b, "header"))
    by_name = {row[2]: row for row in table.rows}
    header = table.header
    conv = float(by_name["C_n_dr (1/s²/rad)"][header.index("law's value within 10 % after (s)")].text)
    assert 0.0 < conv < 1.0  # the law's rudder power is within 10 % of the intact value of 0 within 1 s
    est_conv = by_name["C_n_dr (1/s²/rad)"][header.index("estimate within 10 % after (s)")].text
    assert est_conv == "—" or float(est_conv) >= 0.0
    assert any(type(b).__name__ == "Figure" for b in sec.blocks)


def test_convergence_time_is_the_definition_on_edge_cases():
    """convergence_time_s (on the columns' arrays) against its definition written on the table's rows: settles,
    never settles (NaN: outside at the end, a NaN value), settled from the onset, no row after the onset; both
    the law's value and the estimate. (A guard of the definition through the arrays rewrite: it held before too.)"""
    from reports.identification import convergence_time_s

    def by_rows(ident, name, t_fail, column=None):
        intact = abs(float(ident[f"{name}_true"].iloc[0]))
        after = ident[ident.t_s >= t_fail - 1e-9]
        if after.empty:
            return float("nan")
        ok = (after[column or f"{name}_used"] - after[f"{name}_true"]).abs().values <= 0.1 * intact
        if not ok[-1]:
            return float("nan")
        bad = np.flatnonzero(~ok)
        return float(after.t_s.values[0 if bad.size == 0 else bad[-1] + 1] - t_fail)

    t = np.round(np.arange(0.0, 3.0, 0.01), 2)
    true = np.where(t < 1.0, -2.0, -0.5)
    cases = {"settles": -0.5 + 0.8 * np.exp(-(t - 1.0).clip(0) / 0.3) * (t >= 1.0) + (t < 1.0) * -1.5,
             "outside at the end": np.where(t < 2.9, -0.5, -0.1), "from the onset": true.copy(),
             "a NaN at the end": np.where(t < 2.99, -0.5, np.nan)}
    rng = np.random.default_rng(3)
    table = pd.DataFrame({"t_s": t, "c_n_dr_true": true, **{f"extra_{i}": rng.normal(size=t.size) for i in range(20)}})
    for label, used in cases.items():
        ident = table.assign(c_n_dr_used=used, c_n_dr=used[::-1].copy())
        for t_fail in (1.0, 0.37, 5.0):
            for column in (None, "c_n_dr"):
                got = convergence_time_s(ident, "c_n_dr", t_fail, column=column)
                want = by_rows(ident, "c_n_dr", t_fail, column)
                assert (math.isnan(got) and math.isnan(want)) or got == want, (label, t_fail, column, got, want)
    assert not math.isnan(convergence_time_s(table.assign(c_n_dr_used=cases["settles"]), "c_n_dr", 1.0))
    assert math.isnan(convergence_time_s(table.assign(c_n_dr_used=cases["outside at the end"]), "c_n_dr", 1.0))


def test_the_section_reads_each_identification_table_once_and_is_the_same(tmp_path_factory, monkeypatch):
    import pandas as pd
    from reports import identification
    from reports.build import load_run
    from reports.render import render_html
    from reports.document import Document
    _, out = _loss_run("truth", tmp_path_factory)
    run = dict(load_run(out), label="loss+identified", case_index=0)
    reads = []
    real = pd.read_csv
    monkeypatch.setattr(identification.pd, "read_csv", lambda *a, **k: (reads.append(a[0]), real(*a, **k))[1])
    once = render_html(Document("T", [], [], [identification.identification_section([run])], "G"))
    assert len(reads) == 1 and identification._READ is None  # one file, read once; the memo gone after
    monkeypatch.setattr(identification, "_READ", None)
    each = identification._identification_section([run])  # every call reads the file again
    assert len(reads) > 3 and render_html(Document("T", [], [], [each], "G")) == once


def test_the_estimate_figures_are_drawn_on_one_reused_figure_with_a_new_figures_pixels(tmp_path_factory):
    import base64
    import io

    from PIL import Image

    from reports import identification, plots
    _, out = _loss_run("truth", tmp_path_factory)
    ident = pd.read_csv(out / "identification.csv")
    names = identification.FAILED_DERIVATIVES["rudder"]
    other = ident.assign(**{n: ident[n] * 0.5 for n in names})

    def pixels(figure):
        return np.asarray(Image.open(io.BytesIO(base64.b64decode(figure.png_b64))).convert("RGB")).astype(int)
    plots._REUSED.clear()
    identification._estimate_figure([("truth", ident, 2.0), ("JSBSim", other, 2.0)], names, "first")
    assert ("identification", len(names), 2) in plots._REUSED  # kept for the next run's figure
    reused = pixels(identification._estimate_figure([("truth", other, 2.5), ("JSBSim", ident, 2.5)], names, "second"))
    plots._REUSED.clear()
    fresh = pixels(identification._estimate_figure([("truth", other, 2.5), ("JSBSim", ident, 2.5)], names, "second"))
    assert reused.shape == fresh.shape and int(np.abs(reused - fresh).max()) == 0


def test_a_labels_plants_are_one_figure_side_by_side(tmp_path_factory):
    """A configuration identified on both plants: one figure, a column per plant in the report's plant order (the pair
    was a figure each), a row per derivative with the plants' y range shared, one legend naming each kind of line."""
    from reports import identification, plots
    from reports.build import load_run
    from reports.document import Figure
    _, out = _loss_run("truth", tmp_path_factory)
    base = dict(load_run(out), label="loss+identified", case_index=0)
    plots._REUSED.clear()
    sec = identification.identification_section([dict(base, plant="jsbsim"), base])
    figs = [b for b in sec.blocks if isinstance(b, Figure)]
    assert len(figs) == 1 and "truth and JSBSim side by side" in figs[0].caption
    names = identification.FAILED_DERIVATIVES["rudder"]
    fig = plots._REUSED[("identification", len(names), 2)][0]
    assert [ax.get_title() for ax in fig.axes[:2]] == ["truth", "JSBSim"]
    assert len(fig.legends) == 1 and not any(ax.get_legend() for ax in fig.axes)
    assert {"estimate ± 2 sd", "estimate", "used by the law", "plant (truth)"} <= \
        {t.get_text() for t in fig.legends[0].get_texts()}
    for r in range(len(names)):
        assert fig.axes[2 * r].get_ylim() == fig.axes[2 * r + 1].get_ylim()
        assert len(fig.axes[2 * r].lines) == len(fig.axes[2 * r + 1].lines) == 4  # estimate, used, plant, onset


def test_projection_to_zero_is_flagged_in_the_data(tmp_path_factory):
    """identification.csv says, per derivative and row, when the law's value is the guard's projection to 0
    (not an estimate): flagged exactly where the law's value is 0 while the estimate is not, with the estimate
    on the wrong side of zero (a dead surface); and the excitation columns are fractions / bits >= 0."""
    _, out = _loss_run("truth", tmp_path_factory)
    ident = pd.read_csv(out / "identification.csv")
    flagged_any = False
    for name in DERIVATIVES:
        flag = ident[f"{name}_projected"].astype(int)
        assert set(flag.unique()) <= {0, 1}, name
        used, est, intact = ident[f"{name}_used"], ident[name], float(ident[f"{name}_true"].iloc[0])
        snapped = (used == 0.0) & (est != 0.0)
        assert (flag[snapped] == 1).all(), name            # every snap to 0 is flagged ...
        assert (used[flag == 1] == 0.0).all(), name        # ... and a flag is always a 0 in use
        excited = ident[f"{name}_excited"]
        assert ((excited >= 0.0) & (excited <= 1.0)).all(), name
        flagged_any |= bool(flag.any())
        if flag.any():
            # the estimate when the guard last accepted the projected set was on the wrong side of zero
            accepted = ident[(ident.guard == "accepted") & (flag == 1)]
            assert (accepted[name] * intact <= 0.0).all(), name
    assert flagged_any  # the whole-rudder loss does exercise the projection (C_n_dr, C_l_dr, ...)
    assert int(ident.projected.iloc[-1]) == int(sum(ident[f"{n}_projected"].iloc[-1] for n in DERIVATIVES))
    for row in ("P", "R", "Y", "Q", "Z"):
        bits = ident[f"info_{row}_bits"]
        assert (bits >= 0.0).all() and float(bits.iloc[-1]) > 0.0, row
    # the roll and the rudder failure excite the yaw row: its derivatives are learnt (> 1 bit)
    assert float(ident.info_R_bits.iloc[-1]) > 1.0


NOISE = {"sensors": {"p_rad_s": {"noise_sigma": 0.0005}, "q_rad_s": {"noise_sigma": 0.0005},
                     "r_rad_s": {"noise_sigma": 0.0005}, "alpha_deg": {"noise_sigma": 0.02},
                     "beta_deg": {"noise_sigma": 0.02}, "theta_deg": {"noise_sigma": 0.05},
                     "phi_deg": {"noise_sigma": 0.05}, "de_deg": {"noise_sigma": 0.02},
                     "da_deg": {"noise_sigma": 0.02}, "dr_deg": {"noise_sigma": 0.02}},
         "atmosphere": {"turbulence": "milspec", "severity": "light"}}


def test_noise_and_turbulence_50_percent_rudder_identified(tmp_path):
    """Sensor noise + light turbulence (README: robustness): the law's C_n_dr reaches 10 % of the intact
    value around the damaged one (measured 2.0 s after the failure), never changes sign, and every
    derivative the law used stayed inside the guard's plausibility box."""
    raw = scenario.to_raw(scenario.resolve("vv-roll-rudder-failure-identified"))
    raw.update(NOISE)
    result = run_scenario(scenario.from_dict(raw), "truth", tmp_path)
    assert result.status == "completed"
    ident = pd.read_csv(tmp_path / "identification.csv")
    intact, damaged = float(ident.c_n_dr_true.iloc[0]), float(ident.c_n_dr_true.iloc[-1])
    assert float(ident.c_n_dr_used.max()) <= 0.0
    assert abs(float(ident.c_n_dr_used.iloc[-1]) - damaged) < 0.1 * abs(intact)
    for name in DERIVATIVES:
        v0 = float(ident[f"{name}_true"].iloc[0])
        bound = 4.0 * max(0.5 * abs(v0), 0.02)
        assert float((ident[f"{name}_used"] - v0).abs().max()) <= bound + 1e-12, name


def test_report_compares_knowledge_modes_side_by_side(tmp_path_factory, tmp_path):
    from reports.build import load_run
    from reports.identification import identification_section
    _, out = _loss_run("truth", tmp_path_factory)
    never = run_scenario(scenario.resolve("vv-roll-rudder-loss-unknown"), "truth", tmp_path)
    assert never.status == "completed"
    runs = [dict(load_run(p), label=lab, case_index=i) for i, (p, lab) in enumerate([(out, "identified"),
                                                                                     (tmp_path, "never")])]
    table = [b for b in identification_section(runs).blocks if hasattr(b, "header")][-1]
    assert "general criteria" in table.header
    assert sorted(row[2] for row in table.rows) == ["identified", "never"]


def test_estimator_key_and_flag_round_trip_and_bad_values_are_refused(tmp_path, capsys):
    """[controller] estimator selects the on-line estimator (default filter_error); a bad value is one line
    naming the key; --estimator on the command line likewise (exit 2)."""
    s = scenario.resolve("vv-roll-rudder-loss-identified")
    assert s.controller.estimator == "filter_error"
    raw = scenario.to_raw(s)
    raw["controller"]["estimator"] = "least_squares"
    again = scenario.from_dict(raw)
    assert again.controller.estimator == "least_squares"
    assert scenario.from_dict(scenario.to_raw(again)).controller == again.controller
    assert controller_settings(again).estimator == "least_squares"
    raw["controller"]["estimator"] = "kalman"
    with pytest.raises(scenario.ScenarioError, match="controller.estimator: expected one of filter_error, least_squares"):
        scenario.from_dict(raw, "x.toml")
    with pytest.raises(ValueError, match="estimator"):
        ControllerSettings(estimator="kalman")
    rc = main(["fly", "alpha-pulse", "--estimator", "kalman", "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err
    assert rc == 2 and len(err.strip().splitlines()) == 1 and "--estimator" in err
