"""The simulated sensor error model: what a phone-grade IMU and magnetometer add to the truth.

Ranges written as ``(lo, hi)`` are drawn uniformly per seed (per axis where the value is per axis);
single values are fixed magnitudes or 1-sigma values as documented. ``SensorErrors()`` is a
phone-grade default, ``SensorErrors.none()`` an error-free sensor for consistency tests.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

DEG = np.pi / 180.0
G0_M_S2 = 9.80665

Range = tuple[float, float]

__all__ = ["SensorErrors", "DrawnErrors"]


@dataclass(frozen=True)
class SensorErrors:
    """Sensor error parameters (units in the names; ``(lo, hi)`` = uniform draw per seed)."""

    # --- gyroscope (body frame; bias = measured - true rate) ---
    gyro_turn_on_bias_max_rad_s: float = 1.0 * DEG
    """Turn-on bias per axis, uniform in +-this."""
    gyro_bias_offset_rad_s: tuple[float, float, float] = (0.0, 0.0, 0.0)
    """Fixed bias added on top of the drawn one (e.g. a benchmark's injected +3/-3/+3 deg/s)."""
    gyro_bias_gm_sigma_rad_s: Range = (0.01 * DEG, 0.02 * DEG)
    """Steady-state 1-sigma of the first-order Gauss-Markov bias drift (drawn per axis)."""
    gyro_bias_gm_tau_s: Range = (100.0, 300.0)
    """Correlation time of the Gauss-Markov drift (drawn per axis)."""
    gyro_temp_coeff_rad_s_per_C: Range = (0.01 * DEG, 0.02 * DEG)
    """|bias temperature coefficient| per axis (random sign), relative to the start temperature."""
    gyro_scale_sigma: float = 0.005
    """1-sigma of the per-axis scale-factor error (measured = (1 + s) * true + bias + noise)."""
    gyro_noise_rad_s_sqrt_hz: Range = (0.007 * DEG, 0.010 * DEG)
    """White-noise density (angle random walk); per-sample sigma = density * sqrt(rate)."""
    gyro_range_rad_s: float = 2000.0 * DEG
    """Full scale (outputs clip at +-this when ``gyro_bits`` is set)."""
    gyro_bits: int | None = 16
    """ADC resolution over +-full scale; None = no quantisation and no clipping."""

    # --- accelerometer (specific force, body frame) ---
    accel_bias_sigma_m_s2: float = 0.05
    """1-sigma of the per-axis turn-on bias."""
    accel_temp_coeff_m_s2_per_C: float = 0.0005 * G0_M_S2
    """|bias temperature coefficient| per axis, uniform in +-this."""
    accel_scale_sigma: float = 0.005
    accel_noise_m_s2_sqrt_hz: Range = (150e-6 * G0_M_S2, 200e-6 * G0_M_S2)
    accel_range_m_s2: float = 8.0 * G0_M_S2
    accel_bits: int | None = 16

    # --- temperature (deg C) ---
    temp_start_C: Range = (24.0, 32.0)
    temp_rise_C: Range = (1.0, 3.0)
    """Warm-up: T(t) = T0 + rise * (1 - exp(-t / tau))."""
    temp_tau_s: Range = (60.0, 180.0)
    temp_noise_C: float = 0.02

    # --- magnetometer (uT) ---
    mag_field_uT: Range = (45.0, 55.0)
    """Earth field magnitude."""
    mag_dip_deg: Range = (55.0, 65.0)
    mag_declination_deg: Range = (-10.0, 10.0)
    mag_hard_iron_max_uT: float = 60.0
    """Hard-iron offset per axis, uniform in +-this."""
    mag_soft_iron_max: float = 0.05
    """Soft iron = I + symmetric P, diagonal of P uniform in +-this, off-diagonal in +-0.6 * this."""
    mag_noise_uT: Range = (0.3, 0.5)
    """Per-sample white-noise 1-sigma."""
    mag_lsb_uT: float | None = 0.15
    """Output resolution (AK8963/AK09916-like); None = no quantisation."""
    mag_anomalies_per_min: float = 1.5
    """Indoor disturbances per minute of walking, each a localised field the walker passes."""
    mag_anomaly_uT: Range = (5.0, 20.0)
    """Peak magnitude of one disturbance."""
    mag_anomaly_radius_m: Range = (1.0, 2.0)
    """Gaussian radius of one disturbance (a 1.5 m radius lasts ~3 s at walking speed)."""

    # --- timing ---
    timestamp_jitter_s: float = 0.2e-3
    """1-sigma of the sample-time jitter (clipped to +-30 % of the period: still strictly increasing)."""
    dropouts_per_min: float = 1.0
    """Mean number of dropout events per minute (Poisson); each loses 1..dropout_max_samples samples."""
    dropout_max_samples: int = 3

    @classmethod
    def none(cls) -> "SensorErrors":
        """A perfect sensor: no bias, scale error, noise, quantisation, iron, disturbance or jitter."""
        return cls(
            gyro_turn_on_bias_max_rad_s=0.0, gyro_bias_gm_sigma_rad_s=(0.0, 0.0),
            gyro_temp_coeff_rad_s_per_C=(0.0, 0.0), gyro_scale_sigma=0.0,
            gyro_noise_rad_s_sqrt_hz=(0.0, 0.0), gyro_bits=None,
            accel_bias_sigma_m_s2=0.0, accel_temp_coeff_m_s2_per_C=0.0, accel_scale_sigma=0.0,
            accel_noise_m_s2_sqrt_hz=(0.0, 0.0), accel_bits=None, temp_noise_C=0.0,
            mag_hard_iron_max_uT=0.0, mag_soft_iron_max=0.0, mag_noise_uT=(0.0, 0.0), mag_lsb_uT=None,
            mag_anomalies_per_min=0.0, timestamp_jitter_s=0.0, dropouts_per_min=0.0,
        )

    def with_(self, **changes) -> "SensorErrors":
        """A copy with some fields changed (``dataclasses.replace``)."""
        return replace(self, **changes)


@dataclass(frozen=True)
class DrawnErrors:
    """The per-seed values drawn from a SensorErrors (all per-axis arrays have shape (3,))."""

    gyro_turn_on_bias_rad_s: np.ndarray
    gyro_gm_sigma_rad_s: np.ndarray
    gyro_gm_tau_s: np.ndarray
    gyro_temp_coeff_rad_s_per_C: np.ndarray
    gyro_scale_error: np.ndarray
    gyro_noise_rad_s_sqrt_hz: float
    accel_bias_m_s2: np.ndarray
    accel_temp_coeff_m_s2_per_C: np.ndarray
    accel_scale_error: np.ndarray
    accel_noise_m_s2_sqrt_hz: float
    temp_start_C: float
    temp_rise_C: float
    temp_tau_s: float
    mag_earth_n_uT: np.ndarray
    mag_hard_iron_uT: np.ndarray
    mag_soft_iron: np.ndarray
    mag_noise_uT: float


def _u(rng: np.random.Generator, r: Range, size=None):
    lo, hi = float(r[0]), float(r[1])
    return rng.uniform(lo, hi, size) if hi > lo else (np.full(size, lo) if size else lo)


def draw_errors(e: SensorErrors, rng: np.random.Generator) -> DrawnErrors:
    """Draw the per-seed error values. Always consumes the same amount of randomness."""
    sign = lambda: rng.choice([-1.0, 1.0], 3)  # noqa: E731
    turn_on = rng.uniform(-1.0, 1.0, 3) * e.gyro_turn_on_bias_max_rad_s + np.asarray(e.gyro_bias_offset_rad_s)
    gm_sigma = _u(rng, e.gyro_bias_gm_sigma_rad_s, 3)
    gm_tau = _u(rng, e.gyro_bias_gm_tau_s, 3)
    k_temp = _u(rng, e.gyro_temp_coeff_rad_s_per_C, 3) * sign()
    g_scale = rng.standard_normal(3) * e.gyro_scale_sigma
    g_noise = float(_u(rng, e.gyro_noise_rad_s_sqrt_hz))
    a_bias = rng.standard_normal(3) * e.accel_bias_sigma_m_s2
    a_temp = rng.uniform(-1.0, 1.0, 3) * e.accel_temp_coeff_m_s2_per_C
    a_scale = rng.standard_normal(3) * e.accel_scale_sigma
    a_noise = float(_u(rng, e.accel_noise_m_s2_sqrt_hz))
    t0, rise, tau = float(_u(rng, e.temp_start_C)), float(_u(rng, e.temp_rise_C)), float(_u(rng, e.temp_tau_s))
    field = float(_u(rng, e.mag_field_uT))
    dip = float(_u(rng, e.mag_dip_deg)) * DEG
    decl = float(_u(rng, e.mag_declination_deg)) * DEG
    m_n = field * np.array([np.cos(dip) * np.cos(decl), np.cos(dip) * np.sin(decl), np.sin(dip)])
    hard = rng.uniform(-1.0, 1.0, 3) * e.mag_hard_iron_max_uT
    p = np.diag(rng.uniform(-1.0, 1.0, 3)) * e.mag_soft_iron_max
    off = rng.uniform(-1.0, 1.0, 3) * 0.6 * e.mag_soft_iron_max
    p[0, 1] = p[1, 0] = off[0]
    p[0, 2] = p[2, 0] = off[1]
    p[1, 2] = p[2, 1] = off[2]
    m_noise = float(_u(rng, e.mag_noise_uT))
    return DrawnErrors(turn_on, gm_sigma, gm_tau, k_temp, g_scale, g_noise, a_bias, a_temp, a_scale,
                       a_noise, t0, rise, tau, m_n, hard, np.eye(3) + p, m_noise)
