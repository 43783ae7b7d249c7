"""``emu:ds4``, ``emu:dualsense``, ``emu:switch-pro``: the real HID driver (drivers.hid.source) over a
fake ``hid.device`` that produces the pad's reports from a SensorFeed on an injected clock.

Emulator options (keyword arguments): ``answer=False`` makes a pad that enumerates but answers no
feature report, subcommand or input report (the "device not answering" case); ``calibration=`` (PS
pads, dict as :data:`DS4_FACTORY_CAL`), ``factory_cal=`` / ``user_cal=`` (Switch, 12 s16 words),
``timestamp_start=`` / ``timer_start=`` (initial counter, to test wrap-around); Switch timing:
``report_interval_s=`` (0.015; 0.011 is the other rate hid-nintendo saw), ``usb_poll_s=`` (0.008),
``timer_tick_s=`` (0.004). Connection: ``bus="bt"`` (or ``emu:NAME?bus=bt``) for Bluetooth
reports, ``corrupt_crc_every=N`` (PS pads over Bluetooth); DS4 USB wireless adapter:
``dongle=True``, ``pad_connected=``, ``blank_calibration_reads=N``. Other keywords go to
:class:`drivers.hid.source.HidPadSource`. The returned source has the fake at ``source.emulator``
(``source.emulator.unplug()`` simulates pulling the cable).
"""

from __future__ import annotations

from typing import Any

from ..clock import Clock, SystemClock
from ..feed import SensorFeed
from ..hid.source import HidPadSource, bus_from, open_hid_source
from ..registry import parse_uri
from .hid_playstation import EmulatedPlayStationPad
from .hid_switch import EmulatedSwitchPro

__all__ = ["open_emulated_hid", "make_emulated_pad"]

_EMULATOR_KW = {"answer", "calibration", "factory_cal", "user_cal", "timestamp_start", "timer_start", "temp_raw",
                "report_interval_s", "usb_poll_s", "timer_tick_s", "bus", "dongle", "pad_connected",
                "corrupt_crc_every", "blank_calibration_reads", "lose_every"}


def make_emulated_pad(name: str, feed: SensorFeed, clock: Clock, **kw: Any):
    if name in ("ds4", "dualsense"):
        return EmulatedPlayStationPad(name, feed, clock, **kw)
    if name == "switch-pro":
        return EmulatedSwitchPro(feed, clock, **kw)
    raise ValueError(f"no HID emulator named {name!r}")


def open_emulated_hid(name: str, uri: Any, *, feed: SensorFeed, clock: Clock | None = None,
                      **kw: Any) -> HidPadSource:
    clock = clock or SystemClock()
    emu_kw = {k: kw.pop(k) for k in list(kw) if k in _EMULATOR_KW}
    # emu:NAME?bus=bt makes a Bluetooth pad; the driver learns the bus from the enumeration entry
    # (hidapi's bus_type), as it does on hardware.
    parsed = parse_uri(uri) if isinstance(uri, str) else uri
    bus = parsed.options.get("bus")
    if bus is not None and "bus" not in emu_kw:
        emu_kw["bus"] = "bt" if bus_from(bus, None) else "usb"  # DeviceError on a bad bus= value
    pad = make_emulated_pad(name, feed, clock, **emu_kw)
    source = open_hid_source(parsed, device=pad, clock=clock, entry=pad.enumerate_entry(), **kw)
    source.emulator = pad
    return source
