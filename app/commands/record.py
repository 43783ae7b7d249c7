"""gyrocal record --device URI [--out F.mcap] [--duration S]: record headless to MCAP."""

from __future__ import annotations

import argparse

from ..session import StopFlag, build_pipeline, summary_lines
from .args import add_device_arguments


def add_arguments(p: argparse.ArgumentParser) -> None:
    add_device_arguments(p)
    p.add_argument("--out", metavar="F.mcap",
                   help="output file (default recordings/<date>_<device>_<context>.mcap)")
    p.add_argument("--notes", default="", help="free text stored in the recording's metadata")


def run(args) -> int:
    from ..recorder import default_recording_path

    args.inject_gyro_bias_dps = None
    args.estimates = None
    out = args.out or default_recording_path(args.device.replace(":", "-"), args.context)
    pipe, rec, _, _ = build_pipeline(args, record_path=out)
    stop = StopFlag()
    pipe.start()
    print(f"record: {pipe.source.info.uri} -> {rec.path}", flush=True)
    pipe.run_for(args.duration, stop)
    for line in summary_lines(pipe):
        print(line)
    if rec.error is not None:
        raise rec.error
    print(f"recording: {rec.samples_written} samples, {rec.states_written} states -> {rec.path}")
    return 0
