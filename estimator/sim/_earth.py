"""WGS-84 earth model for the local-level NED frame: gravity, earth rate, transport rate, radii."""

from __future__ import annotations

import numpy as np

A_M = 6378137.0  # WGS-84 semi-major axis
E2 = 6.69437999014e-3  # first eccentricity squared
OMEGA_IE_RAD_S = 7.292115e-5  # earth rotation rate


def radii_m(lat_rad: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Meridian (R_M) and transverse (R_N) radii of curvature."""
    s2 = np.sin(lat_rad) ** 2
    d = 1.0 - E2 * s2
    return A_M * (1.0 - E2) / d**1.5, A_M / np.sqrt(d)


def gravity_m_s2(lat_rad: np.ndarray, h_m: np.ndarray) -> np.ndarray:
    """Magnitude of plumb-bob gravity (gravitation + centrifugal): Somigliana with a free-air term."""
    s2 = np.sin(lat_rad) ** 2
    g0 = 9.7803253359 * (1.0 + 0.00193185265241 * s2) / np.sqrt(1.0 - E2 * s2)
    return g0 - 3.086e-6 * np.asarray(h_m, float)


def earth_rate_n(lat_rad: np.ndarray) -> np.ndarray:
    """omega_ie resolved in NED (rad/s), shape (..., 3)."""
    lat = np.asarray(lat_rad, float)
    return np.stack([OMEGA_IE_RAD_S * np.cos(lat), np.zeros_like(lat), -OMEGA_IE_RAD_S * np.sin(lat)], axis=-1)


def transport_rate_n(vel_n_m_s: np.ndarray, lat_rad: np.ndarray, h_m: np.ndarray) -> np.ndarray:
    """omega_en resolved in NED (rad/s): the local-level frame turning as the device moves."""
    r_m, r_n = radii_m(lat_rad)
    vn, ve = vel_n_m_s[..., 0], vel_n_m_s[..., 1]
    return np.stack([ve / (r_n + h_m), -vn / (r_m + h_m), -ve * np.tan(lat_rad) / (r_n + h_m)], axis=-1)


def latitude_rad(lat0_rad: float, pos_n_m: np.ndarray) -> np.ndarray:
    """Latitude at NED position ``pos_n_m`` (m from the origin at ``lat0_rad``, height 0)."""
    r_m, _ = radii_m(np.asarray(lat0_rad))
    return lat0_rad + pos_n_m[..., 0] / (r_m - pos_n_m[..., 2])
