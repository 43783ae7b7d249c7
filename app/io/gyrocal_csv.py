"""The gyrocal CSV interchange format (design.md): ``#`` metadata lines, a header row, one row per sample.

Columns in any order: ``t`` (s, strictly increasing), ``gx,gy,gz`` (rad/s), ``ax,ay,az`` (m/s^2,
specific force), optional ``mx,my,mz`` (uT; empty cells where no reading), optional ``temp`` (deg C).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["write_gyrocal_csv"]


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
