"""``gyrocal devices``: list serial ports, HID pads with known VID:PID and I2C chips found by WHO_AM_I.

Each kind prints its own section, with a clear "none found" line (and why, when a backend is
missing); the URIs printed can be given to ``--device``. Exit status 0.
"""

from __future__ import annotations

import argparse
from typing import Callable, TextIO

__all__ = ["add_arguments", "run", "list_serial_ports", "list_hid_pads", "list_i2c", "render"]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--all-hid", action="store_true",
                        help="also list HID devices whose VID:PID gyrocal does not know")


def list_serial_ports() -> tuple[list[str], str | None]:
    try:
        from serial.tools import list_ports  # noqa: PLC0415
    except ImportError as err:
        return [], f"pyserial missing ({err})"
    lines = []
    for p in sorted(list_ports.comports(), key=lambda p: p.device):
        ids = f" {p.vid:04X}:{p.pid:04X}" if p.vid is not None and p.pid is not None else ""
        desc = p.description if p.description and p.description != "n/a" else ""
        lines.append(f"serial:{p.device}  {desc}{ids}".rstrip()
                     + "   (protocol=bridge|witmotion|csv)")
    return lines, None


def list_hid_pads(enumerate_fn: Callable[[], list[dict]] | None = None, *, show_all: bool = False,
                  probe: Callable[[dict], str | None] | None = None) -> tuple[list[str], str | None]:
    """``probe(entry)``: a note on the pad's calibration appended to its line (``run`` passes
    drivers.hid.probe.calibration_note: "NOMINAL scales: ..." when the factory one is unusable)."""
    from drivers.errors import BackendUnavailableError  # noqa: PLC0415
    from drivers.hid.ids import format_vid_pid, pad_for_vid_pid  # noqa: PLC0415

    if enumerate_fn is None:
        from drivers.hid.transport import enumerate_hid  # noqa: PLC0415
        enumerate_fn = enumerate_hid
    try:
        entries = enumerate_fn()
    except BackendUnavailableError as err:
        return [], str(err)
    except OSError as err:
        return [], f"hid enumeration failed ({err})"
    lines, seen = [], set()
    for e in entries:
        vid, pid, path = e.get("vendor_id", 0), e.get("product_id", 0), e.get("path", b"")
        if (vid, pid, path) in seen:
            continue
        seen.add((vid, pid, path))
        path_s = path.decode(errors="replace") if isinstance(path, bytes) else str(path)
        pad = pad_for_vid_pid(vid, pid)
        if pad is not None:
            note = probe(e) if probe is not None else None
            lines.append(f"hid:{pad.model}  {pad.label} {format_vid_pid(vid, pid)} path {path_s}"
                         + (f"  [{note}]" if note else ""))
        elif show_all:
            lines.append(f"({format_vid_pid(vid, pid)} {e.get('product_string') or ''} path {path_s}: not supported)")
    return lines, None


def list_i2c() -> tuple[list[str], str | None]:
    try:
        from drivers.i2c.scan import list_i2c_buses  # noqa: PLC0415
    except ImportError as err:
        return [], f"I2C scanning unavailable ({err})"
    lines = []
    buses = list_i2c_buses()
    for bus in buses:
        if bus.get("error"):
            lines.append(f"({bus.get('path', bus.get('bus'))}: {bus['error']})")
            continue
        for chip in bus.get("chips", []):
            uri = chip.get("uri") or f"i2c:{bus.get('bus')}:{chip.get('chip')}"
            addr = chip.get("addr")
            where = f" at 0x{addr:02X}" if isinstance(addr, int) else ""
            lines.append(f"{uri}  {chip.get('chip')}{where} on {bus.get('path')}")
    if not buses:
        return [], "no /dev/i2c-* bus nodes"
    if not any(not line.startswith("(") for line in lines):
        lines.append(f"(no known chip answered on {len(buses)} bus(es))")
    return lines, None


def render(sections: list[tuple[str, list[str], str | None]], out: TextIO) -> None:
    for title, lines, why in sections:
        print(f"{title}:", file=out)
        found = [ln for ln in lines if not ln.startswith("(")]
        for ln in lines:
            print(f"  {ln}", file=out)
        if not found:
            print(f"  none found{f' ({why})' if why else ''}", file=out)


def _calibration_note(entry: dict) -> str | None:
    from drivers.hid.probe import calibration_note  # noqa: PLC0415

    return calibration_note(entry)


def run(args: argparse.Namespace) -> int:
    import sys  # noqa: PLC0415

    sections = [("Serial ports", *list_serial_ports()),
                ("HID pads", *list_hid_pads(show_all=getattr(args, "all_hid", False), probe=_calibration_note)),
                ("I2C chips", *list_i2c())]
    render(sections, sys.stdout)
    return 0
