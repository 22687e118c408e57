"""controller.design_kernel (the control step's compiled linearization + ZOH discretization) against
its Python references: controller.linearization.linearize and controller.design_model.discretize,
over random states, attitudes, derivative sets (each coefficient scaled independently) and the
optional pitch-stiffness kink on either side of the trim, with states on both sides of it."""

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from controller import design_kernel
from controller.design_model import discretize
from controller.linearization import linearize

TAU_S = np.array([0.05, 0.05, 0.05])

state = st.tuples(st.floats(-3.0, 3.0), st.floats(-1.0, 1.0), st.floats(-1.0, 1.0),
                  st.floats(-0.4, 0.4), st.floats(-0.3, 0.3))


def _assert_equal_to_reference(d, x, theta, phi, tau_s=TAU_S, dt_s=0.01):
    lin = linearize(d, np.array(x), theta, phi)
    model = discretize(lin, tau_s, dt_s)
    lin_k, model_k = design_kernel.design_model_at(design_kernel.pack(d), x, theta, phi, tau_s, dt_s)
    for name in ("a", "b", "c"):
        ref, got = getattr(lin, name), getattr(lin_k, name)
        assert got.shape == ref.shape and got.flags.c_contiguous
        assert np.max(np.abs(got - ref)) <= 1e-14 * max(1.0, np.max(np.abs(ref))), name
    for name in ("ad", "bd", "cd"):
        ref, got = getattr(model, name), getattr(model_k, name)
        assert got.shape == ref.shape and got.flags.c_contiguous
        assert np.max(np.abs(got - ref)) <= 1e-13 * max(1.0, np.max(np.abs(ref))), name
    assert model_k.dt_s == dt_s


@settings(max_examples=150, deadline=None)
@given(x=state, theta=st.floats(-1.2, 1.2), phi=st.floats(-3.1, 3.1),
       scales=st.lists(st.floats(0.3, 3.0), min_size=len(design_kernel.COEFFICIENTS),
                       max_size=len(design_kernel.COEFFICIENTS)))
def test_kernel_equals_linearize_and_discretize(derivatives, x, theta, phi, scales):
    d = dataclasses.replace(derivatives, **{name: getattr(derivatives, name) * s
                                            for name, s in zip(design_kernel.COEFFICIENTS, scales)})
    _assert_equal_to_reference(d, x, theta, phi)


@pytest.mark.parametrize("kink_rad", [0.12, -0.08])
@pytest.mark.parametrize("alpha_rad", [-0.2, -0.08, -0.05, 0.0, 0.1, 0.12, 0.2])
def test_kernel_follows_the_pitch_stiffness_kink(derivatives, kink_rad, alpha_rad):
    """Both sides of a kink above and below the trim: the slope in A and the moment in c."""
    d = dataclasses.replace(derivatives, alpha_kink_stab_rad=kink_rad,
                            c_m_alpha_beyond=0.3 * derivatives.c_m_alpha)
    _assert_equal_to_reference(d, (0.4, 0.1, -0.05, alpha_rad, 0.03), 0.2, 0.9)


def test_pack_marks_an_absent_kink_and_other_actuators(derivatives):
    assert derivatives.alpha_kink_stab_rad is None
    packed = design_kernel.pack(derivatives)
    assert packed.shape == (design_kernel.N_PACKED,)
    assert math.isnan(packed[design_kernel.KINK]) and math.isnan(packed[design_kernel.M_ALPHA_BEYOND])
    assert packed[design_kernel.G_U] == derivatives.g_ft_s2 / derivatives.u_bar_fps
    _assert_equal_to_reference(derivatives, (-1.5, 0.2, 0.3, 0.1, -0.05), 0.1, -1.0,
                               tau_s=np.array([0.02, 0.05, 0.1]), dt_s=0.02)
