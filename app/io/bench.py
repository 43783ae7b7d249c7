"""Load-time figures for the readers: ``python -m app.io.bench [DATA_ROOT]`` prints a table.

Times every shared recording under ``data/real`` (default ``../shared/data/real`` next to the
project) and a synthetic 600 s, 100 Hz gyrocal CSV (60k rows, with magnetometer and temperature).
Figures only; nothing is asserted.
"""

from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from . import describe, load_recording
from .gyrocal_csv import write_gyrocal_csv

_SHARED = [
    "tyrex-attitude-smartphones/android/Thibaud_Nexus5_NoDist_Texting",
    "tyrex-attitude-smartphones/android/calib_gyr_Nexus5_d1",
    "xio-fusion-sample/sensor_data.csv",
    "xio-gait-tracking-ngimu/long_walk.csv",
    "mobgap-example-lowerback/MS/001/TimeMeasure1_Test11_Trial1.csv",
    "sunsided-mpu6050-static/unmoved-x-pointing-up",
]


def _time(path: Path, repeat: int = 3) -> tuple[float, object]:
    best = float("inf")
    rec = None
    for _ in range(repeat):
        t0 = time.perf_counter()
        rec = load_recording(path)
        best = min(best, time.perf_counter() - t0)
    return best, rec


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    root = Path(argv[0]) if argv else Path(__file__).resolve().parents[2].parent / "shared" / "data" / "real"
    print(f"{'recording':<66} {'rows':>7} {'ms':>7} {'rows/s':>10}")
    with tempfile.TemporaryDirectory() as tmp:
        n = 60_000
        rng = np.random.default_rng(0)
        t = np.arange(n) / 100.0
        mag = np.full((n, 3), np.nan)
        mag[::2] = rng.normal(0, 1, (n // 2, 3)) + [20.0, 0.0, -40.0]
        p = Path(tmp) / "walk_600s_100hz.csv"
        write_gyrocal_csv(p, t, rng.normal(0, 0.3, (n, 3)), rng.normal(0, 0.5, (n, 3)) + [0, 0, 9.8], mag,
                          25.0 + 0.01 * rng.normal(size=n))
        jobs = [("synthetic gyrocal CSV 600 s @ 100 Hz (mag, temp)", p)]
        jobs += [(name, root / name) for name in _SHARED if (root / name).exists()]
        for name, path in jobs:
            dt, rec = _time(path)
            print(f"{name[-66:]:<66} {len(rec):>7} {dt * 1e3:>7.0f} {len(rec) / dt:>10,.0f}")
            print(f"    {describe(rec)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
