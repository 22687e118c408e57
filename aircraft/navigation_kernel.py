"""The truth model's navigation (:class:`aircraft.navigation.TruthNavigation`) compiled: its Heun
advance over a control step and the trajectory outputs, one numba call each.

The same arithmetic, in the same order, as the Python reference it is tested equal to
(tests/test_plant_kernels.py): :meth:`TruthNavigation.advance` and :meth:`TruthNavigation.trajectory`
with :func:`~aircraft.navigation.ned_velocity_fps`, :func:`~aircraft.navigation.heading_rate_rad_s` and
:func:`~aircraft.navigation.latitude_longitude_deg` (the start latitude's radii of curvature are
constants, computed by :func:`~aircraft.navigation.radii_ft` once); the reference stays what
:meth:`aircraft.truth_plant.TruthModelPlant.step_reference` flies.
"""

from __future__ import annotations

import functools
import math

from numba import njit

from aircraft import navigation
from aircraft.compiled import interruptible


@njit(cache=True)
def _ned_velocity(u_fps, v_u, w_u, phi, theta, psi):
    """navigation.ned_velocity_fps, term by term."""
    cph, sph = math.cos(phi), math.sin(phi)
    cth, sth = math.cos(theta), math.sin(theta)
    cps, sps = math.cos(psi), math.sin(psi)
    x, y, z = u_fps, u_fps * v_u, u_fps * w_u
    return (cth * cps * x + (sph * sth * cps - cph * sps) * y + (cph * sth * cps + sph * sps) * z,
            cth * sps * x + (sph * sth * sps + cph * cps) * y + (cph * sth * sps - sph * cps) * z,
            -sth * x + sph * cth * y + cph * cth * z)


@njit(cache=True)
def _rates(u_fps, x, psi):
    """TruthNavigation._rates: (psi_dot rad/s, north_dot, east_dot, h_dot ft/s) at X7 = x."""
    q, r, v_u, w_u, theta, phi = x[1], x[2], x[3], x[4], x[5], x[6]
    vn, ve, vd = _ned_velocity(u_fps, v_u, w_u, phi, theta, psi)
    return (q * math.sin(phi) + r * math.cos(phi)) / math.cos(theta), vn, ve, -vd


@njit(cache=True)
def _advance(u_fps, psi, north, east, alt, x_start, x_end, h_s):
    """(psi rad, north, east, altitude ft) after h_s from X7 x_start to x_end (Heun, as the reference)."""
    a0, a1, a2, a3 = _rates(u_fps, x_start, psi)
    psi_end = psi + h_s * a0
    b0, b1, b2, b3 = _rates(u_fps, x_end, psi_end)
    psi += 0.5 * h_s * (a0 + b0)
    north += 0.5 * h_s * (a1 + b1)
    east += 0.5 * h_s * (a2 + b2)
    alt += 0.5 * h_s * (a3 + b3)
    return psi, north, east, alt


@njit(cache=True)
def _trajectory(u_fps, psi, north, east, alt, x, m_ft, n_ft, lat0_deg, lon0_deg):
    """(gamma rad, latitude deg, longitude deg) at X7 = x, heading psi and position (north, east, alt ft)."""
    vn, ve, vd = _ned_velocity(u_fps, x[3], x[4], x[6], x[5], psi)
    ratio = -vd / math.sqrt(vn * vn + ve * ve + vd * vd)
    m = ratio if ratio < 1.0 else 1.0  # max(-1.0, min(1.0, ratio)) with Python's builtins
    gamma = math.asin(m if m > -1.0 else -1.0)
    lat = lat0_deg + math.degrees(north / (m_ft + alt))
    lon = lon0_deg + math.degrees(east / ((n_ft + alt) * math.cos(math.radians(lat0_deg))))
    return gamma, lat, lon


_advance_checked = interruptible(_advance)
_trajectory_checked = interruptible(_trajectory)


@functools.lru_cache(maxsize=8)
def _radii(lat0_deg: float) -> tuple[float, float]:
    return navigation.radii_ft(lat0_deg)


def advance(nav: navigation.TruthNavigation, x_start, x_end, h_s: float) -> None:
    """What ``nav.advance(x_start, x_end, h_s)`` does (X7 arrays), compiled."""
    nav.psi_rad, nav.north_ft, nav.east_ft, nav.altitude_ft = _advance_checked(
        nav.u_fps, nav.psi_rad, nav.north_ft, nav.east_ft, nav.altitude_ft, x_start, x_end, h_s)


def trajectory(nav: navigation.TruthNavigation, x7, tas_fps: float) -> navigation.Trajectory:
    """What ``nav.trajectory(x7, tas_fps)`` returns (X7 array), compiled."""
    return navigation.Trajectory(*trajectory_values(nav, x7, tas_fps))


def trajectory_values(nav: navigation.TruthNavigation, x7, tas_fps: float) -> tuple:
    """:func:`trajectory`'s fields as a tuple in Trajectory's order (psi_stab_rad, gamma_rad, tas_fps,
    north_ft, east_ft, altitude_ft, latitude_deg, longitude_deg): what the truth plant's 100-Hz state
    reads (building the frozen dataclass cost ~2 us of the call's ~4.7, timeit)."""
    lat0, lon0 = navigation.START_LATITUDE_DEG, navigation.START_LONGITUDE_DEG
    m_ft, n_ft = _radii(lat0)
    gamma, lat, lon = _trajectory_checked(nav.u_fps, nav.psi_rad, nav.north_ft, nav.east_ft, nav.altitude_ft,
                                          x7, m_ft, n_ft, lat0, lon0)
    return nav.psi_rad, gamma, tas_fps, nav.north_ft, nav.east_ft, nav.altitude_ft, lat, lon


def warm_up() -> None:
    """Compile (or load from numba's cache) both kernels now, not in the first control step."""
    import numpy as np
    x = np.zeros(7)
    _advance(800.0, 0.0, 0.0, 0.0, 10000.0, x, x, 0.01)
    _trajectory(800.0, 0.0, 0.0, 0.0, 10000.0, x, 2.0e7, 2.0e7, 0.0, 0.0)
