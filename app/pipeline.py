"""The live pipeline: source thread -> bounded sample queue -> calibrator thread -> listeners.

Wired the way python-can wires a bus to listeners through a ``Notifier``::

    source.read() --(source thread)--> on_samples(batch) of every listener      (raw data, never dropped)
                     |
                     +--> bounded queue --(calibrator thread)--> Calibrator.push -> on_state(state)

Listener callbacks run on the pipeline's threads and must return quickly. A listener that does real
work (disk, network) owns a thread and a queue: ``ThreadedListener`` is that wrapper (unbounded but
monitored queue: the recorder never drops data); the view keeps only the newest state and drops
frames. If the calibrator itself falls behind, batches are dropped *for the calibrator only* (counted
in ``PipelineStats.calibrator_dropped_batches``); the sampling thread never waits on anyone.
"""

from __future__ import annotations

import math
import os
import queue
import threading
import time
from dataclasses import dataclass
from typing import Any, Callable, Iterable

import numpy as np

from drivers.errors import GyrocalError
from drivers.sample import ImuSample
from estimator.calibrator import Calibrator, CalibratorConfig
from estimator.types import CalibrationState

__all__ = [
    "Listener", "ListenerHub", "ThreadedListener", "Pipeline", "PipelineStats", "samples_to_arrays",
    "emulator_feed", "open_device", "EstimatesCsvWriter", "format_estimate_row",
]

DEG = math.pi / 180.0


class Listener:
    """Base class of pipeline listeners (python-can ``Listener`` style). Override what you need."""

    def on_samples(self, samples: list[ImuSample]) -> None:
        """Raw decoded samples, on the source thread, in arrival order. Return quickly."""

    def on_state(self, state: CalibrationState) -> None:
        """One calibrator epoch, on the calibrator thread. Return quickly."""

    def on_raw(self, kind: str, frames: list[tuple[int, bytes]]) -> None:
        """Raw device frames as read off the transport (``drivers.raw.RawTap``): ``kind`` names the
        framing, each frame is (host receive time ns, bytes). On the source thread. Return quickly."""

    def on_annotation(self, kind: str, payload: dict[str, Any]) -> None:
        """A user annotation (e.g. ``"reference"``: a marked static period), from a control thread."""

    def on_error(self, exc: BaseException) -> None:
        """The source or the calibrator failed; the pipeline is stopping."""

    def stop(self) -> None:
        """The pipeline has stopped: flush and release resources."""


class ThreadedListener(Listener):
    """Runs ``inner``'s callbacks on its own thread behind an unbounded queue (never drops).

    ``backlog`` is the number of queued items (monitored: shown in the status, high-water mark kept
    in ``max_backlog``). ``stop()`` drains the queue, then calls ``inner.stop()``.
    """

    def __init__(self, inner: Listener, name: str = "listener") -> None:
        self.inner = inner
        self._q: queue.SimpleQueue = queue.SimpleQueue()
        self.max_backlog = 0
        self.error: BaseException | None = None
        self._thread = threading.Thread(target=self._run, name=f"gyrocal-{name}", daemon=True)
        self._thread.start()

    @property
    def backlog(self) -> int:
        return self._q.qsize()

    def _put(self, item) -> None:
        self._q.put(item)
        n = self._q.qsize()
        if n > self.max_backlog:
            self.max_backlog = n

    def on_samples(self, samples):
        self._put(("s", samples))

    def on_state(self, state):
        self._put(("e", state))

    def on_raw(self, kind, frames):
        self._put(("r", (kind, frames)))

    def on_annotation(self, kind, payload):
        self._put(("a", (kind, payload)))

    def on_error(self, exc):
        self._put(("x", exc))

    def stop(self) -> None:
        self._put(None)
        self._thread.join()
        self.inner.stop()
        if self.error is not None:
            raise self.error

    def _run(self) -> None:
        while True:
            item = self._q.get()
            if item is None:
                return
            if self.error is not None:
                continue  # keep draining; the error is reported at stop()
            kind, payload = item
            try:
                if kind == "s":
                    self.inner.on_samples(payload)
                elif kind == "e":
                    self.inner.on_state(payload)
                elif kind == "r":
                    self.inner.on_raw(*payload)
                elif kind == "a":
                    self.inner.on_annotation(*payload)
                else:
                    self.inner.on_error(payload)
            except BaseException as exc:  # noqa: BLE001 - reported to the owner at stop()
                self.error = exc


def samples_to_arrays(samples: list[ImuSample]):
    """(t_s (N,), gyro_rad_s (N,3), accel_m_s2 (N,3), mag_uT (N,3) NaN rows = no reading, temp_C (N,))."""
    n = len(samples)
    t = np.fromiter((s.t_s for s in samples), float, n)
    g = np.array([s.gyro_rad_s for s in samples], float).reshape(n, 3)
    a = np.array([s.accel_m_s2 for s in samples], float).reshape(n, 3)
    nan3 = (math.nan, math.nan, math.nan)
    m = np.array([s.mag_uT if s.mag_uT is not None else nan3 for s in samples], float).reshape(n, 3)
    temp = np.fromiter((math.nan if s.temp_C is None else s.temp_C for s in samples), float, n)
    return t, g, a, m, temp


def run_until(done: threading.Event, stop: Callable[[], None], duration_s: float | None,
              should_stop: Callable[[], bool] | None = None) -> None:
    """Wait until ``done`` is set, ``duration_s`` has passed (None: no limit) or ``should_stop()``,
    checking every 0.1 s; then call ``stop`` (always, also on an exception)."""
    t_end = None if duration_s is None else time.monotonic() + duration_s
    try:
        while not done.is_set():
            if should_stop is not None and should_stop():
                break
            left = 0.1 if t_end is None else min(0.1, t_end - time.monotonic())
            if left <= 0:
                break
            done.wait(left)
    finally:
        stop()


class ListenerHub:
    """What a pipeline and a replay player share: their listeners, user annotations to them, and
    handing calibrator epochs out (counted in ``stats.epochs``; the newest kept in ``last_state``).
    Subclasses set ``listeners``, ``stats`` and ``last_state``."""

    listeners: list[Listener]

    def add_listener(self, listener: Listener) -> None:
        self.listeners.append(listener)

    def remove_listener(self, listener: Listener) -> None:
        self.listeners = [x for x in self.listeners if x is not listener]

    def annotate(self, kind: str, payload: dict[str, Any]) -> None:
        """Hand a user annotation to every listener (the recorder writes it to ``/annotations``)."""
        for lis in list(self.listeners):
            lis.on_annotation(kind, payload)

    def _emit(self, states: list[CalibrationState]) -> None:
        for s in states:
            self.stats.epochs += 1
            self.last_state = s
            for lis in self.listeners:
                lis.on_state(s)


@dataclass
class PipelineStats:
    samples: int = 0
    batches: int = 0
    dropped_before: int = 0               # sum of ImuSample.dropped_before (device-side gaps)
    non_increasing: int = 0               # samples whose t_s did not advance (not given to the calibrator)
    calibrator_dropped_batches: int = 0   # calibrator queue full: batch skipped by the calibrator only
    calibrator_samples: int = 0
    epochs: int = 0
    started_host_s: float = math.nan
    first_t_s: float = math.nan
    last_t_s: float = math.nan
    last_latency_s: float = math.nan      # host now - t_host of the newest sample, at calibrator output

    @property
    def elapsed_s(self) -> float:
        return time.monotonic() - self.started_host_s if self.started_host_s == self.started_host_s else 0.0

    @property
    def samples_per_s(self) -> float:
        e = self.elapsed_s
        return self.samples / e if e > 0 else 0.0


class Pipeline(ListenerHub):
    """Source -> calibrator -> listeners, on two threads.

    Parameters
    ----------
    source : a ``drivers.source.Source`` (built, not yet opened; ``start`` opens it).
    config : calibrator configuration (e.g. with a saved prior).
    listeners : ``Listener`` objects; more can be added with ``add_listener`` before ``start``.
    inject_gyro_bias_dps : (x, y, z) added to the gyro given to the calibrator (not to listeners'
        raw samples, so recordings stay raw). Settable while running (``inject_gyro_bias_dps``).
    queue_batches : capacity of the calibrator queue in batches.
    read_timeout_s : passed to ``source.read``.
    configure : ``configure(config, source.info) -> config``, called once the source is open (the
        device has told who it is), e.g. to start from the device's saved calibration.
    """

    def __init__(self, source, *, config: CalibratorConfig | None = None, listeners: Iterable[Listener] = (),
                 inject_gyro_bias_dps=None, queue_batches: int = 512, read_timeout_s: float = 0.05,
                 configure: Callable[[Any, Any], Any] | None = None) -> None:
        self.source = source
        self.config = config
        self.listeners: list[Listener] = list(listeners)
        self.inject_gyro_bias_dps = tuple(float(v) for v in (inject_gyro_bias_dps or (0.0, 0.0, 0.0)))
        self.stats = PipelineStats()
        self.error: BaseException | None = None
        self.last_state: CalibrationState | None = None
        self.paused = False
        self._q: queue.Queue = queue.Queue(maxsize=queue_batches)
        self._read_timeout_s = read_timeout_s
        self._stop = threading.Event()
        self._done = threading.Event()
        self._reset = threading.Event()
        self._threads: list[threading.Thread] = []
        self._stopped = False
        self._configure = configure
        self._cal = Calibrator(config)

    # -------------------------------------------------------------- control
    def reset_filter(self) -> None:
        """Start a new calibrator (same config) at the next batch."""
        self._reset.set()

    def start(self) -> Pipeline:
        self.source.open()
        if self._configure is not None:
            try:
                self.config = self._configure(self.config or CalibratorConfig(), self.source.info)
            except BaseException:
                self.source.close()
                raise
            self._cal = Calibrator(self.config)
        self.stats.started_host_s = time.monotonic()
        self._threads = [
            threading.Thread(target=self._source_loop, name="gyrocal-source", daemon=True),
            threading.Thread(target=self._calibrator_loop, name="gyrocal-calibrator", daemon=True),
        ]
        for th in self._threads:
            th.start()
        return self

    @property
    def running(self) -> bool:
        return not self._done.is_set() and bool(self._threads)

    def wait(self, timeout_s: float | None = None) -> bool:
        """Wait until the pipeline ends by itself (source error); True if it did."""
        return self._done.wait(timeout_s)

    def run_for(self, duration_s: float | None, should_stop: Callable[[], bool] | None = None) -> None:
        """Block for ``duration_s`` (None = until the source fails or ``should_stop()``), then stop."""
        run_until(self._done, self.stop, duration_s, should_stop)

    def stop(self) -> None:
        """Stop sampling, let the calibrator finish its queue and last epoch, stop the listeners.

        Re-raises the source/calibrator error, if any, after everything is closed."""
        if self._stopped:
            return
        self._stopped = True
        self._stop.set()
        errors: list[BaseException] = []
        closed = False
        if self._threads:
            self._threads[0].join(timeout=2.0)
            if self._threads[0].is_alive():  # a read that does not return: closing the port ends it
                closed = True
                try:
                    self.source.close()
                except Exception as exc:  # noqa: BLE001
                    errors.append(exc)
        for th in self._threads:
            th.join()
        if not closed:
            try:
                self.source.close()
            except Exception as exc:  # noqa: BLE001
                errors.append(exc)
        for lis in self.listeners:
            try:
                lis.stop()
            except Exception as exc:  # noqa: BLE001
                errors.append(exc)
        if self.error is not None:
            raise self.error
        if errors:
            raise errors[0]

    # -------------------------------------------------------------- threads
    def _fail(self, exc: BaseException) -> None:
        if self.error is None:
            self.error = exc
        for lis in self.listeners:
            try:
                lis.on_error(exc)
            except Exception:  # noqa: BLE001
                pass
        self._stop.set()

    def _source_loop(self) -> None:
        st = self.stats
        try:
            while not self._stop.is_set():
                batch = self.source.read(self._read_timeout_s)
                tap = getattr(self.source, "raw", None)
                frames = tap.take() if tap is not None else None
                if frames:
                    for lis in self.listeners:
                        lis.on_raw(tap.kind, frames)
                if not batch:
                    continue
                st.samples += len(batch)
                st.batches += 1
                st.dropped_before += sum(s.dropped_before for s in batch)
                for lis in self.listeners:
                    lis.on_samples(batch)
                try:
                    self._q.put_nowait(batch)
                except queue.Full:
                    st.calibrator_dropped_batches += 1
        except BaseException as exc:  # noqa: BLE001 - handed to the owner at stop()
            self._fail(exc)
        finally:
            while not self._done.is_set():  # end marker; the calibrator may have died already
                try:
                    self._q.put(None, timeout=0.1)
                    break
                except queue.Full:
                    continue

    def _calibrator_loop(self) -> None:
        st = self.stats
        last_t = -math.inf
        try:
            while True:
                batch = self._q.get()
                if batch is None:
                    break
                if self._reset.is_set():
                    self._reset.clear()
                    self._cal = Calibrator(self.config)
                    last_t = -math.inf
                if self.paused:
                    continue
                t, g, a, m, _temp = samples_to_arrays(batch)
                keep = np.empty(t.shape[0], bool)
                prev = last_t
                for k in range(t.shape[0]):  # the calibrator needs strictly increasing time
                    keep[k] = t[k] > prev
                    if keep[k]:
                        prev = t[k]
                if not keep.all():
                    st.non_increasing += int((~keep).sum())
                    t, g, a, m = t[keep], g[keep], a[keep], m[keep]
                if t.shape[0] == 0:
                    continue
                last_t = float(t[-1])
                if math.isnan(st.first_t_s):
                    st.first_t_s = float(t[0])
                st.last_t_s = last_t
                inj = self.inject_gyro_bias_dps
                if any(inj):
                    g = g + np.asarray(inj) * DEG
                st.calibrator_samples += t.shape[0]
                self._emit(self._cal.push(t, g, a, m))
                th = batch[-1].t_host_ns
                if th is not None:
                    st.last_latency_s = (time.monotonic_ns() - th) * 1e-9
            self._emit(self._cal.finish())
        except BaseException as exc:  # noqa: BLE001
            self._fail(exc)
        finally:
            self._done.set()


# ------------------------------------------------------------------ estimates CSV (live)
def format_estimate_row(s: CalibrationState) -> str:
    """One row in ``app.replay.ESTIMATE_COLUMNS`` layout, formatted as ``write_estimates_csv`` does."""
    b, sg, sc, p = s.gyro_bias_rad_s, s.gyro_bias_sigma_rad_s, s.gyro_scale, s.published
    return (f"{float(s.t_s)!r},{float(b[0])!r},{float(b[1])!r},{float(b[2])!r},"
            f"{float(sg[0])!r},{float(sg[1])!r},{float(sg[2])!r},"
            f"{float(sc[0])!r},{float(sc[1])!r},{float(sc[2])!r},{int(p[0])},{int(p[1])},{int(p[2])},"
            f"{s.motion},{'+'.join(s.active)},{int(s.mag_calibrated)}\n")


class EstimatesCsvWriter(Listener):
    """Writes every calibrator epoch to an estimates CSV (the replay layout). Wrap it in a
    ``ThreadedListener`` so that the disk never stalls the calibrator."""

    def __init__(self, path) -> None:
        from .replay import ESTIMATE_COLUMNS

        self.path = path
        try:
            self._f = open(path, "w", encoding="utf-8", newline="\n")
        except OSError as err:
            raise GyrocalError(f"{path}: cannot write estimates ({err.strerror or err})") from err
        self._f.write(",".join(ESTIMATE_COLUMNS) + "\n")
        self.rows = 0

    def on_state(self, state: CalibrationState) -> None:
        self._f.write(format_estimate_row(state))
        self.rows += 1

    def stop(self) -> None:
        if not self._f.closed:
            self._f.close()


# ------------------------------------------------------------------ devices
def emulator_feed(context: str = "mixed", duration_s: float = 600.0, seed: int = 1, rate_hz: float = 200.0):
    """An ``ArrayFeed`` over a simulated walk (``estimator.sim``), for ``emu:NAME`` devices.

    Returns (feed, sim_meta). The walk is at least 40 s long (the simulator needs an active part
    before its final 20 s static period)."""
    from drivers.feed import ArrayFeed
    from estimator.sim import CONTEXTS, simulate_walk

    if context not in CONTEXTS:
        raise GyrocalError(f"--context {context!r}: unknown (expected one of {', '.join(CONTEXTS)})")
    walk = simulate_walk(context, max(float(duration_s), 40.0), seed, rate_hz=rate_hz)
    return ArrayFeed(*walk.to_feed_arrays()), walk.meta()


def open_device(uri: str, *, context: str = "mixed", duration_s: float | None = None, seed: int = 1,
                **kw: Any):
    """Build (not open) the source of ``uri``; ``emu:NAME`` gets a simulated-walk feed.

    Returns (source, meta) where meta holds the simulated walk's description for emulators."""
    from drivers.registry import open_source, parse_uri

    meta: dict[str, Any] = {}
    if parse_uri(uri).scheme == "emu":
        # the feed holds its last value after its end: make it a bit longer than the run
        feed, meta = emulator_feed(context, (duration_s or 300.0) + 5.0, seed)
        kw.setdefault("feed", feed)
    return open_source(uri, **kw), meta


# ------------------------------------------------------------------ benchmark
def benchmark(device: str = "emu:mpu6050", seconds: float = 10.0, *, view: bool = False,
              record: str | None = None, realtime: bool = False) -> dict[str, float]:
    """Run a device at full speed (emulators on a virtual clock) and print throughput, calibrator
    queue and RSS every second: ``python -m app.pipeline [DEVICE] [SECONDS] [--view] [--record F]
    [--realtime]`` (``--realtime``: emulators at their real rate, to measure the CPU cost of a live run).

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
        from .view import BenchView

        bench_view = BenchView(pipe, port=0)
    if record:
        from .recorder import McapRecorder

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
    import argparse

    ap = argparse.ArgumentParser(description=benchmark.__doc__)
    ap.add_argument("device", nargs="?", default="emu:mpu6050")
    ap.add_argument("seconds", nargs="?", type=float, default=10.0)
    ap.add_argument("--view", action="store_true")
    ap.add_argument("--record")
    ap.add_argument("--realtime", action="store_true")
    a = ap.parse_args()
    benchmark(a.device, a.seconds, view=a.view, record=a.record, realtime=a.realtime)
