"""Injectable clocks: real time for hardware and live emulators, virtual time for fast tests.

Emulators and sources never call ``time.sleep`` or ``time.monotonic`` directly; they ask a clock, so the
same emulator can run at the device's real pace (``SystemClock``) or as fast as the CPU allows
(``VirtualClock``, where ``sleep`` only advances the clock).
"""

from __future__ import annotations

import threading
import time
from typing import Protocol

__all__ = ["Clock", "SystemClock", "VirtualClock"]


class Clock(Protocol):
    def now_s(self) -> float: ...
    def sleep(self, duration_s: float) -> None: ...


class SystemClock:
    """Monotonic host time."""

    def now_s(self) -> float:
        return time.monotonic()

    def sleep(self, duration_s: float) -> None:
        if duration_s > 0:
            time.sleep(duration_s)


class VirtualClock:
    """A clock that only moves when someone sleeps on it (thread-safe)."""

    def __init__(self, start_s: float = 0.0) -> None:
        self._t_s = start_s
        self._lock = threading.Lock()

    def now_s(self) -> float:
        with self._lock:
            return self._t_s

    def sleep(self, duration_s: float) -> None:
        if duration_s > 0:
            with self._lock:
                self._t_s += duration_s
