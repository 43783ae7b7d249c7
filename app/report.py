"""Validation report folders: ``report.md`` (the paper's tables), PNG plots and ``report.json``.

A report folder holds

- ``report.md``: the input, the reference, Table III (reference, RMS after convergence, convergence
  time per axis; also RMS over the last 60 s and the final error), the final estimate with its sigma,
  the motion-state shares and the constraint update counts, and the plots;
- ``bias.png``: each bias axis over time with its +-1 sigma band, the reference line, the scored span
  and the reference period;
- ``timeline.png``: the motion state and, per constraint, the epochs where it was applied;
- ``report.json``: every figure of the above.

Against a ground-truth file (``--reference-file mocap-truth.json`` etc., ``app/truth.py``) the report
also names the truth's source and its +- (1 sigma), and gives the RMS over the last 60 s against the
pass mark 0.10 + 2 unc, the convergence from the start, the 3-sigma coverage and the false publishes.

matplotlib (Agg backend) is imported inside the plotting functions only, so that the rest of the app
does not pay for it. The batch summary (Table IV: RMS per axis per context) is here too.
"""

from __future__ import annotations

import json
import math
from collections import Counter
from pathlib import Path

import numpy as np

from drivers.errors import GyrocalError

__all__ = ["jsonable", "write_report", "plot_bias", "plot_timeline", "table_iii_markdown", "truth_markdown",
           "context_summary", "context_table_lines", "write_batch_summary"]

DEG = math.pi / 180.0
RECORDING_KEYS = ("name", "context", "reference", "reference_dps", "axes", "truth", "report")
MOTION_COLOURS = {"static": "#2ca02c", "quasi_static": "#98df8a", "walking": "#1f77b4",
                  "high_dynamics": "#d62728"}


def jsonable(obj):
    """Plain JSON types: arrays to lists, numpy scalars to Python, NaN/inf to None, paths to str."""
    if isinstance(obj, dict):
        return {str(k): jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return jsonable(obj.tolist())
    if isinstance(obj, (np.bool_, bool)):
        return bool(obj)
    if isinstance(obj, (np.integer, int)):
        return int(obj)
    if isinstance(obj, (np.floating, float)):
        v = float(obj)
        return v if math.isfinite(v) else None
    if isinstance(obj, Path):
        return str(obj)
    return obj


def _fmt(v, spec: str) -> str:
    return "-" if v is None or not np.isfinite(v) else format(v, spec)


def table_iii_markdown(ref_dps, scores: dict) -> list[str]:
    """The paper's Table III for one recording (plus RMS over the last 60 s and the final error)."""
    rows = [
        ("Reference (deg/s)", [ref_dps[i] for i in range(3)], "+.3f"),
        ("RMS after conv. (deg/s)", [scores[a]["rms_after_conv"] for a in "xyz"], ".3f"),
        ("Convergence time (s)", [scores[a]["conv_time_s"] for a in "xyz"], ".1f"),
        ("RMS last 60 s (deg/s)", [scores[a]["rms_last"] for a in "xyz"], ".3f"),
        ("Final error (deg/s)", [scores[a]["final_err"] for a in "xyz"], "+.3f"),
    ]
    out = ["| | X | Y | Z |", "|---|---:|---:|---:|"]
    out += [f"| {name} | " + " | ".join(_fmt(v, spec) for v in vals) + " |" for name, vals, spec in rows]
    return out


def truth_markdown(truth: dict) -> list[str]:
    """The figures against a ground truth (``app.truth.truth_summary``) as Markdown lines."""
    ax = truth["axes"]
    rows = [
        ("Truth (deg/s)", truth["bias_dps"], "+.3f"),
        ("Truth +- (1 sigma, deg/s)", truth["sigma_dps"], ".3f"),
        ("RMS last 60 s (deg/s)", [ax[a]["rms_last"] for a in "xyz"], ".3f"),
        ("Convergence from the start (s)", [ax[a]["conv_time_s"] for a in "xyz"], ".1f"),
        ("3-sigma coverage", [ax[a]["coverage"] for a in "xyz"], ".2f"),
        ("NEES (1 = consistent)", [ax[a].get("nees") for a in "xyz"], ".2f"),
    ]
    out = [f"Truth: {truth['source']}; {truth['kind']}"
           + (f" of {truth['series_points']} points" if truth.get("series_points") else "") + ".", "",
           "| | X | Y | Z |", "|---|---:|---:|---:|"]
    out += [f"| {name} | " + " | ".join(_fmt(v, spec) for v in vals) + " |" for name, vals, spec in rows]
    out.append("| Within 0.10 + 2 unc | " + " | ".join("yes" if ax[a]["pass"] else "**no**" for a in "xyz") + " |")
    out.append("| Published at the end | " + " | ".join("yes" if ax[a]["published_end"] else "no" for a in "xyz")
               + " |")
    cov = truth.get("coverage")
    out += ["", f"Coverage: {_fmt(cov, '.2f')} of the epochs after 20 s have |error| <= 3 sqrt(sigma^2 + "
                "unc^2) on all three axes (sigma = gyrocal's own, unc = the truth's); NEES "
                f"{_fmt(truth.get('nees'), '.1f')}, the mean over those epochs of the sum of error^2 / (sigma^2 + "
                "unc^2) over the axes (3 = a consistent sigma, below = cautious, above = overconfident). False publishes: "
                f"{truth['false_publish_epochs']} of {truth['n_epochs']} epochs (a published axis more than "
                "0.2 deg/s and 3 unc off)."]
    return out


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """(start, stop) index pairs of the True runs of a boolean array."""
    m = np.concatenate([[False], np.asarray(mask, bool), [False]])
    d = np.diff(m.astype(np.int8))
    return list(zip(np.nonzero(d == 1)[0].tolist(), np.nonzero(d == -1)[0].tolist()))


def _pyplot():
    import matplotlib

    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt

    return plt


def plot_bias(path, t_s, bias_rad_s, sigma_rad_s, ref_rad_s, *, t0: float, t_end=None, ref_period=None,
              title: str = "", ref_sigma_rad_s=None) -> Path:
    """Three stacked panels (x, y, z): estimate, +-1 sigma band, reference line (with the truth's
    +-1 sigma band when ``ref_sigma_rad_s`` is given); time from ``t0``."""
    plt = _pyplot()
    t = np.asarray(t_s, float) - t0
    b = np.asarray(bias_rad_s, float) / DEG
    s = np.asarray(sigma_rad_s, float) / DEG
    ref = np.asarray(ref_rad_s, float).reshape(3) / DEG
    fig, axes = plt.subplots(3, 1, figsize=(10, 7.5), sharex=True, constrained_layout=True)
    for i, ax in enumerate(axes):
        ax.fill_between(t, b[:, i] - s[:, i], b[:, i] + s[:, i], color="#1f77b4", alpha=0.25, lw=0,
                        label="estimate +-1 sigma")
        ax.plot(t, b[:, i], color="#1f77b4", lw=1.2, label="gyrocal estimate")
        ax.axhline(ref[i], color="#d62728", ls="--", lw=1.2, label=f"reference {ref[i]:+.3f}")
        if ref_sigma_rad_s is not None:
            rs = float(np.asarray(ref_sigma_rad_s, float).reshape(3)[i]) / DEG
            ax.axhspan(ref[i] - rs, ref[i] + rs, color="#d62728", alpha=0.12, lw=0, label="truth +-1 sigma")
        if ref_period is not None:
            ax.axvspan(ref_period[0] - t0, ref_period[1] - t0, color="#7f7f7f", alpha=0.15,
                       label="reference period")
        if t_end is not None and t_end < t[-1] + t0 - 1e-9 and ref_period is None:
            ax.axvline(t_end - t0, color="#7f7f7f", lw=0.8)
        # Keep the view on the interesting range: the estimate after the first seconds and the ref.
        tail = b[t >= min(5.0, t[-1] / 4), i] if t.size else b[:, i]
        lo = min(float(np.min(tail)) if tail.size else ref[i], ref[i])
        hi = max(float(np.max(tail)) if tail.size else ref[i], ref[i])
        pad = max(0.25, 0.15 * (hi - lo))
        ax.set_ylim(lo - pad, hi + pad)
        ax.set_ylabel(f"bias {'xyz'[i]} (deg/s)")
        ax.grid(alpha=0.3)
        if i == 0:
            ax.legend(loc="upper right", fontsize=8, ncol=4)
        else:  # the other panels name their reference value only
            ref_line = [h for h in ax.get_lines() if str(h.get_label()).startswith("reference")]
            ax.legend(handles=ref_line, loc="upper right", fontsize=8)
    axes[-1].set_xlabel("time (s)")
    if title:
        axes[0].set_title(title)
    path = Path(path)
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def plot_timeline(path, t_s, motion: list[str], active: list[str], *, t0: float, title: str = "") -> Path:
    """One row for the motion state (coloured by state) and one row per constraint (when applied)."""
    from estimator.types import CONSTRAINTS, MOTION_STATES

    plt = _pyplot()
    t = np.asarray(t_s, float) - t0
    dt = float(np.median(np.diff(t))) if t.size > 1 else 0.1
    used = [c for c in CONSTRAINTS if any(c in a.split("+") for a in active)]
    rows = ["motion"] + used
    fig, ax = plt.subplots(figsize=(10, 1.2 + 0.4 * len(rows)), constrained_layout=True)
    motion_arr = np.asarray(motion)
    handles = []
    for state in MOTION_STATES:
        spans = [(t[a] - dt / 2, (b - a) * dt) for a, b in _runs(motion_arr == state)]
        if spans:
            h = ax.broken_barh(spans, (len(rows) - 1 - 0.4, 0.8), color=MOTION_COLOURS[state], label=state)
            handles.append(h)
    for k, c in enumerate(used):
        on = np.array([c in a.split("+") for a in active])
        spans = [(t[a] - dt / 2, (b - a) * dt) for a, b in _runs(on)]
        ax.broken_barh(spans, (len(rows) - 2 - k - 0.35, 0.7), color="#555555")
    ax.set_yticks(range(len(rows)), list(reversed(rows)))
    ax.set_ylim(-0.6, len(rows) - 0.4)
    ax.set_xlim(t[0] - dt if t.size else 0, t[-1] + dt if t.size else 1)
    ax.set_xlabel("time (s)")
    ax.grid(axis="x", alpha=0.3)
    if handles:
        ax.legend(handles=handles, loc="upper center", bbox_to_anchor=(0.5, -0.45 if len(rows) < 4 else -0.2),
                  ncol=len(handles), fontsize=8, frameon=False)
    ax.set_title(title or "motion state and constraints applied per epoch")
    path = Path(path)
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def _shares(labels: list[str]) -> dict[str, float]:
    n = max(1, len(labels))
    return {k: v / n for k, v in sorted(Counter(labels).items())}


def constraint_shares(active: list[str]) -> dict[str, float]:
    """Fraction of epochs in which each constraint was applied."""
    n = max(1, len(active))
    c = Counter(x for a in active for x in a.split("+") if x)
    return {k: v / n for k, v in sorted(c.items())}


def write_report(folder, *, name: str, description: str, res, t0: float, ref_rad_s, ref_desc: str,
                 ref_period, t_end: float, band_dps: float, scores: dict, summary: dict,
                 plots: bool = True, truth: dict | None = None) -> dict:
    """Write report.md, report.json and (with ``plots``) bias.png and timeline.png into ``folder``.

    Returns the JSON content (also written). ``scores`` is score_estimates' output in deg/s; ``truth``
    the figures against a ground truth (``app.truth.truth_summary``), or None.
    """
    folder = Path(folder)
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise GyrocalError(f"{folder}: cannot create the report folder ({err.strerror or err})") from None
    ref_dps = np.asarray(ref_rad_s, float).reshape(3) / DEG
    files = {"markdown": "report.md", "json": "report.json"}
    if plots:
        plot_bias(folder / "bias.png", res.t_s, res.bias_rad_s, res.sigma_rad_s, ref_rad_s, t0=t0, t_end=t_end,
                  ref_period=ref_period, title=f"{name}: gyro bias estimate vs reference",
                  ref_sigma_rad_s=None if truth is None else np.asarray(truth["sigma_dps"], float) * DEG)
        plot_timeline(folder / "timeline.png", res.t_s, res.motion, res.active, t0=t0,
                      title=f"{name}: motion state and constraints applied")
        files.update(bias_plot="bias.png", timeline_plot="timeline.png")
    content = {
        "input": name,
        "description": description,
        "reference": {"source": ref_desc, "bias_dps": ref_dps,
                      "period_s": None if ref_period is None else [ref_period[0] - t0, ref_period[1] - t0]},
        "scored_until_s": t_end - t0,
        "band_dps": band_dps,
        "axes": {a: {"conv_time_s": s["conv_time_s"], "rms_after_conv_deg_s": s["rms_after_conv"],
                     "rms_last_deg_s": s["rms_last"], "final_err_deg_s": s["final_err"]}
                 for a, s in scores.items()},
        "motion_fraction": _shares(res.motion),
        "constraint_fraction": constraint_shares(res.active),
        "truth": truth,
        "summary": summary,
        "files": files,
    }
    md = [f"# Validation: {name}", "", description, "",
          f"Reference: {ref_desc} = [" + ", ".join(f"{v:+.3f}" for v in ref_dps) + "] deg/s. "
          f"Scored up to {t_end - t0:.1f} s; convergence band {band_dps} deg/s "
          "(converged = stays inside the band until the end of the scored span).", "",
          "## Table III", ""]
    md += table_iii_markdown(ref_dps, scores)
    if truth is not None:
        md += ["", "## Against the ground truth", ""] + truth_markdown(truth)
    b, sg = summary["final_gyro_bias_dps"], summary["final_sigma_dps"]
    inj = summary.get("injected_gyro_bias_dps") or [0.0, 0.0, 0.0]
    md += ["", "## Final estimate", "", "| axis | bias (deg/s) | sigma (deg/s) | published |", "|---|---:|---:|---|"]
    md += [f"| {a} | {b[i]:+.4f} | {sg[i]:.4f} | {'yes' if summary['published'][i] else 'no'} |"
           for i, a in enumerate("xyz")]
    if any(inj):
        md += ["", "Injected gyro bias (deg/s): " + ", ".join(f"{v:+.3f}" for v in inj)
               + " (included in the estimate and in the reference)."]
    md += ["", f"{summary['samples']} samples over {summary['duration_s']:.1f} s, replayed at "
               f"{summary['samples_per_s']:.0f} samples/s.", "",
           "## Motion states and constraints", "", "| motion state | share of epochs |", "|---|---:|"]
    md += [f"| {k} | {v:.1%} |" for k, v in content["motion_fraction"].items()]
    md += ["", "| constraint | applied in epochs | updates accepted | rejected |", "|---|---:|---:|---:|"]
    acc, rej = summary.get("updates_accepted", {}), summary.get("updates_rejected", {})
    for c in sorted(set(content["constraint_fraction"]) | set(acc) | set(rej)):
        md.append(f"| {c} | {content['constraint_fraction'].get(c, 0.0):.1%} | {acc.get(c, 0)} | {rej.get(c, 0)} |")
    reasons = summary.get("reject_reasons") or {}
    if reasons:
        md += ["", "Rejections by reason: " + ", ".join(f"{k} {v}" for k, v in sorted(reasons.items()))]
    if plots:
        md += ["", "## Plots", "", "![bias estimate per axis](bias.png)", "",
               "![motion state and constraint timeline](timeline.png)"]
    try:
        (folder / "report.md").write_text("\n".join(md) + "\n", encoding="utf-8")
        (folder / "report.json").write_text(json.dumps(jsonable(content), indent=2) + "\n", encoding="utf-8")
    except OSError as err:
        raise GyrocalError(f"{folder}: cannot write the report ({err.strerror or err})") from None
    return content


# --- batch summary (Table IV) ----------------------------------------------------------------------

def context_summary(results: list[dict]) -> dict[str, dict]:
    """Per context label: number of recordings, how many converged per axis, and per axis the RMS
    over recordings (each recording weighs the same) of the RMS after convergence (converged ones)
    and of the RMS over the last 60 s (all)."""
    groups: dict[str, list[dict]] = {}
    for r in results:
        groups.setdefault(r.get("context") or "unlabelled", []).append(r)
    out = {}
    for ctx in sorted(groups):
        rs = groups[ctx]
        row = {"recordings": len(rs), "converged": {}, "rms_after_conv_deg_s": {}, "rms_last_deg_s": {}}
        for a in "xyz":
            conv = [r["axes"][a]["rms_after_conv_deg_s"] for r in rs]
            conv = [v for v in conv if v is not None and np.isfinite(v)]
            last = [r["axes"][a]["rms_last_deg_s"] for r in rs]
            row["converged"][a] = len(conv)
            row["rms_after_conv_deg_s"][a] = float(np.sqrt(np.mean(np.square(conv)))) if conv else math.nan
            row["rms_last_deg_s"][a] = float(np.sqrt(np.mean(np.square(last))))
        out[ctx] = row
    return out


def context_table_lines(summary: dict[str, dict], markdown: bool = False) -> list[str]:
    """Table IV as text (or Markdown) lines."""
    if markdown:
        lines = ["| context | n | RMS after conv. X | Y | Z | converged X/Y/Z | RMS last 60 s X | Y | Z |",
                 "|---|---:|---:|---:|---:|---|---:|---:|---:|"]
        for ctx, r in summary.items():
            lines.append(f"| {ctx} | {r['recordings']} | "
                         + " | ".join(_fmt(r["rms_after_conv_deg_s"][a], ".3f") for a in "xyz")
                         + " | " + "/".join(str(r["converged"][a]) for a in "xyz") + " | "
                         + " | ".join(_fmt(r["rms_last_deg_s"][a], ".3f") for a in "xyz") + " |")
        return lines
    head = (f"{'context':14s}{'n':>3s} | {'RMS after conv. (deg/s)':^24s} | {'conv.':>6s} | "
            f"{'RMS last 60 s (deg/s)':^24s}")
    sub = f"{'':17s} | {'X':>8s}{'Y':>8s}{'Z':>8s} | {'x/y/z':>6s} | {'X':>8s}{'Y':>8s}{'Z':>8s}"
    lines = [head, sub, "-" * len(sub)]
    for ctx, r in summary.items():
        lines.append(f"{ctx:14s}{r['recordings']:3d} | "
                     + "".join(f"{_fmt(r['rms_after_conv_deg_s'][a], '.3f'):>8s}" for a in "xyz") + " | "
                     + f"{'/'.join(str(r['converged'][a]) for a in 'xyz'):>6s} | "
                     + "".join(f"{_fmt(r['rms_last_deg_s'][a], '.3f'):>8s}" for a in "xyz"))
    return lines


def write_batch_summary(folder, *, source: str, results: list[dict], skipped: list[tuple[str, str]],
                        band_dps: float) -> dict:
    """summary.md (Table IV, one row per recording, the skipped ones) and summary.json in ``folder``."""
    folder = Path(folder)
    ctx = context_summary(results)
    content = {"source": source, "band_dps": band_dps, "contexts": ctx,
               "recordings": [{k: r[k] for k in RECORDING_KEYS if k in r} for r in results],
               "skipped": [{"path": p, "reason": why} for p, why in skipped]}
    md = [f"# Batch validation: {source}", "", f"{len(results)} recording(s) validated, {len(skipped)} skipped; "
          f"convergence band {band_dps} deg/s.", "", "## Table IV: RMS per axis per context", ""]
    md += context_table_lines(ctx, markdown=True)
    md += ["", "Per context, the RMS over its recordings (each weighs the same) of each recording's RMS "
           "after convergence (converged recordings only) and over its last 60 s.", "",
           "## Recordings", ""]
    sources = sorted({r["reference"] for r in results})
    if len(sources) == 1:
        md += [f"Reference: {sources[0]}.", ""]
    md += ["| recording | context | reference (deg/s) | RMS after conv. X | Y | Z "
           "| conv. X (s) | Y | Z |",
           "|---|---|---|---:|---:|---:|---:|---:|---:|"]
    for r in results:
        rel = Path(r["report"]).name if r.get("report") else None
        name = f"[{r['name']}]({rel}/report.md)" if rel else r["name"]
        ref = ", ".join(f"{v:+.3f}" for v in r["reference_dps"])
        if len(sources) > 1:
            ref += f" ({r['reference']})"
        md.append(f"| {name} | {r.get('context') or '-'} | {ref} | "
                  + " | ".join(_fmt(r["axes"][a]["rms_after_conv_deg_s"], ".3f") for a in "xyz") + " | "
                  + " | ".join(_fmt(r["axes"][a]["conv_time_s"], ".1f") for a in "xyz") + " |")
    with_truth = [r for r in results if r.get("truth")]
    if with_truth:
        md += ["", "## Against the ground truth", "",
               "| recording | truth +- x / y / z (deg/s) | RMS last 60 s X | Y | Z | within 0.10 + 2 unc "
               "| coverage | published |", "|---|---|---:|---:|---:|---|---:|---|"]
        for r in with_truth:
            t = r["truth"]
            md.append(f"| {r['name']} | " + " / ".join(f"{t['bias_dps'][i]:+.3f}+-{t['sigma_dps'][i]:.3f}"
                                                      for i in range(3)) + " | "
                      + " | ".join(_fmt(t["axes"][a]["rms_last"], ".3f") for a in "xyz") + " | "
                      + f"{sum(bool(t['axes'][a]['pass']) for a in 'xyz')}/3 | {_fmt(t['coverage'], '.2f')} | "
                      + "".join(a.upper() if t["axes"][a]["published_end"] else "-" for a in "xyz") + " |")
    if skipped:
        md += ["", "## Skipped", ""] + [f"- `{p}`: {why}" for p, why in skipped]
    try:
        folder.mkdir(parents=True, exist_ok=True)
        (folder / "summary.md").write_text("\n".join(md) + "\n", encoding="utf-8")
        (folder / "summary.json").write_text(json.dumps(jsonable(content), indent=2) + "\n", encoding="utf-8")
    except OSError as err:
        raise GyrocalError(f"{folder}: cannot write the batch summary ({err.strerror or err})") from None
    return content
