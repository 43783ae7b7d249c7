"""The gyrocal CSV interchange format (design.md): ``#`` metadata lines, a header row, one row per sample.

Columns in any order: ``t`` (s, strictly increasing), ``gx,gy,gz`` (rad/s), ``ax,ay,az`` (m/s^2,
specific force), optional ``mx,my,mz`` (uT; empty cells where no reading), optional ``temp`` (deg C).
"""

from __future__ import annotations

import io
import re
from pathlib import Path
from typing import Any

import numpy as np

from drivers.errors import InputFormatError

from ._checks import build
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


_REQUIRED = ("t", "gx", "gy", "gz", "ax", "ay", "az")
_MAG = ("mx", "my", "mz")
_EMPTY_CELL = re.compile(r"(^|,)[ \t]*(?=,|$)", re.M)


def _fill_empty_fast(rows: list[str]) -> str:
    text = "\n" + "\n".join(rows) + "\n"
    text = text.replace(",,", ",nan,").replace(",,", ",nan,")
    return text.replace("\n,", "\nnan,").replace(",\n", ",nan\n")


def _fill_empty_regex(rows: list[str]) -> str:  # also blank-but-whitespace cells
    return _EMPTY_CELL.sub(r"\1nan", "\n".join(rows))


def _parse_meta(line: str, meta: dict[str, Any]) -> None:
    body = line.lstrip("#").strip()
    key, sep, value = body.partition(":")
    if sep and key.strip():
        meta[key.strip()] = value.strip()


def _find_bad_cell(path: Path, rows: list[str], lines: np.ndarray, header: list[str], use: list[int]) -> None:
    """Slow pass, only after the fast parse failed: raise on the first malformed row."""
    for row, line_no in zip(rows, lines):
        cells = row.split(",")
        if len(cells) != len(header):
            raise InputFormatError(
                path, f"row has {len(cells)} fields, the header has {len(header)}", line=int(line_no)
            )
        for j in use:
            cell = cells[j].strip()
            if cell == "":
                continue
            try:
                float(cell)
            except ValueError:
                raise InputFormatError(
                    path, f"non-numeric value {cell[:40]!r} in column {header[j]}", line=int(line_no)
                ) from None
    raise InputFormatError(path, "cannot parse the data rows")  # pragma: no cover - loadtxt and we disagree


def read_gyrocal_csv(path: str | Path) -> Recording:
    """Read a gyrocal CSV (format above) into a Recording, validating it strictly.

    Raises InputFormatError (file and 1-based line) on: unreadable file, missing header or required
    columns, ragged rows, non-numeric cells, empty/NaN cells in required columns, repeated or
    backwards timestamps, too few rows, and units that look wrong (gyro in deg/s, accelerometer in g).
    Gaps (dt > 5x the median) are listed in ``meta["gaps"]`` as (t_s, dt_s).
    """
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8-sig")
    except (OSError, UnicodeDecodeError) as err:
        raise InputFormatError(path, f"cannot read: {getattr(err, 'strerror', None) or err}") from None
    all_lines = text.replace("\r\n", "\n").replace("\r", "\n").split("\n")
    meta: dict[str, Any] = {}
    h = None
    for i, line in enumerate(all_lines):
        s = line.strip()
        if not s:
            continue
        if s.startswith("#"):
            _parse_meta(s, meta)
            continue
        h = i
        break
    if h is None:
        raise InputFormatError(path, "no header row (expected t,gx,gy,gz,ax,ay,az,...)")
    header = [c.strip().lower() for c in all_lines[h].split(",")]
    col = {}
    for j, name in enumerate(header):
        if name in col and (name in _REQUIRED or name in _MAG or name == "temp"):
            raise InputFormatError(path, f"column {name} appears twice in the header", line=h + 1)
        col.setdefault(name, j)
    missing = [c for c in _REQUIRED if c not in col]
    if missing:
        raise InputFormatError(
            path, f"missing required column(s) {','.join(missing)} in header {all_lines[h].strip()[:80]!r}", line=h + 1
        )
    mag_present = [c for c in _MAG if c in col]
    if mag_present and len(mag_present) != 3:
        raise InputFormatError(
            path, f"magnetometer columns incomplete: have {','.join(mag_present)}, need mx,my,mz", line=h + 1
        )
    names = list(_REQUIRED) + (list(_MAG) if mag_present else []) + (["temp"] if "temp" in col else [])
    use = [col[c] for c in names]

    body = all_lines[h + 1 :]
    keep = [i for i, ln in enumerate(body) if ln.strip() and not ln.lstrip().startswith("#")]
    lines = np.asarray(keep, dtype=np.int64) + h + 2  # 1-based file line of each data row
    rows = [body[i] for i in keep] if len(keep) != len(body) else body
    if len(rows) == 0:
        raise InputFormatError(path, "no data rows after the header", line=h + 1)
    data = None
    for fill in (_fill_empty_fast, _fill_empty_regex):  # empty cells (no magnetometer reading) -> nan
        try:
            data = np.loadtxt(io.StringIO(fill(rows)), delimiter=",", usecols=use, dtype=float, ndmin=2)
            break
        except ValueError:
            continue
    if data is None:
        _find_bad_cell(path, rows, lines, header, use)
    if data.shape[0] != len(rows):  # ragged rows that loadtxt tolerated
        _find_bad_cell(path, rows, lines, header, use)
    width = {len(r.split(",")) for r in (rows[0], rows[-1])}
    if width != {len(header)}:
        _find_bad_cell(path, rows, lines, header, use)

    k = {c: i for i, c in enumerate(names)}
    t_s = data[:, k["t"]]
    gyro = data[:, [k["gx"], k["gy"], k["gz"]]]
    accel = data[:, [k["ax"], k["ay"], k["az"]]]
    mag = None
    if mag_present:
        mag = data[:, [k["mx"], k["my"], k["mz"]]]
        partial = np.isnan(mag).any(axis=1) & ~np.isnan(mag).all(axis=1)
        if partial.any():
            i = int(np.flatnonzero(partial)[0])
            raise InputFormatError(path, "incomplete magnetometer reading (mx,my,mz all or none)", line=int(lines[i]))
        if np.isnan(mag).all():
            mag = None
    temp = data[:, k["temp"]] if "temp" in k else None
    if temp is not None and np.isnan(temp).all():
        temp = None
    if meta.get("format", "gyrocal-csv") != "gyrocal-csv":
        meta["source_format"] = meta["format"]  # a "# format:" line written by whoever made the file
    meta["format"] = "gyrocal-csv"
    return build(path, t_s, gyro, accel, mag, temp, meta, lines)
