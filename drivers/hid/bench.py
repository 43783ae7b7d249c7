"""Decode benchmark of the HID report parsers (``make bench`` hooks ``bench_decoders``)."""

from __future__ import annotations

import time

import numpy as np

from ..clock import VirtualClock
from ..feed import ArrayFeed
from ..source import LinkStats
from . import playstation as ps
from . import switch as sw

__all__ = ["bench_decoders", "make_reports"]


def _feed(duration_s: float = 10.0) -> ArrayFeed:
    t = np.arange(0.0, duration_s, 0.001)
    w = 2 * np.pi * 0.5 * t
    gyro = np.c_[0.5 * np.sin(w), 0.3 * np.cos(w), 0.2 * np.sin(2 * w)]
    accel = np.c_[0.3 * np.sin(w), 9.80665 + 0 * t, 0.2 * np.cos(w)]
    return ArrayFeed(t, gyro, accel)


def make_reports(name: str, n: int) -> list[bytes]:
    """``n`` consecutive input reports from the emulated pad (needs drivers.emul)."""
    from ..emul.hid_emulators import make_emulated_pad  # noqa: PLC0415 (bench/test helper only)

    clock = VirtualClock()
    pad = make_emulated_pad(name, _feed(), clock)
    if name == "switch-pro":
        pad.usb_forced, pad.report_mode, pad.imu_enabled = True, 0x30, True
    return [pad.make_input_report(k, k * pad.report_period_s) for k in range(1, n + 1)]


def bench_decoders(n_reports: int = 20000) -> dict[str, float]:
    """Samples per second decoded by each HID parser (single core, pure Python)."""
    out: dict[str, float] = {}
    for name in ("ds4", "dualsense", "switch-pro"):
        reports = make_reports(name, n_reports)
        stats = LinkStats()
        if name == "switch-pro":
            dec = sw.SwitchReportDecoder(sw.DEFAULT_SWITCH_CALIBRATION, stats)
            period = 0.015
        else:
            model = ps.DS4 if name == "ds4" else ps.DUALSENSE
            dec = ps.PsReportDecoder(model, ps.default_ps_calibration("bench"), stats)
            period = 0.004
        decode = dec.decode
        t0 = time.perf_counter()
        for k, rep in enumerate(reports):
            decode(rep, k * period)
        dt = time.perf_counter() - t0
        out[f"hid.{name}"] = stats.samples / dt
    return out


if __name__ == "__main__":
    for key, rate in bench_decoders().items():
        print(f"{key:24s} {rate:12,.0f} samples/s")
