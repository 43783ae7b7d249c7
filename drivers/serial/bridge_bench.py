"""Benchmarks of the bridge decode path (``python -m drivers.serial.bridge_bench``; hooked into make bench).

``bench_decoder``: bytes -> frames (COBS, CRC, seq/time tracking) and frames -> ImuSample (scales,
axis map), on a realistic stream (8 samples per frame with temperature, noisy counts).
``bench_virtual_board``: the whole serial path (C firmware on the pty, unpaced) in samples/s.
"""

from __future__ import annotations

import math
import random
import time

from firmware_bridge.codec import FrameDecoder, Hello, HelloFlags, ImuBatch, encode_message

from .bridge import scale_batch

__all__ = ["bench_decoder", "bench_virtual_board", "main"]


def _stream(n_frames: int, spf: int = 8) -> bytes:
    rng = random.Random(0)
    out = []
    for k in range(n_frames):
        recs = tuple((rng.randint(-300, 300), rng.randint(-300, 300), 4096 + rng.randint(-50, 50),
                      rng.randint(-2000, 2000), rng.randint(-2000, 2000), rng.randint(-2000, 2000),
                      -3400 + rng.randint(-5, 5)) for _ in range(spf))
        out.append(encode_message(ImuBatch(5000, False, True, recs), k, k * spf * 5000))
    return b"".join(out)


def bench_decoder(n_frames: int = 20_000, spf: int = 8) -> dict:
    """Decode throughput in samples/s (target >= 50 000). Returns and prints the figures."""
    data = _stream(n_frames, spf)
    hello = Hello((1, 0, 0), HelloFlags.HAS_TEMP, "MPU-6050", "bench", 0x68, spf, 2000, 8, 0, 200.0,
                  math.radians(1 / 16.4), 9.80665 / 4096, 0.0, 1 / 340, 36.53)
    dec = FrameDecoder(synced=True)
    t0 = time.perf_counter()
    frames = []
    for i in range(0, len(data), 4096):  # as a serial port delivers it
        frames += dec.feed(data[i:i + 4096], 0)
    t1 = time.perf_counter()
    samples = 0
    for f in frames:
        samples += len(scale_batch(f.message, hello, f.time_us, t_host_ns=f.t_host_ns))
    t2 = time.perf_counter()
    n = n_frames * spf
    assert len(frames) == n_frames and samples == n
    result = {
        "samples": n,
        "bytes": len(data),
        "frames_per_s": n_frames / (t1 - t0),
        "decode_samples_per_s": n / (t1 - t0),
        "decode_and_scale_samples_per_s": n / (t2 - t0),
        "bytes_per_sample": len(data) / n,
    }
    print(f"bridge decoder: {result['decode_samples_per_s']:,.0f} samples/s decoded "
          f"({result['frames_per_s']:,.0f} frames/s), {result['decode_and_scale_samples_per_s']:,.0f} "
          f"samples/s to ImuSample, {result['bytes_per_sample']:.1f} wire bytes/sample")
    return result


def bench_virtual_board(duration_s: float = 2.0) -> dict:
    """Unpaced virtual board -> pty -> BridgeSource, samples/s through the whole serial path."""
    import numpy as np

    from ..emul.serial_virtual_board import open_virtual_board_source
    from ..feed import ArrayFeed

    t = np.arange(0.0, 10.0, 0.01)
    feed = ArrayFeed(t, np.tile([0.1, 0.2, 0.3], (len(t), 1)), np.tile([0, 0, 9.81], (len(t), 1)))
    src = open_virtual_board_source("bridge", None, feed=feed, realtime=False)
    try:
        src.open()
        n, t0 = 0, time.perf_counter()
        while time.perf_counter() - t0 < duration_s:
            n += len(src.read(0.1))
        elapsed = time.perf_counter() - t0
    finally:
        src.close()
    result = {"samples": n, "samples_per_s": n / elapsed}
    print(f"virtual board end to end (unpaced): {result['samples_per_s']:,.0f} samples/s")
    return result


def main() -> None:
    bench_decoder()
    bench_virtual_board()


if __name__ == "__main__":
    main()
