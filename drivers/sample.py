"""The one data type that drivers produce: a timestamped IMU sample in SI units, body frame.

Body frame ``b`` = the device's own axes (right-handed; phones: Android axes, x right, y up along the
screen, z out of the screen). Every chip's mounting is applied by its driver, so gyro, accelerometer and
magnetometer of one device share this frame.
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["ImuSample", "Vec3"]

Vec3 = tuple[float, float, float]
"""Three floats (x, y, z) in the body frame ``b``."""


@dataclass(frozen=True, slots=True)
class ImuSample:
    """One IMU sample.

    Attributes
    ----------
    t_s:
        Sample time in seconds on the device's own clock (unwrapped, strictly increasing within one
        source; the estimator's time base). Sources without a device clock use the host clock.
    gyro_rad_s:
        Angular rate, rad/s, body frame (raw: the bias is what gyrocal estimates).
    accel_m_s2:
        Specific force, m/s^2, body frame (a device lying flat screen up reads about (0, 0, +9.81)).
    mag_uT:
        Magnetic field, microtesla, body frame, raw (hard/soft iron not removed); ``None`` when this
        sample carries no new magnetometer reading.
    temp_C:
        Sensor temperature in degrees Celsius, ``None`` when the device has no sensor.
    t_host_ns:
        Host receive time, ``time.monotonic_ns()`` when the transport returned the bytes; ``None``
        for samples read from files.
    seq:
        Device or frame sequence number when the device has one.
    dropped_before:
        Number of samples known to be lost immediately before this one (sequence gap, FIFO
        overflow); the calibrator must not integrate across such a gap as if it were one sample.
    """

    t_s: float
    gyro_rad_s: Vec3
    accel_m_s2: Vec3
    mag_uT: Vec3 | None = None
    temp_C: float | None = None
    t_host_ns: int | None = None
    seq: int | None = None
    dropped_before: int = 0
