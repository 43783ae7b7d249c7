"""Command-line pieces several commands share: argument types, option groups, and the calibrator
configuration the options give."""

from __future__ import annotations

import argparse

from ..replay import parse_dps_triplet

__all__ = ["dps_triplet", "latitude_deg", "noise_density", "span", "add_latitude_argument", "add_gyro_noise_argument",
           "add_calibrator_arguments",
           "add_device_arguments", "config_from_args"]


def dps_triplet(text: str):
    """``X,Y,Z`` in deg/s -> (x, y, z) floats."""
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


def span(text: str):
    """``START:END`` in seconds -> (start, end), END after START."""
    try:
        a, b = (float(v) for v in text.split(":"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected START:END in seconds, got {text!r}") from None
    if not b > a:
        raise argparse.ArgumentTypeError(f"reference END must be after START, got {text!r}")
    return a, b


def noise_density(text: str) -> float:
    """A gyro noise density in deg/s/sqrt(Hz): a positive number."""
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected deg/s/sqrt(Hz), got {text!r}") from None
    if not 0.0 < v < 10.0:
        raise argparse.ArgumentTypeError(f"gyro noise must be within 0..10 deg/s/sqrt(Hz), got {text}")
    return v


def add_gyro_noise_argument(p: argparse.ArgumentParser) -> None:
    p.add_argument("--gyro-noise", type=noise_density, default=None, metavar="DPS_SQRT_HZ",
                   help="the gyro's white noise density, deg/s/sqrt(Hz) (its datasheet's, plus margin): "
                        "the bias sigma is only as honest as this figure; default 0.02, a phone-grade part")


def add_latitude_argument(p: argparse.ArgumentParser) -> None:
    p.add_argument("--latitude", type=latitude_deg, default=45.0, metavar="DEG",
                   help="where the walk was made (gravity, earth rate, and the magnetometer's dip prior "
                        "for a device held flat: set it in the southern hemisphere), default 45")


DEFAULT_GYRO_SCALE = "learn"  # CalibratorConfig's default (a test checks the two agree)


def add_calibrator_arguments(p: argparse.ArgumentParser, no_mag_help: str = "ignore the magnetometer") -> None:
    """The calibrator's options, the same on replay, validate and compare (read by ``config_from_args``).
    The --gyro-scale choices are ``estimator.calibrator.SCALE_MODES``, written out here so that parsing
    the command line does not import numpy (a test checks the two agree)."""
    p.add_argument("--accel-coupling", choices=("tight", "loose"), default="tight")
    p.add_argument("--gyro-scale", choices=("off", "consider", "learn"), default=DEFAULT_GYRO_SCALE,
                   help="gyro scale factors (2 %% prior): not modelled, carried in the uncertainty, or carried "
                        "and then estimated once the biases settle (default)")
    p.add_argument("--no-mag", action="store_true", help=no_mag_help)
    add_gyro_noise_argument(p)
    add_latitude_argument(p)


def add_reference_arguments(p: argparse.ArgumentParser) -> None:
    """Where the reference bias comes from, the same on validate and compare (read by
    ``inputs.resolve_reference`` and ``inputs.reference_from_files``)."""
    p.add_argument("--reference", metavar="START:END", type=span,
                   help="reference period in s from the recording's start (default: detect the "
                        "quasi-static period at the end)")
    p.add_argument("--reference-file", metavar="F", action="append",
                   help="a ground truth (mocap-truth.json, a JSON {bias_deg_s, sigma_deg_s} or a CSV "
                        "t,bias_x,bias_y,bias_z[,sigma_x,...] in rad/s), or static recording(s) of the same "
                        "device whose static periods give the reference (repeat to average several)")
    p.add_argument("--reference-walk", metavar="NAME",
                   help="the walk of a mocap-truth.json (default: the input folder's name)")


def add_device_arguments(p: argparse.ArgumentParser) -> None:
    """The device options of live and record (read by ``app.session.build_pipeline``)."""
    p.add_argument("--device", required=True, metavar="URI",
                   help="serial:PORT[?...], i2c:BUS:CHIP[+MAG][@ADDR], hid:NAME|VID:PID or emu:NAME")
    p.add_argument("--duration", type=float, metavar="S", help="stop after S seconds (default: until Ctrl-C)")
    p.add_argument("--context", default="mixed",
                   help="emulators: the simulated walk (hold, ear, dangling, pocket, backpack, mixed, bench); "
                        "also the recording's context label")
    p.add_argument("--seed", type=int, default=1, help="emulators: simulator seed")
    add_gyro_noise_argument(p)
    add_latitude_argument(p)


def config_from_args(args):
    """The ``CalibratorConfig`` of ``add_calibrator_arguments``' options."""
    from estimator.calibrator import CalibratorConfig

    from ..session import config_overrides

    return CalibratorConfig(accel_coupling=args.accel_coupling, use_mag=not args.no_mag,
                            gyro_scale=getattr(args, "gyro_scale", DEFAULT_GYRO_SCALE), **config_overrides(args))
