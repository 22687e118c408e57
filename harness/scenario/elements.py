"""Command elements: one channel's pilot input is the sum of its elements (kinds and units: the
package docstring of harness.scenario)."""

from __future__ import annotations

import bisect
import functools
from dataclasses import dataclass

import numpy as np

from harness.scenario.limits import (MAX_ALPHA_DEG, MAX_ROLL_RATE_RAD_S, MAX_TABLE_POINTS, _check_keys, _expect,
                                     _number, show)

ELEMENT_KEYS = {
    "pulse": {"amplitude", "start_s", "duration_s"},
    "step": {"amplitude", "start_s"},
    "doublet": {"amplitude", "start_s", "duration_s"},
    "ramp": {"rate", "start_s", "end_s"},
    "table": {"points"},
    "reverse_trim": {"start_s"},
    "bank_capture": {"target_bank_deg", "start_s"},  # + optional rate (rad/s): roll_rate_rad_s only
    "alpha_target": {"alpha_deg", "start_s", "axes"},  # alpha_deg only
}
OPTIONAL_KEYS = {"bank_capture": {"rate"}}
ONLY_IN = {"bank_capture": "roll_rate_rad_s", "alpha_target": "alpha_deg"}
AXES = ("body", "stability")
BANK_CAPTURE_RATE_RAD_S = 1.0  # the default roll-rate magnitude a bank_capture is sized at
ALPHA_BODY_TARGET_DEG = (-5.0, 25.0)  # the departure bounds on alpha_body (harness.criteria Limits)


@dataclass(frozen=True)
class Element:
    """One command element; see the module docstring for kinds and units."""

    kind: str
    amplitude: float = 0.0
    start_s: float = 0.0
    duration_s: float = 0.0
    rate: float = 0.0
    end_s: float = 0.0
    points: tuple[tuple[float, float], ...] = ()
    target_deg: float = 0.0  # bank_capture: the bank (deg); alpha_target: the alpha (deg, in ``axes``)
    axes: str = ""  # alpha_target: "body" or "stability"

    def value(self, t_s: float, trim_value: float) -> float:
        """The element's input at t_s. trim_value: the channel's trim for reverse_trim (beta0 for beta);
        for alpha_target, the trim's alpha_body (deg) when its axes are "body". A bank_capture is the
        pulse it was sized to (amplitude, duration_s: harness.scenario.commands)."""
        k = self.kind
        if k in ("pulse", "bank_capture"):
            return self.amplitude if self.start_s <= t_s < self.start_s + self.duration_s else 0.0
        if k == "step":
            return self.amplitude if t_s >= self.start_s else 0.0
        if k == "doublet":
            half = self.start_s + 0.5 * self.duration_s
            if self.start_s <= t_s < half:
                return self.amplitude
            return -self.amplitude if half <= t_s < self.start_s + self.duration_s else 0.0
        if k == "ramp":
            return self.rate * (min(max(t_s, self.start_s), self.end_s) - self.start_s)
        if k == "table":
            ts, vs = self._table
            if t_s <= ts[0]:
                return vs[0]
            if t_s >= ts[-1]:
                return vs[-1]
            i = bisect.bisect_left(ts, t_s)  # first breakpoint >= t_s (a bisection, not a scan)
            f = (t_s - ts[i - 1]) / (ts[i] - ts[i - 1])
            return vs[i - 1] + f * (vs[i] - vs[i - 1])
        if k == "reverse_trim":
            return -2.0 * trim_value if t_s >= self.start_s else 0.0
        if k == "alpha_target":
            return self.alpha_increment_deg(trim_value) if t_s >= self.start_s else 0.0
        raise AssertionError(k)

    def alpha_increment_deg(self, alpha_body_trim_deg: float) -> float:
        """alpha_target: the stability-axis alpha step (deg) that reaches target_deg. The stability axes
        are fixed at the trim (alpha_stab = 0 there), so a stability-axis target is the step itself and a
        body-axis one is the target less the trim's alpha_body."""
        return self.target_deg - (alpha_body_trim_deg if self.axes == "body" else 0.0)

    @functools.cached_property
    def _table(self) -> tuple[tuple[float, ...], tuple[float, ...]]:
        return tuple(p[0] for p in self.points), tuple(p[1] for p in self.points)

    def values(self, t_s: np.ndarray, trim_value: float) -> np.ndarray:
        """``value`` at every time of ``t_s`` at once (the envelope check: linear in the input)."""
        k, t = self.kind, t_s
        if k in ("pulse", "bank_capture"):
            return np.where((self.start_s <= t) & (t < self.start_s + self.duration_s), self.amplitude, 0.0)
        if k == "step":
            return np.where(t >= self.start_s, self.amplitude, 0.0)
        if k == "doublet":
            half = self.start_s + 0.5 * self.duration_s
            return np.where((self.start_s <= t) & (t < half), self.amplitude,
                            np.where((half <= t) & (t < self.start_s + self.duration_s), -self.amplitude, 0.0))
        if k == "ramp":
            return self.rate * (np.minimum(np.maximum(t, self.start_s), self.end_s) - self.start_s)
        if k == "table":
            return np.interp(t, *self._table)
        if k == "reverse_trim":
            return np.where(t >= self.start_s, -2.0 * trim_value, 0.0)
        if k == "alpha_target":
            return np.where(t >= self.start_s, self.alpha_increment_deg(trim_value), 0.0)
        raise AssertionError(k)


def _element(raw, src: str, where: str, duration: float, channel: str = "") -> Element:
    _expect(isinstance(raw, dict), src, where, "expected a table like {kind = \"pulse\", ...}")
    _expect("kind" in raw, src, where + ".kind", "missing required key")
    kind = raw["kind"]
    _expect(isinstance(kind, str) and kind in ELEMENT_KEYS, src, where + ".kind",
            f"expected one of {', '.join(ELEMENT_KEYS)}, got {show(kind)}")
    _expect(not channel or ONLY_IN.get(kind, channel) == channel, src, where + ".kind",
            f"{kind} is a {ONLY_IN.get(kind)} element, not a {channel} one")
    _check_keys(raw, ELEMENT_KEYS[kind] | OPTIONAL_KEYS.get(kind, set()) | {"kind"}, ELEMENT_KEYS[kind], src,
                where + ".")
    if kind in ("bank_capture", "alpha_target"):
        return _target_element(raw, src, where, duration)
    kw = {"kind": kind}
    for key in ELEMENT_KEYS[kind] - {"points"}:
        kw[key] = _number(raw[key], src, f"{where}.{key}")
    for key in ("start_s", "duration_s", "end_s"):
        if key in kw:
            _expect(kw[key] >= 0.0, src, f"{where}.{key}", f"must be >= 0, got {show(kw[key])}")
    if "start_s" in kw:
        _expect(kw["start_s"] <= duration, src, f"{where}.start_s",
                f"starts at {show(kw['start_s'])} s, after the end of the run ({show(duration)} s)")
    if kind == "ramp":
        _expect(kw["end_s"] >= kw["start_s"], src, f"{where}.end_s", "must be >= start_s")
    if kind == "table":
        pts = raw["points"]
        _expect(isinstance(pts, list) and len(pts) >= 2 and all(isinstance(p, list) and len(p) == 2 for p in pts),
                src, f"{where}.points", "expected a list of at least two [t_s, value] pairs")
        _expect(len(pts) <= MAX_TABLE_POINTS, src, f"{where}.points",
                f"{len(pts):,} points; at most {MAX_TABLE_POINTS:,} are accepted")
        pts = tuple((_number(p[0], src, f"{where}.points"), _number(p[1], src, f"{where}.points")) for p in pts)
        _expect(all(b[0] > a[0] for a, b in zip(pts, pts[1:])), src, f"{where}.points", "times must increase")
        kw["points"] = pts
    return Element(**kw)


def _target_element(raw: dict, src: str, where: str, duration: float) -> Element:
    """bank_capture (sized later, harness.scenario.commands) or alpha_target, validated."""
    kind = raw["kind"]
    start = _number(raw["start_s"], src, f"{where}.start_s")
    _expect(0.0 <= start < duration, src, f"{where}.start_s",
            f"must be within [0, duration_s={show(duration)}), got {show(start)}")
    if kind == "bank_capture":
        target = _number(raw["target_bank_deg"], src, f"{where}.target_bank_deg")
        _expect(abs(target) <= 180.0, src, f"{where}.target_bank_deg",
                f"must be within [-180, 180] deg, got {show(target)}")
        rate = _number(raw.get("rate", BANK_CAPTURE_RATE_RAD_S), src, f"{where}.rate")
        _expect(0.0 < rate <= MAX_ROLL_RATE_RAD_S, src, f"{where}.rate",
                f"the roll-rate magnitude (rad/s) must be in (0, {MAX_ROLL_RATE_RAD_S:g}], got {show(rate)}")
        return Element("bank_capture", start_s=start, rate=rate, target_deg=target)
    target = _number(raw["alpha_deg"], src, f"{where}.alpha_deg")
    axes = raw["axes"]
    _expect(axes in AXES, src, f"{where}.axes", f"expected \"body\" or \"stability\", got {show(axes)}")
    lo, hi = ALPHA_BODY_TARGET_DEG if axes == "body" else (-MAX_ALPHA_DEG, MAX_ALPHA_DEG)
    _expect(lo <= target <= hi, src, f"{where}.alpha_deg",
            f"an alpha_target in {axes} axes must be within [{lo:g}, {hi:g}] deg, got {show(target)}")
    return Element("alpha_target", start_s=start, target_deg=target, axes=axes)


def _element_raw(e: Element) -> dict:
    if e.kind == "bank_capture":  # the target, not the pulse it was sized to (sized again on loading)
        return {"kind": e.kind, "target_bank_deg": e.target_deg, "start_s": e.start_s, "rate": e.rate}
    if e.kind == "alpha_target":
        return {"kind": e.kind, "alpha_deg": e.target_deg, "start_s": e.start_s, "axes": e.axes}
    keys = ELEMENT_KEYS[e.kind]
    out = {"kind": e.kind}
    for k in keys:
        v = getattr(e, k)
        out[k] = [list(p) for p in v] if k == "points" else v
    return out
