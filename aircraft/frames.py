"""Body <-> stability-axis conversions, all in one place (paper Sec. II).

The stability frame S is fixed to the airframe at maneuver start: it is the body
frame B rotated about body y by the reference (trim) body angle of attack
``alpha_ref_rad`` so that x_S lies along the trim velocity. Component transform:
``v_S = R(alpha_ref) v_B`` with ``R = [[c, 0, s], [0, 1, 0], [-s, 0, c]]``.

In S the paper's aerodynamic angles are ``alpha = atan(W/U)``, ``beta = atan(V/U)``
(Stevens & Lewis p. 141 convention used by the paper; note beta is *not* asin).
Euler angles theta, phi of S relative to the local NED frame are 3-2-1 angles.
"""

from __future__ import annotations

import math

import numpy as np


def body_to_stab_matrix(alpha_ref_rad: float) -> np.ndarray:
    """R such that v_stab = R @ v_body (3x3)."""
    c, s = math.cos(alpha_ref_rad), math.sin(alpha_ref_rad)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def rates_body_to_stab(p_body_rad_s: float, q_body_rad_s: float, r_body_rad_s: float,
                       alpha_ref_rad: float) -> tuple[float, float, float]:
    """Body rates (rad/s) -> stability-axis rates (P, Q, R) (rad/s)."""
    c, s = math.cos(alpha_ref_rad), math.sin(alpha_ref_rad)
    return (p_body_rad_s * c + r_body_rad_s * s, q_body_rad_s, -p_body_rad_s * s + r_body_rad_s * c)


def rates_stab_to_body(p_stab_rad_s: float, q_stab_rad_s: float, r_stab_rad_s: float,
                       alpha_ref_rad: float) -> tuple[float, float, float]:
    """Stability-axis rates (rad/s) -> body rates (rad/s)."""
    c, s = math.cos(alpha_ref_rad), math.sin(alpha_ref_rad)
    return (p_stab_rad_s * c - r_stab_rad_s * s, q_stab_rad_s, p_stab_rad_s * s + r_stab_rad_s * c)


def aero_angles_stab(u_body_fps: float, v_body_fps: float, w_body_fps: float,
                     alpha_ref_rad: float) -> tuple[float, float]:
    """Air-relative body velocity (ft/s) -> (alpha_stab_rad, beta_rad) in S.

    alpha_stab = atan(W_s/U_s), beta = atan(V_s/U_s) (paper Sec. II).
    """
    us, vs, ws = body_to_stab_matrix(alpha_ref_rad) @ np.array([u_body_fps, v_body_fps, w_body_fps])
    return math.atan2(ws, us), math.atan2(vs, us)


def dcm_ned_to_body(phi_rad: float, theta_rad: float, psi_rad: float) -> np.ndarray:
    """3-2-1 direction-cosine matrix C with v_body = C @ v_ned."""
    cph, sph = math.cos(phi_rad), math.sin(phi_rad)
    cth, sth = math.cos(theta_rad), math.sin(theta_rad)
    cps, sps = math.cos(psi_rad), math.sin(psi_rad)
    return np.array([
        [cth * cps, cth * sps, -sth],
        [sph * sth * cps - cph * sps, sph * sth * sps + cph * cps, sph * cth],
        [cph * sth * cps + sph * sps, cph * sth * sps - sph * cps, cph * cth],
    ])


def euler_from_dcm(c: np.ndarray) -> tuple[float, float, float]:
    """(phi, theta, psi) in rad from a NED->frame DCM (3-2-1)."""
    theta = -math.asin(max(-1.0, min(1.0, c[0, 2])))
    phi = math.atan2(c[1, 2], c[2, 2])
    psi = math.atan2(c[0, 1], c[0, 0])
    return phi, theta, psi


def euler_body_to_stab(phi_body_rad: float, theta_body_rad: float, psi_body_rad: float,
                       alpha_ref_rad: float) -> tuple[float, float, float]:
    """Body 3-2-1 Euler angles -> Euler angles of the stability frame S (rad)."""
    c_sn = body_to_stab_matrix(alpha_ref_rad) @ dcm_ned_to_body(phi_body_rad, theta_body_rad, psi_body_rad)
    return euler_from_dcm(c_sn)


def euler_stab_to_body(phi_stab_rad: float, theta_stab_rad: float, psi_stab_rad: float,
                       alpha_ref_rad: float) -> tuple[float, float, float]:
    """Stability-frame Euler angles -> body 3-2-1 Euler angles (rad)."""
    c_bn = body_to_stab_matrix(alpha_ref_rad).T @ dcm_ned_to_body(phi_stab_rad, theta_stab_rad, psi_stab_rad)
    return euler_from_dcm(c_bn)


def inertia_body_to_stab(j_body_slugft2: np.ndarray, alpha_ref_rad: float) -> np.ndarray:
    """Rotate a 3x3 inertia tensor (slug ft^2) from body into stability axes."""
    r = body_to_stab_matrix(alpha_ref_rad)
    return r @ j_body_slugft2 @ r.T


def wrap_angle_rad(angle_rad):
    """Wrap to (-pi, pi]; works on floats and numpy arrays."""
    return (np.asarray(angle_rad) + np.pi) % (2.0 * np.pi) - np.pi
