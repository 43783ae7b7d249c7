"""The gyrocal CSV interchange format (design.md): ``#`` metadata lines, a header row, one row per sample.

Columns in any order: ``t`` (s, strictly increasing), ``gx,gy,gz`` (rad/s), ``ax,ay,az`` (m/s^2,
specific force), optional ``mx,my,mz`` (uT; empty cells where no reading), optional ``temp`` (deg C).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from drivers.errors import InputFormatError

from ._mapped import CHANNELS, read_mapped
from ._table import read_table
from .recording import Recording

__all__ = ["write_gyrocal_csv", "read_gyrocal_csv"]


def _fmt(v: float) -> str:
    return "" if v != v else repr(float(v))  # NaN -> empty cell; repr round-trips float64 exactly


def write_gyrocal_csv(
    path: str | Path,
    t_s: np.ndarray,
    gyro_rad_s: np.ndarray,
    accel_m_s2: np.ndarray,
    mag_uT: np.ndarray | None = None,
    temp_C: np.ndarray | None = None,
    meta: dict[str, Any] | None = None,
) -> None:
    """Write a gyrocal CSV; values are written with full float64 precision (exact round trip)."""
    cols = ["t", "gx", "gy", "gz", "ax", "ay", "az"]
    blocks = [np.asarray(t_s, float)[:, None], np.asarray(gyro_rad_s, float), np.asarray(accel_m_s2, float)]
    if mag_uT is not None:
        cols += ["mx", "my", "mz"]
        blocks.append(np.asarray(mag_uT, float))
    if temp_C is not None:
        cols.append("temp")
        blocks.append(np.asarray(temp_C, float)[:, None])
    data = np.hstack(blocks)
    with open(path, "w", encoding="utf-8", newline="\n") as f:
        for key, value in (meta or {}).items():
            f.write(f"# {key}: {value}\n")
        f.write(",".join(cols) + "\n")
        for row in data:
            f.write(",".join(_fmt(v) for v in row) + "\n")


_REQUIRED = CHANNELS[:7]  # t, gx..gz, ax..az
_MAG = CHANNELS[7:10]


def read_gyrocal_csv(path: str | Path) -> Recording:
    """Read a gyrocal CSV (format above) into a Recording, validating it strictly.

    Raises InputFormatError (file and 1-based line) on: unreadable file, missing header or required
    columns, ragged rows, non-numeric cells, empty/NaN cells in required columns, repeated or
    backwards timestamps, too few rows, and units that look wrong (gyro in deg/s, accelerometer in g,
    magnetometer in gauss). Gaps (dt > 5x the median) are listed in ``meta["gaps"]`` as (t_s, dt_s).
    """
    path = Path(path)
    try:
        tab = read_table(path, ",")
    except InputFormatError as err:
        if err.reason == "no header row":
            raise InputFormatError(path, "no header row (expected t,gx,gy,gz,ax,ay,az,...)") from None
        raise
    header = [c.lower() for c in tab.header]
    col: dict[str, int] = {}
    for j, name in enumerate(header):
        if name in col and (name in _REQUIRED or name in _MAG or name == "temp"):
            raise InputFormatError(path, f"column {name} appears twice in the header", line=tab.header_line)
        col.setdefault(name, j)
    missing = [c for c in _REQUIRED if c not in col]
    if missing:
        raise InputFormatError(
            path, f"missing required column(s) {','.join(missing)} in header {','.join(tab.header)[:80]!r}",
            line=tab.header_line,
        )
    mag_present = [c for c in _MAG if c in col]
    if mag_present and len(mag_present) != 3:
        raise InputFormatError(
            path, f"magnetometer columns incomplete: have {','.join(mag_present)}, need mx,my,mz", line=tab.header_line
        )
    spec = {c: (col[c], 1.0) for c in (*_REQUIRED, *mag_present, *(["temp"] if "temp" in col else []))}
    meta = tab.meta
    if meta.get("format", "gyrocal-csv") != "gyrocal-csv":
        meta["source_format"] = meta["format"]  # a "# format:" line written by whoever made the file
    meta["format"] = "gyrocal-csv"
    return read_mapped(tab, spec, meta, drop_duplicates=False)
