"""Mobilise-D / mobgap lower-back CSV (``example_data/data_csv``): ``samples,acc_x..z [g],gyr_x..z [deg/s]``.

``samples`` is the sample index at 100 Hz (the data_csv README; no rate column in the file), so
t = samples / 100 s. Accelerometer g -> m/s^2, gyro deg/s -> rad/s; the sensor's axes are kept.
A ``participant_metadata.json`` two folders up (``<cohort>/<id>/file.csv``) adds the participant's
sensor type and cohort to meta.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

from ._checks import G0_M_S2
from ._mapped import read_mapped
from ._table import header_cells, read_table
from .recording import Recording

__all__ = ["read_mobgap_csv", "FORMAT_ENTRIES", "MOBGAP_RATE_HZ"]

MOBGAP_RATE_HZ = 100.0
_HEADER = ["samples", "acc_x", "acc_y", "acc_z", "gyr_x", "gyr_y", "gyr_z"]


def is_mobgap_csv(path: Path, head: bytes) -> bool:
    cols = [c.lower() for c in header_cells(head)]
    return cols[:1] == ["samples"] and set(_HEADER) <= set(cols)


def read_mobgap_csv(path: str | Path, rate_hz: float = MOBGAP_RATE_HZ) -> Recording:
    path = Path(path)
    tab = read_table(path, ",")
    ix = tab.index()
    d2r = math.pi / 180
    spec = {"t": (ix["samples"], 1.0 / rate_hz)}
    for axis in "xyz":
        spec["g" + axis] = (ix["gyr_" + axis], d2r)
        spec["a" + axis] = (ix["acc_" + axis], G0_M_S2)
    meta = {"format": "mobgap-csv", "device": "McRoberts MoveMonitor+ (lower back)", "rate_assumed_hz": rate_hz}
    pm = path.resolve().parent.parent.parent / "participant_metadata.json"
    if pm.is_file():
        try:
            info = json.loads(pm.read_text())
            p = info.get(path.resolve().parent.parent.name, {}).get(path.resolve().parent.name)
            if p:
                meta["participant"] = f"{path.resolve().parent.parent.name}/{path.resolve().parent.name}"
                meta["sensor_type"] = p.get("sensor_type_su")
                meta["sensor_attachment"] = p.get("sensor_attachment_su")
        except (OSError, ValueError, AttributeError):
            pass
    meta["context"] = "lower-back"
    return read_mapped(tab, spec, meta)


FORMAT_ENTRIES = [("mobgap-csv", None, is_mobgap_csv, "app.io.mobgap:read_mobgap_csv")]
