"""Control-surface damage model shared by both plants (paper Sec. V).

The paper removes 50 % of the rudder area at t = 1 s: C_n_dr is halved, and
C_y_dr, C_l_dr and the stability derivatives C_n_beta, C_y_beta, C_l_beta, C_n_p,
C_n_r are "modified accordingly using DATCOM". The paper does not list its DATCOM
numbers, so vvroll uses the following documented model.

* Every rudder-driven coefficient (CYdr, Cldr, Cldr_M, Cndr, Cndr_M) scales with
  the remaining rudder area fraction ``f`` (1 = intact).
* Losing rudder area shrinks the vertical tail: the fin area fraction is
  ``a = 1 - RUDDER_TO_FIN_AREA_RATIO * (1 - f)``. Each fin-dependent stability
  coefficient keeps its non-fin part and scales its fin part:
  ``scale = 1 - share * (1 - a)`` where ``share`` is the fin's fraction of the
  total derivative (values in :data:`FIN_SHARE`).

* Elevator (all-moving horizontal tail): with effectiveness ``e`` the tail's aero
  tables (CDDh, CLDh, Cm) are read at ``e * delta_e`` instead of ``delta_e``, as if
  the deflection were that much less effective (e.g. one of the two stabilators
  stuck at 0: e ~ 0.5 in pitch; the roll moment of the asymmetry is not modelled).
* Aileron: every aileron-driven coefficient scales with the effectiveness.

Assumptions (not measured, stated here so a reviewer can change them):
RUDDER_TO_FIN_AREA_RATIO = 0.213 (rudder 11.65 ft^2 of the 54.75 ft^2 fin, the
figures commonly quoted for the F-16A; the JSBSim model carries only the fin area).
FIN_SHARE: typical single-fin fighter build-ups at low alpha (DATCOM-style): the
fin supplies about half of the side force due to sideslip, more than all of the
directional stability (the fuselage is destabilizing), a small part of the
dihedral effect, and most of the yaw damping.

The JSBSim variant multiplies the listed aero functions by damage properties;
the derivative set of a damaged aircraft is extracted from that same JSBSim model,
so the 7-state truth model and the JSBSim F-16 fly the same failure.
"""

from __future__ import annotations

import dataclasses
import xml.etree.ElementTree as ET
from dataclasses import dataclass

RUDDER_AREA_PROPERTY = "damage/rudder-area-fraction"
AILERON_EFFECTIVENESS_PROPERTY = "damage/aileron-effectiveness"
ELEVATOR_EFFECTIVENESS_PROPERTY = "damage/elevator-effectiveness"
ELEVATOR_POSITION_PROPERTY = "fcs/elevator-pos-rad"  # what the actuator writes
EFFECTIVE_ELEVATOR_PROPERTY = "damage/elevator-effective-rad"  # what the tail's aero tables read

RUDDER_TO_FIN_AREA_RATIO = 0.213

#: fin's share of each total stability derivative (dimensionless)
FIN_SHARE = {
    "CYb": 0.55,
    "Cnb": 1.5,
    "Clb": 0.2,
    "Cnp": 0.3,
    "Cnr": 0.7,
}

_FIN_SCALE_PROPERTY = {key: f"damage/{key.lower()}-scale" for key in FIN_SHARE}

#: aero function name in f16.xml -> property that multiplies it
AERO_FUNCTION_SCALES = {
    "aero/coefficient/CYdr": RUDDER_AREA_PROPERTY,
    "aero/coefficient/Cldr": RUDDER_AREA_PROPERTY,
    "aero/coefficient/Cldr_M": RUDDER_AREA_PROPERTY,
    "aero/coefficient/Cndr": RUDDER_AREA_PROPERTY,
    "aero/coefficient/Cndr_M": RUDDER_AREA_PROPERTY,
    "aero/coefficient/CYb": _FIN_SCALE_PROPERTY["CYb"],
    "aero/coefficient/CYb_M": _FIN_SCALE_PROPERTY["CYb"],
    "aero/coefficient/Clb": _FIN_SCALE_PROPERTY["Clb"],
    "aero/coefficient/Clb_M": _FIN_SCALE_PROPERTY["Clb"],
    "aero/coefficient/Cnb": _FIN_SCALE_PROPERTY["Cnb"],
    "aero/coefficient/Cnb_M": _FIN_SCALE_PROPERTY["Cnb"],
    "aero/coefficient/Cnp": _FIN_SCALE_PROPERTY["Cnp"],
    "aero/coefficient/Cnr": _FIN_SCALE_PROPERTY["Cnr"],
    "aero/coefficient/CYDa": AILERON_EFFECTIVENESS_PROPERTY,
    "aero/coefficient/Clda": AILERON_EFFECTIVENESS_PROPERTY,
    "aero/coefficient/Clda_M": AILERON_EFFECTIVENESS_PROPERTY,
    "aero/coefficient/Cnda": AILERON_EFFECTIVENESS_PROPERTY,
    "aero/coefficient/Cnda_M": AILERON_EFFECTIVENESS_PROPERTY,
}

SURFACES = ("rudder", "aileron", "elevator")
_PROPERTY = {"rudder": RUDDER_AREA_PROPERTY, "aileron": AILERON_EFFECTIVENESS_PROPERTY,
             "elevator": ELEVATOR_EFFECTIVENESS_PROPERTY}


@dataclass(frozen=True)
class Damage:
    """Remaining fraction of each surface, 1 = intact: rudder area, aileron and elevator
    effectiveness (dimensionless, each in [0, 1]). Hashable: a derivative source caches on it."""

    rudder: float = 1.0
    aileron: float = 1.0
    elevator: float = 1.0

    def __post_init__(self):
        for surface in SURFACES:
            validate_fraction(surface, getattr(self, surface))

    def with_surface(self, surface: str, fraction: float) -> "Damage":
        """This damage state with ``surface`` set to ``fraction`` (validated)."""
        validate_fraction(surface, fraction)
        return dataclasses.replace(self, **{surface: float(fraction)})

    def properties(self) -> dict[str, float]:
        """JSBSim damage property -> value."""
        return {_PROPERTY[s]: getattr(self, s) for s in SURFACES}


def fin_scale(key: str, rudder_area_fraction: float) -> float:
    """Scale of a fin-dependent coefficient for a given rudder area fraction."""
    k = FIN_SHARE[key] * RUDDER_TO_FIN_AREA_RATIO
    return 1.0 - k * (1.0 - rudder_area_fraction)


def scale_expressions() -> dict[str, ET.Element]:
    """JSBSim function bodies computing each fin scale from the rudder area fraction."""
    out = {}
    for key, prop in _FIN_SCALE_PROPERTY.items():
        k = FIN_SHARE[key] * RUDDER_TO_FIN_AREA_RATIO
        body = ET.Element("sum")
        ET.SubElement(body, "value").text = repr(1.0 - k)
        prod = ET.SubElement(body, "product")
        ET.SubElement(prod, "value").text = repr(k)
        ET.SubElement(prod, "property").text = RUDDER_AREA_PROPERTY
        out[prop] = body
    return out


def validate_fraction(surface: str, fraction: float) -> None:
    """Raise ValueError unless ``surface`` is known and 0 <= fraction <= 1."""
    if surface not in SURFACES:
        raise ValueError(f"unknown damaged surface {surface!r}; expected one of {', '.join(SURFACES)}")
    if not 0.0 <= fraction <= 1.0:
        raise ValueError(f"{surface} fraction must be within [0, 1], got {fraction}")


def property_for(surface: str) -> str:
    """JSBSim property holding the remaining fraction of ``surface``."""
    validate_fraction(surface, 1.0)
    return _PROPERTY[surface]


def effective_elevator_expression() -> ET.Element:
    """JSBSim function body: elevator effectiveness x elevator position (rad)."""
    body = ET.Element("product")
    ET.SubElement(body, "property").text = ELEVATOR_EFFECTIVENESS_PROPERTY
    ET.SubElement(body, "property").text = ELEVATOR_POSITION_PROPERTY
    return body


INTACT = Damage()
