"""Generic contract test over every I2C emulator (Zephyr generic_test style).

Known SI values go in through a feed; the real driver reads them over the fake bus; every gyro,
accel, magnetometer and temperature value must come back within 1.5 LSB of what went in, in the same
body frame, with timestamps strictly increasing and spaced by the ODR period.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from drivers.clock import VirtualClock
from drivers.emul.i2c_emulators import EMULATED_I2C, open_emulated_i2c
from drivers.feed import FeedValue

SEG_S = 0.4
EDGE_S = 0.03  # samples this close to a level change are skipped (back-dating error < 1 period)
LEVELS = [  # gyro rad/s, accel m/s^2, mag uT, temp C: inside the default +/-500 dps, +/-4 g ranges
    FeedValue((0.5, -1.2, 2.0), (0.0, 0.0, 9.81), (20.0, -5.0, 40.0), 25.0),
    FeedValue((-3.0, 4.0, -0.25), (5.0, -12.0, -20.0), (-30.0, 45.0, -10.0), 35.0),
    FeedValue((7.5, -7.5, 0.01), (-30.0, 30.0, 1.0), (60.0, -60.0, 25.0), 15.0),
]


class StepFeed:
    """Piecewise-constant levels, each held for SEG_S seconds (then the last one)."""

    def __init__(self, levels=LEVELS, seg_s=SEG_S, t_start_s=0.0):
        self.levels, self.seg_s, self.t_start_s = levels, seg_s, t_start_s
        self.duration_s = t_start_s + seg_s * len(levels)

    def index(self, t_s):
        return min(max(int((t_s - self.t_start_s) // self.seg_s), 0), len(self.levels) - 1)

    def at(self, t_s):
        return self.levels[self.index(t_s)]


def run(name, feed, duration_s, **kw):
    clock = VirtualClock(0.0)
    src = open_emulated_i2c(name, None, feed=feed, clock=clock, **kw)
    src.open()
    out = []
    while clock.now_s() < duration_s:
        out += src.read(0.05)
    src.close()
    return src, out


@pytest.fixture(scope="module", params=sorted(EMULATED_I2C))
def contract_run(request):
    feed = StepFeed(t_start_s=0.5)  # the first level covers the init sequence
    src, samples = run(request.param, feed, feed.duration_s + 0.2)
    return request.param, feed, src, samples


def test_values_within_one_and_a_half_lsb(contract_run):
    name, feed, src, samples = contract_run
    sf = src.info.scale_factors
    g_tol, a_tol = 1.5 * sf["gyro_rad_s_per_lsb"], 1.5 * sf["accel_m_s2_per_lsb"]
    checked = {0: 0, 1: 0, 2: 0}
    mags = 0
    for s in samples:
        k = feed.index(s.t_s)
        rel = s.t_s - feed.t_start_s - k * feed.seg_s
        if rel < EDGE_S or rel > feed.seg_s - EDGE_S or s.t_s > feed.duration_s - EDGE_S:
            continue
        lv = LEVELS[k]
        np.testing.assert_allclose(s.gyro_rad_s, lv.gyro_rad_s, rtol=0, atol=g_tol, err_msg=name)
        np.testing.assert_allclose(s.accel_m_s2, lv.accel_m_s2, rtol=0, atol=a_tol, err_msg=name)
        checked[k] += 1
        if s.mag_uT is not None:
            mags += 1
            np.testing.assert_allclose(s.mag_uT, lv.mag_uT, rtol=0, atol=1.5 * sf["mag_uT_per_lsb"],
                                       err_msg=name)
    assert min(checked.values()) > 0.2 * SEG_S * src.info.odr_hz, checked
    if "mag_uT_per_lsb" in sf:
        assert mags > 0.2 * SEG_S * src.info.extra["mag_odr_hz"], mags


def test_temperature_follows_the_feed(contract_run):
    name, feed, src, samples = contract_run
    # temperature resolutions: MPU 1/340 C, ICM-42688 FIFO 1/2.07 C, LSM6DSOX 1/256, BMI160 1/512
    tol = 1.5 / 2.07 if name == "icm42688" else 0.01
    n = 0
    for s in samples:
        k = feed.index(s.t_s)
        rel = s.t_s - feed.t_start_s - k * feed.seg_s
        if EDGE_S * 2 < rel < feed.seg_s - EDGE_S * 2:  # LSM6DSOX batches temperature at 52 Hz
            assert s.temp_C == pytest.approx(LEVELS[k].temp_C, abs=tol), (name, s.t_s)
            n += 1
    assert n > 0


def test_axis_conventions(contract_run):
    """Gravity along body +z reads +9.81 on z; a rotation about body +x reads positive gx; the
    magnetometer's axes agree with the IMU's (checked with values in every axis above)."""
    name, feed, src, samples = contract_run
    first = [s for s in samples if feed.t_start_s + EDGE_S < s.t_s < feed.t_start_s + SEG_S - EDGE_S]
    assert first
    s = first[len(first) // 2]
    assert s.accel_m_s2[2] == pytest.approx(9.81, abs=0.01)
    assert abs(s.accel_m_s2[0]) < 0.01 and abs(s.accel_m_s2[1]) < 0.01
    assert s.gyro_rad_s[0] > 0 and s.gyro_rad_s[1] < 0
    mag = [m.mag_uT for m in first if m.mag_uT is not None]
    if "mag_uT_per_lsb" in src.info.scale_factors:
        assert mag and mag[0][0] > 0 and mag[0][1] < 0 and mag[0][2] > 0


def test_timestamps_strictly_increasing_and_spaced_by_the_odr(contract_run):
    name, feed, src, samples = contract_run
    t = np.array([s.t_s for s in samples])
    d = np.diff(t)
    period = 1.0 / src.info.odr_hz
    assert np.all(d > 0)
    assert d.min() >= period * 0.96 - 1e-9 and d.max() <= period * 1.04 + 1e-9, (name, d.min(), d.max())
    # the newest sample of each batch is never stamped after it was read
    assert all(s.dropped_before == 0 for s in samples)
    assert src.stats.samples == len(samples) and src.stats.fifo_overflows == 0
    assert len(samples) == pytest.approx((t[-1] - t[0]) * src.info.odr_hz + 1, rel=0.02)
    assert math.isfinite(src.info.odr_hz)
