"""Other phones, played on the real walks: the 20 Tyrex walks changed the way another phone or
another logging app would record them, each scored against the walk's motion-capture bias as in
``benchmarks/mocap.py``. Alone: ``python -m benchmarks.robustness``.

The Nexus 5 logs at 200 Hz with a gyro whose scale errors are within 0.4 %; other parts log at 100
or 50 Hz and have 1-3 % scale errors. The variants (``VARIANTS``):

- ``as recorded``;
- ``100 Hz`` / ``50 Hz``: the mean of each 2 / 4 samples (gyro and accelerometer), at the last one's
  time, the magnetometer reading of that block (what a sensor's output data rate with its low-pass
  filter gives);
- ``100 Hz, no low-pass``: every other sample, the others dropped (aliasing: what dropping samples
  in software gives);
- ``gyro scale +2/-2/+1 %``: rate_meas += s * (rate_meas - truth bias), the truth unchanged;
- ``gyro bias +2/-2/-3 deg/s``: added to the rates and to the truth;
- ``gyro noise +0.05 deg/s/sqrt(Hz)``: white, seeded; and the same with the calibrator told
  (``--gyro-noise 0.054``, the root sum square of the model's 0.02 and the 0.05 added);
- ``no magnetometer``;
- ``started 0.5-3 s later``: the same recording with its first 0.5, 1, 1.5, 2 and 3 s left out (as
  if record had been pressed a moment later; one row over the 5 x 20 runs): nothing about the phone
  changes, so how far this row is from ``as recorded`` is the noise floor of every other row, and a
  calibrator that depends on how calm the first second is shows it here.
"""

from __future__ import annotations

import math
from concurrent.futures import ProcessPoolExecutor

import numpy as np

DEG = math.pi / 180.0
NOISY = "gyro noise +0.05 deg/s/sqrt(Hz)"
NOISY_TOLD = NOISY + ", --gyro-noise 0.054"
LATER = {f"started {x:g} s later": x for x in (0.5, 1.0, 1.5, 2.0, 3.0)}
LATER_ROW = "started 0.5-3 s later (5 starts)"
VARIANTS = ("as recorded", "100 Hz", "50 Hz", "100 Hz, no low-pass", "gyro scale +2/-2/+1 %",
            "gyro bias +2/-2/-3 deg/s", NOISY, NOISY_TOLD, "no magnetometer", *LATER)
SCALE = np.array([0.02, -0.02, 0.01])
BIAS_DPS = np.array([2.0, -2.0, -3.0])
NOISE_DPS_SQRT_HZ = 0.05


def _block_mean(t, g, a, m, k: int):
    n = (len(t) // k) * k
    t2 = t[k - 1:n:k]
    g2 = g[:n].reshape(-1, k, 3).mean(axis=1)
    a2 = a[:n].reshape(-1, k, 3).mean(axis=1)
    m2 = None
    if m is not None:
        mb = m[:n].reshape(-1, k, 3)
        have = ~np.isnan(mb[:, :, 0])
        m2 = np.full((n // k, 3), np.nan)
        rows = np.nonzero(have.any(axis=1))[0]
        last = k - 1 - np.argmax(have[rows, ::-1], axis=1)  # the block's last reading
        m2[rows] = mb[rows, last]
    return t2, g2, a2, m2


def variant_input(variant: str, t, g, a, m, truth_bias_rad_s: np.ndarray, seed: int = 0):
    """(t, gyro, accel, mag, truth shift rad/s) of ``variant`` (one of VARIANTS) from a recording."""
    shift = np.zeros(3)
    if variant == "as recorded":
        pass
    elif variant in ("100 Hz", "50 Hz"):
        t, g, a, m = _block_mean(t, g, a, m, 2 if variant == "100 Hz" else 4)
    elif variant == "100 Hz, no low-pass":
        keep = slice(1, None, 2)  # the phase that keeps the magnetometer's readings (every 4th row on Tyrex)
        if m is not None and (~np.isnan(m[0::2, 0])).sum() > (~np.isnan(m[1::2, 0])).sum():
            keep = slice(0, None, 2)
        t, g, a = t[keep], g[keep], a[keep]
        m = None if m is None else m[keep]
    elif variant == "gyro scale +2/-2/+1 %":
        g = g + (g - truth_bias_rad_s) * SCALE
    elif variant == "gyro bias +2/-2/-3 deg/s":
        shift = BIAS_DPS * DEG
        g = g + shift
    elif variant in (NOISY, NOISY_TOLD):
        rate = 1.0 / float(np.median(np.diff(t)))
        g = g + np.random.default_rng(seed).normal(0.0, NOISE_DPS_SQRT_HZ * DEG * math.sqrt(rate), g.shape)
    elif variant == "no magnetometer":
        m = None
    elif variant in LATER:
        keep = t >= t[0] + LATER[variant]
        t, g, a = t[keep], g[keep], a[keep]
        m = None if m is None else m[keep]
    else:
        raise ValueError(f"unknown variant {variant!r}")
    return t, g, a, m, shift


def score_variant(args) -> dict:
    """One walk under one variant, scored against its mocap truth (estimator.scoring). Top level: for the pool."""
    from app.io.reference_file import read_reference_file
    from app.io.tyrex import read_tyrex_android
    from estimator.calibrator import CalibratorConfig, run_calibrator

    from .mocap import MOCAP_TRUTH, TYREX_ROOT, score_states

    name, variant, seed = args
    folder = TYREX_ROOT / "android" / name
    rec = read_tyrex_android(folder)
    ref = read_reference_file(MOCAP_TRUTH, walk=name, input_path=folder)
    t, g, a, m, shift = variant_input(variant, rec.t_s, rec.gyro_rad_s, rec.accel_m_s2, rec.mag_uT,
                                      ref.mean_bias_rad_s(), seed)
    cfg = CalibratorConfig()
    if variant == NOISY_TOLD:  # the calibrator told the part's noise: the Nexus 5's 0.02 and the added 0.05
        cfg = CalibratorConfig(gyro_arw_dps_sqrt_hz=math.hypot(cfg.gyro_arw_dps_sqrt_hz, NOISE_DPS_SQRT_HZ))
    score = score_states(run_calibrator(t, g, a, m, cfg), ref, float(rec.t_s[0]), float(t[0]), shift / DEG)[0]
    return {"name": name, "variant": variant, "score": score}


def robustness_rows(variants=VARIANTS, names=None, jobs: int = 2) -> list[dict]:
    from .mocap import walk_names

    names = list(names) if names else walk_names()
    work = [(n, v, i) for v in variants for i, n in enumerate(names)]
    if jobs <= 1:
        return [score_variant(w) for w in work]
    with ProcessPoolExecutor(jobs) as ex:
        return list(ex.map(score_variant, work))


def table_lines(rows: list[dict]) -> list[str]:
    """Markdown: one line per variant over its walks."""
    from estimator.scoring import summarise_truth_scores

    out = ["| variant | median RMS | worst RMS | walk-axes within 0.10 + 2 unc | later than 60 s | "
           "coverage >= 0.95 | NEES, median | published at the end | false publishes |",
           "|---|---|---|---|---|---|---|---|---|"]

    def row_of(variant: str) -> str:
        return LATER_ROW if variant in LATER else variant

    for v in dict.fromkeys(row_of(r["variant"]) for r in rows):
        sc = [r["score"] for r in rows if row_of(r["variant"]) == v]
        s = summarise_truth_scores(sc)
        late = sum(not (x["axes"][a]["conv_time_s"] <= 60.0) for x in sc for a in "xyz")
        pub = np.mean([[x["axes"][a]["published_end"] for a in "xyz"] for x in sc])
        out.append(f"| {v} | {s['median_rms']:.3f} | {s['worst_rms']:.3f} | {s['axes_pass']}/{s['axes']} | {late} | "
                   f"{s['coverage_ge_095']}/{s['coverage_walks']} | {s['nees_median']:.1f} | {100 * pub:.0f} % | "
                   f"{100 * s['false_publish_share']:.1f} % |")
    return out


def main() -> int:
    lines = table_lines(robustness_rows())
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
