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
* Turbulence: the aerodynamics read ``vvroll/[pqr]-aero-rad_sec`` instead of JSBSim's
  ``velocities/[pqr]-aero-rad_sec``: the same body rate minus rate turbulence, with the pitch gust of
  FGWinds (Yeager's eq. (34) sign) turned to -dw_g/dx (derivation: :mod:`aircraft.atmosphere`). In
  still air they are JSBSim's own, bit for bit (tested).
* Speedbrake held retracted (0); gear up; pushback and hook systems removed.
* No ground contacts: the ``<ground_reactions>`` element is kept (JSBSim requires it) without its
  10 ``<contact>`` points (3 gear bogeys, 7 structure points). The plant stops at 100 ft ("hit the
  ground", :mod:`aircraft.jsbsim_plant`), far above where a contact point (all within ~20 ft of the
  CG) could touch, so their forces are always exactly zero; JSBSim still located each point and
  asked the ground callback for its height every step: 23 % of ``fdm.run`` (2000 steps at the 3-g
  trim: 0.0242 -> 0.0186 s CPU, best of 7, docs/performance.md). Same history bytes.
* The throttle channel (``fcs/throttle-cmd-norm`` x 2 -> ``fcs/throttle-pos-norm``,
  values above 1 light the afterburner) is kept as in the stock model.
* Damage: ``damage/rudder-area-fraction``, ``damage/aileron-effectiveness`` and
  ``damage/elevator-effectiveness`` (1 = intact) are declared with defaults; the first
  two scale the aero functions listed in :mod:`aircraft.damage`, the third feeds
  ``damage/elevator-effective-rad``, which the tail's aero tables read in place of
  ``fcs/elevator-pos-rad``. They may be changed at any instant of a run.
* Plant configuration (:class:`aircraft.config.AircraftConfig`): gross weight and CG shift
  (through the empty weight and the empty-weight CG), inertia scales (through the empty-weight
  inertia, so that the *total* moments JSBSim reports scale by the factors), aero-group
  multipliers (a ``<value>`` factor appended to each function's product; Cma/Cmde split the
  CmDh table, see :data:`aircraft.config.PITCH_TABLE_GROUPS`) and ``control_power =
  "corrected"`` (the six Stevens & Lewis aileron/rudder functions multiplied by 1/(20 deg) or
  1/(30 deg) in rad: the product is linear in the deflection, so this is the tables read at
  the normalized deflection). The truth model's derivatives are extracted from this same file.

Files: one variant per content hash, written once (atomically) under
``$XDG_CACHE_HOME/vvroll/f16-variants/<hash>/`` (``~/.cache`` when XDG_CACHE_HOME is unset) and
reused by every later process (one shared folder in the temporary directory if the cache cannot
be written); no per-process folders are left behind.
"""

from __future__ import annotations

import copy
import hashlib
import os
import tempfile
import xml.etree.ElementTree as ET
from pathlib import Path

import jsbsim

from aircraft import config as plant_config
from aircraft import damage
from aircraft.f16_fcs import AERO_RATE_PROPERTY, flight_control, prop, property_ref, value

MODEL_NAME = "f16vv"
STOCK_MODEL = "f16"

ELEVATOR_TABLES = 3  # CDDh, CLDh and the pitching-moment table of the stock f16.xml


def stock_model_path() -> Path:
    """Path of the F-16 shipped in the installed jsbsim wheel."""
    return Path(jsbsim.get_default_root_dir()) / "aircraft" / STOCK_MODEL / f"{STOCK_MODEL}.xml"


JSBSIM_AERO_RATE_PROPERTY = "velocities/{}-aero-rad_sec"
AERO_RATE_READS = 11  # functions of the stock f16.xml that read velocities/[pqr]-aero-rad_sec
ZERO_PROPERTY = "vvroll/zero"  # a constant 0, to read a table at alpha = 0 or delta_e = 0
ALPHA_PROPERTY = "aero/alpha-rad"


def _base_tree() -> ET.ElementTree:
    """The direct-surface variant of the stock model, intact aircraft configuration."""
    tree = ET.parse(stock_model_path())
    root = tree.getroot()
    root.set("name", "General Dynamics F-16A (vvroll direct-surface variant)")
    for tag in ("flight_control", "system", "external_reactions"):
        for el in root.findall(tag):
            root.remove(el)
    ground = root.find("ground_reactions")
    for contact in ground.findall("contact"):
        ground.remove(contact)
    # flight_control must come before aerodynamics in the file.
    aero = root.find("aerodynamics")
    idx = list(root).index(aero)
    root.insert(idx, flight_control())

    functions = _aero_functions(root)
    for fn_name, scale_prop in damage.AERO_FUNCTION_SCALES.items():
        _product(functions, fn_name).append(property_ref(scale_prop))
    lookups = [v for v in aero.iter("independentVar") if (v.text or "").strip() == damage.ELEVATOR_POSITION_PROPERTY]
    if len(lookups) != ELEVATOR_TABLES:
        raise RuntimeError(f"stock F-16 model reads {damage.ELEVATOR_POSITION_PROPERTY} in {len(lookups)} aero "
                           f"tables, expected {ELEVATOR_TABLES}; the damage model does not match this jsbsim version")
    for v in lookups:
        v.text = damage.EFFECTIVE_ELEVATOR_PROPERTY
    rate_reads = [p for p in aero.iter("property")
                  if (p.text or "").strip() in {JSBSIM_AERO_RATE_PROPERTY.format(a) for a in "pqr"}]
    if len(rate_reads) != AERO_RATE_READS:
        raise RuntimeError(f"stock F-16 model reads the aero rates in {len(rate_reads)} places, expected "
                           f"{AERO_RATE_READS}; the turbulence sign correction does not match this jsbsim version")
    for p in rate_reads:
        p.text = AERO_RATE_PROPERTY.format(p.text.strip()[len("velocities/")])
    return tree


def _aero_functions(root: ET.Element) -> dict[str, ET.Element]:
    return {fn.get("name"): fn for fn in root.find("aerodynamics").iter("function") if fn.get("name")}


def _product(functions: dict, fn_name: str) -> ET.Element:
    fn = functions.get(fn_name)
    if fn is None:
        raise RuntimeError(f"stock F-16 model has no aero function {fn_name!r}; vvroll does not match this "
                           "jsbsim version")
    product = fn.find("product")
    if product is None:
        raise RuntimeError(f"aero function {fn_name!r} is not a product; cannot scale it")
    return product


def _table_reading(table: ET.Element, replace: dict[str, str]) -> ET.Element:
    """A copy of ``table`` whose independent variables are renamed per ``replace``."""
    out = copy.deepcopy(table)
    for v in out.iter("independentVar"):
        name = (v.text or "").strip()
        if name in replace:
            v.text = replace[name]
    return out


def _split_pitch_table(functions: dict, k_alpha: float, k_de: float) -> None:
    """Bilinear split of C = CmDh(a, de) about a = 0, de = 0 (see aircraft.config.PITCH_TABLE_GROUPS):
    C' = ka kd C(a, de) + ka (1 - kd) C(a, 0) + kd (1 - ka) C(0, de) + (1 - ka)(1 - kd) C(0, 0)."""
    product = _product(functions, plant_config.PITCH_TABLE_FUNCTION)
    table = product.find("table")
    elevator = damage.EFFECTIVE_ELEVATOR_PROPERTY
    readings = {
        (True, True): table,
        (True, False): _table_reading(table, {elevator: ZERO_PROPERTY}),
        (False, True): _table_reading(table, {ALPHA_PROPERTY: ZERO_PROPERTY}),
        (False, False): _table_reading(table, {elevator: ZERO_PROPERTY, ALPHA_PROPERTY: ZERO_PROPERTY}),
    }
    total = ET.Element("sum")
    for (with_alpha, with_de), reading in readings.items():
        weight = (k_alpha if with_alpha else 1.0 - k_alpha) * (k_de if with_de else 1.0 - k_de)
        if weight == 0.0:
            continue
        term = ET.SubElement(total, "product")
        term.append(value(weight))
        term.append(copy.deepcopy(reading))
    idx = list(product).index(table)
    product.remove(table)
    product.insert(idx, total if len(total) > 1 else total[0])


def _mass_balance(root: ET.Element, cfg: plant_config.AircraftConfig) -> None:
    """Gross weight and CG shift through the empty weight and its CG (total CG moves by the shift)."""
    mb = root.find("mass_balance")
    empty = mb.find("emptywt")
    cg_x = mb.find("location").find("x")
    w_e, x_e = float(empty.text), float(cg_x.text)
    others = [(float(pm.find("weight").text), float(pm.find("location").find("x").text)) for pm in mb.findall("pointmass")]
    for tank in root.find("propulsion").findall("tank"):
        others.append((float(tank.find("contents").text), float(tank.find("location").find("x").text)))
    w_o = sum(w for w, _ in others)
    m_o = sum(w * x for w, x in others)
    w0 = w_e + w_o
    x0 = (w_e * x_e + m_o) / w0
    w1 = cfg.gross_weight_lb if cfg.gross_weight_lb is not None else w0
    w_e1 = w_e + (w1 - w0)
    if w_e1 <= 0.0:
        raise plant_config.ConfigError(f"gross_weight_lb: {w1} lb is less than the pilot and fuel ({w_o} lb)")
    x_e1 = (w1 * (x0 + cfg.cg_x_shift_in) - m_o) / w_e1
    empty.text = f" {w_e1!r} "
    cg_x.text = f" {x_e1!r} "


def _scale_inertia(root: ET.Element, cfg: plant_config.AircraftConfig, totals: tuple[float, float, float]) -> None:
    """Empty-weight moments so that the total moments (JSBSim's, ``totals``) scale by inertia_scale."""
    mb = root.find("mass_balance")
    for tag, total, k in zip(("ixx", "iyy", "izz"), totals, cfg.inertia_scale):
        el = mb.find(tag)
        own = float(el.text)
        new = k * total - (total - own)
        if new <= 0.0:
            raise plant_config.ConfigError(f"inertia_scale: {tag} x{k} would need a negative empty-weight inertia")
        el.text = f" {new!r} "


def _apply_config(tree: ET.ElementTree, cfg: plant_config.AircraftConfig) -> None:
    """Everything of ``cfg`` except the inertia scales (which need JSBSim's totals)."""
    root = tree.getroot()
    functions = _aero_functions(root)
    if cfg.control_power == "corrected":
        for fn_name, factor in plant_config.CONTROL_POWER_TABLES.items():
            _product(functions, fn_name).append(value(factor))
    for group, k in cfg.aero_scale:
        if k == 1.0 or group in plant_config.PITCH_TABLE_GROUPS:
            continue
        for fn_name in plant_config.AERO_GROUPS[group]:
            _product(functions, fn_name).append(value(k))
    k_alpha, k_de = cfg.scale("Cma"), cfg.scale("Cmde")
    if k_alpha != 1.0:
        _product(functions, plant_config.PITCH_MACH_FUNCTION).append(value(k_alpha))
    if k_alpha != 1.0 or k_de != 1.0:
        fc = root.find("flight_control")
        fc.insert(0, prop(ZERO_PROPERTY, 0.0))
        _split_pitch_table(functions, k_alpha, k_de)
    if cfg.gross_weight_lb is not None or cfg.cg_x_shift_in != 0.0:
        _mass_balance(root, cfg)


def build_variant_tree(cfg: plant_config.AircraftConfig = plant_config.DEFAULT) -> ET.ElementTree:
    """Return the ElementTree of the direct-surface variant for ``cfg`` (not yet written)."""
    tree = _base_tree()
    _apply_config(tree, cfg)
    if cfg.inertia_scale != (1.0, 1.0, 1.0):
        totals = _total_inertia(_write(tree))
        _scale_inertia(tree.getroot(), cfg, totals)
    return tree


def pitch_table_alpha_rows_rad() -> tuple[float, ...]:
    """The alpha breakpoints (rad, body axis) of the stock pitching-moment table CmDh, where the
    pitch stiffness of the JSBSim F-16 changes slope (linear interpolation between rows)."""
    root = ET.parse(stock_model_path()).getroot()
    table = _product(_aero_functions(root), plant_config.PITCH_TABLE_FUNCTION).find("table")
    rows = table.find("tableData").text.strip().splitlines()[1:]
    return tuple(float(r.split()[0]) for r in rows)


def cache_dir() -> Path:
    """Where variants live: $XDG_CACHE_HOME/vvroll/f16-variants (default ~/.cache/...)."""
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "vvroll" / "f16-variants"


def _write(tree: ET.ElementTree) -> Path:
    """Write ``tree`` once per content hash; return the folder holding ``f16vv/f16vv.xml``.

    Falls back to one shared folder in the temporary directory when the cache directory cannot be
    written (e.g. a read-only home)."""
    text = "<?xml version='1.0' encoding='utf-8'?>\n" + ET.tostring(tree.getroot(), encoding="unicode")
    digest = hashlib.sha256((jsbsim_version() + "\n" + text).encode()).hexdigest()[:20]
    try:
        return _write_once(cache_dir() / digest, text)
    except OSError:
        return _write_once(Path(tempfile.gettempdir()) / f"vvroll-f16-variants-{os.getuid()}" / digest, text)


def _write_once(base: Path, text: str) -> Path:
    target = base / MODEL_NAME / f"{MODEL_NAME}.xml"
    if not target.exists():
        target.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=target.parent, prefix=".tmp-", suffix=".xml")
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            fh.write(text)
        os.replace(tmp, target)  # atomic: a concurrent process sees the whole file or none
    return base


def _total_inertia(base: Path) -> tuple[float, float, float]:
    """(Ixx, Iyy, Izz) (slug ft^2) JSBSim reports for the variant in ``base`` (empty + pilot + fuel)."""
    jsbsim.FGJSBBase().debug_lvl = 0
    fdm = jsbsim.FGFDMExec(str(jsbsim.get_default_root_dir()))
    fdm.set_debug_level(0)
    fdm.set_aircraft_path(str(base))
    if not fdm.load_model(MODEL_NAME):
        raise RuntimeError("JSBSim could not load the vvroll F-16 variant")
    fdm.run_ic()
    return (fdm["inertia/ixx-slugs_ft2"], fdm["inertia/iyy-slugs_ft2"], fdm["inertia/izz-slugs_ft2"])


def jsbsim_version() -> str:
    return getattr(jsbsim, "__version__", "unknown")


_BUILT: dict[tuple, Path] = {}


def variant_root(cfg: plant_config.AircraftConfig = plant_config.DEFAULT) -> Path:
    """The folder (JSBSim aircraft path) holding ``f16vv/`` for ``cfg``; built once per content.

    Engines come from the installed wheel.
    """
    key = (cache_dir(), cfg.airframe_key())
    base = _BUILT.get(key)
    if base is None or not (base / MODEL_NAME / f"{MODEL_NAME}.xml").exists():
        base = _write(build_variant_tree(cfg))
        _BUILT[key] = base
    return base
