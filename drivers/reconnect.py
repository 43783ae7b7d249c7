"""ReconnectingSource: keeps a live source alive across unplug/replug.

On a :class:`DeviceError` from ``read`` (the pty master closed, the HID handle vanished) it closes the
source, waits with backoff (``backoff_s``, the last value repeating), builds a fresh source with
``factory()`` and opens it, and counts ``stats.reconnects``. Times stay monotonic across the gap: the
new source's device clock restarts or jumps, so its samples are shifted by a constant offset chosen
so that the first sample after the reconnect lands at ``last t + host time spent away``. The samples
lost meanwhile are estimated from that gap and the device's ``odr_hz`` (when known) and reported as
``dropped_samples`` and in ``dropped_before`` of the first new sample. ``read`` never raises for the
outage itself: it returns ``[]`` while the device is away (the caller keeps its state).
"""

from __future__ import annotations

from dataclasses import replace
from typing import Callable

from .clock import Clock
from .errors import DeviceError
from .sample import ImuSample
from .source import DeviceInfo, LinkStats, Source

__all__ = ["ReconnectingSource"]

_COUNTERS = ("samples", "frames_ok", "crc_errors", "framing_errors", "bytes_discarded", "dropped_samples",
             "fifo_overflows")


class ReconnectingSource:
    def __init__(self, factory: Callable[[], Source], *, clock: Clock,
                 backoff_s: tuple[float, ...] = (0.1, 0.2, 0.5, 1, 2)) -> None:
        if not backoff_s:
            raise ValueError("backoff_s must not be empty")
        self.factory = factory
        self.clock = clock
        self.backoff_s = tuple(float(b) for b in backoff_s)
        self.stats = LinkStats()
        self.source: Source | None = None
        self.info = DeviceInfo(uri="", driver="drivers.reconnect", chip="")
        self.last_error: DeviceError | None = None
        self._base = LinkStats()  # counters of the sources closed so far
        self._offset_s = 0.0
        self._last_t: float | None = None
        self._last_host_s: float | None = None
        self._attempt = 0
        self._retry_at = 0.0
        self._need_anchor = False
        self._lost_host_s = 0.0

    def open(self) -> None:
        self.source = self.factory()
        self.source.open()
        self.info = self.source.info

    def _sync_stats(self) -> None:
        cur = self.source.stats if self.source is not None else LinkStats()
        for name in _COUNTERS:
            setattr(self.stats, name, getattr(self._base, name) + getattr(cur, name))

    def _drop_source(self, err: DeviceError) -> None:
        self.last_error = err
        src, self.source = self.source, None
        if src is not None:
            for name in _COUNTERS:
                setattr(self._base, name, getattr(self._base, name) + getattr(src.stats, name))
            try:
                src.close()
            except Exception:  # noqa: BLE001  (a vanished device may fail to close)
                pass
        self._need_anchor = True
        self._lost_host_s = self.clock.now_s()
        self._attempt = 0
        self._retry_at = self._lost_host_s + self.backoff_s[0]

    def _try_reopen(self, timeout_s: float) -> bool:
        wait = self._retry_at - self.clock.now_s()
        if wait > timeout_s:
            self.clock.sleep(max(timeout_s, 0.0))
            return False
        self.clock.sleep(max(wait, 0.0))
        try:
            src = self.factory()
            src.open()
        except DeviceError as err:
            self.last_error = err
            self._attempt += 1
            self._retry_at = self.clock.now_s() + self.backoff_s[min(self._attempt, len(self.backoff_s) - 1)]
            return False
        self.source = src
        self.info = src.info
        self.stats.reconnects += 1
        return True

    @property
    def raw(self):
        """The current device's ``RawTap`` (None while unplugged)."""
        return getattr(self.source, "raw", None) if self.source is not None else None

    def read(self, timeout_s: float) -> list[ImuSample]:
        if self.source is None:
            if not self._try_reopen(timeout_s):
                self._sync_stats()
                return []
        try:
            samples = self.source.read(timeout_s)
        except DeviceError as err:
            self._drop_source(err)
            self._sync_stats()
            return []
        if samples and self._need_anchor and self._last_t is not None:
            away_s = max(self.clock.now_s() - self._last_host_s, 0.0)
            odr = self.info.odr_hz
            period = 1.0 / odr if odr else 0.0
            first_t = self._last_t + max(away_s, period, 1e-6)
            self._offset_s = first_t - samples[0].t_s
            lost = max(0, round(away_s * odr) - 1) if odr else 0
            self._base.dropped_samples += lost
            samples[0] = replace(samples[0], dropped_before=samples[0].dropped_before + lost)
        if samples:
            self._need_anchor = False
            off = self._offset_s
            if off:
                samples = [replace(s, t_s=s.t_s + off) for s in samples]
            self._last_t = samples[-1].t_s
            self._last_host_s = self.clock.now_s()
        self._sync_stats()
        return samples

    def close(self) -> None:
        if self.source is not None:
            self.source.close()
            self.source = None
