"""Unplug and replug with ReconnectingSource, on the real HID and serial drivers over emulators."""

import numpy as np
import pytest

from drivers.clock import VirtualClock
from drivers.errors import DeviceError
from drivers.feed import ArrayFeed
from drivers.reconnect import ReconnectingSource
from drivers.registry import open_source

G0 = 9.80665


def feed(duration_s=120.0):
    t = np.arange(0.0, duration_s, 0.01)
    ones = np.ones((len(t), 1))
    return ArrayFeed(t, ones * (0.01, -0.02, 0.03), ones * (0.0, 0.0, G0), ones * (20.0, 0.0, 40.0))


def run(src, n_reads, timeout_s=0.05):
    out = []
    for _ in range(n_reads):
        out += src.read(timeout_s)
    return out


@pytest.mark.parametrize("name", ["ds4", "switch-pro", "witmotion"])
def test_unplug_replug_keeps_time_monotonic_and_counts(name):
    clock = VirtualClock()
    f = feed()
    made = []

    def factory():
        src = open_source(f"emu:{name}", feed=f, clock=clock)
        made.append(src)
        return src

    rs = ReconnectingSource(factory, clock=clock, backoff_s=(0.1, 0.2, 0.5))
    rs.open()
    before = run(rs, 20)
    assert before
    made[-1].emulator.unplug()
    t_unplug = clock.now_s()
    during = run(rs, 3)  # the error is absorbed; nothing is returned while away
    after = []
    for _ in range(200):
        after += rs.read(0.05)
        if len(after) > 50:
            break
    assert rs.stats.reconnects == 1 and len(made) == 2
    assert isinstance(rs.last_error, DeviceError)
    t = np.array([s.t_s for s in before + during + after])
    assert np.all(np.diff(t) > 0)
    first_new = (during + after)[0]
    assert first_new.t_s - before[-1].t_s > 0.1  # the outage lasted at least the first backoff
    assert first_new.dropped_before > 0 and rs.stats.dropped_samples >= first_new.dropped_before
    assert rs.stats.samples == len(before) + len(during) + len(after)
    assert clock.now_s() > t_unplug


def test_backoff_sequence_while_the_device_stays_away():
    clock = VirtualClock()
    attempts = []

    class Gone:
        def __init__(self):
            self.info = None

        def open(self):
            attempts.append(clock.now_s())
            raise DeviceError("serial:/dev/ttyUSB0: cannot open /dev/ttyUSB0 (No such file)")

    calls = {"n": 0}
    first = open_source("emu:ds4", feed=feed(), clock=clock)

    def factory():
        calls["n"] += 1
        return first if calls["n"] == 1 else Gone()

    rs = ReconnectingSource(factory, clock=clock, backoff_s=(0.1, 0.2, 0.5, 1.0))
    rs.open()
    rs.read(0.05)
    first.emulator.unplug()
    t0 = clock.now_s()
    for _ in range(100):
        rs.read(0.05)
    gaps = np.diff([t0] + attempts)
    assert gaps[:4] == pytest.approx([0.1, 0.2, 0.5, 1.0], abs=0.06)
    assert np.all(gaps[4:] == pytest.approx(1.0, abs=0.06))
    assert "ttyUSB0" in str(rs.last_error) and rs.stats.reconnects == 0
