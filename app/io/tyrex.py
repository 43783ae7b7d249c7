"""Tyrex "attitude estimation with smartphones" Android recording folders (Inria, 2016).

One folder per recording, space-separated text files without header, first column the time in s from
the app's start (see ``data/real/tyrex-attitude-smartphones/SOURCE.md``):

- ``gyroscope.txt``: t, wx wy wz uncalibrated [rad/s], then Android's own bias estimate bx by bz [rad/s]
  (the layout of Android's TYPE_GYROSCOPE_UNCALIBRATED event), ~199 Hz;
- ``accelerometer.txt``: t, ax ay az [m/s^2], ~199 Hz on its own timestamps;
- ``magnetometer.txt``: t, mx my mz raw [uT], then the phone's hard-iron estimate [uT], ~50 Hz;
- ``record.properties``: ``[Device]`` Manufacturer/Model/OSVersion/ID, ``[Time]`` StartTime (Unix s).

Merged onto the gyro's time base: the accelerometer is linearly interpolated (gyro samples outside the
accelerometer's time span are dropped, a few ms at either end), each magnetometer reading goes on the
first gyro sample at or after it (NaN rows elsewhere). Axes are Android's (x right, y up the screen,
z out of the screen): the body frame of the design, nothing to rotate.
"""

from __future__ import annotations

import configparser
import re
from pathlib import Path
from typing import Any

import numpy as np

from drivers.errors import InputFormatError

from ._checks import build, check_finite, check_rows, check_time
from ._merge import clip_to_span, events_onto, interp_onto
from .recording import Recording

__all__ = ["read_tyrex_android", "is_tyrex_android", "tyrex_folder", "CONTEXT_BY_MOTION"]

CONTEXT_BY_MOTION = {
    "texting": "hold",
    "phoning": "ear",
    "swinging": "dangling",
    "frontpocket": "pocket",
    "backpocket": "pocket",
}
_FILES = ("gyroscope.txt", "accelerometer.txt", "magnetometer.txt")


def is_tyrex_android(path: Path) -> bool:
    """A folder holding gyroscope.txt and accelerometer.txt whose first gyro row has 7 numbers."""
    if not (path.is_dir() and (path / "gyroscope.txt").is_file() and (path / "accelerometer.txt").is_file()):
        return False
    try:
        with open(path / "gyroscope.txt", encoding="utf-8") as f:
            first = f.readline().split()
        return len(first) == 7 and all(_is_number(c) for c in first)
    except (OSError, UnicodeDecodeError):
        return False


def _is_number(s: str) -> bool:
    try:
        float(s)
        return True
    except ValueError:
        return False


def _load_table(path: Path, ncols: int, what: str) -> np.ndarray:
    """Whitespace-separated numbers, ``ncols`` per row; InputFormatError names the file and line."""
    try:
        data = np.loadtxt(path, dtype=float, ndmin=2)
    except OSError as err:
        raise InputFormatError(path, f"cannot read {what}: {err.strerror or err}") from None
    except ValueError:
        _find_bad_row(path, ncols)
        raise InputFormatError(path, f"cannot parse {what}") from None
    if data.shape[0] == 0:
        raise InputFormatError(path, f"{what} has no rows")
    if data.shape[1] != ncols:
        raise InputFormatError(path, f"{what} rows have {data.shape[1]} columns, expected {ncols}", line=1)
    return data


def _find_bad_row(path: Path, ncols: int) -> None:
    with open(path, encoding="utf-8", errors="replace") as f:
        for n, line in enumerate(f, start=1):
            cells = line.split()
            if not cells:
                continue
            if len(cells) != ncols:
                raise InputFormatError(path, f"row has {len(cells)} columns, expected {ncols}", line=n)
            for c in cells:
                if not _is_number(c):
                    raise InputFormatError(path, f"non-numeric value {c[:40]!r}", line=n)


def _properties(path: Path) -> dict[str, Any]:
    out: dict[str, Any] = {}
    if not path.is_file():
        return out
    cp = configparser.ConfigParser()
    try:
        cp.read(path, encoding="utf-8")
    except (configparser.Error, UnicodeDecodeError) as err:
        raise InputFormatError(path, f"cannot parse record.properties: {err}".splitlines()[0]) from None
    if cp.has_section("Device"):
        d = cp["Device"]
        out["device"] = " ".join(v for v in (d.get("Manufacturer"), d.get("Model")) if v) or None
        if d.get("ID"):
            out["device_id"] = d.get("ID")
        if d.get("OSVersion"):
            out["android_api"] = d.get("OSVersion")
    if cp.has_section("Time") and cp["Time"].get("StartTime"):
        try:
            out["start_time_unix_s"] = float(cp["Time"]["StartTime"])
        except ValueError:
            raise InputFormatError(path, f"StartTime {cp['Time']['StartTime']!r} is not a number") from None
    return {k: v for k, v in out.items() if v is not None}


def context_from_name(name: str) -> str | None:
    """Context label from a folder name such as ``Thibaud_Nexus5_NoDist_Texting``."""
    low = name.lower()
    if low.startswith("calib_"):
        return "static"
    last = re.split(r"[_\-\s]", low)[-1]
    return CONTEXT_BY_MOTION.get(last)


def tyrex_folder(path: str | Path) -> Path:
    """The recording folder of a Tyrex path: the folder itself, or the one holding the file."""
    folder = Path(path)
    return folder.parent if folder.is_file() else folder


def read_tyrex_android(path: str | Path) -> Recording:
    """Read one Tyrex Android recording folder (the folder, or any file inside it)."""
    folder = tyrex_folder(path)
    for name in _FILES[:2]:
        if not (folder / name).is_file():
            raise InputFormatError(folder, f"not a Tyrex Android recording folder: {name} missing")

    gpath, apath, mpath = (folder / n for n in _FILES)
    g = _load_table(gpath, 7, "gyroscope.txt (t, wx wy wz, bx by bz)")
    a = _load_table(apath, 4, "accelerometer.txt (t, ax ay az)")
    g_lines = np.arange(1, g.shape[0] + 1)
    a_lines = np.arange(1, a.shape[0] + 1)
    for p, d, ln in ((gpath, g, g_lines), (apath, a, a_lines)):
        check_rows(p, d.shape[0])
        check_finite(p, "t", d[:, 0], ln)
        check_finite(p, "values", d[:, 1:], ln)
        check_time(p, d[:, 0], ln)

    # Gyro samples inside the accelerometer's span, so that interpolation never extrapolates.
    inside = clip_to_span(g[:, 0], a[:, 0])
    dropped = int(g.shape[0] - inside.sum())
    g = g[inside]
    g_lines = g_lines[inside]
    if g.shape[0] < 2:
        raise InputFormatError(folder, "gyroscope.txt and accelerometer.txt do not overlap in time")
    t_s = g[:, 0]
    accel = interp_onto(t_s, a[:, 0], a[:, 1:4])

    meta: dict[str, Any] = {"format": "tyrex-android", **_properties(folder / "record.properties")}
    meta["android_bias_rad_s"] = g[:, 4:7].copy()
    meta["android_bias_mean_rad_s"] = g[:, 4:7].mean(axis=0)
    meta["gyro_samples_outside_accel_span"] = dropped

    mag = None
    if mpath.is_file():
        m = _load_table(mpath, 7, "magnetometer.txt (t, mx my mz, hard-iron x y z)")
        m_lines = np.arange(1, m.shape[0] + 1)
        check_finite(mpath, "t", m[:, 0], m_lines)
        check_finite(mpath, "values", m[:, 1:], m_lines)
        check_time(mpath, m[:, 0], m_lines)
        mag, landed = events_onto(t_s, m[:, 0], m[:, 1:4])  # first gyro sample at or after each reading
        meta["mag_readings"] = int(m.shape[0])
        meta["mag_readings_merged"] = landed
        meta["android_hard_iron_uT"] = m[:, 4:7].mean(axis=0)
        meta["android_hard_iron_uT_per_reading"] = m[:, 4:7].copy()
        meta["mag_rate_hz"] = (m.shape[0] - 1) / float(m[-1, 0] - m[0, 0]) if m.shape[0] > 1 else 0.0
    meta["accel_rate_hz"] = (a.shape[0] - 1) / float(a[-1, 0] - a[0, 0])
    ta = folder / "timeAlignment.txt"
    if ta.is_file():
        try:
            meta["time_alignment_s"] = float(ta.read_text().split()[0])
        except (ValueError, IndexError, OSError):
            pass
    ctx = context_from_name(folder.name)
    if ctx:
        meta["context"] = ctx
    meta["name"] = folder.name

    return build(
        folder,
        t_s,
        g[:, 1:4],
        accel,
        mag,
        None,
        meta,
        lines=None,
        names={"gyro": "gyroscope.txt columns 2-4", "accel": "accelerometer.txt columns 2-4", "mag": "magnetometer.txt columns 2-4"},
    )
