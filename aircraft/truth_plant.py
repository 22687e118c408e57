"""The paper's 7-state nonlinear model (Eqs. (1)-(7)) as a plant.

Same actuator model and interface as :class:`aircraft.jsbsim_plant.JSBSimPlant`.
Integrated with classical RK4 at ``dt_s`` (1/400 s); within a sub-step the
surface deflection follows the exact first-order response to the held command,
behind the hardware rate limits of :mod:`aircraft.actuators`.
A failure switches the derivative set at the instant it is applied, to the set
extracted from the damaged JSBSim aircraft (:func:`aircraft.extraction.extract`).
"""

from __future__ import annotations

import dataclasses
import math
from typing import Callable

import numpy as np

from aircraft import damage, frames, navigation_kernel, reduced_model, truth_kernel
from aircraft.atmosphere import AtmosphereSettings, TruthDisturbance
from aircraft.actuators import Actuators, ActuatorSettings
from aircraft.condition import PlantDivergence, PlantState, SurfaceCommand
from aircraft.derivatives import DerivativeSet
from aircraft.navigation import TruthNavigation
from aircraft.trim import Trim

DerivativeSource = Callable[[damage.Damage], DerivativeSet]  # damage state -> derivative set

ALPHA_STAB_MAX_RAD = math.radians(30.0)
BETA_MAX_RAD = math.radians(30.0)


class TruthModelPlant:
    """Plant interface over the reduced model; ``derivatives_for(damage.INTACT)`` is the intact set."""

    name = "truth"

    def __init__(self, derivatives_for: DerivativeSource, actuators: ActuatorSettings | None = None,
                 dt_s: float = 1.0 / 400.0):
        self.derivatives_for = derivatives_for
        self.dt_s = dt_s
        self.actuators = Actuators(actuators or ActuatorSettings())  # F-16 hardware limits by default
        self.damage = damage.INTACT
        self.derivatives = derivatives_for(damage.INTACT)
        self.x = np.zeros(7)
        self.t_s = 0.0
        self.trim: Trim | None = None
        self.atmosphere, self.seed = AtmosphereSettings(), 0
        self.disturbance: TruthDisturbance | None = None
        self.replay = None  # an aircraft.atmosphere.ReplayedTurbulence to fly instead of the own generator
        self.nav = TruthNavigation(0.0, 0.0, float("nan"))  # set at reset
        self.psi_stab_rad = 0.0
        self._no_corr = np.zeros(truth_kernel.N_STATE)
        self._packed_vec, self._packed_for = None, None

    def set_atmosphere(self, settings: AtmosphereSettings, seed: int) -> None:
        """Turbulence and gusts from the next reset on: the equivalent disturbance of aircraft.atmosphere."""
        self.atmosphere, self.seed = settings, seed

    def reset(self, trim: Trim) -> PlantState:
        """Start in the model's own steady turn at the JSBSim trim's rates and bank."""
        self.trim = trim
        self.clear_failures()
        d = self.derivatives
        p, q, r = trim.rates_stab_rad_s
        beta, da, dr = reduced_model.lateral_trim(d, p, q, r, trim.theta_stab_rad, trim.phi_stab_rad)
        q, de = reduced_model.longitudinal_trim(d, p, r, beta, trim.theta_stab_rad, trim.phi_stab_rad)
        self.x = np.array([p, q, r, math.tan(beta), 0.0, trim.theta_stab_rad, trim.phi_stab_rad])
        self.actuators.reset((de, da, dr))
        self.t_s = 0.0
        dist = TruthDisturbance(self.atmosphere, trim.condition.altitude_ft, d.u_bar_fps, self.dt_s, self.seed,
                                self.replay)
        self.disturbance = dist if dist.active else None
        b = trim.body  # heading of the stability frame: to resolve the NED wind, and the trajectory
        self.psi_stab_rad = frames.euler_body_to_stab(b.phi_rad, b.theta_rad, b.psi_rad, trim.alpha_body_rad)[2]
        self.nav = TruthNavigation(d.u_bar_fps, self.psi_stab_rad, trim.condition.altitude_ft)
        return self.state()

    def apply_failure(self, surface: str, fraction: float) -> None:
        """Set the remaining fraction of ``surface`` (see aircraft.damage); switches the derivative set."""
        self.damage = self.damage.with_surface(surface, fraction)
        self.derivatives = self.derivatives_for(self.damage)

    def clear_failures(self) -> None:
        self.damage = damage.INTACT
        self.derivatives = self.derivatives_for(damage.INTACT)

    def step(self, command: SurfaceCommand, duration_s: float) -> PlantState:
        """Hold ``command`` (rad) for ``duration_s``; RK4 sub-steps of dt_s, compiled
        (:mod:`aircraft.truth_kernel`; :meth:`step_reference` is the Python it is tested equal to)."""
        h = self.dt_s
        self.actuators.set_command(command.as_tuple())
        n = max(1, int(round(duration_s / h)))
        start, x_start = self.actuators.position, self.x.copy()
        mids, ends = self.actuators.run(h, n)  # the deflections do not depend on the airframe state
        k = self._packed()
        if not self.disturbance:
            xs, bad = truth_kernel.rk4_steps(k, self.x, start, mids, ends, h, self._no_corr)
            last = n - 1 if bad < 0 else bad
            for _ in range(last + 1):
                self.t_s += h
            self.x = xs[last].copy()
            if bad >= 0:
                raise PlantDivergence(self.t_s, "truth-model state is not finite")
        else:  # x_dot = f(x, u) - c(x, sample), the correction of each sub-step's sample held over it
            dist, t = self.disturbance, self.t_s
            winds, rates = np.empty((n, 3)), np.empty((n, 3))
            for i in range(n):  # the samples do not depend on the state: all of them first
                dist.advance(t)
                winds[i], rates[i] = dist.wind_ned, dist.rates_ned
                t += h
            xs, bad, psi = truth_kernel.rk4_disturbed_steps(k, self.x, start, mids, ends, h, winds, rates,
                                                            dist.u_fps, self.psi_stab_rad)
            last = n - 1 if bad < 0 else bad
            for _ in range(last + 1):
                self.t_s += h
            self.x, self.psi_stab_rad = xs[last].copy(), psi
            if bad >= 0:
                raise PlantDivergence(self.t_s, "truth-model state is not finite")
        self._navigate(x_start, n * h, navigation_kernel.advance)
        return self._checked_state()

    def _navigate(self, x_start: np.ndarray, duration_s: float, advance=None) -> None:
        """The trajectory over the step just flown (aircraft.navigation: Heun over the whole step; the
        wind's heading above moves by sub-steps within it and is set to the navigation's at its end).
        ``advance``: navigation_kernel.advance (compiled); None: the reference, TruthNavigation.advance."""
        if advance is None:
            self.nav.advance(x_start, self.x, duration_s)
        else:
            advance(self.nav, x_start, self.x, duration_s)
        self.psi_stab_rad = self.nav.psi_rad

    def _packed(self) -> np.ndarray:
        """The current derivative set packed for the kernel (once per set)."""
        if self._packed_for is not self.derivatives:
            self._packed_vec, self._packed_for = truth_kernel.pack(self.derivatives), self.derivatives
        return self._packed_vec

    def step_reference(self, command: SurfaceCommand, duration_s: float) -> PlantState:
        """The Python reference of :meth:`step` (what the kernel is tested equal to)."""
        d, h = self.derivatives, self.dt_s
        self.actuators.set_command(command.as_tuple())
        n = max(1, int(round(duration_s / h)))
        f, x_start = reduced_model.derivative7, self.x.copy()
        if self.disturbance:  # x_dot = f(x, u) - A_aero (x - x_air), the offset held over each sub-step
            dist = self.disturbance

            def f(d_, x_, u_, _plain=reduced_model.derivative7):
                return _plain(d_, x_, u_) - corr
        for _ in range(n):
            if self.disturbance:
                dist.advance(self.t_s)
                corr = dist.correction(d, self.x, self.psi_stab_rad, self.actuators.position)
            s0 = self.actuators.position.copy()
            um = self.actuators.position_after(0.5 * h)  # lag, rate and position limits at the midpoint
            u1 = self.actuators.step(h)
            u0 = s0
            x = self.x
            k1 = f(d, x, u0)
            k2 = f(d, x + 0.5 * h * k1, um)
            k3 = f(d, x + 0.5 * h * k2, um)
            k4 = f(d, x + h * k3, u1)
            self.x = x + (h / 6.0) * (k1 + 2 * k2 + 2 * k3 + k4)
            self.t_s += h
            if self.disturbance:
                _, q_, r_, _, _, th_, ph_ = x
                self.psi_stab_rad += h * (q_ * math.sin(ph_) + r_ * math.cos(ph_)) / math.cos(th_)
            if not np.all(np.isfinite(self.x)):
                raise PlantDivergence(self.t_s, "truth-model state is not finite")
        self._navigate(x_start, n * h)
        return self._checked_state(reference=True)

    def _checked_state(self, reference: bool = False) -> PlantState:
        alpha, beta = math.atan(self.x[4]), math.atan(self.x[3])
        if abs(alpha) > ALPHA_STAB_MAX_RAD or abs(beta) > BETA_MAX_RAD:
            raise PlantDivergence(self.t_s, f"alpha_stab {math.degrees(alpha):.1f} deg / beta "
                                            f"{math.degrees(beta):.1f} deg outside the model's validity (30 deg)")
        return self.state_reference() if reference else self.state()

    def _plant_state(self, p, q, r, alpha, beta, theta, phi, surfaces_rad, rates_rad_s, nz_g, tr) -> PlantState:
        """The PlantState of :meth:`state` and :meth:`state_reference`: rates rad/s and angles rad in
        stability axes, surfaces (elevator, aileron, rudder) rad and rad/s, nz g, ``tr`` the
        navigation's trajectory: aircraft.navigation.Trajectory's fields as a tuple in its order
        (navigation_kernel.trajectory_values)."""
        trim = self.trim
        de, da, dr = surfaces_rad
        rde, rda, rdr = rates_rad_s
        psi, gamma, tas, north, east, altitude, lat, lon = tr
        return PlantState.from_values((  # PlantState's field order, t_s ... longitude_deg
            self.t_s, p, q, r, alpha, beta, theta, phi,
            de, da, dr, rde, rda, rdr,
            alpha + (trim.alpha_body_rad if trim else 0.0),  # alpha_body_rad
            trim.condition.mach if trim else float("nan"),  # mach
            altitude, nz_g, self.actuators.saturation_events, tuple(self.actuators.rate_limited.tolist()),
            psi, gamma, tas, north, east, lat, lon))

    def state(self) -> PlantState:
        p, q, r, v_u, w_u, theta, phi = self.x.tolist()  # floats, as float(v) of each
        de, da, dr = self.actuators.position.tolist()
        rde, rda, rdr = self.actuators.rate_rad_s().tolist()
        alpha = math.atan(w_u)
        beta = math.atan(v_u)
        tas = self.derivatives.u_bar_fps * math.sqrt(1.0 + v_u * v_u + w_u * w_u)
        d = self.derivatives
        # normal load factor implied by the model's Z force (aero + thrust), in g
        nz = -(d.u_bar_fps / d.g_ft_s2) * (d.c_z_alpha * alpha + d.c_z_q * q + d.c_z_de * de + d.z_intercept_1_s)
        if self.disturbance:  # air-relative angles, as JSBSim's aero angles (rates stay inertial: gyros), the
            # airspeed change, and nz from the aero at the air-relative state and qbar: one compiled call for
            # TruthDisturbance's offset, air_relative and load_factor_g (state_reference: those)
            dist = self.disturbance
            alpha, beta, dv, nz = truth_kernel.air_outputs(self._packed(), self.x, self.psi_stab_rad, dist.wind_ned,
                                                           dist.rates_ned, dist.u_fps,
                                                           np.asarray(self.actuators.position, dtype=float))
            tas += dv
        tr = navigation_kernel.trajectory_values(self.nav, self.x, tas)  # self.nav.trajectory(self.x, tas)'s fields
        return self._plant_state(p, q, r, alpha, beta, theta, phi, (de, da, dr), (rde, rda, rdr), nz, tr)

    def state_reference(self) -> PlantState:
        """The Python reference of :meth:`state` (TruthDisturbance's own methods)."""
        p, q, r, v_u, w_u, theta, phi = (float(v) for v in self.x)
        de, da, dr = (float(v) for v in self.actuators.position)
        rde, rda, rdr = (float(v) for v in self.actuators.rate_rad_s())
        alpha = math.atan(w_u)
        beta = math.atan(v_u)
        tas = self.derivatives.u_bar_fps * math.sqrt(1.0 + v_u * v_u + w_u * w_u)
        if self.disturbance:
            off = self.disturbance.offset(self.x, self.psi_stab_rad)
            alpha, beta = alpha - off[3], beta - off[4]
            tas += self.disturbance.air_relative(self.x, self.psi_stab_rad)[1]
        d = self.derivatives
        nz = -(d.u_bar_fps / d.g_ft_s2) * (d.c_z_alpha * alpha + d.c_z_q * q + d.c_z_de * de + d.z_intercept_1_s)
        if self.disturbance:
            nz = self.disturbance.load_factor_g(d, self.x, self.actuators.position, self.psi_stab_rad)
        tr = dataclasses.astuple(self.nav.trajectory(self.x, tas))
        return self._plant_state(p, q, r, alpha, beta, theta, phi, (de, da, dr), (rde, rda, rdr), nz, tr)
