"""Tyrex Android recording folders (the shared Nexus 5 walks and calibration recordings)."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest

from app.io import describe, detect_format, load_recording, read_tyrex_android
from drivers.errors import InputFormatError

ROOT = Path(__file__).resolve().parents[2] / "shared" / "data" / "real" / "tyrex-attitude-smartphones" / "android"
if not ROOT.is_dir():
    ROOT = Path("/work/shared/data/real/tyrex-attitude-smartphones/android")
pytestmark = pytest.mark.skipif(not ROOT.is_dir(), reason="shared Tyrex data not present")

WALKS = {
    "Thibaud_Nexus5_NoDist_Texting": "hold",
    "Thibaud_Nexus5_NoDist_Phoning": "ear",
    "Thibaud_Nexus5_NoDist_Swinging": "dangling",
    "Thibaud_Nexus5_NoDist_FrontPocket": "pocket",
    "Thibaud_Nexus5_NoDist_BackPocket": "pocket",
}


@pytest.mark.parametrize("name,context", sorted(WALKS.items()))
def test_walks_load_with_meta(name, context):
    folder = ROOT / name
    assert detect_format(folder) == "tyrex-android"
    rec = load_recording(folder)
    raw = np.loadtxt(folder / "gyroscope.txt")
    assert rec.meta["format"] == "tyrex-android"
    assert rec.meta["context"] == context
    assert rec.meta["device"] == "LGE Nexus 5" and rec.meta["device_id"] == "03bd36a425202217"
    # Gyro time base kept; only a few samples outside the accelerometer's span dropped.
    assert raw.shape[0] - 10 <= len(rec) <= raw.shape[0]
    assert 198.0 < rec.rate_hz < 199.5
    assert np.all(np.diff(rec.t_s) > 0)
    i = int(np.searchsorted(raw[:, 0], rec.t_s[0]))
    np.testing.assert_array_equal(rec.gyro_rad_s, raw[i : i + len(rec), 1:4])
    # Android's own estimate, SOURCE.md: [+0.487, -0.228, +3.945] deg/s during the walks.
    np.testing.assert_allclose(np.degrees(rec.meta["android_bias_mean_rad_s"]), [0.487, -0.228, 3.945], atol=0.001)
    assert rec.meta["android_bias_rad_s"].shape == (len(rec), 3)
    # Magnetometer at ~50 Hz on the gyro's time base, NaN elsewhere; raw (hard iron of hundreds of uT).
    n_mag = int(np.isfinite(rec.mag_uT[:, 0]).sum())
    assert 49.0 < n_mag / rec.duration_s < 50.5
    assert np.isnan(rec.mag_uT).any(axis=1).sum() == len(rec) - n_mag
    assert rec.meta["android_hard_iron_uT"].shape == (3,)
    assert 9.0 < np.median(np.linalg.norm(rec.accel_m_s2, axis=1)) < 12.0  # swinging adds centripetal
    assert rec.meta["gaps"] == []
    line = describe(rec)
    assert "tyrex-android" in line and "Nexus 5" in line and "mag yes" in line


def test_merge_rules_on_calib_gyr():
    folder = ROOT / "calib_gyr_Nexus5_d1"
    rec = read_tyrex_android(folder / "gyroscope.txt")  # a file inside the folder stands for it
    assert rec.meta["context"] == "static"
    a = np.loadtxt(folder / "accelerometer.txt")
    m = np.loadtxt(folder / "magnetometer.txt")
    # Accelerometer: linear interpolation at the gyro timestamps.
    k = 1234
    j = int(np.searchsorted(a[:, 0], rec.t_s[k])) - 1
    w = (rec.t_s[k] - a[j, 0]) / (a[j + 1, 0] - a[j, 0])
    np.testing.assert_allclose(rec.accel_m_s2[k], (1 - w) * a[j, 1:4] + w * a[j + 1, 1:4], rtol=1e-12)
    # Magnetometer: each reading on the first gyro sample at or after it.
    r = 400
    gi = int(np.searchsorted(rec.t_s, m[r, 0], side="left"))
    assert rec.t_s[gi] >= m[r, 0] and (gi == 0 or rec.t_s[gi - 1] < m[r, 0])
    np.testing.assert_array_equal(rec.mag_uT[gi], m[r, 1:4])
    # Android's estimate changes during this file (SOURCE.md: 0.512 -> 0.653 deg/s on x).
    bx = np.degrees(rec.meta["android_bias_rad_s"][:, 0])
    assert bx[0] == pytest.approx(0.512, abs=0.002) and bx[-1] == pytest.approx(0.653, abs=0.002)
    # Lying flat screen up: specific force along +z (Android axes).
    assert rec.accel_m_s2[:, 2].mean() > 9.5


def test_bad_folder_names_file_and_line(tmp_path):
    src = ROOT / "calib_gyr_Nexus5_d1"
    dst = tmp_path / "calib_copy"
    dst.mkdir()
    for f in ("gyroscope.txt", "accelerometer.txt", "magnetometer.txt", "record.properties"):
        shutil.copy(src / f, dst / f)
    lines = (dst / "gyroscope.txt").read_text().splitlines(keepends=True)
    lines[99] = lines[99].replace(" ", " x", 1)
    (dst / "gyroscope.txt").write_text("".join(lines))
    with pytest.raises(InputFormatError) as exc:
        load_recording(dst)
    assert str(exc.value).startswith(f"{dst / 'gyroscope.txt'}:100: ")
    lines = (src / "accelerometer.txt").read_text().splitlines(keepends=True)
    lines[10], lines[11] = lines[11], lines[10]
    (dst / "gyroscope.txt").write_text((src / "gyroscope.txt").read_text())
    (dst / "accelerometer.txt").write_text("".join(lines))
    with pytest.raises(InputFormatError) as exc:
        load_recording(dst)
    assert str(exc.value).startswith(f"{dst / 'accelerometer.txt'}:12: ") and "backwards" in str(exc.value)
    (dst / "accelerometer.txt").unlink()
    with pytest.raises(InputFormatError, match="not recognised"):
        load_recording(dst)
