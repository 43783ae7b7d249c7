"""Scoring a bias estimate against a reference, as the paper does (Table III).

Per axis: the convergence time (the first time after which |error| stays below the band until the end
of the scored span) and the RMS of the error after convergence; also the RMS over the last 60 s.

Against a ground truth that carries its own uncertainty (a motion-capture bias, constant or a time
series; ``reference_on`` puts it on the estimate's times), ``score_against_truth`` gives per axis the
RMS over the last 60 s, the pass mark RMS <= 0.10 + 2 unc, the convergence time from the walk's start,
the coverage of the 3-sigma band sqrt(sigma^2 + unc^2) and the epochs that published a wrong bias.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["score_axis", "score_estimates", "reference_on", "score_against_truth", "summarise_truth_scores",
           "PASS_RMS", "PASS_UNC_K"]

PASS_RMS = 0.10     # deg/s: the RMS target ...
PASS_UNC_K = 2.0    # ... widened by this many of the truth's 1-sigma uncertainty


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


def reference_on(t_s, ref_bias, ref_sigma=None, ref_t_s=None) -> tuple[np.ndarray, np.ndarray]:
    """A reference bias and its 1-sigma uncertainty on the times ``t_s``: ((N, 3), (N, 3)).

    ``ref_bias`` is a constant (3,) or, with ``ref_t_s`` (M,) increasing, a time series (M, 3),
    linearly interpolated and held at its first/last value outside its span; ``ref_sigma`` likewise
    ((3,) or (M, 3); None = 0). Units are passed through.
    """
    t_s = np.asarray(t_s, float).reshape(-1)
    n = t_s.size

    def onto(v, what):
        v = np.asarray(v, float)
        if v.shape == (3,):
            return np.broadcast_to(v, (n, 3)).copy()
        if ref_t_s is None:
            raise ValueError(f"{what}: a time series needs its times (ref_t_s)")
        tr = np.asarray(ref_t_s, float).reshape(-1)
        if v.shape != (tr.size, 3):
            raise ValueError(f"{what}: shape {v.shape}, expected (3,) or ({tr.size}, 3)")
        if tr.size == 1:
            return np.broadcast_to(v[0], (n, 3)).copy()
        return np.column_stack([np.interp(t_s, tr, v[:, i]) for i in range(3)])

    bias = onto(ref_bias, "reference bias")
    sigma = np.zeros((n, 3)) if ref_sigma is None else onto(ref_sigma, "reference sigma")
    return bias, sigma


def score_against_truth(t_s, bias, ref_bias, ref_sigma, *, sigma=None, published=None, published_bias=None,
                        t_start=None, band: float = 0.2, last_s: float = 60.0, coverage_after_s: float = 20.0,
                        publish_tol: float = 0.2) -> dict:
    """Score (N, 3) estimates against a ground truth with its own 1-sigma ``ref_sigma`` (both (N, 3),
    e.g. from ``reference_on``). Everything in deg/s; times in s; ``t_start`` = the walk's start
    (default: the first epoch).

    Per axis (``axes[a]``):
    - ``rms_last``: RMS of estimate - truth over the last ``last_s`` of the estimates;
    - ``unc``: the truth's mean 1-sigma over that span; ``pass``: rms_last <= PASS_RMS + PASS_UNC_K unc;
    - ``conv_time_s``: time from ``t_start`` after which |error| < ``band`` stays to the end (0 when
      never outside, NaN when outside at the last epoch);
    - with ``sigma`` (the estimate's own 1-sigma): ``coverage``, the share of the epochs at least
      ``coverage_after_s`` after ``t_start`` with |error| <= 3 sqrt(sigma^2 + unc^2), and ``nees``,
      the mean of error^2 / (sigma^2 + unc^2) over those epochs;
    - with ``published`` (N, 3) bool and ``published_bias`` (N, 3): ``published_end`` and
      ``false_publish_epochs`` (published and |published_bias - truth| > ``publish_tol`` and > 3 unc).
    Overall: ``coverage`` (all three axes inside at once, same epochs), ``nees`` (summed over the
    axes: 3 for a consistent sigma, below for a cautious one), ``false_publish_epochs`` (any axis),
    ``n_epochs``. Values that need an input not given are None.
    """
    t_s = np.asarray(t_s, float).reshape(-1)
    bias = np.asarray(bias, float).reshape(-1, 3)
    ref = np.asarray(ref_bias, float).reshape(-1, 3)
    unc = np.asarray(ref_sigma, float).reshape(-1, 3)
    n = t_s.size
    if bias.shape[0] != n or ref.shape[0] != n or unc.shape[0] != n:
        raise ValueError("t_s, bias, ref_bias and ref_sigma must have the same length")
    t0 = float(t_s[0]) if t_start is None else float(t_start)
    out: dict = {"axes": {}, "n_epochs": int(n), "coverage": None, "nees": None, "false_publish_epochs": None}
    if n == 0:
        return out
    err = bias - ref
    t_rel = t_s - t0
    last = t_s >= t_s[-1] - last_s
    after = t_rel >= coverage_after_s
    inside = None
    if sigma is not None:
        sg = np.asarray(sigma, float).reshape(-1, 3)
        var = sg ** 2 + unc ** 2
        inside = np.abs(err) <= 3.0 * np.sqrt(var)
        out["coverage"] = float(inside[after].all(axis=1).mean()) if after.any() else math.nan
        with np.errstate(divide="ignore", invalid="ignore"):
            nees_i = err ** 2 / var
        out["nees"] = float(nees_i[after].sum(axis=1).mean()) if after.any() else math.nan
    bad = None
    if published is not None and published_bias is not None:
        pub = np.asarray(published, bool).reshape(-1, 3)
        perr = np.abs(np.asarray(published_bias, float).reshape(-1, 3) - ref)
        with np.errstate(invalid="ignore"):
            bad = pub & (perr > publish_tol) & (perr > 3.0 * unc)
        out["false_publish_epochs"] = int(bad.any(axis=1).sum())
    for i, a in enumerate("xyz"):
        rms = float(np.sqrt(np.mean(err[last, i] ** 2)))
        u = float(np.mean(unc[last, i]))
        outside = np.nonzero(np.abs(err[:, i]) >= band)[0]
        if outside.size == 0:
            conv = 0.0
        elif outside[-1] + 1 < n:
            conv = float(t_rel[outside[-1] + 1])
        else:
            conv = math.nan
        ax = {"rms_last": rms, "unc": u, "pass": bool(rms <= PASS_RMS + PASS_UNC_K * u), "conv_time_s": conv,
              "final_err": float(err[-1, i]), "coverage": None, "nees": None, "published_end": None,
              "false_publish_epochs": None}
        if inside is not None:
            ax["coverage"] = float(inside[after, i].mean()) if after.any() else math.nan
            ax["nees"] = float(nees_i[after, i].mean()) if after.any() else math.nan
        if bad is not None:
            ax["published_end"] = bool(np.asarray(published, bool).reshape(-1, 3)[-1, i])
            ax["false_publish_epochs"] = int(bad[:, i].sum())
        out["axes"][a] = ax
    return out


def summarise_truth_scores(scores: list[dict]) -> dict:
    """Over several ``score_against_truth`` results: median, mean and worst walk-axis RMS, how many
    walk-axes pass, the share of epochs with a false publish, how many walks reach a coverage
    >= 0.95, and the NEES per walk (median, range) (the coverage, NEES and publish figures count only
    the results that have them)."""
    rms = np.array([[s["axes"][a]["rms_last"] for a in "xyz"] for s in scores], float)
    ok = np.array([[s["axes"][a]["pass"] for a in "xyz"] for s in scores], bool)
    cov = [s["coverage"] for s in scores if s.get("coverage") is not None]
    nees = [s["nees"] for s in scores if s.get("nees") is not None]
    fp = [(s["false_publish_epochs"], s["n_epochs"]) for s in scores if s.get("false_publish_epochs") is not None]
    return {
        "walks": len(scores),
        "median_rms": float(np.median(rms)) if rms.size else math.nan,
        "mean_rms": float(np.mean(rms)) if rms.size else math.nan,
        "worst_rms": float(np.max(rms)) if rms.size else math.nan,
        "axes_pass": int(ok.sum()),
        "axes": int(ok.size),
        "false_publish_share": (sum(b for b, _ in fp) / max(1, sum(n for _, n in fp))) if fp else None,
        "coverage_ge_095": int(sum(c >= 0.95 for c in cov)) if cov else None,
        "coverage_walks": len(cov),
        "nees_median": float(np.median(nees)) if nees else None,
        "nees_range": (float(np.min(nees)), float(np.max(nees))) if nees else None,
    }
