"""Reading and writing recordings: the gyrocal CSV contract and the published formats.

``load_recording(path)`` detects the format from the content (never from the file name alone) and
returns a :class:`Recording` on the gyro's time base; anything it cannot read raises
:class:`drivers.errors.InputFormatError` with a one-line reason naming the file (and line).
"""

from __future__ import annotations

from pathlib import Path

from drivers.errors import InputFormatError

from .detect import detect_format, load_recording, supported_formats
from .gyrocal_csv import read_gyrocal_csv, write_gyrocal_csv
from .recording import Recording
from .tyrex import read_tyrex_android

__all__ = [
    "Recording",
    "load_recording",
    "detect_format",
    "supported_formats",
    "describe",
    "read_gyrocal_csv",
    "write_gyrocal_csv",
    "read_tyrex_android",
    "InputFormatError",
]


def describe(rec: Recording) -> str:
    """One line for printing: format, device, duration, rates, magnetometer yes/no."""
    import numpy as np

    meta = rec.meta
    parts = [str(meta.get("format", "unknown format"))]
    if meta.get("device"):
        parts.append(str(meta["device"]))
    if meta.get("context"):
        parts.append(f"context {meta['context']}")
    parts.append(f"{rec.duration_s:.1f} s")
    rate = f"{len(rec)} samples at {rec.rate_hz:.1f} Hz"
    if rec.mag_uT is not None:
        n_mag = int(np.isfinite(rec.mag_uT[:, 0]).sum())
        mag_rate = n_mag / rec.duration_s if rec.duration_s > 0 else 0.0
        parts += [rate, f"mag yes ({mag_rate:.1f} Hz)"]
    else:
        parts += [rate, "mag no"]
    parts.append("temp yes" if rec.temp_C is not None else "temp no")
    gaps = meta.get("gaps") or []
    if gaps:
        parts.append(f"{len(gaps)} gap(s), longest {max(d for _, d in gaps):.3f} s")
    name = rec.path.name if isinstance(rec.path, Path) else None
    return (f"{name}: " if name else "") + ", ".join(parts)
