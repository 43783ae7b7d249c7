"""Other gyro-bias estimators, run on the same recording as gyrocal (``gyrocal compare``).

Each baseline is a function ``(t_s, gyro_rad_s, accel_m_s2, mag_uT) -> (t_s, bias_rad_s)`` with the
bias (N, 3) in rad/s in the body frame (bias = measured rate - true rate), causal: the estimate at a
sample uses that sample and the ones before it only.

- ``static_only``: the stillness averaging that phone OSes do (Android's contexthub ``gyro_cal``:
  gyro and accelerometer variance below thresholds over a window, the bias is the mean gyro over the
  still period, held until the next one). Pure numpy.
- ``imufusion_bias``: x-io Fusion's gyroscope bias algorithm (``imufusion.Bias``, called "Offset"
  before Fusion 1.3). It works in deg/s; its stillness test runs on the *corrected* gyro, so with the
  default 3 deg/s threshold an uncorrected bias above 3 deg/s never lets it start. Fusion's AHRS has
  no bias state of its own (it takes the corrected gyro), so the Bias algorithm is Fusion's estimate.
- ``vqf_bias``: VQF's bias estimate (``vqf.VQF.updateBatch`` -> ``bias``, rest and motion bias
  estimation). Its default ``biasClip`` of 2 deg/s clips the estimate and stops rest detection above
  it. VQF uses a fixed sampling time: the median interval is used.

``BASELINES`` lists the named variants that ``compare`` runs, with the package each needs and a note
on what its defaults cannot represent.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import partial
from typing import Callable

import numpy as np

__all__ = ["Baseline", "BASELINES", "static_only", "imufusion_bias", "vqf_bias", "hold_onto",
           "baseline_available"]

DEG = math.pi / 180.0

# Android contexthub gyro_cal defaults (gyro_var_threshold 5e-5 rad^2/s^2, accel_var_threshold
# 8e-3 (m/s^2)^2, 1.5 s window, >= 5 s of stillness before a new estimate); as standard deviations.
ANDROID_GYRO_STD_MAX_RAD_S = math.sqrt(5e-5)
ANDROID_ACCEL_STD_MAX_M_S2 = math.sqrt(8e-3)


def static_only(t_s, gyro_rad_s, accel_m_s2, mag_uT=None, *, window_s: float = 1.5, step_s: float = 0.25,
                gyro_std_max_rad_s: float = ANDROID_GYRO_STD_MAX_RAD_S,
                accel_std_max_m_s2: float = ANDROID_ACCEL_STD_MAX_M_S2,
                accel_norm_tol_m_s2: float = 1.0, min_still_s: float = 5.0):
    """Mean gyro over each still period, published once the period has lasted ``min_still_s`` and
    refined while it lasts, held afterwards (zero before the first one).

    A window of ``window_s`` (stepped by ``step_s``) is still when every gyro axis and every
    accelerometer axis has a standard deviation below the thresholds and the mean specific-force norm
    is within ``accel_norm_tol_m_s2`` of gravity; overlapping still windows chain into one period.
    The estimate at a window's last sample uses samples up to that one only.
    """
    from estimator.reference import G0_M_S2, window_statistics

    t_s = np.asarray(t_s, float)
    gyro = np.asarray(gyro_rad_s, float)
    n = t_s.shape[0]
    bias = np.zeros((n, 3))
    st = window_statistics(t_s, gyro, np.asarray(accel_m_s2, float), window_s=window_s, step_s=step_s)
    if st["i0"].size == 0:
        return t_s, bias
    still = ((st["gyro_std_rad_s"] < gyro_std_max_rad_s) & (st["accel_std_m_s2"] < accel_std_max_m_s2)
             & (np.abs(st["accel_norm_m_s2"] - G0_M_S2) < accel_norm_tol_m_s2)
             & (st["span_s"] <= 1.5 * window_s))
    csum = np.vstack([np.zeros((1, 3)), np.cumsum(gyro, axis=0)])
    # (sample index from which a new estimate holds, estimate)
    updates: list[tuple[int, np.ndarray]] = []
    run_start = -1
    prev_end = -2
    for k in range(still.size):
        if not still[k]:
            run_start = -1
            continue
        i0, i1 = int(st["i0"][k]), int(st["i1"][k])
        if run_start < 0 or i0 > prev_end + 1:
            run_start = i0
        prev_end = i1
        if t_s[i1] - t_s[run_start] >= min_still_s:
            updates.append((i1, (csum[i1 + 1] - csum[run_start]) / (i1 + 1 - run_start)))
    for j, (i, b) in enumerate(updates):
        stop = updates[j + 1][0] if j + 1 < len(updates) else n
        bias[i:stop] = b
    return t_s, bias


def imufusion_bias(t_s, gyro_rad_s, accel_m_s2=None, mag_uT=None, *, stationary_threshold_dps: float = 3.0,
                   stationary_period_s: float = 3.0):
    """x-io Fusion's Bias algorithm sample by sample (deg/s inside, rad/s out)."""
    import imufusion

    t_s = np.asarray(t_s, float)
    gyro_dps = np.ascontiguousarray(np.asarray(gyro_rad_s, float) / DEG)
    rate = 1.0 / float(np.median(np.diff(t_s)))
    algo = imufusion.Bias()
    algo.set_settings(imufusion.BiasSettings(sample_rate=rate, stationary_threshold=stationary_threshold_dps,
                                             stationary_period=stationary_period_s))
    out = np.empty_like(gyro_dps)
    for k in range(gyro_dps.shape[0]):
        algo.update(gyro_dps[k])
        out[k] = algo.get_offset()
    return t_s, out * DEG


def vqf_bias(t_s, gyro_rad_s, accel_m_s2, mag_uT=None, *, bias_clip_dps: float | None = None,
             rest_th_gyr_dps: float | None = None, rest_th_acc_m_s2: float | None = None):
    """VQF's gyro-bias estimate per sample (rad/s). The magnetometer does not enter VQF's bias
    estimation (it only corrects heading), so it is not passed."""
    from vqf import VQF

    t_s = np.asarray(t_s, float)
    dt = float(np.median(np.diff(t_s)))
    kw = {}
    if bias_clip_dps is not None:
        kw["biasClip"] = float(bias_clip_dps)
    if rest_th_gyr_dps is not None:
        kw["restThGyr"] = float(rest_th_gyr_dps)
    if rest_th_acc_m_s2 is not None:
        kw["restThAcc"] = float(rest_th_acc_m_s2)
    f = VQF(dt, **kw)
    out = f.updateBatch(np.ascontiguousarray(gyro_rad_s, dtype=float),
                        np.ascontiguousarray(accel_m_s2, dtype=float))
    return t_s, np.asarray(out["bias"], float).reshape(-1, 3)


def hold_onto(t_query, t_s, bias_rad_s):
    """The estimate in force at each ``t_query`` (the last one at or before it; the first before it)."""
    idx = np.searchsorted(np.asarray(t_s, float), np.asarray(t_query, float), side="right") - 1
    return np.asarray(bias_rad_s, float)[np.clip(idx, 0, len(t_s) - 1)]


@dataclass(frozen=True)
class Baseline:
    name: str
    func: Callable
    package: str | None          # the import it needs (None: numpy only)
    limit_dps: float | None      # a bias above this on any axis is beyond the method's reach
    note: str


BASELINES: list[Baseline] = [
    Baseline("static_only", static_only, None, None,
             "Android-style stillness averaging (table-still thresholds, >= 5 s); no estimate while moving"),
    Baseline("imufusion", imufusion_bias, "imufusion", 3.0,
             "Fusion Bias at defaults: stillness threshold 3 deg/s on the corrected gyro, 3 s"),
    Baseline("imufusion_thr8", partial(imufusion_bias, stationary_threshold_dps=8.0), "imufusion", 8.0,
             "Fusion Bias with the stillness threshold raised to 8 deg/s"),
    Baseline("vqf", vqf_bias, "vqf", 2.0, "VQF at defaults: biasClip 2 deg/s, rest 2 deg/s / 0.5 m/s^2"),
    Baseline("vqf_clip8", partial(vqf_bias, bias_clip_dps=8.0, rest_th_gyr_dps=4.0, rest_th_acc_m_s2=1.0),
             "vqf", 8.0, "VQF with biasClip 8 deg/s and rest thresholds relaxed to 4 deg/s / 1 m/s^2"),
]


def baseline_available(b: Baseline) -> tuple[bool, str]:
    """(True, "") when the baseline's package imports, else (False, the import error in one line)."""
    if b.package is None:
        return True, ""
    try:
        __import__(b.package)
    except ImportError as err:
        return False, str(err).splitlines()[0] if str(err) else f"No module named {b.package!r}"
    return True, ""
