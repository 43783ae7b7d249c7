"""The I2C chip table: URI chip names -> driver factories, default addresses, built-in magnetometers.

Imports are lazy (``"module:attr"`` strings), like ``drivers.registry``, so one chip module's problem
never breaks another chip.
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass
from typing import Any

__all__ = ["ChipEntry", "IMU_CHIPS", "MAG_CHIPS", "BUILTIN_MAG", "make_chip"]


@dataclass(frozen=True)
class ChipEntry:
    factory: str  # "module:callable" returning a fresh driver object
    addrs: tuple[int, ...]  # default address first
    whoami_reg: int
    whoami: tuple[int, ...]


IMU_CHIPS: dict[str, ChipEntry] = {
    "mpu6050": ChipEntry("drivers.i2c.mpu6050:MpuImu", (0x68, 0x69), 0x75, (0x68,)),
    "mpu6500": ChipEntry("drivers.i2c.mpu6050:make_mpu6500", (0x68, 0x69), 0x75, (0x70,)),
    "mpu9250": ChipEntry("drivers.i2c.mpu6050:make_mpu9250", (0x68, 0x69), 0x75, (0x71,)),
    "icm20948": ChipEntry("drivers.i2c.icm20948:Icm20948", (0x69, 0x68), 0x00, (0xEA,)),
    "icm42688": ChipEntry("drivers.i2c.icm42688:Icm42688", (0x68, 0x69), 0x75, (0x47,)),
    "lsm6dsox": ChipEntry("drivers.i2c.lsm6dsox:Lsm6dsox", (0x6A, 0x6B), 0x0F, (0x6C,)),
    "bmi160": ChipEntry("drivers.i2c.bmi160:Bmi160", (0x68, 0x69), 0x00, (0xD1,)),
}

MAG_CHIPS: dict[str, ChipEntry] = {
    "ak8963": ChipEntry("drivers.i2c.ak8963:Ak8963", (0x0C,), 0x00, (0x48,)),
    "ak09916": ChipEntry("drivers.i2c.ak09916:Ak09916", (0x0C,), 0x01, (0x09,)),
    "lis3mdl": ChipEntry("drivers.i2c.lis3mdl:Lis3mdl", (0x1C, 0x1E), 0x0F, (0x3D,)),
    "qmc5883l": ChipEntry("drivers.i2c.qmc5883l:Qmc5883l", (0x0D,), 0x0D, (0xFF,)),
    "hmc5883l": ChipEntry("drivers.i2c.hmc5883l:Hmc5883l", (0x1E,), 0x0A, (0x48,)),
}

# Magnetometers inside the IMU package, reached through the IMU's bypass switch.
BUILTIN_MAG: dict[str, str] = {"mpu9250": "ak8963", "icm20948": "ak09916"}


def make_chip(entry: ChipEntry) -> Any:
    module, _, attr = entry.factory.partition(":")
    return getattr(importlib.import_module(module), attr)()
