"""The XML elements of the F-16 variant's own ``<flight_control>`` (aircraft.f16_variant builds the
variant with them): the direct-surface section that replaces the stock fly-by-wire, the published
static leading-edge-flap law, the damage scalings, and the air-relative body rates with FGWinds'
pitch gust turned the right way. Why each: aircraft.f16_variant's docstring.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET

from aircraft import damage

# Published static LEF law, Stevens & Lewis: 1.38 alpha_deg - 9.05 qbar/ps + 1.45 [deg].
LEF_ALPHA_GAIN = 1.38  # deg/deg == rad/rad
LEF_QBAR_PS_GAIN_DEG = -9.05
LEF_BIAS_DEG = 1.45
LEF_MAX_DEG = 25.0

TURB_PROPERTY_PREFIX = "vvroll/turb/"
AERO_RATE_PROPERTY = "vvroll/{}-aero-rad_sec"  # p, q, r: what the aerodynamics read (see aero_rate_functions)


def prop(name: str, value: float) -> ET.Element:
    el = ET.Element("property", {"value": repr(float(value))})
    el.text = name
    return el


def value(v: float) -> ET.Element:
    el = ET.Element("value")
    el.text = repr(float(v))
    return el


def property_ref(name: str) -> ET.Element:
    el = ET.Element("property")
    el.text = name
    return el


def fcs_function(name: str, body: ET.Element) -> ET.Element:
    comp = ET.Element("fcs_function", {"name": name})
    fn = ET.SubElement(comp, "function")
    fn.append(body)
    return comp


def lef_function() -> ET.Element:
    d2r = math.pi / 180.0
    total = ET.Element("sum")
    prod = ET.SubElement(total, "product")
    prod.append(value(LEF_ALPHA_GAIN))
    prod.append(property_ref("aero/alpha-rad"))
    prod2 = ET.SubElement(total, "product")
    prod2.append(value(LEF_QBAR_PS_GAIN_DEG * d2r))
    quot = ET.SubElement(prod2, "quotient")
    quot.append(property_ref("aero/qbar-psf"))
    quot.append(property_ref("atmosphere/P-psf"))
    total.append(value(LEF_BIAS_DEG * d2r))
    lo = ET.Element("max")
    lo.append(total)
    lo.append(value(0.0))
    hi = ET.Element("min")
    hi.append(lo)
    hi.append(value(LEF_MAX_DEG * d2r))
    return fcs_function("fcs/lef-pos-rad", hi)


def flight_control() -> ET.Element:
    fc = ET.Element("flight_control", {"name": "vvroll direct surfaces"})
    # fcs/elevator-pos-rad, fcs/rudder-pos-rad and fcs/speedbrake-pos-rad are
    # JSBSim built-ins (FGFCS); the other two must be declared here.
    for name in ("fcs/aileron-pos-rad", "fcs/flaperon-mix-rad"):
        fc.append(prop(name, 0.0))
    for name in damage.INTACT.properties():
        fc.append(prop(name, 1.0))

    ch = ET.SubElement(fc, "channel", {"name": "Throttle"})
    gain = ET.SubElement(ch, "pure_gain", {"name": "fcs/throttle1"})
    ET.SubElement(gain, "input").text = "fcs/throttle-cmd-norm"
    ET.SubElement(gain, "gain").text = "2"
    ET.SubElement(gain, "output").text = "fcs/throttle-pos-norm"

    ch = ET.SubElement(fc, "channel", {"name": "Leading Edge Flap"})
    ch.append(lef_function())

    ch = ET.SubElement(fc, "channel", {"name": "Damage"})
    for prop_name, expr in damage.scale_expressions().items():
        ch.append(fcs_function(prop_name, expr))
    ch.append(fcs_function(damage.EFFECTIVE_ELEVATOR_PROPERTY, damage.effective_elevator_expression()))

    ch = ET.SubElement(fc, "channel", {"name": "Turbulence pitch-gust sign"})
    for name, expr in aero_rate_functions():
        ch.append(fcs_function(name, expr))
    return fc


def node(tag: str, *children) -> ET.Element:
    el = ET.Element(tag)
    for c in children:
        el.append(property_ref(c) if isinstance(c, str) else value(c) if isinstance(c, float) else c)
    return el


def aero_rate_functions() -> list[tuple[str, ET.Element]]:
    """The air-relative body rates the aerodynamics read, with FGWinds' pitch gust turned the right way.

    FGWinds (psi_w = 0, which the JSBSim plant sets) gives the rate turbulence in the local frame,
    P, Q, R = (xi_p, xi_q, xi_r) about north, east, down, with xi_q = +(pi/4b) delta xi_w (Yeager
    1998 eq. (34)); the right pitch gust is -dw_g/dx (aircraft.atmosphere), so its east component is
    reflected: t' = t - 2 (e_E . t) e_E, with e_E = the body components of east (column 2 of the
    NED -> body matrix) and t = atmosphere/[pqr]-turb-rad_sec (body). Air-relative rates
    ``vvroll/[pqr]-aero-rad_sec`` = velocities/[pqr]-rad_sec - t' (JSBSim's own
    velocities/[pqr]-aero-rad_sec is body rate - t). Evaluated by the FCS, after FGWinds and before
    the aerodynamics in the same step; in still air t = 0 and the values are JSBSim's own.
    """
    phi, theta, psi = "attitude/phi-rad", "attitude/theta-rad", "attitude/psi-rad"
    e_x = node("product", node("cos", theta), node("sin", psi))
    e_y = node("sum", node("product", node("sin", phi), node("sin", theta), node("sin", psi)),
                node("product", node("cos", phi), node("cos", psi)))
    e_z = node("difference", node("product", node("cos", phi), node("sin", theta), node("sin", psi)),
                node("product", node("sin", phi), node("cos", psi)))
    east = [f"{TURB_PROPERTY_PREFIX}east-{a}" for a in "xyz"]
    out = [(east[0], e_x), (east[1], e_y), (east[2], e_z)]
    turb = [f"atmosphere/{a}-turb-rad_sec" for a in "pqr"]
    k = node("sum", *(node("product", e, t) for e, t in zip(east, turb)))  # xi_q: east component of t
    out.append((TURB_PROPERTY_PREFIX + "q-east-rad_sec", k))
    for a, e, t in zip("pqr", east, turb):
        out.append((AERO_RATE_PROPERTY.format(a), node(
            "sum", f"velocities/{a}-rad_sec", node("product", -1.0, t),
            node("product", 2.0, TURB_PROPERTY_PREFIX + "q-east-rad_sec", e))))
    return out
