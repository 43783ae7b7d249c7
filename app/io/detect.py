"""Format detection from the content, and the ``load_recording`` entry point.

Each format has a sniffer that looks at the folder listing or the first bytes/lines of the file; the
first sniffer that recognises the input picks the reader. File extensions are never trusted alone.
"""

from __future__ import annotations

import importlib
import zipfile
from pathlib import Path
from typing import Callable

from drivers.errors import InputFormatError

from ._table import header_cells
from .recording import Recording

__all__ = ["detect_format", "load_recording", "supported_formats", "FORMATS"]

_HEAD_BYTES = 8192


def _head(path: Path) -> bytes:
    with open(path, "rb") as f:
        return f.read(_HEAD_BYTES)


def _is_gyrocal_csv(path: Path, head: bytes) -> bool:
    header = {c.lower() for c in header_cells(head)}
    return {"t", "gx", "gy", "gz", "ax", "ay", "az"} <= header


def _is_tyrex_dir(path: Path) -> bool:
    from .tyrex import is_tyrex_android

    return is_tyrex_android(path)


# (format name, sniffer for folders, sniffer for files (path, head bytes), "module:function" reader)
FORMATS: list[tuple[str, Callable[[Path], bool] | None, Callable[[Path, bytes], bool] | None, str]] = [
    ("tyrex-android", _is_tyrex_dir, None, "app.io.tyrex:read_tyrex_android"),
    ("gyrocal-csv", None, _is_gyrocal_csv, "app.io.gyrocal_csv:read_gyrocal_csv"),
]


_optional_registered = False


def _formats() -> list[tuple[str, Callable[[Path], bool] | None, Callable[[Path, bytes], bool] | None, str]]:
    """FORMATS, with the published-format importers registered on first use (each module's FORMAT_ENTRIES)."""
    global _optional_registered
    if not _optional_registered:
        for mod in ("app.io.xio", "app.io.mobgap", "app.io.mpu6050_mat", "app.io.sensor_logger",
                    "app.io.phyphox", "app.io.ipin"):
            for entry in importlib.import_module(mod).FORMAT_ENTRIES:
                if entry[0] not in {f[0] for f in FORMATS}:
                    FORMATS.append(entry)
        _optional_registered = True
    return FORMATS


def detect_format(path: str | Path) -> str:
    """The format name of ``path`` (a file or a recording folder); InputFormatError if none fits."""
    formats = _formats()
    path = Path(path)
    if not path.exists():
        raise InputFormatError(path, "no such file or folder")
    if path.is_dir():
        for name, dir_sniff, _, _ in formats:
            if dir_sniff is not None and dir_sniff(path):
                return name
        listing = ", ".join(sorted(p.name for p in path.iterdir())[:8])
        raise InputFormatError(path, f"folder not recognised as a recording (contains: {listing or 'nothing'})")
    try:
        head = _head(path)
    except OSError as err:
        raise InputFormatError(path, f"cannot read: {err.strerror or err}") from None
    for name, _, file_sniff, _ in formats:
        if file_sniff is not None and file_sniff(path, head):
            return name
    # A file inside a recording folder stands for its folder (e.g. .../Texting/gyroscope.txt).
    for name, dir_sniff, _, _ in formats:
        if dir_sniff is not None and dir_sniff(path.parent) and not zipfile.is_zipfile(path):
            return name
    first = ",".join(header_cells(head))[:60] if b"\0" not in head[:512] else "<binary>"
    raise InputFormatError(
        path,
        f"format not recognised (first line {first!r}); for another CSV pass a column mapping, "
        "e.g. t=time:s,gx=gyro_x:dps,...",
    )


def supported_formats() -> list[str]:
    """Names of every format ``load_recording`` detects (plus "generic-csv" with a mapping)."""
    return [f[0] for f in _formats()] + ["generic-csv"]


def _reader(name: str) -> Callable[..., Recording]:
    for fname, _, _, target in _formats():
        if fname == name:
            mod, func = target.split(":")
            return getattr(importlib.import_module(mod), func)
    raise KeyError(name)


def load_recording(path: str | Path, mapping: str | None = None) -> Recording:
    """Read any supported recording; ``mapping`` selects the generic CSV reader (see app.io.generic_csv)."""
    path = Path(path)
    if mapping is not None:
        from .generic_csv import read_generic_csv

        return read_generic_csv(path, mapping)
    name = detect_format(path)
    return _reader(name)(path)
