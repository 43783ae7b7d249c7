"""Importers of the published formats (issue #5): shared files where we have them, synthetic otherwise."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from app.io import describe, detect_format, load_recording
from drivers.errors import InputFormatError

REAL = Path(__file__).resolve().parents[2] / "shared" / "data" / "real"
if not REAL.is_dir():
    REAL = Path("/work/shared/data/real")
needs_data = pytest.mark.skipif(not REAL.is_dir(), reason="shared data not present")
G0 = 9.80665


@needs_data
def test_xio_fusion_sample_units_and_gravity():
    path = REAL / "xio-fusion-sample" / "sensor_data.csv"
    assert detect_format(path) == "xio-csv"
    rec = load_recording(path)
    raw = np.loadtxt(path, delimiter=",", skiprows=1)
    assert len(rec) == raw.shape[0] == 13514
    np.testing.assert_allclose(rec.gyro_rad_s, np.radians(raw[:, 1:4]), rtol=1e-12)
    np.testing.assert_allclose(rec.accel_m_s2, raw[:, 4:7] * G0, rtol=1e-12)
    np.testing.assert_array_equal(rec.mag_uT, raw[:, 7:10])
    # Resting flat at the start (2.75-7.25 s): specific force up along +z, ~1 g.
    rest = (rec.t_s > 3.0) & (rec.t_s < 7.0)
    a = rec.accel_m_s2[rest].mean(axis=0)
    assert a[2] > 9.6 and abs(a[0]) < 0.3 and abs(a[1]) < 0.4
    assert 20.0 < np.median(np.linalg.norm(rec.mag_uT, axis=1)) < 70.0
    assert "xio-csv" in describe(rec) and "mag yes" in describe(rec)


@needs_data
@pytest.mark.parametrize("name,rows,dups", [("short_walk.csv", 16539, 205), ("long_walk.csv", 28132, 252)])
def test_xio_gait_duplicates_dropped(name, rows, dups):
    rec = load_recording(REAL / "xio-gait-tracking-ngimu" / name)
    assert rec.meta["duplicate_rows_dropped"] == dups and len(rec) == rows - dups
    assert np.all(np.diff(rec.t_s) > 0) and rec.mag_uT is None
    assert 390 < rec.rate_hz < 400
    rest = rec.t_s - rec.t_s[0] < 9.0
    assert abs(np.linalg.norm(rec.accel_m_s2[rest].mean(axis=0)) - G0) < 0.2


@needs_data
@pytest.mark.parametrize("sub", ["MS/001", "HA/002"])
def test_mobgap_lower_back(sub):
    path = REAL / "mobgap-example-lowerback" / sub / "TimeMeasure1_Test11_Trial1.csv"
    assert detect_format(path) == "mobgap-csv"
    rec = load_recording(path)
    raw = np.loadtxt(path, delimiter=",", skiprows=1)
    np.testing.assert_allclose(rec.t_s, raw[:, 0] / 100.0)
    np.testing.assert_allclose(rec.gyro_rad_s, np.radians(raw[:, 4:7]), rtol=1e-12)
    np.testing.assert_allclose(rec.accel_m_s2, raw[:, 1:4] * G0, rtol=1e-12)
    assert rec.meta["sensor_type"] == "MM+" and rec.meta["participant"] == sub
    # Worn on the lower back, person upright at rest: x is the vertical axis (specific force up).
    first = rec.t_s < 2.0
    a = rec.accel_m_s2[first].mean(axis=0)
    assert a[0] > 9.0 and abs(a[1]) < 2.0 and abs(a[2]) < 2.0


def test_xio_unit_label_lies(tmp_path):
    """A header saying deg/s over numbers already in rad/s... is fine; saying rad/s over deg/s is caught."""
    rng = np.random.default_rng(0)
    t = np.arange(500) * 0.01
    g = np.degrees(rng.normal(0, 0.003, (500, 3)) + 0.02) + 40 * np.sin(t)[:, None]
    a = np.tile([0.0, 0.0, 1.0], (500, 1)) + rng.normal(0, 0.002, (500, 3))
    p = tmp_path / "x.csv"
    hdr = "Time (s),Gyroscope X (rad/s),Gyroscope Y (rad/s),Gyroscope Z (rad/s),Accelerometer X (g),Accelerometer Y (g),Accelerometer Z (g)"
    rows = "\n".join(",".join(f"{v:.6f}" for v in (t[i], *g[i], *a[i])) for i in range(500))
    p.write_text(hdr + "\n" + rows + "\n")
    with pytest.raises(InputFormatError, match="looks like deg/s"):
        load_recording(p)
    p.write_text(hdr.replace("(g)", "(furlong)") + "\n" + rows + "\n")
    with pytest.raises(InputFormatError, match="unknown accel unit 'furlong'") as exc:
        load_recording(p)
    assert exc.value.line == 1
