"""The complete control law: one object, one verb (paper Fig. 1).

Every dt: prefilter the pilot commands, and preview the prefilters over the horizon for
the pilot input held (settings.reference_preview) -> relinearize the reduced model about
the measured state (Sec. III) -> discretize with actuators (Sec. IV A) (both in one compiled call,
controller.design_kernel) -> horizon LQ
(Sec. IV B, D) -> LP limiter relaxes the reference by a constant eps (Sec. IV E) -> apply
the first move of the relaxed optimum; integrators integrate the error against the relaxed
reference (so no anti-windup logic is needed, as the paper notes).

Integrator update, at the start of each step with the new measurement:
z_k = z_{k-1} + dt (r_relaxed_{k-1} - C x_k).

The design model's linearization (ControllerSettings.linearization; the ablations of the paper's
central idea, issue 22):
  "pointwise"        the paper: A, B and c = f(x_k) - A(x_k) x_k about the current state x_k (and
                     its theta, phi), every step;
  "frozen-jacobian"  A, B frozen at the trim state (the state ``reset`` was given), the affine term
                     c = f(x_k) - A_trim x_k evaluated at the current state, so the model's
                     prediction from x_k starts from the true f(x_k);
  "frozen"           A, B and c all at the trim state: a fixed LTI design model (a gain-scheduled
                     law at one point).
f is the reduced model's fast dynamics f11(X1) + f12(X2) with the surfaces at zero (aircraft.
reduced_model.fast_dynamics); "trim" uses the derivative set the law designs with at the time, so a
failure the law is told of is designed for at the trim state too.

The step runs in two compiled calls (controller.law_kernel) for the pointwise design model without a
terminal cost (the paper's law, and the failure-knowledge variants); ``_step_reference``, the same
step in Python around the design and Riccati kernels, flies the frozen linearizations and the DARE
terminal cost, and is what the compiled path is tested bit-equal to (tests/test_law_kernel.py). On
the compiled path the integrators and the prefilters' outputs live in the kernel's state array.

This class is a law of controller.protocol (reset, notify_failure, step, frozen_time_gains).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from aircraft.condition import PlantState, SurfaceCommand
from aircraft import reduced_model
from aircraft.damage import INTACT, Damage
from aircraft.derivatives import DerivativeSet
from controller import design_kernel, law_kernel, modes_kernel
from controller.design_model import N_XI, DiscreteModel, affine_input_map, discretize
from controller.limiter import NO_RELAXATION, CommandLimiter, LimiterResult
from controller.ident_settings import IdentificationSettings
from controller.model_guard import IdentificationSnapshot, IdentifiedModel
from controller.linearization import Linearization, linearize
from controller.lq import HorizonLQ, HorizonSolution
from controller.prefilters import FirstOrderFilter, RollFlyingQualitiesFilter, decay_powers
from controller.protocol import DerivativeSource, FrozenTimeGains, LawStep, PilotCommand
from controller.settings import LINEARIZATIONS, ControllerSettings

__all__ = ["LINEARIZATIONS", "ControlStep", "DerivativeSource", "PilotCommand", "RecedingHorizonController"]


@dataclass(frozen=True, kw_only=True)
class ControlStep(LawStep):
    """What one controller step produced.

    command: actuator commands (rad). reference_prefiltered / reference_relaxed: (P rad/s,
    alpha rad, beta rad) before and after the LP. eps = relaxed - prefiltered.
    horizon: the relaxed horizon solution (commands, rates, deflections over N steps).
    timings_ms: linearize, lq, limiter, lp_solve, identify, guard, total (wall ms).
    identification: what the identified model recorded (failure_knowledge "identified"), else None.
    """

    t_s: float
    command: SurfaceCommand
    pilot: PilotCommand
    reference_prefiltered: np.ndarray
    reference_relaxed: np.ndarray
    limiter: LimiterResult
    horizon: HorizonSolution
    integrators: np.ndarray
    model_failed: bool
    timings_ms: dict
    identification: IdentificationSnapshot | None = None


@dataclass(frozen=True)
class _TrimModel:
    """The design model at the trim state for one derivative set (the frozen variants): lin and
    model as the kernel gives them, gc (8x5) the zero-order hold of the affine term (cd = gc @ c)."""

    derivatives: DerivativeSet
    lin: Linearization
    model: DiscreteModel
    gc: np.ndarray


class RecedingHorizonController:
    """``step(measured state, pilot command) -> ControlStep``; plant-agnostic."""

    def __init__(self, settings: ControllerSettings, derivatives_for: DerivativeSource,
                 limiter: CommandLimiter | None = None):
        """``limiter``: a CommandLimiter built before for the same settings and horizon, to reuse (it
        holds the CVXPY problems and their canonical data, ~40 ms to build, and no state from one solve
        to the next); else one is built."""
        self.settings = settings
        self.derivatives_for = derivatives_for
        self.lq = HorizonLQ(settings)
        if limiter is not None and (limiter.settings != settings.limiter or limiter.rows != 3 * settings.horizon_steps):
            raise ValueError("the limiter given was built for other settings or another horizon")
        self.limiter = limiter or CommandLimiter(settings.limiter, settings.horizon_steps)
        pf = settings.prefilters
        self.roll_filter = RollFlyingQualitiesFilter(pf.roll_tau_apply_s, pf.roll_tau_arrest_s)
        self.alpha_filter = FirstOrderFilter(pf.alpha_tau_s)
        self.beta_filter = FirstOrderFilter(pf.beta_tau_s)
        self._tau_s = np.asarray(settings.actuator_tau_s, dtype=float)
        self._packed_for: DerivativeSet | None = None  # the set self._packed was packed from
        self._pointwise = settings.linearization == "pointwise"
        self._trim_model: _TrimModel | None = None
        # the compiled step (module docstring): its state, scratch and constants
        self._compiled = self._pointwise and settings.terminal_cost == "none"
        n = settings.horizon_steps
        self._mem = np.zeros(law_kernel.MEM_SIZE)
        self._stage_w, self._no_terminal = self.lq.stage_w, self.lq._no_terminal
        self._no_last = np.zeros(3)  # the first step's "last reference" (unused; writable: the kernel's one signature)
        self._ws = np.zeros(law_kernel.ws_size(n))
        self._ref_horizon = self._ws[law_kernel.REF:].reshape(n, 3)  # a view: this step's r_1..r_N
        self._cst = law_kernel.constants(settings.dt_s, pf.roll_tau_apply_s, pf.roll_tau_arrest_s, pf.alpha_tau_s,
                                         pf.beta_tau_s, settings.reference_preview, settings.actuator_tau_s)
        self._powers = np.array([decay_powers(tau, n - 1, settings.dt_s) for tau in
                                 (pf.roll_tau_apply_s, pf.roll_tau_arrest_s, pf.alpha_tau_s, pf.beta_tau_s)])
        design_kernel.warm_up()
        if self._compiled:
            law_kernel.warm_up()
        # frozen_time_gains in one compiled call but with the DARE terminal cost (built in Python): the kernel's
        # law data per roll_stick (HorizonLQ.first_move_gains's stage weights, no terminal weight, the horizon)
        self._gains_data = None
        self._gains_packed: tuple = (None, None)  # (set, design_kernel.pack(set)) of the set last designed on
        if settings.terminal_cost == "none":
            self._gains_data = {rs: (self.lq.stage_w[rs], self.lq._no_terminal[0], n) for rs in (True, False)}
            modes_kernel.warm_up()
        self._start(None, PilotCommand(0.0, 0.0, 0.0))

    def reset(self, trim: PlantState, pilot: PilotCommand) -> None:
        """Zero the integrators, start the prefilters at the given commands, intact model; ``trim``
        is the state the frozen linearizations are taken about (stability axes at the maneuver's
        start)."""
        self._start(trim, pilot)

    def _start(self, trim: PlantState | None, pilot: PilotCommand) -> None:
        self.trim = trim
        self._trim_model = None
        self.derivatives = self.derivatives_for(INTACT)
        self.z = np.zeros(3)
        self.last_reference: np.ndarray | None = None
        self.roll_filter.reset(pilot.p_rad_s)
        self.alpha_filter.reset(pilot.alpha_stab_rad)
        self.beta_filter.reset(pilot.beta_rad)
        self._mem[:] = (0.0, 0.0, 0.0, pilot.p_rad_s, pilot.alpha_stab_rad, pilot.beta_rad)  # z, prefilters
        self.pending_failure: tuple[float, Damage] | None = None  # (time it is learnt, s; damage)
        self.model_failed = False
        self.identified = (IdentifiedModel(self.derivatives, self.lq, self.settings,
                                           IdentificationSettings(estimator=self.settings.estimator))
                           if self.settings.failure_knowledge == "identified" else None)

    def notify_failure(self, t_s: float, state: Damage) -> None:
        """The plant's damage became ``state`` at t_s; what the model learns depends on
        failure_knowledge."""
        mode = self.settings.failure_knowledge
        if mode in ("never", "identified"):
            return
        delay = self.settings.failure_delay_s if mode == "delayed" else 0.0
        self.pending_failure = (t_s + delay, state)

    def _update_model(self, t_s: float) -> None:
        if self.pending_failure and t_s + 1e-9 >= self.pending_failure[0]:
            self.derivatives = self.derivatives_for(self.pending_failure[1])
            self.pending_failure = None
            self.model_failed = True

    def step(self, state: PlantState, pilot: PilotCommand) -> ControlStep:
        """The control for the measured ``state`` and the pilot's command now (module docstring)."""
        if self._compiled:
            return self._step_compiled(state, pilot)
        return self._step_reference(state, pilot)

    def _step_compiled(self, state: PlantState, pilot: PilotCommand) -> ControlStep:
        """``_step_reference`` with the integrators, prefilters, design model, horizon LQ and the
        limiter's inactive test in controller.law_kernel's two calls."""
        t0 = time.perf_counter()
        s = self.settings
        self._update_model(state.t_s)
        fast = state.fast_state
        if not all(map(math.isfinite, fast)):
            raise ValueError(f"non-finite measured state at t={state.t_s:.3f} s")
        roll_stick = abs(pilot.p_rad_s) > 0.0
        ident = None
        if self.identified is not None:
            self.derivatives, ident = self.identified.update(state, roll_stick=roll_stick)
        if self.derivatives is not self._packed_for:  # a new set: failure learnt, or identified
            self._packed, self._packed_for = design_kernel.pack(self.derivatives), self.derivatives
        p, q, r, alpha, beta = fast
        last = self.last_reference
        ref, z = law_kernel.prepare(self._mem, self._ws, self._packed, self._powers, self._cst,
                                    self._no_last if last is None else last, last is not None, p, q, r, alpha, beta,
                                    state.theta_stab_rad, state.phi_stab_rad, *state.surfaces_rad, pilot.p_rad_s,
                                    pilot.alpha_stab_rad, pilot.beta_rad)
        t1 = time.perf_counter()
        p_term, x_ss = self._no_terminal
        u, du, rates, drates, defl, ddefl, peak, finite = law_kernel.solve(self._mem, self._ws, self._stage_w[roll_stick],
                                                                           p_term, x_ss, self._cst)
        horizon = HorizonSolution(u, du, rates, drates, defl, ddefl)
        t2 = time.perf_counter()
        lim_s = s.limiter
        if not lim_s.enabled:
            lim = LimiterResult(np.zeros(3), "disabled", peak - lim_s.rate_limit_rad_s, 0.0)
        elif peak - lim_s.rate_limit_rad_s <= 0.0 and finite:  # CommandLimiter.limit's inactive test
            lim = LimiterResult(NO_RELAXATION, "inactive", peak - lim_s.rate_limit_rad_s, 0.0)
        else:
            lim = self.limiter.limit(rates, drates, self._ref_horizon if s.reference_preview else ref, state.t_s)
            if lim.status != "inactive":
                horizon = horizon.shifted(lim.eps)
        t3 = time.perf_counter()
        relaxed = ref + lim.eps
        self.last_reference = relaxed
        if self.identified is None:
            timings = {"linearize": 1e3 * (t1 - t0), "lq": 1e3 * (t2 - t1), "limiter": 1e3 * (t3 - t2),
                       "lp_solve": lim.solve_ms, "total": 1e3 * (time.perf_counter() - t0), "identify": 0.0,
                       "guard": 0.0, "identify_cpu": 0.0, "guard_cpu": 0.0}
        else:
            id_ms = self.identified.timings_ms
            timings = {"linearize": 1e3 * (t1 - t0) - id_ms["identify"] - id_ms["guard"], "lq": 1e3 * (t2 - t1),
                       "limiter": 1e3 * (t3 - t2), "lp_solve": lim.solve_ms, "total": 1e3 * (time.perf_counter() - t0),
                       "identify": id_ms["identify"], "guard": id_ms["guard"],
                       "identify_cpu": id_ms.get("identify_cpu", 0.0), "guard_cpu": id_ms.get("guard_cpu", 0.0)}
        return ControlStep(t_s=state.t_s, command=SurfaceCommand(*horizon.u_rad[0].tolist()), pilot=pilot,
                           reference_prefiltered=ref, reference_relaxed=relaxed, limiter=lim, horizon=horizon,
                           integrators=z, model_failed=self.model_failed, timings_ms=timings, identification=ident)

    def _step_reference(self, state: PlantState, pilot: PilotCommand) -> ControlStep:
        """The step in Python around the design and Riccati kernels (module docstring)."""
        t0 = time.perf_counter()
        s = self.settings
        self._update_model(state.t_s)
        fast = state.fast_state
        if not all(map(math.isfinite, fast)):
            raise ValueError(f"non-finite measured state at t={state.t_s:.3f} s")
        ident = None
        if self.identified is not None:
            self.derivatives, ident = self.identified.update(state, roll_stick=abs(pilot.p_rad_s) > 0.0)
        if self.last_reference is not None:
            self.z = self.z + s.dt_s * (self.last_reference - np.array((fast[0], fast[3], fast[4])))
        ref = np.array([self.roll_filter.step(pilot.p_rad_s, s.dt_s),
                        self.alpha_filter.step(pilot.alpha_stab_rad, s.dt_s),
                        self.beta_filter.step(pilot.beta_rad, s.dt_s)])

        if s.reference_preview:
            n = s.horizon_steps - 1
            ref_horizon = np.empty((n + 1, 3))
            ref_horizon[0] = ref
            ref_horizon[1:, 0] = self.roll_filter.preview(pilot.p_rad_s, n, s.dt_s)
            ref_horizon[1:, 1] = self.alpha_filter.preview(pilot.alpha_stab_rad, n, s.dt_s)
            ref_horizon[1:, 2] = self.beta_filter.preview(pilot.beta_rad, n, s.dt_s)
        else:
            ref_horizon = ref

        if self._pointwise:
            if self.derivatives is not self._packed_for:  # a new set: failure learnt, or identified
                self._packed, self._packed_for = design_kernel.pack(self.derivatives), self.derivatives
            lin, model = design_kernel.design_model_at(self._packed, fast, state.theta_stab_rad, state.phi_stab_rad,
                                                       self._tau_s, s.dt_s)
        else:
            lin, model = self._frozen_model(state)
        t1 = time.perf_counter()
        xi0 = np.array(fast + tuple(state.surfaces_rad))
        horizon = self.lq.solve(model, lin, xi0, self.z, ref_horizon, roll_stick=abs(pilot.p_rad_s) > 0.0)
        t2 = time.perf_counter()
        if s.limiter.enabled:
            lim = self.limiter.limit(horizon.rates_rad_s, horizon.drates_dr, ref_horizon, state.t_s)
        else:
            worst = float(np.max(np.abs(horizon.rates_rad_s))) - s.limiter.rate_limit_rad_s
            lim = LimiterResult(np.zeros(3), "disabled", worst, 0.0)
        if lim.status not in ("inactive", "disabled"):
            horizon = horizon.shifted(lim.eps)
        t3 = time.perf_counter()
        relaxed = ref + lim.eps
        self.last_reference = relaxed
        u0 = horizon.u_rad[0]
        id_ms = self.identified.timings_ms if self.identified is not None else {"identify": 0.0, "guard": 0.0}
        id_ms = {"identify": id_ms["identify"], "guard": id_ms["guard"], "identify_cpu": id_ms.get("identify_cpu", 0.0),
                 "guard_cpu": id_ms.get("guard_cpu", 0.0)}
        timings = {"linearize": 1e3 * (t1 - t0) - id_ms["identify"] - id_ms["guard"], "lq": 1e3 * (t2 - t1),
                   "limiter": 1e3 * (t3 - t2), "lp_solve": lim.solve_ms, "total": 1e3 * (time.perf_counter() - t0),
                   **id_ms}
        return ControlStep(t_s=state.t_s, command=SurfaceCommand(float(u0[0]), float(u0[1]), float(u0[2])),
                           pilot=pilot, reference_prefiltered=ref, reference_relaxed=relaxed, limiter=lim,
                           horizon=horizon, integrators=self.z.copy(), model_failed=self.model_failed,
                           timings_ms=timings, identification=ident)

    def _at_trim(self) -> _TrimModel:
        """The design model at the trim state for the current derivative set (built when it changes)."""
        tm = self._trim_model
        if tm is not None and tm.derivatives is self.derivatives:
            return tm
        if self.trim is None:
            raise RuntimeError(f"linearization {self.settings.linearization!r} needs the trim state: call reset(trim, "
                               f"pilot) first")
        lin, model = design_kernel.design_model_at(design_kernel.pack(self.derivatives), self.trim.fast_state,
                                                   self.trim.theta_stab_rad, self.trim.phi_stab_rad, self._tau_s,
                                                   self.settings.dt_s)
        self._trim_model = _TrimModel(self.derivatives, lin, model,
                                      affine_input_map(lin, self._tau_s, self.settings.dt_s))
        return self._trim_model

    def _frozen_model(self, state: PlantState) -> tuple[Linearization, DiscreteModel]:
        """(lin, model) of the frozen variants (module docstring) at the measured ``state``."""
        tm = self._at_trim()
        if self.settings.linearization == "frozen":
            return tm.lin, tm.model
        x = np.asarray(state.fast_state, dtype=float)
        f = reduced_model.fast_dynamics(self.derivatives, x, state.theta_stab_rad, state.phi_stab_rad, (0.0, 0.0, 0.0))
        c = f - tm.lin.a @ x
        return (Linearization(a=tm.lin.a, b=tm.lin.b, c=c),
                DiscreteModel(ad=tm.model.ad, bd=tm.model.bd, cd=tm.gc @ c, dt_s=tm.model.dt_s))

    def frozen_time_gains(self, measured: PlantState, pilot: PilotCommand) -> FrozenTimeGains:
        """The first move's feedback (F, F_z) of the law as it designs at ``measured`` now (after this
        step's ``step``: its derivative set), controller.analysis.first_move_gains: about the measured
        state (pointwise) or the trim state (frozen variants: the gains do not depend on c). The design
        model here is the Python reference (controller.linearization, controller.design_model)."""
        s = self.settings
        if not self._pointwise and self.trim is None:
            self._at_trim()  # raises, saying why
        at = measured if self._pointwise else self.trim
        roll_stick = pilot.p_rad_s != 0.0
        if self._gains_data is not None:  # one compiled call, the same bits (controller.modes_kernel.law_gains)
            if self.derivatives is not self._gains_packed[0]:
                self._gains_packed = (self.derivatives, design_kernel.pack(self.derivatives))
            p, q, r, alpha, beta = at.fast_state
            k0 = modes_kernel.law_gains_checked(self._gains_packed[1], float(p), float(q), float(r), float(alpha),
                                                float(beta), float(at.theta_stab_rad), float(at.phi_stab_rad),
                                                self.lq.tau, s.dt_s, *self._gains_data[bool(roll_stick)])
            return FrozenTimeGains(k0[:, :N_XI], k0[:, N_XI:])
        return self._frozen_time_gains_reference(at, roll_stick)

    def _frozen_time_gains_reference(self, at: PlantState, roll_stick: bool) -> FrozenTimeGains:
        """frozen_time_gains in Python: linearize, discretize, HorizonLQ.first_move_gains (the DARE terminal cost
        flies it; tests/test_modes_kernel.py compares the compiled path with it)."""
        s = self.settings
        lin = linearize(self.derivatives, np.array(at.fast_state), at.theta_stab_rad, at.phi_stab_rad)
        model = discretize(lin, s.actuator_tau_s, s.dt_s)
        f, fz = self.lq.first_move_gains(model, lin, roll_stick)
        return FrozenTimeGains(f, fz)
