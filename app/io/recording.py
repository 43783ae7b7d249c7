"""The in-memory recording every reader returns and the calibrator replays.

All arrays share one time base (the gyro's). Units and frames are in the names; the body frame is the
device's own (design.md).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["Recording"]


@dataclass
class Recording:
    """A recording on the gyro's time base.

    Attributes
    ----------
    t_s : (N,) float, seconds, strictly increasing.
    gyro_rad_s : (N, 3) body frame, raw.
    accel_m_s2 : (N, 3) specific force, body frame.
    mag_uT : (N, 3) or None. A row is NaN where no new magnetometer reading arrived at that sample
        (readers put each magnetometer reading on the next gyro sample at or after it, or
        interpolate; see the reader). None when the device has no magnetometer.
    temp_C : (N,) or None.
    meta : free metadata (device, format, units seen, ``android_bias_rad_s``, ``context``, ...).
    path : where it was read from.
    """

    t_s: np.ndarray
    gyro_rad_s: np.ndarray
    accel_m_s2: np.ndarray
    mag_uT: np.ndarray | None = None
    temp_C: np.ndarray | None = None
    meta: dict[str, Any] = field(default_factory=dict)
    path: Path | None = None

    def __len__(self) -> int:
        return int(self.t_s.shape[0])

    @property
    def duration_s(self) -> float:
        return float(self.t_s[-1] - self.t_s[0]) if len(self) else 0.0

    @property
    def rate_hz(self) -> float:
        return (len(self) - 1) / self.duration_s if len(self) > 1 else 0.0
