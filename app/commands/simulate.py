"""``gyrocal simulate``: write a simulated walk as a gyrocal CSV plus a truth file beside it.

    gyrocal simulate --context pocket --duration 180 --seed 1 -o walk.csv [--rate-hz R] [--no-mag]
                     [--realism legacy|hard]

writes ``walk.csv`` (sensor outputs; ``#`` metadata: context, seed, rate, static_start_s, simulator
version) and ``walk.truth.csv`` (t, true additive gyro bias in rad/s, attitude q_nb wxyz, NED position
and velocity, motion label).
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import numpy as np

from ..io.gyrocal_csv import write_gyrocal_csv
from drivers.errors import GyrocalError
from estimator.sim import CONTEXTS, Realism, SensorErrors, simulate_walk

TRUTH_COLUMNS = ("t", "bias_x", "bias_y", "bias_z", "qw", "qx", "qy", "qz", "pn", "pe", "pd", "vn", "ve",
                 "vd", "label")


def truth_path(out: str | Path) -> Path:
    """``OUT.csv`` -> ``OUT.truth.csv`` (same folder)."""
    p = Path(out)
    stem = p.name[: -len(p.suffix)] if p.suffix else p.name
    return p.with_name(f"{stem}.truth.csv")


def _inject(text: str) -> tuple[float, float, float]:
    try:
        parts = [float(x) for x in text.split(",")]
    except ValueError:
        parts = []
    if len(parts) != 3 or not all(math.isfinite(x) for x in parts):
        raise argparse.ArgumentTypeError(f"expected X,Y,Z in deg/s, got {text!r}")
    return parts[0], parts[1], parts[2]


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--context", required=True, choices=CONTEXTS, help="how the device is carried")
    p.add_argument("--duration", required=True, type=float, metavar="S", help="length of the session (s)")
    p.add_argument("--seed", required=True, type=int, metavar="N", help="random seed (>= 0)")
    p.add_argument("-o", "--out", required=True, metavar="OUT.csv", help="gyrocal CSV to write")
    p.add_argument("--rate-hz", type=float, default=100.0, metavar="R", help="IMU rate (default 100)")
    p.add_argument("--no-mag", action="store_true", help="no magnetometer columns")
    p.add_argument("--final-static", type=float, default=20.0, metavar="S",
                   help="final hand-held quasi-static period (s, default 20)")
    p.add_argument("--inject-gyro-bias-dps", type=_inject, default=None, metavar="X,Y,Z",
                   help="extra gyro bias added to the simulated one (deg/s)")
    p.add_argument("--perfect", action="store_true", help="error-free sensors (truth = outputs)")
    p.add_argument("--realism", choices=("legacy", "hard"), default="legacy",
                   help="legacy: the original walks (default); hard: as hard as a real walk (sway, pointing "
                        "wander, gait drift, heel strikes, pauses, gyro scale 1-3 %%, accel errors, magnetic "
                        "sources; with --perfect only the motion effects)")


def _write_truth(path: Path, walk, meta: dict) -> None:
    data = np.column_stack([walk.t_s, walk.gyro_bias_rad_s, walk.q_nb, walk.pos_n_m, walk.vel_n_m_s])
    with open(path, "w", encoding="utf-8", newline="\n") as f:
        for key, value in meta.items():
            f.write(f"# {key}: {value}\n")
        f.write(",".join(TRUTH_COLUMNS) + "\n")
        for row, label in zip(data.tolist(), walk.label.tolist()):
            f.write(",".join(repr(v) for v in row) + f",{label}\n")


def run(args: argparse.Namespace) -> int:
    if not (math.isfinite(args.duration) and args.duration > 0):
        raise GyrocalError(f"--duration must be a positive number of seconds, got {args.duration:g}")
    if not (math.isfinite(args.rate_hz) and args.rate_hz > 0):
        raise GyrocalError(f"--rate-hz must be positive, got {args.rate_hz:g}")
    if args.seed < 0:
        raise GyrocalError(f"--seed must be >= 0, got {args.seed}")
    if not (math.isfinite(args.final_static) and 0 <= args.final_static < args.duration):
        raise GyrocalError(f"--final-static must be in [0, --duration), got {args.final_static:g}")
    out = Path(args.out)
    if not out.parent.is_dir():
        raise GyrocalError(f"{out}: folder {out.parent} does not exist")
    errors = SensorErrors.none() if args.perfect else SensorErrors()
    realism = Realism.parse(args.realism)
    if args.perfect:
        realism = realism.with_(scale_errors=False, accel_errors=False, mag_disturbances=False)
    if args.inject_gyro_bias_dps is not None:
        errors = errors.with_(gyro_bias_offset_rad_s=tuple(math.radians(x) for x in args.inject_gyro_bias_dps))
    try:
        walk = simulate_walk(args.context, args.duration, args.seed, rate_hz=args.rate_hz,
                             final_static_s=args.final_static, with_mag=not args.no_mag, errors=errors,
                             realism=realism)
    except ValueError as err:
        raise GyrocalError(f"--context {args.context} --duration {args.duration:g}: {err}") from None
    meta = walk.meta()
    meta["truth"] = truth_path(out).name
    if args.inject_gyro_bias_dps is not None:
        meta["injected_gyro_bias_dps"] = ",".join(f"{x:g}" for x in args.inject_gyro_bias_dps)
    try:
        write_gyrocal_csv(out, walk.t_s, walk.gyro_rad_s, walk.accel_m_s2, walk.mag_uT, walk.temp_C, meta=meta)
        truth_meta = {k: v for k, v in meta.items() if k != "truth"}
        truth_meta["bias_units"] = "rad/s (bias = measured - true rate, body frame)"
        truth_meta["attitude"] = "q_nb Hamilton wxyz, body -> NED; position/velocity NED m, m/s"
        truth_meta["gyro_scale_error"] = ",".join(repr(float(x)) for x in walk.gyro_scale_error)
        if walk.gyro_misalignment.any():
            truth_meta["gyro_misalignment"] = ",".join(repr(float(x)) for x in walk.gyro_misalignment.ravel())
            truth_meta["gyro_model"] = "measured = (I + diag(scale) + misalignment, row-major) @ true rate + bias"
        if walk.pauses_s:
            truth_meta["pauses_s"] = ";".join(f"{a:.3f}-{b:.3f}" for a, b in walk.pauses_s)
        _write_truth(truth_path(out), walk, truth_meta)
    except OSError as err:
        raise GyrocalError(f"{err.filename or out}: cannot write: {err.strerror or err}") from None
    b0 = np.degrees(walk.gyro_bias_rad_s[0])
    print(f"wrote {out} ({len(walk.t_s)} samples, {walk.t_s[-1] - walk.t_s[0]:.1f} s, context {walk.context}, "
          f"seed {walk.seed}); truth in {truth_path(out)}; final static from {walk.static_start_s:.1f} s; "
          f"initial gyro bias [{b0[0]:+.3f}, {b0[1]:+.3f}, {b0[2]:+.3f}] deg/s", file=sys.stdout)
    return 0
