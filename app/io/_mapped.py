"""Column/unit mapping shared by the CSV importers (x-io, mobgap, generic CSV with a mapping string).

A mapping names, for each gyrocal channel (``t, gx, gy, gz, ax, ay, az`` and optional ``mx, my, mz``,
``temp``), a column of the table and the unit it is in; values are converted to SI (s, rad/s, m/s^2,
uT, deg C) and then run through the same checks as a gyrocal CSV, so a file whose unit label is
wrong is still caught.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from drivers.errors import InputFormatError

from ._checks import G0_M_S2, build
from ._table import CsvTable
from .recording import Recording

__all__ = ["UNITS", "CHANNELS", "unit_scale", "read_mapped", "drop_exact_duplicates"]

CHANNELS = ("t", "gx", "gy", "gz", "ax", "ay", "az", "mx", "my", "mz", "temp")
_REQUIRED = CHANNELS[:7]
_KIND = {"t": "time", "gx": "gyro", "gy": "gyro", "gz": "gyro", "ax": "accel", "ay": "accel", "az": "accel",
         "mx": "mag", "my": "mag", "mz": "mag", "temp": "temp"}

# unit name (lower case) -> factor to SI, per kind
UNITS: dict[str, dict[str, float]] = {
    "time": {"s": 1.0, "sec": 1.0, "ms": 1e-3, "us": 1e-6, "ns": 1e-9},
    "gyro": {"rad/s": 1.0, "rads": 1.0, "rad_s": 1.0, "dps": math.pi / 180, "deg/s": math.pi / 180,
             "degs": math.pi / 180, "deg_s": math.pi / 180, "°/s": math.pi / 180, "mrad/s": 1e-3},
    "accel": {"m/s2": 1.0, "m/s^2": 1.0, "m/s²": 1.0, "ms2": 1.0, "m_s2": 1.0, "g": G0_M_S2,
              "mg": G0_M_S2 * 1e-3},
    "mag": {"ut": 1.0, "µt": 1.0, "μt": 1.0, "nt": 1e-3, "mt": 1e3, "g": 100.0, "gauss": 100.0, "mg": 0.1,
            "mgauss": 0.1},
    "temp": {"c": 1.0, "degc": 1.0, "°c": 1.0, "deg_c": 1.0},
}


def unit_scale(kind: str, unit: str, path: Path | str, line: int | None = None) -> float:
    u = unit.strip().lower().replace(" ", "")
    table = UNITS[kind]
    if u not in table:
        raise InputFormatError(
            path, f"unknown {kind} unit {unit!r} (known: {', '.join(sorted(table))})", line=line
        )
    return table[u]


def drop_exact_duplicates(data: np.ndarray, lines: np.ndarray) -> tuple[np.ndarray, np.ndarray, int]:
    """Drop rows identical (all mapped columns, NaN-equal) to the row before: some loggers repeat rows."""
    if data.shape[0] < 2:
        return data, lines, 0
    a, b = data[1:], data[:-1]
    same = ((a == b) | (np.isnan(a) & np.isnan(b))).all(axis=1)
    if not same.any():
        return data, lines, 0
    keep = np.concatenate([[True], ~same])
    return data[keep], lines[keep], int(same.sum())


def read_mapped(
    tab: CsvTable,
    spec: dict[str, tuple[int, float]],
    meta: dict[str, Any],
    *,
    time_offset_s: float = 0.0,
    drop_duplicates: bool = True,
) -> Recording:
    """Build a Recording from ``spec``: channel -> (column index, factor to SI).

    ``drop_duplicates`` drops rows identical to the previous one (some loggers repeat rows); without
    it a repeated row is a repeated timestamp, an error.
    """
    path = tab.path
    missing = [c for c in _REQUIRED if c not in spec]
    if missing:
        raise InputFormatError(path, f"no column for {','.join(missing)}", line=tab.header_line)
    mag_keys = [c for c in ("mx", "my", "mz") if c in spec]
    if mag_keys and len(mag_keys) != 3:
        raise InputFormatError(path, "magnetometer mapping incomplete: need mx,my,mz", line=tab.header_line)
    chans = [c for c in CHANNELS if c in spec]
    data = tab.columns([spec[c][0] for c in chans])
    data = data * np.array([spec[c][1] for c in chans])
    if drop_duplicates:
        data, lines, dup = drop_exact_duplicates(data, tab.lines)
    else:
        lines, dup = tab.lines, 0
    k = {c: i for i, c in enumerate(chans)}
    t_s = data[:, k["t"]] + time_offset_s
    gyro = data[:, [k["gx"], k["gy"], k["gz"]]]
    accel = data[:, [k["ax"], k["ay"], k["az"]]]
    mag = data[:, [k["mx"], k["my"], k["mz"]]] if mag_keys else None
    if mag is not None:
        partial = np.isnan(mag).any(axis=1) & ~np.isnan(mag).all(axis=1)
        if partial.any():
            i = int(np.flatnonzero(partial)[0])
            raise InputFormatError(path, "incomplete magnetometer reading (mx,my,mz all or none)", line=int(lines[i]))
        if np.isnan(mag).all():
            mag = None
    temp = data[:, k["temp"]] if "temp" in k else None
    if temp is not None and np.isnan(temp).all():
        temp = None
    meta = {**tab.meta, **meta}
    if dup:
        meta["duplicate_rows_dropped"] = dup
    hdr = tab.header
    names = {
        "t": hdr[spec["t"][0]],
        "gyro": ",".join(hdr[spec[c][0]] for c in ("gx", "gy", "gz")),
        "accel": ",".join(hdr[spec[c][0]] for c in ("ax", "ay", "az")),
        "mag": ",".join(hdr[spec[c][0]] for c in mag_keys) if mag_keys else "mag",
    }
    return build(path, t_s, gyro, accel, mag, temp, meta, lines, names=names)


def load_stream(
    tab: CsvTable, time_col: str, value_cols: tuple[str, ...], time_scale: float, value_scale: float,
    time_offset: float = 0.0,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """One sensor's (t_s (M,), values (M, k), file lines (M,)) from named columns of ``tab``.

    Exact duplicate rows are dropped; NaN/empty cells and non-increasing timestamps raise with the
    file and line.
    """
    from ._checks import check_finite, check_time

    ix = tab.index()
    missing = [c for c in (time_col, *value_cols) if c.lower() not in ix]
    if missing:
        raise InputFormatError(
            tab.path, f"missing column(s) {', '.join(missing)} (header: {', '.join(tab.header)[:100]})",
            line=tab.header_line,
        )
    data = tab.columns([ix[c.lower()] for c in (time_col, *value_cols)])
    data, lines, _ = drop_exact_duplicates(data, tab.lines)
    t = (data[:, 0] - time_offset) * time_scale
    vals = data[:, 1:] * value_scale
    check_finite(tab.path, time_col, data[:, 0], lines)
    check_finite(tab.path, ",".join(value_cols), vals, lines)
    check_time(tab.path, t, lines, time_col)
    return t, vals, lines
