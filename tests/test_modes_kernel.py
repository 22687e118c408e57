"""controller.modes_kernel (the frozen-time modes row compiled) against its numpy references, bit for bit:
controller.analysis.modes_row compiled against compiled=False (linearize, discretize, closed_loop_modes),
the law's compiled frozen_time_gains against _frozen_time_gains_reference (linearize, discretize,
HorizonLQ.first_move_gains), and the loop kernel on synthetic loops for numpy.linalg.eig's branches
(all poles real, repeated poles at 1)."""

import dataclasses
import functools
import math

import numpy as np
import pytest

from aircraft.damage import Damage
from controller import modes_kernel, numpy_lapack
from controller.analysis import closed_loop_modes, modes_row
from controller.design_model import DiscreteModel
from controller.law import RecedingHorizonController
from controller.protocol import PilotCommand
from controller.settings import ControllerSettings

pytestmark = pytest.mark.skipif(not numpy_lapack.AVAILABLE, reason="numpy's LAPACK symbols not found")
DT = 0.01
TAU = ControllerSettings().actuator_tau_s
DAMAGES = (Damage(), Damage(rudder=0.5), Damage(rudder=0.0), Damage(aileron=0.3, elevator=0.5))


@functools.lru_cache(maxsize=1)
def _blas_sums_with_fma() -> bool:
    """Whether numpy's matmul here rounds each short dot product as one FMA chain (as OpenBLAS's Haswell
    kernels: the kernel copies that order; tests/test_plant_kernels.py has the same probe)."""
    a = np.array([[1.0, 1.0 + 2.0 ** -30, 0.0]] * 3)
    b = np.array([[-1.0] * 3, [1.0 - 2.0 ** -30] * 3, [0.0] * 3])
    return bool((a @ b)[0, 0] == -(2.0 ** -60))


def _assert_same(got, ref):
    got, ref = np.asarray(got, dtype=float), np.asarray(ref, dtype=float)
    if _blas_sums_with_fma():
        np.testing.assert_array_equal(got, ref)
    else:  # another BLAS: the reference's products round otherwise
        np.testing.assert_allclose(got, ref, rtol=1e-9, atol=1e-12)


def _state(rng) -> tuple:
    x = (rng.uniform(-3.0, 3.0), rng.uniform(-0.6, 0.6), rng.uniform(-0.6, 0.6), rng.uniform(-0.3, 0.4),
         rng.uniform(-0.25, 0.25))
    return x, rng.uniform(-0.8, 0.8), rng.uniform(-3.1, 3.1)


@dataclasses.dataclass(frozen=True)
class _Measured:
    """What frozen_time_gains and the modes row read of a measured PlantState."""

    fast_state: tuple
    theta_stab_rad: float
    phi_stab_rad: float


def _law_states(derivatives_for, n=60):
    """(law, measured state, pilot, plant derivative set): random states of the roll's envelope and beyond,
    the law told of a failure or not, the plant damaged or not, roll stick on and off."""
    rng = np.random.default_rng(26)
    laws = {}
    for i in range(n):
        law_damage = DAMAGES[i % len(DAMAGES)]
        plant_damage = DAMAGES[(i // 2) % len(DAMAGES)]
        if law_damage not in laws:
            law = RecedingHorizonController(ControllerSettings(), derivatives_for)
            law.derivatives = derivatives_for(law_damage)
            laws[law_damage] = law
        x, theta, phi = _state(rng)
        pilot = PilotCommand(2.1 if i % 3 else 0.0, 0.0, 0.0)
        yield laws[law_damage], _Measured(x, theta, phi), pilot, derivatives_for(plant_damage)


def test_the_laws_compiled_gains_are_its_python_ones(derivatives_for):
    for law, state, pilot, _ in _law_states(derivatives_for):
        gains = law.frozen_time_gains(state, pilot)
        ref = law._frozen_time_gains_reference(state, pilot.p_rad_s != 0.0)
        np.testing.assert_array_equal(gains.f, ref.f)  # no BLAS product on either path
        np.testing.assert_array_equal(gains.f_z, ref.f_z)


def test_the_compiled_row_is_the_numpy_reference_on_the_laws_loops(derivatives_for):
    rows = 0
    for law, state, pilot, plant in _law_states(derivatives_for):
        gains = law.frozen_time_gains(state, pilot)
        args = (gains.f, gains.f_z, plant, state.fast_state, state.theta_stab_rad, state.phi_stab_rad, TAU, DT)
        got, model = modes_row(*args)
        ref, ref_model = modes_row(*args, compiled=False)
        assert type(got[2]) is int and got[2] == ref[2]
        _assert_same(got, ref)
        for name in ("ad", "bd"):  # no BLAS product in Ad, Bd
            np.testing.assert_array_equal(getattr(model, name), getattr(ref_model, name))
        # c = f0 - A x0 is numpy's dgemv, summed in the BLAS kernel's order (the kernel copies this machine's);
        # it enters cd only, which no value of the row uses
        np.testing.assert_allclose(model.cd, ref_model.cd, rtol=1e-12, atol=1e-15)
        rows += 1
    assert rows == 60


def _synthetic(rng, real_poles: bool):
    ad = np.zeros((8, 8))
    if real_poles:  # triangular: real poles only (numpy.linalg.eig returns real arrays)
        ad[np.triu_indices(8)] = rng.normal(scale=0.3, size=36)
        ad[np.diag_indices(8)] = rng.uniform(0.2, 1.05, size=8)
    else:
        ad = rng.normal(scale=0.4, size=(8, 8))
    bd = rng.normal(scale=0.1, size=(8, 3))
    f = rng.normal(scale=0.5, size=(3, 8)) * (0.0 if real_poles else 1.0)  # f = fz = 0 keeps the poles real
    fz = rng.normal(scale=0.5, size=(3, 3)) * (0.0 if real_poles else 1.0)
    return ad, bd, f, fz


@pytest.mark.parametrize("real_poles", [True, False])
def test_the_loop_kernel_follows_numpys_eig_branches(real_poles):
    """All poles real (numpy's eig then returns real arrays: dgesv, not zgesv) and unstable loops;
    with f = 0 the integrators are three poles at exactly 1, held."""
    rng = np.random.default_rng(7 if real_poles else 8)
    for _ in range(40):
        ad, bd, f, fz = _synthetic(rng, real_poles)
        status, got = modes_kernel.loop_row(ad, bd, f, fz, np.array([0, 3, 4]), DT)
        assert status == 0
        m = closed_loop_modes(f, fz, DiscreteModel(ad=ad, bd=bd, cd=np.zeros(8), dt_s=DT))
        if real_poles:
            assert np.isrealobj(np.linalg.eig(np.eye(3))[0]) and np.all(m.eigenvalues.imag == 0.0)
        ref = (m.spectral_radius, m.max_real_s_1_s, m.unstable_modes, m.min_damping, m.least_damped_freq_rad_s,
               m.max_real_aircraft_s_1_s, m.max_real_non_integrator_s_1_s, m.max_real_integrator_s_1_s,
               *m.dutch_roll.row())
        _assert_same(got, ref)


def test_a_non_finite_plant_model_raises_as_the_reference(derivatives_for):
    """The kernel refuses it (status 1) and the numpy reference runs, raising numpy's error as before."""
    bad = dataclasses.replace(derivatives_for(Damage()), c_l_p=math.nan)
    f, fz = np.zeros((3, 8)), np.zeros((3, 3))
    for compiled in (True, False):
        with pytest.raises(np.linalg.LinAlgError, match="infs or NaNs"):
            modes_row(f, fz, bad, (0.1, 0.0, 0.0, 0.05, 0.0), 0.0, 0.5, TAU, DT, compiled=compiled)


def test_numpys_own_gemm_and_gesv_give_numpys_bits():
    """controller.numpy_lapack's matmul and solve (numpy's OpenBLAS called from numba) against numpy's @ and
    linalg.solve/inv, real and complex, at the loop's sizes: equal bit for bit (the same library)."""
    rng = np.random.default_rng(5)
    for _ in range(200):
        a, b = rng.normal(size=(3, 11)), rng.normal(size=(11, 11))
        v = rng.normal(size=(11, 11)) + 1j * rng.normal(size=(11, 11))
        x = rng.normal(size=(11, 3))
        np.testing.assert_array_equal(numpy_lapack.matmul_real(a, b), a @ b)
        np.testing.assert_array_equal(numpy_lapack.matmul_complex(a.astype(complex), v), a @ v)
        np.testing.assert_array_equal(numpy_lapack.solve_complex(v, x.astype(complex))[1], np.linalg.solve(v, x))
        np.testing.assert_array_equal(numpy_lapack.solve_real(b, x)[1], np.linalg.solve(b, x))
        np.testing.assert_array_equal(numpy_lapack.inverse_complex(v)[1], np.linalg.inv(v))
        info, real, wr, wi, vr = numpy_lapack.eig(b)
        lam, _ = np.linalg.eig(b)
        assert info == 0 and not real
        np.testing.assert_array_equal(wr + 1j * wi, lam)
    assert numpy_lapack.solve_real(np.zeros((3, 3)), np.eye(3))[0] > 0  # singular: LAPACK's info, numpy raises


def test_the_kernels_call_numpys_routines_under_our_own_names():
    """numba's cached kernels keep a routine's name, not its address: the names are ours (the same for every
    numpy build), each bound to the routine of the numpy loaded now (its OpenBLAS, found through dlsym)."""
    import llvmlite.binding as ll
    for routine, (build_name, address) in numpy_lapack._ADDRESSES.items():
        alias = numpy_lapack._names[routine]
        assert alias == f"vvroll_numpy_{routine}" and alias != build_name
        assert ll.address_of_symbol(alias) == address == ll.address_of_symbol(build_name)
