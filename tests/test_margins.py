"""Frozen-time disk margins (controller.margins): a loop whose margins are known in closed form, the
kernel against python-control's control.disk_margins on the law's own loops, and what a gain margin
means (the loop scaled by it stays stable, a little beyond it goes unstable)."""

import math

import numpy as np
import pytest

import control
from aircraft.damage import Damage
from controller import margins
from controller.analysis import closed_loop_matrix, first_move_gains
from controller.design_model import DiscreteModel, discretize
from controller.linearization import linearize
from controller.lq import HorizonLQ
from controller.settings import ControllerSettings

DT = 0.01


def _delay_loops(ks):
    """Decoupled one-step-delay loops L_i(z) = k_i / z: closed-loop pole z = -k_i; |S_i - 1/2| =
    |z - k| / (2 |z + k|) peaks at z = -1 (the Nyquist frequency), so alpha_i = 2 (1 - k) / (1 + k),
    disk gain margin 20 log10(1 / k) dB (equal to the classical one: the loop k/z is unstable from
    gain 1/k) and disk phase margin 2 atan((1 - k) / (1 + k))."""
    n = len(ks)
    return margins.Loop(a=np.zeros((n, n)), b=np.eye(n), c=np.diag(ks), dt_s=DT)


def test_disk_margins_of_a_delay_loop_equal_the_closed_form():
    ks = (0.25, 0.5, 0.8)
    m = margins.loop_margins(_delay_loops(ks))
    for k, gm, pm in zip(ks, m.gm_db, m.pm_deg):
        assert gm == pytest.approx(20.0 * math.log10(1.0 / k), rel=1e-9)
        assert pm == pytest.approx(math.degrees(2.0 * math.atan((1.0 - k) / (1.0 + k))), rel=1e-9)
    # decoupled loops: mu of a diagonal matrix is its largest entry, the multi-loop margin the least one
    assert m.gm_multi_db == pytest.approx(min(m.gm_db), rel=1e-9)
    assert m.pm_multi_deg == pytest.approx(min(m.pm_deg), rel=1e-9)
    assert m.multi_freq_rad_s == pytest.approx(math.pi / DT, rel=1e-9)


def test_disk_margins_of_a_delay_loop_from_python_control_too():
    """The same closed form from control.disk_margins itself (the library the kernel copies)."""
    for k in (0.25, 0.5):
        loop = _delay_loops((k,))
        dm, dgm, dpm = control.disk_margins(loop.statespace(), margins.frequency_grid(DT))
        assert dgm == pytest.approx(20.0 * math.log10(1.0 / k), rel=1e-9)
        assert dpm == pytest.approx(math.degrees(2.0 * math.atan((1.0 - k) / (1.0 + k))), rel=1e-9)


def _law_loops(derivatives_for):
    """The law's frozen-time loops: at the design point's turn and mid-roll, intact and with the rudder
    halved (told and not told), roll stick on and off."""
    settings = ControllerSettings()
    lq = HorizonLQ(settings)
    states = [(np.zeros(5), 0.0, math.radians(72.0)),
              (np.array([-1.2, 0.05, 0.1, 0.01, -0.004]), 0.05, math.radians(10.0))]
    for x, theta, phi in states:
        for law_state, plant_state in ((Damage(), Damage()), (Damage(rudder=0.5), Damage(rudder=0.5)),
                                       (Damage(), Damage(rudder=0.5))):
            lin = linearize(derivatives_for(law_state), x, theta, phi)
            model = discretize(lin, settings.actuator_tau_s, DT)
            plant = discretize(linearize(derivatives_for(plant_state), x, theta, phi), settings.actuator_tau_s, DT)
            for roll_stick in (True, False):
                f, fz = first_move_gains(lq, model, lin, roll_stick)
                yield f, fz, plant


def test_the_loop_closes_into_the_frozen_time_closed_loop(derivatives_for):
    """Closing the broken loop gives the poles of controller.analysis (the same law, other state order)."""
    for f, fz, plant in _law_loops(derivatives_for):
        loop = margins.loop_at_inputs(f, fz, plant)
        got = np.sort_complex(np.linalg.eigvals(loop.a - loop.b @ loop.c))
        want = np.sort_complex(np.linalg.eigvals(closed_loop_matrix(f, fz, plant, DT)))
        assert np.max(np.abs(got - want)) < 1e-12


def test_kernel_equals_control_disk_margins_on_the_laws_loops(derivatives_for):
    """On the grid (no refinement) the kernel gives control.disk_margins' numbers: loop at a time from
    the SISO loop with the other two closed, multi-loop from the 3x3 loop (slycot's AB13MD)."""
    omega = margins.frequency_grid(DT)
    loops = list(_law_loops(derivatives_for))
    for f, fz, plant in loops[::3]:  # 4 of the 12: each python-control call costs ~0.1 s
        loop = margins.loop_at_inputs(f, fz, plant)
        got = margins.loop_margins(loop, omega, refine=False)
        for i in range(3):
            _, gm, pm = control.disk_margins(margins.single_loop(loop, i), omega)
            assert got.gm_db[i] == pytest.approx(gm, rel=1e-9)
            assert got.pm_deg[i] == pytest.approx(pm, rel=1e-9)
        _, gm, pm = control.disk_margins(loop.statespace(), omega)
        assert got.gm_multi_db == pytest.approx(gm, rel=1e-9)
        assert got.pm_multi_deg == pytest.approx(pm, rel=1e-9)
        refined = margins.loop_margins(loop, omega)  # refinement can only find a worse frequency
        assert all(r <= g + 1e-12 for r, g in zip(refined.gm_db + (refined.gm_multi_db,),
                                                   got.gm_db + (got.gm_multi_db,)))


def test_a_gain_inside_the_disk_margin_keeps_the_loop_stable(derivatives_for):
    """The meaning of the number: each surface's loop multiplied by any gain inside its disk gain margin
    stays stable (the disk margin is a lower bound on the classical one)."""
    for f, fz, plant in list(_law_loops(derivatives_for))[::2]:
        loop = margins.loop_at_inputs(f, fz, plant)
        m = margins.loop_margins(loop)
        for i, gm in enumerate(m.gm_db):
            for g in (10 ** (0.999 * gm / 20.0), 10 ** (-0.999 * gm / 20.0)):
                e = np.eye(3)
                e[i, i] = g
                assert np.max(np.abs(np.linalg.eigvals(loop.a - loop.b @ e @ loop.c))) < 1.0


def test_rudder_gain_margin_after_the_rudder_loss_is_two_db(derivatives_for):
    """Measured: after the 50 % rudder loss (law told) in the -72 deg turn the rudder loop's disk gain
    margin is ~2.0 dB, and the loop does go unstable just beyond its classical margin (~2.2 dB,
    x1.28): the number is not an artefact of the disk's conservatism."""
    settings = ControllerSettings()
    lin = linearize(derivatives_for(Damage(rudder=0.5)), np.zeros(5), 0.0, math.radians(-72.0))
    model = discretize(lin, settings.actuator_tau_s, DT)
    f, fz = first_move_gains(HorizonLQ(settings), model, lin, False)
    loop = margins.loop_at_inputs(f, fz, model)
    m = margins.loop_margins(loop)
    assert 1.8 < m.gm_db[2] < 2.2 and m.pm_deg[2] < 15.0
    rho = {g: np.max(np.abs(np.linalg.eigvals(loop.a - loop.b @ np.diag([1, 1, g]) @ loop.c))) for g in (1.26, 1.35)}
    assert rho[1.26] < 1.0 < rho[1.35]


def test_a_nominally_unstable_loop_has_no_margin():
    m = margins.loop_margins(_delay_loops((0.5, 1.5, 0.2)))
    assert not m.nominally_stable
    assert m.least_gm_db == 0.0 and m.least_pm_deg == 0.0


def test_gain_phase_conversion_is_python_controls():
    """alpha -> (dB, deg) as control.disk_margins converts it (skew 0), including alpha >= 2."""
    for k in (0.1, 0.6, 0.95):
        alpha = 2 * (1 - k) / (1 + k)
        gm, pm = margins.gain_phase(alpha)
        assert gm == pytest.approx(20 * math.log10(1 / k)) and pm == pytest.approx(math.degrees(2 * math.atan(alpha / 2)))
    gm, pm = margins.gain_phase(3.0)
    assert math.isinf(gm) and pm == pytest.approx(math.degrees(2 * math.atan(1.5)))


def test_the_compiled_sweeps_equal_the_numpy_reference_on_the_laws_loops(derivatives_for):
    """controller.margins_kernel (the default) against loop_margins' numpy sweeps (compiled=False), refined,
    on the law's 12 loops: the same frequencies picked, the same numbers to rounding (AB13MD amplifies the
    1e-16 differences of S - I/2 to at most ~5e-10 relative: measured over 460 loops of 10 runs)."""
    for f, fz, plant in _law_loops(derivatives_for):
        loop = margins.loop_at_inputs(f, fz, plant)
        got, want = margins.loop_margins(loop), margins.loop_margins(loop, compiled=False)
        assert got.nominally_stable == want.nominally_stable
        assert np.allclose(got.row(), want.row(), rtol=1e-9, atol=0.0, equal_nan=True)
    unstable = margins.loop_margins(_delay_loops((0.5, 1.5, 0.2)))
    assert not unstable.nominally_stable and unstable.least_gm_db == 0.0


def test_the_kernels_largest_singular_value_is_the_svds():
    """The closed-form sigma_max of 3x3 complex matrices that ranks the frequencies, against numpy's SVD
    over six decades of scale, and on a rank-one and a scaled identity (repeated roots)."""
    from controller.margins_kernel import _sigma_max
    rng = np.random.default_rng(3)
    for _ in range(2000):
        m = (rng.normal(size=(3, 3)) + 1j * rng.normal(size=(3, 3))) * 10.0 ** rng.uniform(-3, 3)
        assert _sigma_max(m) == pytest.approx(np.linalg.svd(m, compute_uv=False)[0], rel=1e-13)
    v = np.array([1.0, 2.0j, -0.5])
    assert _sigma_max(np.outer(v, v.conj())) == pytest.approx(np.linalg.norm(v) ** 2, rel=1e-13)
    assert _sigma_max(2.5 * np.eye(3, dtype=complex)) == pytest.approx(2.5, rel=1e-14)


def test_ab13md_at_one_of_the_two_peaks_is_the_larger_of_both(derivatives_for, monkeypatch):
    """worst_of_two gives what calling AB13MD at both multi-loop peaks and keeping the larger gives (the bound
    and which point), bit for bit, on the law's loops and on random 3x3 matrices, calling it once where the
    balanced bounds settle it; and AB13MD is not above the balanced bound beyond AB13MD_OVER_BALANCED."""
    from controller import margins_kernel
    pairs = []
    for f, fz, plant in _law_loops(derivatives_for):
        k = margins.SensitivityKernel(margins.loop_at_inputs(f, fz, plant))
        if np.max(np.abs(k.poles)) < 1.0:
            out = margins_kernel.sweeps(k.poles, k.cv, k.vib, DT, margins.frequency_grid(DT), margins.N_REFINE)
            pairs.append((out[2], out[3]))
    n_law = len(pairs)
    rng = np.random.default_rng(9)
    for _ in range(200):  # nearby random pairs: either may be the larger
        m = rng.normal(size=(3, 3)) + 1j * rng.normal(size=(3, 3))
        pairs.append((m, m + 0.02 * (rng.normal(size=(3, 3)) + 1j * rng.normal(size=(3, 3)))))
    calls = []
    real = margins._ab13md
    monkeypatch.setattr(margins, "_ab13md", lambda m: calls.append(1) or real(m))
    picked_fine = 0
    for i, (st_grid, st_fine) in enumerate(pairs):
        if i == n_law:
            law_calls = len(calls)
        bal = [margins_kernel._balanced(m.copy()) for m in (st_grid, st_fine)]
        a_grid, a_fine = real(st_grid), real(st_fine)
        assert a_grid <= bal[0] * (1.0 + margins.AB13MD_OVER_BALANCED)
        assert a_fine <= bal[1] * (1.0 + margins.AB13MD_OVER_BALANCED)
        want = (a_fine, True) if a_fine > a_grid else (a_grid, False)
        assert margins.worst_of_two(st_grid, st_fine, *bal) == want
        picked_fine += want[1]
    assert 0 < picked_fine < len(pairs)
    assert law_calls < 1.3 * n_law  # mostly one call of two on the law's loops


def test_the_compiled_margins_row_is_loop_margins_bit_for_bit(derivatives_for):
    """disk_margins' one-call path (loop, sensitivity by numpy's own dgeev/gemm/gesv, sweeps, worst_of_two)
    against loop_margins(loop_at_inputs(...)) on the law's loops and on synthetic ones: random gains around
    stable and unstable plants, and plants whose loop has only real poles (numpy's real eig branch)."""
    from controller import numpy_lapack
    if not numpy_lapack.AVAILABLE:
        pytest.skip("numpy's LAPACK symbols not found")
    cases = list(_law_loops(derivatives_for))
    rng = np.random.default_rng(11)
    for i in range(30):
        ad = np.diag(rng.uniform(0.3, 0.99, 8)) + np.triu(rng.normal(scale=0.05, size=(8, 8)), 1)
        if i % 3 == 1:
            ad = ad + np.tril(rng.normal(scale=0.2, size=(8, 8)), -1)  # complex poles
        if i % 3 == 2:
            ad[0, 0] = 1.2  # unstable
        bd = rng.normal(scale=0.05, size=(8, 3))
        f, fz = rng.normal(scale=0.3, size=(3, 8)) * (i % 2), rng.normal(scale=0.3, size=(3, 3)) * (i % 2)
        cases.append((f, fz, DiscreteModel(ad=ad, bd=bd, cd=np.zeros(8), dt_s=DT)))
    stable = real_loops = 0
    for f, fz, plant in cases:
        loop = margins.loop_at_inputs(f, fz, plant)
        got, want = margins.disk_margins(f, fz, plant), margins.loop_margins(loop)
        assert got.nominally_stable == want.nominally_stable
        np.testing.assert_array_equal(np.array(got.row()).view(np.uint64), np.array(want.row()).view(np.uint64))
        stable += got.nominally_stable
        real_loops += np.isrealobj(np.linalg.eig(loop.a - loop.b @ loop.c)[0])
    assert 0 < stable < len(cases) and real_loops > 0
