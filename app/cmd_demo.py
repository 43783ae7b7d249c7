"""gyrocal demo [--port P] [--no-browser]: the whole app on the virtual dev board (emu:bridge), with the
simulator walking a mixed route; prints the view's URL."""

from __future__ import annotations

import argparse


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--port", type=int, default=8080, help="view port (0 = a free one)")
    p.add_argument("--host", default="127.0.0.1", help="view address (default loopback only)")
    p.add_argument("--no-browser", action="store_true", help="do not open a browser")
    p.add_argument("--duration", type=float, metavar="S", help="stop after S seconds (default: Ctrl-C)")
    p.add_argument("--context", default="mixed", help="simulated walk (default mixed)")
    p.add_argument("--seed", type=int, default=1)


def run(args) -> int:
    from .view import run_view_app

    args.device = "emu:bridge"
    args.estimates = None
    args.record = None
    args.inject_gyro_bias_dps = None
    args.no_prior = True
    return run_view_app(args)
