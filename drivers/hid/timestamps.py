"""Unwrapping a pad's free-running sensor counter into device seconds (pure, no clock calls).

A counter of ``modulus`` ticks wraps every ``W = modulus * tick_s`` seconds (DS4: 16 bits of 16/3 us =
349.5 ms; DualSense: 32 bits of 1/3 us = 23.9 min; Switch timer byte: 8 bits). The increment between
two reports is taken modulo ``modulus``; when the host saw a gap long enough to hide whole wraps, the
host gap decides how many: ``n = floor((host_gap + margin - counter_gap) / W)``. ``floor`` (not
``round``) because a report waiting in the OS queue makes the host gap longer than the device gap,
never shorter (ignoring the latency of the previous report, bounded by ``margin_s``).
"""

from __future__ import annotations

import math

__all__ = ["CounterUnwrapper"]


class CounterUnwrapper:
    def __init__(self, modulus: int, tick_s: float, *, margin_s: float = 0.01) -> None:
        self.modulus = modulus
        self.tick_s = tick_s
        self.wrap_s = modulus * tick_s
        self.margin_s = margin_s
        self._ticks: int | None = None
        self._raw = 0
        self._host_s = 0.0

    def reset(self) -> None:
        self._ticks = None

    def update(self, raw: int, host_s: float) -> tuple[float, int]:
        """Device time (s) of counter value ``raw`` received at host time ``host_s`` (s), and the
        increment in ticks since the previous call (0 for the first call and for a repeated value)."""
        if self._ticks is None:
            self._ticks, self._raw, self._host_s = raw, raw, host_s
            return raw * self.tick_s, 0
        delta = (raw - self._raw) % self.modulus
        host_gap = host_s - self._host_s
        if host_gap + self.margin_s > self.wrap_s:
            n = math.floor((host_gap + self.margin_s - delta * self.tick_s) / self.wrap_s)
            if n > 0:
                delta += n * self.modulus
        self._ticks += delta
        self._raw, self._host_s = raw, host_s
        return self._ticks * self.tick_s, delta
