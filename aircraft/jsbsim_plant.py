"""The full JSBSim F-16 as a plant: direct surfaces through first-order actuators.

JSBSim integrates at ``dt_s`` (1/400 s by default, finer than the 1/200 s the
brief asks for); the actuator model (:mod:`aircraft.actuators`) advances with it
and writes the surface properties the aerodynamics read before each JSBSim step.
Throttle is held at its trim value. Outputs are converted to the stability frame
fixed at the trim (:mod:`aircraft.frames`).
"""

from __future__ import annotations

import math

from aircraft import damage, frames, frames_kernel, jsbsim_fdm, navigation
from aircraft.actuators import Actuators, ActuatorSettings
from aircraft.atmosphere import AtmosphereSettings
from aircraft.config import DEFAULT as DEFAULT_CONFIG
from aircraft.config import AircraftConfig
from aircraft.condition import PlantDivergence, PlantState, SurfaceCommand
from aircraft.trim import Trim

# Domain of the F-16 aero tables (NASA TP-1538 data as carried by JSBSim).
ALPHA_BODY_RANGE_RAD = (math.radians(-10.0), math.radians(45.0))
BETA_MAX_RAD = math.radians(30.0)


class JSBSimPlant:
    """Plant interface: reset(trim) -> state, step(cmd, duration_s) -> state,
    state(), apply_failure(surface, fraction), clear_failures()."""

    name = "jsbsim"

    def __init__(self, actuators: ActuatorSettings | None = None, dt_s: float = 1.0 / 400.0,
                 config: AircraftConfig = DEFAULT_CONFIG):
        """``config``: the airframe flown (its actuators are used unless ``actuators`` is given)."""
        self.dt_s = dt_s
        self.config = config
        self.actuator_settings = actuators or config.actuators.settings()
        self.fdm = jsbsim_fdm.new_fdm(dt_s, config)
        self._surface_nodes = jsbsim_fdm.property_nodes(self.fdm, jsbsim_fdm.SURFACE_PROPERTIES)
        self._state_nodes = jsbsim_fdm.property_nodes(self.fdm, jsbsim_fdm.STATE_PROPERTIES)
        self._state_getters = [node.get_double_value for node in self._state_nodes]
        self._surface_setters = [node.set_double_value for node in self._surface_nodes]
        self.actuators = Actuators(self.actuator_settings)
        self.trim: Trim | None = None
        self.t_s = 0.0
        self.atmosphere, self.seed = AtmosphereSettings(), 0
        self.pending_gusts: list = []

    def set_atmosphere(self, settings: AtmosphereSettings, seed: int) -> None:
        """JSBSim's own turbulence and 1-cosine gusts (aircraft.atmosphere) from the next reset on."""
        self.atmosphere, self.seed = settings, seed

    def reset(self, trim: Trim) -> PlantState:
        if trim.config.airframe_key() != self.config.airframe_key():
            raise ValueError("the trim was computed for another airframe configuration than this plant's")
        self.trim = trim
        self.clear_failures()
        jsbsim_fdm.set_state(self.fdm, trim.body, trim.surfaces_rad, trim.throttle_cmd_norm)
        jsbsim_fdm.engine_steady_state(self.fdm)
        jsbsim_fdm.refresh_outputs(self.fdm)  # else the first row's nz_g is the previous state's
        self.fdm.set_dt(self.dt_s)
        self.actuators.reset(trim.surfaces_rad)
        self.t_s = 0.0
        jsbsim_fdm.set_turbulence(self.fdm, self.atmosphere, self.seed)  # after run_ic: a fresh generator
        self.pending_gusts = sorted(self.atmosphere.gusts, key=lambda g: g.t_s)
        return self.state()

    def apply_failure(self, surface: str, fraction: float) -> None:
        """Set the remaining fraction of a surface (rudder area, aileron or elevator effectiveness)."""
        damage.validate_fraction(surface, fraction)
        self.fdm[damage.property_for(surface)] = fraction

    def clear_failures(self) -> None:
        for name, value in damage.INTACT.properties().items():
            self.fdm[name] = value

    def step(self, command: SurfaceCommand, duration_s: float) -> PlantState:
        """Hold ``command`` (rad) for ``duration_s`` and return the state at the end."""
        self.actuators.set_command(command.as_tuple())
        n = max(1, int(round(duration_s / self.dt_s)))
        _, ends = self.actuators.run(self.dt_s, n)  # every sub-step's deflections, one compiled call
        set_de, set_da, set_dr = self._surface_setters
        run, dt_s, gusts, t_s = self.fdm.run, self.dt_s, self.pending_gusts, self.t_s
        for de, da, dr in ends.tolist():
            if gusts and t_s + 1e-9 >= gusts[0].t_s:
                jsbsim_fdm.start_cosine_gust(self.fdm, gusts.pop(0))
            set_de(de)  # what jsbsim_fdm.set_surfaces writes, by node
            set_da(da)
            set_dr(dr)
            run()
            t_s += dt_s  # the same sums as self.t_s += dt_s every sub-step
            self.t_s = t_s
        values = [get() for get in self._state_getters]
        self._check(values)
        return self._state_of(values)

    def _check(self, values) -> None:
        """Divergence checks on the values read (jsbsim_fdm.STATE_PROPERTIES order)."""
        p_b, r_b, h, alpha_b, beta = values[3], values[5], values[9], values[10], values[11]
        isfinite = math.isfinite
        if not (isfinite(alpha_b) and isfinite(beta) and isfinite(h) and isfinite(p_b) and isfinite(r_b)):
            raise PlantDivergence(self.t_s, "JSBSim state is not finite")
        lo, hi = ALPHA_BODY_RANGE_RAD
        if not lo <= alpha_b <= hi:
            raise PlantDivergence(self.t_s, f"body alpha {math.degrees(alpha_b):.1f} deg left the aero tables "
                                            f"[{math.degrees(lo):.0f}, {math.degrees(hi):.0f}] deg")
        if abs(beta) > BETA_MAX_RAD:
            raise PlantDivergence(self.t_s, f"sideslip {math.degrees(beta):.1f} deg beyond +/-30 deg")
        if h < 100.0:
            raise PlantDivergence(self.t_s, f"altitude {h:.0f} ft: hit the ground")

    def state(self) -> PlantState:
        return self._state_of([get() for get in self._state_getters])

    def _state_of(self, values) -> PlantState:
        """The PlantState of the values read (jsbsim_fdm.STATE_PROPERTIES order): one compiled call
        turns them into the stability frame (aircraft.frames_kernel; :meth:`state_reference` is the
        Python it is tested equal to)."""
        u, v, w, p_b, q_b, r_b, phi_b, theta_b, psi_b, h, alpha_b, _, mach, nz, lat, lon, gamma, vt = values
        p, q, r, alpha_s, beta, phi_s, theta_s, psi_s = frames_kernel.body_to_stab(
            u, v, w, p_b, q_b, r_b, phi_b, theta_b, psi_b, self.trim.alpha_body_rad)
        north, east = navigation.north_east_ft(lat, lon, h)
        act = self.actuators
        de, da, dr = act.position.tolist()  # floats (unpacking the array: numpy scalars, 8x slower)
        rde, rda, rdr = act.rate_rad_s().tolist()
        return PlantState.from_values((  # PlantState's field order (state_reference: the same by name)
            self.t_s, p, q, r, alpha_s, beta, theta_s, phi_s,
            de, da, dr, rde, rda, rdr,
            alpha_b, mach, h, nz, act.saturation_events, tuple(act.rate_limited.tolist()),
            psi_s, gamma, vt, north, east, lat, lon))

    def step_reference(self, command: SurfaceCommand, duration_s: float) -> PlantState:
        """The Python reference of :meth:`step`: the actuators' Python step, surfaces written by name."""
        self.actuators.set_command(command.as_tuple())
        n = max(1, int(round(duration_s / self.dt_s)))
        for _ in range(n):
            if self.pending_gusts and self.t_s + 1e-9 >= self.pending_gusts[0].t_s:
                jsbsim_fdm.start_cosine_gust(self.fdm, self.pending_gusts.pop(0))
            jsbsim_fdm.set_surfaces(self.fdm, self.actuators.step(self.dt_s))
            self.fdm.run()
            self.t_s += self.dt_s
        self._check([self.fdm[name] for name in jsbsim_fdm.STATE_PROPERTIES])
        return self.state_reference()

    def state_reference(self) -> PlantState:
        """The Python reference of :meth:`state`: properties by name, aircraft.frames' conversions."""
        f, a_ref = self.fdm, self.trim.alpha_body_rad
        b = jsbsim_fdm.body_state(f)
        p, q, r = frames.rates_body_to_stab(b.p_rad_s, b.q_rad_s, b.r_rad_s, a_ref)
        alpha_s, beta = frames.aero_angles_stab(b.u_fps, b.v_fps, b.w_fps, a_ref)
        phi_s, theta_s, psi_s = frames.euler_body_to_stab(b.phi_rad, b.theta_rad, b.psi_rad, a_ref)
        lat, lon = f["position/lat-geod-deg"], f["position/long-gc-deg"]
        north, east = navigation.north_east_ft(lat, lon, b.altitude_ft)
        de, da, dr = self.actuators.position
        rde, rda, rdr = self.actuators.rate_rad_s()
        return PlantState(
            t_s=self.t_s, p_stab_rad_s=p, q_stab_rad_s=q, r_stab_rad_s=r,
            alpha_stab_rad=alpha_s, beta_rad=beta, theta_stab_rad=theta_s, phi_stab_rad=phi_s,
            elevator_rad=de, aileron_rad=da, rudder_rad=dr,
            elevator_rate_rad_s=rde, aileron_rate_rad_s=rda, rudder_rate_rad_s=rdr,
            alpha_body_rad=f["aero/alpha-rad"], mach=f["velocities/mach"], altitude_ft=b.altitude_ft,
            nz_g=f["accelerations/Nz"], surfaces_saturated=self.actuators.saturation_events,
            rate_limited=tuple(self.actuators.rate_limited.tolist()),
            psi_stab_rad=psi_s, gamma_rad=f["flight-path/gamma-rad"], tas_fps=f["velocities/vt-fps"],
            north_ft=north, east_ft=east, latitude_deg=lat, longitude_deg=lon,
        )
