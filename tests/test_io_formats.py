"""Importers for formats without a shared sample (Sensor Logger, phyphox, IPIN, generic CSV) on small
synthetic files written here from one known motion, plus the MPU-6050 .mat folders (shared data).

Conventions are checked against known static orientations: a phone flat, screen up, reads specific
force (0, 0, +9.81) m/s^2 in the Android axes after import, whatever the file's own convention.
"""

from __future__ import annotations

import math
import zipfile
from pathlib import Path

import numpy as np
import pytest

from app.io import describe, detect_format, load_recording
from drivers.errors import InputFormatError

G0 = 9.80665
REAL = Path(__file__).resolve().parents[2] / "shared" / "data" / "real"
if not REAL.is_dir():
    REAL = Path("/work/shared/data/real")


def _truth(rate=100.0, seconds=12.0, seed=0):
    """Flat screen up for 4 s, a turn onto the left edge (x down... tilt about y) in 4 s, then still.

    Returns t, gyro (rad/s, true rate + bias), specific force (m/s^2), mag (uT), bias.
    """
    rng = np.random.default_rng(seed)
    t = np.arange(int(seconds * rate)) / rate
    theta = np.clip((t - 4.0) / 4.0, 0.0, 1.0) * (math.pi / 2)  # rotation about body y
    rate_y = np.where((t >= 4.0) & (t <= 8.0), (math.pi / 2) / 4.0, 0.0)
    bias = np.array([0.02, -0.01, 0.03])
    gyro = np.column_stack([np.zeros_like(t), rate_y, np.zeros_like(t)]) + bias + rng.normal(0, 0.002, (t.size, 3))
    # Gravity "up" in the body frame: starts +z, rotating the body by +theta about y moves it to -x... ;
    # specific force f_b = C_bn (0, 0, +g) for a right-handed rotation about y by theta.
    f = np.column_stack([-G0 * np.sin(theta), np.zeros_like(t), G0 * np.cos(theta)]) + rng.normal(0, 0.02, (t.size, 3))
    m_n = np.array([20.0, 0.0, -40.0])
    mag = np.column_stack([m_n[0] * np.cos(theta) - m_n[2] * np.sin(theta), np.full_like(t, m_n[1]),
                           m_n[0] * np.sin(theta) + m_n[2] * np.cos(theta)])
    return t, gyro, f, mag, bias


def _check_orientations(rec, t_off=0.0):
    t = rec.t_s - rec.t_s[0] + t_off
    flat = t < 3.5
    edge = t > 8.5
    np.testing.assert_allclose(rec.accel_m_s2[flat].mean(axis=0), [0, 0, G0], atol=0.05)
    np.testing.assert_allclose(rec.accel_m_s2[edge].mean(axis=0), [-G0, 0, 0], atol=0.05)
    turn = (t > 4.2) & (t < 7.8)
    assert rec.gyro_rad_s[turn, 1].mean() == pytest.approx(math.pi / 8 - 0.01, abs=0.01)


# ---------------------------------------------------------------- Sensor Logger
def _sl_csv(path, t_ns, v, order=("z", "y", "x")):
    with open(path, "w") as f:
        f.write("time,seconds_elapsed," + ",".join(order) + "\n")
        for i in range(t_ns.size):
            vals = {"x": v[i, 0], "y": v[i, 1], "z": v[i, 2]}
            f.write(f"{t_ns[i]},{float((t_ns[i] - t_ns[0]) / 1e9)!r}," + ",".join(repr(float(vals[k])) for k in order) + "\n")


def _sensor_logger(folder: Path, platform="android"):
    t, gyro, f, mag, bias = _truth()
    folder.mkdir()
    t0 = 1_700_000_000_000_000_000
    tg = t0 + np.round(t * 1e9).astype(np.int64)
    ta = tg + 2_500_000  # accelerometer 2.5 ms later
    tm = t0 + np.round(np.arange(0, 12.0, 0.02) * 1e9).astype(np.int64) + 1_000_000
    _sl_csv(folder / "GyroscopeUncalibrated.csv", tg, gyro)
    _sl_csv(folder / "Gyroscope.csv", tg, gyro - bias)
    f_a = np.column_stack([np.interp(t + 0.0025, t, f[:, k]) for k in range(3)])
    if platform == "android":
        _sl_csv(folder / "TotalAcceleration.csv", ta, f_a)
    else:  # iOS: user acceleration and gravity, both with the opposite sign
        grav = f_a.copy()
        lin = np.zeros_like(f_a)
        _sl_csv(folder / "Accelerometer.csv", ta, -lin)
        _sl_csv(folder / "Gravity.csv", ta, -grav)
    m_t = np.column_stack([np.interp((tm - t0) / 1e9, t, mag[:, k]) for k in range(3)])
    _sl_csv(folder / "Magnetometer.csv", tm, m_t)
    (folder / "metadata.csv").write_text(f"version,device name,recording time,platform\n3,Pixel 7,2024-01-01_10-00-00,{platform}\n")
    return t, gyro, bias, tm


@pytest.mark.parametrize("platform", ["android", "ios"])
def test_sensor_logger_folder_and_zip(tmp_path, platform):
    folder = tmp_path / "Walk_2024"
    t, gyro, bias, tm = _sensor_logger(folder, platform)
    assert detect_format(folder) == "sensor-logger"
    rec = load_recording(folder)
    assert rec.meta["gyro_source"] == "GyroscopeUncalibrated.csv"  # raw first: bias kept
    assert rec.meta["device"] == "Pixel 7" and rec.meta["platform"] == platform
    assert rec.t_s[0] >= 0.0025 - 1e-9  # first gyro samples before the accelerometer are dropped
    _check_orientations(rec, t_off=rec.t_s[0])
    np.testing.assert_allclose(rec.gyro_rad_s[:300].mean(axis=0), bias, atol=0.001)
    assert np.isfinite(rec.mag_uT[:, 0]).sum() == rec.meta["mag_readings_merged"] > 550
    # zip of the folder (members in a sub-folder, as the app's export)
    z = tmp_path / "export.zip"
    with zipfile.ZipFile(z, "w") as zf:
        for p in folder.iterdir():
            zf.write(p, f"Walk_2024/{p.name}")
    assert detect_format(z) == "sensor-logger"
    rz = load_recording(z)
    np.testing.assert_array_equal(rz.gyro_rad_s, rec.gyro_rad_s)
    np.testing.assert_array_equal(rz.accel_m_s2, rec.accel_m_s2)
    assert "sensor-logger" in describe(rz)


def test_sensor_logger_errors_name_member(tmp_path):
    folder = tmp_path / "sl"
    _sensor_logger(folder)
    lines = (folder / "TotalAcceleration.csv").read_text().splitlines(keepends=True)
    lines[50] = lines[50].rstrip("\n") + "abc\n"  # the x cell
    (folder / "TotalAcceleration.csv").write_text("".join(lines))
    with pytest.raises(InputFormatError) as exc:
        load_recording(folder)
    assert str(exc.value).startswith(f"{folder / 'TotalAcceleration.csv'}:51: ")
    (folder / "TotalAcceleration.csv").unlink()
    with pytest.raises(InputFormatError, match="no TotalAcceleration.csv or Accelerometer.csv"):
        load_recording(folder)
    # Linear acceleration alone cannot give specific force.
    t = 1_700_000_000_000_000_000 + np.arange(100) * 10_000_000
    _sl_csv(folder / "Accelerometer.csv", t, np.zeros((100, 3)))
    with pytest.raises(InputFormatError, match="without gravity"):
        load_recording(folder)


# ---------------------------------------------------------------- phyphox
def _phyphox_csv(path, t, v, quantity, unit, sep=",", decimal="."):
    q = lambda s: f'"{s}"'
    with open(path, "w", encoding="utf-8") as f:
        f.write(sep.join([q("Time (s)")] + [q(f"{quantity} {a} ({unit})") for a in "xyz"]) + "\n")
        for i in range(t.size):
            cells = [f"{t[i]:.9E}"] + [f"{x:.9E}" for x in v[i]]
            f.write(sep.join(c.replace(".", decimal) for c in cells) + "\n")


@pytest.mark.parametrize("sep,decimal", [(",", "."), (";", ","), ("\t", ".")])
def test_phyphox_export_folder_zip_and_separators(tmp_path, sep, decimal):
    t, gyro, f, mag, bias = _truth()
    folder = tmp_path / "Acceleration with g 2024-01-01"
    folder.mkdir()
    _phyphox_csv(folder / "Gyroscope.csv", t, gyro, "Gyroscope", "rad/s", sep, decimal)
    _phyphox_csv(folder / "Accelerometer.csv", t[::2] + 0.001, f[::2], "Acceleration", "m/s^2", sep, decimal)
    _phyphox_csv(folder / "Magnetometer.csv", t[::5] + 0.003, mag[::5], "Magnetic field", "µT", sep, decimal)
    (folder / "meta").mkdir()
    (folder / "meta" / "device.csv").write_text('"property","value"\n"deviceModel","SM-G991B"\n"deviceBrand","samsung"\n')
    assert detect_format(folder) == "phyphox"
    rec = load_recording(folder)
    assert rec.meta["device"] == "samsung SM-G991B"
    _check_orientations(rec)
    assert np.isfinite(rec.mag_uT[:, 0]).sum() == rec.meta["mag_readings_merged"] == 240
    z = tmp_path / "phyphox.zip"
    with zipfile.ZipFile(z, "w") as zf:
        for p in folder.rglob("*"):
            if p.is_file():
                zf.write(p, str(p.relative_to(folder)))
    rz = load_recording(z)
    np.testing.assert_array_equal(rz.accel_m_s2, rec.accel_m_s2)


def test_phyphox_single_table_and_linear_refused(tmp_path):
    t, gyro, f, mag, bias = _truth()
    p = tmp_path / "Raw Data.csv"
    hdr = ['"Time (s)"'] + [f'"Gyroscope {a} (rad/s)"' for a in "xyz"] + [f'"Acceleration {a} (m/s^2)"' for a in "xyz"]
    rows = [",".join([f"{t[i]:.6f}"] + [f"{v:.6f}" for v in (*gyro[i], *f[i])]) for i in range(t.size)]
    p.write_text(",".join(hdr) + "\n" + "\n".join(rows) + "\n")
    assert detect_format(p) == "phyphox"
    rec = load_recording(p)
    _check_orientations(rec)
    assert rec.mag_uT is None
    folder = tmp_path / "lin"
    folder.mkdir()
    _phyphox_csv(folder / "Gyroscope.csv", t, gyro, "Gyroscope", "rad/s")
    _phyphox_csv(folder / "Linear Accelerometer.csv", t, f * 0, "Linear Acceleration", "m/s^2")
    with pytest.raises(InputFormatError, match="linear acceleration"):
        load_recording(folder)


# ---------------------------------------------------------------- IPIN logfile
def _ipin(path, t, gyro, f, mag, garbage_line=None):
    rows = ["% LogFile created by the 'GetSensorData' App for Android", "% Manufacturer:            \tGoogle",
            "% Model:                   \tPixel 3", "%", "% LogFile Data format:",
            "% Gyroscope data:     \t'GYRO;AppTimestamp(s);SensorTimestamp(s);Gyr_X(rad/s);Gyr_Y(rad/s);Gyr_Z(rad/s);Accuracy(integer)'"]
    app0, sens0 = 0.5, 12345.0
    ev = []
    for i in range(t.size):
        ev.append((t[i], f"GYRO;{app0 + t[i] + 0.004:.3f};{sens0 + t[i]:.6f};{gyro[i,0]:.6f};{gyro[i,1]:.6f};{gyro[i,2]:.6f};3"))
        ta = t[i] + 0.002
        ev.append((ta, f"ACCE;{app0 + ta + 0.004:.3f};{sens0 + ta:.6f};{f[i,0]:.5f};{f[i,1]:.5f};{f[i,2]:.5f};3"))
        if i % 2 == 0:
            tm = t[i] + 0.001
            ev.append((tm, f"MAGN;{app0 + tm + 0.004:.3f};{sens0 + tm:.6f};{mag[i,0]:.3f};{mag[i,1]:.3f};{mag[i,2]:.3f};3"))
        if i % 100 == 0:
            ev.append((t[i], f"WIFI;{app0 + t[i]:.3f};{sens0 + t[i]:.3f};eduroam;00:11:22:33:44:55;-60"))
    ev.sort(key=lambda e: e[0])
    rows += [e[1] for e in ev]
    if garbage_line is not None:
        rows[garbage_line] = "GYRO;1.0;2.0;x;0;0;3"
    path.write_text("\n".join(rows) + "\n")


def test_ipin_logfile(tmp_path):
    t, gyro, f, mag, bias = _truth()
    p = tmp_path / "logfile_T01.txt"
    _ipin(p, t, gyro, f, mag)
    assert detect_format(p) == "ipin-logfile"
    rec = load_recording(p)
    assert rec.meta["time_source"] == "SensorTimestamp" and rec.meta["device"] == "Google Pixel 3"
    _check_orientations(rec, t_off=0.01)
    assert np.isfinite(rec.mag_uT[:, 0]).sum() == rec.meta["mag_readings_merged"] == 600
    _ipin(p, t, gyro, f, mag, garbage_line=20)
    with pytest.raises(InputFormatError) as exc:
        load_recording(p)
    assert str(exc.value).startswith(f"{p}:21: ") and "non-numeric" in str(exc.value)


# ---------------------------------------------------------------- generic CSV with a mapping
def test_generic_csv_mapping_units_and_sign(tmp_path):
    t, gyro, f, mag, bias = _truth()
    p = tmp_path / "board.txt"
    # deg/s, milli-g, gauss, ms timestamps, ';' separated, X axis stored with the opposite sign.
    rows = ["ts_ms;GyrX;GyrY;GyrZ;AccX;AccY;AccZ;MagX;MagY;MagZ;T;label"]
    for i in range(t.size):
        vals = (1000 * t[i] + 5e5, -np.degrees(gyro[i, 0]), np.degrees(gyro[i, 1]), np.degrees(gyro[i, 2]),
                -1000 * f[i, 0] / G0, 1000 * f[i, 1] / G0, 1000 * f[i, 2] / G0, mag[i, 0] / 100, mag[i, 1] / 100,
                mag[i, 2] / 100, 25.0)
        rows.append(";".join(f"{v:.7g}" for v in vals) + ";walk")
    p.write_text("\n".join(rows) + "\n")
    mapping = ("t=ts_ms:ms,gx=-GyrX:dps,gy=GyrY:dps,gz=GyrZ:dps,ax=-AccX:mg,ay=AccY:mg,az=AccZ:mg,"
               "mx=MagX:gauss,my=MagY:gauss,mz=MagZ:gauss,temp=#11:C")
    with pytest.raises(InputFormatError, match="format not recognised"):
        load_recording(p)
    rec = load_recording(p, mapping=mapping)
    assert rec.meta["format"] == "generic-csv" and rec.t_s[0] == 0.0
    assert rec.meta["t0_in_file_s"] == pytest.approx(500.0)
    _check_orientations(rec)
    np.testing.assert_allclose(rec.mag_uT, mag, atol=1e-3 * 50)
    np.testing.assert_allclose(rec.temp_C, 25.0)
    # A wrong unit in the mapping is caught by the checks, naming the mapped columns.
    with pytest.raises(InputFormatError, match=r"looks like deg/s.*\(-?GyrX|GyrX"):
        load_recording(p, mapping=mapping.replace(":dps", ":rad/s"))
    with pytest.raises(InputFormatError, match="accelerometer .* looks like"):
        load_recording(p, mapping=mapping.replace(":mg", ":m/s2"))
    for bad, msg in [("t=ts_ms:ms", "lacks gx"), ("t=ts_ms:fortnight," + mapping.split(",", 1)[1], "unknown time unit"),
                     (mapping.replace("GyrZ", "GyrW"), "no such column"), (mapping + ",q=x:s", "unknown"),
                     ("t=ts_ms" + mapping[8:], "not channel=column:unit")]:
        with pytest.raises(InputFormatError, match=msg):
            load_recording(p, mapping=bad)


# ---------------------------------------------------------------- MPU-6050 .mat (shared)
@pytest.mark.skipif(not (REAL / "sunsided-mpu6050-static").is_dir(), reason="shared data not present")
@pytest.mark.parametrize("name,up_axis,bias_dps", [
    ("unmoved-x-pointing-up", 0, (-4.590, 0.088, 1.062)),
    ("unmoved-x-pointing-forward", 2, (-4.542, 0.117, 1.022)),
])
def test_mpu6050_mat_folders(name, up_axis, bias_dps):
    folder = REAL / "sunsided-mpu6050-static" / name
    assert detect_format(folder) == "mpu6050-mat"
    assert detect_format(folder / "mpu6050_gyroscope.mat") == "mpu6050-mat"
    rec = load_recording(folder)
    # Specific force +1 g on the axis that points up, after the X sign fix.
    a = rec.accel_m_s2.mean(axis=0)
    assert a[up_axis] > 9.5 and all(abs(a[k]) < 0.7 for k in range(3) if k != up_axis)
    # Gyro bias (SOURCE.md gives the file's X; ours is negated), whole file, deg/s.
    np.testing.assert_allclose(np.degrees(rec.gyro_rad_s.mean(axis=0)), bias_dps, atol=0.01)
    assert rec.rate_hz == pytest.approx(100.0, rel=1e-3)
    assert rec.temp_C is not None and 23.5 < rec.temp_C.mean() < 25.0
    assert 20 < np.nanmedian(np.linalg.norm(rec.mag_uT, axis=1)) < 80  # gauss -> uT
    assert rec.meta["t_stored_s"].shape == (len(rec),)


def test_supported_formats_listed():
    from app.io import supported_formats

    names = supported_formats()
    for n in ("gyrocal-csv", "tyrex-android", "xio-csv", "mobgap-csv", "mpu6050-mat", "sensor-logger", "phyphox",
              "ipin-logfile", "generic-csv"):
        assert n in names
