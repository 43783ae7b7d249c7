"""Static and quasi-static reference periods, and the reference gyro bias over them.

The paper validates a calibration by comparing the bias learnt while walking with the mean gyro
output over a quasi-static period at the end of the walk (the device held still in the hand). This
module finds such periods from windowed statistics alone; pure numpy, deterministic, no I/O.

A window is (quasi-)static when, over ``window_s``:

- every gyro axis has a standard deviation below ``gyro_std_max_rad_s`` (the bias does not enter a
  standard deviation, so a biased gyro still passes; hand tremor of a phone held still is
  0.005-0.03 rad/s, walking is above 0.1 rad/s on the shared Tyrex walks),
- every accelerometer axis has a standard deviation below ``accel_std_max_m_s2`` (a rotation tilts
  gravity and shows here, also when it is slow and steady, which the gyro std would miss),
- the mean specific-force norm is within ``accel_norm_tol_m_s2`` of gravity (not being accelerated),
- the window covers no timestamp gap (its time span is at most 1.5 x ``window_s``).

A merged period is then dropped if the gravity direction drifts across it faster than
``max_tilt_rate_rad_s`` (net tilt between its first and last 0.5 s over its duration): a slow, steady
hand rotation passes the windowed tests, and its mean rate would otherwise bias the reference.

Consecutive static windows (stepped by ``step_s``) merge into one period; periods shorter than
``min_duration_s`` are dropped, and ``trim_s`` is cut from both ends so the averaging leaves out the
settling after a motion and the start of the next one.
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "G0_M_S2",
    "window_statistics",
    "detect_static_periods",
    "final_reference_period",
    "reference_bias",
]

G0_M_S2 = 9.80665


def _moving_std(x: np.ndarray, starts: np.ndarray, w: int) -> np.ndarray:
    """Std over x[s:s+w] for each start s; x is (N, k). Cumulative sums of the centred data."""
    xc = x - x.mean(axis=0)
    c1 = np.vstack([np.zeros((1, x.shape[1])), np.cumsum(xc, axis=0)])
    c2 = np.vstack([np.zeros((1, x.shape[1])), np.cumsum(xc * xc, axis=0)])
    s1 = c1[starts + w] - c1[starts]
    s2 = c2[starts + w] - c2[starts]
    var = s2 / w - (s1 / w) ** 2
    return np.sqrt(np.maximum(var, 0.0))


def window_statistics(
    t_s: np.ndarray,
    gyro_rad_s: np.ndarray,
    accel_m_s2: np.ndarray,
    *,
    window_s: float = 1.0,
    step_s: float = 0.25,
) -> dict[str, np.ndarray]:
    """Per window: start/end index and time, max per-axis gyro std, max per-axis accel std, mean |a|.

    Window length in samples comes from the median sample interval.
    """
    t_s = np.asarray(t_s, dtype=float)
    gyro_rad_s = np.asarray(gyro_rad_s, dtype=float)
    accel_m_s2 = np.asarray(accel_m_s2, dtype=float)
    n = t_s.shape[0]
    if gyro_rad_s.shape != (n, 3) or accel_m_s2.shape != (n, 3):
        raise ValueError("t_s (N,), gyro_rad_s (N, 3) and accel_m_s2 (N, 3) must share N")
    empty = {k: np.zeros(0) for k in ("t0_s", "t1_s", "gyro_std_rad_s", "accel_std_m_s2", "accel_norm_m_s2")}
    empty.update(i0=np.zeros(0, int), i1=np.zeros(0, int), span_s=np.zeros(0))
    if n < 3:
        return empty
    dt = float(np.median(np.diff(t_s)))
    if not dt > 0:
        raise ValueError("t_s must be increasing")
    w = max(3, int(round(window_s / dt)))
    step = max(1, int(round(step_s / dt)))
    if n < w:
        return empty
    starts = np.arange(0, n - w + 1, step)
    g_std = _moving_std(gyro_rad_s, starts, w).max(axis=1)
    a_std = _moving_std(accel_m_s2, starts, w).max(axis=1)
    a_norm = np.linalg.norm(accel_m_s2, axis=1)
    c = np.concatenate([[0.0], np.cumsum(a_norm)])
    a_mean_norm = (c[starts + w] - c[starts]) / w
    ends = starts + w - 1
    return {
        "i0": starts,
        "i1": ends,
        "t0_s": t_s[starts],
        "t1_s": t_s[ends],
        "span_s": t_s[ends] - t_s[starts],
        "gyro_std_rad_s": g_std,
        "accel_std_m_s2": a_std,
        "accel_norm_m_s2": a_mean_norm,
    }


def _tilt_rate(t_s: np.ndarray, accel_m_s2: np.ndarray, start: float, end: float, edge_s: float = 0.5) -> float:
    """Net change of the gravity direction between the first and last ``edge_s`` of a period, per second.

    A slow steady rotation (a few deg/s) passes the windowed std tests but its mean rate would enter
    the reference; its tilt shows here (a rotation about the vertical does not, and cannot).
    """
    a = np.asarray(accel_m_s2, dtype=float)
    i0, i1 = np.searchsorted(t_s, [start, start + edge_s])
    j0, j1 = np.searchsorted(t_s, [end - edge_s, end], side="right")
    if i1 <= i0 or j1 <= j0:
        return 0.0
    u = a[i0:i1].mean(axis=0)
    v = a[j0:j1].mean(axis=0)
    c = float(np.dot(u, v) / (np.linalg.norm(u) * np.linalg.norm(v)))
    angle = float(np.arccos(np.clip(c, -1.0, 1.0)))
    return angle / max(end - start - edge_s, 1e-9)


GYRO_STD_MAX_RAD_S = 0.04  # 2.3 deg/s over 1 s: a device held still in the hand passes


def detect_static_periods(
    t_s: np.ndarray,
    gyro_rad_s: np.ndarray,
    accel_m_s2: np.ndarray,
    *,
    min_duration_s: float = 2.0,
    window_s: float = 1.0,
    step_s: float = 0.25,
    gyro_std_max_rad_s: float = GYRO_STD_MAX_RAD_S,
    accel_std_max_m_s2: float = 0.3,
    accel_norm_tol_m_s2: float = 1.0,
    trim_s: float = 0.5,
    max_tilt_rate_rad_s: float = 0.005,
) -> list[tuple[float, float]]:
    """Quasi-static periods as (start_s, end_s) on the input's time base, in time order.

    The defaults accept a device held still in the hand as well as one lying on a table; pass e.g.
    ``gyro_std_max_rad_s=0.01, accel_std_max_m_s2=0.05`` for table-still only.
    """
    st = window_statistics(t_s, gyro_rad_s, accel_m_s2, window_s=window_s, step_s=step_s)
    if st["i0"].size == 0:
        return []
    t_s = np.asarray(t_s, dtype=float)
    ok = (
        (st["gyro_std_rad_s"] < gyro_std_max_rad_s)
        & (st["accel_std_m_s2"] < accel_std_max_m_s2)
        & (np.abs(st["accel_norm_m_s2"] - G0_M_S2) < accel_norm_tol_m_s2)
        & (st["span_s"] <= 1.5 * window_s)
    )
    periods: list[tuple[float, float]] = []
    i = 0
    k = ok.size
    while i < k:
        if not ok[i]:
            i += 1
            continue
        j = i
        # Windows chain while each next static window overlaps or touches the current run.
        while j + 1 < k and ok[j + 1] and st["i0"][j + 1] <= st["i1"][j] + 1:
            j += 1
        start = float(st["t0_s"][i]) + trim_s
        end = float(st["t1_s"][j]) - trim_s
        if end - start >= min_duration_s and (
            _tilt_rate(t_s, accel_m_s2, start, end) <= max_tilt_rate_rad_s
        ):
            periods.append((start, end))
        i = j + 1
    return periods


def final_reference_period(
    t_s: np.ndarray,
    gyro_rad_s: np.ndarray,
    accel_m_s2: np.ndarray,
    *,
    min_duration_s: float = 2.0,
    max_end_gap_s: float = 2.0,
    min_motion_before_s: float = 0.0,
    **detector_kw: float,
) -> tuple[float, float] | None:
    """The quasi-static period at the end of the recording, or None.

    It is the last detected period if it ends within ``max_end_gap_s`` of the last sample (the user
    stops and holds the device until the recording ends) and, when ``min_motion_before_s`` > 0, if at
    least that much recording precedes it (so a recording that is static throughout still qualifies
    with the default 0).
    """
    periods = detect_static_periods(t_s, gyro_rad_s, accel_m_s2, min_duration_s=min_duration_s, **detector_kw)
    if not periods:
        return None
    t_s = np.asarray(t_s, dtype=float)
    start, end = periods[-1]
    if t_s[-1] - end > max_end_gap_s + detector_kw.get("trim_s", 0.5):
        return None
    if min_motion_before_s > 0 and start - t_s[0] < min_motion_before_s:
        return None
    return start, end


def reference_bias(
    t_s: np.ndarray, gyro_rad_s: np.ndarray, start_s: float, end_s: float
) -> tuple[np.ndarray, np.ndarray, int]:
    """Mean and per-axis std of the gyro over start_s <= t <= end_s, and the number of samples.

    With the device still, the mean is the gyro bias (measured rate - true rate, true rate ~0; the
    earth rate, <= 7.3e-5 rad/s, is left in).
    """
    t_s = np.asarray(t_s, dtype=float)
    gyro_rad_s = np.asarray(gyro_rad_s, dtype=float)
    if not end_s > start_s:
        raise ValueError(f"reference period end {end_s} must be after its start {start_s}")
    sel = (t_s >= start_s) & (t_s <= end_s)
    n = int(sel.sum())
    if n == 0:
        raise ValueError(
            f"no samples in the reference period {start_s:g}-{end_s:g} s (data spans {t_s[0]:g}-{t_s[-1]:g} s)"
        )
    g = gyro_rad_s[sel]
    return g.mean(axis=0), g.std(axis=0), n
