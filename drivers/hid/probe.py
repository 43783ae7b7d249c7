"""What ``gyrocal devices`` says about a pad's calibration without streaming from it.

For the PlayStation pads this reads the calibration feature report exactly as opening the pad does
(:meth:`HidPadSource._read_ps_calibration`: retries of an all-zero or bad-CRC report, Bluetooth
order for the USB wireless adapter), so "nominal scales" here means the same thing it means in a
session. A GET_FEATURE of the calibration report changes nothing on a wired pad (over Bluetooth it
switches the pad to full reports, as any driver does). The Switch Pro is not probed: reading its SPI
flash needs the USB handshake and subcommands, which do change the pad's mode.
"""

from __future__ import annotations

from typing import Any

from ..clock import Clock
from ..errors import BackendUnavailableError, DeviceError
from .ids import pad_for_vid_pid
from .source import HidPadSource, bus_from
from .transport import HidapiTransport, import_hid

__all__ = ["calibration_note"]


def calibration_note(entry: dict, *, device: Any = None, clock: Clock | None = None) -> str | None:
    """``"factory calibration"``, ``"NOMINAL scales (reason)"``, ``"calibration not read (why)"``
    or None when the pad is not probed (Switch Pro, unknown VID:PID). ``device``: an unopened
    ``hid.device``-like object (tests, emulators); otherwise hidapi opens ``entry["path"]``."""
    pad = pad_for_vid_pid(entry.get("vendor_id", 0), entry.get("product_id", 0))
    if pad is None or pad.model not in ("ds4", "dualsense"):
        return None
    bluetooth = bus_from(None, entry)
    src = HidPadSource(f"hid:{pad.model}", pad, device=device, path=entry.get("path"), clock=clock,
                       bluetooth=bluetooth)
    try:
        if device is None:
            device = import_hid("hidraw" if bluetooth else "hid").device()
        src.transport = HidapiTransport(device, src.name)
        src.transport.open(path=entry.get("path"), vendor_id=pad.vendor_id, product_id=pad.product_id)
        try:
            cal = src._read_ps_calibration()
        finally:
            src.transport.close()
    except (DeviceError, BackendUnavailableError) as err:
        return f"calibration not read ({err})"
    if cal.source.startswith("default"):
        return f"NOMINAL scales: {cal.source[len('default '):].strip('()')}"
    return "factory calibration"
