"""A recording played back as if live: ``gyrocal replay F --view [--speed 1|4|max]``.

``ReplayPlayer`` paces a ``Recording``'s samples by their timestamps (``speed`` x real time, or as
fast as the calibrator runs) into a fresh ``Calibrator`` on its own thread and hands every epoch to
its listeners, so the bench view (``app.view.BenchView(replay=player)``) shows it exactly as it
shows a device. Pause holds the clock; ``seek(t)`` restarts the calibrator and fast-forwards it
without pacing over the recording's first ``t`` seconds, then plays on from there.

It offers the parts of ``app.pipeline.Pipeline`` the view reads (``source.info``, ``source.stats``,
``stats``, ``inject_gyro_bias_dps``, ``reset_filter``, listeners); there is no queue: the one thread
reads, calibrates and emits, so a seek can never mix epochs of before and after it.
"""

from __future__ import annotations

import math
import threading
import time
from dataclasses import dataclass
from typing import Callable

import numpy as np

from drivers.source import DeviceInfo, LinkStats
from estimator.calibrator import Calibrator, CalibratorConfig

from .io.recording import Recording
from .listener import Listener, ListenerHub
from .pipeline import PipelineStats, run_until

__all__ = ["ReplayPlayer", "run_replay_view"]

DEG = math.pi / 180.0


@dataclass
class _ReplaySourceInfo:
    info: DeviceInfo
    stats: LinkStats


class ReplayPlayer(ListenerHub):
    """Plays ``rec`` into a calibrator, paced by its timestamps.

    Parameters
    ----------
    rec : the recording (any ``load_input`` result).
    speed : x real time; ``math.inf`` = unpaced.
    config : calibrator configuration (a fresh calibrator at start, on every seek and reset).
    inject_gyro_bias_dps : (x, y, z) added to the gyro before calibrating; settable while playing.
    chunk_s : at most this much recording time per calibrator call while paced.
    """

    def __init__(self, rec: Recording, *, speed: float = 1.0, config: CalibratorConfig | None = None,
                 inject_gyro_bias_dps=None, chunk_s: float = 0.05, name: str | None = None) -> None:
        if len(rec) < 2:
            raise ValueError("recording too short to replay")
        self.rec = rec
        self.name = name or (str(rec.path) if rec.path is not None else "recording")
        self.speed = float(speed)
        self.config = config
        self.chunk_s = float(chunk_s)
        self.inject_gyro_bias_dps = tuple(float(v) for v in (inject_gyro_bias_dps or (0.0, 0.0, 0.0)))
        meta = rec.meta or {}
        self.source = _ReplaySourceInfo(
            DeviceInfo(uri=f"replay:{self.name}", driver="replay", chip=str(meta.get("chip") or meta.get("format")
                                                                            or "recording"),
                       odr_hz=rec.rate_hz),
            LinkStats())
        self.stats = PipelineStats()
        self.listeners: list[Listener] = []
        self.on_restart: list[Callable[[], None]] = []  # called (on the player thread) before a restart
        self.last_state = None
        self.error: BaseException | None = None
        self.restarts = 0
        self._t = np.asarray(rec.t_s, float)
        self._t0 = float(self._t[0])
        self._i = 0
        self._lock = threading.Lock()
        self._seek_to: float | None = None
        self._reset = False
        self._paused = threading.Event()
        self._stop = threading.Event()
        self._done = threading.Event()
        self._wake = threading.Event()
        self._finished = False
        self._re_anchor = False
        self._thread: threading.Thread | None = None

    # -------------------------------------------------------------- Pipeline-like surface
    @property
    def duration_s(self) -> float:
        return float(self._t[-1] - self._t0)

    @property
    def position_s(self) -> float:
        """Recording time reached (s from its start)."""
        i = min(self._i, len(self._t) - 1)
        return float(self._t[i] - self._t0) if self._i > 0 else 0.0

    @property
    def finished(self) -> bool:
        return self._finished

    @property
    def paused(self) -> bool:
        return self._paused.is_set()

    @property
    def running(self) -> bool:
        return self._thread is not None and not self._done.is_set()

    def pause(self) -> None:
        self._paused.set()
        self._wake.set()

    def resume(self) -> None:
        self._paused.clear()
        self._wake.set()

    def set_speed(self, speed: float) -> None:
        with self._lock:
            self.speed = float(speed)
            self._re_anchor = True
        self._wake.set()

    def seek(self, t_s: float) -> None:
        """Restart from ``t_s`` s after the recording's start (clipped to the recording)."""
        with self._lock:
            self._seek_to = min(max(float(t_s), 0.0), self.duration_s)
        self._wake.set()

    def reset_filter(self) -> None:
        """A fresh calibrator from the current position on (no fast-forward)."""
        with self._lock:
            self._reset = True
        self._wake.set()

    def start(self) -> ReplayPlayer:
        self.stats.started_host_s = time.monotonic()
        self._thread = threading.Thread(target=self._run, name="gyrocal-replay", daemon=True)
        self._thread.start()
        return self

    def wait(self, timeout_s: float | None = None) -> bool:
        return self._done.wait(timeout_s)

    def wait_finished(self, timeout_s: float) -> bool:
        """Wait until the end of the recording has been played (or the player stopped)."""
        t_end = time.monotonic() + timeout_s
        while not self._finished and not self._done.is_set() and time.monotonic() < t_end:
            time.sleep(0.01)
        return self._finished

    def run_for(self, duration_s: float | None, should_stop: Callable[[], bool] | None = None) -> None:
        run_until(self._done, self.stop, duration_s, should_stop)

    def stop(self) -> None:
        self._stop.set()
        self._wake.set()
        if self._thread is not None:
            self._thread.join()
        errors = []
        for lis in self.listeners:
            try:
                lis.stop()
            except Exception as exc:  # noqa: BLE001
                errors.append(exc)
        if self.error is not None:
            err, self.error = self.error, None
            raise err
        if errors:
            raise errors[0]

    # -------------------------------------------------------------- the player thread
    def _push(self, cal: Calibrator, a: int, b: int) -> list:
        rec = self.rec
        g = rec.gyro_rad_s[a:b]
        inj = self.inject_gyro_bias_dps
        if any(inj):
            g = g + np.asarray(inj) * DEG
        m = None if rec.mag_uT is None else rec.mag_uT[a:b]
        st = self.stats
        if math.isnan(st.first_t_s):
            st.first_t_s = float(self._t[a])
        st.last_t_s = float(self._t[b - 1])
        st.samples += b - a
        st.calibrator_samples += b - a
        st.batches += 1
        self.source.stats.samples += b - a
        return cal.push(self._t[a:b], g, rec.accel_m_s2[a:b], m)

    def _fast_forward(self, cal: Calibrator, j: int) -> None:
        """Calibrate samples [0, j) unpaced (epochs shown as they come, so the plot has the history)."""
        step = 4000
        for a in range(0, j, step):
            if self._stop.is_set():
                return
            b = min(j, a + step)
            self._emit(self._push(cal, a, b))
            self._i = b

    def _run(self) -> None:
        t, n = self._t, len(self._t)
        try:
            cal = Calibrator(self.config)
            anchor_wall, anchor_rec = time.monotonic(), t[0]
            while not self._stop.is_set():
                with self._lock:
                    seek, self._seek_to = self._seek_to, None
                    reset, self._reset = self._reset, False
                    re_anchor, self._re_anchor = self._re_anchor, False
                if seek is not None:
                    for cb in self.on_restart:
                        cb()
                    self.restarts += 1
                    self._finished = False
                    cal = Calibrator(self.config)
                    self._i = 0
                    self._fast_forward(cal, int(np.searchsorted(t, self._t0 + seek, side="left")))
                    re_anchor = True
                elif reset:
                    cal = Calibrator(self.config)
                if re_anchor:
                    anchor_wall, anchor_rec = time.monotonic(), t[min(self._i, n - 1)]
                if self._paused.is_set() or self._finished:
                    self._wake.wait(0.1)
                    self._wake.clear()
                    anchor_wall, anchor_rec = time.monotonic(), t[min(self._i, n - 1)]
                    continue
                i = self._i
                if i >= n:
                    self._emit(cal.finish())
                    self._finished = True
                    continue
                speed = self.speed
                if math.isinf(speed):
                    j = min(n, i + 2000)
                else:
                    due = anchor_rec + (time.monotonic() - anchor_wall) * speed
                    j = int(np.searchsorted(t, min(due, t[i] + self.chunk_s * max(speed, 1.0)), side="right"))
                    if j <= i:  # nothing due yet: sleep until the next sample is
                        wait = (t[i] - due) / speed
                        self._wake.wait(min(max(wait, 0.001), 0.1))
                        self._wake.clear()
                        continue
                self._emit(self._push(cal, i, j))
                self._i = j
                if not math.isinf(speed):
                    # the wall time at which the newest sample was due: replay's "receive time"
                    self.stats.last_latency_s = time.monotonic() - (anchor_wall + (t[j - 1] - anchor_rec) / speed)
        except BaseException as exc:  # noqa: BLE001 - handed to the owner at stop()
            self.error = exc
            for lis in self.listeners:
                try:
                    lis.on_error(exc)
                except Exception:  # noqa: BLE001
                    pass
        finally:
            self._done.set()


def run_replay_view(args, rec: Recording, config: CalibratorConfig | None) -> int:
    """``gyrocal replay F --view``: the bench view driven by a ``ReplayPlayer`` until Ctrl-C.

    The first stdout line is JSON ``{"url": ..., "port": ..., "device": "replay:F"}``."""
    import sys

    from drivers.errors import GyrocalError

    from .session import StopFlag
    from .view import BenchView, announce, parse_speed

    try:
        player = ReplayPlayer(rec, speed=parse_speed(args.speed), config=config,
                              inject_gyro_bias_dps=args.inject_gyro_bias_dps, name=str(args.input))
    except ValueError as err:
        raise GyrocalError(f"{args.input}: {err}") from None
    stop = StopFlag()
    view = BenchView(replay=player, host=getattr(args, "host", "127.0.0.1"), port=getattr(args, "port", 8080),
                     context=(rec.meta or {}).get("context"))
    player.start()
    announce(view, player.source.info.uri, "gyrocal replay view", no_browser=getattr(args, "no_browser", False))
    try:
        player.run_for(getattr(args, "duration", None), stop)
    finally:
        view.close()
    s = player.last_state
    if s is not None:
        b = np.asarray(s.gyro_bias_rad_s) / DEG - np.asarray(player.inject_gyro_bias_dps)
        print(f"replayed up to t = {player.position_s:.1f} s of {player.duration_s:.1f} s; bias (deg/s) "
              + ", ".join(f"{v:+.4f}" for v in b))
    sys.stdout.flush()
    return 0
