"""Raw device frames, as they came off the transport, for the recorder's ``/device/raw`` channel.

A source that has a ``raw`` attribute (a ``RawTap``) appends what it reads: serial byte chunks as
read from the port, HID input reports, I2C register reads. The pipeline takes them after every
``read`` and hands them to listeners (``Listener.on_raw``), so a recording keeps the device's own
bytes next to the decoded samples and a decoder change can be checked against old walks.

The tap is bounded: if nobody takes the frames (a source used without a pipeline), the oldest are
dropped and counted in ``dropped``; the decoded samples are never affected.
"""

from __future__ import annotations

import collections
import struct
import time

__all__ = ["RawTap", "RAW_KINDS", "I2C_READ_HEADER"]

RAW_KINDS = {
    "serial-bytes": "bytes as read from the serial port (chunks at arbitrary boundaries)",
    "hid-report": "one HID input report per frame (report ID first, as hidapi returns it)",
    "i2c-read": "one register read per frame: u8 7-bit address, u8 first register, then the bytes read",
}
I2C_READ_HEADER = struct.Struct("<BB")


class RawTap:
    """Bounded FIFO of (host receive time ns, bytes) frames of one ``kind`` (``RAW_KINDS``)."""

    def __init__(self, kind: str, maxlen: int = 65536) -> None:
        if kind not in RAW_KINDS:
            raise ValueError(f"unknown raw frame kind {kind!r}")
        self.kind = kind
        self._q: collections.deque = collections.deque()
        self.maxlen = maxlen
        self.frames = 0
        self.dropped = 0

    def add(self, data: bytes, t_host_ns: int | None = None) -> None:
        if not data:
            return
        q = self._q
        if len(q) >= self.maxlen:
            q.popleft()
            self.dropped += 1
        q.append((time.monotonic_ns() if t_host_ns is None else t_host_ns, bytes(data)))
        self.frames += 1

    def add_i2c_read(self, addr: int, reg: int, data: bytes) -> None:
        self.add(I2C_READ_HEADER.pack(addr & 0x7F, reg & 0xFF) + bytes(data))

    def take(self) -> list[tuple[int, bytes]]:
        """All frames since the last call, oldest first (safe against a concurrent ``add``)."""
        q = self._q
        out = []
        while q:
            try:
                out.append(q.popleft())
            except IndexError:
                break
        return out
