"""gyrocal replay INPUT [--estimates OUT.csv] [--inject-gyro-bias-dps X,Y,Z] [--report OUT.json]
gyrocal replay INPUT --view [--speed 1|4|max] [--port P] [--no-browser]: the bench view driven by the
recording, paced by its timestamps, with pause and seek (``app.replay_view``)."""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path


from drivers.errors import GyrocalError

from .replay import parse_dps_triplet, replay_recording, write_estimates_csv

DEG = math.pi / 180.0


def dps_triplet(text: str):
    try:
        return parse_dps_triplet(text)
    except ValueError as err:
        raise argparse.ArgumentTypeError(str(err)) from None


def latitude_deg(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected degrees, got {text!r}") from None
    if not -90.0 <= v <= 90.0:
        raise argparse.ArgumentTypeError(f"latitude must be within -90..90 deg, got {text}")
    return v


def add_latitude_argument(p: argparse.ArgumentParser) -> None:
    p.add_argument("--latitude", type=latitude_deg, default=45.0, metavar="DEG",
                   help="where the walk was made (gravity, earth rate, and the magnetometer's dip prior "
                        "for a device held flat: set it in the southern hemisphere), default 45")


def add_calibrator_arguments(p: argparse.ArgumentParser, no_mag_help: str = "ignore the magnetometer") -> None:
    """The calibrator's options, the same on replay, validate and compare (read by ``config_from_args``).
    The --gyro-scale choices are ``estimator.calibrator.SCALE_MODES``, written out here so that parsing
    the command line does not import numpy (a test checks the two agree)."""
    p.add_argument("--accel-coupling", choices=("tight", "loose"), default="tight")
    p.add_argument("--gyro-scale", choices=("off", "consider", "learn"), default="consider",
                   help="gyro scale factors: not modelled, carried in the uncertainty (default), or estimated")
    p.add_argument("--no-mag", action="store_true", help=no_mag_help)
    add_latitude_argument(p)


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("input", help="gyrocal CSV, gyrocal MCAP recording, or a supported published format")
    p.add_argument("--estimates", metavar="OUT.csv", help="write the bias estimates (rad/s) per epoch")
    p.add_argument("--inject-gyro-bias-dps", metavar="X,Y,Z", type=dps_triplet,
                   help="add this bias (deg/s) to the raw gyro before calibrating")
    p.add_argument("--report", metavar="OUT.json", help="write a JSON summary")
    add_calibrator_arguments(p)
    p.add_argument("--no-progress", action="store_true")
    p.add_argument("--view", action="store_true",
                   help="show the replay in the bench view (paced by the timestamps; pause and seek there)")
    p.add_argument("--speed", choices=("1", "4", "max"), default="1",
                   help="--view: x real time, or max (as fast as the calibrator runs)")
    p.add_argument("--port", type=int, default=8080, help="--view: view port (0 = a free one)")
    p.add_argument("--no-browser", action="store_true", help="--view: do not open a browser")


def load_input(path: str):
    from .io import load_recording

    if str(path).lower().endswith(".mcap"):
        try:
            from .recorder import read_recording_mcap
        except ImportError as err:  # pragma: no cover - recorder not installed
            raise GyrocalError(f"{path}: MCAP support unavailable ({err})") from err
        return read_recording_mcap(path)
    return load_recording(path)


def config_from_args(args):
    from estimator.calibrator import CalibratorConfig

    return CalibratorConfig(accel_coupling=args.accel_coupling, use_mag=not args.no_mag,
                            gyro_scale=getattr(args, "gyro_scale", "consider"),
                            latitude_deg=float(getattr(args, "latitude", 45.0)))


def summary(res) -> dict:
    last = res.last_state
    return {
        "samples": res.samples,
        "duration_s": float(res.t_s[-1] - res.t_s[0]) if res.t_s.size else 0.0,
        "samples_per_s": res.samples_per_s,
        "injected_gyro_bias_dps": list(res.injected_dps),
        "final_gyro_bias_dps": (res.bias_rad_s[-1] / DEG).tolist(),
        "final_sigma_dps": (res.sigma_rad_s[-1] / DEG).tolist(),
        "published": res.published[-1].tolist(),
        "published_gyro_bias_dps": (res.published_bias_rad_s[-1] / DEG).tolist(),
        "gyro_scale": res.scale[-1].tolist(),
        "mag_calibrated": bool(res.mag_calibrated[-1]),
        "mag_hard_iron_uT": list(last.mag_hard_iron_uT) if last and last.mag_hard_iron_uT else None,
        "motion_fraction": {m: res.motion.count(m) / len(res.motion) for m in sorted(set(res.motion))},
        "updates_accepted": dict(res.accepted),
        "updates_rejected": dict(res.rejected),
        "reject_reasons": dict(res.reject_reasons),
    }


def print_summary(s: dict) -> None:
    b, sg = s["final_gyro_bias_dps"], s["final_sigma_dps"]
    pub = s["published"]
    print(f"{s['samples']} samples, {s['duration_s']:.1f} s, {s['samples_per_s']:.0f} samples/s")
    print("axis   bias (deg/s)   sigma (deg/s)   status")
    for i, ax in enumerate("xyz"):
        status = "calibrated" if pub[i] else "not yet calibrated"
        print(f"  {ax}   {b[i] - s['injected_gyro_bias_dps'][i]:+10.4f}   {sg[i]:10.4f}      {status}")
    if any(s["injected_gyro_bias_dps"]):
        print("(bias shown without the injected part)")


def run(args) -> int:
    rec = load_input(args.input)
    if getattr(args, "view", False):
        from .replay_view import run_replay_view

        return run_replay_view(args, rec, config_from_args(args))
    res = replay_recording(rec, inject_gyro_bias_dps=args.inject_gyro_bias_dps,
                           config=config_from_args(args), progress=None if not args.no_progress else False)
    if res.t_s.size == 0:
        raise GyrocalError(f"{args.input}: too short to calibrate")
    s = summary(res)
    print_summary(s)
    if args.estimates:
        write_estimates_csv(args.estimates, res)
    if args.report:
        Path(args.report).write_text(json.dumps(s, indent=2) + "\n")
    return 0
