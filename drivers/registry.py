"""Device URIs and the lazily imported backends that open them.

URIs (design.md): ``serial:PORT[?baud=N&protocol=bridge|witmotion|csv]``,
``i2c:BUS:CHIP[+MAGCHIP][@ADDR]``, ``hid:NAME|VID:PID``, ``emu:NAME``.
Backends are named by ``"module:function"`` strings and imported only when asked for, so a missing
optional library (hidapi, smbus2) never breaks ``import drivers``.
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass, field
from typing import Any
from urllib.parse import parse_qsl

from .errors import BackendUnavailableError, DeviceError

__all__ = ["DeviceUri", "parse_uri", "open_source", "BACKENDS", "EMULATORS"]

BACKENDS: dict[str, str] = {
    "serial": "drivers.serial.source:open_serial_source",
    "i2c": "drivers.i2c.source:open_i2c_source",
    "hid": "drivers.hid.source:open_hid_source",
    "emu": "drivers.emul:open_emulated_source",
}

# Emulator names, as in issue #3; each maps to the module that builds it.
EMULATORS: dict[str, str] = {
    "mpu6050": "drivers.emul.i2c_emulators:open_emulated_i2c",
    "mpu9250": "drivers.emul.i2c_emulators:open_emulated_i2c",
    "icm20948": "drivers.emul.i2c_emulators:open_emulated_i2c",
    "icm42688": "drivers.emul.i2c_emulators:open_emulated_i2c",
    "lsm6dsox+lis3mdl": "drivers.emul.i2c_emulators:open_emulated_i2c",
    "bmi160": "drivers.emul.i2c_emulators:open_emulated_i2c",
    "mpu6050+qmc5883l": "drivers.emul.i2c_emulators:open_emulated_i2c",
    "mpu6050+hmc5883l": "drivers.emul.i2c_emulators:open_emulated_i2c",
    "ds4": "drivers.emul.hid_emulators:open_emulated_hid",
    "dualsense": "drivers.emul.hid_emulators:open_emulated_hid",
    "switch-pro": "drivers.emul.hid_emulators:open_emulated_hid",
    "witmotion": "drivers.emul.serial_emulators:open_emulated_serial",
    "bridge": "drivers.emul.serial_virtual_board:open_virtual_board_source",
}


@dataclass(frozen=True)
class DeviceUri:
    scheme: str
    target: str
    options: dict[str, str] = field(default_factory=dict)
    text: str = ""


def parse_uri(text: str) -> DeviceUri:
    """Split ``scheme:target[?k=v&...]``; raises DeviceError with the URI on a bad one."""
    scheme, sep, rest = text.partition(":")
    if not sep or scheme not in BACKENDS or not rest:
        known = ", ".join(f"{k}:..." for k in BACKENDS)
        raise DeviceError(f"{text!r}: not a device URI (expected one of {known})")
    target, _, query = rest.partition("?")
    return DeviceUri(scheme, target, dict(parse_qsl(query)), text)


def load(spec: str) -> Any:
    module_name, _, attr = spec.partition(":")
    try:
        module = importlib.import_module(module_name)
    except ImportError as err:
        raise BackendUnavailableError(f"backend {module_name} cannot be loaded: {err}") from err
    return getattr(module, attr)


def open_source(text: str, **kwargs: Any):
    """Build (not yet open) the Source for a device URI. ``kwargs`` go to the backend
    (e.g. ``feed=`` and ``clock=`` for emulators)."""
    uri = parse_uri(text)
    if uri.scheme == "emu" and uri.target not in EMULATORS:
        raise DeviceError(f"{text!r}: unknown emulator (known: {', '.join(sorted(EMULATORS))})")
    return load(BACKENDS[uri.scheme])(uri, **kwargs)
