"""MPU-6050 + HMC5883L recordings saved as MATLAB v7.3 (HDF5) ``.mat`` files (sunsided/sensor-fusion).

A folder holds ``mpu6050_gyroscope.mat`` (``gyroBuffer`` 4xN: t [s], wx wy wz [deg/s]),
``mpu6050_accelerometer.mat`` (``accelBuffer`` 4xN: t, ax ay az [g]), optionally
``mpu6050_temperature.mat`` (``temperatureBuffer`` 2xN: t, deg C) and ``hmc5883l_compass.mat``
(``compassBuffer`` 4xM: t, mx my mz [gauss], ~75 Hz). Read with h5py.

Conventions fixed here (the dataset's README and SOURCE.md): the sign of the accelerometer and gyro
**X axis is flipped** in the files, so X is negated to give the MPU-6050's own right-handed axes; the
accelerometer then reads specific force (+1 g on the axis pointing up). The stored timestamps are host
read times and come in bursts (median 0.9 ms apart with holes of 0.3 s) although the sensor samples at
100 Hz: the time base is therefore the row index / 100 Hz (the stored times stay in
``meta["t_stored_s"]``). The compass keeps the HMC5883L's own axes (its mounting relative to the
MPU-6050 is not documented), gauss -> uT (x 100); each reading goes on the first gyro row whose stored
time is at or after it.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from drivers.errors import InputFormatError

from ._checks import G0_M_S2, build
from ._merge import events_onto
from .recording import Recording

__all__ = ["read_mpu6050_mat", "FORMAT_ENTRIES", "MPU6050_RATE_HZ"]

MPU6050_RATE_HZ = 100.0
_MAT73 = b"MATLAB 7.3 MAT-file"
_FILES = {
    "gyro": ("mpu6050_gyroscope.mat", "gyroBuffer", 4),
    "accel": ("mpu6050_accelerometer.mat", "accelBuffer", 4),
    "temp": ("mpu6050_temperature.mat", "temperatureBuffer", 2),
    "mag": ("hmc5883l_compass.mat", "compassBuffer", 4),
}


def _is_mat73(path: Path) -> bool:
    try:
        with open(path, "rb") as f:
            return f.read(len(_MAT73)) == _MAT73
    except OSError:
        return False


def is_mpu6050_dir(path: Path) -> bool:
    return _is_mat73(path / _FILES["gyro"][0]) and (path / _FILES["accel"][0]).is_file()


def is_mpu6050_file(path: Path, head: bytes) -> bool:
    return head.startswith(_MAT73) and is_mpu6050_dir(path.parent)


def _load(folder: Path, key: str, required: bool) -> np.ndarray | None:
    name, var, rows = _FILES[key]
    path = folder / name
    if not path.is_file():
        if required:
            raise InputFormatError(folder, f"{name} missing (an MPU-6050 .mat recording folder needs it)")
        return None
    import h5py

    try:
        with h5py.File(path, "r") as h:
            if var not in h:
                raise InputFormatError(path, f"no variable {var!r} (has {', '.join(sorted(h.keys())) or 'none'})")
            data = np.asarray(h[var][()], dtype=float)
    except OSError as err:
        raise InputFormatError(path, f"cannot read as MATLAB v7.3/HDF5: {err}".splitlines()[0]) from None
    if data.ndim != 2 or rows not in data.shape:
        raise InputFormatError(path, f"{var} has shape {data.shape}, expected {rows} x N")
    if data.shape[0] != rows:
        data = data.T
    return data.T  # N x rows


def read_mpu6050_mat(path: str | Path, rate_hz: float = MPU6050_RATE_HZ) -> Recording:
    folder = Path(path)
    if folder.is_file():
        folder = folder.parent
    g = _load(folder, "gyro", True)
    a = _load(folder, "accel", True)
    temp = _load(folder, "temp", False)
    m = _load(folder, "mag", False)
    gpath = folder / _FILES["gyro"][0]
    if g.shape[0] != a.shape[0] or not np.array_equal(g[:, 0], a[:, 0]):
        raise InputFormatError(
            folder / _FILES["accel"][0], f"accelerometer rows ({a.shape[0]}) do not match the gyro rows ({g.shape[0]})"
        )
    t_stored = g[:, 0]
    bad = np.flatnonzero(np.diff(t_stored) < 0)
    if bad.size:
        raise InputFormatError(gpath, f"stored timestamp goes backwards at row {int(bad[0]) + 2}")
    d2r = math.pi / 180
    flip = np.array([-1.0, 1.0, 1.0])  # the files' X axis sign is flipped (dataset README)
    gyro = g[:, 1:4] * d2r * flip
    accel = a[:, 1:4] * G0_M_S2 * flip
    t_s = np.arange(g.shape[0]) / rate_hz
    meta = {
        "format": "mpu6050-mat",
        "device": "MPU-6050 + HMC5883L",
        "name": folder.name,
        "time_base": f"row index / {rate_hz:g} Hz (stored timestamps are bursty host read times)",
        "t_stored_s": t_stored,
        "axis_fix": "X of accelerometer and gyro negated (flipped in the files)",
    }
    temp_C = None
    if temp is not None:
        if temp.shape[0] == g.shape[0]:
            temp_C = temp[:, 1]
        else:  # other rows: interpolate on the stored clock
            temp_C = np.interp(t_stored, temp[:, 0], temp[:, 1])
    mag = None
    if m is not None:
        mag, landed = events_onto(t_stored, m[:, 0], m[:, 1:4] * 100.0)  # gauss -> uT
        meta["mag_frame"] = "HMC5883L axes (mounting relative to the MPU-6050 not documented)"
        meta["mag_readings"] = int(m.shape[0])
        meta["mag_readings_merged"] = landed
    return build(folder, t_s, gyro, accel, mag, temp_C, meta, lines=None,
                 names={"gyro": "gyroBuffer", "accel": "accelBuffer", "mag": "compassBuffer"})


FORMAT_ENTRIES = [("mpu6050-mat", is_mpu6050_dir, is_mpu6050_file, "app.io.mpu6050_mat:read_mpu6050_mat")]
