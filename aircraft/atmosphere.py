"""Turbulence and discrete gusts: JSBSim's own on the JSBSim plant, an equivalent on the truth model.

JSBSim plant (jsbsim 1.3.3, ``FGWinds``): ``atmosphere/turb-type`` 3 (Milspec) or 4 (Tustin),
``atmosphere/turbulence/milspec/severity`` (MIL-F-8785C Fig. 7 probability-of-exceedance curve,
1..7; light 3, moderate 4, severe 6 per the FGWinds documentation),
``atmosphere/turbulence/milspec/windspeed_at_20ft_AGL-fps`` (sets the intensity below 2000 ft only),
seeded through ``atmosphere/randomseed`` (FGWinds then draws from its own generator, independent of
``simulation/randomseed``; measured: same seed, same bytes; another seed, another history). The
1-cosine gust is JSBSim's ``atmosphere/cosine-gust/*`` in the local (NED) frame, started at its time.
Above 2000 ft (every condition here: the envelope starts at 1000 ft, the paper flies 10,000 ft) the
Dryden scale lengths are L_u = L_w = 1750 ft and sigma_u = sigma_w = the Fig. 7 value at the altitude.

Rate gusts: signs (derivation; JSBSim's convention, FGAuxiliary: aerodynamic rates = body rate
minus gust rate, ``vAeroPQR = vPQR - TurbPQR``). A gust field frozen in the air is flown through at
V along body x; a point of the airframe at r moves with v_cg + omega x r, the air there with the
gust at r, to first order in r:

* tail, r = (-l, 0, 0): the airframe moves down at w + q l, the air at w_g - l dw_g/dx; the relative
  downward velocity is (w - w_g) + l (q + dw_g/dx), what a pitch rate q + dw_g/dx gives in still air:
  q_air = q - q_g with **q_g = -dw_g/dx**;
* fin, r = (-l, 0, 0): the airframe moves right at v - r l, the air at v_g - l dv_g/dx; relative
  (v - v_g) - l (r - dv_g/dx): r_air = r - r_g with **r_g = +dv_g/dx**;
* right wing tip, r = (0, s, 0): down at w + p s, the air at w_g + s dw_g/dy; relative
  (w - w_g) + s (p - dw_g/dy): **p_g = +dw_g/dy** (a gradient of its own, independent of w_g in the
  Dryden model, so its sign is a convention).

Frozen field: d/dx = (1/V) d/dt along the path, so q_g = -(1/V) dw_g/dt and r_g = +(1/V) dv_g/dt
(then low-passed over the span, 1/(1 + 4b s/(pi V)) and 1/(1 + 3b s/(pi V))): opposite signs, as
MIL-F-8785C's +-(s/V) and -+(s/V). Yeager 1998 eqs. (34)-(35), as FGWinds codes them, give both the
same sign: xi_q = +(pi/4b) delta xi_w and xi_r = +(pi/3b) delta xi_v, filtered. FGWinds resolves
(xi_u, xi_v) and (xi_p, xi_q) in a horizontal frame turned by the wind azimuth psi_w (north =
cos psi_w xi_u + sin psi_w xi_v, east = -sin psi_w xi_u + cos psi_w xi_v; P, Q likewise), xi_w and
xi_r along down, then turns the rates into the body (``Tl2b``). Flying north (the paper's turn starts
on heading 0, stability axes) with psi_w = 0 that is q_g wrong and r_g right; with psi_w = pi, q_g
right and r_g wrong: no psi_w makes both right (the pair (w_g -> q_g, v_g -> r_g) keeps its signs
under any rotation; Yeager's signs are its mirror image). psi_w was not even chosen: the initial
condition left a steady wind of rounding size (-1.1e-13 ft/s north, -3.3e-14 east) and FGWinds set
psi_w = atan2(east, north) = 3.43 rad from it.

Both plants now fly the right signs, in the same frame:

* JSBSim: the steady wind is set exactly to zero and psi_w to 0 after ``run_ic``
  (:func:`aircraft.jsbsim_fdm.zero_steady_wind`, checked); the variant's aerodynamics read
  ``vvroll/[pqr]-aero-rad_sec``, JSBSim's rates with the east (pitch-gust, xi_q) component of its
  rate turbulence reflected (:func:`aircraft.f16_fcs.aero_rate_functions`), computed by the FCS
  after FGWinds in the same step; in still air they are JSBSim's own aero rates.
* Truth model: the same discrete filters (MIL-STD-1797A form as JSBSim codes it, Yeager 1998 eqs.
  (30)-(35) with eq. (34)'s sign turned), the same sigma, L, tau and the same NED resolution
  (psi_w = 0: u along north, v east; rate gusts p about north, q about east, r about down, turned
  into the airframe), at the same 400-Hz step, driven by its own numpy generator
  (``SeedSequence([seed, TURBULENCE_STREAM])``); and the same 1-cosine profile. The wind enters the
  reduced model where air-relative quantities enter it, and only there:

    alpha_air = atan((W - w_z) / (U - w_x)),  beta_air = atan((V - w_y) / (U - w_x)),
    (P, Q, R)_air = (P, Q, R) - (p, q, r)_turb         (stability axes; U = the model's speed)
    x_dot = f(x, u) - A_aero (x - x_air)

with A_aero the aerodynamic part of Eqs. (1)-(5) (the L_p, L_r, L_beta, M_alpha, M_q, N_p, N_r,
N_beta, Z_alpha, Z_q, Y_p, Y_r, Y_beta terms; the kinematic and gravity terms see the inertial
state). The plant reports air-relative alpha and beta (as JSBSim's aero angles are) and inertial
rates (what gyros measure; JSBSim's velocities/p-rad_sec).

The generators (FGWinds' recursion and deviates, a recorded path played back) are in
:mod:`aircraft.turbulence`. Both plants keep FGWinds' frame: the turbulence is resolved in NED axes fixed at psi_w = 0, so as the
aircraft turns away from north its longitudinal and lateral gusts and its pitch and roll gusts mix
(cos/sin of the heading change; the 72-deg turn turns 0.13 rad/s). The truth model does the same, so
the plants stay equivalent.

Equivalent: the filters, intensities, scale lengths, the gust profile and direction, the rate-gust
signs, their entry into alpha, beta and the rates, the u-gust's airspeed change (through the airspeed
derivatives c_[yzlmn]_u extracted from JSBSim: dynamic pressure, Mach tables, the LEF law, and their change
with the state, :func:`speed_derivatives_at`), and the
sample path: the truth model draws FGWinds' own deviates for the seed (:class:`aircraft.turbulence.
FGWindsNormal`; ``truth_generator = "numpy"`` for an independent path), differing only through the
filters' airspeed (JSBSim's moves with the aircraft, the truth model's is the trim's). A recorded path
can be replayed (``TruthModelPlant.replay``, :class:`aircraft.turbulence.ReplayedTurbulence`). Not
equivalent: JSBSim's nonlinear aero tables at the air-relative angles vs. constant derivatives, and its
free airspeed and altitude (the truth model holds U and q-bar: harness.criteria.hypothesis). Tustin
turbulence has no truth equivalent here: the truth run is then recorded as "no turbulence" (run.json
``atmosphere_flown``); its rate gusts (Yeager eqs. (23), (25)) carry the same sign pair and get the same
correction on JSBSim. A steady uniform wind is not offered: it does not change the air-relative dynamics.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from aircraft import frames
from aircraft.derivatives import DerivativeSet
from aircraft.turbulence import (TURBULENCE_STREAM, MilspecTurbulence, ReplayedTurbulence, dryden_parameters,
                                 turbulence_seed)

TURBULENCE_MODELS = ("none", "milspec", "tustin")
JSBSIM_TURB_TYPE = {"none": 0, "milspec": 3, "tustin": 4}
SEVERITY_INDEX = {"light": 3, "moderate": 4, "severe": 6}  # FGWinds doc (MIL-F-8785C Fig. 7 curves)
MAX_GUST_FPS = 150.0


@dataclass(frozen=True)
class Gust:
    """A 1-cosine gust in the local frame: peak wind (north, east, down) ft/s (the air moving that way;
    down_fps < 0 is an up-gust, raising alpha); from t_s it rises over ramp_s as (1 - cos)/2, holds
    hold_s, and decays over decay_s (s)."""

    t_s: float
    north_fps: float = 0.0
    east_fps: float = 0.0
    down_fps: float = 0.0
    ramp_s: float = 0.5
    hold_s: float = 0.0
    decay_s: float = 0.5

    @property
    def vector_ned_fps(self) -> np.ndarray:
        return np.array([self.north_fps, self.east_fps, self.down_fps])

    @property
    def end_s(self) -> float:
        return self.t_s + self.ramp_s + self.hold_s + self.decay_s

    def factor(self, elapsed_s: float) -> float:
        """FGWinds::CosineGustProfile: 0 .. 1 at ``elapsed_s`` since the start."""
        r, h, d = self.ramp_s, self.hold_s, self.decay_s
        if 0.0 <= elapsed_s <= r:
            return (1.0 - math.cos(math.pi * elapsed_s / r)) / 2.0
        if r < elapsed_s <= r + h:
            return 1.0
        if r + h < elapsed_s <= r + h + d:
            return (1.0 - math.cos(math.pi * (1.0 - (elapsed_s - r - h) / d))) / 2.0
        return 0.0


@dataclass(frozen=True)
class AtmosphereSettings:
    """turbulence: none | milspec | tustin; severity: MIL-F-8785C curve index 0..7 (0 = off);
    windspeed_20ft_fps: wind at 20 ft AGL (ft/s), the intensity below 2000 ft; gusts: 1-cosine gusts;
    truth_generator: "fgwinds" (default: the truth model draws JSBSim's deviates for the seed, both plants
    fly one sample path) or "numpy" (an independent path; not a scenario key: harness.agreement's
    statistical comparison sets it)."""

    turbulence: str = "none"
    severity: int = 0
    windspeed_20ft_fps: float = 0.0
    gusts: tuple[Gust, ...] = ()
    truth_generator: str = "fgwinds"  # the truth model's deviates: FGWinds' own (JSBSim's path) or numpy's

    @property
    def turbulent(self) -> bool:
        return self.turbulence != "none" and self.severity > 0

    @property
    def active(self) -> bool:
        return self.turbulent or bool(self.gusts)

    def describe(self, plant: str, seed: int) -> str:
        """What the plant of that name flies (run.json "atmosphere_flown", a plant-dependent string)."""
        if not self.active:
            return "still air"
        parts = []
        if self.turbulent:
            if plant == "jsbsim":
                parts.append(f"JSBSim FGWinds {self.turbulence} turbulence, severity {self.severity}, "
                             f"atmosphere/randomseed {turbulence_seed(seed)}")
            elif self.turbulence == "milspec" and self.truth_generator == "fgwinds":
                parts.append(f"vvroll equivalent milspec turbulence, severity {self.severity}, JSBSim's sample "
                             f"path (FGWinds' deviates, atmosphere/randomseed {turbulence_seed(seed)})")
            elif self.turbulence == "milspec":
                parts.append(f"vvroll equivalent milspec turbulence, severity {self.severity}, own sample path "
                             f"(numpy SeedSequence([{seed}, {TURBULENCE_STREAM}]))")
            else:
                parts.append(f"no turbulence ({self.turbulence} has no truth-model equivalent)")
        if self.gusts:
            parts.append(f"{len(self.gusts)} 1-cosine gust(s)")
        return "; ".join(parts)

    def to_dict(self) -> dict:
        """The settings (the same for both plants), for run.json "atmosphere"."""
        return {"active": self.active, "turbulence": self.turbulence, "severity": self.severity,
                "windspeed_20ft_fps": self.windspeed_20ft_fps, "gusts": [asdict(g) for g in self.gusts],
                "truth_equivalent": self.turbulence in ("none", "milspec"), "truth_generator": self.truth_generator}


def aero_matrix(d: DerivativeSet) -> np.ndarray:
    """A_aero (5x5): the aerodynamic terms of (P, Q, R, W/U, V/U)-dot in (P, Q, R, alpha, beta)."""
    return np.array([
        [d.c_l_p, 0.0, d.c_l_r, 0.0, d.c_l_beta],
        [0.0, d.c_m_q, 0.0, d.c_m_alpha, 0.0],
        [d.c_n_p, 0.0, d.c_n_r, 0.0, d.c_n_beta],
        [0.0, d.c_z_q, 0.0, d.c_z_alpha, 0.0],
        [d.c_y_p, 0.0, d.c_y_r, 0.0, d.c_y_beta],
    ])


def aero_terms(d: DerivativeSet, x_fast, surfaces_rad) -> np.ndarray:
    """The aerodynamic terms of Eqs. (1)-(5) at (P, Q, R rad/s, alpha, beta rad) and (de, da, dr) rad, rows
    (P_dot, Q_dot, R_dot [1/s^2], W/U_dot, V/U_dot [1/s]): what scales with qbar. Not in it: the inertial
    coupling, kinematic and gravity terms, thrust (its Z part, :func:`thrust_z_1_s`, and moment c_m_t)."""
    p, q, r, alpha, beta = x_fast
    de, da, dr = surfaces_rad
    return np.array([
        d.c_l_beta * beta + d.c_l_p * p + d.c_l_r * r + d.c_l_da * da + d.c_l_dr * dr,
        d.c_m_0 + d.pitch_moment_alpha(alpha) + d.c_m_q * q + d.c_m_de * de,
        d.c_n_beta * beta + d.c_n_p * p + d.c_n_r * r + d.c_n_da * da + d.c_n_dr * dr,
        d.c_z_alpha * (alpha - d.alpha0l_stab_rad) + d.c_z_q * q + d.c_z_de * de,
        d.c_y_beta * beta + d.c_y_p * p + d.c_y_r * r + d.c_y_dr * dr,
    ])


def speed_derivatives(d: DerivativeSet) -> np.ndarray:
    """D_u: the aerodynamic terms' change per ft/s of airspeed (rows P, Q, R, W/U, V/U as aero_terms; 0 where
    the set has none). At the 3-g trim the pitch row is ~15x what dynamic pressure alone gives (Mach tables
    and the LEF's qbar/p_s law: measured, docs)."""
    return np.array([d.c_l_u or 0.0, d.c_m_u or 0.0, d.c_n_u or 0.0, d.c_z_u or 0.0, d.c_y_u or 0.0])


def speed_derivatives_at(d: DerivativeSet, x_air, surfaces_rad) -> np.ndarray:
    """D_u at a state: the aerodynamic terms' change per ft/s of airspeed (rows as :func:`speed_derivatives`)
    at the air-relative fast state ``x_air`` (P, Q, R rad/s, alpha, beta rad) and ``surfaces_rad`` (de, da,
    dr): :func:`speed_derivatives` plus their measured change with the state from the extraction point,
    D_u(x) = D_u + H (x - x_ref) (DerivativeSet.speed_state_derivatives, .speed_reference; sums taken in
    column order). JSBSim's airspeed derivatives move with the state (the aileron's and the rates' moments
    scale with q-bar, the LEF's q-bar/p_s law couples into beta): in the paper roll (P -1.6 rad/s, aileron
    -16.5 deg) dL'/dV is -0.0075 1/s^2 per ft/s against -0.00015 at the trim; this gives -0.0075. A set
    without H: the constant D_u."""
    du = speed_derivatives(d)
    h, ref = d.speed_state_derivatives, d.speed_reference
    if h is None or ref is None:
        return du
    x = (x_air[0], x_air[1], x_air[2], x_air[3], x_air[4], surfaces_rad[0], surfaces_rad[1], surfaces_rad[2])
    dx = [float(x[j]) - ref[j] for j in range(8)]
    out = np.empty(5)
    for i in range(5):
        acc = 0.0
        for j in range(8):
            acc += h[8 * i + j] * dx[j]
        out[i] = du[i] + acc
    return out


def thrust_z_1_s(d: DerivativeSet) -> float:
    """Thrust's part of the Z equation's constant (1/s): z_intercept + c_z_alpha alpha0l_stab."""
    return d.z_intercept_1_s + d.c_z_alpha * d.alpha0l_stab_rad


class TruthDisturbance:
    """The equivalent disturbance for the truth model: ``advance(t_s)`` once per 400-Hz step, then
    ``offset(x7, psi)`` = x_fast - x_air (P, Q, R rad/s, alpha, beta rad) at the held sample.
    ``replay``: a :class:`ReplayedTurbulence` flown instead of the model's own generator."""

    def __init__(self, settings: AtmosphereSettings, altitude_ft: float, airspeed_fps: float, dt_s: float,
                 seed: int, replay: ReplayedTurbulence | None = None):
        self.settings = settings
        self.u_fps = airspeed_fps
        self.turb = replay
        if replay is None and settings.turbulent and settings.turbulence == "milspec":
            self.turb = MilspecTurbulence(dryden_parameters(altitude_ft, settings.severity,
                                                            settings.windspeed_20ft_fps, airspeed_fps, dt_s), seed,
                                          settings.truth_generator)
        self.wind_ned = np.zeros(3)
        self.rates_ned = np.zeros(3)

    @property
    def active(self) -> bool:
        return self.turb is not None or bool(self.settings.gusts)

    def advance(self, t_s: float) -> None:
        wind, rates = (self.turb.step() if self.turb else (np.zeros(3), np.zeros(3)))
        for g in self.settings.gusts:
            if g.t_s - 1e-9 <= t_s <= g.end_s + 1e-9:
                wind = wind + g.factor(t_s - g.t_s) * g.vector_ned_fps
        self.wind_ned, self.rates_ned = wind, rates

    def air_relative(self, x7: np.ndarray, psi_rad: float) -> tuple[np.ndarray, float]:
        """(x_air, dv_fps): the air-relative fast state (P, Q, R rad/s, alpha, beta rad) and the change of
        airspeed |v_air| - |v| (ft/s; v = U (1, V/U, W/U), stability axes; -u_g to first order) at the
        held sample."""
        p, q, r, v_u, w_u, theta, phi = x7
        c = frames.dcm_ned_to_body(phi, theta, psi_rad)  # NED -> stability frame
        wx, wy, wz = c @ self.wind_ned
        pt, qt, rt = c @ self.rates_ned
        u = self.u_fps
        ax, ay, az = u - wx, v_u * u - wy, w_u * u - wz
        x_air = np.array([p - pt, q - qt, r - rt, math.atan2(az, ax), math.atan2(ay, ax)])
        return x_air, math.sqrt(ax * ax + ay * ay + az * az) - u * math.sqrt(1.0 + v_u * v_u + w_u * w_u)

    def correction(self, d: DerivativeSet, x7: np.ndarray, psi_rad: float, surfaces_rad) -> np.ndarray:
        """c (7) with x_dot = f(x, u) - c: the aerodynamic terms of Eqs. (1)-(5) at the air-relative state,
        plus the airspeed change's (speed_derivatives_at the air-relative state and the surfaces (rad)),
        instead of at the inertial state: c = A_aero (x - x_air) - D_u(x_air, surfaces) dv, in the order
        (P, Q, R, V/U, W/U, theta, phi)."""
        x_air, dv = self.air_relative(x7, psi_rad)
        fast = np.array([x7[0], x7[1], x7[2], math.atan(x7[4]), math.atan(x7[3])])
        c = aero_matrix(d) @ (fast - x_air) - speed_derivatives_at(d, x_air, surfaces_rad) * dv
        out = np.zeros(7)
        out[[0, 1, 2, 4, 3]] = c
        return out

    def load_factor_g(self, d: DerivativeSet, x7: np.ndarray, surfaces_rad, psi_rad: float) -> float:
        """Normal load factor (g) of the Z force: aero at the air-relative state and airspeed, plus thrust."""
        x_air, dv = self.air_relative(x7, psi_rad)
        z = (aero_terms(d, x_air, surfaces_rad)[3] + speed_derivatives_at(d, x_air, surfaces_rad)[3] * dv
             + thrust_z_1_s(d))
        return -(d.u_bar_fps / d.g_ft_s2) * z

    def offset(self, x7: np.ndarray, psi_rad: float) -> np.ndarray:
        p, q, r, v_u, w_u, theta, phi = x7
        c = frames.dcm_ned_to_body(phi, theta, psi_rad)  # NED -> stability frame
        wx, wy, wz = c @ self.wind_ned
        pt, qt, rt = c @ self.rates_ned
        u = self.u_fps
        alpha, beta = math.atan(w_u), math.atan(v_u)
        alpha_air = math.atan2(w_u * u - wz, u - wx)
        beta_air = math.atan2(v_u * u - wy, u - wx)
        return np.array([pt, qt, rt, alpha - alpha_air, beta - beta_air])
