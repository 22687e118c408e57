"""The paper's constant, dimensional stability-axis derivatives (Eqs. (1)-(5)).

Pure data: no JSBSim import here (extraction lives in :mod:`aircraft.extraction`).
All derivatives are per unit of the stability-axis state, with q-bar, S, b, c-bar,
the mass, U-bar and the inertias folded in. Roll and yaw derivatives are *primed*
(they include the I_xz coupling: L' = c3 L + c4 N, N' = c4 L + c9 N, Stevens &
Lewis). States: P, Q, R (rad/s), alpha, beta (rad, alpha = atan(W/U),
beta = atan(V/U)); surfaces (rad).
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass, field, fields

#: field name -> unit, for docs, tables and the report
UNITS = {
    "u_bar_fps": "ft/s", "g_ft_s2": "ft/s^2",
    "c_y_beta": "1/s", "c_y_p": "-", "c_y_r": "-", "c_y_dr": "1/s/rad",
    "c_z_alpha": "1/s", "c_z_q": "-", "c_z_alphadot": "-", "c_z_de": "1/s/rad",
    "c_t": "1/s", "alpha0l_stab_rad": "rad", "alpha0l_body_rad": "rad",
    "c_l_beta": "1/s^2", "c_l_p": "1/s", "c_l_r": "1/s", "c_l_da": "1/s^2/rad", "c_l_dr": "1/s^2/rad",
    "c_m_0": "1/s^2", "c_m_alpha": "1/s^2", "c_m_alphadot": "1/s", "c_m_q": "1/s", "c_m_de": "1/s^2/rad",
    "c_m_t": "1/s^2",
    "c_n_beta": "1/s^2", "c_n_p": "1/s", "c_n_r": "1/s", "c_n_da": "1/s^2/rad", "c_n_dr": "1/s^2/rad",
    "c_l_pq": "-", "c_l_qr": "-", "c_m_pr": "-", "c_m_p2": "-", "c_n_pq": "-",
    "alpha_kink_stab_rad": "rad", "c_m_alpha_beyond": "1/s^2",
    "c_y_u": "1/ft", "c_z_u": "1/ft", "c_l_u": "1/s/ft", "c_m_u": "1/s/ft", "c_n_u": "1/s/ft",
    "z_intercept_fixed_1_s": "1/s",
}


@dataclass(frozen=True)
class Provenance:
    """Where a derivative set came from."""

    flight_condition: dict
    jsbsim_version: str
    rudder_area_fraction: float = 1.0
    aileron_effectiveness: float = 1.0
    elevator_effectiveness: float = 1.0
    trim_alpha_body_rad: float = 0.0
    steps: dict = field(default_factory=dict)
    method: str = "central differences of JSBSim aero forces/moments at the trim point"


_VECTORS = ("speed_state_derivatives", "speed_reference")


@dataclass(frozen=True)
class DerivativeSet:
    """Paper symbols, Eqs. (1)-(5). Units in :data:`UNITS`.

    Z equation: d(W/U)/dt = (1+c_z_q) Q - (V/U) P + g/U cos(phi) cos(theta)
        + c_t sin(alpha0l_stab - alpha0l_body) - c_z_alpha alpha0l_stab + c_z_alpha alpha
        + c_z_alphadot alpha_dot + c_z_de de.
    Pitch: dQ/dt = c_m_pr P R + c_m_p2 (R^2 - P^2) + c_m_0 + c_m_alpha alpha
        + c_m_alphadot alpha_dot + c_m_q Q + c_m_de de - c_m_t.
    The JSBSim F-16 has no alpha-dot terms, so c_z_alphadot = c_m_alphadot = 0.

    Optional pitch-stiffness kink (``pitch_stiffness = "piecewise"``, :mod:`aircraft.extraction`):
    when ``alpha_kink_stab_rad`` is set, the term c_m_alpha alpha becomes the piecewise-linear
    c_m_alpha alpha + (c_m_alpha_beyond - c_m_alpha) ramp(alpha - alpha_kink), the ramp taken on the
    side of the kink away from the trim (alpha = 0): the JSBSim Cm table's breakpoint next to the trim.
    None (the default) is the paper's constant derivative.

    Optional airspeed derivatives ``c_[yzlmn]_u`` (:func:`aircraft.extraction.extract`): the change of the
    aerodynamic terms of the Y, Z, L', M, N' rows per ft/s of airspeed at fixed alpha, beta, rates and
    surfaces (dynamic pressure, Mach tables, the LEF's qbar/p_s law). The paper's model holds U constant
    and never uses them; the truth plant applies them to the airspeed change of a gust only
    (:mod:`aircraft.atmosphere`). ``speed_state_derivatives``: how those five change with the state, 40
    mixed second derivatives d(c_[lmnzy]_u)/dx, row-major, rows (L', M, N', Z, Y) as
    atmosphere.speed_derivatives, columns x = (P, Q, R, alpha, beta, de, da, dr) (units of the row per ft/s,
    per rad/s or rad), measured about ``speed_reference``, the extraction point (P, Q, R rad/s, alpha, beta,
    de, da, dr rad). Not coefficients: :meth:`coefficients` leaves them out; JSON keeps them.

    Optional ``z_intercept_fixed_1_s``: the Z equation's constant (1/s) held at this value instead of the
    c_t sin(alpha0l_stab - alpha0l_body) - c_z_alpha alpha0l_stab that c_z_alpha implies: a changed c_z_alpha then
    turns the Z row about alpha = 0 (the trim) instead of about the zero-lift angle (controller.model_guard: an
    identified c_z_alpha, whose estimator's intercept stays the prior's). None (the default): the implied one.
    """

    u_bar_fps: float
    g_ft_s2: float
    c_y_beta: float
    c_y_p: float
    c_y_r: float
    c_y_dr: float
    c_z_alpha: float
    c_z_q: float
    c_z_alphadot: float
    c_z_de: float
    c_t: float
    alpha0l_stab_rad: float
    alpha0l_body_rad: float
    c_l_beta: float
    c_l_p: float
    c_l_r: float
    c_l_da: float
    c_l_dr: float
    c_m_0: float
    c_m_alpha: float
    c_m_alphadot: float
    c_m_q: float
    c_m_de: float
    c_m_t: float
    c_n_beta: float
    c_n_p: float
    c_n_r: float
    c_n_da: float
    c_n_dr: float
    c_l_pq: float
    c_l_qr: float
    c_m_pr: float
    c_m_p2: float
    c_n_pq: float
    provenance: Provenance
    alpha_kink_stab_rad: float | None = None
    c_m_alpha_beyond: float | None = None
    c_y_u: float | None = None
    c_z_u: float | None = None
    c_l_u: float | None = None
    c_m_u: float | None = None
    c_n_u: float | None = None
    speed_state_derivatives: tuple[float, ...] | None = None
    speed_reference: tuple[float, ...] | None = None
    z_intercept_fixed_1_s: float | None = None

    def __post_init__(self):
        for name, size in (("speed_state_derivatives", 40), ("speed_reference", 8)):
            v = getattr(self, name)
            if v is not None:
                v = tuple(float(x) for x in v)
                if len(v) != size:
                    raise ValueError(f"{name}: expected {size} values, got {len(v)}")
                object.__setattr__(self, name, v)

    def pitch_moment_alpha(self, alpha_rad: float) -> float:
        """The alpha term of Q_dot (1/s^2): c_m_alpha alpha, plus the kink's part when set."""
        m = self.c_m_alpha * alpha_rad
        k = self.alpha_kink_stab_rad
        if k is not None:
            beyond = alpha_rad - k
            if (k >= 0.0 and beyond > 0.0) or (k < 0.0 and beyond < 0.0):
                m += (self.c_m_alpha_beyond - self.c_m_alpha) * beyond
        return m

    def pitch_stiffness_at(self, alpha_rad: float) -> float:
        """d(pitch_moment_alpha)/d(alpha) at alpha (1/s^2): the local slope (the Jacobian's entry)."""
        k = self.alpha_kink_stab_rad
        if k is not None and ((k >= 0.0 and alpha_rad > k) or (k < 0.0 and alpha_rad < k)):
            return self.c_m_alpha_beyond
        return self.c_m_alpha

    @property
    def z_intercept_1_s(self) -> float:
        """Constant of the Z equation (1/s): c_t sin(a0s - a0b) - c_z_alpha a0s (or z_intercept_fixed_1_s when set)."""
        import math
        if self.z_intercept_fixed_1_s is not None:
            return self.z_intercept_fixed_1_s
        return self.c_t * math.sin(self.alpha0l_stab_rad - self.alpha0l_body_rad) - self.c_z_alpha * self.alpha0l_stab_rad

    def coefficients(self) -> dict[str, float]:
        """Every scalar field (name -> value); the optional kink fields only when set."""
        return {f.name: getattr(self, f.name) for f in fields(self)
                if f.name not in ("provenance",) + _VECTORS and getattr(self, f.name) is not None}

    def to_dict(self) -> dict:
        """What :meth:`to_json` writes: the coefficients, the vectors, their units and the provenance."""
        vectors = {k: list(getattr(self, k)) for k in _VECTORS if getattr(self, k) is not None}
        return {"derivatives": self.coefficients(), **vectors, "units": UNITS, "provenance": asdict(self.provenance)}

    def to_json(self) -> str:
        return json.dumps(self.to_dict(), indent=2, sort_keys=True)

    @classmethod
    def from_json(cls, text: str) -> "DerivativeSet":
        data = json.loads(text)
        vectors = {k: data[k] for k in _VECTORS if k in data}
        return cls(**data["derivatives"], **vectors, provenance=Provenance(**data["provenance"]))
