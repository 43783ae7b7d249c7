"""Decode benchmark of the serial stream decoders (``make bench`` hooks ``bench_decoders``)."""

from __future__ import annotations

import time

import numpy as np

from ..source import LinkStats
from . import witmotion as wm
from .csvlines import CsvLinesDecoder

__all__ = ["bench_decoders"]


def _witmotion_stream(n: int, rng: np.random.Generator) -> bytes:
    parts = []
    for a, g, m in zip(rng.integers(-3000, 3000, (n, 3)).tolist(), rng.integers(-3000, 3000, (n, 3)).tolist(),
                       rng.integers(-500, 500, (n, 3)).tolist()):
        parts.append(wm.packet(0x51, [*a, 2500]) + wm.packet(0x52, [*g, 330]) + wm.packet(0x53, [0, 0, 0, 0])
                     + wm.packet(0x54, [*m, 2500]))
    return b"".join(parts)


def _csv_stream(n: int, rng: np.random.Generator) -> bytes:
    v = rng.normal(0, 1, (n, 6))
    return b"\n" + "".join(f"{1000 + 5 * k},{r[0]:.4f},{r[1]:.4f},{r[2]:.4f},{r[3]:.3f},{r[4]:.3f},{r[5]:.3f}\n"
                           for k, r in enumerate(v)).encode()


def bench_decoders(n_samples: int = 50000) -> dict[str, float]:
    """Samples per second decoded by each serial stream decoder (single core, pure Python; the
    stream is fed in 4 KiB reads as a port would deliver it)."""
    rng = np.random.default_rng(0)
    out: dict[str, float] = {}
    cases = {
        "serial.witmotion": (_witmotion_stream(n_samples, rng),
                             lambda st: wm.WitMotionDecoder(st, period_s=0.005, mag_uT_per_lsb=0.058)),
        "serial.csvlines": (_csv_stream(n_samples, rng), lambda st: CsvLinesDecoder(st, time="ms")),
    }
    for name, (blob, make) in cases.items():
        stats = LinkStats()
        dec = make(stats)
        t0 = time.perf_counter()
        for k in range(0, len(blob), 4096):
            dec.feed(blob[k:k + 4096], k * 1e-6)
        dt = time.perf_counter() - t0
        out[name] = stats.samples / dt
    return out


if __name__ == "__main__":
    for key, rate in bench_decoders().items():
        print(f"{key:24s} {rate:12,.0f} samples/s")
