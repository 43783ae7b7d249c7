"""Earth model for the local-level NED mechanization: normal gravity and earth rate."""

from __future__ import annotations

import math

__all__ = ["EARTH_RATE_RAD_S", "normal_gravity_m_s2", "earth_rate_n_rad_s", "DEG", "G0_M_S2"]

EARTH_RATE_RAD_S = 7.2921150e-5
G0_M_S2 = 9.80665
DEG = math.pi / 180.0


def normal_gravity_m_s2(latitude_rad: float, height_m: float = 0.0) -> float:
    """Somigliana normal gravity (WGS-84) with the free-air correction."""
    s2 = math.sin(latitude_rad) ** 2
    g0 = 9.7803253359 * (1.0 + 0.00193185265241 * s2) / math.sqrt(1.0 - 0.00669437999013 * s2)
    return g0 - 3.086e-6 * height_m


def earth_rate_n_rad_s(latitude_rad: float) -> tuple[float, float, float]:
    """Earth rotation in NED: (Omega cos(lat), 0, -Omega sin(lat))."""
    return (EARTH_RATE_RAD_S * math.cos(latitude_rad), 0.0, -EARTH_RATE_RAD_S * math.sin(latitude_rad))
