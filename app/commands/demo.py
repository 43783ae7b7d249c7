"""gyrocal demo [--port P] [--no-browser]: the whole app on the virtual dev board (emu:bridge), with the
simulator walking a mixed route after a standing start; prints the view's URL.

The scenario: the walker stands still for ``--still`` seconds (default 10 s: the device rests in its
first carrying pose, so the view shows the static constraints at once), then the simulator's mixed
walk (``estimator.sim``, which itself opens with 2-3 s of quasi-static standing) follows without a
seam: same attitude, same bias, same noise levels.
"""

from __future__ import annotations

import argparse

import numpy as np

__all__ = ["add_arguments", "run", "standing_start_feed"]


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--port", type=int, default=8080, help="view port (0 = a free one)")
    p.add_argument("--host", default="127.0.0.1", help="view address (default loopback only)")
    p.add_argument("--no-browser", action="store_true", help="do not open a browser")
    p.add_argument("--duration", type=float, metavar="S", help="stop after S seconds (default: Ctrl-C)")
    p.add_argument("--context", default="mixed", help="simulated walk (default mixed)")
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--still", type=float, default=10.0, metavar="S",
                   help="standing still for S seconds before walking (default 10)")


def standing_start_feed(context: str = "mixed", walk_s: float = 600.0, seed: int = 1, still_s: float = 10.0,
                        rate_hz: float = 200.0):
    """An ``ArrayFeed``: ``still_s`` seconds at rest, then a simulated walk; returns (feed, meta).

    The rest period is the walk's first instant held still: attitude ``C_nb`` of the walk's first
    sample, true rate = earth rate only, specific force = gravity only, the walk's own sensor errors
    at t = 0 (gyro/accel bias, scale errors, magnetometer hard/soft iron and field) and white noise
    at the walk's own level (gyro/accel: measured minus the walk's error model, per axis;
    magnetometer: the spread of its first readings while standing).
    """
    from drivers.feed import ArrayFeed
    from estimator.sim import CONTEXTS, simulate_walk
    from estimator.sim._earth import earth_rate_n, gravity_m_s2

    from drivers.errors import GyrocalError

    if context not in CONTEXTS:
        raise GyrocalError(f"--context {context!r}: unknown (expected one of {', '.join(CONTEXTS)})")
    if not still_s >= 0:
        raise GyrocalError(f"--still {still_s!r}: must be >= 0 s")
    w = simulate_walk(context, max(float(walk_s), 40.0), seed, rate_hz=rate_hz)
    meta = dict(w.meta(), standing_start_s=float(still_s))
    if still_s <= 0:
        return ArrayFeed(*w.to_feed_arrays()), meta
    rng = np.random.default_rng([int(seed), 7])
    lat = np.radians(w.latitude_deg)
    C_bn = np.asarray(_dcm(w.q_nb[0])).T
    # the walk's measurement noise: measured minus its error model (quantisation included)
    g_model = (1.0 + w.gyro_scale_error) * w.omega_ib_b_rad_s + w.gyro_bias_rad_s
    a_model = (1.0 + w.accel_scale_error) * w.f_b_m_s2 + w.accel_bias_m_s2
    g_sd = np.std(w.gyro_rad_s - g_model, axis=0)
    a_sd = np.std(w.accel_m_s2 - a_model, axis=0)
    n = int(round(still_s * rate_hz))
    t = np.arange(n) / rate_hz
    w_b = C_bn @ earth_rate_n(lat)
    f_b = C_bn @ np.array([0.0, 0.0, -float(gravity_m_s2(lat, 0.0))])
    gyro = ((1.0 + w.gyro_scale_error) * w_b + w.gyro_bias_rad_s[0])[None] + rng.standard_normal((n, 3)) * g_sd
    accel = ((1.0 + w.accel_scale_error) * f_b + w.accel_bias_m_s2[0])[None] + rng.standard_normal((n, 3)) * a_sd
    mag = None
    if w.mag_uT is not None:
        d0 = w.mag_disturbance_n_uT[0] if w.mag_disturbance_n_uT is not None else 0.0
        m_model = w.mag_soft_iron @ (C_bn @ (w.mag_earth_n_uT + d0)) + w.mag_hard_iron_uT
        valid = ~np.isnan(w.mag_uT[:, 0])
        m_sd = float(np.nanstd(w.mag_uT[valid][:200] - w.mag_uT[valid][:200].mean(axis=0)))
        every = max(1, int(round(rate_hz / 50.0)))  # the walk's magnetometer rate
        mag = np.full((n, 3), np.nan)
        mag[::every] = m_model[None] + rng.standard_normal((len(mag[::every]), 3)) * m_sd
        mag = np.vstack([mag, w.mag_uT])
    temp = None if w.temp_C is None else np.concatenate([np.full(n, w.temp_C[0]), w.temp_C])
    feed = ArrayFeed(np.concatenate([t, w.t_s - w.t_s[0] + still_s]), np.vstack([gyro, w.gyro_rad_s]),
                     np.vstack([accel, w.accel_m_s2]), mag, temp)
    return feed, meta


def _dcm(q):
    from estimator.rotation import quat_to_dcm

    return quat_to_dcm(q)


def run(args) -> int:
    from drivers.registry import open_source
    from estimator.calibrator import CalibratorConfig

    from ..pipeline import Pipeline
    from ..view import run_view_app

    args.device = "emu:bridge"
    args.estimates = None
    args.record = None
    args.inject_gyro_bias_dps = None
    args.no_prior = True
    still = float(getattr(args, "still", 10.0))
    # the feed holds its last value after its end: make it a bit longer than the run
    walk_s = (args.duration if args.duration is not None else 600.0) + 5.0
    feed, meta = standing_start_feed(args.context, walk_s, args.seed, still)
    pipe = Pipeline(open_source(args.device, feed=feed), config=CalibratorConfig())
    return run_view_app(args, built=(pipe, None, None, meta))
