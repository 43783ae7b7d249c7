"""gyrocal live --device URI [--duration S] [--headless] [--estimates OUT.csv] [--record OUT.mcap] ...

Headless: source -> calibrator -> estimates CSV (and recording), then a summary. Otherwise the same
pipeline plus the viser bench view (``app.view``) on 127.0.0.1.
"""

from __future__ import annotations

import argparse

from ..session import StopFlag, build_pipeline, summary_lines
from .args import add_device_arguments, dps_triplet


def add_arguments(p: argparse.ArgumentParser) -> None:
    add_device_arguments(p)
    p.add_argument("--headless", action="store_true", help="no view: print a summary at the end")
    p.add_argument("--estimates", metavar="OUT.csv", help="write the bias estimates (rad/s) per epoch")
    p.add_argument("--record", metavar="OUT.mcap", help="record to this MCAP file")
    p.add_argument("--notes", default="", help="free text stored in the recording's metadata")
    p.add_argument("--inject-gyro-bias-dps", metavar="X,Y,Z", type=dps_triplet,
                   help="add this bias (deg/s) to the gyro given to the calibrator")
    p.add_argument("--port", type=int, default=8080, help="view port (0 = a free one)")
    p.add_argument("--host", default="127.0.0.1", help="view address (default loopback only)")
    p.add_argument("--no-browser", action="store_true", help="do not open a browser")
    p.add_argument("--no-prior", action="store_true", help="do not start from this device's saved calibration")


def run_headless(args) -> int:
    pipe, rec, est, _ = build_pipeline(args, record_path=args.record)
    stop = StopFlag()
    pipe.start()
    print(f"live: {pipe.source.info.uri} ({pipe.source.info.chip}) running"
          + (f", recording to {rec.path}" if rec else ""), flush=True)
    pipe.run_for(args.duration, stop)
    for line in summary_lines(pipe):
        print(line)
    if est is not None:
        print(f"estimates: {est.rows} rows -> {args.estimates}")
    if rec is not None:
        if rec.error is not None:
            raise rec.error
        print(f"recording: {rec.samples_written} samples -> {rec.path}")
    return 0


def run(args) -> int:
    if args.headless:
        return run_headless(args)
    from ..view import run_view_app

    return run_view_app(args)
