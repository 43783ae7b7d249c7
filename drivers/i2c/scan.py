"""Probe Linux I2C buses (``/dev/i2c-*``) for the chips gyrocal knows, by their identity registers.

Only reads are issued (one identity register per candidate address). A NACK means "nothing there".
The MPU-9250's AK8963 and the ICM-20948's AK09916 sit behind the IMU's bypass switch and are listed
as part of the IMU. ``gyrocal devices`` calls ``list_i2c_buses()``.
"""

from __future__ import annotations

import glob
import re
from typing import Any

from .chips import BUILTIN_MAG, IMU_CHIPS, MAG_CHIPS, ChipEntry

__all__ = ["list_i2c_buses", "scan_bus"]

# Probe order matters where identities overlap: AK09916 also reads 0x48 at register 0x00.
_MAG_ORDER = ["ak09916", "ak8963", "lis3mdl", "qmc5883l", "hmc5883l"]


def _candidates() -> list[tuple[str, str, ChipEntry]]:
    out = [("imu", name, e) for name, e in IMU_CHIPS.items()]
    out += [("mag", name, MAG_CHIPS[name]) for name in _MAG_ORDER]
    return out


def scan_bus(bus: Any, bus_id: int | str) -> list[dict[str, Any]]:
    """Chips answering on one open bus (smbus2.SMBus-like): dicts with chip, kind, addr, whoami, uri."""
    found: list[dict[str, Any]] = []
    taken: set[int] = set()
    for kind, name, entry in _candidates():
        for addr in entry.addrs:
            if addr in taken:
                continue
            try:
                value = int(bus.read_byte_data(addr, entry.whoami_reg)) & 0xFF
            except OSError:
                continue
            if value not in entry.whoami:
                continue
            taken.add(addr)
            item = {"chip": name, "kind": kind, "addr": addr, "whoami": value,
                    "uri": f"i2c:{bus_id}:{name}@0x{addr:02x}"}
            if name in BUILTIN_MAG:
                item["contains"] = BUILTIN_MAG[name]
            found.append(item)
    return found


def list_i2c_buses(pattern: str = "/dev/i2c-*") -> list[dict[str, Any]]:
    """One dict per bus node: bus, path, chips (see ``scan_bus``), error (None or a one-line reason).

    Returns [] when the machine has no I2C bus nodes (or smbus2 is missing and there are none).
    """
    paths = sorted(glob.glob(pattern), key=lambda p: int(m.group(1)) if (m := re.search(r"(\d+)$", p)) else 0)
    if not paths:
        return []
    try:
        import smbus2
    except ImportError as err:
        return [{"bus": p.rsplit("-", 1)[-1], "path": p, "chips": [], "error": f"smbus2 missing: {err}"}
                for p in paths]
    result = []
    for path in paths:
        m = re.search(r"(\d+)$", path)
        bus_id: int | str = int(m.group(1)) if m else path
        entry: dict[str, Any] = {"bus": bus_id, "path": path, "chips": [], "error": None}
        try:
            with smbus2.SMBus(path) as bus:
                entry["chips"] = scan_bus(bus, bus_id)
        except OSError as err:
            entry["error"] = f"{path}: {err.strerror or err}"
        result.append(entry)
    return result
