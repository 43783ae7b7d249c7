"""IPIN competition logfiles (GetSensorData app, LOPSI/CAR-CSIC): one text file, one reading per line.

``%`` lines are comments; sensor lines are ``;``-separated and start with a 4-letter tag:
``ACCE;AppTimestamp(s);SensorTimestamp(s);Acc_X(m/s^2);Acc_Y;Acc_Z;Accuracy``,
``GYRO;...;Gyr_X(rad/s);...`` and ``MAGN;...;Mag_X(uT);...``; every other tag (WIFI, GNSS, PRES, POSI,
AHRS, ...) is skipped. The sensor timestamps (the phone's event clock) are used when the three sensors
agree on their offset to the app clock; otherwise the app timestamps are (meta["time_source"]). Axes
are Android's. Each error names the file and the line.
"""

from __future__ import annotations

import io
from pathlib import Path
from typing import Any

import numpy as np

from drivers.errors import InputFormatError

from ._checks import build, check_finite, check_time
from ._merge import clip_to_span, events_onto, interp_onto
from ._table import read_text
from .recording import Recording

__all__ = ["read_ipin_log", "FORMAT_ENTRIES"]

_TAGS = ("ACCE", "GYRO", "MAGN")


def is_ipin_log(path: Path, head: bytes) -> bool:
    text = head.decode("utf-8", errors="replace")
    return "GYRO;" in text and ("ACCE;" in text or "% LogFile Data format" in text) and not text.startswith("PK")


def _parse(path: Path, lines: list[str], tag: str) -> tuple[np.ndarray, np.ndarray] | None:
    idx = [i for i, ln in enumerate(lines) if ln.startswith(tag + ";")]
    if not idx:
        return None
    rows = [lines[i] for i in idx]
    line_no = np.asarray(idx) + 1
    try:
        data = np.loadtxt(io.StringIO("\n".join(rows)), delimiter=";", usecols=(1, 2, 3, 4, 5), dtype=float, ndmin=2)
    except ValueError:
        for row, n in zip(rows, line_no):
            cells = row.split(";")
            if len(cells) < 6:
                raise InputFormatError(path, f"{tag} line has {len(cells)} fields, expected 7", line=int(n)) from None
            for c in cells[1:6]:
                try:
                    float(c)
                except ValueError:
                    raise InputFormatError(path, f"non-numeric value {c[:40]!r} in a {tag} line", line=int(n)) from None
        raise InputFormatError(path, f"cannot parse the {tag} lines") from None
    if data.shape[0] != len(rows):
        raise InputFormatError(path, f"cannot parse the {tag} lines")
    return data, line_no


def _meta_from_comments(lines: list[str]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for ln in lines[:60]:
        if not ln.startswith("%"):
            continue
        body = ln.lstrip("%").strip()
        for key, name in (("Manufacturer:", "manufacturer"), ("Model:", "model")):
            if body.startswith(key):
                out[name] = body[len(key):].strip()
    return out


def read_ipin_log(path: str | Path) -> Recording:
    path = Path(path)
    lines = read_text(path).split("\n")
    streams = {tag: _parse(path, lines, tag) for tag in _TAGS}
    for tag in ("GYRO", "ACCE"):
        if streams[tag] is None:
            raise InputFormatError(path, f"no {tag} lines in the logfile")
    offsets = [float(np.median(d[:, 1] - d[:, 0])) for d, _ in (s for s in streams.values() if s is not None)]
    col = 1 if max(offsets) - min(offsets) < 0.1 else 0
    meta: dict[str, Any] = {
        "format": "ipin-logfile",
        "time_source": "SensorTimestamp" if col == 1 else "AppTimestamp (sensor clocks disagree)",
    }
    info = _meta_from_comments(lines)
    if info:
        meta["device"] = " ".join(v for v in (info.get("manufacturer"), info.get("model")) if v)

    def get(tag):
        d, ln = streams[tag]
        t = d[:, col]
        # Some logs repeat a reading verbatim: drop rows equal to the previous one.
        same = np.concatenate([[False], (np.diff(d, axis=0) == 0).all(axis=1)])
        d, ln, t = d[~same], ln[~same], t[~same]
        check_finite(path, f"{tag} values", d[:, 2:5], ln)
        check_time(path, t, ln, f"{tag} timestamp")
        return t, d[:, 2:5], ln

    tg, gyro, g_lines = get("GYRO")
    ta, acc, _ = get("ACCE")
    inside = clip_to_span(tg, ta)
    meta["gyro_samples_outside_accel_span"] = int((~inside).sum())
    tg, gyro, g_lines = tg[inside], gyro[inside], g_lines[inside]
    accel = interp_onto(tg, ta, acc)
    mag = None
    if streams["MAGN"] is not None:
        tm, m, _ = get("MAGN")
        mag, landed = events_onto(tg, tm, m)
        meta["mag_readings_merged"] = landed
    t0 = float(tg[0]) if tg.size else 0.0
    meta["t0_in_file_s"] = t0
    return build(path, tg - t0, gyro, accel, mag, None, meta, lines=g_lines,
                 names={"t": "GYRO timestamp", "gyro": "GYRO Gyr_X..Z", "accel": "ACCE Acc_X..Z", "mag": "MAGN Mag_X..Z"})


FORMAT_ENTRIES = [("ipin-logfile", None, is_ipin_log, "app.io.ipin:read_ipin_log")]
