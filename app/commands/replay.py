"""gyrocal replay INPUT [--estimates OUT.csv] [--inject-gyro-bias-dps X,Y,Z] [--report OUT.json]
gyrocal replay INPUT --view [--speed 1|4|max] [--port P] [--no-browser]: the bench view driven by the
recording, paced by its timestamps, with pause and seek (``app.replay_view``)."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from drivers.errors import GyrocalError

from ..estimates import write_estimates_csv
from ..replay import replay_recording, replay_summary
from .args import add_calibrator_arguments, config_from_args, dps_triplet
from .inputs import load_input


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
        from ..replay_view import run_replay_view

        return run_replay_view(args, rec, config_from_args(args))
    res = replay_recording(rec, inject_gyro_bias_dps=args.inject_gyro_bias_dps,
                           config=config_from_args(args), progress=None if not args.no_progress else False)
    if res.t_s.size == 0:
        raise GyrocalError(f"{args.input}: too short to calibrate")
    s = replay_summary(res)
    print_summary(s)
    if args.estimates:
        write_estimates_csv(args.estimates, res)
    if args.report:
        Path(args.report).write_text(json.dumps(s, indent=2) + "\n")
    return 0
