"""The 20 real Tyrex walks against their motion-capture bias (``mocap-truth.json``).

Per walk: gyrocal (``CalibratorConfig()``, from zero bias), Android's stored estimate (columns 5-7 of
``gyroscope.txt``), VQF with biasClip 8 and Fusion's Bias with its stillness threshold raised to
8 deg/s (``app/baselines.py``), each scored on gyrocal's epochs with ``estimator.scoring``:
RMS of estimate - truth over the walk's last 60 s per axis, passing when RMS <= 0.10 + 2 unc (unc =
the truth's 1 sigma); for gyrocal also the convergence time from the walk's start (|error| < 0.2 deg/s
from then on), the 3-sigma coverage (epochs after 20 s with |error| <= 3 sqrt(sigma^2 + unc^2) on all
three axes), the axes published at the end and the false publishes (published bias > 0.2 deg/s and
> 3 unc off).

    python -m benchmarks.mocap [--jobs 2] [--walk NAME ...] [--json OUT.json]
"""

from __future__ import annotations

import argparse
import json
import math
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

DEG = math.pi / 180.0
TYREX_ROOT = Path(__file__).resolve().parents[2] / "shared" / "data" / "real" / "tyrex-attitude-smartphones"
MOCAP_TRUTH = TYREX_ROOT / "mocap-truth.json"
METHODS = ("gyrocal", "android", "vqf_clip8", "fusion_thr8")
LABELS = {"gyrocal": "gyrocal", "android": "Android stored", "vqf_clip8": "VQF clip 8",
          "fusion_thr8": "Fusion thr 8"}
_BASELINE_OF = {"vqf_clip8": "vqf_clip8", "fusion_thr8": "imufusion_thr8"}


def walk_names(truth_path: Path = MOCAP_TRUTH) -> list[str]:
    return sorted(json.loads(Path(truth_path).read_text(encoding="utf-8"))["walks"])


def score_states(states, ref, t_input0: float, t_start: float, shift_dps=(0.0, 0.0, 0.0)):
    """gyrocal's calibrator states against the ``BiasReference`` ``ref`` of a recording starting at
    ``t_input0`` (its truth moved by ``shift_dps``): (score_against_truth result, epoch times, truth,
    truth sigma), all in deg/s."""
    from estimator.scoring import reference_on, score_against_truth

    t = np.array([s.t_s for s in states])
    b = np.array([s.gyro_bias_rad_s for s in states]) / DEG
    sg = np.array([s.gyro_bias_sigma_rad_s for s in states]) / DEG
    pub = np.array([s.published for s in states], bool)
    pb = np.array([s.published_bias_rad_s for s in states]) / DEG
    rb, rs = reference_on(t, ref.bias_rad_s / DEG, ref.sigma_rad_s / DEG, ref.times_on_input(t_input0))
    rb = rb + np.asarray(shift_dps, float)
    score = score_against_truth(t, b, rb, rs, sigma=sg, published=pub, published_bias=pb, t_start=t_start)
    return score, t, rb, rs


def score_walk(name: str, truth_path: str | None = None, baselines: bool = True) -> dict:
    """Every method on one walk, scored against its mocap truth (deg/s). Top level: for the pool."""
    from app.baselines import BASELINES, baseline_available, hold_onto
    from app.io.reference_file import read_reference_file
    from app.io.tyrex import read_tyrex_android
    from estimator.calibrator import CalibratorConfig, run_calibrator
    from estimator.scoring import score_against_truth

    folder = TYREX_ROOT / "android" / name
    rec = read_tyrex_android(folder)
    ref = read_reference_file(truth_path or MOCAP_TRUTH, walk=name, input_path=folder)
    t0 = float(rec.t_s[0])
    c0 = time.perf_counter()
    states = run_calibrator(rec.t_s, rec.gyro_rad_s, rec.accel_m_s2, rec.mag_uT, CalibratorConfig())
    elapsed = time.perf_counter() - c0
    gyrocal, t, rb, rs = score_states(states, ref, t0, t0)
    scores = {"gyrocal": gyrocal}
    android = rec.meta.get("android_bias_rad_s")
    if android is not None:
        scores["android"] = score_against_truth(t, hold_onto(t, rec.t_s, android) / DEG, rb, rs, t_start=t0)
    if baselines:
        by_name = {bl.name: bl for bl in BASELINES}
        for key, bname in _BASELINE_OF.items():
            bl = by_name[bname]
            if not baseline_available(bl)[0]:
                continue
            tb, est = bl.func(rec.t_s, rec.gyro_rad_s, rec.accel_m_s2, rec.mag_uT)
            scores[key] = score_against_truth(t, hold_onto(t, tb, est) / DEG, rb, rs, t_start=t0)
    return {"name": name, "quality": ref.quality, "truth_dps": (ref.bias_rad_s / DEG).tolist(),
            "unc_dps": (ref.sigma_rad_s / DEG).tolist(), "reference": ref.source, "scores": scores,
            "samples_per_s": len(rec.t_s) / elapsed}


def mocap_rows(names=None, jobs: int = 2, baselines: bool = True) -> list[dict]:
    """``score_walk`` over the walks (default: all 20), ``jobs`` processes."""
    names = list(names) if names else walk_names()
    if jobs <= 1 or len(names) == 1:
        return [score_walk(n, None, baselines) for n in names]
    with ProcessPoolExecutor(max_workers=min(jobs, len(names))) as ex:
        return list(ex.map(score_walk, names, [None] * len(names), [baselines] * len(names)))


def summary(rows: list[dict]) -> dict[str, dict]:
    """{method: estimator.scoring.summarise_truth_scores over the walks} for the methods scored."""
    from estimator.scoring import summarise_truth_scores

    out = {}
    for m in METHODS:
        sc = [r["scores"][m] for r in rows if m in r["scores"]]
        if sc:
            out[m] = summarise_truth_scores(sc)
    return out


def _trip(v, spec=".3f", sep="/") -> str:
    return sep.join("-" if v[i] is None or not np.isfinite(v[i]) else format(v[i], spec) for i in range(3))


def _rms(s) -> list[float]:
    return [s["axes"][a]["rms_last"] for a in "xyz"]


def _short(name: str) -> str:
    return name.replace("_Nexus5_", " ").replace("_", " ")


def table_lines(rows: list[dict]) -> tuple[list[str], list[str]]:
    """(printed lines, README Markdown lines) of the table and its summary."""
    present = [m for m in METHODS if any(m in r["scores"] for r in rows)]
    summ = summary(rows)
    txt = [f"{'walk':28s} {'q':4s} {'truth unc x/y/z':>17s} | " + " | ".join(f"{LABELS[m]:>17s}" for m in present)
           + " | pass | conv x/y/z (s)   | cov  | NEES | pub"]
    md = ["**Real Tyrex Nexus 5 walks against motion capture** (20 walks, 3 walkers, 5 ways of carrying, "
          "5 with magnetic disturbances; raw gyro with a ~4 deg/s z bias; every method from zero bias, "
          "gyrocal with `CalibratorConfig()`). Truth: each walk's in-walk bias from the benchmark's motion "
          "capture (`mocap-truth.json`, +- = its 1 sigma; q = its quality: good < 0.04, fair < 0.1, poor). "
          "RMS of estimate - truth over the walk's last 60 s, x/y/z deg/s; an axis passes when RMS <= "
          "0.10 + 2 unc. Android = the phone's stored estimate (learnt before the walk); VQF with biasClip "
          "8 deg/s and relaxed rest thresholds; Fusion's Bias with its stillness threshold at 8 deg/s (it "
          "finds no still period in these walks, so it stays at zero). gyrocal only: convergence from the "
          "walk's start (|error| < 0.2 deg/s from then on; - = outside at the end), coverage = share of "
          "epochs after 20 s with |error| <= 3 sqrt(sigma^2 + unc^2) on all axes, NEES = mean over the same "
          "epochs of the sum over the axes of error^2 / (sigma^2 + unc^2) (3 = a consistent sigma, below = "
          "cautious), axes published at the end (P) and epochs with a false publish (published bias > 0.2 "
          "deg/s and > 3 unc off).", "",
          "| walk | q | truth x / y / z (deg/s) | " + " | ".join(f"{LABELS[m]} x/y/z" for m in present)
          + " | gyrocal pass | conv x/y/z (s) | coverage | NEES | published | false publish |",
          "|---" * (len(present) + 9) + "|"]
    for r in rows:
        g = r["scores"]["gyrocal"]
        ok = [g["axes"][a]["pass"] for a in "xyz"]
        mark = "".join("." if o else "!" for o in ok)
        conv = [g["axes"][a]["conv_time_s"] for a in "xyz"]
        pub = "".join(a.upper() if g["axes"][a]["published_end"] else "-" for a in "xyz")
        cells_t = [(_trip(_rms(r["scores"][m])) if m in r["scores"] else "-") for m in present]
        truth = " / ".join(f"{r['truth_dps'][i]:+.3f}+-{r['unc_dps'][i]:.3f}" for i in range(3))
        txt.append(f"{_short(r['name']):28s} {str(r['quality'] or '-'):4s} "
                   f"{_trip(r['unc_dps'], '.3f'):>17s} | " + " | ".join(f"{c:>17s}" for c in cells_t)
                   + f" | {mark:4s} | {_trip(conv, '5.1f'):16s} | {g['coverage']:.2f} | {g['nees']:4.1f} | {pub} "
                   f"{g['false_publish_epochs']}")
        md.append(f"| {_short(r['name'])} | {r['quality'] or '-'} | {truth} | " + " | ".join(cells_t)
                  + f" | {sum(ok)}/3 | {_trip(conv, '.1f')} | {g['coverage']:.2f} | {g['nees']:.1f} | {pub} | "
                  f"{g['false_publish_epochs']}/{g['n_epochs']} |")
    md.append("")
    md += ["| method | median RMS | mean RMS | worst RMS | walk-axes within 0.10 + 2 unc |",
           "|---|---|---|---|---|"]
    for m in present:
        s = summ[m]
        md.append(f"| {LABELS[m]} | {s['median_rms']:.3f} | {s['mean_rms']:.3f} | {s['worst_rms']:.3f} | "
                  f"{s['axes_pass']}/{s['axes']} |")
        txt.append(f"{LABELS[m]:16s} median {s['median_rms']:.3f} mean {s['mean_rms']:.3f} worst "
                   f"{s['worst_rms']:.3f} deg/s; {s['axes_pass']}/{s['axes']} walk-axes within 0.10+2unc")
    g = summ["gyrocal"]
    line = (f"gyrocal: {g['axes_pass']}/{g['axes']} walk-axes within 0.10 + 2 unc (median RMS "
            f"{g['median_rms']:.3f}, mean {g['mean_rms']:.3f}, worst {g['worst_rms']:.3f} deg/s); "
            f"false publishes in {100 * g['false_publish_share']:.1f} % of the epochs; "
            f"{g['coverage_ge_095']}/{g['coverage_walks']} walks with coverage >= 0.95; NEES per walk "
            f"median {g['nees_median']:.1f} ({g['nees_range'][0]:.1f}-{g['nees_range'][1]:.1f}; 3 = consistent).")
    txt.append(line)
    md += ["", line, ""]
    return txt, md


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m benchmarks.mocap", description=__doc__.splitlines()[0])
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--walk", action="append", help="only this walk (repeat)")
    ap.add_argument("--json", metavar="OUT.json")
    ap.add_argument("--markdown", action="store_true", help="print the README Markdown too")
    args = ap.parse_args(argv)
    rows = mocap_rows(args.walk, jobs=args.jobs)
    txt, md = table_lines(rows)
    print("\n".join(txt))
    if args.markdown:
        print("\n" + "\n".join(md))
    if args.json:
        from app.report import jsonable

        Path(args.json).write_text(json.dumps(jsonable({"rows": rows, "summary": summary(rows)}), indent=2) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
