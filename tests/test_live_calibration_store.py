"""Saved calibrations: per-device JSON in the config folder, restored as the filter's prior."""

from __future__ import annotations

import json
import math
import time

import numpy as np
import pytest

from app.calibration_store import CalibrationStore, device_id
from app.pipeline import Pipeline, open_device
from drivers.clock import VirtualClock
from drivers.errors import InputFormatError
from drivers.source import DeviceInfo
from estimator.calibrator import CalibratorConfig
from tests.test_view import fake_state

DEG = math.pi / 180.0


def test_device_id_prefers_serial_then_usb_ids():
    assert device_id(DeviceInfo("hid:ds4", "hid", "DS4", serial="ab:cd")) == "hid_DS4_ab-cd"
    usb = DeviceInfo("hid:054c:09cc", "hid", "DS4", extra={"vendor_id": 0x054C, "product_id": 0x09CC})
    assert device_id(usb) == "hid_DS4_054c-09cc"
    assert device_id(DeviceInfo("emu:bridge", "bridge", "MPU-6050")) == "bridge_MPU-6050_emu-bridge"


def test_save_load_prior_round_trip(tmp_path):
    store = CalibrationStore(tmp_path)
    info = DeviceInfo("emu:x", "drv", "chip", serial="S1")
    st = fake_state(10.0, bias=(0.02, -0.01, 0.003), sigma=(0.001, 0.001, 0.002))
    path = store.save(info, st, inject_dps=(1.0, 0.0, 0.0))
    assert path.parent == tmp_path / "calibrations" and path.name == "drv_chip_S1.json"
    doc = store.load(info)
    assert np.allclose(doc["gyro_bias_rad_s"], [0.02 - DEG, -0.01, 0.003])  # injected part removed
    cfg = CalibratorConfig()
    b, s = store.prior(info, cfg, now_unix_s=doc["saved_unix_s"])
    assert np.allclose(b, doc["gyro_bias_rad_s"]) and min(s) >= 0.05 * DEG - 1e-15
    _, s_day = store.prior(info, cfg, now_unix_s=doc["saved_unix_s"] + 86400)
    assert all(a > c for a, c in zip(s_day, s))  # an old calibration is trusted less
    assert store.load(DeviceInfo("emu:x", "drv", "chip", serial="S2")) is None
    new = store.apply_prior(cfg, info)
    assert new.prior_gyro_bias_rad_s == b
    assert store.apply_prior(cfg, DeviceInfo("emu:y", "drv", "chip")) is cfg


def test_damaged_file_names_the_file(tmp_path):
    store = CalibrationStore(tmp_path)
    info = DeviceInfo("emu:x", "drv", "chip")
    store.path_for(info).parent.mkdir(parents=True)
    store.path_for(info).write_text("{not json")
    with pytest.raises(InputFormatError, match="drv_chip_emu-x.json"):
        store.load(info)
    store.path_for(info).write_text(json.dumps({"format": "gyrocal-calibration", "gyro_bias_rad_s": [1, 2],
                                                "gyro_bias_sigma_rad_s": [1, 1, 1]}))
    with pytest.raises(InputFormatError, match="3 finite numbers"):
        store.load(info)


def test_pipeline_starts_from_saved_prior(tmp_path):
    store = CalibrationStore(tmp_path)
    src, _ = open_device("emu:mpu6050", duration_s=60, clock=VirtualClock())
    seen = {}

    def configure(cfg, info):
        seen["info"] = info
        store.save(info, fake_state(1.0, bias=(0.05, 0.0, 0.0), sigma=(1e-4,) * 3))
        return store.apply_prior(cfg, info)

    p = Pipeline(src, configure=configure).start()
    deadline = time.monotonic() + 10
    while p.last_state is None and time.monotonic() < deadline:
        time.sleep(0.02)
    first = p.last_state
    p.stop()
    assert seen["info"].chip == "mpu6050"  # called after open: the device said who it is
    assert p.config.prior_gyro_bias_rad_s[0] == pytest.approx(0.05)
    assert first.gyro_bias_rad_s[0] > 0.03  # the filter starts at the saved bias, not at zero
