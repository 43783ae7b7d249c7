"""I2C drivers and emulators: FIFO overflow, errors, >32-byte bursts, configuration, chip quirks."""

from __future__ import annotations

import re

import numpy as np
import pytest

from drivers.clock import VirtualClock
from drivers.emul.i2c_bus import FakeI2CBus
from drivers.emul.i2c_emulators import build_emulated_bus, open_emulated_i2c
from drivers.errors import DeviceError
from drivers.feed import FeedValue
from drivers.i2c.bench import bench_decoders
from drivers.i2c.bmi160 import decode_bmi160_fifo
from drivers.i2c.icm42688 import PACKET_DTYPE, decode_icm42688_fifo
from drivers.i2c.lsm6dsox import decode_lsm6dsox_fifo
from drivers.i2c.scan import list_i2c_buses, scan_bus
from drivers.i2c.source import open_i2c_source
from drivers.registry import open_source, parse_uri

FIFO_IMUS = ["mpu6050", "mpu9250", "icm20948", "icm42688", "lsm6dsox+lis3mdl", "bmi160"]
VALUE = FeedValue((0.3, -0.6, 0.9), (1.0, -2.0, 9.5), (25.0, -10.0, 35.0), 28.0)


class ConstFeed:
    duration_s = 1e9

    def at(self, t_s):
        return VALUE


def opened(name, clock=None, **kw):
    clock = clock or VirtualClock(0.0)
    src = open_emulated_i2c(name, None, feed=ConstFeed(), clock=clock, **kw)
    src.open()
    return src, clock


def read_for(src, clock, duration_s):
    out, end = [], clock.now_s() + duration_s
    while clock.now_s() < end:
        out += src.read(0.05)
    return out


@pytest.mark.parametrize("name", FIFO_IMUS)
def test_fifo_overflow_is_counted_and_recovered(name):
    src, clock = opened(name)
    before = read_for(src, clock, 0.3)
    clock.sleep(3.0)  # nobody reads: every FIFO here fills in well under 3 s at 200 Hz
    after = read_for(src, clock, 0.5)
    assert src.stats.fifo_overflows >= 1
    assert src.stats.dropped_samples >= 1
    assert any(s.dropped_before > 0 for s in after)
    t = np.array([s.t_s for s in before + after])
    assert np.all(np.diff(t) > 0)
    tail = after[-20:]
    sf = src.info.scale_factors
    for s in tail:  # data after the reset are aligned and right again
        np.testing.assert_allclose(s.gyro_rad_s, VALUE.gyro_rad_s, atol=1.5 * sf["gyro_rad_s_per_lsb"])
        np.testing.assert_allclose(s.accel_m_s2, VALUE.accel_m_s2, atol=1.5 * sf["accel_m_s2_per_lsb"])
    # the gap the loss left is about the time nobody read
    k = next(i for i, s in enumerate(after) if s.dropped_before)
    gap = after[k].t_s - (after[k - 1].t_s if k else before[-1].t_s)
    assert gap > 1.0


def test_unknown_whoami_names_bus_and_address():
    bus = build_emulated_bus("mpu6050", ConstFeed(), VirtualClock())
    bus.devices[0x68].regs[0x75] = 0x00
    src = open_i2c_source(parse_uri("i2c:1:mpu6050"), bus=bus, clock=VirtualClock())
    with pytest.raises(DeviceError) as err:
        src.open()
    assert str(err.value) == "i2c:1@0x68: WHO_AM_I 0x00, expected 0x68 (mpu6050): check wiring/address"


def test_nack_names_bus_address_and_errno():
    src = open_i2c_source(parse_uri("i2c:1:bmi160@0x69"), bus=FakeI2CBus(1), clock=VirtualClock())
    with pytest.raises(DeviceError, match=r"^i2c:1@0x69: reading register 0x00 failed: .*errno 121"):
        src.open()


def test_missing_magnetometer_nacks_with_its_address():
    bus = build_emulated_bus("mpu6050", ConstFeed(), VirtualClock())
    src = open_i2c_source(parse_uri("i2c:3:mpu6050+qmc5883l"), bus=bus, clock=VirtualClock())
    with pytest.raises(DeviceError, match=r"i2c:3@0x0d"):
        src.open()


def test_missing_bus_node_is_a_one_line_device_error():
    src = open_i2c_source(parse_uri("i2c:97:mpu6050"))
    with pytest.raises(DeviceError, match=r"i2c:97: /dev/i2c-97"):
        src.open()


@pytest.mark.parametrize("text", ["i2c:1", "i2c:1:nochip", "i2c:1:mpu6050+nomag", "i2c:1:mpu6050@zz",
                                  "i2c:1:mpu6050@0x99"])
def test_bad_i2c_uri_names_itself(text):
    with pytest.raises(DeviceError, match=re.escape(repr(text))):
        open_i2c_source(parse_uri(text))


def test_bursts_over_32_bytes_use_i2c_rdwr():
    src, clock = opened("mpu6050")
    read_for(src, clock, 0.3)
    bus = src.emulated_bus
    assert src.transport.rdwr_transfers > 0 and bus.rdwr_calls == src.transport.rdwr_transfers
    assert bus.rdwr_read_bytes > 32 * bus.rdwr_calls - 1
    with pytest.raises(ValueError):
        bus.read_i2c_block_data(0x68, 0x74, 33)


@pytest.mark.parametrize("name", FIFO_IMUS)
def test_range_and_odr_configuration_change_the_scale(name):
    small, _ = opened(name, odr=100, gyro_dps=250, accel_g=2)
    big, clock = opened(name, odr=400, gyro_dps=2000, accel_g=16)
    ratio_g = big.info.scale_factors["gyro_rad_s_per_lsb"] / small.info.scale_factors["gyro_rad_s_per_lsb"]
    ratio_a = big.info.scale_factors["accel_m_s2_per_lsb"] / small.info.scale_factors["accel_m_s2_per_lsb"]
    assert ratio_g == pytest.approx(8.0, rel=0.01) and ratio_a == pytest.approx(8.0, rel=0.01)
    assert big.info.gyro_range_dps == 2000 and big.info.accel_range_g == 16
    assert small.info.odr_hz == pytest.approx(100, rel=0.1) and big.info.odr_hz == pytest.approx(400, rel=0.3)
    samples = read_for(big, clock, 0.3)
    d = np.diff([s.t_s for s in samples])
    assert np.median(d) == pytest.approx(1 / big.info.odr_hz, rel=0.01)
    sf = big.info.scale_factors
    s = samples[-1]
    np.testing.assert_allclose(s.gyro_rad_s, VALUE.gyro_rad_s, atol=1.5 * sf["gyro_rad_s_per_lsb"])
    np.testing.assert_allclose(s.accel_m_s2, VALUE.accel_m_s2, atol=1.5 * sf["accel_m_s2_per_lsb"])


def test_fast_chip_oscillator_is_followed_within_the_jitter_bound():
    src, clock = opened("icm42688", rate_scale=1.02)
    samples = read_for(src, clock, 3.0)
    d = np.diff([s.t_s for s in samples])
    assert np.median(d[-200:]) == pytest.approx(1 / (200 * 1.02), rel=0.005)
    assert d.min() >= 0.96 / 200 - 1e-9 and d.max() <= 1.04 / 200 + 1e-9


def test_asleep_chip_returns_frozen_data_and_empty_fifo():
    clock = VirtualClock()
    bus = build_emulated_bus("mpu6050", ConstFeed(), clock)
    clock.sleep(1.0)
    assert bus.read_i2c_block_data(0x68, 0x3B, 14) == [0] * 14
    assert bus.read_i2c_block_data(0x68, 0x72, 2) == [0, 0]
    bus.write_byte_data(0x68, 0x6B, 0x01)  # wake
    clock.sleep(0.01)
    assert bus.read_i2c_block_data(0x68, 0x3B, 14) != [0] * 14
    assert bus.read_byte_data(0x68, 0x3A) & 0x01  # data ready, cleared on read
    assert not bus.read_byte_data(0x68, 0x3A) & 0x01


def test_ak8963_only_answers_in_bypass_and_latches_until_st2():
    clock = VirtualClock()
    bus = build_emulated_bus("mpu9250", ConstFeed(), clock)
    with pytest.raises(OSError):
        bus.read_byte_data(0x0C, 0x00)
    bus.write_byte_data(0x68, 0x37, 0x02)
    assert bus.read_byte_data(0x0C, 0x00) == 0x48
    bus.write_byte_data(0x0C, 0x0A, 0x0F)
    asa = bus.read_i2c_block_data(0x0C, 0x10, 3)
    assert asa == [176, 177, 165]
    bus.write_byte_data(0x0C, 0x0A, 0x16)
    clock.sleep(0.035)  # three measurements at 100 Hz, none read out
    st1 = bus.read_byte_data(0x0C, 0x02)
    assert st1 & 0x01 and st1 & 0x02  # DRDY + DOR
    bus.read_i2c_block_data(0x0C, 0x02, 8)  # ends on ST2: releases
    assert bus.read_byte_data(0x0C, 0x02) == 0


def test_icm20948_banks_and_lis3mdl_multi_read_bit():
    clock = VirtualClock()
    bus = build_emulated_bus("icm20948", ConstFeed(), clock)
    assert bus.read_byte_data(0x69, 0x00) == 0xEA
    bus.write_byte_data(0x69, 0x7F, 0x20)  # bank 2
    assert bus.read_byte_data(0x69, 0x00) == 0x00  # GYRO_SMPLRT_DIV
    assert bus.read_byte_data(0x69, 0x7F) == 0x20
    st = build_emulated_bus("lsm6dsox+lis3mdl", ConstFeed(), clock)
    assert st.read_i2c_block_data(0x1C, 0x0F, 3) == [0x3D] * 3  # no SUB bit 7: same register
    assert st.read_i2c_block_data(0x1C, 0x20, 3) == [0x10] * 3
    assert st.read_i2c_block_data(0x1C, 0xA0, 3) == [0x10, 0x00, 0x03]  # CTRL_REG1..3 reset values


def test_scan_finds_chips_by_whoami():
    clock = VirtualClock()
    found = scan_bus(build_emulated_bus("mpu6050+qmc5883l", ConstFeed(), clock), 1)
    assert [(c["chip"], c["addr"]) for c in found] == [("mpu6050", 0x68), ("qmc5883l", 0x0D)]
    found = scan_bus(build_emulated_bus("icm20948", ConstFeed(), clock), 2)
    assert found[0]["uri"] == "i2c:2:icm20948@0x69" and found[0]["contains"] == "ak09916"
    assert [c["chip"] for c in scan_bus(build_emulated_bus("bmi160", ConstFeed(), clock), 1)] == ["bmi160"]
    assert list_i2c_buses("/nonexistent/i2c-*") == []


def test_registry_opens_emulators_through_the_hardware_source():
    clock = VirtualClock()
    src = open_source("emu:mpu6050+hmc5883l", feed=ConstFeed(), clock=clock)
    src.open()
    samples = read_for(src, clock, 0.2)
    assert samples and type(src).__name__ == "I2CSource"
    assert src.info.chip == "mpu6050+hmc5883l" and src.info.extra["mag_odr_hz"] == 75.0


def test_decoders_count_skip_frames_invalid_packets_and_pair_by_slot():
    ga = bytes([0x8C]) + np.array([1, 2, 3, 4, 5, 6], "<i2").tobytes()
    b = decode_bmi160_fifo(bytes([0x40, 7]) + ga + ga + bytes([0x80, 0]), 1.0, 1.0, 25.0)
    assert b.skipped == 7 and len(b) == 2 and b.gyro_rad_s[0].tolist() == [1, 2, 3]
    p = np.zeros(3, dtype=PACKET_DTYPE)
    p["header"] = [0x68, 0x80, 0x68]
    p["accel"][1:] = -32768
    p["gyro"][2] = -32768
    p["accel"][2] = 5
    out = decode_icm42688_fifo(p.tobytes(), 1.0, 1.0)
    assert len(out) == 1 and out.invalid == 2
    # gyro/accel of slot 1 arrive with a temperature word and an unknown tag between them
    def word(tag, slot, xyz):
        return bytes([(tag << 3) | (slot << 1)]) + np.array(xyz, "<i2").tobytes()
    buf = word(1, 0, [1, 1, 1]) + word(2, 0, [2, 2, 2]) + word(1, 1, [3, 3, 3]) + word(3, 1, [512, 0, 0]) \
        + word(0x1F, 1, [0, 0, 0]) + word(2, 1, [4, 4, 4])
    out = decode_lsm6dsox_fifo(buf, 1.0, 1.0)
    assert out.gyro_rad_s[:, 0].tolist() == [1, 3] and out.accel_m_s2[:, 0].tolist() == [2, 4]
    assert out.invalid == 1 and out.temp_C[1] == 27.0 and out.temp_after_C == 27.0


def test_bench_decoders_reports_every_chip():
    rates = bench_decoders(min_time_s=0.005)
    assert set(rates) >= {"mpu6050", "icm20948", "icm42688", "lsm6dsox", "bmi160", "ak8963", "ak09916",
                          "lis3mdl", "qmc5883l", "hmc5883l"}
    assert all(r > 0 for r in rates.values())
    print({k: round(v) for k, v in rates.items()})
