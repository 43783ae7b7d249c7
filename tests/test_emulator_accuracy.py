"""Issue #3, "How good it must be": an emulated device gives the calibrator the same accuracy (within
0.02 deg/s) as replaying the simulator's samples directly, for one I2C chip with a magnetometer, one
HID pad and the virtual dev board (``emu:bridge``). The full 60 s table over every emulator is
``python -m benchmarks.devices``."""

from __future__ import annotations

import numpy as np
import pytest

from benchmarks.devices import AGREEMENT_DPS, INJECT_DPS, OBSERVED_SIGMA_DPS, compare_device, hold_walk

DURATION_S = 40.0
SEED = 2


@pytest.fixture(scope="module")
def walk():
    return hold_walk(DURATION_S, SEED)


@pytest.mark.parametrize("name", ["mpu9250", "dualsense", "bridge"])
def test_device_path_matches_direct_replay(walk, name):
    r = compare_device(name, DURATION_S, SEED, INJECT_DPS, walk=walk)
    # every sample reached the calibrator, on a clean link
    assert r["dropped"] == 0 and r["calibrator_skipped_batches"] == 0 and r["non_increasing"] == 0
    assert r["has_mag"] == (name == "mpu9250")
    # scaling and axes: after aligning the clocks the device's gyro is the feed's to within its
    # quantisation (an axis swap, sign or scale error would leave degrees per second here)
    assert r["gyro_rms_vs_feed_dps"] < 0.05
    # both paths were scored at the same instant of the walk
    assert abs(r["t_eval_device_s"] - r["t_eval_direct_s"]) < 0.11
    obs = r["observed"]
    assert obs.sum() >= 2, r["sigma_direct_dps"]
    assert np.all(r["sigma_direct_dps"][obs] < OBSERVED_SIGMA_DPS)
    # the injected +3/-3/+3 deg/s was found by both paths (the simulator's own bias is <= 1 deg/s)
    assert np.all(np.abs(r["err_direct_dps"][obs]) < 0.1) and np.all(np.abs(r["err_device_dps"][obs]) < 0.1)
    assert np.all(np.abs(r["diff_dps"][obs]) <= AGREEMENT_DPS), r["diff_dps"]
