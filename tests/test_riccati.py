"""The compiled per-step kernels (controller/riccati.py, controller/matrix_kernels.py) against their references: the matrix
exponential against scipy.linalg.expm, the Riccati horizon LQ against the condensed normal
equations (HorizonLQ.solve_dense), which tests/test_controller.py checks against an independent QP."""

import dataclasses

import numpy as np
import pytest
import scipy.linalg

from controller.design_model import discretize
from controller.linearization import linearize
from controller.lq import HorizonLQ
from controller.matrix_kernels import expm
from controller.settings import ControllerSettings

FIELDS = ("u_rad", "du_dr", "rates_rad_s", "drates_dr", "deflections_rad", "ddefl_dr")


@pytest.mark.parametrize("norm1", [1e-3, 0.1, 0.5, 1.5, 4.0, 40.0])
def test_expm_equals_scipy_for_every_pade_degree(norm1):
    """norm1 from far below theta_7 (no scaling) to 40 (six squarings)."""
    rng = np.random.default_rng(7)
    for _ in range(10):
        a = rng.normal(size=(12, 12))
        a *= norm1 / np.abs(a).sum(axis=0).max()
        ref = scipy.linalg.expm(a)
        assert np.max(np.abs(expm(a) - ref)) <= 1e-13 * max(1.0, np.max(np.abs(ref)))


def test_expm_of_the_design_model_is_exact_zoh(derivatives):
    """A non-contiguous input (as sliced) and the ZOH blocks: Ad of the actuators is exp(-dt/tau)."""
    settings = ControllerSettings()
    lin = linearize(derivatives, np.array([-1.2, 0.2, 0.1, 0.08, 0.02]), 0.1, 0.6)
    model = discretize(lin, settings.actuator_tau_s, settings.dt_s)
    tau = np.asarray(settings.actuator_tau_s)
    assert np.allclose(np.diag(model.ad)[5:], np.exp(-settings.dt_s / tau), rtol=1e-14)
    assert np.all(model.ad[5:, :5] == 0.0)


def _cases(derivatives, seed=11, n=12):
    rng = np.random.default_rng(seed)
    settings = ControllerSettings()
    for i in range(n):
        x = np.array([rng.uniform(-2.5, 2.5), rng.uniform(-0.5, 0.5), rng.uniform(-0.8, 0.8),
                      rng.uniform(-0.2, 0.2), rng.uniform(-0.15, 0.15)])
        lin = linearize(derivatives, x, rng.uniform(-0.5, 0.5), rng.uniform(-2.0, 2.0))
        model = discretize(lin, settings.actuator_tau_s, settings.dt_s)
        xi0 = np.concatenate([x, rng.uniform(-0.2, 0.2, 3)])
        z0 = rng.uniform(-0.05, 0.05, 3)
        held = np.array([rng.uniform(-2.5, 2.5), rng.uniform(-0.1, 0.2), rng.uniform(-0.1, 0.1)])
        ref = held if i % 2 else held + rng.normal(size=(settings.horizon_steps, 3)) * [0.3, 0.02, 0.01]
        yield model, lin, xi0, z0, ref, bool(i % 3)


@pytest.mark.parametrize("terminal_cost", ["none", "dare"])
def test_riccati_equals_condensed_normal_equations(derivatives, terminal_cost):
    lq = HorizonLQ(ControllerSettings(terminal_cost=terminal_cost))
    for model, lin, xi0, z0, ref, roll_stick in _cases(derivatives):
        fast = lq.solve(model, lin, xi0, z0, ref, roll_stick)
        dense = lq.solve_dense(model, lin, xi0, z0, ref, roll_stick)
        for name in FIELDS:
            a, b = getattr(fast, name), getattr(dense, name)
            assert a.shape == b.shape, name
            assert np.max(np.abs(a - b)) <= 1e-10 * max(1.0, np.max(np.abs(b))), (name, np.max(np.abs(a - b)))
        f, fz = lq.first_move_gains(model, lin, roll_stick)
        fd, fzd = lq.first_move_gains_dense(model, lin, roll_stick)
        assert np.allclose(f, fd, rtol=1e-10, atol=1e-10 * np.abs(fd).max())
        assert np.allclose(fz, fzd, rtol=1e-10, atol=1e-10 * np.abs(fzd).max())


def test_riccati_horizon_length_follows_settings(derivatives):
    """N other than the paper's 20 (the kernel takes N from the reference)."""
    for n in (1, 5, 37):
        lq = HorizonLQ(ControllerSettings(horizon_steps=n))
        model, lin, xi0, z0, ref, rs = next(_cases(derivatives))
        ref = np.asarray(ref)[:n] if np.ndim(ref) == 2 and n <= 20 else np.tile(np.atleast_2d(ref)[0], (n, 1))
        a, b = lq.solve(model, lin, xi0, z0, ref, rs), lq.solve_dense(model, lin, xi0, z0, ref, rs)
        assert a.u_rad.shape == (n, 3)
        assert np.allclose(a.du_dr, b.du_dr, rtol=1e-10, atol=1e-12)
        assert np.allclose(a.u_rad, b.u_rad, rtol=1e-10, atol=1e-12)


def test_a_signal_during_a_kernel_call_stays_a_keyboard_interrupt():
    """A handler's KeyboardInterrupt landing while numba boxes a result came out as a SystemError
    (a SIGINT mid-run was recorded as a crash); the wrapped kernels re-raise it as itself."""
    import gc
    import signal

    from controller import matrix_kernels, riccati

    class Stop(KeyboardInterrupt):
        pass

    def handler(signum, frame):
        raise Stop()

    riccati.warm_up()
    args = (np.eye(8), np.vstack([np.zeros((5, 3)), np.eye(3)]), np.zeros(8), np.ones((5, 5)), np.ones((5, 3)), np.zeros(5),
            np.zeros(8), np.zeros(3), np.zeros((20, 3)), np.ones(14), 0.01, np.zeros((11, 11)), np.zeros((11, 4)),
            np.ones(3))
    previous = signal.signal(signal.SIGALRM, handler)
    caught = []
    gc_was_enabled = gc.isenabled()
    gc.disable()  # the handler must not land in a garbage-collector callback (hypothesis installs one)
    try:
        for trial in range(60):
            try:  # the timer set inside: on a loaded machine it can fire before the next bytecode
                signal.setitimer(signal.ITIMER_REAL, 0.0003 + 1e-5 * trial)
                for _ in range(10 ** 6):
                    riccati.horizon(*args)
                    matrix_kernels.expm_checked(np.zeros((12, 12)))
            except BaseException as exc:  # noqa: BLE001 - the point is which exception arrives
                caught.append(type(exc))
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)
        if gc_was_enabled:
            gc.enable()
    assert caught and set(caught) == {Stop}, set(caught)



def test_riccati_refuses_a_model_without_the_actuators_zoh_structure(derivatives):
    """The recursion skips the structural zeros of Ad/Bd/cd's actuator rows: a model that has
    something there (here an actuator coupled to P) is refused, not solved wrongly."""
    lq = HorizonLQ(ControllerSettings())
    model, lin, xi0, z0, ref, rs = next(_cases(derivatives))
    lq.solve(model, lin, xi0, z0, ref, rs)
    for name, idx in (("ad", (6, 0)), ("bd", (5, 1)), ("cd", (7,))):
        arr = getattr(model, name).copy()
        arr[idx] = 1e-3
        bad = dataclasses.replace(model, **{name: arr})
        with pytest.raises(ValueError, match="actuator"):
            lq.solve(bad, lin, xi0, z0, ref, rs)
