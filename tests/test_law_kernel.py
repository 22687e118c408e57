"""controller.law's compiled step (controller.law_kernel) against its Python reference
(RecedingHorizonController._step_reference): two controllers fed the same measured states and pilot
commands in a closed loop on the truth model, every output of every step bit-equal (commands,
references, the limiter's eps, status and violation, the horizon and its sensitivities, the
integrators, identification), with a roll reversal (the roll filter's arrest-then-apply split in the
preview), a rudder failure, and the limiter inactive, optimal and least-violation."""

import dataclasses
import math

import numpy as np
import pytest

from aircraft.condition import FlightCondition
from aircraft.damage import INTACT
from aircraft.extraction import extract
from aircraft.trim import trim_level_turn
from aircraft.truth_plant import TruthModelPlant
from controller import law_kernel
from controller.law import RecedingHorizonController
from controller.protocol import PilotCommand
from controller.settings import ControllerSettings, LimiterSettings

ARRAYS = ("reference_prefiltered", "reference_relaxed", "integrators")
HORIZON = ("u_rad", "du_dr", "rates_rad_s", "drates_dr", "deflections_rad", "ddefl_dr")


def _pilot(t_s: float, beta0: float) -> PilotCommand:
    """Full roll stick, reversed at 0.6 s, released at 1.1 s; an alpha step; beta held."""
    p = 2.1 if t_s < 0.6 else (-2.1 if t_s < 1.1 else 0.0)
    return PilotCommand(p, math.radians(2.0) if t_s >= 0.3 else 0.0, beta0)


def _same(a, b, what: str) -> None:
    a, b = np.asarray(a), np.asarray(b)
    assert a.shape == b.shape and a.dtype == b.dtype, what
    assert a.tobytes() == b.tobytes(), what  # bits, signed zeros included


def _assert_steps_equal(got, ref, t_s: float) -> None:
    assert got.command == ref.command, t_s
    for name in ARRAYS:
        _same(getattr(got, name), getattr(ref, name), f"{name} at t={t_s}")
    for name in HORIZON:
        _same(getattr(got.horizon, name), getattr(ref.horizon, name), f"horizon.{name} at t={t_s}")
    assert got.limiter.status == ref.limiter.status, t_s
    _same(got.limiter.eps, ref.limiter.eps, f"eps at t={t_s}")
    _same(got.limiter.max_violation_rad_s, ref.limiter.max_violation_rad_s, f"violation at t={t_s}")
    assert got.model_failed == ref.model_failed and got.t_s == ref.t_s and got.pilot == ref.pilot
    assert repr(got.identification) == repr(ref.identification), t_s
    assert got.timings_ms.keys() == ref.timings_ms.keys()


@pytest.fixture(scope="module")
def loop_setup():
    trim = trim_level_turn(FlightCondition())
    cache = {}

    def derivatives_for(state):
        if state not in cache:
            cache[state] = extract(trim, state)
        return cache[state]
    return trim, derivatives_for


def _fly_both(loop_setup, settings: ControllerSettings, seconds: float = 1.5, failure_t_s: float = 0.5) -> dict:
    """Fly the compiled controller, step the reference beside it on the same inputs; the limiter
    statuses seen (count per status)."""
    trim, derivatives_for = loop_setup
    compiled = RecedingHorizonController(settings, derivatives_for)
    reference = RecedingHorizonController(settings, derivatives_for)
    assert compiled._compiled
    plant = TruthModelPlant(derivatives_for)
    state = plant.reset(trim)
    beta0 = state.beta_rad
    start = PilotCommand(state.p_stab_rad_s, state.alpha_stab_rad, beta0)
    compiled.reset(state, start)
    reference.reset(state, start)
    damage, seen = INTACT, {}
    for k in range(int(round(seconds / settings.dt_s))):
        t = k * settings.dt_s
        if damage is INTACT and t + 1e-9 >= failure_t_s:
            plant.apply_failure("rudder", 0.5)
            damage = damage.with_surface("rudder", 0.5)
            compiled.notify_failure(t, damage)
            reference.notify_failure(t, damage)
        pilot = _pilot(t, beta0)
        got = compiled.step(state, pilot)
        ref = reference._step_reference(state, pilot)
        _assert_steps_equal(got, ref, t)
        seen[got.limiter.status] = seen.get(got.limiter.status, 0) + 1
        state = plant.step(got.command, settings.dt_s)
    return seen


def test_compiled_step_equals_the_reference_paper_law(loop_setup):
    seen = _fly_both(loop_setup, ControllerSettings())
    assert seen.get("inactive", 0) > 0 and seen.get("optimal", 0) > 0, seen


def test_compiled_step_equals_the_reference_in_the_limiters_fallback(loop_setup):
    tight = ControllerSettings(limiter=LimiterSettings(rate_limit_rad_s=0.15))
    seen = _fly_both(loop_setup, tight, seconds=0.8)
    assert sum(seen.get(k, 0) for k in ("first_step", "first_step_unbounded", "least_violation")) > 0, seen


@pytest.mark.parametrize("change", [dict(reference_preview=False), dict(limiter=LimiterSettings(enabled=False)),
                                    dict(failure_knowledge="delayed"), dict(failure_knowledge="never"),
                                    dict(horizon_steps=1)])
def test_compiled_step_equals_the_reference_variants(loop_setup, change):
    _fly_both(loop_setup, dataclasses.replace(ControllerSettings(), **change), seconds=1.0)


def test_compiled_step_equals_the_reference_identified(loop_setup):
    _fly_both(loop_setup, ControllerSettings(failure_knowledge="identified"), seconds=1.0)


@pytest.mark.parametrize("change", [dict(linearization="frozen"), dict(linearization="frozen-jacobian"),
                                    dict(terminal_cost="dare")])
def test_other_designs_fly_the_reference_step(loop_setup, change):
    _, derivatives_for = loop_setup
    ctl = RecedingHorizonController(dataclasses.replace(ControllerSettings(), **change), derivatives_for)
    assert not ctl._compiled


def test_a_non_finite_state_is_refused_before_anything_changes(loop_setup):
    trim, derivatives_for = loop_setup
    ctl = RecedingHorizonController(ControllerSettings(), derivatives_for)
    state = TruthModelPlant(derivatives_for).reset(trim)
    ctl.reset(state, PilotCommand(0.0, state.alpha_stab_rad, state.beta_rad))
    mem = ctl._mem.copy()
    with pytest.raises(ValueError, match="non-finite measured state"):
        ctl.step(dataclasses.replace(state, beta_rad=math.nan), PilotCommand(0.0, 0.0, 0.0))
    assert ctl._mem.tobytes() == mem.tobytes()


def test_roll_step_kernel_equals_the_prefilter(loop_setup):
    """The kernel's roll filter step on both branches and reversals (the split step), bit for bit."""
    from controller.prefilters import RollFlyingQualitiesFilter
    rng = np.random.default_rng(8)
    for _ in range(2000):
        y, p = rng.uniform(-2.5, 2.5, 2) * rng.choice([1.0, 1e-4], 2)
        f = RollFlyingQualitiesFilter(0.8, 0.4, initial_rad_s=float(y))
        assert law_kernel._roll_step(float(p), float(y), 0.8, 0.4, 0.01) == f.step(float(p), 0.01)
