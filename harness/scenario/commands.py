"""What a scenario's commands do before anything flies: the bank a roll command reaches through the
roll prefilter, bank_capture elements sized to reach theirs, the legs of the roll command, and the
[criteria] roll_legs checked against them (harness.criteria.roll judges the same legs on the history).

The roll prefilter is the controller's (controller.prefilters.RollFlyingQualitiesFilter, paper
Sec. IV C: tau 0.8 s applying, 0.4 s arresting), stepped every 10 ms as the law steps it; the bank a
command reaches is the initial bank plus the integral of the prefiltered command (deg), which is
where the law's roll-rate tracking takes the velocity vector (the criteria's derived target).
A pulse of amplitude A for T s integrates to A T less 0.4 A (1 - exp(-T / 0.8)) (the filter applies
with 0.8 s and arrests with 0.4 s): 1 rad/s for pi/2 s reaches 70.3 deg, not 90 deg.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from controller.prefilters import RollFlyingQualitiesFilter
from controller.settings import PrefilterSettings
from harness.criteria.choice import CriteriaChoice, RollLegTarget
from harness.criteria.roll import command_legs
from harness.scenario.elements import Element
from harness.scenario.limits import ScenarioError

DT_S = 0.01  # the controller's step (harness.run.DT_S)
PREFILTER = PrefilterSettings()


def run_times(duration_s: float) -> np.ndarray:
    """The controller's sample times of a run (s): the history's t_s."""
    return np.arange(int(round(duration_s / DT_S))) * DT_S


def prefiltered(p_pilot_rad_s: np.ndarray, initial_rad_s: float = 0.0) -> np.ndarray:
    """The roll prefilter's output (rad/s) for the pilot's roll-rate command sampled every DT_S."""
    f = RollFlyingQualitiesFilter(PREFILTER.roll_tau_apply_s, PREFILTER.roll_tau_arrest_s, initial_rad_s)
    return np.array([f.step(float(p), DT_S) for p in p_pilot_rad_s])


def pulse_integral_rad(amplitude_rad_s: float, n_steps: int) -> float:
    """Integral (rad) of the prefiltered output of a pulse of n_steps samples, to the filter's rest:
    the outputs during the pulse, then the arrest branch's geometric tail y_n a / (1 - a)."""
    f = RollFlyingQualitiesFilter(PREFILTER.roll_tau_apply_s, PREFILTER.roll_tau_arrest_s, 0.0)
    total = sum(f.step(amplitude_rad_s, DT_S) for _ in range(n_steps))
    a = math.exp(-DT_S / PREFILTER.roll_tau_arrest_s)
    return (total + f.y * a / (1.0 - a)) * DT_S


def size_bank_capture(change_deg: float, rate_rad_s: float) -> tuple[float, float]:
    """(signed amplitude rad/s, duration s) of the shortest pulse of at most rate_rad_s whose prefiltered
    command integrates to change_deg: the fewest 10-ms steps at rate_rad_s that reach it, the amplitude
    then scaled down to reach it exactly (the filter is homogeneous: its switches depend on signs and
    ratios only, so the integral scales with the amplitude)."""
    if change_deg == 0.0:
        return 0.0, 0.0
    target = math.radians(abs(change_deg))
    y, total, n = 0.0, 0.0, 0
    f = RollFlyingQualitiesFilter(PREFILTER.roll_tau_apply_s, PREFILTER.roll_tau_arrest_s, 0.0)
    a = math.exp(-DT_S / PREFILTER.roll_tau_arrest_s)
    while True:
        n += 1
        y = f.step(rate_rad_s, DT_S)
        total += y
        reached = (total + y * a / (1.0 - a)) * DT_S
        if reached >= target - 1e-15:
            break
    return math.copysign(rate_rad_s * target / reached, change_deg), n * DT_S


def size_roll(elements: tuple[Element, ...], phi0_deg: float, duration_s: float, src: str) -> tuple[Element, ...]:
    """The roll elements with every bank_capture sized: each from the previous bank_capture's target
    (the initial bank for the first), alone (other elements are not counted in its sizing)."""
    out, start_from = [], phi0_deg
    for i, e in enumerate(elements):
        if e.kind == "bank_capture":
            change = e.target_deg - start_from
            if abs(change) < 1e-9:
                raise ScenarioError(f"{src}: commands.roll_rate_rad_s[{i}].target_bank_deg: {e.target_deg:+g} deg is "
                                    f"the bank it starts from; nothing to roll")
            amp, dur = size_bank_capture(change, e.rate)
            if e.start_s + dur > duration_s + 1e-9:
                raise ScenarioError(f"{src}: commands.roll_rate_rad_s[{i}]: a roll of {change:+.1f} deg at {e.rate:g} "
                                    f"rad/s needs {dur:.2f} s of command from {e.start_s:g} s; the run ends at "
                                    f"{duration_s:g} s")
            e = replace(e, amplitude=amp, duration_s=dur)
            start_from = e.target_deg
        out.append(e)
    return tuple(out)


@dataclass(frozen=True)
class LegPreview:
    """A leg of the roll command as the scenario commands it (run time s, deg)."""

    index: int
    t_start_s: float
    t_end_s: float
    from_deg: float  # the previous leg's target (or where it reached), the initial bank for the first
    reaches_deg: float  # initial bank + the prefiltered command's integral up to the next leg (or the run's end)
    target_deg: float | None  # the scenario's target for it, if any
    target_from: str  # "scenario", "bank_capture" or ""


def roll_pilot(elements: tuple[Element, ...], t_s: np.ndarray) -> np.ndarray:
    total = np.zeros_like(t_s)
    for e in elements:
        total += e.values(t_s, 0.0)
    return total


def preview_legs(elements: tuple[Element, ...], phi0_deg: float, duration_s: float,
                 choice: CriteriaChoice) -> list[LegPreview]:
    """The legs of the roll command, where each takes the aircraft, and the scenario's targets."""
    t = run_times(duration_s)
    p = roll_pilot(elements, t)
    legs = command_legs(t, p)
    cum = np.concatenate([[0.0], np.cumsum(prefiltered(p))]) * DT_S
    targets = choice.leg_targets()
    given = bool(choice.roll_legs) or choice.limits().target_bank_deg is not None
    out, start_from = [], phi0_deg
    for i, (a, b) in enumerate(legs):
        w_end = legs[i + 1][0] if i + 1 < len(legs) else len(t)
        tgt = targets[i] if i < len(targets) else None
        reaches = phi0_deg + math.degrees(float(cum[w_end]))
        out.append(LegPreview(i + 1, float(t[a]), float(t[b - 1]) + DT_S, start_from, reaches,
                              tgt.target_bank_deg if tgt else None,
                              ("scenario" if given else "bank_capture") if tgt else ""))
        start_from = tgt.target_bank_deg if tgt else reaches
    return out


def implied_legs(elements: tuple[Element, ...], duration_s: float) -> tuple[RollLegTarget | None, ...]:
    """Per leg of the roll command, the bank a bank_capture element that makes up the whole leg was
    sized for (None for other legs); () when no leg is a bank_capture's."""
    t = run_times(duration_s)
    legs = command_legs(t, roll_pilot(elements, t))
    caps = [e for e in elements if e.kind == "bank_capture"]
    out = []
    for a, b in legs:
        t0, t1 = float(t[a]), float(t[b - 1]) + DT_S
        own = [e for e in caps if abs(e.start_s - t0) < DT_S / 2 + 1e-9 and
               abs(min(e.start_s + e.duration_s, float(t[-1]) + DT_S) - t1) < DT_S + 1e-9]
        out.append(RollLegTarget(own[0].target_deg) if len(own) == 1 else None)
    return tuple(out) if any(out) else ()


def check_roll_legs(elements: tuple[Element, ...], duration_s: float, choice: CriteriaChoice, src: str) -> None:
    """[criteria] roll_legs / target_bank_deg against the legs of the roll command."""
    t = run_times(duration_s)
    legs = command_legs(t, roll_pilot(elements, t))
    spans = ", ".join(f"{t[a]:.2f}-{t[b - 1] + DT_S:.2f} s" for a, b in legs[:6]) + (", ..." if len(legs) > 6 else "")
    if choice.roll_legs:
        if len(choice.roll_legs) != len(legs):
            raise ScenarioError(f"{src}: criteria.roll_legs: {len(choice.roll_legs)} targets for a roll command of "
                                f"{len(legs)} leg{'s' * (len(legs) != 1)}" + (f" ({spans})" if legs else ""))
        for i, (leg, (a, b)) in enumerate(zip(choice.roll_legs, legs)):
            if leg.by_s is None:
                continue
            if leg.by_s <= t[a]:
                raise ScenarioError(f"{src}: criteria.roll_legs[{i}].by_s: {leg.by_s:g} s is not after the leg's "
                                    f"start ({t[a]:.2f} s)")
            if i + 1 < len(legs) and leg.by_s > t[legs[i + 1][0]] + 1e-9:
                raise ScenarioError(f"{src}: criteria.roll_legs[{i}].by_s: {leg.by_s:g} s is after leg {i + 2} starts "
                                    f"({t[legs[i + 1][0]]:.2f} s)")
    elif choice.limits().target_bank_deg is not None and len(legs) > 1:
        raise ScenarioError(f"{src}: criteria.target_bank_deg: one target for a roll command of {len(legs)} legs "
                            f"({spans}); give one per leg: roll_legs = [{{target_bank_deg = ...}}, ...]")


def describe(s, alpha_body_trim_deg: float, beta_trim_deg: float) -> list[str]:
    """What each channel of a scenario (harness.scenario.Scenario) commands, in words: the legs of the
    roll command and the bank each reaches through the prefilter, the scenario's targets and how far
    from them, every bank_capture as sized, the alpha/beta steps (an alpha_target as the step it is)."""
    lines = []
    phi0 = math.degrees(s.condition.bank_rad)
    for i, e in enumerate(s.roll_rate_rad_s):
        if e.kind == "bank_capture":
            lines.append(f"roll: bank_capture [{i}] to {e.target_deg:+.1f} deg sized to {e.amplitude:+.4f} rad/s "
                         f"for {e.duration_s:.2f} s from {e.start_s:.2f} s (at most {e.rate:g} rad/s)")
    legs = preview_legs(s.roll_rate_rad_s, phi0, s.duration_s, s.criteria)
    for leg in legs:
        who = "roll" if len(legs) == 1 else f"roll leg {leg.index}"
        if leg.index == 1:
            how = f"bank {phi0:+.1f} deg + the prefiltered command's integral"
        else:  # the integral runs from the run's start: say where the previous leg left the bank
            how = (f"from {legs[leg.index - 2].reaches_deg:+.1f} deg, where leg {leg.index - 1} reaches; bank "
                   f"{phi0:+.1f} deg + the prefiltered command's integral from 0 s")
        line = f"{who}: command {leg.t_start_s:.2f}-{leg.t_end_s:.2f} s reaches {leg.reaches_deg:+.1f} deg ({how})"
        if leg.target_deg is not None:
            miss = leg.reaches_deg - leg.target_deg
            line += (f"; target {leg.target_deg:+.1f} deg ({'the bank_capture element' if leg.target_from == 'bank_capture' else 'the scenario'}'s): "
                     + ("reached" if abs(miss) < 0.05 else
                        f"{abs(miss):.1f} deg {'past' if miss * (leg.target_deg - leg.from_deg) > 0 else 'short'}"))
        else:
            line += "; judged against it (no target in the scenario)"
        lines.append(line)
    if not legs:
        lines.append(f"roll: not commanded (bank held at {phi0:+.1f} deg is judged)")
    t = run_times(s.duration_s)
    for ch, name, trim in (("alpha_deg", "alpha", 0.0), ("beta_deg", "beta", beta_trim_deg)):
        elements = getattr(s, ch)
        for i, e in enumerate(elements):
            if e.kind == "alpha_target":
                step = e.alpha_increment_deg(alpha_body_trim_deg)
                lines.append(f"alpha: alpha_target [{i}] {e.axes}-axis alpha {e.target_deg:.2f} deg from {e.start_s:.2f} s "
                             f"= a stability-axis step of {step:+.2f} deg" + (f" on the trim's alpha_body {alpha_body_trim_deg:.2f} deg"
                                                                              if e.axes == "body" else ""))
        u = trim + sum((e.values(t, alpha_body_trim_deg if e.kind == "alpha_target" else trim) for e in elements),
                       np.zeros_like(t))
        prev = np.concatenate([[trim], u[:-1]])
        jumps = np.flatnonzero(np.abs(u - prev) > 1e-9)
        if not np.any(np.abs(u - trim) > 1e-9):
            lines.append(f"{name}: not commanded (held at trim: judged)")
        elif len(jumps):
            shown = ", ".join(f"{u[k]:+.2f} deg at {t[k]:.2f} s" for k in jumps[:8]) + (" ..." if len(jumps) > 8 else "")
            lines.append(f"{name}: pilot {name} (stability axes, total) steps to {shown}")
        else:
            lines.append(f"{name}: commanded without steps (ramps or tables): judged by tracking")
    return lines
