"""gyrocal validate INPUT [--reference START:END]: the bias learned while walking against a static
reference period (the paper's Table III)."""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

import numpy as np

from drivers.errors import GyrocalError
from estimator.scoring import score_estimates

from .cmd_replay import config_from_args, dps_triplet, load_input
from .replay import replay_recording

DEG = math.pi / 180.0


def span(text: str):
    try:
        a, b = (float(v) for v in text.split(":"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected START:END in seconds, got {text!r}") from None
    if not b > a:
        raise argparse.ArgumentTypeError(f"reference END must be after START, got {text!r}")
    return a, b


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("input")
    p.add_argument("--reference", metavar="START:END", type=span,
                   help="reference period in s from the recording's start (default: detect the "
                        "quasi-static period at the end)")
    p.add_argument("--reference-file", metavar="F", help="take the reference from the static "
                   "periods of another recording of the same device")
    p.add_argument("--inject-gyro-bias-dps", metavar="X,Y,Z", type=dps_triplet)
    p.add_argument("--band-dps", type=float, default=0.2, help="convergence band (deg/s)")
    p.add_argument("--json", metavar="OUT.json")
    p.add_argument("--accel-coupling", choices=("tight", "loose"), default="tight")
    p.add_argument("--no-mag", action="store_true")
    p.add_argument("--no-progress", action="store_true")


def reference_from(rec, span_s=None, path=""):
    from estimator.reference import detect_static_periods, final_reference_period, reference_bias

    t0 = float(rec.t_s[0])
    if span_s is not None:
        a, b = t0 + span_s[0], t0 + span_s[1]
        if b > rec.t_s[-1] + 1e-9 or a < t0:
            raise GyrocalError(f"{path}: reference {span_s[0]}:{span_s[1]} s is outside the recording "
                               f"(0:{rec.duration_s:.1f} s)")
        periods = [(a, b)]
    else:
        p = final_reference_period(rec.t_s, rec.gyro_rad_s, rec.accel_m_s2)
        periods = [p] if p is not None else []
    return periods, (lambda a, b: reference_bias(rec.t_s, rec.gyro_rad_s, a, b)), detect_static_periods


def run(args) -> int:
    rec = load_input(args.input)
    inj = np.asarray(args.inject_gyro_bias_dps or (0.0, 0.0, 0.0)) * DEG
    if args.reference_file:
        ref_rec = load_input(args.reference_file)
        from estimator.reference import detect_static_periods, reference_bias

        periods = detect_static_periods(ref_rec.t_s, ref_rec.gyro_rad_s, ref_rec.accel_m_s2)
        if not periods:
            raise GyrocalError(f"{args.reference_file}: no static period found for a reference")
        means = [reference_bias(ref_rec.t_s, ref_rec.gyro_rad_s, a, b)[0] for a, b in periods]
        ref = np.mean(means, axis=0) + inj
        t_end = float(rec.t_s[-1])
        ref_desc = f"static periods of {args.reference_file}"
    else:
        periods, ref_of, _ = reference_from(rec, args.reference, args.input)
        if not periods:
            raise GyrocalError(f"{args.input}: no quasi-static reference period found at the end; "
                               "give one with --reference START:END or --reference-file F")
        a, b = periods[0]
        ref = ref_of(a, b)[0] + inj
        t_end = a
        ref_desc = f"{a - rec.t_s[0]:.1f}-{b - rec.t_s[0]:.1f} s"
    res = replay_recording(rec, inject_gyro_bias_dps=args.inject_gyro_bias_dps,
                           config=config_from_args(args), progress=None if not args.no_progress else False)
    scores = score_estimates(res.t_s, res.bias_rad_s / DEG, ref / DEG, args.band_dps, t_end=t_end)
    print(f"reference: {ref_desc}; scored up to {t_end - rec.t_s[0]:.1f} s; band {args.band_dps} deg/s")
    print(f"{'':22s}{'X':>10s}{'Y':>10s}{'Z':>10s}")
    print(f"{'Reference (deg/s)':22s}" + "".join(f"{v:10.3f}" for v in ref / DEG))
    print(f"{'RMS after conv.':22s}" + "".join(f"{scores[a]['rms_after_conv']:10.3f}" for a in "xyz"))
    print(f"{'Convergence (s)':22s}" + "".join(f"{scores[a]['conv_time_s']:10.1f}" for a in "xyz"))
    print(f"{'RMS last 60 s':22s}" + "".join(f"{scores[a]['rms_last']:10.3f}" for a in "xyz"))
    out = {"reference_dps": (ref / DEG).tolist(), "reference": ref_desc, "scored_until_s": t_end - rec.t_s[0],
           "band_dps": args.band_dps, "axes": scores, "samples_per_s": res.samples_per_s}
    if args.json:
        Path(args.json).write_text(json.dumps(out, indent=2) + "\n")
    return 0
