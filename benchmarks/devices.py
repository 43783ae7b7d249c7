"""Every emulated device against the simulator, through the real driver and the calibrator (issue #3).

For each ``emu:NAME`` in ``drivers.registry.EMULATORS`` the simulator's seeded ``hold`` walk drives
the emulator; the hardware driver reads it (on a ``VirtualClock`` where the emulator takes one, the
virtual dev board without real-time pacing, so everything runs faster than real time) and the live
``app.pipeline.Pipeline`` feeds the calibrator with an injected bias. Separately the very same
``SimWalk`` samples, with the same injected bias and the same magnetometer availability as the
device, go straight into ``estimator.calibrator.run_calibrator``. Both final estimates are scored
against the simulator's truth (its bias plus the injected one); their difference is the proof that
the emulator + driver chain gets scaling, axes and timestamps right (target: within 0.02 deg/s on
every axis that the direct replay observes, i.e. sigma < 0.1 deg/s there).

    python -m benchmarks.devices [--duration S] [--seed N] [NAME ...]
"""

from __future__ import annotations

import math
import threading
import time
from typing import Any

import numpy as np

from app.listener import Listener

DEG = math.pi / 180.0
INJECT_DPS = (3.0, -3.0, 3.0)
AGREEMENT_DPS = 0.02          # issue #3: device path vs direct replay, per observed axis
OBSERVED_SIGMA_DPS = 0.1      # an axis counts as observed when the direct replay's sigma is below this
_EVAL_MARGIN_S = 0.5          # score both paths at the last epoch this far before the walk's end

__all__ = ["device_accuracy_table", "run_device", "run_direct", "print_device_table", "AGREEMENT_DPS",
           "OBSERVED_SIGMA_DPS", "INJECT_DPS", "hold_walk", "compare_device", "feed_time_offset"]


def hold_walk(duration_s: float, seed: int):
    from estimator.sim import simulate_walk

    # the hold walk at the emulators' common feed rate (app.pipeline.emulator_feed uses 200 Hz)
    return simulate_walk("hold", float(duration_s), int(seed), rate_hz=200.0)


def _open_fast(name: str, feed):
    """The device's source on virtual time where the emulator supports it; (source, clock label)."""
    from drivers.clock import VirtualClock
    from drivers.registry import open_source

    if name == "bridge":  # the C board paces itself on a clock only in real-time mode
        return open_source("emu:bridge", feed=feed, realtime=False), "as fast as read"
    return open_source(f"emu:{name}", feed=feed, clock=VirtualClock()), "virtual clock"


class _Collect(Listener):
    """Pipeline listener: every state, sample statistics, and the device time reached."""

    def __init__(self) -> None:
        self.states: list = []
        self.t_s: list[float] = []
        self.gyro: list[tuple[float, float, float]] = []
        self.t_first = math.nan
        self.t_last = math.nan
        self.samples = 0
        self.mag_samples = 0
        self.dropped = 0
        self.gyro_absmax = 0.0
        self.accel_absmax = 0.0
        self.done = threading.Event()
        self.until_s = math.inf

    def on_samples(self, samples) -> None:
        if math.isnan(self.t_first):
            self.t_first = samples[0].t_s
        self.t_last = samples[-1].t_s
        self.samples += len(samples)
        self.t_s.extend(s.t_s for s in samples)
        self.gyro.extend(s.gyro_rad_s for s in samples)
        for s in samples:
            self.dropped += s.dropped_before
            if s.mag_uT is not None:
                self.mag_samples += 1
            g = max(abs(v) for v in s.gyro_rad_s)
            a = max(abs(v) for v in s.accel_m_s2)
            if g > self.gyro_absmax:
                self.gyro_absmax = g
            if a > self.accel_absmax:
                self.accel_absmax = a
        if self.t_last - self.t_first >= self.until_s:
            self.done.set()

    def on_state(self, state) -> None:
        self.states.append(state)


def _state_at(states, t_s: float):
    """The last state at or before ``t_s`` (states in time order)."""
    best = None
    for s in states:
        if s.t_s <= t_s:
            best = s
        else:
            break
    if best is None:
        raise RuntimeError(f"no calibrator output before t = {t_s:.2f} s")
    return best


def run_device(name: str, walk, inject_dps=INJECT_DPS, timeout_s: float = 600.0) -> dict[str, Any]:
    """``walk`` through ``emu:NAME``, its hardware driver and the live pipeline. Returns the states
    and samples (device time), throughput and link figures."""
    from app.pipeline import Pipeline
    from drivers.feed import ArrayFeed

    feed = ArrayFeed(*walk.to_feed_arrays())
    src, pacing = _open_fast(name, feed)
    col = _Collect()
    col.until_s = float(walk.t_s[-1] - walk.t_s[0])
    # unbounded calibrator queue: on virtual time the source outruns the calibrator, and every
    # sample must reach it for the comparison to mean anything
    pipe = Pipeline(src, listeners=[col], inject_gyro_bias_dps=inject_dps, queue_batches=10**9)
    t0 = time.perf_counter()
    pipe.start()
    try:
        pipe.run_for(timeout_s, col.done.is_set)
    finally:
        wall = time.perf_counter() - t0
    if not col.done.is_set():
        raise RuntimeError(f"emu:{name}: reached only {col.t_last - col.t_first:.1f} s of device time "
                           f"in {timeout_s:.0f} s")
    st, ls = pipe.stats, src.stats
    span = col.t_last - col.t_first
    return {
        "name": name, "chip": src.info.chip, "pacing": pacing, "states": col.states, "t_s": col.t_s,
        "gyro": col.gyro,
        "samples": col.samples, "rate_hz": (col.samples - 1) / span if span > 0 else math.nan,
        "wall_samples_per_s": col.samples / wall, "wall_s": wall,
        "dropped": max(int(ls.dropped_samples), col.dropped),
        "calibrator_skipped_batches": st.calibrator_dropped_batches, "non_increasing": st.non_increasing,
        "has_mag": col.mag_samples > 0, "mag_samples": col.mag_samples,
        "gyro_absmax_dps": col.gyro_absmax / DEG, "accel_absmax_m_s2": col.accel_absmax,
    }


def run_direct(walk, inject_dps=INJECT_DPS, with_mag: bool = True, start_s: float = 0.0) -> list:
    """The same samples straight into the calibrator, on the feed's time base (s from the walk's
    first sample), from feed time ``start_s`` on (the instant of the device's first sample: both
    calibrators then start, and align, on the same stretch of motion)."""
    from estimator.calibrator import run_calibrator

    t = walk.t_s - walk.t_s[0]
    k = int(np.searchsorted(t, start_s - 1e-9))
    g = walk.gyro_rad_s[k:] + np.asarray(inject_dps, float) * DEG
    mag = walk.mag_uT[k:] if with_mag and walk.mag_uT is not None else None
    return run_calibrator(t[k:], g, walk.accel_m_s2[k:], mag)


def _feed_gyro(walk, t_feed_s) -> np.ndarray:
    """The feed's gyro (ArrayFeed: linear interpolation, time from the walk's first sample)."""
    t = walk.t_s - walk.t_s[0]
    return np.column_stack([np.interp(t_feed_s, t, walk.gyro_rad_s[:, i]) for i in range(3)])


def feed_time_offset(t_dev_s, gyro_dev_rad_s, walk, window_s: float = 20.0) -> tuple[float, float]:
    """Device clock vs feed clock: ``d`` (s) such that device time ``t`` is feed time ``t + d``.

    Found by least squares of the device's gyro against the feed's over the first ``window_s`` of
    the walk (the hold walk moves there, so the match is sharp): a 2 ms grid from half a second
    before to two seconds after "first sample = feed time 0", then a 0.05 ms grid. Returns
    (d, RMS gyro residual over the whole run in rad/s): the residual is what quantisation,
    resampling and any scale or axis error leave."""
    t = np.asarray(t_dev_s, float)
    g = np.asarray(gyro_dev_rad_s, float)
    span = float(walk.t_s[-1] - walk.t_s[0])
    sel = (t - t[0] > 0.5) & (t - t[0] < window_s)

    def rms(d: float, m=sel) -> float:
        return float(np.sqrt(np.mean((g[m] - _feed_gyro(walk, t[m] + d)) ** 2)))

    coarse = np.arange(-t[0] - 0.5, -t[0] + 2.0, 2e-3)
    d0 = min(coarse, key=rms)
    d = min(np.arange(d0 - 2e-3, d0 + 2e-3, 5e-5), key=rms)
    inside = (t + d > 0.0) & (t + d < span)
    return float(d), rms(d, inside)


def _truth_dps(walk, t_feed_s: float, inject_dps) -> np.ndarray:
    t = walk.t_s - walk.t_s[0]
    return np.array([np.interp(t_feed_s, t, walk.gyro_bias_rad_s[:, i]) for i in range(3)]) / DEG \
        + np.asarray(inject_dps, float)


def compare_device(name: str, duration_s: float = 60.0, seed: int = 1, inject_dps=INJECT_DPS,
                   walk=None) -> dict[str, Any]:
    """One row of the table: device path and direct replay, scored at the same instant of the walk
    (feed time; the device's clock is aligned to it by :func:`feed_time_offset`)."""
    walk = walk if walk is not None else hold_walk(duration_s, seed)
    dev = run_device(name, walk, inject_dps)
    t_dev, g_dev = dev.pop("t_s"), dev.pop("gyro")
    d, g_rms = feed_time_offset(t_dev, g_dev, walk)
    direct = run_direct(walk, inject_dps, with_mag=dev["has_mag"], start_s=max(0.0, t_dev[0] + d))
    t_eval = float(walk.t_s[-1] - walk.t_s[0]) - _EVAL_MARGIN_S
    s_dir = _state_at(direct, t_eval)
    s_dev = _state_at(dev.pop("states"), t_eval - d)
    truth = _truth_dps(walk, t_eval, inject_dps)
    b_dir = np.asarray(s_dir.gyro_bias_rad_s) / DEG
    b_dev = np.asarray(s_dev.gyro_bias_rad_s) / DEG
    sig_dir = np.asarray(s_dir.gyro_bias_sigma_rad_s) / DEG
    sig_dev = np.asarray(s_dev.gyro_bias_sigma_rad_s) / DEG
    observed = sig_dir < OBSERVED_SIGMA_DPS
    diff = b_dev - b_dir
    ok = bool(observed.any() and np.all(np.abs(diff[observed]) <= AGREEMENT_DPS))
    return {**dev, "seed": seed, "duration_s": duration_s, "t_eval_s": t_eval,
            "feed_offset_s": d, "gyro_rms_vs_feed_dps": g_rms / DEG,
            "t_eval_device_s": float(s_dev.t_s + d), "t_eval_direct_s": float(s_dir.t_s),
            "truth_dps": truth, "bias_device_dps": b_dev, "bias_direct_dps": b_dir,
            "err_device_dps": b_dev - truth, "err_direct_dps": b_dir - truth,
            "sigma_device_dps": sig_dev, "sigma_direct_dps": sig_dir,
            "diff_dps": diff, "observed": observed, "agree": ok}


def device_accuracy_table(duration_s: float = 60.0, names=None, seed: int = 1,
                          inject_dps=INJECT_DPS) -> list[dict[str, Any]]:
    """One row per emulator (all of ``drivers.registry.EMULATORS`` unless ``names``); see the module
    docstring. Every row: ``name, chip, pacing, samples, rate_hz, wall_samples_per_s, dropped,
    has_mag, err_device_dps, err_direct_dps, sigma_direct_dps, diff_dps, observed, agree`` (per-axis
    values as (3,) arrays in deg/s)."""
    from drivers.registry import EMULATORS

    names = list(EMULATORS) if names is None else list(names)
    unknown = [n for n in names if n not in EMULATORS]
    if unknown:
        raise ValueError(f"unknown emulator(s) {', '.join(unknown)} (known: {', '.join(EMULATORS)})")
    walk = hold_walk(duration_s, seed)
    return [compare_device(n, duration_s, seed, inject_dps, walk=walk) for n in names]


def _axes(v, observed=None, fmt="{:+7.3f}") -> str:
    out = []
    for i in range(3):
        s = fmt.format(v[i])
        if observed is not None and not observed[i]:
            s = f"({s.strip()})".rjust(len(s))
        out.append(s)
    return "".join(out)


def print_device_table(rows) -> None:
    if not rows:
        return
    r0 = rows[0]
    inj = ",".join(f"{v:+g}" for v in INJECT_DPS)
    print(f"Emulated devices vs direct replay: hold walk {r0['duration_s']:.0f} s, seed {r0['seed']}, "
          f"{inj} deg/s injected; final bias error vs truth at t = {r0['t_eval_s']:.1f} s (deg/s); "
          "(...) = axis unobserved in the direct replay (sigma >= 0.1 deg/s), not compared; "
          "Hz = samples per device second; wall/s = samples per wall second through driver and calibrator; "
          "t off = feed time - device time (ms); g rms = device gyro vs feed after alignment (deg/s)")
    print(f"{'device':18s} {'mag':>3s} {'Hz':>6s} {'wall/s':>7s} {'drop':>4s} {'t off':>7s} {'g rms':>6s} | "
          f"{'device err x':>12s}{'y':>7s}{'z':>7s} | {'direct err x':>12s}{'y':>7s}{'z':>7s} | "
          f"{'diff x':>7s}{'y':>7s}{'z':>7s} | ok")
    for r in rows:
        obs = r["observed"]
        print(f"{r['name']:18s} {'yes' if r['has_mag'] else 'no':>3s} {r['rate_hz']:6.1f} "
              f"{r['wall_samples_per_s']:7.0f} {r['dropped']:4d} {r['feed_offset_s'] * 1e3:+7.1f} "
              f"{r['gyro_rms_vs_feed_dps']:6.3f} | "
              f"     {_axes(r['err_device_dps'], obs)} |      {_axes(r['err_direct_dps'], obs)} | "
              f"{_axes(r['diff_dps'], obs)} | {'yes' if r['agree'] else 'NO'}")
    worst = max(float(np.max(np.abs(r["diff_dps"][r["observed"]]), initial=0.0)) for r in rows)
    nomag = [r["name"] for r in rows if not r["has_mag"]]
    print(f"worst |diff| on observed axes {worst:.4f} deg/s (target <= {AGREEMENT_DPS}); "
          f"{sum(r['agree'] for r in rows)}/{len(rows)} devices agree")
    if nomag:
        print(f"no magnetometer (vertical/heading axis may stay unobserved): {', '.join(nomag)}")


def main(argv=None) -> int:
    import argparse

    ap = argparse.ArgumentParser(prog="python -m benchmarks.devices", description=__doc__.split("\n")[0])
    ap.add_argument("names", nargs="*", help="emulator names (default: all)")
    ap.add_argument("--duration", type=float, default=60.0)
    ap.add_argument("--seed", type=int, default=1)
    a = ap.parse_args(argv)
    t0 = time.perf_counter()
    rows = device_accuracy_table(a.duration, a.names or None, a.seed)
    print_device_table(rows)
    print(f"({time.perf_counter() - t0:.0f} s wall)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
