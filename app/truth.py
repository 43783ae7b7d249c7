"""Scoring against a ground-truth bias file (``--reference-file`` given a mocap-truth.json, a small
JSON or a bias CSV; ``app.io.reference_file``) for validate, compare and the report.

The truth is put on the estimate's epochs (``estimator.scoring.reference_on``; an injected bias is
added to it, as to the estimate) and scored with ``estimator.scoring.score_against_truth``: RMS over
the last 60 s against the pass mark 0.10 + 2 unc, convergence from the input's start, the 3-sigma
coverage with the truth's +- and the false publishes.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from drivers.errors import GyrocalError

from .io.reference_file import BiasReference, ReferenceSource, is_bias_reference_file, open_reference_file

__all__ = ["split_reference_files", "truth_on_epochs", "score_result", "truth_summary", "truth_lines"]

DEG = math.pi / 180.0


def split_reference_files(files, walk: str | None = None) -> tuple[ReferenceSource | None, list | None]:
    """``--reference-file`` values -> (a ground-truth file, opened and checked; or None) and the static
    recordings to average (or None). One truth file at most, not mixed with recordings; ``walk``
    (``--reference-walk``) needs a truth file."""
    files = list(files or [])
    truths = [f for f in files if is_bias_reference_file(f)]
    static = [f for f in files if f not in truths]
    if len(truths) > 1:
        raise GyrocalError(f"{truths[1]}: give one ground-truth file (JSON or bias CSV), not {len(truths)}")
    if truths and static:
        raise GyrocalError(f"{static[0]}: a ground-truth file ({truths[0]}) cannot be averaged with static "
                           "recordings; give one or the other")
    if walk is not None and not truths:
        raise GyrocalError("--reference-walk needs --reference-file mocap-truth.json")
    return (open_reference_file(truths[0]) if truths else None), (static or None)


def truth_on_epochs(truth: BiasReference, t_s, t0: float, inject_dps=None) -> tuple[np.ndarray, np.ndarray]:
    """(truth (N, 3), its 1 sigma (N, 3)) in deg/s on the epochs ``t_s`` of an input starting at ``t0``,
    with an injected bias (deg/s) added to the truth."""
    from estimator.scoring import reference_on

    rb, rs = reference_on(t_s, np.asarray(truth.bias_rad_s) / DEG, np.asarray(truth.sigma_rad_s) / DEG,
                          truth.times_on_input(t0))
    if inject_dps is not None:
        rb = rb + np.asarray(inject_dps, float)
    return rb, rs


def score_result(res, truth: BiasReference, t0: float, inject_dps=None) -> dict:
    """``score_against_truth`` of a ReplayResult (its sigma and published flags included)."""
    from estimator.scoring import score_against_truth

    rb, rs = truth_on_epochs(truth, res.t_s, t0, inject_dps)
    return score_against_truth(res.t_s, res.bias_rad_s / DEG, rb, rs, sigma=res.sigma_rad_s / DEG,
                               published=res.published, published_bias=res.published_bias_rad_s / DEG, t_start=t0)


def truth_summary(truth: BiasReference, scores: dict) -> dict:
    """The truth and gyrocal's figures against it, for report.json and validate --json (deg/s)."""
    out = {
        "source": truth.source,
        "path": str(Path(truth.path)),
        "walk": truth.walk,
        "quality": truth.quality,
        "kind": "time series" if truth.is_series else "constant",
        "bias_dps": truth.mean_bias_rad_s() / DEG,
        "sigma_dps": truth.mean_sigma_rad_s() / DEG,
        "coverage": scores["coverage"],
        "nees": scores.get("nees"),
        "false_publish_epochs": scores["false_publish_epochs"],
        "n_epochs": scores["n_epochs"],
        "axes": scores["axes"],
    }
    if truth.is_series:
        out["series_points"] = len(truth.t_s)
        out["time_base"] = truth.time_base
    return out


def truth_lines(summary: dict) -> list[str]:
    """Console lines: the truth with its +-, RMS over the last 60 s, pass, coverage, NEES, publishes."""
    ax = summary["axes"]

    def fmt(v, spec):
        return "-" if v is None or not np.isfinite(v) else format(v, spec)

    def row(label, vals, spec):
        return f"{label:22s}" + "".join(fmt(v, spec).rjust(10) for v in vals)

    lines = [f"truth: {summary['source']}; {summary['kind']}",
             row("Truth (deg/s)", summary["bias_dps"], "+.3f"),
             row("Truth +- (1 sigma)", summary["sigma_dps"], ".3f"),
             row("RMS last 60 s", [ax[a]["rms_last"] for a in "xyz"], ".3f"),
             f"{'<= 0.10 + 2 unc':22s}" + "".join(("yes" if ax[a]["pass"] else "NO").rjust(10) for a in "xyz"),
             row("Conv. from start (s)", [ax[a]["conv_time_s"] for a in "xyz"], ".1f"),
             row("Coverage per axis", [ax[a]["coverage"] for a in "xyz"], ".2f"),
             row("NEES per axis (1)", [ax[a].get("nees") for a in "xyz"], ".2f")]
    pub = "".join(a.upper() if ax[a]["published_end"] else "-" for a in "xyz")
    lines.append(f"coverage (3 sqrt(sigma^2 + unc^2), all axes, after 20 s): {fmt(summary['coverage'], '.2f')}; "
                 f"NEES {fmt(summary.get('nees'), '.1f')} (3 = consistent); published at the end: {pub}; "
                 f"false publishes: {summary['false_publish_epochs']}/{summary['n_epochs']} epochs")
    return lines
