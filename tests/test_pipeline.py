"""Pipeline: fan-out to listeners, slow listeners never stall sampling, the recorder never drops,
errors from the source end the run and are re-raised, reset and bias injection."""

from __future__ import annotations

import math
import time

import numpy as np
import pytest

from app.listener import Listener, ThreadedListener
from app.pipeline import Pipeline, open_device, samples_to_arrays
from drivers.clock import VirtualClock
from drivers.errors import DeviceError
from drivers.sample import ImuSample
from estimator.calibrator import CalibratorConfig


def _wait_for(cond, timeout_s=20.0):
    deadline = time.monotonic() + timeout_s
    while not cond() and time.monotonic() < deadline:
        time.sleep(0.02)
    return cond()


class Collect(Listener):
    def __init__(self, delay_s=0.0):
        self.samples, self.states, self.stopped, self.delay_s = 0, [], False, delay_s
        self.errors = []

    def on_samples(self, samples):
        self.samples += len(samples)

    def on_state(self, state):
        if self.delay_s:
            time.sleep(self.delay_s)
        self.states.append(state)

    def on_error(self, exc):
        self.errors.append(exc)

    def stop(self):
        self.stopped = True


def fast_source(name="mpu6050"):
    # the I2C emulator on a virtual clock: the real driver, as fast as the CPU allows
    src, _ = open_device(f"emu:{name}", duration_s=60, clock=VirtualClock())
    return src


def test_slow_listener_does_not_stall_sampling_and_sees_everything():
    fast, slow = Collect(), Collect(delay_s=0.02)
    wrapped = ThreadedListener(slow, "slow")
    p = Pipeline(fast_source(), listeners=[fast, wrapped]).start()
    # far more than a 20 ms/epoch consumer could keep up with (waited for, not slept: CI may be slow)
    assert _wait_for(lambda: p.stats.samples > 2000 and wrapped.max_backlog > 10)
    p.stop()
    assert fast.stopped and slow.stopped
    assert fast.samples == p.stats.samples
    # the threaded listener drained its queue at stop: it saw every state, in order
    assert len(slow.states) == len(fast.states) == p.stats.epochs > 0
    assert wrapped.max_backlog > 10
    assert all(a.t_s < b.t_s for a, b in zip(slow.states, slow.states[1:]))


def test_recorder_gets_every_sample(tmp_path):
    from app.recorder import McapRecorder, read_recording_mcap

    src = fast_source()
    rec = McapRecorder(tmp_path / "r.mcap", source=src)
    p = Pipeline(src, listeners=[ThreadedListener(rec, "recorder")]).start()
    time.sleep(1.0)
    p.stop()
    r = read_recording_mcap(tmp_path / "r.mcap")
    assert rec.samples_written == p.stats.samples == len(r) > 1000
    assert rec.states_written == p.stats.epochs
    assert r.meta["device"]["chip"] == "mpu6050"


def test_injected_bias_reaches_calibrator_not_listeners():
    class Grab(Listener):
        first = None

        def on_samples(self, s):
            self.first = self.first or s[0]

    g = Grab()
    p = Pipeline(fast_source(), listeners=[g], inject_gyro_bias_dps=(3.0, 0.0, 0.0)).start()
    try:
        # the simulated x bias is ~0.5 deg/s; with the +3 injected the calibrator heads for ~3.5. A
        # loaded machine may make the free-running virtual source outrun the calibrator (which then
        # skips batches by design), so only ask that the estimate clearly left the raw value.
        assert _wait_for(lambda: p.last_state is not None and np.degrees(p.last_state.gyro_bias_rad_s[0]) > 1.5)
    finally:
        p.stop()
    assert abs(g.first.gyro_rad_s[0]) < np.radians(1.5)  # raw: the simulated bias is well under 1 deg/s
    assert np.degrees(p.last_state.gyro_bias_rad_s[0]) > 1.5


class FailingSource:
    def __init__(self, after):
        from drivers.source import DeviceInfo, LinkStats

        self.info, self.stats, self.after, self.k = DeviceInfo("test:fail", "test", "none"), LinkStats(), after, 0
        self.closed = False

    def open(self):
        pass

    def read(self, timeout_s):
        self.k += 1
        if self.k > self.after:
            raise DeviceError("test:fail: unplugged")
        t = self.k * 0.01
        return [ImuSample(t, (0.01, 0.0, 0.0), (0.0, 0.0, 9.81), None, 25.0, time.monotonic_ns(), self.k)]

    def close(self):
        self.closed = True


def test_source_error_ends_run_and_is_reraised():
    c = Collect()
    src = FailingSource(after=100)
    p = Pipeline(src, listeners=[c]).start()
    assert p.wait(10.0)
    with pytest.raises(DeviceError, match="unplugged"):
        p.stop()
    assert src.closed and c.stopped and c.samples == 100
    assert len(c.errors) == 1 and c.states  # the calibrator finished its last epoch


def test_non_increasing_times_are_skipped_for_the_calibrator():
    class Dup(FailingSource):
        def read(self, timeout_s):
            out = super().read(timeout_s)
            return out + out  # every sample twice

    p = Pipeline(Dup(after=60)).start()
    p.wait(10.0)
    with pytest.raises(DeviceError):
        p.stop()
    assert p.stats.non_increasing == 60 and p.stats.calibrator_samples == 60


def test_reset_filter_starts_over():
    c = Collect()
    p = Pipeline(fast_source(), listeners=[c]).start()
    try:
        prior = math.radians(CalibratorConfig().gyro_bias_sigma0_dps)
        # conditions, not sleeps: a loaded CI machine may run the calibrator late
        assert _wait_for(lambda: c.states and c.states[-1].gyro_bias_sigma_rad_s[0] < 0.5 * prior)
        n = len(c.states)
        p.reset_filter()
        assert _wait_for(lambda: any(s.gyro_bias_sigma_rad_s[0] > 0.9 * prior for s in c.states[n:]))
    finally:
        p.stop()
    sig = np.array([s.gyro_bias_sigma_rad_s[0] for s in c.states])
    # after a reset the uncertainty jumps back to the prior
    assert np.any(np.diff(sig) > 0.5 * sig.max())


def test_samples_to_arrays_marks_missing_mag_and_temp():
    s = [ImuSample(0.0, (1, 2, 3), (4, 5, 6), (7, 8, 9), 20.0), ImuSample(0.01, (1, 2, 3), (4, 5, 6))]
    t, g, a, m, temp = samples_to_arrays(s)
    assert m[0].tolist() == [7, 8, 9] and np.isnan(m[1]).all() and np.isnan(temp[1]) and temp[0] == 20.0
