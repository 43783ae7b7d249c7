"""phyphox (RWTH Aachen) CSV exports: a zip or folder with one CSV per sensor, or one combined CSV.

Per-sensor files (``Accelerometer.csv``, ``Gyroscope.csv``, ``Magnetometer.csv``) have a header like
``"Time (s)","Gyroscope x (rad/s)","Gyroscope y (rad/s)","Gyroscope z (rad/s)"``; the accelerometer of
the "Acceleration with g" experiment is ``"Acceleration x (m/s^2)"`` (specific force, Android
convention), the magnetometer ``"Magnetic field x (µT)"``. Units are read from the header. phyphox
can export with ``,`` ``;`` or tab as separator, and with a decimal comma: all are accepted.
"Linear Acceleration" (gravity removed) cannot give specific force and is refused. A single CSV
holding ``Time (s)`` plus gyro and acceleration columns (custom experiments) is read as one table.
Sensors are merged onto the gyro's time base (see ``_merge``).
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

from drivers.errors import InputFormatError

from ._bundle import Bundle
from ._checks import build
from ._mapped import load_stream, unit_scale
from ._merge import clip_to_span, events_onto, interp_onto
from ._table import CsvTable, header_cells, read_table
from .recording import Recording

__all__ = ["read_phyphox", "FORMAT_ENTRIES"]

_COL = re.compile(r"^(.*?)\s+([xyz])\s*\((.+)\)$", re.I)
_TIME = re.compile(r"^time\s*\((.+)\)$", re.I)


def _kind(quantity: str) -> str | None:
    q = quantity.lower()
    if "linear" in q:
        return "linear"
    if "gyro" in q or "rotation" in q or "angular" in q:
        return "gyro"
    if "accel" in q:
        return "accel"
    if "magnetic" in q:
        return "mag"
    return None


def _kinds(cells: list[str]) -> set[str]:
    out = set()
    for c in cells[1:]:
        if m := _COL.match(c):
            if k := _kind(m.group(1)):
                out.add(k)
    return out


def _is_phyphox_header(cells: list[str]) -> bool:
    return bool(cells) and bool(_TIME.match(cells[0])) and bool(_kinds(cells)) and not any(
        re.match(r"^(Gyroscope|Accelerometer|Magnetometer) [XYZ] \(", c) for c in cells
    )


def _sniff_bundle(b: Bundle | None) -> bool:
    if b is None:
        return False
    name = b.find("Gyroscope.csv")
    return name is not None and _is_phyphox_header(header_cells(b.head(name)))


def is_phyphox_dir(path: Path) -> bool:
    return path.is_dir() and _sniff_bundle(Bundle.open(path))


def is_phyphox_file(path: Path, head: bytes) -> bool:
    if head.startswith(b"PK"):
        return _sniff_bundle(Bundle.open(path))
    cells = header_cells(head)
    return _is_phyphox_header(cells) and {"gyro", "accel"} <= _kinds(cells)


def _table(where: Path, text: str) -> CsvTable:
    first = text.lstrip().split("\n", 1)[0]
    delim = max((",", ";", "\t"), key=first.count)
    if delim != ",":
        body = text.split("\n", 1)
        if len(body) == 2 and "," in body[1]:
            text = body[0] + "\n" + body[1].replace(",", ".")  # decimal comma
    return read_table(where, delim, text=text)


def _columns(tab: CsvTable, kind: str) -> tuple[str, tuple[str, str, str], float, float]:
    """Time column, the x/y/z column names of ``kind``, time scale and value scale (to SI)."""
    tcol = next((h for h in tab.header if _TIME.match(h)), None)
    if tcol is None:
        raise InputFormatError(tab.path, "no 'Time (s)' column", line=tab.header_line)
    tscale = unit_scale("time", _TIME.match(tcol).group(1), tab.path, tab.header_line)
    cols: dict[str, str] = {}
    unit = None
    for h in tab.header:
        m = _COL.match(h)
        if m and _kind(m.group(1)) == kind:
            cols.setdefault(m.group(2).lower(), h)
            unit = m.group(3)
    if len(cols) != 3:
        if kind == "accel" and any(_COL.match(h) and _kind(_COL.match(h).group(1)) == "linear" for h in tab.header):
            raise InputFormatError(
                tab.path, "linear acceleration (gravity removed) cannot give the specific force; export the "
                "'Acceleration with g' experiment", line=tab.header_line,
            )
        raise InputFormatError(tab.path, f"no {kind} x/y/z columns in the header", line=tab.header_line)
    vscale = unit_scale(kind, unit.replace("²", "2"), tab.path, tab.header_line)
    return tcol, (cols["x"], cols["y"], cols["z"]), tscale, vscale


def _stream(tab: CsvTable, kind: str):
    tcol, cols, ts, vs = _columns(tab, kind)
    return load_stream(tab, tcol, cols, ts, vs)[:2]


def read_phyphox(path: str | Path) -> Recording:
    path = Path(path)
    b = Bundle.open(path)
    meta: dict[str, Any] = {"format": "phyphox"}
    if b is None:  # one combined table
        from ._table import read_text

        tab = _table(path, read_text(path))
        tg, gyro = _stream(tab, "gyro")
        ta, acc = tg, _stream(tab, "accel")[1]
        mag_stream = _stream(tab, "mag") if "mag" in _kinds(tab.header) else None
    else:
        gname = b.find("Gyroscope.csv")
        if gname is None:
            raise InputFormatError(path, "no Gyroscope.csv in the phyphox export")
        tg, gyro = _stream(_table(b.display(gname), b.text(gname)), "gyro")
        aname = b.find("Accelerometer.csv", "Acceleration.csv")
        if aname is None:
            if b.find("Linear Accelerometer.csv", "Linear Acceleration.csv"):
                raise InputFormatError(path, "only linear acceleration (gravity removed) in the export; record "
                                             "'Acceleration with g' too")
            raise InputFormatError(path, "no Accelerometer.csv in the phyphox export")
        ta, acc = _stream(_table(b.display(aname), b.text(aname)), "accel")
        mname = b.find("Magnetometer.csv")
        mag_stream = _stream(_table(b.display(mname), b.text(mname)), "mag") if mname else None
        dname = b.find("meta/device.csv")
        if dname:
            dtab = read_table(b.display(dname), None, text=b.text(dname))
            props = {}
            for row in dtab.rows:
                cells = [c.strip().strip('"') for c in row.split(dtab.delimiter)]
                if len(cells) >= 2:
                    props[cells[0].lower()] = cells[1]
            dev = " ".join(v for v in (props.get("devicebrand"), props.get("devicemodel")) if v)
            if dev:
                meta["device"] = dev
    combined = ta is tg
    inside = clip_to_span(tg, ta)
    meta["gyro_samples_outside_accel_span"] = int((~inside).sum())
    accel = acc[inside] if combined else interp_onto(tg[inside], ta, acc)
    mag = None
    if mag_stream is not None:
        tm, m = mag_stream
        if combined:
            mag = m[inside]
        else:
            mag, landed = events_onto(tg[inside], tm, m)
            meta["mag_readings_merged"] = landed
    tg, gyro = tg[inside], gyro[inside]
    return build(path, tg, gyro, accel, mag, None, meta, lines=None)


FORMAT_ENTRIES = [("phyphox", is_phyphox_dir, is_phyphox_file, "app.io.phyphox:read_phyphox")]
