"""gyrocal recover IN.mcap [OUT.mcap]: rewrite a crashed (truncated) recording with its index."""

from __future__ import annotations

import argparse
from pathlib import Path


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("input", help="a gyrocal MCAP recording, possibly cut by a crash")
    p.add_argument("output", nargs="?", help="default: IN.recovered.mcap")


def run(args) -> int:
    from ..recorder import read_recording_mcap, recover_mcap

    src = Path(args.input)
    dst = Path(args.output) if args.output else src.with_suffix(".recovered.mcap")
    counts = recover_mcap(src, dst)
    rec = read_recording_mcap(dst)
    cut = f" (input {counts['truncated']})" if counts["truncated"] else ""
    print(f"recover: {counts['messages']} messages, {len(rec)} samples, {rec.duration_s:.2f} s -> {dst}{cut}")
    return 0
