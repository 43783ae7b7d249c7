"""The live pipeline at full speed: throughput, calibrator queue, latency and memory.

    python -m benchmarks.pipeline_bench [DEVICE] [SECONDS] [--view] [--record F] [--realtime]
"""

from __future__ import annotations

import argparse
import math
import os
import time
from typing import Any

from app.listener import ThreadedListener
from app.pipeline import Pipeline, open_device

__all__ = ["benchmark", "rss_mb"]


def benchmark(device: str = "emu:mpu6050", seconds: float = 10.0, *, view: bool = False,
              record: str | None = None, realtime: bool = False) -> dict[str, float]:
    """Run a device at full speed (emulators on a virtual clock) and print throughput, calibrator
    queue and RSS every second (``--realtime``: emulators at their real rate, to measure the CPU
    cost of a live run).

    At full speed the calibrator (about 4k samples/s on one core) cannot keep up with an emulator:
    the pipeline then skips batches for the calibrator only (counted), never for the recorder."""
    import resource

    from drivers.clock import VirtualClock

    kw: dict[str, Any] = {}
    if device.startswith("emu:") and not realtime:
        kw = {"realtime": False} if device == "emu:bridge" else {"clock": VirtualClock()}
    src, _ = open_device(device, duration_s=600.0, **kw)
    pipe = Pipeline(src)
    bench_view = None
    if view:
        from app.view import BenchView

        bench_view = BenchView(pipe, port=0)
    if record:
        from app.recorder import McapRecorder

        pipe.add_listener(ThreadedListener(McapRecorder(record, source=src), "recorder"))
    t0 = time.monotonic()
    c0 = time.process_time()
    pipe.start()
    last = (0, 0)
    rows = []
    while time.monotonic() - t0 < seconds and not pipe.wait(1.0):
        st = pipe.stats
        rss = rss_mb()
        rows.append((time.monotonic() - t0, st.samples - last[0], st.epochs - last[1], rss))
        last = (st.samples, st.epochs)
        print(f"t={rows[-1][0]:5.1f} s  samples/s={rows[-1][1]:7d}  epochs/s={rows[-1][2]:5d}  "
              f"queue={pipe._q.qsize()} batches  latency={st.last_latency_s * 1e3:.1f} ms  "
              f"skipped batches={st.calibrator_dropped_batches}  RSS={rss:.1f} MB", flush=True)
    pipe.stop()
    if bench_view is not None:
        bench_view.close()
    el = time.monotonic() - t0
    cpu = time.process_time() - c0
    out = {"samples_per_s": pipe.stats.samples / el, "epochs_per_s": pipe.stats.epochs / el,
           "cpu_fraction": cpu / el, "rss_mb": rss_mb(),
           "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024}
    print(" ".join(f"{k}={v:.3g}" for k, v in out.items()))
    return out


def rss_mb() -> float:
    """This process's resident memory in MB (Linux ``/proc``; NaN elsewhere)."""
    try:
        with open("/proc/self/statm") as f:
            return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 2**20
    except (OSError, ValueError):
        return math.nan


if __name__ == "__main__":  # pragma: no cover - benchmark entry point
    ap = argparse.ArgumentParser(description=benchmark.__doc__)
    ap.add_argument("device", nargs="?", default="emu:mpu6050")
    ap.add_argument("seconds", nargs="?", type=float, default=10.0)
    ap.add_argument("--view", action="store_true")
    ap.add_argument("--record")
    ap.add_argument("--realtime", action="store_true")
    a = ap.parse_args()
    benchmark(a.device, a.seconds, view=a.view, record=a.record, realtime=a.realtime)
