"""Trajectory states of both plants: heading, flight-path angle, airspeed, position, latitude/longitude.

JSBSim plant: JSBSim's own (the stability frame's heading from ``attitude/*``, ``flight-path/gamma-rad``,
``velocities/vt-fps``, ``position/h-sl-ft``, ``position/lat-geod-deg``, ``position/long-gc-deg``);
north/east are the latitude/longitude change from the start turned into feet (:func:`north_east_ft`).

Truth model: navigation kinematics integrated beside its 7 states (Eqs. (1)-(7)), with the model's own
hypothesis, U constant. Derivation: the inertial velocity in the stability frame S is
v_S = U (1, V/U, W/U) (the model's states; U = u_bar), in NED v_N = C^T v_S with C the NED -> S matrix of
S's Euler angles (phi, theta, psi) (:func:`aircraft.frames.dcm_ned_to_body`); the heading follows the 3-2-1
Euler kinematics psi_dot = (Q sin phi + R cos phi) / cos theta (the model integrates phi and theta, not psi);
north_dot = v_N,x, east_dot = v_N,y, h_dot = -v_N,z; gamma = asin(-v_N,z / |v|). In the steady level turn
of the trim (theta_S = 0, Q = omega sin phi, R = omega cos phi, V/U = W/U = 0 at the model's own trim but
for its small beta) psi_dot = omega = g tan(phi)/V and the track is a circle of radius V/omega (tested).
Latitude/longitude from north/east on the WGS-84 ellipsoid's radii of curvature at the start latitude
(meridian M, prime vertical N): dlat = dn / (M + h), dlon = de / ((N + h) cos lat), exact to ~1e-6
relative over the few km a run covers. Both plants start where JSBSim's initial condition puts the
aircraft (:data:`START_LATITUDE_DEG`, :data:`START_LONGITUDE_DEG`, tested) with north = east = 0.

Not modelled by the truth model (by its hypothesis): the airspeed and altitude changes JSBSim flies (the
truth model's U and q-bar are constant; its altitude is integrated but never fed back). A run where
JSBSim departs from them far enough for the comparison to stop being like for like is flagged by the
general criterion ``truth_model_hypothesis`` (harness.criteria).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

FT_PER_M = 1.0 / 0.3048
WGS84_A_M = 6378137.0
WGS84_E2 = 6.69437999014e-3
START_LATITUDE_DEG = 0.0  # JSBSim's initial condition (ic/lat-geod-deg, ic/long-gc-deg) is left at its default
START_LONGITUDE_DEG = 0.0


@dataclass(frozen=True)
class Trajectory:
    """Where the aircraft is and how it moves over the ground. psi_stab_rad: heading of the stability
    frame (rad, 3-2-1 Euler, from north); gamma_rad: flight-path angle of the inertial velocity (rad, up
    positive); tas_fps: true airspeed (ft/s); north_ft, east_ft: from the start (ft); altitude_ft: above
    MSL (ft); latitude_deg, longitude_deg: geodetic (deg)."""

    psi_stab_rad: float
    gamma_rad: float
    tas_fps: float
    north_ft: float
    east_ft: float
    altitude_ft: float
    latitude_deg: float
    longitude_deg: float


@functools.lru_cache(maxsize=64)
def radii_ft(latitude_deg: float) -> tuple[float, float]:
    """WGS-84 meridian and prime-vertical radii of curvature (ft) at a latitude (kept: the JSBSim
    plant asks at the start latitude every step)."""
    s2 = math.sin(math.radians(latitude_deg)) ** 2
    w = math.sqrt(1.0 - WGS84_E2 * s2)
    return WGS84_A_M * (1.0 - WGS84_E2) / w ** 3 * FT_PER_M, WGS84_A_M / w * FT_PER_M


def latitude_longitude_deg(north_ft: float, east_ft: float, altitude_ft: float,
                           lat0_deg: float = START_LATITUDE_DEG, lon0_deg: float = START_LONGITUDE_DEG
                           ) -> tuple[float, float]:
    """(latitude, longitude) deg of a point north_ft/east_ft from (lat0, lon0) at altitude_ft."""
    m, n = radii_ft(lat0_deg)
    lat = lat0_deg + math.degrees(north_ft / (m + altitude_ft))
    lon = lon0_deg + math.degrees(east_ft / ((n + altitude_ft) * math.cos(math.radians(lat0_deg))))
    return lat, lon


def north_east_ft(latitude_deg: float, longitude_deg: float, altitude_ft: float,
                  lat0_deg: float = START_LATITUDE_DEG, lon0_deg: float = START_LONGITUDE_DEG
                  ) -> tuple[float, float]:
    """Inverse of :func:`latitude_longitude_deg`: north/east (ft) of a point from (lat0, lon0)."""
    m, n = radii_ft(lat0_deg)
    return (math.radians(latitude_deg - lat0_deg) * (m + altitude_ft),
            math.radians(longitude_deg - lon0_deg) * (n + altitude_ft) * math.cos(math.radians(lat0_deg)))


def ned_velocity_fps(u_fps: float, v_u: float, w_u: float, phi_rad: float, theta_rad: float,
                     psi_rad: float) -> tuple[float, float, float]:
    """NED velocity (ft/s) of v_S = U (1, V/U, W/U) given in a frame with Euler angles (phi, theta, psi):
    C^T v_S, C = frames.dcm_ned_to_body (written out: this runs at 400 Hz)."""
    cph, sph = math.cos(phi_rad), math.sin(phi_rad)
    cth, sth = math.cos(theta_rad), math.sin(theta_rad)
    cps, sps = math.cos(psi_rad), math.sin(psi_rad)
    x, y, z = u_fps, u_fps * v_u, u_fps * w_u
    return (cth * cps * x + (sph * sth * cps - cph * sps) * y + (cph * sth * cps + sph * sps) * z,
            cth * sps * x + (sph * sth * sps + cph * cps) * y + (cph * sth * sps - sph * cps) * z,
            -sth * x + sph * cth * y + cph * cth * z)


def heading_rate_rad_s(q_rad_s: float, r_rad_s: float, phi_rad: float, theta_rad: float) -> float:
    """psi_dot (rad/s) of 3-2-1 Euler angles from the frame's Q, R."""
    return (q_rad_s * math.sin(phi_rad) + r_rad_s * math.cos(phi_rad)) / math.cos(theta_rad)


class TruthNavigation:
    """The truth model's navigation states (psi, north, east, h), advanced by the trapezoidal rule over each
    of the plant's RK4 sub-steps (the rates and velocity at both ends of the sub-step)."""

    def __init__(self, u_fps: float, psi0_rad: float, altitude_ft: float):
        self.u_fps = u_fps
        self.psi_rad, self.north_ft, self.east_ft, self.altitude_ft = psi0_rad, 0.0, 0.0, altitude_ft

    def _rates(self, x7, psi_rad: float) -> tuple[float, float, float, float]:
        p, q, r, v_u, w_u, theta, phi = x7
        vn, ve, vd = ned_velocity_fps(self.u_fps, v_u, w_u, phi, theta, psi_rad)
        return heading_rate_rad_s(q, r, phi, theta), vn, ve, -vd

    def advance(self, x_start, x_end, h_s: float) -> None:
        """One sub-step of h_s from state x_start to x_end (7-vectors of the reduced model)."""
        a = self._rates(x_start, self.psi_rad)
        psi_end = self.psi_rad + h_s * a[0]  # predictor for the end's heading, then the trapezoid
        b = self._rates(x_end, psi_end)
        self.psi_rad += 0.5 * h_s * (a[0] + b[0])
        self.north_ft += 0.5 * h_s * (a[1] + b[1])
        self.east_ft += 0.5 * h_s * (a[2] + b[2])
        self.altitude_ft += 0.5 * h_s * (a[3] + b[3])

    def trajectory(self, x7, tas_fps: float) -> Trajectory:
        p, q, r, v_u, w_u, theta, phi = x7
        vn, ve, vd = ned_velocity_fps(self.u_fps, v_u, w_u, phi, theta, self.psi_rad)
        gamma = math.asin(max(-1.0, min(1.0, -vd / math.sqrt(vn * vn + ve * ve + vd * vd))))
        lat, lon = latitude_longitude_deg(self.north_ft, self.east_ft, self.altitude_ft)
        return Trajectory(self.psi_rad, gamma, tas_fps, self.north_ft, self.east_ft, self.altitude_ft, lat, lon)
