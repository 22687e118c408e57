"""Build, at run time, the direct-surface variant of the JSBSim F-16.

The installed ``aircraft/f16/f16.xml`` (shipped in the ``jsbsim`` wheel) is read
with ElementTree and rewritten into a temporary folder; nothing modified is
committed. What changes, and why:

* The stock fly-by-wire ``<flight_control>`` section (PID loops, kinematic rate
  limits, Mach-scheduled aileron gain) is removed. The surface properties the
  aerodynamics read (``fcs/elevator-pos-rad``, ``fcs/aileron-pos-rad``,
  ``fcs/rudder-pos-rad``) are declared with value 0 and are written by
  :class:`aircraft.jsbsim_plant.JSBSimPlant` from its first-order actuator model
  (:mod:`aircraft.actuators`), the same model the truth plant uses.
* Leading-edge flap: the stock step schedule (0.262 rad once alpha > 5 deg) sits
  right at the 3-g trim. It is replaced by the F-16's published static LEF law
  (Stevens & Lewis, 2nd ed., Sec. 3.3 / NASA TP-1538 model):
  ``delta_lef_deg = 1.38 alpha_deg - 9.05 qbar/p_s + 1.45``, clipped to 0..25 deg
  (the lead-lag of the real law is omitted: the LEF is a static function of state).
* ``fcs/flaperon-mix-rad`` is held at 0: in the stock model it works out to a
  multiple of the aileron command and feeds CLDflaps/CDDflaps, so a roll input
  changed lift symmetrically. The trailing-edge flaps are retracted above
  250 KCAS (M 0.7 at 10,000 ft is ~390 KCAS), so the physical value is 0.
* Speedbrake held retracted (0); gear up; pushback and hook systems removed.
* The throttle channel (``fcs/throttle-cmd-norm`` x 2 -> ``fcs/throttle-pos-norm``,
  values above 1 light the afterburner) is kept as in the stock model.
* Damage: ``damage/rudder-area-fraction``, ``damage/aileron-effectiveness`` and
  ``damage/elevator-effectiveness`` (1 = intact) are declared with defaults; the first
  two scale the aero functions listed in :mod:`aircraft.damage`, the third feeds
  ``damage/elevator-effective-rad``, which the tail's aero tables read in place of
  ``fcs/elevator-pos-rad``. They may be changed at any instant of a run.
"""

from __future__ import annotations

import math
import os
import tempfile
import xml.etree.ElementTree as ET
from pathlib import Path

import jsbsim

from aircraft import damage

MODEL_NAME = "f16vv"
STOCK_MODEL = "f16"

# Published static LEF law, Stevens & Lewis: 1.38 alpha_deg - 9.05 qbar/ps + 1.45 [deg].
LEF_ALPHA_GAIN = 1.38  # deg/deg == rad/rad
LEF_QBAR_PS_GAIN_DEG = -9.05
LEF_BIAS_DEG = 1.45
LEF_MAX_DEG = 25.0
ELEVATOR_TABLES = 3  # CDDh, CLDh and the pitching-moment table of the stock f16.xml


def stock_model_path() -> Path:
    """Path of the F-16 shipped in the installed jsbsim wheel."""
    return Path(jsbsim.get_default_root_dir()) / "aircraft" / STOCK_MODEL / f"{STOCK_MODEL}.xml"


def _prop(name: str, value: float) -> ET.Element:
    el = ET.Element("property", {"value": repr(float(value))})
    el.text = name
    return el


def _value(v: float) -> ET.Element:
    el = ET.Element("value")
    el.text = repr(float(v))
    return el


def _property_ref(name: str) -> ET.Element:
    el = ET.Element("property")
    el.text = name
    return el


def _fcs_function(name: str, body: ET.Element) -> ET.Element:
    comp = ET.Element("fcs_function", {"name": name})
    fn = ET.SubElement(comp, "function")
    fn.append(body)
    return comp


def _lef_function() -> ET.Element:
    d2r = math.pi / 180.0
    total = ET.Element("sum")
    prod = ET.SubElement(total, "product")
    prod.append(_value(LEF_ALPHA_GAIN))
    prod.append(_property_ref("aero/alpha-rad"))
    prod2 = ET.SubElement(total, "product")
    prod2.append(_value(LEF_QBAR_PS_GAIN_DEG * d2r))
    quot = ET.SubElement(prod2, "quotient")
    quot.append(_property_ref("aero/qbar-psf"))
    quot.append(_property_ref("atmosphere/P-psf"))
    total.append(_value(LEF_BIAS_DEG * d2r))
    lo = ET.Element("max")
    lo.append(total)
    lo.append(_value(0.0))
    hi = ET.Element("min")
    hi.append(lo)
    hi.append(_value(LEF_MAX_DEG * d2r))
    return _fcs_function("fcs/lef-pos-rad", hi)


def _flight_control() -> ET.Element:
    fc = ET.Element("flight_control", {"name": "vvroll direct surfaces"})
    # fcs/elevator-pos-rad, fcs/rudder-pos-rad and fcs/speedbrake-pos-rad are
    # JSBSim built-ins (FGFCS); the other two must be declared here.
    for name in ("fcs/aileron-pos-rad", "fcs/flaperon-mix-rad"):
        fc.append(_prop(name, 0.0))
    for name in damage.INTACT.properties():
        fc.append(_prop(name, 1.0))

    ch = ET.SubElement(fc, "channel", {"name": "Throttle"})
    gain = ET.SubElement(ch, "pure_gain", {"name": "fcs/throttle1"})
    ET.SubElement(gain, "input").text = "fcs/throttle-cmd-norm"
    ET.SubElement(gain, "gain").text = "2"
    ET.SubElement(gain, "output").text = "fcs/throttle-pos-norm"

    ch = ET.SubElement(fc, "channel", {"name": "Leading Edge Flap"})
    ch.append(_lef_function())

    ch = ET.SubElement(fc, "channel", {"name": "Damage"})
    for prop_name, expr in damage.scale_expressions().items():
        ch.append(_fcs_function(prop_name, expr))
    ch.append(_fcs_function(damage.EFFECTIVE_ELEVATOR_PROPERTY, damage.effective_elevator_expression()))
    return fc


def build_variant_tree() -> ET.ElementTree:
    """Return the ElementTree of the direct-surface variant (not yet written)."""
    tree = ET.parse(stock_model_path())
    root = tree.getroot()
    root.set("name", "General Dynamics F-16A (vvroll direct-surface variant)")
    for tag in ("flight_control", "system", "external_reactions"):
        for el in root.findall(tag):
            root.remove(el)
    # flight_control must come before aerodynamics in the file.
    aero = root.find("aerodynamics")
    idx = list(root).index(aero)
    root.insert(idx, _flight_control())

    functions = {fn.get("name"): fn for fn in aero.iter("function") if fn.get("name")}
    for fn_name, scale_prop in damage.AERO_FUNCTION_SCALES.items():
        fn = functions.get(fn_name)
        if fn is None:
            raise RuntimeError(f"stock F-16 model has no aero function {fn_name!r}; "
                               "the damage model does not match this jsbsim version")
        product = fn.find("product")
        if product is None:
            raise RuntimeError(f"aero function {fn_name!r} is not a product; cannot scale it")
        product.append(_property_ref(scale_prop))
    lookups = [v for v in aero.iter("independentVar") if (v.text or "").strip() == damage.ELEVATOR_POSITION_PROPERTY]
    if len(lookups) != ELEVATOR_TABLES:
        raise RuntimeError(f"stock F-16 model reads {damage.ELEVATOR_POSITION_PROPERTY} in {len(lookups)} aero "
                           f"tables, expected {ELEVATOR_TABLES}; the damage model does not match this jsbsim version")
    for v in lookups:
        v.text = damage.EFFECTIVE_ELEVATOR_PROPERTY
    return tree


_BUILT: dict[int, Path] = {}


def variant_root() -> Path:
    """Write the variant once per process; return the folder that holds ``aircraft/``.

    The returned folder is used as JSBSim's aircraft path; engines come from the
    installed wheel.
    """
    pid = os.getpid()
    if pid in _BUILT and (_BUILT[pid] / MODEL_NAME / f"{MODEL_NAME}.xml").exists():
        return _BUILT[pid]
    base = Path(tempfile.mkdtemp(prefix="vvroll-f16-"))
    (base / MODEL_NAME).mkdir()
    tree = build_variant_tree()
    tree.write(base / MODEL_NAME / f"{MODEL_NAME}.xml", encoding="utf-8", xml_declaration=True)
    _BUILT[pid] = base
    return base
