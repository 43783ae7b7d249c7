"""Register access to one I2C address: the only place that calls the bus object.

The bus is anything duck-typed like ``smbus2.SMBus`` (``read_byte_data``, ``write_byte_data``,
``read_i2c_block_data``, ``write_i2c_block_data``, ``i2c_rdwr``): the real ``SMBus(N)`` on hardware, the
emulators' fake bus in tests. SMBus block transfers stop at 32 bytes (smbus2 ``I2C_SMBUS_BLOCK_MAX``), so
longer bursts (FIFO reads) go out as one plain-I2C combined transaction: write the register address,
repeated start, read N bytes (``i2c_rdwr`` with ``i2c_msg.write`` + ``i2c_msg.read``).

Every bus error (a NACK is ``OSError(121, EREMOTEIO)`` on Linux, some adapters give ENXIO) becomes a
``DeviceError`` whose message names the bus, the address and the register.
"""

from __future__ import annotations

from typing import Any

from ..clock import Clock, SystemClock
from ..errors import DeviceError

__all__ = ["I2CTransport", "SMBUS_BLOCK_MAX", "label"]

SMBUS_BLOCK_MAX = 32
"""Longest SMBus I2C-block transfer (smbus2 0.6.1 ``I2C_SMBUS_BLOCK_MAX``)."""


def label(bus_id: int | str, addr: int) -> str:
    """How errors name a chip: ``i2c:1@0x68``."""
    return f"i2c:{bus_id}@0x{addr:02x}"


class I2CTransport:
    """Register reads and writes at one 7-bit address on one bus.

    Parameters
    ----------
    bus : smbus2.SMBus-like object (owned by the caller).
    bus_id : bus number (or name) used in messages.
    addr : 7-bit I2C address.
    clock : clock used for the datasheet delays (``sleep_s``); VirtualClock in tests.
    """

    def __init__(self, bus: Any, bus_id: int | str, addr: int, clock: Clock | None = None) -> None:
        self.bus = bus
        self.bus_id = bus_id
        self.addr = addr
        self.clock = clock if clock is not None else SystemClock()
        self.rdwr_transfers = 0
        self.block_transfers = 0
        self.tap = None  # a drivers.raw.RawTap: every read is appended (address, register, bytes)

    @property
    def label(self) -> str:
        return label(self.bus_id, self.addr)

    def at(self, addr: int) -> "I2CTransport":
        """A transport to another address on the same bus (companion magnetometer)."""
        return I2CTransport(self.bus, self.bus_id, addr, self.clock)

    def _fail(self, what: str, reg: int, err: OSError) -> DeviceError:
        reason = err.strerror or str(err)
        code = f" (errno {err.errno})" if err.errno is not None else ""
        return DeviceError(f"{self.label}: {what} register 0x{reg:02x} failed: {reason}{code}: "
                           "check wiring/address")

    def read_u8(self, reg: int) -> int:
        try:
            v = int(self.bus.read_byte_data(self.addr, reg)) & 0xFF
        except OSError as err:
            raise self._fail("reading", reg, err) from err
        if self.tap is not None:
            self.tap.add_i2c_read(self.addr, reg, bytes((v,)))
        return v

    def write_u8(self, reg: int, value: int) -> None:
        try:
            self.bus.write_byte_data(self.addr, reg, value & 0xFF)
        except OSError as err:
            raise self._fail("writing", reg, err) from err

    def read_regs(self, reg: int, length: int) -> bytes:
        """Burst-read ``length`` bytes starting at ``reg`` (the chip's auto-increment or FIFO rules)."""
        if length <= 0:
            return b""
        try:
            if length <= SMBUS_BLOCK_MAX:
                self.block_transfers += 1
                data = bytes(self.bus.read_i2c_block_data(self.addr, reg, length))
            else:
                from smbus2 import i2c_msg  # pure-Python module; only the ctypes structure is needed

                write, read = i2c_msg.write(self.addr, [reg]), i2c_msg.read(self.addr, length)
                self.bus.i2c_rdwr(write, read)
                self.rdwr_transfers += 1
                data = bytes(read)
        except OSError as err:
            raise self._fail("burst-reading", reg, err) from err
        if self.tap is not None:
            self.tap.add_i2c_read(self.addr, reg, data)
        return data

    def write_regs(self, reg: int, data: bytes | list[int]) -> None:
        data = bytes(data)
        try:
            if len(data) <= SMBUS_BLOCK_MAX:
                self.bus.write_i2c_block_data(self.addr, reg, list(data))
            else:
                from smbus2 import i2c_msg

                self.bus.i2c_rdwr(i2c_msg.write(self.addr, bytes([reg]) + data))
        except OSError as err:
            raise self._fail("burst-writing", reg, err) from err

    def update_bits(self, reg: int, mask: int, value: int) -> None:
        """Read-modify-write of the bits in ``mask``."""
        old = self.read_u8(reg)
        self.write_u8(reg, (old & ~mask) | (value & mask))

    def sleep_s(self, duration_s: float) -> None:
        self.clock.sleep(duration_s)
