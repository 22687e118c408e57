"""The plants' compiled kernels equal their Python references, bit for bit.

aircraft.actuator_kernel (through Actuators.run) against n x (Actuators.position_after(h/2),
Actuators.step(h)); aircraft.truth_kernel (through TruthModelPlant.step) against
TruthModelPlant.step_reference. Random states and settings (hypothesis), limits hit and not
hit, both sides of every kink: the rate limit (|change| just above / below rate_limit h), the
position limit (just inside / outside), the pitch-stiffness kink (alpha either side of it).
"""

from __future__ import annotations

import copy
import functools
import dataclasses
import math

import numpy as np
import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from aircraft.actuators import Actuators, ActuatorSettings
from aircraft.atmosphere import AtmosphereSettings, Gust
from aircraft.condition import PlantDivergence, SurfaceCommand
from aircraft.truth_plant import TruthModelPlant

H_S = 1.0 / 400.0
angle = st.floats(-0.6, 0.6, allow_nan=False)
positive = st.floats(0.005, 0.5, allow_nan=False)


def _reference_run(act: Actuators, h_s: float, n: int):
    mids, ends = [], []
    for _ in range(n):
        mids.append(act.position_after(0.5 * h_s))
        ends.append(act.step(h_s))
    return np.array(mids), np.array(ends)


def _assert_same_actuators(settings_: ActuatorSettings, position, command, h_s: float, n: int):
    ref, fast = Actuators(settings_, position), Actuators(settings_, position)
    for a in (ref, fast):
        a.set_command(command)
    mids_ref, ends_ref = _reference_run(ref, h_s, n)
    mids, ends = fast.run(h_s, n)
    np.testing.assert_array_equal(ends, ends_ref)
    np.testing.assert_array_equal(mids, mids_ref)
    np.testing.assert_array_equal(fast.position, ref.position)
    np.testing.assert_array_equal(fast.rate_limited, ref.rate_limited)
    assert fast.saturation_events == ref.saturation_events
    np.testing.assert_array_equal(fast.rate_rad_s(), ref.rate_rad_s())
    return ref


@settings(max_examples=200, deadline=None)
@given(tau=st.tuples(positive, positive, positive), limits=st.tuples(*(st.floats(0.05, 0.6),) * 3),
       rates=st.one_of(st.none(), st.tuples(*(st.floats(0.1, 3.0),) * 3)), clip=st.booleans(),
       position=st.tuples(angle, angle, angle), command=st.tuples(angle, angle, angle),
       n=st.integers(1, 6), h_s=st.sampled_from([H_S, 1.0 / 200.0, 0.01]))
@example(tau=(0.05,) * 3, limits=(0.4363, 0.3752, 0.5236), rates=(1.0472, 1.3963, 2.0944), clip=True,
         position=(0.0, 0.0, 0.0), command=(0.6, -0.6, 0.01), n=4, h_s=H_S)  # rate and position limits hit
@example(tau=(0.05,) * 3, limits=(0.4363, 0.3752, 0.5236), rates=(1.0472, 1.3963, 2.0944), clip=True,
         position=(0.01, -0.02, 0.0), command=(0.011, -0.021, 0.0), n=4, h_s=H_S)  # nothing hit
def test_actuator_kernel_equals_the_reference(tau, limits, rates, clip, position, command, n, h_s):
    s = ActuatorSettings(tau_s=tau, limits_rad=limits, position_limits_on=clip, rate_limits_rad_s=rates)
    _assert_same_actuators(s, position, command, h_s, n)


@pytest.mark.parametrize("side", [-1, 1])
def test_actuator_kernel_both_sides_of_the_rate_limit(side):
    """A command whose first sub-step asks for a change just above / just below rate_limit h."""
    tau, rate = 0.05, 1.0
    decay = math.exp(-H_S / tau)
    need = rate * H_S / (1.0 - decay)  # command - position that asks for exactly rate_limit h
    cmd = need * (1.0 + side * 1e-9)
    s = ActuatorSettings(tau_s=(tau,) * 3, rate_limits_rad_s=(rate,) * 3)
    ref = _assert_same_actuators(s, (0.0, 0.0, 0.0), (cmd, -cmd, cmd), H_S, 1)
    assert ref.rate_limited.tolist() == [side > 0] * 3


@pytest.mark.parametrize("side", [-1, 1])
def test_actuator_kernel_both_sides_of_the_position_limit(side):
    """Ending just inside / just outside the position limit: clipped (and counted) only outside."""
    tau, limit = 0.05, 0.3
    decay = math.exp(-H_S / tau)
    start = limit - 1e-4
    target = limit + side * 1e-7  # where the sub-step would end
    cmd = (target - start * decay) / (1.0 - decay)
    s = ActuatorSettings(tau_s=(tau,) * 3, limits_rad=(limit,) * 3, rate_limits_rad_s=None)
    ref = _assert_same_actuators(s, (start, -start, 0.0), (cmd, -cmd, 0.0), H_S, 1)
    assert ref.saturation_events == (1 if side > 0 else 0)


def _perturbed(d, rng, scale: float):
    """The extracted set with every coefficient scaled by 1 +/- scale (random), same provenance."""
    changes = {k: v * (1.0 + scale * rng.uniform(-1.0, 1.0)) for k, v in d.coefficients().items()
               if k not in ("u_bar_fps", "g_ft_s2")}
    return dataclasses.replace(d, **changes)


def _pair(d, trim, x7, surfaces):
    ref = TruthModelPlant(lambda state: d)
    ref.reset(trim)
    ref.x = np.array(x7, dtype=float)
    ref.actuators.reset(surfaces)
    return ref, copy.deepcopy(ref)


def _assert_same_flight(ref, fast, commands, duration_s):
    for cmd in commands:
        try:
            sr = ref.step_reference(SurfaceCommand(*cmd), duration_s)
        except PlantDivergence as exc:
            with pytest.raises(PlantDivergence) as got:
                fast.step(SurfaceCommand(*cmd), duration_s)
            assert (got.value.t_s, got.value.reason) == (exc.t_s, exc.reason)
            np.testing.assert_array_equal(fast.x, ref.x)
            return
        sf = fast.step(SurfaceCommand(*cmd), duration_s)
        np.testing.assert_array_equal(fast.x, ref.x)
        assert sf == sr
        assert fast.t_s == ref.t_s and fast.psi_stab_rad == ref.psi_stab_rad


state7 = st.tuples(st.floats(-2.0, 2.0), st.floats(-0.5, 0.5), st.floats(-0.5, 0.5), st.floats(-0.3, 0.3),
                   st.floats(-0.3, 0.3), st.floats(-1.2, 1.2), st.floats(-3.0, 3.0))
command3 = st.tuples(angle, angle, angle)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(x7=state7, surfaces=command3, commands=st.lists(command3, min_size=1, max_size=4),
       seed=st.integers(0, 2**32 - 1), scale=st.sampled_from([0.0, 0.3]), alphadot=st.booleans(),
       duration_s=st.sampled_from([0.01, H_S, 0.0137]))
def test_truth_kernel_equals_the_reference(trim, derivatives, x7, surfaces, commands, seed, scale, alphadot,
                                           duration_s):
    rng = np.random.default_rng(seed)
    d = _perturbed(derivatives, rng, scale)
    if alphadot:  # the JSBSim F-16 has none; the kernel carries the reference's exact handling
        d = dataclasses.replace(d, c_z_alphadot=rng.uniform(-0.3, 0.3), c_m_alphadot=rng.uniform(-1.0, 1.0))
    ref, fast = _pair(d, trim, x7, surfaces)
    _assert_same_flight(ref, fast, commands, duration_s)


@pytest.mark.parametrize("alpha_rad", [0.05 - 1e-4, 0.05 + 1e-4, -0.03 - 1e-4, -0.03 + 1e-4])
def test_truth_kernel_both_sides_of_the_pitch_kink(trim, derivatives, alpha_rad):
    """A piecewise pitch stiffness (kink at +0.05 or -0.03 rad): alpha starts just on either side."""
    kink = 0.05 if alpha_rad > 0 else -0.03
    d = dataclasses.replace(derivatives, alpha_kink_stab_rad=kink, c_m_alpha_beyond=3.0 * derivatives.c_m_alpha)
    ref, fast = _pair(d, trim, (0.5, 0.1, 0.05, 0.01, math.tan(alpha_rad), 0.1, 1.0), (0.0, 0.01, 0.0))
    _assert_same_flight(ref, fast, [(0.02, 0.05, -0.01)], H_S)
    _assert_same_flight(ref, fast, [(-0.05, 0.05, 0.01)] * 3, 0.01)


def test_truth_kernel_with_a_gust_equals_the_reference(trim, derivatives):
    """The disturbance path (a 1-cosine gust: the offset is recomputed every sub-step)."""
    gust = Gust(t_s=0.0, north_fps=10.0, east_fps=-20.0, down_fps=30.0, ramp_s=0.05, hold_s=0.05, decay_s=0.05)
    ref = TruthModelPlant(lambda state: derivatives)
    ref.set_atmosphere(AtmosphereSettings(gusts=(gust,)), 0)
    ref.reset(trim)
    fast = copy.deepcopy(ref)
    assert ref.disturbance is not None
    _assert_same_flight(ref, fast, [(0.01 * i, -0.02, 0.01) for i in range(20)], 0.01)


def test_truth_kernel_divergence_equals_the_reference(trim, derivatives):
    """A state that overflows: the same sub-step, the same time and message."""
    ref, fast = _pair(derivatives, trim, (1e150, 1e150, 1e150, 0.0, 0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    with np.errstate(over="ignore", invalid="ignore"):
        _assert_same_flight(ref, fast, [(0.0, 0.0, 0.0)], 0.01)
    assert not np.all(np.isfinite(fast.x))


body_velocity = st.tuples(st.floats(300.0, 1200.0), st.floats(-300.0, 300.0), st.floats(-400.0, 400.0))
body_rates = st.tuples(*(st.floats(-3.0, 3.0),) * 3)
euler = st.tuples(st.floats(-math.pi, math.pi), st.floats(-1.55, 1.55), st.floats(-math.pi, math.pi))


def _frames_reference(uvw, pqr, eul, alpha_ref):
    from aircraft import frames
    p, q, r = frames.rates_body_to_stab(*pqr, alpha_ref)
    alpha_s, beta = frames.aero_angles_stab(*uvw, alpha_ref)
    phi_s, theta_s, psi_s = frames.euler_body_to_stab(*eul, alpha_ref)
    return p, q, r, alpha_s, beta, phi_s, theta_s, psi_s


@settings(max_examples=400, deadline=None)
@given(uvw=body_velocity, pqr=body_rates, eul=euler, alpha_ref=st.floats(-0.35, 0.6))
@example(uvw=(800.0, 0.0, 70.0), pqr=(0.0, 0.1, 0.0), eul=(1.257, 0.0, 0.08), alpha_ref=0.085)  # the trim
@example(uvw=(800.0, 10.0, 70.0), pqr=(2.0, 0.1, 0.3), eul=(0.0, math.pi / 2, 0.0), alpha_ref=0.0)  # pitch 90
def test_frames_kernel_equals_the_reference(uvw, pqr, eul, alpha_ref):
    """Bit for bit on this machine's BLAS (OpenBLAS sums 3-long dot products with FMAs, as the kernel);
    where numpy's matmul rounds otherwise, the kernel is within 2 ulp of it."""
    from aircraft.frames_kernel import body_to_stab
    got = np.array(body_to_stab(*uvw, *pqr, *eul, alpha_ref))
    ref = np.array(_frames_reference(uvw, pqr, eul, alpha_ref))
    if _blas_sums_with_fma():
        np.testing.assert_array_equal(got, ref)
    else:
        np.testing.assert_array_max_ulp(got, ref, maxulp=2)


@functools.lru_cache(maxsize=1)
def _blas_sums_with_fma() -> bool:
    """Whether numpy's 3x3 matmul here rounds each dot product as one FMA chain (probe: a product whose
    plain sum and FMA chain differ)."""
    a = np.array([[1.0, 1.0 + 2.0 ** -30, 0.0]] * 3)
    b = np.array([[-1.0] * 3, [1.0 - 2.0 ** -30] * 3, [0.0] * 3])
    fma_chain = -(2.0 ** -60)  # -1 + (1 + e)(1 - e) rounded once; a plain sum gives 0
    return bool((a @ b)[0, 0] == fma_chain)


def test_jsbsim_plant_equals_its_reference(trim):
    """The JSBSim plant's step (actuator kernel, property nodes, frames kernel) against step_reference
    (Python actuators, properties by name, aircraft.frames) on two FDMs flying the same commands:
    a full-aileron roll reversal with the rudder and elevator hitting their rate limits."""
    from aircraft.jsbsim_plant import JSBSimPlant
    ref, fast = JSBSimPlant(), JSBSimPlant()
    assert fast.reset(trim) == ref.reset(trim)
    assert fast.state() == fast.state_reference()
    de0, da0, dr0 = trim.surfaces_rad
    for k in range(60):
        sign = 1.0 if k < 30 else -1.0
        cmd = SurfaceCommand(de0 - 0.1 * sign, da0 + sign * 0.5, dr0 + 0.4 * sign)
        sr, sf = ref.step_reference(cmd, 0.01), fast.step(cmd, 0.01)
        assert sf == sr, k
        assert fast.state() == fast.state_reference()
    assert any(sf.rate_limited) and sf.surfaces_saturated > 0


nav_state7 = st.tuples(st.floats(-2.0, 2.0), st.floats(-0.5, 0.5), st.floats(-0.5, 0.5), st.floats(-0.3, 0.3),
                       st.floats(-0.3, 0.3), st.floats(-1.5, 1.5), st.floats(-math.pi, math.pi))


@settings(max_examples=300, deadline=None)
@given(x0=nav_state7, x1=nav_state7, psi=st.floats(-math.pi, math.pi), north=st.floats(-1e5, 1e5),
       east=st.floats(-1e5, 1e5), alt=st.floats(0.0, 5e4), u=st.floats(300.0, 1200.0),
       h_s=st.sampled_from([0.01, H_S, 0.0137]))
@example(x0=(0.0, 0.12, 0.04, 0.0, 0.0, 0.0, 1.2566), x1=(0.0, 0.12, 0.04, 0.0, 0.0, 0.0, 1.2566), psi=0.08,
         north=0.0, east=0.0, alt=10000.0, u=754.2, h_s=0.01)  # the 72-deg turn
@example(x0=(0.0, 0.0, 0.0, 0.0, 0.0, math.pi / 2, 0.0), x1=(0.0, 0.0, 0.0, 0.0, 1e6, 0.0, 0.0), psi=0.0,
         north=0.0, east=0.0, alt=0.0, u=800.0, h_s=0.01)  # straight up: gamma at the asin clip
def test_navigation_kernel_equals_the_reference(x0, x1, psi, north, east, alt, u, h_s):
    from aircraft import navigation, navigation_kernel
    ref = navigation.TruthNavigation(u, psi, alt)
    ref.north_ft, ref.east_ft = north, east
    fast = copy.copy(ref)
    x0, x1 = np.array(x0), np.array(x1)
    ref.advance(x0, x1, h_s)
    navigation_kernel.advance(fast, x0, x1, h_s)
    assert (fast.psi_rad, fast.north_ft, fast.east_ft, fast.altitude_ft) == \
        (ref.psi_rad, ref.north_ft, ref.east_ft, ref.altitude_ft)
    assert navigation_kernel.trajectory(fast, x1, 750.0) == ref.trajectory(x1, 750.0)
    assert navigation_kernel.trajectory_values(fast, x1, 750.0) == dataclasses.astuple(ref.trajectory(x1, 750.0))


@pytest.mark.parametrize("generator", ["fgwinds", "numpy"])
def test_truth_kernel_in_turbulence_equals_the_reference(trim, derivatives_for, generator):
    """MIL-F-8785C turbulence (severe) and a 1-cosine gust: the sub-steps' samples drawn first, the
    correction computed in the kernel, against step_reference's per-sub-step Python."""
    gust = Gust(t_s=0.05, north_fps=-15.0, east_fps=25.0, down_fps=-30.0, ramp_s=0.1, hold_s=0.05, decay_s=0.1)
    settings_ = AtmosphereSettings(turbulence="milspec", severity=6, windspeed_20ft_fps=45.0, gusts=(gust,),
                                   truth_generator=generator)
    ref, fast = TruthModelPlant(derivatives_for), TruthModelPlant(derivatives_for)
    for plant in (ref, fast):  # two of them (a deep copy would share the generator's closure)
        plant.set_atmosphere(settings_, 11)
        plant.reset(trim)
    assert ref.disturbance is not None and ref.disturbance.turb is not None
    commands = [(trim.surfaces_rad[0] + 0.02 * math.sin(i / 3), 0.1 * math.sin(i / 5), -0.03) for i in range(40)]
    _assert_same_flight(ref, fast, commands[:20], 0.01)
    ref.apply_failure("rudder", 0.5)
    fast.apply_failure("rudder", 0.5)
    _assert_same_flight(ref, fast, commands[20:], 0.01)
    assert fast.state() == fast.state_reference() == ref.state_reference()


def test_plant_state_from_values_is_the_constructors():
    """PlantState.from_values (what both plants build at 100 Hz) gives the state the dataclass's own
    constructor gives for the same values in field order: every field, equality, frozen, a fresh
    ``extra``; a wrong count is refused saying how many it needs."""
    from aircraft.condition import PlantState
    names = [f.name for f in dataclasses.fields(PlantState) if f.name != "extra"]
    values = tuple(float(i) + 0.5 for i in range(len(names)))
    fast, slow = PlantState.from_values(values), PlantState(*values)
    assert fast == slow and repr(fast) == repr(slow)
    assert [getattr(fast, n) for n in names] == list(values)
    assert dataclasses.asdict(fast) == dataclasses.asdict(slow)
    assert fast.extra == {} and fast.extra is not PlantState.from_values(values).extra
    with pytest.raises(dataclasses.FrozenInstanceError):
        fast.t_s = 1.0
    assert dataclasses.replace(fast, t_s=9.0).t_s == 9.0
    with pytest.raises(TypeError, match=f"needs {len(names)} values"):
        PlantState.from_values(values[:-1])


def test_truth_plant_state_fields_by_name(trim, derivatives_for):
    """The truth plant's state (built by position: PlantState.from_values) holds each value under its
    own name: every field distinct, checked against the sources by name."""
    from aircraft.navigation import Trajectory
    plant = TruthModelPlant(derivatives_for)
    plant.reset(trim)
    plant.t_s = 0.125
    tr = Trajectory(psi_stab_rad=21.0, gamma_rad=22.0, tas_fps=23.0, north_ft=24.0, east_ft=25.0,
                    altitude_ft=26.0, latitude_deg=27.0, longitude_deg=28.0)
    s = plant._plant_state(1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, (8.0, 9.0, 10.0), (11.0, 12.0, 13.0), 14.0,
                           dataclasses.astuple(tr))
    assert (s.t_s, s.p_stab_rad_s, s.q_stab_rad_s, s.r_stab_rad_s, s.alpha_stab_rad, s.beta_rad) == \
        (0.125, 1.0, 2.0, 3.0, 4.0, 5.0)
    assert (s.theta_stab_rad, s.phi_stab_rad) == (6.0, 7.0)
    assert (s.elevator_rad, s.aileron_rad, s.rudder_rad) == (8.0, 9.0, 10.0)
    assert (s.elevator_rate_rad_s, s.aileron_rate_rad_s, s.rudder_rate_rad_s) == (11.0, 12.0, 13.0)
    assert s.alpha_body_rad == 4.0 + trim.alpha_body_rad and s.mach == trim.condition.mach
    assert (s.altitude_ft, s.nz_g, s.surfaces_saturated, s.rate_limited) == \
        (26.0, 14.0, plant.actuators.saturation_events, (False, False, False))
    assert (s.psi_stab_rad, s.gamma_rad, s.tas_fps, s.north_ft, s.east_ft, s.latitude_deg, s.longitude_deg) == \
        (21.0, 22.0, 23.0, 24.0, 25.0, 27.0, 28.0)
