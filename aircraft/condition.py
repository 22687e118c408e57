"""Flight condition and the plant-state types every module exchanges."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field, fields

G_FT_S2 = 32.174  # standard gravity, only for bank <-> load-factor conversion

# Envelope the F-16 aero tables and this harness support (checked before anything runs).
MACH_RANGE = (0.3, 1.2)
ALTITUDE_RANGE_FT = (1000.0, 40000.0)
MAX_BANK_DEG = 80.0


class EnvelopeError(ValueError):
    """A flight condition or command outside what the harness supports."""


@dataclass(frozen=True)
class FlightCondition:
    """Steady coordinated level turn to trim in.

    altitude_ft: pressure altitude above sea level (ft).
    mach: flight Mach number.
    bank_deg: velocity-vector (stability-axis) bank angle of the turn (deg).
        The paper's loaded roll starts at +72 deg, which for a level turn is
        n = 1/cos(72 deg) = 3.24 g (the paper's "3 g"). Give load_factor_g instead
        to trim at a load factor; it then takes precedence and bank_deg is set to None.
    load_factor_g: normal load factor (g); if set, bank = acos(1/n).
    """

    altitude_ft: float = 10000.0
    mach: float = 0.7
    bank_deg: float | None = 72.0
    load_factor_g: float | None = None

    def __post_init__(self):
        if self.load_factor_g is not None:
            object.__setattr__(self, "bank_deg", None)
        lo, hi = MACH_RANGE
        if not (lo <= self.mach <= hi) or not math.isfinite(self.mach):
            raise EnvelopeError(f"Mach {self.mach} is outside the supported envelope [{lo}, {hi}]")
        lo, hi = ALTITUDE_RANGE_FT
        if not (lo <= self.altitude_ft <= hi):
            raise EnvelopeError(f"altitude {self.altitude_ft} ft is outside the supported envelope [{lo}, {hi}] ft")
        if self.load_factor_g is not None:
            if not (1.0 <= self.load_factor_g <= 1.0 / math.cos(math.radians(MAX_BANK_DEG))):
                raise EnvelopeError(f"load factor {self.load_factor_g} g is outside [1, "
                                    f"{1.0 / math.cos(math.radians(MAX_BANK_DEG)):.2f}] g for a level turn")
        elif self.bank_deg is None or abs(self.bank_deg) > MAX_BANK_DEG:
            raise EnvelopeError(f"bank angle {self.bank_deg} deg is outside +/-{MAX_BANK_DEG} deg")

    @property
    def bank_rad(self) -> float:
        """Velocity-vector bank angle (rad)."""
        if self.load_factor_g is not None:
            return math.acos(1.0 / self.load_factor_g)
        return math.radians(self.bank_deg)

    @property
    def nominal_load_factor_g(self) -> float:
        """1/cos(bank) (g)."""
        return 1.0 / math.cos(self.bank_rad)

    def describe(self) -> str:
        return (f"h={self.altitude_ft:.0f} ft, M={self.mach:.3f}, "
                f"bank={math.degrees(self.bank_rad):+.2f} deg (n={self.nominal_load_factor_g:.3f} g)")

    def to_dict(self) -> dict:
        return asdict(self)


@dataclass(frozen=True)
class SurfaceCommand:
    """Commanded deflections (rad). Positive elevator = trailing edge down (nose down);
    positive aileron and rudder follow JSBSim's F-16 sign conventions (see README)."""

    elevator_rad: float
    aileron_rad: float
    rudder_rad: float

    def as_tuple(self) -> tuple[float, float, float]:
        return (self.elevator_rad, self.aileron_rad, self.rudder_rad)


@dataclass(frozen=True)
class PlantState:
    """What a plant reports after each step. Stability axes are fixed at maneuver start
    (see :mod:`aircraft.frames`). rate_limited: per surface, whether it moved at its hardware
    rate limit during the step that ended here. altitude_ft and the trajectory fields: see
    :mod:`aircraft.navigation` (the truth model's integrated with U constant)."""

    t_s: float
    p_stab_rad_s: float
    q_stab_rad_s: float
    r_stab_rad_s: float
    alpha_stab_rad: float
    beta_rad: float
    theta_stab_rad: float
    phi_stab_rad: float
    elevator_rad: float
    aileron_rad: float
    rudder_rad: float
    elevator_rate_rad_s: float
    aileron_rate_rad_s: float
    rudder_rate_rad_s: float
    alpha_body_rad: float
    mach: float
    altitude_ft: float
    nz_g: float
    surfaces_saturated: int = 0
    rate_limited: tuple[bool, bool, bool] = (False, False, False)  # (de, da, dr) at the hardware rate limit
    # trajectory (aircraft.navigation): heading of the stability frame (rad), flight-path angle of the
    # inertial velocity (rad, up +), true airspeed (ft/s), position from the start (ft), geodetic lat/lon (deg)
    psi_stab_rad: float = float("nan")
    gamma_rad: float = float("nan")
    tas_fps: float = float("nan")
    north_ft: float = float("nan")
    east_ft: float = float("nan")
    latitude_deg: float = float("nan")
    longitude_deg: float = float("nan")
    extra: dict = field(default_factory=dict, compare=False)

    @property
    def fast_state(self) -> tuple[float, float, float, float, float]:
        """(P, Q, R [rad/s], alpha, beta [rad]): the paper's X1."""
        return (self.p_stab_rad_s, self.q_stab_rad_s, self.r_stab_rad_s, self.alpha_stab_rad, self.beta_rad)

    @property
    def surfaces_rad(self) -> tuple[float, float, float]:
        return (self.elevator_rad, self.aileron_rad, self.rudder_rad)

    @classmethod
    def from_values(cls, values: tuple) -> PlantState:
        """The PlantState of every field but ``extra`` given in field order (t_s ... longitude_deg),
        equal to ``cls(*values)``: what the plants build at 100 Hz. A frozen dataclass's __init__ sets
        each of the 29 fields through object.__setattr__ (~8-10 us a state here, measured with
        timeit); this sets the instance's dict at once (~2.5 us). The instance stays frozen."""
        if len(values) != len(_STATE_FIELDS):
            raise TypeError(f"PlantState.from_values needs {len(_STATE_FIELDS)} values "
                            f"({', '.join(_STATE_FIELDS)}), got {len(values)}")
        fields_ = dict(zip(_STATE_FIELDS, values))
        fields_["extra"] = {}
        state = object.__new__(cls)
        object.__setattr__(state, "__dict__", fields_)
        return state


_STATE_FIELDS = tuple(f.name for f in fields(PlantState) if f.name != "extra")  # PlantState.from_values' order
assert fields(PlantState)[-1].name == "extra"


class PlantDivergence(RuntimeError):
    """The plant left its valid domain (NaN, aero tables, ground)."""

    def __init__(self, t_s: float, reason: str):
        super().__init__(f"plant diverged at t={t_s:.3f} s: {reason}")
        self.t_s = t_s
        self.reason = reason
