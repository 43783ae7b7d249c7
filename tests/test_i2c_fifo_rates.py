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


# -- MPU-6050: the chip's overflow and the kernel's 3-frame margin ----------------------------------

class ConstFeed:
    duration_s = 1e9

    def at(self, t_s: float) -> FeedValue:
        return FeedValue((0.3, -0.6, 0.9), (1.0, -2.0, 9.5), None, 28.0)


class SlowCountBus:
    """The emulated bus, but ``delay_frames`` more samples land in the FIFO between the FIFO_COUNT
    read and the data read (a host preempted there, or a slow bus)."""

    def __init__(self, bus, clock, period_s: float, delay_frames: int) -> None:
        self._bus, self._clock, self._delay = bus, clock, delay_frames * period_s

    def __getattr__(self, name):
        return getattr(self._bus, name)

    def read_i2c_block_data(self, addr, reg, length, force=None):
        out = self._bus.read_i2c_block_data(addr, reg, length)
        if reg == 0x72:
            self._clock.sleep(self._delay)
        return out


def _opened_mpu(clock, feed=ConstFeed()):
    src = open_emulated_i2c("mpu6050", None, feed=feed, clock=clock, odr=200.0)
    src.open()
    return src, src.emulated_bus.devices[0x68]


def _fill_to(imu, clock, frames: int) -> None:
    """Empty the FIFO, then let exactly ``frames`` samples in (sleeping one period at a time)."""
    imu.write(0x6A, bytes([0x44]))  # FIFO_RST | FIFO_EN
    imu.read(0x3A, 1)
    while len(imu.fifo) < 14 * frames:
        clock.sleep(0.005)
        imu.advance()
    assert len(imu.fifo) == 14 * frames


def test_mpu6050_emulator_overflows_its_1024_byte_fifo_like_the_chip():
    clock = VirtualClock(0.0)
    src, imu = _opened_mpu(clock)
    frame = imu.read(0x3B, 14)  # the data registers = the FIFO frame (accel, temp, gyro)
    _fill_to(imu, clock, 73)  # 1022 bytes: fits
    assert int.from_bytes(imu.read(0x72, 2), "big") == 1022 and not imu.read(0x3A, 1)[0] & 0x10
    clock.sleep(0.005 * 4)  # 4 more frames: 56 bytes, 54 of them past the end
    assert int.from_bytes(imu.read(0x72, 2), "big") == 1024  # the count saturates
    assert imu.read(0x3A, 1)[0] & 0x10 and not imu.read(0x3A, 1)[0] & 0x10  # OFLOW, clear on read
    data = imu.read(0x74, 1024)
    # the newest 1024 bytes: they start 12 bytes into a frame (1024 = 73 x 14 + 2)
    assert data[:2] == frame[12:] and data[2:16] == frame and data[-14:] == frame
    src.close()


@pytest.mark.parametrize("frames, reset", [(70, False), (71, True)])
def test_mpu_driver_resets_with_three_frames_of_room_left_as_the_kernel_does(frames, reset):
    clock = VirtualClock(0.0)
    src, imu = _opened_mpu(clock)
    drv, sf = src.imu, src.info.scale_factors
    tr = src._tr
    tr.bus = SlowCountBus(tr.bus, clock, 0.005, delay_frames=3)
    _fill_to(imu, clock, frames)
    batch, overflowed = drv.read_fifo(tr)
    assert overflowed is reset
    if reset:  # 994 bytes >= 1024 - 3 x 14: reset before the 3 late frames push it over
        assert len(batch.gyro_rad_s) == 0 and len(imu.fifo) < 14 * 4
    else:  # 980 bytes + 3 late frames = 1022: every frame read is whole and right
        assert len(batch.gyro_rad_s) == 70 and len(imu.fifo) == 3 * 14
        np.testing.assert_allclose(batch.gyro_rad_s, np.tile((0.3, -0.6, 0.9), (70, 1)),
                                   atol=1.5 * sf["gyro_rad_s_per_lsb"])
        np.testing.assert_allclose(batch.accel_m_s2, np.tile((1.0, -2.0, 9.5), (70, 1)),
                                   atol=1.5 * sf["accel_m_s2_per_lsb"])
    src.close()


def test_mpu_driver_reads_whole_frames_of_a_partial_count_and_keeps_alignment():
    clock = VirtualClock(0.0)
    src, imu = _opened_mpu(clock)
    drv, tr = src.imu, src._tr
    _fill_to(imu, clock, 3)
    frame = imu.read(0x3B, 14)
    imu.fifo.buf += frame[:6]  # the chip is half-way through writing a frame when the count is read
    batch, overflowed = drv.read_fifo(tr)
    assert not overflowed and len(batch.gyro_rad_s) == 3 and len(imu.fifo) == 6
    imu.fifo.buf += frame[6:]
    batch, overflowed = drv.read_fifo(tr)
    assert not overflowed and len(batch.gyro_rad_s) == 1
    np.testing.assert_allclose(batch.gyro_rad_s[0], (0.3, -0.6, 0.9), atol=2e-4)
    src.close()
