"""Any delimited table with a header, given a column/unit mapping string (``load_recording(path, mapping=...)``).

Mapping: comma-separated ``channel=column:unit`` items, channels ``t gx gy gz ax ay az`` (required) and
``mx my mz temp`` (optional), e.g.::

    t=time:s,gx=gyro_x:dps,gy=gyro_y:dps,gz=gyro_z:dps,ax=acc_x:g,ay=acc_y:g,az=acc_z:g

Units: time s/ms/us/ns, gyro rad/s|dps|deg/s, accel m/s2|g|mg, mag uT|nT|gauss|mG, temp C (see
``_mapped.UNITS``). A column is a header name (case-insensitive) or ``#N`` (1-based position); a
leading ``-`` negates it (``gx=-GyrX:dps``) to fix an axis convention. The separator (, ; tab) is
taken from the header. Times are made relative to the first row (epoch ns stay exact to ~0.3 us).
The same checks as for a gyrocal CSV run after conversion, so a wrong unit in the mapping is caught.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from drivers.errors import InputFormatError

from ._mapped import CHANNELS, _KIND, read_mapped, unit_scale
from ._table import read_table
from .recording import Recording

__all__ = ["read_generic_csv", "parse_mapping"]


def parse_mapping(mapping: str, where: Path | str = "--mapping") -> dict[str, tuple[str, str, bool]]:
    """``"t=time:s,..."`` -> {channel: (column, unit, negate)}; ValueError-free: InputFormatError naming it."""
    out: dict[str, tuple[str, str, bool]] = {}
    for item in (p.strip() for p in mapping.split(",")):
        if not item:
            continue
        key, eq, rest = item.partition("=")
        key = key.strip().lower()
        col, colon, unit = rest.rpartition(":")
        if not eq or not colon or not col.strip() or not unit.strip():
            raise InputFormatError(where, f"mapping item {item!r} is not channel=column:unit")
        if key not in CHANNELS:
            raise InputFormatError(where, f"mapping channel {key!r} unknown (use {', '.join(CHANNELS)})")
        if key in out:
            raise InputFormatError(where, f"mapping channel {key!r} given twice")
        col = col.strip()
        neg = col.startswith("-") and len(col) > 1
        out[key] = (col[1:] if neg else col, unit.strip(), neg)
    missing = [c for c in CHANNELS[:7] if c not in out]
    if missing:
        raise InputFormatError(where, f"mapping lacks {','.join(missing)} (required: t,gx,gy,gz,ax,ay,az)")
    return out


def read_generic_csv(path: str | Path, mapping: str) -> Recording:
    path = Path(path)
    items = parse_mapping(mapping, f"{path} (mapping)")
    tab = read_table(path, None)
    ix = tab.index()
    spec: dict[str, tuple[int, float]] = {}
    for key, (col, unit, neg) in items.items():
        if col.startswith("#") and col[1:].isdigit():
            j = int(col[1:]) - 1
            if not 0 <= j < len(tab.header):
                raise InputFormatError(path, f"mapping {key}={col}: the header has {len(tab.header)} columns",
                                       line=tab.header_line)
        elif col.lower() in ix:
            j = ix[col.lower()]
        elif neg and ("-" + col).lower() in ix:  # a column really named "-x"
            j, neg = ix[("-" + col).lower()], False
        else:
            raise InputFormatError(
                path, f"mapping {key}={col}: no such column (header: {', '.join(tab.header)[:100]})", line=tab.header_line
            )
        scale = unit_scale(_KIND[key], unit, f"{path} (mapping {key})")
        spec[key] = (j, -scale if neg else scale)
    # Time relative to the first row, so epoch nanoseconds keep their resolution.
    t_first = tab.columns([spec["t"][0]])[0, 0]
    offset = t_first * spec["t"][1] if np.isfinite(t_first) else 0.0
    rec = read_mapped(tab, spec, {"format": "generic-csv", "mapping": mapping}, time_offset_s=-offset)
    rec.meta["t0_in_file_s"] = float(offset)
    return rec
