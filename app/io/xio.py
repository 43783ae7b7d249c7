"""x-io Technologies CSV (Fusion examples, NGIMU/x-IMU3 exports): a header row with unit labels.

``Time (s), Gyroscope X (deg/s), ..., Accelerometer X (g), ..., [Magnetometer X (uT), ...]``; other
columns (barometer, quaternions, ...) are ignored. Gyro converted deg/s -> rad/s, accelerometer
g -> m/s^2 (x 9.80665); axes are the sensor's own and are kept. Exact duplicate rows (which the NGIMU
gait-tracking logs contain) are dropped and counted in ``meta["duplicate_rows_dropped"]``.
"""

from __future__ import annotations

import re
from pathlib import Path

from drivers.errors import InputFormatError

from ._mapped import read_mapped, unit_scale
from ._table import header_cells, read_table
from .recording import Recording

__all__ = ["read_xio_csv", "FORMAT_ENTRIES"]

# x-io's own spelling (capitalised, upper-case axis letters); phyphox's "Gyroscope x (rad/s)" is not x-io.
_COL = re.compile(r"^(Gyroscope|Accelerometer|Magnetometer) ([XYZ]) \((.+)\)$")
_TIME = re.compile(r"^Time \((.+)\)$")
_TEMP = re.compile(r"^Temperature \((.+)\)$")
_KIND = {"gyroscope": ("gyro", "g"), "accelerometer": ("accel", "a"), "magnetometer": ("mag", "m")}


def is_xio_csv(path: Path, head: bytes) -> bool:
    first = header_cells(head)
    return bool(first) and bool(_TIME.match(first[0])) and any(_COL.match(c) for c in first[1:])


def read_xio_csv(path: str | Path) -> Recording:
    path = Path(path)
    tab = read_table(path, ",")
    spec: dict[str, tuple[int, float]] = {}
    units: dict[str, str] = {}
    for j, name in enumerate(tab.header):
        if m := _TIME.match(name):
            spec.setdefault("t", (j, unit_scale("time", m.group(1), path, tab.header_line)))
            units["t"] = m.group(1)
        elif m := _COL.match(name):
            kind, prefix = _KIND[m.group(1).lower()]
            unit = m.group(3)
            if kind == "mag" and unit.lower() in ("a.u.", "au"):
                unit = "uT"  # x-io calls a calibrated-but-unscaled field "a.u."; the shape is what matters
                units["mag_arbitrary"] = "a.u."
            spec.setdefault(prefix + m.group(2).lower(), (j, unit_scale(kind, unit, path, tab.header_line)))
            units[kind] = m.group(3)
        elif m := _TEMP.match(name):
            spec.setdefault("temp", (j, unit_scale("temp", m.group(1), path, tab.header_line)))
    if "t" not in spec:
        raise InputFormatError(path, "no 'Time (s)' column in the x-io header", line=tab.header_line)
    return read_mapped(tab, spec, {"format": "xio-csv", "device": "x-io sensor", "units": units})


FORMAT_ENTRIES = [("xio-csv", None, is_xio_csv, "app.io.xio:read_xio_csv")]
