"""``emu:witmotion``: the real WitMotion serial source (pyserial on a pty) reading an emulated module.

``open_emulated_serial("witmotion", uri, feed=..., clock=..., **kw)`` returns a Source; ``open()``
starts the emulator (:class:`EmulatedWitMotion`, pty + thread) and then opens the real
:class:`drivers.serial.source.WitMotionSource` on the pty's slave path; ``close()`` stops both.
Emulator keywords (what the module's flash holds; default a factory unit): ``baud`` (9600),
``module_rate_hz`` (RRATE, 10 Hz), ``magtype``, ``rate_needs_power_cycle`` (HWT905-style firmware).
Source keywords: ``rate_hz`` (what the driver configures, default 100 Hz for the emulator; URI option
``rate``), ``host_baud`` (a fixed rate to open the port at; default: probe, as on hardware), others go
to WitMotionSource. ``source.emulator`` is the emulator (``unplug()``, ``power_cycle()``).
"""

from __future__ import annotations

from typing import Any

from ..clock import Clock, SystemClock
from ..feed import SensorFeed
from ..serial.source import WitMotionSource
from .serial_witmotion import EmulatedWitMotion

__all__ = ["open_emulated_serial", "EmulatedSerialSource"]


class EmulatedSerialSource:
    def __init__(self, make_emulator, make_source) -> None:
        self._make_emulator = make_emulator
        self._make_source = make_source
        self.emulator: EmulatedWitMotion | None = None
        self.source: WitMotionSource | None = None
        self._probe = make_source("/dev/null")  # info/stats before open (same classes, not opened)

    @property
    def info(self):
        return (self.source or self._probe).info

    @property
    def stats(self):
        return (self.source or self._probe).stats

    def open(self) -> None:
        self.emulator = self._make_emulator()
        self.emulator.start()
        self.source = self._make_source(self.emulator.port)
        try:
            self.source.open()
        except BaseException:
            self.emulator.stop()
            raise

    def read(self, timeout_s: float):
        return self.source.read(timeout_s)

    def close(self) -> None:
        if self.source is not None:
            self.source.close()
        if self.emulator is not None:
            self.emulator.stop()


def open_emulated_serial(name: str, uri: Any, *, feed: SensorFeed, clock: Clock | None = None,
                         **kw: Any) -> EmulatedSerialSource:
    if name != "witmotion":
        raise ValueError(f"no serial emulator named {name!r}")
    clock = clock or SystemClock()
    opts = getattr(uri, "options", {})
    baud = int(kw.pop("baud", opts.get("baud", 9600)))
    module_rate = float(kw.pop("module_rate_hz", 10.0))
    magtype = int(kw.pop("magtype", 4))
    needs_power_cycle = bool(kw.pop("rate_needs_power_cycle", False))
    rate_hz = kw.pop("rate_hz", float(opts["rate"]) if "rate" in opts else 100.0)
    host_baud = kw.pop("host_baud", None)
    text = getattr(uri, "text", str(uri))

    def make_emulator():
        return EmulatedWitMotion(feed, clock, baud=baud, rate_hz=module_rate, magtype=magtype,
                                 rate_needs_power_cycle=needs_power_cycle)

    def make_source(port: str):
        return WitMotionSource(text, port, None if host_baud is None else int(host_baud), rate_hz=rate_hz,
                               clock=clock, **kw)

    return EmulatedSerialSource(make_emulator, make_source)
