"""What drives an emulator: the physical signals a device's sensors would see, in the body frame.

The app builds a feed from the project's simulator (``estimator.sim``) and hands it to an emulator;
drivers never import the estimator. Values include the simulated sensor errors (bias, drift, noise,
hard/soft iron): the emulator then applies the chip's own range, resolution and axis mapping.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np

__all__ = ["SensorFeed", "ArrayFeed", "FeedValue"]


@dataclass(frozen=True, slots=True)
class FeedValue:
    gyro_rad_s: tuple[float, float, float]
    accel_m_s2: tuple[float, float, float]
    mag_uT: tuple[float, float, float] | None
    temp_C: float


class SensorFeed(Protocol):
    duration_s: float

    def at(self, t_s: float) -> FeedValue:
        """Sensor-level signals at time ``t_s`` (s from the start of the feed), body frame."""
        ...


class ArrayFeed:
    """Linear interpolation over sampled arrays (e.g. a simulator run at its own rate).

    Parameters
    ----------
    t_s : (N,) seconds, strictly increasing. gyro_rad_s, accel_m_s2 : (N, 3). mag_uT : (N, 3) or None
    (NaN rows are held from the last valid value). temp_C : (N,) or None (then 25 C).
    Beyond the last sample the feed holds the last value.
    """

    def __init__(self, t_s, gyro_rad_s, accel_m_s2, mag_uT=None, temp_C=None) -> None:
        self._t = np.asarray(t_s, dtype=float) - float(t_s[0])
        self._g = np.asarray(gyro_rad_s, dtype=float)
        self._a = np.asarray(accel_m_s2, dtype=float)
        if mag_uT is not None:
            m = np.array(mag_uT, dtype=float)
            for k in range(1, len(m)):  # hold last valid value over gaps
                if np.isnan(m[k, 0]):
                    m[k] = m[k - 1]
            self._m = None if np.isnan(m).all() else np.nan_to_num(m, nan=float(np.nanmean(m[:, 0])))
        else:
            self._m = None
        self._temp = np.full(len(self._t), 25.0) if temp_C is None else np.asarray(temp_C, dtype=float)
        self.duration_s = float(self._t[-1])

    def at(self, t_s: float) -> FeedValue:
        t = self._t
        k = int(np.searchsorted(t, t_s, side="right")) - 1
        if k < 0:
            k, w = 0, 0.0
        elif k >= len(t) - 1:
            k, w = len(t) - 2, 1.0
        else:
            w = (t_s - t[k]) / (t[k + 1] - t[k])

        def lerp(a):
            v = a[k] + w * (a[k + 1] - a[k])
            return (float(v[0]), float(v[1]), float(v[2]))

        temp = float(self._temp[k] + w * (self._temp[k + 1] - self._temp[k]))
        return FeedValue(lerp(self._g), lerp(self._a), None if self._m is None else lerp(self._m), temp)
