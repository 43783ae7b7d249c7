"""Decoder throughput: samples/s per chip decoder on FIFO batches of realistic size.

``bench_decoders()`` returns ``{name: samples_per_s}``; ``make bench`` prints it. The buffers are
encoded with the emulators' own encoders' formats (random in-range counts), so the figures measure the
pure decode path only (no bus, no ImuSample construction; ``source_samples`` measures that part).
"""

from __future__ import annotations

import time
from typing import Callable

import numpy as np

from .ak8963 import decode_ak8963
from .ak09916 import decode_ak09916
from .bmi160 import decode_bmi160_fifo
from .hmc5883l import decode_hmc5883l
from .icm20948 import decode_icm20948_fifo
from .icm42688 import PACKET_DTYPE, decode_icm42688_fifo
from .lis3mdl import decode_lis3mdl
from .lsm6dsox import decode_lsm6dsox_fifo
from .mpu6050 import MPU6050, decode_mpu_fifo
from .qmc5883l import decode_qmc5883l

__all__ = ["bench_decoders"]


def _rate(fn: Callable[[], object], samples_per_call: int, min_time_s: float) -> float:
    fn()
    calls, t0 = 0, time.perf_counter()
    while True:
        for _ in range(20):
            fn()
        calls += 20
        dt = time.perf_counter() - t0
        if dt >= min_time_s:
            return calls * samples_per_call / dt


def _buffers(n: int, rng: np.random.Generator) -> dict[str, bytes]:
    counts = rng.integers(-20000, 20000, size=(n, 7))
    mpu = counts.astype(">i2").tobytes()
    p = np.zeros(n, dtype=PACKET_DTYPE)
    p["header"], p["accel"], p["gyro"], p["temp"] = 0x68, counts[:, :3], counts[:, 3:6], 10
    words = np.zeros((2 * n, 7), dtype=np.uint8)
    slot = (np.arange(n) & 3) << 1
    words[0::2, 0] = (0x01 << 3) | slot
    words[1::2, 0] = (0x02 << 3) | slot
    words[0::2, 1:] = counts[:, 0:3].astype("<i2").view(np.uint8).reshape(n, 6)
    words[1::2, 1:] = counts[:, 3:6].astype("<i2").view(np.uint8).reshape(n, 6)
    bmi = np.zeros((n, 13), dtype=np.uint8)
    bmi[:, 0] = 0x8C
    bmi[:, 1:] = counts[:, :6].astype("<i2").view(np.uint8).reshape(n, 12)
    return {"mpu": mpu, "icm42688": p.tobytes(), "lsm6dsox": words.tobytes(), "bmi160": bmi.tobytes()}


def bench_decoders(batch: int = 32, min_time_s: float = 0.2, seed: int = 0) -> dict[str, float]:
    """Samples per second of each decoder, FIFO batches of ``batch`` samples (one poll's worth)."""
    rng = np.random.default_rng(seed)
    b = _buffers(batch, rng)
    g, a = 1.33e-4, 5.98e-4
    ak8963 = bytes([0x01]) + np.array([100, -200, 300], "<i2").tobytes() + bytes([0x10])
    ak09916 = bytes([0x01]) + np.array([100, -200, 300], "<i2").tobytes() + bytes([0, 0x00])
    lis = bytes([0x0F]) + np.array([100, -200, 300, 40], "<i2").tobytes()
    qmc = np.array([100, -200, 300], "<i2").tobytes()
    hmc = np.array([100, 300, -200], ">i2").tobytes()
    scale = (0.15, 0.15, 0.15)
    return {
        "mpu6050": _rate(lambda: decode_mpu_fifo(b["mpu"], g, a, MPU6050), batch, min_time_s),
        "icm20948": _rate(lambda: decode_icm20948_fifo(b["mpu"], g, a), batch, min_time_s),
        "icm42688": _rate(lambda: decode_icm42688_fifo(b["icm42688"], g, a), batch, min_time_s),
        "lsm6dsox": _rate(lambda: decode_lsm6dsox_fifo(b["lsm6dsox"], g, a), batch, min_time_s),
        "bmi160": _rate(lambda: decode_bmi160_fifo(b["bmi160"], g, a, 25.0), batch, min_time_s),
        "ak8963": _rate(lambda: decode_ak8963(ak8963, scale), 1, min_time_s),
        "ak09916": _rate(lambda: decode_ak09916(ak09916), 1, min_time_s),
        "lis3mdl": _rate(lambda: decode_lis3mdl(lis, 0.0146), 1, min_time_s),
        "qmc5883l": _rate(lambda: decode_qmc5883l(0x01, qmc, 0.00833), 1, min_time_s),
        "hmc5883l": _rate(lambda: decode_hmc5883l(hmc, 0.0917), 1, min_time_s),
    }


if __name__ == "__main__":  # pragma: no cover
    for name, rate in bench_decoders().items():
        print(f"{name:10s} {rate:12.0f} samples/s")
