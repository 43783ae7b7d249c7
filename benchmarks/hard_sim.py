"""The hard simulator table of ``make bench``: 5 contexts x seeds 1-6 with every realism switch on
(``Realism.hard()``: no lying-still start, sway, gait randomness, heel strikes, pauses, turns, gyro
scale 1-3 % plus cross-axis, accelerometer errors, magnetic disturbances, a magnetometer 20-40 ms late),
with and without the magnetometer. Alone: ``python -m benchmarks.hard_sim``.

Per walk: +3/-3/+3 deg/s injected, 150 s, scored until the final 10 s rest (the bias is learnt while
walking). Convergence = time after which |error| stays < 0.2 deg/s (NaN: never); RMS after it;
coverage = share of epochs after 20 s with |error| <= 3 sigma on all axes; NEES = mean of
sum(err^2 / sigma^2) over the same epochs (3 for a consistent filter); published = axes published
at the end; false publishes = epochs where a published axis is > 0.2 deg/s off.
"""

from __future__ import annotations

import math
from concurrent.futures import ProcessPoolExecutor

import numpy as np

DEG = math.pi / 180.0
CONTEXTS = ("hold", "ear", "dangling", "pocket", "backpack")
SEEDS = (1, 2, 3, 4, 5, 6)
# beyond the table's seeds 1-6, the set tuned on: 7-12 were checked during the tuning, 13-24 only after it
HOLDOUT_SEEDS = tuple(range(7, 25))
INJECT_DPS = (3.0, -3.0, 3.0)
DURATION_S = 150.0


def score_walk(args) -> dict:
    from estimator.calibrator import CalibratorConfig, run_calibrator
    from estimator.sim import simulate_walk
    from estimator.sim.realism import Realism

    ctx, seed, with_mag, clean_field, start_s = args
    realism = Realism.hard().with_(mag_disturbances=False) if clean_field else Realism.hard()
    w = simulate_walk(ctx, DURATION_S, seed, realism=realism, final_static_s=10.0)
    inj = np.array(INJECT_DPS) * DEG
    k = w.t_s >= w.t_s[0] + start_s  # start_s > 0: switched on mid-walk
    st = run_calibrator(w.t_s[k], w.gyro_rad_s[k] + inj, w.accel_m_s2[k], w.mag_uT[k] if with_mag else None,
                        CalibratorConfig(use_mag=with_mag))
    t = np.array([s.t_s for s in st])
    truth = np.column_stack([np.interp(t, w.t_s, w.gyro_bias_rad_s[:, i]) for i in range(3)]) + inj
    err = (np.array([s.gyro_bias_rad_s for s in st]) - truth) / DEG
    sig = np.array([s.gyro_bias_sigma_rad_s for s in st]) / DEG
    pub = np.array([s.published for s in st])
    pub_err = (np.array([s.published_bias_rad_s for s in st]) - truth) / DEG
    walk = t < w.static_start_s
    t, err, sig, pub, pub_err = t[walk], err[walk], sig[walk], pub[walk], pub_err[walk]
    conv, rms = [], []
    for i in range(3):
        out = np.abs(err[:, i]) >= 0.2
        if out[-1]:
            conv.append(math.nan)
            rms.append(math.nan)
            continue
        idx = np.nonzero(out)[0]
        k = int(idx[-1]) + 1 if idx.size else 0
        conv.append(float(t[k] - t[0]))
        rms.append(float(np.sqrt(np.mean(err[k:, i] ** 2))))
    late = t > t[0] + 20.0
    return {
        "context": ctx, "seed": seed, "mag": with_mag, "conv_s": conv, "rms_dps": rms,
        "coverage": float((np.abs(err[late]) <= 3 * sig[late]).all(axis=1).mean()),
        "nees": float(np.mean(np.sum(err[late] ** 2 / sig[late] ** 2, axis=1))),
        "published": pub[-1].tolist(),
        "false_publish_epochs": int((pub & (np.abs(pub_err) > 0.2)).any(axis=1).sum()),
        "epochs": int(len(t)),
    }


def hard_sim_rows(with_mag: bool, jobs: int = 2, contexts=CONTEXTS, seeds=SEEDS, clean_field: bool = False,
                  start_s: float = 0.0) -> list[dict]:
    """``score_walk`` over contexts x seeds; ``clean_field``: the dipole disturbances off (the legacy
    5-20 uT anomalies instead, a field more like the Tyrex NoDist walks'); ``start_s``: the first
    seconds left out (the device switched on mid-walk, as the Tyrex Swinging walks start)."""
    work = [(c, s, with_mag, clean_field, start_s) for c in contexts for s in seeds]
    if jobs <= 1:
        return [score_walk(a) for a in work]
    with ProcessPoolExecutor(jobs) as ex:
        return list(ex.map(score_walk, work))


def summary(rows: list[dict]) -> dict:
    conv = np.array([r["conv_s"] for r in rows])
    rms = np.array([r["rms_dps"] for r in rows])
    return {
        "worst_conv_s": float(np.nanmax(conv)), "axes_over_60s": int(np.sum(~(conv <= 60.0))),
        "median_conv_s": float(np.nanmedian(np.where(np.isnan(conv), np.inf, conv))),
        "worst_rms": float(np.nanmax(rms)), "mean_rms": float(np.nanmean(rms)),
        "coverage_ok": sum(r["coverage"] >= 0.95 for r in rows), "n": len(rows),
        "median_nees": float(np.median([r["nees"] for r in rows])),
        "published": float(np.mean([r["published"] for r in rows])),
        "false_publish": sum(r["false_publish_epochs"] for r in rows) / sum(r["epochs"] for r in rows),
    }


def table_lines(rows_mag: list[dict], rows_nomag: list[dict]) -> list[str]:
    """Markdown: worst per context with and without the magnetometer, and a summary line each."""
    out = ["| context | mag | worst-axis conv (s), per seed | worst RMS after conv (deg/s) | 3-sigma coverage, lowest | "
           "NEES, median (3 = consistent) | published at the end | false publishes |",
           "|---|---|---|---|---|---|---|---|"]
    for rows, mag in ((rows_mag, "yes"), (rows_nomag, "no")):
        for ctx in CONTEXTS:
            rs = [r for r in rows if r["context"] == ctx]
            if not rs:
                continue
            convs = " / ".join("-" if any(math.isnan(c) for c in r["conv_s"]) else f"{max(r['conv_s']):.0f}"
                               for r in rs)
            rms = np.array([r["rms_dps"] for r in rs])
            worst_rms = f"{np.nanmax(rms):.3f}" if np.isfinite(rms).any() else "-"
            pub = np.mean([r["published"] for r in rs])
            fp = sum(r["false_publish_epochs"] for r in rs) / sum(r["epochs"] for r in rs)
            out.append(f"| {ctx} | {mag} | {convs} | {worst_rms} | {min(r['coverage'] for r in rs):.2f} | "
                       f"{np.median([r['nees'] for r in rs]):.1f} | {pub:.0%} | {fp:.1%} |")
    out.append("")
    for rows, mag in ((rows_mag, "with the magnetometer"), (rows_nomag, "without")):
        out.append(summary_line(rows, mag))
    return out


def summary_line(rows: list[dict], label: str) -> str:
    """One markdown bullet: ``summary`` of ``rows`` in words."""
    s = summary(rows)
    return (f"- {label}: worst convergence {s['worst_conv_s']:.0f} s, {s['axes_over_60s']} of {3 * s['n']} "
            f"walk-axes not within 0.2 deg/s by 60 s (never: '-'), worst RMS after convergence "
            f"{s['worst_rms']:.3f}, mean {s['mean_rms']:.3f} deg/s; coverage >= 0.95 on {s['coverage_ok']} of "
            f"{s['n']} walks; NEES median {s['median_nees']:.1f}; {s['published']:.0%} of walk-axes published "
            f"at the end, {s['false_publish']:.1%} of epochs publish an axis > 0.2 deg/s off.")


def holdout_lines(rows_mag: list[dict], rows_nomag: list[dict]) -> list[str]:
    """Markdown bullets: the summary of the held-out seeds, per block of 6 seeds."""
    out = []
    for rows, mag in ((rows_mag, "with the magnetometer"), (rows_nomag, "without")):
        seeds = sorted({r["seed"] for r in rows})
        parts = []
        for i in range(0, len(seeds), 6):
            block = set(seeds[i:i + 6])
            s = summary([r for r in rows if r["seed"] in block])
            parts.append(f"seeds {min(block)}-{max(block)}: coverage >= 0.95 on {s['coverage_ok']}/{s['n']}, "
                         f"{s['axes_over_60s']}/{3 * s['n']} late, false publishes {s['false_publish']:.1%}")
        out.append(f"- other seeds, {mag}: " + "; ".join(parts) + ".")
    return out


def main() -> None:
    rows_mag = hard_sim_rows(True)
    rows_nomag = hard_sim_rows(False)
    print("\n".join(table_lines(rows_mag, rows_nomag)))


if __name__ == "__main__":
    main()
