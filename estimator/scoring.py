"""Scoring a bias estimate against a reference, as the paper does (Table III).

Per axis: the convergence time (the first time after which |error| stays below the band until the end
of the scored span) and the RMS of the error after convergence; also the RMS over the last 60 s.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["score_axis", "score_estimates"]


def score_axis(t_s: np.ndarray, err: np.ndarray, band: float, last_s: float = 60.0) -> dict[str, float]:
    """``err`` = estimate - reference on ``t_s``; returns conv_time_s (from the first sample; NaN when
    never converged), rms_after_conv, rms_last, final_err (all in the unit of ``err``)."""
    t_s = np.asarray(t_s, float)
    err = np.asarray(err, float)
    if t_s.size == 0:
        return {"conv_time_s": math.nan, "rms_after_conv": math.nan, "rms_last": math.nan, "final_err": math.nan}
    outside = np.abs(err) >= band
    if outside[-1]:
        conv = math.nan
        rms_after = math.nan
    else:
        idx = np.nonzero(outside)[0]
        k = int(idx[-1]) + 1 if idx.size else 0
        conv = float(t_s[k] - t_s[0])
        rms_after = float(np.sqrt(np.mean(err[k:] ** 2)))
    last = t_s >= t_s[-1] - last_s
    return {
        "conv_time_s": conv,
        "rms_after_conv": rms_after,
        "rms_last": float(np.sqrt(np.mean(err[last] ** 2))),
        "final_err": float(err[-1]),
    }


def score_estimates(t_s, bias, reference, band, *, t_start=None, t_end=None, last_s: float = 60.0):
    """Score (N, 3) estimates against a (3,) or (N, 3) reference over [t_start, t_end]."""
    t_s = np.asarray(t_s, float)
    bias = np.asarray(bias, float)
    ref = np.broadcast_to(np.asarray(reference, float), bias.shape)
    m = np.ones(t_s.shape, bool)
    if t_start is not None:
        m &= t_s >= t_start
    if t_end is not None:
        m &= t_s <= t_end
    return {ax: score_axis(t_s[m], bias[m, i] - ref[m, i], band, last_s) for i, ax in enumerate("xyz")}
