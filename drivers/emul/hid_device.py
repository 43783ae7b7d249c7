"""A fake of cython-hidapi's ``hid.device`` for pad emulators (the bus object of the HID drivers).

It reproduces what the driver relies on from the real class: ``open``/``open_path`` (``OSError:
open failed`` on a mismatch), ``read(max_length, timeout_ms=0)`` returning ``list[int]`` (0 ms
blocks unless ``set_nonblocking(1)``; ``[]`` on timeout), ``write``, ``get_feature_report`` /
``send_feature_report`` with the report ID at [0], string getters, ``close``, ``ValueError('not
open')``. Input reports are produced at the pad's report period on the injected clock and queued
like Linux hidraw does (64 reports; the oldest are dropped when the reader falls behind).
``unplug()`` makes every later call fail the way a vanished hidraw node does (``OSError``).
"""

from __future__ import annotations

import math
from collections import deque

from ..clock import Clock, SystemClock
from ..feed import SensorFeed

__all__ = ["FakeHidDevice", "HIDRAW_QUEUE_LEN"]

HIDRAW_QUEUE_LEN = 64  # Linux drivers/hid/hidraw.c HIDRAW_BUFFER_SIZE


class FakeHidDevice:
    report_period_s: float = 0.004

    def __init__(self, feed: SensorFeed, clock: Clock | None, *, vendor_id: int, product_id: int,
                 manufacturer: str, product: str, serial: str, answer: bool = True,
                 path: bytes = b"/dev/hidraw-emulated") -> None:
        self.feed = feed
        self.clock = clock or SystemClock()
        self.vendor_id, self.product_id = vendor_id, product_id
        self.manufacturer, self.product, self.serial = manufacturer, product, serial
        self.answer = answer
        self.path = path
        self.t_power_s = self.clock.now_s()  # device clock starts at power-on (construction)
        self._open = False
        self._unplugged = False
        self._nonblocking = False
        self._queue: deque[bytes] = deque()
        self._next_k = 0
        self.queue_overflows = 0
        self.reports_made = 0
        self.output_log: list[bytes] = []

    # -- what subclasses provide ---------------------------------------------------------------------
    def streaming(self) -> bool:
        return self.answer

    def make_input_report(self, k: int, t_dev_s: float) -> bytes | None:
        raise NotImplementedError

    def feature_report(self, report_id: int) -> bytes | None:
        return None

    def available_s(self, k: int) -> float:
        """Device time at which report ``k`` (generated at ``k * report_period_s``) can be read;
        pads polled by the USB host at a coarser interval override this."""
        return k * self.report_period_s

    def handle_output(self, data: bytes) -> None:
        pass

    # -- helpers for subclasses ----------------------------------------------------------------------
    def device_time_s(self) -> float:
        return self.clock.now_s() - self.t_power_s

    def push_report(self, rep: bytes) -> None:
        self._queue.append(rep)
        while len(self._queue) > HIDRAW_QUEUE_LEN:
            self._queue.popleft()
            self.queue_overflows += 1

    def _produce(self) -> None:
        t = self.device_time_s()
        if not self.streaming():
            self._next_k = math.floor(t / self.report_period_s) + 1
            return
        while self.available_s(self._next_k) <= t:
            k = self._next_k
            self._next_k += 1
            rep = self.make_input_report(k, k * self.report_period_s)
            if rep is not None:
                self.reports_made += 1
                self.push_report(rep)

    def _check(self) -> None:
        if self._unplugged:
            raise OSError("read error")
        if not self._open:
            raise ValueError("not open")

    # -- hid.device API ------------------------------------------------------------------------------
    def open(self, vendor_id: int = 0, product_id: int = 0, serial_number: str | None = None) -> None:
        if self._unplugged or (vendor_id and vendor_id != self.vendor_id) or (
                product_id and product_id != self.product_id):
            raise OSError("open failed")
        self._open = True
        self._queue.clear()
        self._next_k = math.floor(self.device_time_s() / self.report_period_s) + 1

    def open_path(self, path: bytes) -> None:
        if path != self.path:
            raise OSError("open failed")
        self.open()

    def set_nonblocking(self, v: int) -> int:
        self._check()
        self._nonblocking = bool(v)
        return 0

    def read(self, max_length: int, timeout_ms: int = 0) -> list[int]:
        self._check()
        self._produce()
        if not self._queue:
            if self._nonblocking and timeout_ms <= 0:
                return []
            block = timeout_ms <= 0
            deadline = self.clock.now_s() + timeout_ms / 1000.0
            while not self._queue:
                now = self.clock.now_s()
                due = self.t_power_s + self.available_s(self._next_k)
                if not block and due > deadline:
                    self.clock.sleep(deadline - now)
                    self._produce()
                    break
                self.clock.sleep(max(due - now, 1e-6))
                self._check()
                self._produce()
            if not self._queue:
                return []
        return list(self._queue.popleft()[:max_length])

    def write(self, buff) -> int:
        self._check()
        data = bytes(buff)
        self.output_log.append(data)
        self._produce()  # reports due before the command keep their place in the queue
        if self.answer:
            self.handle_output(data)
        return len(data)

    def get_feature_report(self, report_num: int, max_length: int) -> list[int]:
        self._check()
        rep = self.feature_report(report_num) if self.answer else None
        if rep is None:
            raise OSError("get_feature_report failed")  # what hidraw's EPIPE/EIO surfaces as
        return list(rep[:max_length])

    def send_feature_report(self, buff) -> int:
        self._check()
        return len(bytes(buff))

    def get_manufacturer_string(self) -> str:
        self._check()
        return self.manufacturer

    def get_product_string(self) -> str:
        self._check()
        return self.product

    def get_serial_number_string(self) -> str:
        self._check()
        return self.serial

    def close(self) -> None:
        self._open = False

    # -- test hooks ------------------------------------------------------------------------------------
    def unplug(self) -> None:
        self._unplugged = True

    def enumerate_entry(self) -> dict:
        return {"path": self.path, "vendor_id": self.vendor_id, "product_id": self.product_id,
                "serial_number": self.serial, "release_number": 0x0100,
                "manufacturer_string": self.manufacturer, "product_string": self.product,
                "usage_page": 1, "usage": 5, "interface_number": 0}
