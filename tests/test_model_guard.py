"""The identification guard (controller.model_guard.IdentifiedModel): its compiled closed-loop check against the
analysis' closed loop and the step-by-step Python path it replaced, its first gain against the horizon Riccati,
its fast set copy against dataclasses.replace, and offer() against the composition of candidate() and the checks."""

import math

import numpy as np
import pytest

from aircraft.condition import SurfaceCommand
from aircraft.damage import INTACT
from aircraft.truth_plant import TruthModelPlant

DT_S = 0.01


def test_guard_loop_matrix_is_the_analysis_closed_loop(derivatives, trim, derivatives_for):
    """The guard's lean closed-loop matrix equals controller.analysis.closed_loop_matrix exactly."""
    from controller.analysis import closed_loop_matrix, first_move_gains
    from controller.design_model import discretize
    from controller.linearization import linearize
    from controller.lq import HorizonLQ
    from controller.model_guard import loop_matrix
    from controller.settings import ControllerSettings
    state = TruthModelPlant(derivatives_for).reset(trim)
    s = ControllerSettings()
    lin = linearize(derivatives, np.array(state.fast_state), state.theta_stab_rad, state.phi_stab_rad)
    model = discretize(lin, s.actuator_tau_s, s.dt_s)
    f, fz = first_move_gains(HorizonLQ(s), model, lin, True)
    np.testing.assert_array_equal(loop_matrix(f, fz, model, s.dt_s), closed_loop_matrix(f, fz, model, s.dt_s))


def test_guard_compiled_spectral_radii_are_the_closed_loop_eigenvalues(derivatives, trim, derivatives_for):
    """The guard's compiled check (ident_check.loop_radii) gives the spectral radius of
    controller.analysis.closed_loop_matrix's eigenvalues around each of two plants, to 1e-13: the law designed
    on the intact set around its own model and around the half-rudder model, then on random matrices; and a
    law that destabilizes a plant shows a radius above 1."""
    from controller import ident_check
    from controller.analysis import closed_loop_matrix, first_move_gains
    from controller.design_model import discretize
    from controller.linearization import linearize
    from controller.lq import HorizonLQ
    from controller.model_guard import _TRACKED
    from controller.settings import ControllerSettings
    state = TruthModelPlant(derivatives_for).reset(trim)
    s = ControllerSettings()
    x = np.array(state.fast_state)
    lin = linearize(derivatives, x, state.theta_stab_rad, state.phi_stab_rad)
    model = discretize(lin, s.actuator_tau_s, s.dt_s)
    damaged = discretize(linearize(derivatives_for(INTACT.with_surface("rudder", 0.5)), x, state.theta_stab_rad,
                                   state.phi_stab_rad), s.actuator_tau_s, s.dt_s)
    f, fz = first_move_gains(HorizonLQ(s), model, lin, True)
    cases = [(model, damaged, f, fz)]
    rng = np.random.default_rng(3)
    for _ in range(50):
        a = [type(model)(ad=np.eye(8) + 0.05 * rng.standard_normal((8, 8)), bd=0.05 * rng.standard_normal((8, 3)),
                         cd=model.cd, dt_s=s.dt_s) for _ in range(2)]
        cases.append((a[0], a[1], rng.standard_normal((3, 8)), rng.standard_normal((3, 3))))
    above = 0
    for own, old, ff, ffz in cases:
        got = ident_check.loop_radii(own.ad, own.bd, old.ad, old.bd, ff, ffz, _TRACKED, s.dt_s)
        for plant, r in zip((own, old), got):
            want = np.max(np.abs(np.linalg.eigvals(closed_loop_matrix(ff, ffz, plant, s.dt_s))))
            assert abs(r - want) <= 1e-13 * want, (r, want)
            above += r > 1.0
    assert above > 0  # the random laws include unstable loops: the check is not vacuous


def test_guard_one_call_check_is_the_step_by_step_check(derivatives, trim, derivatives_for):
    """ident_check.check_radii (design models, the law's first-move gains and both radii in one compiled call)
    gives exactly the radii of the step-by-step path (design_kernel.design_model_at, analysis.first_move_gains,
    loop_radii) for intact, half-rudder and nearly-dead-rudder candidates, roll stick in and out."""
    import dataclasses

    import numpy as np

    from controller import design_kernel, ident_check
    from controller.analysis import first_move_gains
    from controller.lq import HorizonLQ
    from controller.model_guard import _TRACKED, IdentifiedModel
    from controller.settings import ControllerSettings
    state = TruthModelPlant(derivatives_for).reset(trim)
    s = ControllerSettings(failure_knowledge="identified")
    lq = HorizonLQ(s)
    guard = IdentifiedModel(derivatives, lq, s)
    x, th, ph = state.fast_state, state.theta_stab_rad, state.phi_stab_rad
    tau = np.asarray(s.actuator_tau_s, dtype=float)
    old = design_kernel.pack(derivatives)
    for cand in (derivatives, derivatives_for(INTACT.with_surface("rudder", 0.5)),
                 dataclasses.replace(derivatives, c_n_dr=0.05 * derivatives.c_n_dr)):
        packed = design_kernel.pack(cand)
        for rs in (True, False):
            lin, model = design_kernel.design_model_at(packed, x, th, ph, tau, s.dt_s)
            f, fz = first_move_gains(lq, model, lin, rs)
            _, old_model = design_kernel.design_model_at(old, x, th, ph, tau, s.dt_s)
            want = ident_check.loop_radii(model.ad, model.bd, old_model.ad, old_model.bd, f, fz, _TRACKED, s.dt_s)
            got = ident_check.check_radii(packed, old, *x, th, ph, tau, s.dt_s, *guard._check_data[rs], _TRACKED)
            assert got == want


def test_guard_first_gain_is_the_horizon_riccatis_bit_for_bit(derivatives, trim, derivatives_for):
    """ident_check._first_gain (K_0 alone) is bit for bit controller.riccati.horizon_riccati's k0, which does not
    depend on the data: the intact, half-rudder and dead-rudder laws at the trim and at random states, roll stick
    in and out, a random terminal weight too, and nonzero data given to horizon_riccati."""
    import dataclasses

    from controller import design_kernel
    from controller.ident_check import _first_gain
    from controller.lq import HorizonLQ
    from controller.riccati import horizon_riccati
    from controller.settings import ControllerSettings
    state = TruthModelPlant(derivatives_for).reset(trim)
    s = ControllerSettings(failure_knowledge="identified")
    lq = HorizonLQ(s)
    tau = np.asarray(s.actuator_tau_s, dtype=float)
    rng = np.random.default_rng(7)
    sets = (derivatives, derivatives_for(INTACT.with_surface("rudder", 0.5)), dataclasses.replace(derivatives, c_n_dr=0.0))
    n = 0
    for d in sets:
        for k in range(4):
            x = np.array(state.fast_state) + (0 if k == 0 else rng.normal(0.0, 0.05, 5))
            a, b, c, ad, bd, cd = design_kernel._model_at(design_kernel.pack(d), *x, state.theta_stab_rad,
                                                          state.phi_stab_rad, tau, s.dt_s)
            m = rng.normal(size=(11, 11))
            for p_term in (np.zeros((11, 11)), 1e-3 * (m @ m.T)):
                for rs in (True, False):
                    w = lq.stage_w[rs]
                    want = horizon_riccati(ad, bd, cd, a, b, c, rng.normal(0, 0.01, 8), rng.normal(0, 0.01, 3),
                                           rng.normal(0, 0.05, (lq.n, 3)), w, s.dt_s, p_term,
                                           rng.normal(0, 0.01, (11, 4)), tau)[6]
                    got = _first_gain(ad, bd, cd, a, b, c, w, s.dt_s, p_term, lq.n)
                    assert got.tobytes() == want.tobytes()
                    n += 1
    assert n == 48


def test_guard_set_copy_is_dataclasses_replace(derivatives):
    """The guard's fast copy of a derivative set with a channel's values over it equals dataclasses.replace."""
    import dataclasses

    from controller.lq import HorizonLQ
    from controller.model_guard import IdentifiedModel
    from controller.settings import ControllerSettings
    s = ControllerSettings(failure_knowledge="identified")
    guard = IdentifiedModel(derivatives, HorizonLQ(s), s)
    fed = {"c_n_dr": 0.3 * derivatives.c_n_dr, "c_l_p": 1.1 * derivatives.c_l_p, "c_m_q": 0.0}
    got = guard._with(derivatives, fed)
    # z_row_pivot "trim" (the default): the law's Z intercept held at the prior's (test_identification.py)
    want = dataclasses.replace(derivatives, provenance=guard._provenance, z_intercept_fixed_1_s=guard._z_fixed, **fed)
    assert type(got) is type(want) and got == want and vars(got) == vars(want)
    assert derivatives.c_n_dr != got.c_n_dr  # the start is not changed
    with pytest.raises(dataclasses.FrozenInstanceError):
        got.c_n_dr = 1.0


def _step_by_step_check(guard, cand, state, roll_stick):
    """The guard's closed-loop check through the law's Python path (its reason string as the guard words it)."""
    from controller import design_kernel, ident_check
    from controller.analysis import first_move_gains
    from controller.model_guard import _TRACKED
    s = guard.ctl_settings
    x, th, ph = state.fast_state, state.theta_stab_rad, state.phi_stab_rad
    lin, model = design_kernel.design_model_at(design_kernel.pack(cand), x, th, ph, guard._tau_s, s.dt_s)
    f, fz = first_move_gains(guard.lq, model, lin, roll_stick)
    _, old = design_kernel.design_model_at(design_kernel.pack(guard.accepted_set), x, th, ph, guard._tau_s, s.dt_s)
    radii = ident_check.loop_radii(model.ad, model.bd, old.ad, old.bd, f, fz, _TRACKED, s.dt_s)
    for label, radius in zip(("own model", "last accepted model"), radii):
        if radius > guard._radius_bound:
            return (f"closed loop: unstable around its {label} (spectral radius {radius:.6f}, "
                    f"max Re s {math.log(radius) / s.dt_s:.4f} 1/s)")
    return ""


def test_guard_offer_decides_as_its_candidate_and_closed_loop_check(derivatives, trim, derivatives_for):
    """offer() (the rules on the values, the packed candidate, the near-check on the fed values, the compiled
    check) takes exactly the decisions of the composition it replaced: candidate() (rules + DerivativeSet), the
    near-check on the sets, then the closed-loop check step by step (design_model_at, analysis.first_move_gains,
    loop_radii), for one channel at a time. 60 random offers, from near the last accepted set to
    implausible, wrong-signed and destabilizing ones, at three states: every outcome occurs."""
    from controller.ident_settings import CHANNEL_DERIVATIVES, DERIVATIVES
    from controller.lq import HorizonLQ
    from controller.model_guard import IdentifiedModel
    from controller.settings import ControllerSettings
    s = ControllerSettings(failure_knowledge="identified")
    lq = HorizonLQ(s)
    fast, ref = IdentifiedModel(derivatives, lq, s), IdentifiedModel(derivatives, lq, s)
    plant = TruthModelPlant(derivatives_for)
    states = [plant.reset(trim)]
    for _ in range(2):
        for _ in range(40):
            states.append(plant.step(SurfaceCommand(*(np.array(states[-1].surfaces_rad) + 0.01)), DT_S))
    rng = np.random.default_rng(21)
    frac = ref.cfg.skip_check_fraction
    outcomes = set()
    for k in range(60):
        ch = ("lateral", "pitch")[k % 2]
        state = states[(k // 2) % len(states)]
        spread = (0.005, 0.2, 1.0, 3.0)[k % 4]
        base = ref.accepted_set
        values = {n: getattr(base, n) * (1.0 + spread * rng.normal()) for n in DERIVATIVES}
        if k % 5 == 4:  # one power of each surface nearly gone, its sibling not (a mixed surface): the law's gains
            # on it destabilize the last set (every power of a surface at 0.03 together passes the check)
            values.update({n: 0.03 * getattr(derivatives, n) for n in ("c_m_de", "c_l_da", "c_n_dr")})
        sd = {n: 0.05 * abs(getattr(derivatives, n)) + 1e-3 for n in DERIVATIVES}
        excited = {n: float(rng.uniform(0.5, 1.0)) for n in DERIVATIVES}
        roll_stick = bool(k % 3)
        got = fast.offer(values, sd, state, roll_stick, (ch,), excited)
        # the composition before: candidate(), the near-check on the sets, closed_loop_check()
        cand, want = ref.candidate(values, sd, ch, excited=excited)
        kind = "rules"
        if cand is not None:
            near = all(abs(getattr(cand, n) - getattr(ref.checked_set, n)) <= frac * ref._scale[n]
                       for n in CHANNEL_DERIVATIVES[ch])
            why = "" if near else _step_by_step_check(ref, cand, state, roll_stick)
            kind = "near" if near else ("closed loop" if why else "checked")
            if not why:
                ref.checked_set = ref.accepted_set = cand
                ref.projected[ch] = tuple(n for n in CHANNEL_DERIVATIVES[ch] if n in want.projected
                                          or (n in want.held and n in ref.projected.get(ch, ())))
            else:
                want = type(want)(False, f"{ch}: {why}")
        outcomes.add(kind)
        assert got.accepted == want.accepted, (k, got, want)
        assert got.reason == (want.reason if not want.accepted else "accepted"), (k, got.reason, want.reason)
        assert vars(fast.accepted_set) == vars(ref.accepted_set), k
        assert fast.projected.get(ch, ()) == ref.projected.get(ch, ()), k
    assert outcomes == {"rules", "near", "closed loop", "checked"}, outcomes


def test_guard_holds_a_surfaces_powers_only_together(derivatives):
    """A control power the data have not excited is held at its last accepted value unless another power of
    the same surface is offered: then it is offered too (a failure scales every moment the surface makes), so
    the law never flies the rudder's yaw fed near 0 and its roll at the intact value. An airframe derivative
    below the gate stays held; a surface all of whose powers are below it stays held."""
    from controller.ident_settings import DERIVATIVES
    from controller.lq import HorizonLQ
    from controller.model_guard import IdentifiedModel
    from controller.settings import ControllerSettings
    s = ControllerSettings(failure_knowledge="identified")
    guard = IdentifiedModel(derivatives, HorizonLQ(s), s)
    gate = guard.cfg.min_excited
    values = {n: getattr(derivatives, n) for n in DERIVATIVES}
    values.update(c_n_dr=0.03 * derivatives.c_n_dr, c_l_dr=0.1 * derivatives.c_l_dr, c_y_dr=0.5 * derivatives.c_y_dr,
                  c_l_da=0.9 * derivatives.c_l_da, c_n_da=0.8 * derivatives.c_n_da, c_n_p=2.0 * derivatives.c_n_p)
    sd = {n: 0.05 * abs(getattr(derivatives, n)) + 1e-3 for n in DERIVATIVES}
    excited = {n: 0.9 for n in DERIVATIVES}
    excited.update(c_l_dr=gate - 0.03, c_n_p=gate - 0.03)  # the rudder's roll power and an airframe term below
    cand, decision = guard.candidate(values, sd, "lateral", excited=excited)
    assert decision.accepted
    assert cand.c_l_dr == values["c_l_dr"] and cand.c_n_dr == values["c_n_dr"]  # released with its sibling
    assert cand.c_n_p == derivatives.c_n_p and decision.held == ("c_n_p",)  # the airframe term stays held
    excited.update(c_l_da=gate - 0.1, c_n_da=gate - 0.2)  # every aileron power below the gate: held together
    cand, decision = guard.candidate(values, sd, "lateral", excited=excited)
    assert (cand.c_l_da, cand.c_n_da) == (derivatives.c_l_da, derivatives.c_n_da)
    assert set(decision.held) == {"c_l_da", "c_n_da", "c_n_p"}
    # the least squares (rows apart, no shared effectiveness) keeps the baseline: each power gated alone
    from controller.ident_settings import IdentificationSettings
    ls = IdentifiedModel(derivatives, HorizonLQ(s), s, IdentificationSettings(estimator="least_squares"))
    assert guard.cfg.surface_powers_together and not ls.cfg.surface_powers_together
    cand, decision = ls.candidate(values, sd, "lateral", excited=dict(excited, c_l_da=0.9, c_n_da=0.9))
    assert cand.c_l_dr == derivatives.c_l_dr and cand.c_n_dr == values["c_n_dr"] and "c_l_dr" in decision.held
    with pytest.raises(ValueError, match="surface_powers_together"):
        IdentificationSettings(surface_powers_together="yes")
