"""gyrocal compare INPUT [--reference START:END | --reference-file F] [--json OUT.json]

gyrocal and the other calibrators (app/baselines.py: x-io Fusion's Bias, VQF, Android-style stillness
averaging; for Tyrex Android recordings also Android's own estimate) on the same recording, scored
the same way against the same reference (the paper's Table III figures, per method and axis).

Every method is scored on gyrocal's epoch times (the estimate in force at each epoch), over the same
span as ``validate`` (up to the reference period when it is in the recording, else to the end).
Against a ground-truth file (``--reference-file mocap-truth.json``, a small JSON or a bias CSV) each
axis also carries the truth's +-, the pass mark RMS <= 0.10 + 2 unc and, for gyrocal, the coverage.
"""

from __future__ import annotations

import json
import math
from dataclasses import replace
from pathlib import Path

import numpy as np

from drivers.errors import GyrocalError
from estimator.scoring import score_estimates

from ..baselines import BASELINES, baseline_available, hold_onto
from ..replay import replay_recording
from ..report import jsonable
from .args import add_calibrator_arguments, add_reference_arguments, config_from_args, dps_triplet
from .inputs import load_input, resolve_reference

__all__ = ["compare_recording", "run_methods", "missing_methods", "format_table", "EXTRA_HINT"]

DEG = math.pi / 180.0
EXTRA_HINT = "pip install gyrocal[compare]"


def missing_methods() -> dict[str, str]:
    """{method name: why it cannot run} for the baselines whose package does not import."""
    out = {}
    for b in BASELINES:
        ok, why = baseline_available(b)
        if not ok:
            out[b.name] = f"needs {b.package} ({why})"
    return out


def run_methods(rec, *, config=None, methods=None, keep=None) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """{method: (t_s, bias_rad_s (N, 3))} for gyrocal, every available baseline and, when the
    recording carries it, Android's own estimate. ``methods`` restricts the set by name; a ``keep``
    dict receives gyrocal's whole ReplayResult under "gyrocal"."""
    want = (lambda name: methods is None or name in methods)
    out: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    if want("gyrocal"):
        res = replay_recording(rec, config=config, progress=False)
        if res.t_s.size == 0:
            raise GyrocalError(f"{rec.path}: too short to calibrate")
        out["gyrocal"] = (res.t_s, res.bias_rad_s)
        if keep is not None:
            keep["gyrocal"] = res
    mag = rec.mag_uT
    for b in BASELINES:
        if not want(b.name) or not baseline_available(b)[0]:
            continue
        out[b.name] = b.func(rec.t_s, rec.gyro_rad_s, rec.accel_m_s2, mag)
    android = rec.meta.get("android_bias_rad_s")
    if android is None and rec.meta.get("android_bias_mean_rad_s") is not None:
        android = np.broadcast_to(np.asarray(rec.meta["android_bias_mean_rad_s"], float), (len(rec), 3))
    if android is not None and want("android"):
        out["android"] = (rec.t_s, np.asarray(android, float).reshape(-1, 3))
    return out


def compare_recording(rec, reference_rad_s, t_end=None, *, band_dps: float = 0.2, config=None,
                      methods=None, truth=None, inject_dps=None) -> dict:
    """``{method: {"x"|"y"|"z": {"conv_time_s", "rms_after_conv_deg_s", "final_err_deg_s",
    "rms_last_deg_s"}}}`` against ``reference_rad_s`` (3,), scored up to ``t_end`` (input time base;
    None = the end). Pure: no printing, no files. NaN conv/RMS after convergence = never converged
    into the ``band_dps`` band (and stayed there).

    With ``truth`` (an ``app.io.reference_file.BiasReference``, plus ``inject_dps`` added to it) the
    reference is the truth on the epochs, and each axis also has "truth_unc_deg_s", "pass" (RMS last
    60 s <= 0.10 + 2 unc), "coverage" and "coverage_all_axes" (gyrocal's; None for the others)."""
    ref_dps = np.asarray(reference_rad_s, float).reshape(3) / DEG
    kept: dict = {}
    series = run_methods(rec, config=config, methods=methods, keep=kept)
    t_epochs = series["gyrocal"][0] if "gyrocal" in series else np.arange(rec.t_s[0], rec.t_s[-1], 0.1)
    if truth is not None:
        from ..truth import score_result, truth_on_epochs
        from estimator.scoring import score_against_truth

        rb, rs = truth_on_epochs(truth, t_epochs, float(rec.t_s[0]), inject_dps)
    out = {}
    for name, (t, b) in series.items():
        est = hold_onto(t_epochs, t, b) / DEG
        sc = score_estimates(t_epochs, est, ref_dps if truth is None else rb, band_dps, t_end=t_end)
        out[name] = {ax: {"conv_time_s": s["conv_time_s"], "rms_after_conv_deg_s": s["rms_after_conv"],
                          "final_err_deg_s": s["final_err"], "rms_last_deg_s": s["rms_last"]}
                     for ax, s in sc.items()}
        if truth is not None:
            tr = (score_result(kept["gyrocal"], truth, float(rec.t_s[0]), inject_dps) if name == "gyrocal"
                  else score_against_truth(t_epochs, est, rb, rs, t_start=float(rec.t_s[0])))
            for ax in "xyz":
                out[name][ax].update(truth_unc_deg_s=tr["axes"][ax]["unc"], coverage=tr["axes"][ax]["coverage"],
                                     coverage_all_axes=tr["coverage"], **{"pass": tr["axes"][ax]["pass"]})
    return out


def limit_notes(reference_rad_s) -> dict[str, str]:
    """{method: note} for the methods whose limit is below the reference bias on some axis."""
    ref = np.abs(np.asarray(reference_rad_s, float)) / DEG
    notes = {}
    for b in BASELINES:
        if b.limit_dps is not None and np.any(ref > b.limit_dps):
            ax = "xyz"[int(np.argmax(ref))]
            notes[b.name] = (f"|bias {ax}| = {ref.max():.2f} deg/s exceeds its {b.limit_dps:g} deg/s limit "
                             f"({b.note})")
    return notes


def _f(v: float, fmt: str) -> str:
    return "-" if v is None or not np.isfinite(v) else format(v, fmt)


def format_table(result: dict, notes: dict[str, str] | None = None) -> list[str]:
    """The comparison as text lines: per method and axis conv time, RMS after conv, final error."""
    notes = notes or {}
    head = (f"{'method':16s}| {'conv x':>7s}{'conv y':>7s}{'conv z':>7s} | {'rms x':>7s}{'rms y':>7s}"
            f"{'rms z':>7s} | {'fin x':>7s}{'fin y':>7s}{'fin z':>7s} | {'last60 x':>8s}{'y':>7s}{'z':>7s}")
    lines = [head, "-" * len(head)]
    for name, axes in result.items():
        mark = " !" if name in notes else ""
        row = f"{(name + mark):16s}| "
        row += "".join(f"{_f(axes[a]['conv_time_s'], '.1f'):>7s}" for a in "xyz") + " | "
        row += "".join(f"{_f(axes[a]['rms_after_conv_deg_s'], '.3f'):>7s}" for a in "xyz") + " | "
        row += "".join(f"{_f(axes[a]['final_err_deg_s'], '+.3f'):>7s}" for a in "xyz") + " | "
        row += "".join(f"{_f(axes[a]['rms_last_deg_s'], '.3f'):>{8 if a == 'x' else 7}s}" for a in "xyz")
        lines.append(row)
    return lines


def add_arguments(p) -> None:
    p.add_argument("input", help="a recording (any format validate reads)")
    add_reference_arguments(p)
    p.add_argument("--json", metavar="OUT.json", help="write the figures as JSON")
    p.add_argument("--band-dps", type=float, default=0.2, help="convergence band (deg/s)")
    p.add_argument("--inject-gyro-bias-dps", metavar="X,Y,Z", type=dps_triplet,
                   help="add this bias (deg/s) to the raw gyro of every method (and to the reference)")
    add_calibrator_arguments(p, no_mag_help="gyrocal ignores the magnetometer")
    p.add_argument("--no-progress", action="store_true", help="(accepted for symmetry; compare shows none)")


def run(args) -> int:
    rec = load_input(args.input)
    if args.reference and args.reference_file:
        raise GyrocalError("give either --reference or --reference-file, not both")
    from ..truth import split_reference_files

    truth_src, static_files = split_reference_files(args.reference_file, args.reference_walk)
    truth = truth_src.select(args.reference_walk, args.input) if truth_src is not None else None
    ref, t_end, ref_desc, _ = resolve_reference(rec, args.input, args.reference, static_files,
                                                args.inject_gyro_bias_dps, truth=truth)
    dropped_android = False
    if args.inject_gyro_bias_dps:
        inj = np.asarray(args.inject_gyro_bias_dps, float) * DEG
        meta = {k: v for k, v in rec.meta.items() if not k.startswith("android_bias")}
        dropped_android = len(meta) != len(rec.meta)
        rec = replace(rec, gyro_rad_s=rec.gyro_rad_s + inj, meta=meta)
    missing = missing_methods()
    result = compare_recording(rec, ref, t_end, band_dps=args.band_dps, config=config_from_args(args),
                               truth=truth, inject_dps=args.inject_gyro_bias_dps)
    notes = limit_notes(ref)
    print(f"reference: {ref_desc} = [" + ", ".join(f"{v:+.3f}" for v in ref / DEG) + "] deg/s; scored up to "
          f"{t_end - rec.t_s[0]:.1f} s; band {args.band_dps} deg/s; conv in s, RMS and errors in deg/s")
    for line in format_table(result, notes):
        print(line)
    if truth is not None:
        g = result.get("gyrocal")
        print("truth +- (1 sigma): " + " / ".join(f"{v:.3f}" for v in truth.mean_sigma_rad_s() / DEG)
              + " deg/s; RMS last 60 s within 0.10 + 2 unc: "
              + "; ".join(f"{m} {''.join('.' if r[a]['pass'] else '!' for a in 'xyz')}" for m, r in result.items())
              + (f"; gyrocal coverage {g['x']['coverage_all_axes']:.2f}" if g and g["x"]["coverage_all_axes"]
                 is not None else ""))
    for name, note in notes.items():
        print(f"! {name}: {note}")
    if dropped_android:
        print("android: left out (its estimate does not contain the injected bias)")
    if missing:
        print("missing methods: " + "; ".join(f"{k} {v}" for k, v in missing.items()))
        print(f"add them with: {EXTRA_HINT}")
    if args.json:
        try:
            Path(args.json).write_text(json.dumps(jsonable(result), indent=2) + "\n")
        except OSError as err:
            raise GyrocalError(f"{args.json}: cannot write ({err.strerror or err})") from None
    return 0
