"""The one small tree of errors raised at the hardware and file boundary.

Messages always name the port, bus/address, HID path, file and line concerned, so that the CLI can
print ``str(err)`` as its one-line message and exit with status 2.

Recoverable stream faults (CRC failures, sequence gaps, FIFO overflows) are *counted*, not raised.
Bad argument values inside the code raise plain ``ValueError``.
"""

from __future__ import annotations

__all__ = [
    "GyrocalError",
    "DeviceError",
    "BackendUnavailableError",
    "ProtocolError",
    "RecordingError",
    "InputFormatError",
]


class GyrocalError(Exception):
    """Base of every error gyrocal reports to a user."""


class DeviceError(GyrocalError):
    """A device cannot be opened, does not answer, or is not the chip expected.

    Example scenarios: serial port missing, unknown WHO_AM_I ("i2c:1@0x68: WHO_AM_I 0x00, expected
    0x68: check wiring/address"), a HID device that does not answer its feature report.
    """


class BackendUnavailableError(DeviceError):
    """The optional library or OS support a backend needs is missing (hidapi, smbus2, /dev/i2c-N)."""


class ProtocolError(GyrocalError):
    """A byte stream or report cannot be decoded at all (not a single counted frame error)."""


class RecordingError(GyrocalError):
    """A recording cannot be written or read (unwritable folder, full disk, corrupt MCAP)."""


class InputFormatError(GyrocalError):
    """An input file is malformed: the message names the file and, where it applies, the line.

    Example scenarios: NaN rows, non-monotonic or repeated timestamps, missing columns, gyro that
    looks like deg/s where rad/s was expected.
    """

    def __init__(self, path: object, message: str, line: int | None = None) -> None:
        self.path = str(path)
        self.line = line
        self.reason = message
        where = f"{self.path}:{line}" if line is not None else self.path
        super().__init__(f"{where}: {message}")
