"""The whole serial path: C firmware on the virtual board -> pty -> pyserial -> BridgeSource."""

from __future__ import annotations

import math
import os
import threading
import time

import numpy as np
import pytest

from drivers.clock import VirtualClock
from drivers.errors import DeviceError
from drivers.feed import ArrayFeed
from drivers.registry import open_source
from drivers.serial.bridge import BridgeSource
from firmware_bridge.codec import axis_code
from drivers.emul.serial_virtual_board import VirtualBoard, open_virtual_board_source

from .ptys import raw_pty

GYRO_LSB = math.radians(1 / 16.4)  # rad/s per count at +-2000 dps (firmware default)
ACCEL_LSB = 9.80665 / 4096  # m/s^2 per count at +-8 g
ROTATED = (axis_code(1, False), axis_code(0, True), axis_code(2, False))  # chip turned 90 deg about z


def spinning_feed(duration_s: float = 60.0) -> ArrayFeed:
    """Gravity plus a tilt, and a fast sinusoidal rotation: values change ~1 LSB per 10 us."""
    t = np.arange(0.0, duration_s, 0.001)
    w = 2 * np.pi * 2.0
    gyro = np.stack([10 * np.sin(w * t), 0.3 + 0 * t, -0.2 + 2 * np.cos(w * t)], axis=1)
    accel = np.stack([0.5 + 0 * t, -0.3 + 0 * t, 9.7 + 0 * t], axis=1)
    return ArrayFeed(t, gyro, accel, temp_C=25.0 + 0.1 * t)


def read_n(src, n: int, limit: int = 500) -> list:
    out = []
    for _ in range(limit):
        out += src.read(0.5)
        if len(out) >= n:
            return out
    raise AssertionError(f"only {len(out)} samples")


def test_samples_match_the_feed_in_si_units_body_frame_and_time():
    feed = spinning_feed()
    src = open_virtual_board_source("bridge", None, feed=feed, realtime=False, axis_map=ROTATED)
    try:
        src.open()
        assert src.info.chip == "MPU-6050" and src.info.extra["who_am_i"] == 0x68
        assert src.info.odr_hz == 200.0 and src.info.extra["axis_map"] == list(ROTATED)
        samples = read_n(src, 2000)
    finally:
        src.close()
    t = np.array([s.t_s for s in samples])
    assert np.all(np.diff(t) == pytest.approx(0.005, abs=1e-9))
    assert all(s.dropped_before == 0 for s in samples)
    for s in samples:
        v = feed.at(s.t_s)  # device time == feed time (board clock starts at 0, no drift)
        # 0.5 LSB rounding in the chip model + float32 scale; a wrong axis, sign, scale or a
        # timestamp off by more than ~10 us would exceed this
        assert np.allclose(s.gyro_rad_s, v.gyro_rad_s, atol=0.6 * GYRO_LSB, rtol=1e-6)
        assert np.allclose(s.accel_m_s2, v.accel_m_s2, atol=0.6 * ACCEL_LSB, rtol=1e-6)
        assert abs(s.temp_C - v.temp_C) <= 0.6 / 340


def test_commands_change_scale_and_rate_on_the_fly():
    feed = spinning_feed()
    src = open_virtual_board_source("bridge", None, feed=feed, realtime=False)
    try:
        src.open()
        read_n(src, 50)
        reply = src.set_ranges(500, 4)
        assert reply.result == 0 and src.info.gyro_range_dps == 500 and src.info.accel_range_g == 4
        assert src.hello.gyro_scale_rad_s == pytest.approx(math.radians(1 / 65.5), rel=1e-6)
        reply = src.set_odr(100)
        assert reply.value == 100.0 and src.info.odr_hz == 100.0
        src.read(0.5)  # flush samples taken before the change
        samples = read_n(src, 300)[-200:]
        assert np.allclose(np.diff([s.t_s for s in samples]), 0.010)
        for s in samples:
            v = feed.at(s.t_s)
            # +-500 dps: 10 rad/s peaks are 573 dps -> saturate at 32767 counts
            expected = np.clip(v.gyro_rad_s, -32768 * math.radians(1 / 65.5), 32767 * math.radians(1 / 65.5))
            assert np.allclose(s.gyro_rad_s, expected, atol=0.6 * math.radians(1 / 65.5))
        with pytest.raises(DeviceError, match="SET_RANGES refused: BAD_VALUE"):
            src.set_ranges(300, 0)
        src.stop()
        src.read(0.2)
        assert src.read(0.3) == []
        src.start()
        assert read_n(src, 10)
    finally:
        src.close()


def test_device_clock_wrap_keeps_time_monotonic_and_uniform():
    start = (1 << 32) - 1_500_000  # the u32 us counter wraps 1.5 s after power-up
    src = open_virtual_board_source("bridge", None, feed=spinning_feed(), realtime=False,
                                    start_time_us=start)
    try:
        src.open()
        samples = read_n(src, 800)
    finally:
        src.close()
    t = np.array([s.t_s for s in samples])
    assert t[0] < 4294.967296 < t[-1]  # crossed the wrap
    assert np.allclose(np.diff(t), 0.005, atol=1e-9)


class CappedClock(VirtualClock):
    """Virtual time up to ``cap_s``, then 10 ms of real time per sleep: the board cannot run away."""

    def __init__(self, cap_s: float) -> None:
        super().__init__()
        self.cap_s = cap_s

    def sleep(self, duration_s: float) -> None:
        if self.now_s() + duration_s > self.cap_s:
            time.sleep(0.01)
        else:
            super().sleep(duration_s)


def test_realtime_board_drops_are_reported_as_dropped_samples():
    # realtime pacing on a virtual clock: the board outruns the reader and its TX buffer fills,
    # so the firmware drops frames; each loss must show up as dropped_before with the right count
    clock = CappedClock(60.0)
    src = open_virtual_board_source("bridge", None, feed=spinning_feed(600.0), clock=clock,
                                    realtime=True)
    try:
        src.open()
        samples = read_n(src, 100)
        for _ in range(3000):  # stop reading until 60 s of board time passed: the pty fills up
            if clock.now_s() >= clock.cap_s:
                break
            time.sleep(0.01)
        for _ in range(20):
            samples += src.read(0.1)
    finally:
        src.close()
    dropped = sum(s.dropped_before for s in samples)
    for a, b in zip(samples, samples[1:]):
        assert b.t_s - a.t_s == pytest.approx(0.005 * (1 + b.dropped_before), abs=1e-9)
        assert b.seq == a.seq + 1 + b.dropped_before
    assert dropped > 0
    assert src.stats.dropped_samples >= dropped


def test_unplug_raises_device_error_and_replug_works():
    with VirtualBoard(spinning_feed(), realtime=False) as board:
        src = BridgeSource(board.port_path)
        src.open()
        assert read_n(src, 20)
        board.unplug()
        with pytest.raises(DeviceError, match=board.port_path):
            for _ in range(100):
                src.read(0.1)
        src.close()
        board.replug()
        src.open()
        samples = read_n(src, 20)
        assert samples[0].t_s < 1.0  # the board rebooted
        src.close()


def test_registry_uri_opens_the_virtual_board():
    src = open_source("emu:bridge?spf=4", feed=spinning_feed(), realtime=False)
    try:
        src.open()
        assert src.info.uri == "emu:bridge" and src.info.extra["samples_per_frame"] == 4
        assert read_n(src, 20)
    finally:
        src.close()
    assert not src.board.running


def test_silent_port_gives_one_line_error_naming_it():
    with raw_pty() as (_, port):
        src = BridgeSource(port)
        src.HELLO_TIMEOUT_S = 0.3
        with pytest.raises(DeviceError, match=f"serial:{port}: no HELLO"):
            src.open()


def _board_answering_late(master: int, hello_flags_clear: int = 0, hello_flags_set: int = 0) -> threading.Thread:
    """A board on ``master`` that streams one IMU batch before it answers the host's REQUEST_HELLO,
    then one after: what a host sees that stalls between opening the port and reading."""
    from dataclasses import replace

    from firmware_bridge import codec
    from firmware_bridge.gen_vectors import vector_messages

    hello = vector_messages()[0][2]
    hello = replace(hello, flags=(hello.flags & ~hello_flags_clear) | hello_flags_set)
    batch = codec.ImuBatch(5000, False, True, tuple((100 * i, -i, 4096, 16 * i, -16, 3, -3400) for i in range(8)))

    def run():
        os.read(master, 64)  # the host has opened the port, flushed it and asked for HELLO
        os.write(master, b"\x00" + codec.encode_message(batch, 5, 1000) + codec.encode_message(hello, 6, 2000)
                 + codec.encode_message(batch, 7, 41000))

    th = threading.Thread(target=run, daemon=True)
    th.start()
    return th


@pytest.mark.parametrize("reboot", [False, True])
def test_batches_before_the_first_hello_are_scaled_when_it_comes(reboot):
    from firmware_bridge.codec import HelloFlags

    with raw_pty() as (master, port):
        th = _board_answering_late(master, hello_flags_clear=0 if reboot else HelloFlags.BOOT,
                                   hello_flags_set=HelloFlags.BOOT if reboot else 0)
        src = BridgeSource(port)
        src.open()
        th.join(2.0)
        got = read_n(src, 16 if not reboot else 8, limit=40)
        src.close()
    if reboot:  # the first batch came from before the board's reset: lost, and counted
        assert len(got) == 8 and src.stats.dropped_samples == 8
    else:  # nothing lost: the early batch is scaled with the HELLO that followed it, in order
        assert len(got) == 16 and src.stats.dropped_samples == 0
        assert [s.seq for s in got] == list(range(16))
        assert got[1].t_s > got[0].t_s and got[8].t_s > got[7].t_s
        assert got[3].gyro_rad_s[1] == pytest.approx(-16 * 3 * 0.0010642251, rel=1e-6)  # axis map: body y = -x


def test_missing_port_names_it():
    with pytest.raises(DeviceError, match="serial:/dev/does-not-exist: cannot open"):
        BridgeSource("/dev/does-not-exist").open()
