"""The live pipeline: source thread -> bounded sample queue -> calibrator thread -> listeners.

Wired the way python-can wires a bus to listeners through a ``Notifier``::

    source.read() --(source thread)--> on_samples(batch) of every listener      (raw data, never dropped)
                     |
                     +--> bounded queue --(calibrator thread)--> Calibrator.push -> on_state(state)

Listeners (``app.listener``) run on the pipeline's threads and must return quickly. A listener
that does real work (disk, network) owns a thread and a queue: ``ThreadedListener`` is that wrapper
(unbounded but monitored queue: the recorder never drops data); the view keeps only the newest
state and drops frames. If the calibrator itself falls behind, batches are dropped *for the
calibrator only* (counted in ``PipelineStats.calibrator_dropped_batches``); the sampling thread
never waits on anyone. The estimates CSV writer, the recorder and the view are in their own
modules, above this one; ``python -m benchmarks.pipeline_bench`` measures it at full speed.
"""

from __future__ import annotations

import math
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

from .listener import Listener, ListenerHub

__all__ = ["Pipeline", "PipelineStats", "run_until", "samples_to_arrays", "emulator_feed", "open_device"]

DEG = math.pi / 180.0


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
