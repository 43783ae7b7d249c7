"""Accuracy benchmarks: the simulator's contexts and the shared real recordings."""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from estimator.calibrator import CalibratorConfig, run_calibrator
from estimator.scoring import score_estimates

DEG = math.pi / 180.0
INJECT_DPS = (3.0, -3.0, 3.0)
SIM_CONTEXTS = ("hold", "ear", "dangling", "pocket", "backpack")


@dataclass
class SimScore:
    context: str
    seed: int
    axes: dict
    sps: float
    coverage: float  # fraction of epochs after 10 s with |err| <= 3 sigma on every axis


def score_sim(context: str, seed: int, duration_s: float = 180.0, config: CalibratorConfig | None = None,
              inject_dps=INJECT_DPS, with_mag: bool = True, realism=None) -> SimScore:
    """``realism``: an ``estimator.sim.Realism`` (default legacy, the walks the README's table scores)."""
    from estimator.sim import simulate_walk

    w = simulate_walk(context, duration_s, seed, with_mag=with_mag, realism=realism)
    inj = np.asarray(inject_dps) * DEG
    gyro = w.gyro_rad_s + inj
    t0 = time.perf_counter()
    out = run_calibrator(w.t_s, gyro, w.accel_m_s2, w.mag_uT if with_mag else None, config)
    el = time.perf_counter() - t0
    t = np.array([o.t_s for o in out])
    b = np.array([o.gyro_bias_rad_s for o in out])
    s = np.array([o.gyro_bias_sigma_rad_s for o in out])
    truth = np.column_stack([np.interp(t, w.t_s, w.gyro_bias_rad_s[:, i]) for i in range(3)]) + inj
    axes = score_estimates(t, b / DEG, truth / DEG, 0.2, t_end=w.static_start_s)
    m = t >= t[0] + 10.0
    cov = float(np.mean(np.all(np.abs(b[m] - truth[m]) <= 3 * s[m], axis=1)))
    return SimScore(context, seed, axes, len(w.t_s) / el, cov)


def sim_table(seeds=(1, 2), duration_s: float = 180.0, config=None, contexts=SIM_CONTEXTS, with_mag=True,
              realism=None):
    rows = [score_sim(c, s, duration_s, config, with_mag=with_mag, realism=realism) for c in contexts for s in seeds]
    return rows


def print_sim_table(rows) -> None:
    print(f"{'context':10s}{'seed':>5s} | {'conv x':>7s}{'conv y':>7s}{'conv z':>7s} | "
          f"{'rms x':>7s}{'rms y':>7s}{'rms z':>7s} | {'3sig cov':>8s} {'samples/s':>9s}")
    for r in rows:
        c = [r.axes[a]["conv_time_s"] for a in "xyz"]
        e = [r.axes[a]["rms_after_conv"] for a in "xyz"]
        print(f"{r.context:10s}{r.seed:5d} | " + "".join(f"{v:7.1f}" for v in c) + " | "
              + "".join(f"{v:7.3f}" for v in e) + f" | {r.coverage:8.2f} {r.sps:9.0f}")
