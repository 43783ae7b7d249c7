"""A small report transport over hidapi's ``hid.device`` (cython-hidapi 0.15).

hidapi quirks handled here, once (ecosystem.md 4, style-models.md 10):

* ``hid.device`` is a lower-case class with no context manager; ``read(n, timeout_ms=0)`` *blocks*
  when ``timeout_ms`` is 0. Here timeouts are float seconds: ``None`` blocks, ``0`` polls (the handle
  is switched to non-blocking for that call), ``> 0`` waits at most that long.
* Buffers are ``list[int]``; here they are ``bytes``. The first byte is always the report ID.
* Failures are bare ``IOError('read error')`` / ``ValueError('not open')``; here they become one-line
  :class:`~drivers.errors.DeviceError` naming the device (``hid:ds4 054C:05C4 path ...``).

Real and emulated pads share this class: an emulator hands in its fake ``hid.device``.
"""

from __future__ import annotations

import math
from typing import Any, Protocol

from ..errors import BackendUnavailableError, DeviceError

__all__ = ["HidTransport", "HidapiTransport", "import_hid", "enumerate_hid"]


class HidTransport(Protocol):
    name: str

    def read(self, n: int, timeout_s: float | None) -> bytes:
        """One input report (ID at [0]), or ``b""`` on timeout."""
        ...

    def write(self, data: bytes) -> int: ...
    def get_feature_report(self, report_id: int, n: int) -> bytes: ...
    def send_feature_report(self, data: bytes) -> int: ...
    def close(self) -> None: ...


def import_hid(backend: str = "hid") -> Any:
    """A backend module of the ``hidapi`` package, or BackendUnavailableError: ``hid`` (in the Linux
    wheels the libusb backend: USB devices only) or ``hidraw`` (Linux hidraw: USB and Bluetooth)."""
    if backend not in ("hid", "hidraw"):
        raise ValueError(f"unknown hidapi backend {backend!r}")
    try:
        if backend == "hidraw":
            import hidraw as mod  # noqa: PLC0415  (optional backend, imported when a pad is opened)
        else:
            import hid as mod  # noqa: PLC0415
    except ImportError as err:
        raise BackendUnavailableError(
            f"hid: the hidapi package's '{backend}' module cannot be imported ({err}); install 'hidapi'"
            + (" (the hidraw backend, needed for Bluetooth, exists on Linux only)" if backend == "hidraw" else "")
        ) from err
    if not hasattr(mod, "device"):
        raise BackendUnavailableError(
            f"hid: the imported '{backend}' module is not cython-hidapi (PyPI 'hidapi'); uninstall PyPI 'hid'")
    return mod


def enumerate_hid(vendor_id: int = 0, product_id: int = 0, *, backend: str = "hid") -> list[dict]:
    return list(import_hid(backend).enumerate(vendor_id, product_id))


class HidapiTransport:
    """Wraps an *unopened* ``hid.device``-like object; ``open`` opens it by path or VID:PID."""

    def __init__(self, device: Any, name: str) -> None:
        self._dev = device
        self.name = name
        self._nonblocking: bool | None = None
        self._open = False

    def open(self, *, path: bytes | None = None, vendor_id: int = 0, product_id: int = 0) -> None:
        try:
            if path is not None:
                self._dev.open_path(path)
            else:
                self._dev.open(vendor_id, product_id)
        except (OSError, ValueError) as err:
            raise DeviceError(f"{self.name}: cannot open HID device ({err}); is it plugged in and "
                              "readable (udev rule for hidraw)?") from err
        self._open = True

    def product_string(self) -> str | None:
        try:
            return self._dev.get_product_string()
        except (OSError, ValueError):
            return None

    def serial_number(self) -> str | None:
        try:
            return self._dev.get_serial_number_string() or None
        except (OSError, ValueError):
            return None

    def _set_nonblocking(self, on: bool) -> None:
        if self._nonblocking is not on:
            self._dev.set_nonblocking(1 if on else 0)
            self._nonblocking = on

    def read(self, n: int, timeout_s: float | None) -> bytes:
        try:
            if timeout_s is None:
                self._set_nonblocking(False)
                data = self._dev.read(n, 0)
            elif timeout_s <= 0:
                self._set_nonblocking(True)
                data = self._dev.read(n, 0)
            else:
                self._set_nonblocking(False)
                data = self._dev.read(n, max(1, math.ceil(timeout_s * 1000.0)))
        except (OSError, ValueError) as err:
            raise DeviceError(f"{self.name}: HID read failed ({err}): device unplugged?") from err
        return bytes(data)

    def write(self, data: bytes) -> int:
        try:
            n = self._dev.write(bytes(data))
        except (OSError, ValueError) as err:
            raise DeviceError(f"{self.name}: HID write failed ({err})") from err
        if n < 0:
            raise DeviceError(f"{self.name}: HID write of report 0x{data[0]:02X} failed")
        return n

    def get_feature_report(self, report_id: int, n: int) -> bytes:
        try:
            return bytes(self._dev.get_feature_report(report_id, n))
        except (OSError, ValueError) as err:
            raise DeviceError(
                f"{self.name}: feature report 0x{report_id:02X} not answered ({err})") from err

    def send_feature_report(self, data: bytes) -> int:
        try:
            return self._dev.send_feature_report(bytes(data))
        except (OSError, ValueError) as err:
            raise DeviceError(f"{self.name}: sending feature report failed ({err})") from err

    def close(self) -> None:
        if self._open:
            self._open = False
            try:
                self._dev.close()
            except (OSError, ValueError):
                pass
