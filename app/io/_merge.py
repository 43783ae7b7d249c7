"""Putting sensors sampled on their own clocks onto the gyro's time base (shared by the importers).

Accelerometer (and any other continuous signal): linear interpolation at the gyro timestamps; gyro
samples outside the accelerometer's span are dropped so nothing is extrapolated. Magnetometer: each
reading goes on the first gyro sample at or after it (the later reading wins when two land on the
same sample), NaN rows elsewhere, so no reading is invented or smeared.
"""

from __future__ import annotations

import numpy as np

__all__ = ["clip_to_span", "interp_onto", "events_onto"]


def clip_to_span(t_gyro: np.ndarray, t_other: np.ndarray) -> np.ndarray:
    """Boolean mask of the gyro samples inside [t_other[0], t_other[-1]]."""
    return (t_gyro >= t_other[0]) & (t_gyro <= t_other[-1])


def interp_onto(t: np.ndarray, t_src: np.ndarray, values: np.ndarray) -> np.ndarray:
    """(N, k) linear interpolation of ``values`` (M, k) sampled at ``t_src`` onto ``t``."""
    return np.column_stack([np.interp(t, t_src, values[:, k]) for k in range(values.shape[1])])


def events_onto(t: np.ndarray, t_src: np.ndarray, values: np.ndarray) -> tuple[np.ndarray, int]:
    """(N, k) with each reading on the first sample of ``t`` at or after it, NaN elsewhere; and how many
    readings landed (the rest fell after the last sample or shared a sample)."""
    out = np.full((t.shape[0], values.shape[1]), np.nan)
    idx = np.searchsorted(t, t_src, side="left")
    ok = idx < t.shape[0]
    out[idx[ok]] = values[ok]
    return out, int(np.unique(idx[ok]).size)
