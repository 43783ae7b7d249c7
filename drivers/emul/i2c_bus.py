"""The fake I2C bus and the register-file base class every I2C chip emulator builds on.

``FakeI2CBus`` is duck-typed like ``smbus2.SMBus``: ``read_byte_data``, ``write_byte_data``,
``read_i2c_block_data`` (at most 32 bytes, ``ValueError`` above, as smbus2), ``write_i2c_block_data``
and ``i2c_rdwr(*i2c_msg)`` (a write message sets the register pointer and writes the rest; a read message
reads from the pointer and fills the message buffer, as the kernel's combined transaction does). An
address with no chip, or a chip that is not on the bus right now (an AK8963 while its MPU-9250 is not
in bypass), NACKs: ``OSError(121, 'Remote I/O error')``, what Linux raises.

``RegisterDevice`` owns a 256-byte register file (per bank), the register pointer with auto-increment,
and the sampling loop: on every bus access it catches up with the injected clock, producing one sample
per ODR tick from ``feed.at(t)`` (body frame, SI). Subclasses define reset values, read side effects
(FIFO pops, clear-on-read), write side effects (reset, bank select, FIFO reset) and how a sample is
encoded (body -> chip axes with their own mounting table, scale by the range code's LSB, round,
saturate).
"""

from __future__ import annotations

import ctypes
import errno
import math
import os
from typing import Any

import numpy as np

from ..clock import Clock, SystemClock
from ..feed import FeedValue, SensorFeed

__all__ = ["FakeI2CBus", "RegisterDevice", "ByteFifo", "to_counts", "s16_be", "s16_le"]

I2C_M_RD = 0x0001
BLOCK_MAX = 32


class FakeI2CBus:
    """One emulated I2C adapter: address -> register device."""

    def __init__(self, bus_id: int | str = "emu") -> None:
        self.bus_id = bus_id
        self.devices: dict[int, RegisterDevice] = {}
        self.rdwr_calls = 0
        self.rdwr_read_bytes = 0
        self.block_reads = 0
        self.closed = False

    def attach(self, addr: int, device: "RegisterDevice") -> "RegisterDevice":
        self.devices[addr] = device
        return device

    def _device(self, addr: int) -> "RegisterDevice":
        dev = self.devices.get(addr)
        if dev is None or not dev.acks():
            raise OSError(errno.EREMOTEIO, os.strerror(errno.EREMOTEIO))
        return dev

    # smbus2.SMBus duck type -------------------------------------------------------------------
    def read_byte_data(self, i2c_addr: int, register: int, force: Any = None) -> int:
        return self._device(i2c_addr).read(register, 1)[0]

    def write_byte_data(self, i2c_addr: int, register: int, value: int, force: Any = None) -> None:
        self._device(i2c_addr).write(register, bytes([value & 0xFF]))

    def read_i2c_block_data(self, i2c_addr: int, register: int, length: int,
                            force: Any = None) -> list[int]:
        if length > BLOCK_MAX:
            raise ValueError(f"Desired block length over {BLOCK_MAX} bytes")
        self.block_reads += 1
        return list(self._device(i2c_addr).read(register, length))

    def write_i2c_block_data(self, i2c_addr: int, register: int, data: list[int],
                             force: Any = None) -> None:
        if len(data) > BLOCK_MAX:
            raise ValueError(f"Data length cannot exceed {BLOCK_MAX} bytes")
        self._device(i2c_addr).write(register, bytes(data))

    def i2c_rdwr(self, *i2c_msgs: Any) -> None:
        self.rdwr_calls += 1
        for msg in i2c_msgs:
            dev = self._device(msg.addr)
            if msg.flags & I2C_M_RD:
                data = dev.read(dev.pointer, msg.len)
                ctypes.memmove(msg.buf, bytes(data), msg.len)
                self.rdwr_read_bytes += msg.len
            else:
                raw = bytes(msg)
                if raw:
                    dev.pointer = raw[0]
                    if len(raw) > 1:
                        dev.write(raw[0], raw[1:])

    def close(self) -> None:
        self.closed = True

    def __enter__(self) -> "FakeI2CBus":
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()


def to_counts(value: np.ndarray | tuple[float, ...], lsb_per_unit: float, lo: int = -32768,
              hi: int = 32767) -> np.ndarray:
    """SI value(s) -> rounded, saturated integer counts."""
    c = np.rint(np.asarray(value, dtype=float) * lsb_per_unit)
    return np.clip(c, lo, hi).astype(np.int64)


def s16_be(values: Any) -> bytes:
    return np.asarray(values, dtype=np.int64).astype(">i2").tobytes()


def s16_le(values: Any) -> bytes:
    return np.asarray(values, dtype=np.int64).astype("<i2").tobytes()


class ByteFifo:
    """A hardware FIFO: ``capacity`` bytes; when full, the oldest data are dropped in ``drop_unit``
    steps (1 = byte-wise, losing frame alignment as the MPU-6050 does) or new data are refused."""

    def __init__(self, capacity: int, drop_unit: int = 1, overwrite: bool = True) -> None:
        self.capacity = capacity
        self.drop_unit = drop_unit
        self.overwrite = overwrite
        self.buf = bytearray()
        self.dropped_frames = 0

    def __len__(self) -> int:
        return len(self.buf)

    def clear(self) -> None:
        self.buf.clear()

    def push(self, frame: bytes) -> bool:
        """Append a frame; returns True when this overflowed the FIFO."""
        excess = len(self.buf) + len(frame) - self.capacity
        if excess <= 0:
            self.buf += frame
            return False
        if not self.overwrite:
            return True
        drop = int(math.ceil(excess / self.drop_unit)) * self.drop_unit
        del self.buf[:drop]
        self.buf += frame
        self.dropped_frames += 1
        return True

    def pop(self, n: int, filler: int = 0x00) -> bytes:
        out = bytes(self.buf[:n])
        del self.buf[:n]
        if len(out) < n:
            out += bytes([filler]) * (n - len(out))
        return out


class RegisterDevice:
    """Base of every chip emulator.

    Parameters
    ----------
    feed : body-frame physical signals (drivers.feed); ``feed.at(t - t0)``.
    clock : injected clock (VirtualClock in tests).
    rate_scale : the chip oscillator's rate relative to nominal (1.02 = 2 % fast).
    """

    name = "register device"
    fifo_regs: frozenset[int] = frozenset()
    max_backlog = 4096

    def __init__(self, feed: SensorFeed, clock: Clock | None = None, *, rate_scale: float = 1.0,
                 t0_s: float | None = None) -> None:
        self.feed = feed
        self.clock = clock if clock is not None else SystemClock()
        self.t0_s = self.clock.now_s() if t0_s is None else t0_s
        self.rate_scale = rate_scale
        self.pointer = 0
        self.regs = bytearray(256)
        self.samples_produced = 0
        self._period: float | None = None
        self._tick0 = 0.0
        self._k = 0
        self.reset()

    # to override ------------------------------------------------------------------------------
    def reset(self) -> None:
        """Power-on / soft-reset values."""
        self.regs = bytearray(256)
        self._period = None

    def acks(self) -> bool:
        return True

    def sample_period_s(self) -> float | None:
        """Current sampling period (None while asleep / powered down)."""
        return None

    def produce(self, t_s: float, value: FeedValue) -> None:
        """Latch one sample taken at clock time ``t_s``."""

    def skipped(self, n: int) -> None:
        """``n`` ticks passed with nobody reading (only the most recent ones are produced)."""

    def read_reg(self, reg: int) -> int:
        return self.regs[reg]

    def write_reg(self, reg: int, value: int) -> None:
        self.regs[reg] = value

    def next_reg(self, reg: int, start: int) -> int:
        return (reg + 1) & 0xFF

    def read_fifo(self, reg: int, n: int) -> bytes:
        raise NotImplementedError

    # machinery ----------------------------------------------------------------------------------
    def read(self, reg: int, n: int) -> bytes:
        self.advance()
        if reg in self.fifo_regs:
            self.pointer = reg
            return self.read_fifo(reg, n)
        out = bytearray(n)
        start = reg
        for i in range(n):
            out[i] = self.read_reg(reg) & 0xFF
            reg = self.next_reg(reg, start)
        self.pointer = reg
        return bytes(out)

    def write(self, reg: int, data: bytes) -> None:
        self.advance()
        start = reg
        for b in data:
            self.write_reg(reg, b)
            reg = self.next_reg(reg, start)
        self.pointer = reg
        self.retime()

    def retime(self) -> None:
        """Re-read the sampling period after a configuration write; restart ticking on a change."""
        p = self.sample_period_s()
        if p is not None:
            p /= self.rate_scale
        if p != self._period:
            self._period = p
            self._tick0 = self.clock.now_s()
            self._k = 0

    def advance(self) -> None:
        p = self._period
        if p is None:
            return
        now = self.clock.now_s()
        due = int(math.floor((now - self._tick0) / p + 1e-9))  # ticks k = 1 .. due are in the past
        n = due - self._k
        if n <= 0:
            return
        if n > self.max_backlog:
            self.skipped(n - self.max_backlog)
            self._k += n - self.max_backlog
            n = self.max_backlog
        for _ in range(n):
            self._k += 1
            t = self._tick0 + self._k * p
            self.produce(t, self.feed.at(t - self.t0_s))
            self.samples_produced += 1
            if self._period is None:  # the sample ended the measurement (single-shot modes)
                break
