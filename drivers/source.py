"""The Source protocol: what the app's pipeline reads samples from, whatever the device.

A source owns its transport and decoder. ``read`` returns the samples decoded since the last call
(possibly none) and never raises for recoverable stream faults: those are counted in ``stats``.
Unplugging raises ``DeviceError`` from ``read``; the app's reconnecting wrapper reopens with backoff.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Protocol

from .sample import ImuSample

__all__ = ["Source", "LinkStats", "DeviceInfo"]


@dataclass
class LinkStats:
    """Counters of a live link (shown in the view's status panel and stored in recordings)."""

    samples: int = 0
    frames_ok: int = 0
    crc_errors: int = 0
    framing_errors: int = 0
    bytes_discarded: int = 0
    dropped_samples: int = 0
    fifo_overflows: int = 0
    reconnects: int = 0


@dataclass
class DeviceInfo:
    """What a device told us about itself (stored as recording metadata)."""

    uri: str
    driver: str
    chip: str
    serial: str | None = None
    firmware: str | None = None
    gyro_range_dps: float | None = None
    accel_range_g: float | None = None
    odr_hz: float | None = None
    scale_factors: dict[str, float] = field(default_factory=dict)
    extra: dict[str, Any] = field(default_factory=dict)


class Source(Protocol):
    info: DeviceInfo
    stats: LinkStats

    def open(self) -> None:
        """Open the transport and configure the device. Raises DeviceError naming the device."""
        ...

    def read(self, timeout_s: float) -> list[ImuSample]:
        """Samples decoded since the last call, waiting at most ``timeout_s`` for the first one."""
        ...

    def close(self) -> None: ...
