"""FIFO rates and margins (issue 12, item 5): ICM-20948 accel/gyro ODRs, MPU-6050 FIFO overflow."""

from __future__ import annotations

import numpy as np
import pytest

from drivers.clock import VirtualClock
from drivers.emul.i2c_emulators import open_emulated_i2c
from drivers.feed import FeedValue


class RampFeed:
    """Accel x ramps by 2 m/s^2 per second (a new value every LSB-sized step at any ODR here)."""

    duration_s = 1e9

    def at(self, t_s: float) -> FeedValue:
        return FeedValue((0.1, -0.2, 0.3), (-4.0 + 2.0 * t_s, 1.0, 9.5), (20.0, -5.0, 40.0), 25.0)


def run(src, clock, duration_s):
    out, end = [], clock.now_s() + duration_s
    while clock.now_s() < end:
        out += src.read(0.05)
    return out


def repeats(samples) -> int:
    ax = np.array([s.accel_m_s2[0] for s in samples])
    return int(np.sum(np.diff(ax) == 0.0))


@pytest.mark.parametrize("odr", [25.0, 50.0, 100.0, 200.0, 500.0])
def test_icm20948_accel_odr_is_equal_or_just_above_the_fifo_rate_so_no_frame_repeats_it(odr):
    clock = VirtualClock(0.0)
    src = open_emulated_i2c("icm20948", None, feed=RampFeed(), clock=clock, odr=odr)
    src.open()
    codes = src.info.extra["codes"]
    g_hz, a_hz = codes["gyro_odr_hz"], codes["accel_odr_hz"]
    assert g_hz == pytest.approx(1100.0 / (1 + codes["GYRO_SMPLRT_DIV"]))
    assert a_hz == pytest.approx(1125.0 / (1 + codes["ACCEL_SMPLRT_DIV"]))
    # the next larger accel divider would be slower than the gyro: this one is the closest from above
    assert g_hz <= a_hz + 1e-9 and 1125.0 / (2 + codes["ACCEL_SMPLRT_DIV"]) < g_hz
    if odr == 25.0:
        assert (codes["GYRO_SMPLRT_DIV"], codes["ACCEL_SMPLRT_DIV"]) == (43, 44) and a_hz == pytest.approx(g_hz)
    samples = run(src, clock, 1.0)
    imu = src.emulated_bus.devices[0x69]
    assert len(samples) > 0.9 * g_hz and imu.accel_repeats == 0 and repeats(samples) == 0
    src.close()


def test_icm20948_emulator_repeats_accel_samples_when_the_accel_odr_is_lower():
    """What PX4 and ArduPilot see: gyro 1100/11 = 100 Hz into the FIFO, accel 1125/(1+21) = 51.1 Hz."""
    clock = VirtualClock(0.0)
    src = open_emulated_i2c("icm20948", None, feed=RampFeed(), clock=clock, odr=100.0)
    src.open()
    imu = src.emulated_bus.devices[0x69]
    run(src, clock, 0.2)
    imu.write(0x7F, bytes([2 << 4]))  # bank 2: ACCEL_SMPLRT_DIV = 21, behind the driver's back
    imu.write(0x10, bytes([0x00, 21]))
    imu.write(0x7F, bytes([0x00]))
    before = imu.accel_repeats
    samples = run(src, clock, 2.0)[5:]
    n_rep = repeats(samples)
    # 100 frames/s carry 51.1 fresh accel samples/s: about 49 % of the frames repeat the previous one
    assert n_rep == pytest.approx(0.489 * len(samples), rel=0.05)
    assert imu.accel_repeats - before >= n_rep
    gx = np.array([s.gyro_rad_s[0] for s in samples])
    assert np.all(np.abs(gx - 0.1) < 0.002)  # the gyro part of every frame is fresh and right
    src.close()
