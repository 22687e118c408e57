"""The filter-error estimator (controller.ident_ekf): its compiled kernel against the numpy reference, and
its consistency in turbulence and sensor noise on a synthetic system with known derivatives, against the
equation-error least squares (controller.identification), which is biased there."""

import functools
import math

import numpy as np
import pytest

from aircraft.atmosphere import AtmosphereSettings
from aircraft.condition import FlightCondition, SurfaceCommand
from aircraft.damage import INTACT
from aircraft.extraction import extract
from aircraft.sensors import ChannelSensor, SensorModel, SensorSettings
from aircraft.trim import trim_level_turn
from aircraft.truth_plant import TruthModelPlant
from controller.ident_ekf import FilterErrorIdentifier, gust_model
from controller.ident_settings import IdentificationSettings
from controller.model_guard import make_estimator

DT_S = 0.01
#: the issue's sensor noise (sd per sample: rad/s, deg)
SENSORS = SensorSettings(channels=tuple(sorted({
    "p_rad_s": ChannelSensor(0.0005), "q_rad_s": ChannelSensor(0.0005), "r_rad_s": ChannelSensor(0.0005),
    "alpha_deg": ChannelSensor(0.02), "beta_deg": ChannelSensor(0.02), "theta_deg": ChannelSensor(0.05),
    "phi_deg": ChannelSensor(0.05), "de_deg": ChannelSensor(0.02), "da_deg": ChannelSensor(0.02),
    "dr_deg": ChannelSensor(0.02)}.items())))


def test_kernel_equals_the_numpy_reference(derivatives):
    """One predict/update step and one forgetting step of each channel: compiled == numpy to rounding."""
    est = FilterErrorIdentifier(derivatives, DT_S, IdentificationSettings())
    rng = np.random.default_rng(3)
    for flt in est.filters.values():
        m = len(flt.meas_sd)
        flt.start(rng.normal(0.0, 0.01, m))
        flt.x[:flt.n_x] += rng.normal(0.0, 0.005, flt.n_x)
        flt.x[flt.n_x:] *= 1.0 + 0.2 * rng.normal(size=flt.x.size - flt.n_x)
        a = rng.normal(size=(flt.n, flt.n))
        flt.cov = flt.cov + 1e-4 * (a @ a.T) / flt.n
        flt.gust_scale = 0.7
        u0, u1, z = tuple(rng.normal(0.0, 0.1, 5)), tuple(rng.normal(0.0, 0.1, 5)), rng.normal(0.0, 0.01, m)
        x0, p0 = flt.x.copy(), flt.cov.copy()
        nu = flt.step(u0, u1, z)
        x1, p1 = flt.x.copy(), flt.cov.copy()
        flt.x, flt.cov = x0.copy(), p0.copy()
        nu_ref = flt.step_reference(u0, u1, z)
        np.testing.assert_allclose(x1, flt.x, rtol=1e-11, atol=1e-14)
        np.testing.assert_allclose(p1, flt.cov, rtol=1e-9, atol=1e-12 * np.abs(p1).max())
        np.testing.assert_allclose(nu, nu_ref, rtol=1e-9, atol=1e-12)
        flt.forget()
        x2, p2 = flt.x.copy(), flt.cov.copy()
        flt.x, flt.cov = x1.copy(), p1.copy()
        flt.forget_reference()
        np.testing.assert_allclose(x2, flt.x, rtol=1e-10, atol=1e-12)
        np.testing.assert_allclose(p2, flt.cov, rtol=1e-9, atol=1e-12 * np.abs(p2).max())


def test_estimate_snapshot_is_the_filters_moments(derivatives):
    """estimate() (gathered by index for speed) holds exactly each parameter's filter mean, the square root of
    its variance, and controller.ident_settings.excitation_from_cov's excitation and information per row,
    computed from the channels' covariances directly (after random updates, so every block is full)."""
    from controller.ident_settings import CHANNEL_ROWS, ROWS, excitation_from_cov
    est = FilterErrorIdentifier(derivatives, DT_S, IdentificationSettings())
    rng = np.random.default_rng(5)
    for flt in est.filters.values():
        flt.start(rng.normal(0.0, 0.01, len(flt.meas_sd)))
        a = rng.normal(size=(flt.n, flt.n))
        flt.cov = np.ascontiguousarray(0.5 * flt.cov + 1e-3 * (a @ a.T) / flt.n * np.outer(np.sqrt(np.diag(flt.cov)),
                                                                                           np.sqrt(np.diag(flt.cov))))
        flt.x = flt.x + 0.1 * rng.normal(size=flt.n) * np.abs(flt.x)
    got = est.estimate()
    covs = {}
    for ch, rows in CHANNEL_ROWS.items():
        flt, k = est.filters[ch], est.filters[ch].n_x
        for row in rows:
            n = len(ROWS[row])
            covs[row] = flt.cov[k:k + n, k:k + n]
            for j, name in enumerate(ROWS[row]):
                assert got.values[name] == flt.x[k + j]
                assert got.sd[name] == math.sqrt(max(flt.cov[k + j, k + j], 0.0))
            k += n
    excited, bits = excitation_from_cov(covs, est.prior_var_rows)
    assert got.excited == excited
    assert got.info_bits == pytest.approx(bits, rel=1e-12) and all(b > 0.1 for b in bits.values())


def test_jacobian_is_the_model_derivative(derivatives):
    """f_jac's analytic Jacobian against central differences of its own x_dot (both channels)."""
    est = FilterErrorIdentifier(derivatives, DT_S, IdentificationSettings())
    rng = np.random.default_rng(1)
    for flt in est.filters.values():
        x = np.concatenate([rng.normal(0.0, 0.1, flt.n_x), flt.theta0 * (1 + 0.3 * rng.normal(size=flt.theta0.size))])
        u = tuple(rng.normal(0.0, 0.1, 5))
        _, jac = flt.f_jac(x, u, True)
        num = np.zeros_like(jac)
        for j in range(flt.n):
            h = 1e-6 * max(1.0, abs(x[j]))
            xp, xm = x.copy(), x.copy()
            xp[j] += h
            xm[j] -= h
            num[:, j] = (flt.f_jac(xp, u, False)[0] - flt.f_jac(xm, u, False)[0]) / (2 * h)
        np.testing.assert_allclose(jac, num, atol=1e-8)


def test_gust_model_matches_the_plants_dryden_parameters():
    """The filter's gust intensities and time constants are the MIL-F-8785C ones the plants fly
    (aircraft.atmosphere.dryden_parameters), at 10,000 ft light (sigma 6 ft/s), U = 754 ft/s."""
    from aircraft.atmosphere import dryden_parameters
    p = dryden_parameters(10000.0, 3, 0.0, 754.0, 0.0025)
    g = gust_model(p["sig_w"], p["L_w"], p["b"], 754.0)
    assert g["angle_sd"] == pytest.approx(p["sig_w"] / 754.0)
    assert g["tau_v"] == pytest.approx(p["tau_w"] / 2.0)  # the first-order filter's (1 - 2T/tau) pole
    assert g["p_sd"] == pytest.approx(p["sig_p"]) and g["tau_p"] == pytest.approx(p["tau_p"])
    assert g["tau_c"] == pytest.approx(0.5 * (p["tau_q"] + p["tau_r"]))


@functools.lru_cache(maxsize=None)
def level_flight():
    """(trim, derivatives_for) of wings-level flight at the paper's 10,000 ft, M 0.7: the heading stays
    constant, so the plants' turbulence, resolved in fixed NED axes, is the frozen field the filter models
    (in the 72-deg turn the heading sweeps 0.13 rad/s and the NED rate gusts mix: controller.ident_ekf)."""
    trim = trim_level_turn(FlightCondition(bank_deg=0.0))
    return trim, functools.lru_cache(maxsize=None)(lambda state: extract(trim, state))


def _fly_synthetic(derivatives_for, trim, seed: int, duration_s: float, estimators: dict, failure=None):
    """The truth model (known derivatives: the intact set), MIL-F-8785C light turbulence, the issue's sensor
    noise, a stabilizing feedback on the *measured* state plus a random binary excitation on every surface
    (0.5-s cells, +-1 deg): the law's closed loop in miniature. Every estimator sees the measured state.
    failure: (t_s, surface, fraction remaining) applied to the plant (never told to the estimators)."""
    plant = TruthModelPlant(derivatives_for)
    plant.set_atmosphere(AtmosphereSettings("milspec", 3), seed)
    state = plant.reset(trim)
    sensors = SensorModel(SENSORS, DT_S, seed)
    sensors.reset(state)
    rng = np.random.default_rng(1000 + seed)
    trim_surf = np.array(state.surfaces_rad)
    phi0, theta0, beta0 = state.phi_stab_rad, state.theta_stab_rad, state.beta_rad
    cells = rng.choice([-1.0, 1.0], size=(int(duration_s / 0.5) + 1, 3)) * math.radians(1.0)
    for k in range(int(round(duration_s / DT_S))):
        t = k * DT_S
        if failure is not None and abs(t - failure[0]) < 1e-9:
            plant.apply_failure(failure[1], failure[2])
        m = sensors.measure(state)
        x_fast = m.fast_state
        for est in estimators.values():
            est.observe(t, x_fast, m.theta_stab_rad, m.phi_stab_rad, m.surfaces_rad)
        p, q, r, alpha, beta = x_fast
        # signs: c_m_de < 0, c_l_da > 0, c_n_dr < 0 (a positive deflection pitches down, rolls right, yaws left)
        de = 0.3 * (m.theta_stab_rad - theta0) + 0.2 * q + 0.5 * alpha
        da = -0.15 * (m.phi_stab_rad - phi0) - 0.05 * p
        dr = -0.5 * (beta - beta0) + 0.3 * r
        cmd = trim_surf + np.array([de, da, dr]) + cells[int(t / 0.5)]
        state = plant.step(SurfaceCommand(*cmd), DT_S)


#: every derivative the bias test measures; the filter error's must be within 3 standard errors of the truth
#: on the first seven (the yaw row, the pitch and the surfaces' powers the failures change)
BIAS_NAMES = ("c_n_beta", "c_n_r", "c_n_dr", "c_l_dr", "c_m_q", "c_m_de", "c_y_beta",
              "c_l_p", "c_l_beta", "c_l_da", "c_m_alpha", "c_z_alpha")


def test_filter_error_unbiased_in_turbulence_where_least_squares_is_not():
    """Synthetic system with known derivatives (the truth model, wings level at 10,000 ft, M 0.7), light
    MIL-F-8785C turbulence (process noise) and the issue's sensor noise, closed loop: 8 seeds of 20 s. The
    least squares' C_n_beta is biased by more than 4 standard errors of the seed mean (measured -0.47,
    z = -6.3; C_y_beta +0.12, z = +3.1); the filter error's estimates of the yaw row and the control powers
    are within 3 (measured |z| <= 1.8), and its rms error is below the least squares' on every derivative
    measured (e.g. C_n_r 0.023 against 0.19, C_n_dr 0.031 against 0.19). Measured z of the others (filter
    error): C_l_p -1.6, C_l_beta -1.2, C_l_da +3.0 (+1.05 on 18.6, 6 %), C_m_alpha -1.9, C_z_alpha -2.1."""
    trim, derivatives_for = level_flight()
    truth = derivatives_for(INTACT)
    errors = {"least_squares": [], "filter_error": []}
    for seed in range(8):
        ests = {kind: make_estimator(truth, DT_S, IdentificationSettings(estimator=kind)) for kind in errors}
        _fly_synthetic(derivatives_for, trim, seed, 20.0, ests)
        for kind, est in ests.items():
            v = est.estimate().values
            errors[kind].append([v[n] - getattr(truth, n) for n in BIAS_NAMES])
        assert ests["filter_error"].resets == 0, seed  # no failure, no false alarm of its change detector
    z, rms = {}, {}
    for kind, e in errors.items():
        e = np.array(e)
        z[kind] = e.mean(axis=0) / (e.std(axis=0, ddof=1) / math.sqrt(len(e)))
        rms[kind] = np.sqrt((e ** 2).mean(axis=0))
    report = {kind: {n: (round(float(zz), 1), round(float(r), 3)) for n, zz, r in zip(BIAS_NAMES, z[kind], rms[kind])}
              for kind in z}
    assert z["least_squares"][0] < -4.0, report                      # least squares: C_n_beta biased
    assert np.all(np.abs(z["filter_error"][:7]) < 3.0), report       # filter error: unbiased there
    assert np.all(rms["filter_error"] < rms["least_squares"]), report


def test_filter_error_detects_and_identifies_a_dead_rudder_in_turbulence():
    """The same synthetic loop, the rudder lost at 10 s (never told): the filter error's change detector fires
    within 0.3 s and its own C_n_dr estimate is within 10 % of the intact value around 0 within 1.5 s and
    stays there (4 seeds); the surface's shared prior takes C_l_dr with it."""
    trim, derivatives_for = level_flight()
    intact = derivatives_for(INTACT)
    for seed in range(4):
        est = make_estimator(intact, DT_S, IdentificationSettings(estimator="filter_error"))
        log = []

        class Spy:
            def observe(self, t, *a):
                est.observe(t, *a)
                if t >= 10.0 and int(round(t * 100)) % 10 == 0:
                    log.append((t, est.estimate().values["c_n_dr"], est.estimate().values["c_l_dr"]))

        _fly_synthetic(derivatives_for, trim, seed, 14.0, {"e": Spy()}, failure=(10.0, "rudder", 0.0))
        fired = [t for t, ch in est.reset_times_s if ch == "lateral"]
        assert fired and 10.0 <= fired[0] <= 10.3, (seed, est.reset_times_s)
        tol = 0.1 * abs(intact.c_n_dr)
        assert all(abs(c_n) <= tol for t, c_n, _ in log if t >= 11.5), (seed, log)
        assert abs(log[-1][2]) < 0.25 * abs(intact.c_l_dr), (seed, log[-1])


def test_study_tables_compare_against_never_and_the_oracle_and_name_the_lost_claims():
    """reports.ident_study: a seed where identified passes fewer claims than never but as many as the oracle
    (switch) counts as below never and not below min(never, switch); the lost claim is named with its value,
    never's and the oracle's (with the oracle's FAIL)."""
    from reports import ident_study as tables

    def row(mode, seed, rates_ok, coupling_ok, rate, coupling):
        return {"surface": "elevator", "fraction": 0.5, "noise": "light", "plant": "truth", "seed": seed, "mode": mode,
                "claims": int(rates_ok) + int(coupling_ok), "damping": 0.29,
                "passed": {"surface_rates_limited": rates_ok, "no_roll_coupling": coupling_ok},
                "values": {"surface_rates_limited": rate, "no_roll_coupling": coupling}}
    rows = [row("never", 0, True, True, 1.01, 0.03), row("switch", 0, False, True, 9.6, 0.04),
            row("identified (filter_error)", 0, False, True, 9.1, 0.04),
            row("never", 1, True, True, 1.01, 0.03), row("switch", 1, True, True, 1.02, 0.04),
            row("identified (filter_error)", 1, True, False, 1.02, 0.055)]
    line = next(ln for ln in tables.against_never(rows).splitlines() if "filter_error" in ln)
    cells = [c.strip() for c in line.strip("|").split("|")]
    assert cells[4:7] == ["0/2", "1/2", "2/2"] and cells[7] == "-1 -1" and cells[8] == "+0 -1"
    lost = tables.worse_than_never(rows).splitlines()[3:]
    assert len(lost) == 2
    assert "surface_rates_limited 9.1 (1.01; 9.6 FAIL)" in lost[0] and "| 1 / 2 / 1 |" in lost[0]
    assert "no_roll_coupling 0.055 (0.03; 0.04)" in lost[1] and "| 1 / 2 / 2 |" in lost[1]


def test_study_alpha_parts_split_the_claims_error_into_the_lps_relaxation_and_the_lqs_tracking():
    """reports.ident_study.alpha_parts: alpha_tracks_hq_model's RMS over every row, and per window the error, the LP's
    part (alpha_ref - alpha_HQ) and the LQ's (alpha - alpha_ref), with the steps at the elevator's rate bound."""
    import pandas as pd

    from reports import ident_study as tables
    t = np.round(np.arange(400) * 0.01, 2)
    ref = np.where((t >= 2.0) & (t < 2.5), 1.0, 0.0)  # the LP holds alpha's reference 1 deg up over 2.0-2.5 s
    alpha = ref + np.where((t >= 1.0) & (t < 1.5), 0.5, 0.0)  # and the LQ lags it 0.5 deg over 1.0-1.5 s
    rate = np.where((t >= 2.0) & (t < 2.1), -1.0, 0.2)
    h = pd.DataFrame({"t_s": t, "alpha_stab_deg": alpha, "alpha_hq_deg": 0.0 * t, "alpha_ref_deg": ref,
                      "de_rate_rad_s": rate})
    got = tables.alpha_parts(h)
    assert got["rms_deg"] == pytest.approx(math.sqrt((50 * 0.25 + 50 * 1.0) / 400))
    w = {x["t0_s"]: x for x in got["windows"]}
    assert (w[1.0]["err_deg"], w[1.0]["lp_deg"], w[1.0]["lq_deg"]) == pytest.approx((0.5, 0.0, 0.5))
    assert (w[2.0]["err_deg"], w[2.0]["lp_deg"], w[2.0]["lq_deg"]) == pytest.approx((1.0, 1.0, 0.0))
    assert w[2.0]["at_rate_bound"] == 10 and w[2.0]["steps"] == 50 and w[3.0]["steps"] == 100
    assert w[0.0]["err_deg"] == 0.0 and w[2.5]["lp_deg"] == 0.0
    row = {"mode": "switch", "plant": "truth", "alpha_parts": got}
    line = tables.alpha_table([row]).splitlines()[-1]
    assert line.startswith("| switch | truth | 0.395 |") and "1.000 / 1.000 / 0.000" in line and "10 of 50" in line


def test_study_flies_its_matrix_and_tabulates_it(tmp_path, capsys):
    """python -m harness.ident_study flies the asked cases (a folder that holds a finished run is kept), and
    python -m reports.ident_study tabulates them from the folders alone; bad lists exit 2 with one line."""
    from harness import ident_study
    from reports import ident_study as tables
    argv = [str(tmp_path), "--failures", "rudder0", "--knowledge", "identified", "--noises", "clean",
            "--plants", "truth", "--estimators", "filter_error", "--workers", "1"]
    assert ident_study.main(argv) == 0
    assert ident_study.main(argv) == 0 and "(kept)" in capsys.readouterr().out
    assert tables.main([str(tmp_path)]) == 0
    out = capsys.readouterr().out
    row = next(line for line in out.splitlines() if line.startswith("| rudder lost | clean | identified (filter_error)"))
    cells = [c.strip() for c in row.strip("|").split("|")]
    assert cells[3] == "truth" and cells[4] == "1" and cells[5].endswith("/ 11")
    est, law = (float(x.split()[0]) for x in cells[7].split(" / "))
    assert 0.0 < est <= law < 1.0  # the estimate itself, then the law's value, within 10 % well inside 1 s
    for bad in (["x", "--failures", "rudder7"], ["x", "--seeds", "a-b"], ["x", "--workers", "0"]):
        with pytest.raises(SystemExit) as exc:
            ident_study.main(bad)
        assert exc.value.code == 2
        assert len(capsys.readouterr().err.strip().splitlines()) == 1
    assert tables.main([str(tmp_path / "none")]) == 2


def test_estimate_compiled_gather_is_the_numpy_form_bit_for_bit(derivatives):
    """estimate() (ident_kernel.gather, one compiled call) gives the very bits of estimate_reference (numpy) for
    values, sd, excitation and information, including a negative variance (sd 0, excitation 1) and a block
    that is not positive definite (information inf)."""
    import struct
    est = FilterErrorIdentifier(derivatives, DT_S, IdentificationSettings())
    rng = np.random.default_rng(11)
    for flt in est.filters.values():
        flt.start(rng.normal(0.0, 0.01, len(flt.meas_sd)))
        a = rng.normal(size=(flt.n, flt.n))
        flt.cov = np.ascontiguousarray(0.5 * flt.cov + 1e-3 * (a @ a.T) / flt.n * np.outer(np.sqrt(np.diag(flt.cov)),
                                                                                           np.sqrt(np.diag(flt.cov))))
        flt.x = flt.x + 0.1 * rng.normal(size=flt.n) * np.abs(flt.x)
    pit = est.filters["pitch"]
    pit.cov[pit.n_x, pit.n_x] = -1e-9  # c_m_q's variance below 0 (rounding): its Q row block is not PD
    bits = lambda d: [struct.pack("<d", v) for v in d.values()]  # noqa: E731
    for _ in range(2):  # the blocks buffer reused: a second call the same
        est._estimate = None
        got, want = est.estimate(), est.estimate_reference()
        for field in ("values", "sd", "excited", "info_bits"):
            assert list(getattr(got, field)) == list(getattr(want, field))
            assert bits(getattr(got, field)) == bits(getattr(want, field)), field
    assert got.sd["c_m_q"] == 0.0 and got.excited["c_m_q"] == 1.0 and got.info_bits["Q"] == math.inf


#: the pitch channel's normalized innovations (Q, alpha), 0.01-2.30 s, of the JSBSim half elevator at 1 s in still air
#: (elevator50-identified-clean-filter_error-s0, flown on 4636746 and traced by study/detector_trace.py; 2 decimals)
JSBSIM_HALF_ELEVATOR_NU_Q = """
-0.06 0.03 0.05 0.06 0.06 0.05 0.05 0.05 0.05 0.06 0.07 0.07 0.24 0.40 0.37 0.28 0.17 0.11 0.02 -0.08 -0.14
-0.19 -0.23 -0.25 -0.27 -0.30 -0.32 -0.34 -0.36 -0.39 -0.41 -0.43 -0.45 -0.47 -0.49 -0.51 -0.53 -0.55 -0.57
-0.59 -0.60 -0.61 -0.62 -0.63 -0.64 -0.65 -0.65 -0.66 -0.66 -0.66 -0.67 -0.67 -0.67 -0.67 -0.66 -0.66 -0.65
-0.65 -0.64 -0.63 -0.64 -0.63 -0.63 -0.62 -0.61 -0.61 -0.60 -0.59 -0.58 -0.58 -0.58 -0.58 -0.58 -0.58 -0.57
-0.57 -0.56 -0.56 -0.56 -0.56 -0.57 -0.57 -0.58 -0.58 -0.58 -0.58 -0.58 -0.58 -0.59 -0.59 -0.60 -0.61 -0.62
-0.63 -0.63 -0.64 -0.64 -0.65 -0.65 -0.66 -5.69 -1.41 1.87 1.78 1.37 0.79 0.22 -0.21 -0.47 -0.62 -0.66 -0.66
-0.63 -0.59 -0.49 -0.45 -0.45 -0.45 -0.44 -0.42 -0.39 -0.35 -0.32 -0.30 -0.39 -0.46 -0.48 -0.46 -0.41 -0.31
-0.14 -0.03 0.03 0.06 -0.08 -0.06 -0.02 0.00 0.01 0.00 -0.01 -0.04 -0.06 -0.09 -0.09 -0.13 -0.17 -0.20 -0.18
-0.14 -0.08 -0.01 0.06 0.13 0.20 0.27 0.33 0.39 0.45 0.50 0.54 0.58 0.61 0.64 0.71 0.72 0.73 0.74 0.75 0.75 0.75
0.75 0.74 0.74 0.74 0.73 0.71 0.70 0.69 0.67 0.65 0.62 0.60 0.57 0.48 0.48 0.47 0.46 0.44 0.42 0.40 0.37 0.34
0.31 0.21 0.20 0.20 0.19 0.17 0.16 0.26 0.32 0.35 0.35 0.34 0.30 0.24 0.17 0.09 0.00 -0.09 -0.19 -0.29 -0.40
-0.52 -0.64 -0.80 -1.02 -1.19 -1.32 -1.44 -1.53 -0.29 0.45 0.47 0.45 0.40 0.33 0.24 0.15"""
JSBSIM_HALF_ELEVATOR_NU_ALPHA = """
0.00 0.00 0.00 0.00 -0.01 -0.01 -0.01 -0.01 -0.01 -0.01 -0.02 -0.02 -0.02 -0.02 -0.02 -0.02 -0.02 -0.01 -0.01
-0.01 -0.01 0.00 0.00 0.00 0.00 0.00 0.00 0.00 0.00 -0.01 -0.01 -0.02 -0.03 -0.03 -0.04 -0.06 -0.07 -0.08 -0.10
-0.11 -0.12 -0.14 -0.16 -0.18 -0.19 -0.21 -0.23 -0.25 -0.26 -0.28 -0.29 -0.31 -0.32 -0.34 -0.35 -0.36 -0.37
-0.38 -0.39 -0.40 -0.41 -0.42 -0.42 -0.43 -0.43 -0.43 -0.44 -0.44 -0.44 -0.44 -0.44 -0.44 -0.44 -0.44 -0.44
-0.43 -0.43 -0.43 -0.42 -0.42 -0.42 -0.41 -0.41 -0.40 -0.40 -0.39 -0.39 -0.38 -0.38 -0.37 -0.37 -0.36 -0.36
-0.35 -0.35 -0.34 -0.33 -0.33 -0.32 -0.32 -0.31 -0.18 -0.13 -0.06 0.02 0.08 0.11 0.10 0.08 0.06 0.06 0.06 0.06
0.07 0.08 0.09 0.10 0.11 0.12 0.13 0.13 0.14 0.15 0.15 0.15 0.16 0.17 0.18 0.20 0.20 0.21 0.21 0.21 0.21 0.21
0.22 0.22 0.23 0.23 0.23 0.23 0.23 0.23 0.23 0.23 0.23 0.23 0.23 0.23 0.23 0.22 0.21 0.20 0.19 0.19 0.18 0.17
0.16 0.15 0.14 0.13 0.12 0.11 0.10 0.09 0.08 0.08 0.07 0.06 0.06 0.05 0.05 0.04 0.04 0.04 0.03 0.03 0.03 0.03
0.03 0.03 0.03 0.03 0.03 0.03 0.03 0.04 0.04 0.04 0.04 0.05 0.05 0.05 0.06 0.06 0.07 0.07 0.08 0.08 0.08 0.09
0.09 0.09 0.08 0.08 0.08 0.08 0.08 0.08 0.08 0.09 0.08 0.08 0.08 0.08 0.07 0.07 0.07 0.06 0.06 0.05 0.05 0.03
-0.03 -0.04 -0.04 -0.04 -0.03 -0.03 -0.03"""


def _replay_detector(derivatives, pitch_nu, repeat_alarm_floor):
    """FilterErrorIdentifier's change detector (_detect) on given pitch innovations, the lateral ones 0, one per
    control step from t = 0.01 s; returns its resets (t_s, channel)."""
    from controller.ident_settings import FilterErrorSettings
    est = FilterErrorIdentifier(derivatives, DT_S, IdentificationSettings(
        ekf=FilterErrorSettings(repeat_alarm_floor=repeat_alarm_floor)))
    for flt in est.filters.values():
        flt.start(np.zeros(len(flt.meas_sd)))
    for k, (nu_q, nu_alpha) in enumerate(pitch_nu):
        est._nu[:] = (0.0, 0.0, 0.0, nu_q, nu_alpha)
        est.steps += 1
        est._detect(round(DT_S * (k + 1), 2))
    return est.reset_times_s


def test_detector_repeat_alarm_needs_innovations_beyond_the_filters_own_sd(derivatives):
    """The JSBSim half elevator's measured innovations: the failure's alarm at 1.01 s (one innovation of -5.7 sd)
    resets the pitch parameters; the pulse's end at 2.15-2.22 s (-0.5 .. -1.5 sd for 8 steps, the baseline at
    its 0.3 floor) raised the CUSUM again and, before repeat_alarm_floor (0 here: every alarm acts), reset them a
    second, false time at 2.22 s, as in flight. With the floor 1 (the default) the repeat alarm does not stand
    against the filter's own sd: one reset. A genuine second change later (a -5.7 sd innovation, then -2 sd
    persisting) still resets, within 0.05 s."""
    nu = list(zip(map(float, JSBSIM_HALF_ELEVATOR_NU_Q.split()), map(float, JSBSIM_HALF_ELEVATOR_NU_ALPHA.split())))
    assert len(nu) == 230
    assert _replay_detector(derivatives, nu, 0.0) == [(1.01, "pitch"), (2.22, "pitch")]
    assert _replay_detector(derivatives, nu, 1.0) == [(1.01, "pitch")]
    second = nu + [nu[-1]] * 100 + [(-5.69, -0.3)] + [(-2.0, -0.3)] * 10  # the change at 3.31 s
    resets = _replay_detector(derivatives, second, 1.0)
    assert len(resets) == 2 and resets[0] == (1.01, "pitch") and 3.31 <= resets[1][0] <= 3.36, resets


def test_repeat_alarm_floor_rejects_bad_values():
    from controller.ident_settings import FilterErrorSettings
    for bad in (-0.1, float("nan")):
        with pytest.raises(ValueError, match="repeat_alarm_floor must be >= 0"):
            FilterErrorSettings(repeat_alarm_floor=bad)
