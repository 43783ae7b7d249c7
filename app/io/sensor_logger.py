"""Sensor Logger (Kelvin Choi, iOS/Android) exports: a zip or folder with one CSV per sensor.

Each CSV has ``time`` (UNIX epoch, ns), ``seconds_elapsed`` and the value columns ``x, y, z`` (any
order); ``metadata.csv`` gives platform and device name (awesome-sensor-logger UNITS.md /
COORDINATES.md). Used here, raw streams first since a calibrator wants them:

- gyro: ``GyroscopeUncalibrated.csv`` if present, else ``Gyroscope.csv`` [rad/s]; same axes and sign
  on both platforms;
- specific force: Android ``TotalAcceleration.csv`` [m/s^2, with gravity]; otherwise
  ``Accelerometer.csv`` (without gravity) + ``Gravity.csv``; on iOS (and when metadata says iOS) the
  accelerometer and gravity use the opposite sign (a phone flat on a table has gravity at -z), so the
  sum is negated to give specific force (+z flat, the design's convention). A recording made with
  "Standardise Units & Frames" on uses Android's convention: pass ``ios_sign=False``;
- magnetometer: ``MagnetometerUncalibrated.csv`` if present, else ``Magnetometer.csv`` [uT].

All onto the gyro's timestamps (see ``_merge``); t_s is seconds from the first gyro sample, whose
epoch time is kept in ``meta["start_time_unix_ns"]``.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from drivers.errors import InputFormatError

from ._bundle import Bundle
from ._checks import build
from ._mapped import load_stream
from ._merge import clip_to_span, events_onto, interp_onto
from ._table import header_cells, read_table
from .recording import Recording

__all__ = ["read_sensor_logger", "FORMAT_ENTRIES"]

_GYRO = ("GyroscopeUncalibrated.csv", "Gyroscope.csv")
_XYZ = ("x", "y", "z")


def _is_sl_csv(head: bytes) -> bool:
    return [c.lower() for c in header_cells(head)[:2]] == ["time", "seconds_elapsed"]


def _sniff_bundle(b: Bundle | None) -> bool:
    if b is None:
        return False
    name = b.find(*_GYRO)
    return name is not None and _is_sl_csv(b.head(name))


def is_sensor_logger_dir(path: Path) -> bool:
    return path.is_dir() and _sniff_bundle(Bundle.open(path))


def is_sensor_logger_zip(path: Path, head: bytes) -> bool:
    return head.startswith(b"PK") and _sniff_bundle(Bundle.open(path))


def _metadata(b: Bundle) -> dict[str, Any]:
    name = b.find("metadata.csv")
    if name is None:
        return {}
    tab = read_table(b.display(name), None, text=b.text(name))
    row = tab.rows[0].split(tab.delimiter)
    out = {}
    for k, v in zip(tab.header, row):
        out[k.strip().lower()] = v.strip().strip('"')
    return out


def _stream(b: Bundle, name: str, t0_ns: float | None = None):
    tab = read_table(b.display(name), ",", text=b.text(name))
    return tab, load_stream(tab, "time", _XYZ, 1e-9, 1.0, time_offset=t0_ns or 0.0)


def read_sensor_logger(path: str | Path, ios_sign: bool | None = None) -> Recording:
    path = Path(path)
    b = Bundle.open(path)
    if b is None:
        raise InputFormatError(path, "not a folder or zip archive")
    gname = b.find(*_GYRO)
    if gname is None:
        raise InputFormatError(path, "no Gyroscope.csv or GyroscopeUncalibrated.csv in the Sensor Logger export")
    md = _metadata(b)
    platform = md.get("platform", "").lower()
    gtab = read_table(b.display(gname), ",", text=b.text(gname))
    t0_ns = float(gtab.columns([gtab.index()["time"]])[0, 0])
    tg, gyro, _ = load_stream(gtab, "time", _XYZ, 1e-9, 1.0, time_offset=t0_ns)

    if ios_sign is None:
        ios_sign = platform == "ios"
    sign = -1.0 if ios_sign else 1.0
    total = b.find("TotalAcceleration.csv")
    acc_name = b.find("Accelerometer.csv")
    grav_name = b.find("Gravity.csv")
    if total is not None:
        _, (ta, acc, _) = _stream(b, total, t0_ns)
        acc_source = "TotalAcceleration.csv"
    elif acc_name is not None and grav_name is not None:
        _, (ta, lin, _) = _stream(b, acc_name, t0_ns)
        _, (tgr, grav, _) = _stream(b, grav_name, t0_ns)
        keep = clip_to_span(ta, tgr)
        ta, lin = ta[keep], lin[keep]
        acc = sign * (lin + interp_onto(ta, tgr, grav))
        acc_source = "Accelerometer.csv + Gravity.csv" + (" (iOS sign, negated)" if ios_sign else "")
    elif acc_name is not None:
        raise InputFormatError(
            b.display(acc_name),
            "Accelerometer.csv holds acceleration without gravity and there is no Gravity.csv or "
            "TotalAcceleration.csv to restore the specific force",
        )
    else:
        raise InputFormatError(path, "no TotalAcceleration.csv or Accelerometer.csv in the Sensor Logger export")

    inside = clip_to_span(tg, ta)
    tg, gyro = tg[inside], gyro[inside]
    accel = interp_onto(tg, ta, acc)
    meta: dict[str, Any] = {
        "format": "sensor-logger",
        "device": md.get("device name") or md.get("device") or None,
        "platform": platform or None,
        "gyro_source": b.members[gname],
        "accel_source": acc_source,
        "start_time_unix_ns": int(t0_ns),
        "gyro_samples_outside_accel_span": int((~inside).sum()),
    }
    if md.get("version"):
        meta["schema_version"] = md["version"]
    mag = None
    mname = b.find("MagnetometerUncalibrated.csv", "Magnetometer.csv")
    if mname is not None:
        _, (tm, m, _) = _stream(b, mname, t0_ns)
        mag, landed = events_onto(tg, tm, m)
        meta["mag_source"] = b.members[mname]
        meta["mag_readings"] = int(tm.shape[0])
        meta["mag_readings_merged"] = landed
    meta = {k: v for k, v in meta.items() if v is not None}
    return build(path, tg, gyro, accel, mag, None, meta, lines=None,
                 names={"gyro": f"{b.members[gname]} x,y,z", "accel": acc_source})


FORMAT_ENTRIES = [("sensor-logger", is_sensor_logger_dir, is_sensor_logger_zip, "app.io.sensor_logger:read_sensor_logger")]
