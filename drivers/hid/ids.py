"""USB vendor/product IDs of the pads gyrocal knows (devices.md 13.1, SDL src/joystick/usb_ids.h)."""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["PadId", "KNOWN_PADS", "PAD_NAMES", "pad_for_vid_pid", "format_vid_pid"]


@dataclass(frozen=True, slots=True)
class PadId:
    vendor_id: int
    product_id: int
    model: str
    """Driver family used for this pad: ``ds4``, ``dualsense`` or ``switch-pro``."""
    label: str


KNOWN_PADS: tuple[PadId, ...] = (
    PadId(0x054C, 0x05C4, "ds4", "Sony DualShock 4 (CUH-ZCT1)"),
    PadId(0x054C, 0x09CC, "ds4", "Sony DualShock 4 v2 (CUH-ZCT2)"),
    PadId(0x054C, 0x0BA0, "ds4", "Sony DualShock 4 USB wireless adapter"),
    PadId(0x054C, 0x0CE6, "dualsense", "Sony DualSense"),
    PadId(0x054C, 0x0DF2, "dualsense", "Sony DualSense Edge"),
    PadId(0x057E, 0x2009, "switch-pro", "Nintendo Switch Pro Controller"),
)

# URI names (hid:NAME, emu:NAME) -> driver family; every family lists its PIDs in KNOWN_PADS.
PAD_NAMES: tuple[str, ...] = ("ds4", "dualsense", "switch-pro")


def pad_for_vid_pid(vendor_id: int, product_id: int) -> PadId | None:
    for pad in KNOWN_PADS:
        if pad.vendor_id == vendor_id and pad.product_id == product_id:
            return pad
    return None


def format_vid_pid(vendor_id: int, product_id: int) -> str:
    return f"{vendor_id:04X}:{product_id:04X}"
