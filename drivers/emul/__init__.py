"""Emulators: devices that speak their real registers, reports or bytes, driven by a SensorFeed.

``open_emulated_source(uri, feed=..., clock=...)`` returns a Source whose driver code is exactly the one
that runs on hardware; only the bus object (register file, HID handle, pseudo-terminal) is emulated.
"""

from __future__ import annotations

from typing import Any

from ..registry import EMULATORS, DeviceUri, load

__all__ = ["open_emulated_source"]


def open_emulated_source(uri: DeviceUri, **kwargs: Any):
    return load(EMULATORS[uri.target])(uri.target, uri, **kwargs)
