"""gyrocal live end to end: the virtual dev board (emu:bridge) and an I2C emulator, headless."""

from __future__ import annotations

import importlib.util
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from app.cli import main
from app.estimates import ESTIMATE_COLUMNS

ROOT = Path(__file__).resolve().parents[1]


def read_estimates(path):
    lines = Path(path).read_text().splitlines()
    assert lines[0].split(",") == ESTIMATE_COLUMNS
    rows = [ln.split(",") for ln in lines[1:]]
    t = np.array([float(r[0]) for r in rows])
    b = np.array([[float(v) for v in r[1:4]] for r in rows])
    s = np.array([[float(v) for v in r[4:7]] for r in rows])
    return t, b, s


@pytest.fixture(autouse=True)
def no_saved_calibrations(tmp_path, monkeypatch):
    # live starts from the device's saved calibration: keep the user's config folder out of tests
    monkeypatch.setenv("GYROCAL_CONFIG_DIR", str(tmp_path / "config"))


def test_live_bridge_headless_estimates(tmp_path):
    out = tmp_path / "est.csv"
    r = subprocess.run([sys.executable, "-m", "app.cli", "live", "--device", "emu:bridge", "--duration", "6",
                        "--headless", "--estimates", str(out), "--inject-gyro-bias-dps", "1,-2,0.5"],
                       cwd=ROOT, capture_output=True, text=True, timeout=120, env=dict(os.environ))
    assert r.returncode == 0, r.stderr
    assert "samples/s" in r.stdout and "CRC errors 0" in r.stdout and "dropped" in r.stdout
    t, b, s = read_estimates(out)
    assert t.size >= 10 * 4 and np.all(np.diff(t) > 0)
    assert np.all(s > 0) and np.all(np.isfinite(b))
    # 6 s of a mixed walk: the estimate must be consistent with its own sigma around the injected
    # bias (plus the simulator's turn-on bias of up to 1 deg/s), and something must have been learnt
    b_dps, s_dps = np.degrees(b[-1]), np.degrees(s[-1])
    inj = np.array([1.0, -2.0, 0.5])
    assert np.all(np.abs(b_dps - inj) <= 3 * s_dps + 1.0), (b_dps, s_dps)
    assert s_dps.min() < 0.5, s_dps


@pytest.mark.parametrize("name", ["icm20948"])
def test_live_i2c_emulator_headless(tmp_path, capsys, name):
    if importlib.util.find_spec("drivers.emul.i2c_emulators") is None:
        pytest.skip("drivers.emul.i2c_emulators (I2C register emulators) not present")
    out = tmp_path / "est.csv"
    rec = tmp_path / "r.mcap"
    rc = main(["live", "--device", f"emu:{name}", "--duration", "4", "--headless", "--estimates", str(out),
               "--record", str(rec)])
    text = capsys.readouterr().out
    assert rc == 0
    assert "samples/s" in text
    t, b, s = read_estimates(out)
    assert t.size >= 10 * 3
    from app.recorder import read_recording_mcap

    r = read_recording_mcap(rec)
    assert r.meta["device"]["chip"].lower().startswith("icm")
    assert r.mag_uT is not None and np.isfinite(r.mag_uT).any()  # the AK09916 behind the ICM-20948
    assert 150 < r.rate_hz < 250


def test_live_bad_device_is_one_line_exit_2(capsys):
    rc = main(["live", "--device", "emu:nosuchchip", "--duration", "1", "--headless"])
    err = capsys.readouterr().err
    assert rc == 2 and "emu:nosuchchip" in err and err.count("\n") == 1
    rc = main(["live", "--device", "serial:/dev/gyrocal-none", "--duration", "1", "--headless"])
    err = capsys.readouterr().err
    assert rc == 2 and "/dev/gyrocal-none" in err and err.count("\n") == 1
