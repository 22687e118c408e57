"""The identified design model: estimator + guard (``failure_knowledge = "identified"``).

Every control step the on-line estimator (:mod:`controller.identification`) takes the measured
state; every ``update_every_steps`` (10 = 0.1 s) its estimate is offered to the law channel by
channel (lateral: the P, R, beta rows' 14 derivatives; pitch: the Q, Z rows' 6), once that channel's
failure detector has fired (``adapt_after_detection``): the candidate is the last accepted set with
the channel's derivatives replaced (the intercepts stay the prior's). The guard accepts it only if

1. plausibility: every control derivative (the surfaces' moments and forces, :data:`CONTROL_DERIVATIVES`)
   lies within ``prior_box_sd`` (4) prior standard deviations of its intact value (prior sd 50 %: within
   -100 % .. +300 %; a surface failure removes effectiveness, it does not multiply it), every airframe
   derivative within ``airframe_box_sd`` (5: -150 % .. +350 %; no surface failure changes it, but the
   reduced model's own error does). Measured why: with light turbulence and sensor noise an early estimate
   put C_y_beta at -3.6 (intact -0.36) and C_y_r at -1.5 (intact 0.006); the law built on it rolled
   the aircraft 23 deg past its target. Why 5 for the airframe: JSBSim's pitch stiffness above its Cm
   kink is -1.247 1/s^2 against the secant's -0.497 (3.0 prior sd; docs/decisions.md), and on the noise-free
   alpha pulse the filter error's C_m_alpha settles at -1.5 .. -1.68 (4.8 sd), which 4 sd refused; the
   least squares' turbulence-biased C_m_alpha the box is there to stop lay at -2.1 .. -6.4 (6.6-23 sd;
   study/box_rejections.py over the identification study);
2. sign: no physically signed derivative (the control powers, the damping and static-stability
   terms of :data:`SIGNED`, each with the sign of its intact value) lies on the wrong side of zero
   by more than ``sign_sd`` standard deviations and more than ``dead_fraction`` (5 %) of its intact
   value -- that would be a surface working backwards or an unstable airframe asserted with
   confidence, i.e. bad data, and the update is rejected. An estimate on the wrong side within that
   is zero for the law's purpose (a dead surface) and is fed as exactly 0 (counted as
   ``projected``): never a sign flip fed to the law. (The 5 %: on JSBSim a dead rudder's C_l_dr came
   out -0.047 +/- 0.009 against the intact 5.2 -- the reduced model's mismatch makes the sd
   overconfident -- and the sd rule alone rejected 14 of 40 updates after the total loss). The
   airframe's damping and stiffness terms (:data:`SIGNED_AIRFRAME`) are never projected: a wrong
   sign there is always a rejection;
3. closed loop: the law designed on the candidate at the current state (controller.analysis,
   frozen time) has no pole with Re s above ``guard_max_real_s_1_s`` (0.003 1/s, i.e. |lambda| <=
   exp(0.003 dt)) both around the candidate's own reduced model and around the last accepted one.
   The tolerance is the magnitude of the slowest pole the law is designed with (the beta
   integrator, Re s = -0.0029 1/s): a nearly dead rudder leaves a pole at lambda = 1 + 1e-6 (Re s
   1e-4 1/s, an e-folding time of hours), and with |lambda| <= 1 + 1e-9 every update after the total
   rudder loss was rejected (measured: 36 of 38 on the truth model, the law kept C_y_dr at half its
   intact value). The second test
   is the one that catches a wrong update: a set whose law destabilizes the aircraft we last
   believed in is not a small correction of it.

Otherwise the last accepted set stays in use and the rejection is counted, with its reason.
Cost: the estimator every step (see ``vvroll bench``); the guard every 0.1 s, 12 LQ solves for
the first-move gains (analysis.first_move_gains) and two 11 x 11 eigenvalue problems.
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass

import numpy as np

from aircraft.derivatives import DerivativeSet
from controller import design_kernel, ident_check
from controller.analysis import MARGINAL, first_move_gains
from controller.design_model import N_XI
from controller.ident_ekf import SURFACE_POWERS, FilterErrorIdentifier
from controller.ident_settings import CHANNEL_DERIVATIVES, DERIVATIVES, IdentificationSettings
from controller.identification import OnlineIdentifier
from controller.lq import TRACKED_ROWS, HorizonLQ

#: derivatives whose sign is physics (that of the intact value): control powers, which a failure may
#: take to zero, and the airframe's damping and stiffness, which no surface failure takes to zero
SIGNED_CONTROLS = ("c_l_da", "c_l_dr", "c_n_dr", "c_y_dr", "c_m_de", "c_z_de")
SIGNED_AIRFRAME = ("c_l_p", "c_n_r", "c_m_q", "c_n_beta", "c_l_beta", "c_y_beta", "c_z_alpha")
SIGNED = SIGNED_CONTROLS + SIGNED_AIRFRAME
#: the surfaces' moments and forces (a surface failure scales them): the plausibility box of prior_box_sd
CONTROL_DERIVATIVES = tuple(n for n in DERIVATIVES if n.endswith(("_da", "_de", "_dr")))
#: each control power's siblings, the other moments of its surface: a failure scales every moment the surface
#: makes (aircraft.damage), so the law never flies one of them fed and another held at an older value (measured:
#: total rudder loss, moderate truth seed 2, C_n_dr fed at -0.1 while C_l_dr, excited 0.72, stayed 5.2 for 0.1 s
#: mid-roll; docs/identification.md)
_POWERS_OF = {n: tuple(m for m in powers if m != n) for powers in SURFACE_POWERS.values() for n in powers}
_TRACKED = np.array(TRACKED_ROWS)


def loop_matrix(f: np.ndarray, fz: np.ndarray, plant, dt_s: float) -> np.ndarray:
    """controller.analysis.closed_loop_matrix without np.block (the guard's per-check cost): the (11, 11)
    map (xi_k, z_k) -> (xi_{k+1}, z_{k+1}) of the law (F, F_z) around ``plant``."""
    axx = plant.ad + plant.bd @ f
    axz = plant.bd @ fz
    out = np.empty((N_XI + 3, N_XI + 3))
    out[:N_XI, :N_XI] = axx
    out[:N_XI, N_XI:] = axz
    out[N_XI:, :N_XI] = -dt_s * axx[TRACKED_ROWS, :]
    out[N_XI:, N_XI:] = np.eye(3) - dt_s * axz[TRACKED_ROWS, :]
    return out


def make_estimator(prior: DerivativeSet, dt_s: float, cfg: IdentificationSettings):
    """The on-line estimator ``cfg.estimator`` names: filter_error (controller.ident_ekf, the default) or
    least_squares (controller.identification, the baseline it is measured against)."""
    if cfg.estimator == "least_squares":
        return OnlineIdentifier(prior, dt_s, cfg)
    return FilterErrorIdentifier(prior, dt_s, cfg)


@dataclass(frozen=True)
class GuardDecision:
    """accepted: the candidate went to the law. reason: "accepted", "sign: <name> ..." or
    "closed loop: ...". projected: derivatives fed as 0 (wrong side of zero within sign_sd sd).
    held: derivatives not offered because the data have not excited them (their last accepted value kept)."""

    accepted: bool
    reason: str
    projected: tuple[str, ...] = ()
    held: tuple[str, ...] = ()


@dataclass(frozen=True)
class IdentificationSnapshot:
    """What one step of the identified model recorded (for identification.csv).

    estimate / sd: the estimator's values and standard deviations (identified derivatives).
    used: the derivative values the law designs with this step (the last accepted set).
    decision: this step's guard decision, or None between guard checks.
    accepted, rejected: guard decisions so far. projected: how many derivatives of the set in use
    are the guard's projection to 0, not an estimate; projected_names: which.
    resets: detector resets so far.
    excited, info_bits: the estimator's excitation measures (controller.identification.Estimate).
    held_names: derivatives the guard last held at their previous value because the data had not
    excited them (IdentificationSettings.min_excited).
    """

    estimate: dict
    sd: dict
    used: dict
    decision: GuardDecision | None
    accepted: int
    rejected: int
    projected: int
    resets: int
    projected_names: tuple[str, ...] = ()
    excited: dict = dataclasses.field(default_factory=dict)
    info_bits: dict = dataclasses.field(default_factory=dict)
    held_names: tuple[str, ...] = ()


class IdentifiedModel:
    """``update(state, roll_stick) -> DerivativeSet`` every control step (the set the law uses)."""

    def __init__(self, prior: DerivativeSet, lq: HorizonLQ, settings, ident: IdentificationSettings | None = None):
        self.prior = prior
        self.lq = lq
        self.ctl_settings = settings
        self.cfg = ident or IdentificationSettings()
        self.estimator = make_estimator(prior, settings.dt_s, self.cfg)
        ident_check.warm_up()  # the guard's kernels, whichever estimator (compiled once, then numba's cache)
        self._radius_bound = max(1.0 + MARGINAL, math.exp(self.cfg.guard_max_real_s_1_s * settings.dt_s))
        self.accepted_set = prior
        self._provenance = dataclasses.replace(prior.provenance, method="on-line identification (controller.identification)")
        # IdentificationSettings.z_row_pivot "trim": the law's Z intercept stays the prior's whatever c_z_alpha is fed
        self._z_fixed = prior.z_intercept_1_s if self.cfg.z_row_pivot == "trim" else None
        cfg = self.cfg
        self._box = {}  # name -> (intact value, box in prior sd, bound): the plausibility rule of candidate()
        for name in DERIVATIVES:
            v0 = getattr(prior, name)
            box = cfg.prior_box_sd if name in CONTROL_DERIVATIVES else cfg.airframe_box_sd
            self._box[name] = (v0, box, box * max(cfg.prior_sd_fraction * abs(v0), cfg.prior_sd_floor))
        self._sign = {name: math.copysign(1.0, getattr(prior, name)) for name in SIGNED}
        self._scale = {name: max(abs(getattr(prior, name)), cfg.prior_sd_floor) for name in DERIVATIVES}
        self._tau_s = np.asarray(settings.actuator_tau_s, dtype=float)
        # the compiled check's law data per roll_stick (HorizonLQ.first_move_gains's: stage weights, no terminal
        # cost, zero reference); None with the DARE terminal cost (built in Python per step)
        self._check_data = None
        if getattr(lq.settings, "terminal_cost", "none") != "dare":
            p_term = np.zeros((N_XI + 3, N_XI + 3))
            self._check_data = {rs: (lq.stage_w[rs], p_term, lq.n) for rs in (True, False)}
            zero = design_kernel.pack(prior)
            ident_check.check_radii(zero, zero, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, self._tau_s, settings.dt_s,
                                     *self._check_data[True], _TRACKED)
        self._accepted_packed = (None, None)  # (set, design_kernel.pack(set)) of the last accepted set
        self.checked_set = prior  # the last set that passed the closed-loop check
        self._checked_values = {name: getattr(prior, name) for name in DERIVATIVES}
        # each derivative's place in design_kernel.pack's vector, and _near_checked's bound (frac * scale)
        self._pos = {name: design_kernel.COEFFICIENTS.index(name) for name in DERIVATIVES}
        self._near_bound = {name: cfg.skip_check_fraction * self._scale[name] for name in DERIVATIVES}
        self.n_accepted = self.n_rejected = self.n_projected = 0
        self.projected: dict[str, tuple[str, ...]] = {}
        self.held: dict[str, tuple[str, ...]] = {}
        self.last_rejection = ""
        self._projected_names = self._held_names = ()
        self._used = (None, {})
        self.steps = 0
        self.timings_ms = {"identify": 0.0, "guard": 0.0, "identify_cpu": 0.0, "guard_cpu": 0.0}

    def candidate(self, values: dict, sd: dict, channel: str, base: DerivativeSet | None = None,
                  excited: dict | None = None) -> tuple[DerivativeSet | None, GuardDecision]:
        """``base`` (default: the last accepted set) with ``channel``'s derivatives from the estimate,
        after the sign rule (None and the rejection if a signed derivative is confidently on the
        wrong side of zero). A derivative the data have not excited (``excited`` below
        ``min_excited``; None: every one offered) keeps its value in ``base``: it is held, not offered; a surface's
        control powers are held only together (one excited releases its siblings, ``_POWERS_OF``;
        IdentificationSettings.surface_powers_together)."""
        start = base or self.accepted_set
        fed, decision = self._rules(values, sd, channel, start, excited)
        return (None if fed is None else self._with(start, fed)), decision

    def _rules(self, values: dict, sd: dict, channel: str, start: DerivativeSet,
               excited: dict | None) -> tuple[dict | None, GuardDecision]:
        """candidate()'s plausibility and sign rules: (``channel``'s derivative values to feed, the decision),
        or (None, the rejection)."""
        names = CHANNEL_DERIVATIVES[channel]
        held = tuple(n for n in names if excited is not None and excited[n] < self.cfg.min_excited)
        if held and self.cfg.surface_powers_together:  # a surface's powers together: one offered releases the others
            held = tuple(n for n in held if not any(m in names and m not in held for m in _POWERS_OF.get(n, ())))
        fed = {name: (getattr(start, name) if name in held else values[name]) for name in names}
        projected = []
        for name in names:
            v0, box, bound = self._box[name]
            if abs(fed[name] - v0) > bound:
                return None, GuardDecision(False, f"{channel}: implausible: {name} = {fed[name]:.4g}, more than "
                                                  f"{box:g} prior sd from the intact {v0:.4g}")
        for name in SIGNED:
            if name not in fed or name in held:
                continue
            sign = self._sign[name]
            v = fed[name]
            if sign * v < 0.0:
                if name in SIGNED_AIRFRAME:
                    return None, GuardDecision(False, f"{channel}: sign: {name} = {v:.4g} +/- {sd[name]:.2g}, "
                                                      f"intact {getattr(self.prior, name):.4g}")
                if -sign * v > max(self.cfg.sign_sd * sd[name], self.cfg.dead_fraction * abs(getattr(self.prior, name))):
                    return None, GuardDecision(False, f"{channel}: sign: {name} = {v:.4g} +/- {sd[name]:.2g}, "
                                                      f"intact {getattr(self.prior, name):.4g}")
                fed[name] = 0.0
                projected.append(name)
        return fed, GuardDecision(True, "accepted", tuple(projected), held)

    def _with(self, start: DerivativeSet, fed: dict) -> DerivativeSet:
        """dataclasses.replace(start, provenance=..., **fed) without its per-call cost (every field through
        __init__ and DerivativeSet.__post_init__, which only re-tuples the speed terms ``start`` already holds
        normalized): a copy of ``start``'s fields with ``fed`` over them (tested equal to replace)."""
        out = object.__new__(DerivativeSet)
        out.__dict__.update(start.__dict__)
        out.__dict__.update(fed)
        out.__dict__["provenance"] = self._provenance
        if self._z_fixed is not None:
            out.__dict__["z_intercept_fixed_1_s"] = self._z_fixed
        return out

    def _packed(self, d: DerivativeSet) -> np.ndarray:
        """design_kernel.pack of the last accepted set (cached while it stays the same object)."""
        if self._accepted_packed[0] is not d:
            self._accepted_packed = (d, design_kernel.pack(d))
        return self._accepted_packed[1]

    def closed_loop_check(self, cand: DerivativeSet, state, roll_stick: bool) -> str:
        """"" if the candidate's law is stable around itself and the last accepted model, else why. The design
        models by the law's own compiled kernel (controller.design_kernel), the closed loop as
        controller.analysis.closed_loop_matrix (tested equal)."""
        return self._check_packed(design_kernel.pack(cand), state, roll_stick)

    def _check_packed(self, cand_packed: np.ndarray, state, roll_stick: bool) -> str:
        """closed_loop_check on the candidate's design_kernel.pack vector."""
        s = self.ctl_settings
        x, th, ph = state.fast_state, state.theta_stab_rad, state.phi_stab_rad
        old = self._packed(self.accepted_set)
        if self._check_data is not None:  # one compiled call (ident_check.check_radii): the same kernels, no Python
            p, q, r, alpha, beta = x
            radii = ident_check.check_radii(cand_packed, old, p, q, r, alpha, beta, th, ph, self._tau_s, s.dt_s,
                                             *self._check_data[bool(roll_stick)], _TRACKED)
        else:  # the DARE terminal weight (controller.terminal) is built in Python: the step by step path
            lin, model = design_kernel.design_model_at(cand_packed, x, th, ph, self._tau_s, s.dt_s)
            f, fz = first_move_gains(self.lq, model, lin, roll_stick)
            _, old_model = design_kernel.design_model_at(old, x, th, ph, self._tau_s, s.dt_s)
            radii = ident_check.loop_radii(model.ad, model.bd, old_model.ad, old_model.bd, f, fz, _TRACKED, s.dt_s)
        for label, radius in zip(("own model", "last accepted model"), radii):
            if radius > self._radius_bound:
                return (f"closed loop: unstable around its {label} (spectral radius {radius:.6f}, "
                        f"max Re s {math.log(radius) / s.dt_s:.4f} 1/s)")
        return ""

    def offer(self, values: dict, sd: dict, state, roll_stick: bool, channels=tuple(CHANNEL_DERIVATIVES),
              excited: dict | None = None) -> GuardDecision:
        """Run the guard on an estimate (``excited``: the estimator's excitation per derivative; those
        below ``min_excited`` are held at their last accepted value, see candidate()). The offered channels (lateral, pitch) are tried together
        first; if that fails, channel by channel: an accepted channel's derivatives go to the law's
        set, a rejected one keeps its last accepted values. The decision returned is accepted if
        every offered channel was. The closed-loop check is skipped when every derivative is within
        ``skip_check_fraction`` of its intact value of the last set that passed it."""
        checks = [tuple(channels)] if len(channels) > 1 else []
        checks += [(ch,) for ch in channels]
        reasons: list[str] = []
        done: set[str] = set()
        for group in checks:
            if done.issuperset(group):
                continue
            # the channels' values on the last accepted set (the channels' derivatives are disjoint: chaining
            # candidate(base=...) over the group gives the same set), as the kernel's packed vector too
            fed, projected, held = {}, [], []
            for ch in group:
                fed_ch, decision = self._rules(values, sd, ch, self.accepted_set, excited)
                if fed_ch is None:
                    break
                fed.update(fed_ch)
                projected += decision.projected
                held += decision.held
            if fed_ch is not None:
                decision = GuardDecision(True, "accepted", tuple(projected), tuple(held))
                packed = self._packed(self.accepted_set).copy()
                for name, value in fed.items():
                    packed[self._pos[name]] = value
                near = self._near_checked(fed)
                why = "" if near else self._check_packed(packed, state, roll_stick)
                if why:
                    decision = GuardDecision(False, f"{'+'.join(group)}: {why}")
            if decision.accepted:
                cand = self._with(self.accepted_set, fed)
                self.checked_set = cand  # (near: within the bound of the last)
                self._checked_values.update(fed)
                self.accepted_set = cand
                self._accepted_packed = (cand, packed)
                for ch in group:
                    # a held derivative keeps its last accepted value, and so its projection status
                    self.projected[ch] = tuple(n for n in CHANNEL_DERIVATIVES[ch] if n in decision.projected
                                               or (n in decision.held and n in self.projected.get(ch, ())))
                    self.held[ch] = tuple(n for n in decision.held if n in CHANNEL_DERIVATIVES[ch])
                self.n_accepted += len(group)
                done.update(group)
            elif len(group) == 1:  # a lone channel's rejection is final for this offer
                self.n_rejected += 1
                reasons.append(decision.reason)
                self.last_rejection = decision.reason
                done.update(group)
        self.n_projected = sum(len(v) for v in self.projected.values())
        self._projected_names = tuple(n for v in self.projected.values() for n in v)
        self._held_names = tuple(n for v in self.held.values() for n in v)
        return GuardDecision(not reasons, "; ".join(reasons) or "accepted", self._projected_names, self._held_names)

    def _significant(self, channel: str, est) -> bool:
        """A control power of ``channel`` moved from the law's value by more than ``significant_sd``
        sd and ``significant_fraction`` of its intact value: a change the detector missed (under
        sensor noise and turbulence the estimator tracks a failure without a residual jump)."""
        for name in SIGNED_CONTROLS:
            if name in CHANNEL_DERIVATIVES[channel]:
                diff = abs(est.values[name] - getattr(self.accepted_set, name))
                if diff > max(self.cfg.significant_sd * est.sd[name],
                              self.cfg.significant_fraction * abs(getattr(self.prior, name))):
                    return True
        return False

    def _near_checked(self, fed: dict) -> bool:
        """Every derivative fed (the offered channels') within ``skip_check_fraction`` of its intact |value|
        (floor prior_sd_floor) of the last set that passed the check."""
        checked, bound = self._checked_values, self._near_bound
        for name, value in fed.items():
            if abs(value - checked[name]) > bound[name]:
                return False
        return True

    def update(self, state, roll_stick: bool) -> tuple[DerivativeSet, IdentificationSnapshot]:
        c0 = time.thread_time()
        t0 = time.perf_counter()
        self.estimator.observe(state.t_s, state.fast_state, state.theta_stab_rad, state.phi_stab_rad,
                               state.surfaces_rad)
        est = self.estimator.estimate()
        t1 = time.perf_counter()
        c1 = time.thread_time()
        decision = None
        self.steps += 1
        # one channel per guard step, the two staggered by half a period: at most one closed-loop check in
        # any control step (the guard's cost per step, vvroll bench), each channel still every period
        phase, every = self.steps % self.cfg.update_every_steps, self.cfg.update_every_steps
        for ch, at in (("lateral", 0), ("pitch", every // 2)):
            if phase == at and (self.estimator.settled(ch) or self._significant(ch, est)
                                or not self.cfg.adapt_after_detection):
                decision = self.offer(est.values, est.sd, state, roll_stick, (ch,),
                                      est.excited if self.cfg.min_excited > 0.0 else None)
        t2 = time.perf_counter()
        c2 = time.thread_time()
        # wall (what timing.csv records) and this thread's CPU time (what vvroll bench also reports)
        self.timings_ms = {"identify": 1e3 * (t1 - t0), "guard": 1e3 * (t2 - t1),
                           "identify_cpu": 1e3 * (c1 - c0), "guard_cpu": 1e3 * (c2 - c1)}
        if self._used[0] is not self.accepted_set:  # the law's values, read again only when the set changes
            self._used = (self.accepted_set, {name: getattr(self.accepted_set, name) for name in DERIVATIVES})
        snap = IdentificationSnapshot(est.values, est.sd, self._used[1], decision, self.n_accepted, self.n_rejected,
                                      self.n_projected, est.resets, self._projected_names, est.excited, est.info_bits,
                                      self._held_names)
        return self.accepted_set, snap
