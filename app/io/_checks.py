"""Checks every reader runs on its arrays before it builds a Recording.

Each check raises :class:`InputFormatError` naming the file and, where a row is to blame, its 1-based
line number in the file (readers pass ``lines``: the file line of each row, or None when rows do not map
to lines, e.g. HDF5). Gaps are reported, not raised.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from drivers.errors import InputFormatError

__all__ = [
    "MIN_ROWS",
    "GAP_FACTOR",
    "GYRO_MAX_RAD_S",
    "G0_M_S2",
    "check_rows",
    "check_finite",
    "check_time",
    "find_gaps",
    "check_units",
    "build",
]

MIN_ROWS = 10
GAP_FACTOR = 5.0  # a dt above this many median dts is a gap
GYRO_MAX_RAD_S = 35.0  # ~2000 deg/s, the widest consumer full scale: above it the values are deg/s
G0_M_S2 = 9.80665
# Device lying still (judged from the accelerometer alone): its gyro reads bias + noise only.
_STILL_ACCEL_STD_M_S2 = 0.1
_STILL_GYRO_MEDIAN_MAX_RAD_S = 0.5  # ~29 deg/s: no MEMS bias is that large; deg/s values are
_STILL_GYRO_STD_MAX_RAD_S = 0.05  # ~3 deg/s of noise at rest: rad/s noise is ~0.001-0.01


def _line(lines: np.ndarray | None, i: int) -> int | None:
    return None if lines is None else int(lines[i])


def check_rows(path: Path | str, n: int, line: int | None = None) -> None:
    if n < MIN_ROWS:
        raise InputFormatError(path, f"only {n} data rows, at least {MIN_ROWS} needed", line=line)


def check_finite(path: Path | str, name: str, values: np.ndarray, lines: np.ndarray | None) -> None:
    """Raise on the first row where ``values`` (N,) or (N, k) holds a NaN or infinity."""
    v = values if values.ndim == 2 else values[:, None]
    bad = ~np.isfinite(v)
    if bad.any():
        i = int(np.flatnonzero(bad.any(axis=1))[0])
        what = "empty or NaN" if np.isnan(v[i]).any() else "infinite"
        raise InputFormatError(path, f"{what} value in required column {name}", line=_line(lines, i))


def check_time(path: Path | str, t_s: np.ndarray, lines: np.ndarray | None, name: str = "t") -> None:
    """Timestamps strictly increasing: raise on the first repeated or backwards one."""
    dt = np.diff(t_s)
    bad = np.flatnonzero(dt <= 0)
    if bad.size:
        i = int(bad[0]) + 1
        kind = "repeated" if dt[i - 1] == 0 else "goes backwards"
        raise InputFormatError(
            path,
            f"timestamp {name}={float(t_s[i])!r} {kind} (previous {float(t_s[i - 1])!r}); "
            "timestamps must strictly increase",
            line=_line(lines, i),
        )


def find_gaps(t_s: np.ndarray, factor: float = GAP_FACTOR) -> list[tuple[float, float]]:
    """Gaps as (t_s at the sample before the gap, dt_s), for each dt above ``factor`` x the median dt."""
    dt = np.diff(t_s)
    if dt.size == 0:
        return []
    med = float(np.median(dt))
    idx = np.flatnonzero(dt > factor * med)
    return [(float(t_s[i]), float(dt[i])) for i in idx]


def _windows(t_s: np.ndarray, gyro_rad_s: np.ndarray, accel_m_s2: np.ndarray) -> dict[str, np.ndarray]:
    """Back-to-back ~1 s window statistics (the reference detector's, estimator.reference)."""
    from estimator.reference import window_statistics

    return window_statistics(t_s, gyro_rad_s, accel_m_s2, window_s=1.0, step_s=1.0)


def _quiet_accel_norm(accel_m_s2: np.ndarray, win: dict[str, np.ndarray]) -> float:
    """|a| where the device moves least: the mean over the quietest quarter of the windows.

    At rest that is gravity in the file's unit (~9.8 m/s^2, ~1 g), or the noise floor if gravity was
    removed; motion does not bias it as a plain median would.
    """
    n = win["i0"].size
    if n < 2:
        return float(np.median(np.linalg.norm(accel_m_s2, axis=1)))
    quiet = np.argsort(win["accel_std_m_s2"], kind="stable")[: max(1, n // 4)]
    return float(np.median(win["accel_norm_m_s2"][quiet]))


def check_units(
    path: Path | str,
    t_s: np.ndarray,
    gyro_rad_s: np.ndarray,
    accel_m_s2: np.ndarray,
    mag_uT: np.ndarray | None,
    lines: np.ndarray | None,
    gyro_cols: str = "gx,gy,gz",
    accel_cols: str = "ax,ay,az",
    mag_cols: str = "mx,my,mz",
) -> None:
    """Detect the classic unit mix-ups (accel in g or without gravity, gyro in deg/s, mag in gauss/nT).

    The arrays are what the reader believes to be SI (after any conversion it did), so this also
    catches a file whose header claims one unit while its numbers are in another.
    """
    first = _line(lines, 0)
    win = _windows(t_s, gyro_rad_s, accel_m_s2)
    a_med = _quiet_accel_norm(accel_m_s2, win)
    if 0.5 <= a_med <= 2.0:
        raise InputFormatError(
            path,
            f"accelerometer ({accel_cols}) looks like g, not m/s^2: |a| = {a_med:.3f} where the device is quietest "
            f"(expected ~9.8 m/s^2); multiply by {G0_M_S2}",
            line=first,
        )
    if 500.0 <= a_med <= 2000.0:
        raise InputFormatError(
            path,
            f"accelerometer ({accel_cols}) looks like milli-g, not m/s^2: |a| = {a_med:.1f} where the device is quietest",
            line=first,
        )
    if a_med < 0.5:
        raise InputFormatError(
            path,
            f"accelerometer ({accel_cols}) |a| = {a_med:.3f} m/s^2 where the device is quietest: looks like linear "
            "acceleration "
            "(gravity removed); specific force (~9.8 m/s^2 at rest) is required",
            line=first,
        )
    if not 4.0 <= a_med <= 40.0:
        raise InputFormatError(
            path,
            f"accelerometer ({accel_cols}) |a| = {a_med:.3g} where the device is quietest: not plausible in m/s^2 "
            "(expected ~9.8)",
            line=first,
        )

    big = np.abs(gyro_rad_s) > GYRO_MAX_RAD_S
    if big.any():
        i = int(np.flatnonzero(big.any(axis=1))[0])
        v = float(np.max(np.abs(gyro_rad_s[i])))
        raise InputFormatError(
            path,
            f"gyro ({gyro_cols}) value {v:.4g} exceeds {GYRO_MAX_RAD_S:g} rad/s: looks like deg/s, not rad/s; "
            "multiply by pi/180",
            line=_line(lines, i),
        )
    # Windows in which the accelerometer says the device lies still: the gyro reads bias + noise only.
    still = np.flatnonzero(
        (win["accel_std_m_s2"] < _STILL_ACCEL_STD_M_S2) & (np.abs(win["accel_norm_m_s2"] - G0_M_S2) < 1.0)
    )
    if still.size:
        g_med = float(np.median([np.median(np.linalg.norm(gyro_rad_s[win["i0"][k] : win["i1"][k] + 1], axis=1))
                                 for k in still]))
        g_std = float(np.median(win["gyro_std_rad_s"][still]))
        if g_med > _STILL_GYRO_MEDIAN_MAX_RAD_S or g_std > _STILL_GYRO_STD_MAX_RAD_S:
            raise InputFormatError(
                path,
                f"gyro ({gyro_cols}) looks like deg/s, not rad/s: while the accelerometer says the device lies "
                f"still the gyro reads median |g| = {g_med:.3g} with noise std {g_std:.3g} (rad/s would be "
                f"< {_STILL_GYRO_MEDIAN_MAX_RAD_S} and < {_STILL_GYRO_STD_MAX_RAD_S}); multiply by pi/180",
                line=_line(lines, int(win["i0"][still[0]])),
            )

    if mag_uT is not None:
        m = np.linalg.norm(mag_uT, axis=1)
        m = m[np.isfinite(m)]
        if m.size:
            m_med = float(np.median(m))
            if m_med < 2.0:
                raise InputFormatError(
                    path,
                    f"magnetometer ({mag_cols}) median |m| = {m_med:.3g}: looks like gauss, not uT; multiply by 100",
                    line=first,
                )
            if m_med > 5000.0:
                raise InputFormatError(
                    path,
                    f"magnetometer ({mag_cols}) median |m| = {m_med:.4g}: looks like nT, not uT; divide by 1000",
                    line=first,
                )


def build(
    path: Path | str,
    t_s: np.ndarray,
    gyro_rad_s: np.ndarray,
    accel_m_s2: np.ndarray,
    mag_uT: np.ndarray | None = None,
    temp_C: np.ndarray | None = None,
    meta: dict[str, Any] | None = None,
    lines: np.ndarray | None = None,
    names: dict[str, str] | None = None,
):
    """Run every check and return the Recording (meta gains ``gaps``)."""
    from .recording import Recording

    names = names or {}
    t_s = np.ascontiguousarray(t_s, dtype=float)
    gyro_rad_s = np.ascontiguousarray(gyro_rad_s, dtype=float)
    accel_m_s2 = np.ascontiguousarray(accel_m_s2, dtype=float)
    check_rows(path, t_s.shape[0], _line(lines, t_s.shape[0] - 1) if t_s.shape[0] else None)
    check_finite(path, names.get("t", "t"), t_s, lines)
    check_finite(path, names.get("gyro", "gx,gy,gz"), gyro_rad_s, lines)
    check_finite(path, names.get("accel", "ax,ay,az"), accel_m_s2, lines)
    check_time(path, t_s, lines, names.get("t", "t"))
    check_units(
        path,
        t_s,
        gyro_rad_s,
        accel_m_s2,
        mag_uT,
        lines,
        names.get("gyro", "gx,gy,gz"),
        names.get("accel", "ax,ay,az"),
        names.get("mag", "mx,my,mz"),
    )
    meta = dict(meta or {})
    meta["gaps"] = find_gaps(t_s)
    return Recording(
        t_s=t_s,
        gyro_rad_s=gyro_rad_s,
        accel_m_s2=accel_m_s2,
        mag_uT=None if mag_uT is None else np.ascontiguousarray(mag_uT, dtype=float),
        temp_C=None if temp_C is None else np.ascontiguousarray(temp_C, dtype=float),
        meta=meta,
        path=Path(path),
    )
