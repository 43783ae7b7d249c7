"""``emu:NAME`` for the I2C chips: a fake bus holding one register emulator per chip address, read by
the very ``drivers.i2c.source.I2CSource`` that runs on hardware.

Names (drivers.registry EMULATORS): mpu6050, mpu9250, icm20948, icm42688, lsm6dsox+lis3mdl, bmi160,
mpu6050+qmc5883l, mpu6050+hmc5883l.
"""

from __future__ import annotations

from typing import Any

from ..clock import Clock, SystemClock
from ..errors import DeviceError
from ..feed import SensorFeed
from ..registry import DeviceUri
from .i2c_bus import FakeI2CBus

__all__ = ["EMULATED_I2C", "build_emulated_bus", "open_emulated_i2c"]

# name -> [(address, emulator class path, options)], IMU first; "present" = behind the IMU's bypass
EMULATED_I2C: dict[str, list[tuple[int, str, dict[str, Any]]]] = {
    "mpu6050": [(0x68, "i2c_invensense:Mpu6050Emulator", {})],
    "mpu9250": [(0x68, "i2c_invensense:Mpu9250Emulator", {}),
                (0x0C, "i2c_mags:Ak8963Emulator", {"behind_imu": True})],
    "icm20948": [(0x69, "i2c_invensense:Icm20948Emulator", {}),
                 (0x0C, "i2c_mags:Ak09916Emulator", {"behind_imu": True})],
    "icm42688": [(0x68, "i2c_invensense:Icm42688Emulator", {})],
    "lsm6dsox+lis3mdl": [(0x6A, "i2c_st:Lsm6dsoxEmulator", {}), (0x1C, "i2c_st:Lis3mdlEmulator", {})],
    "bmi160": [(0x68, "i2c_bosch:Bmi160Emulator", {})],
    "mpu6050+qmc5883l": [(0x68, "i2c_invensense:Mpu6050Emulator", {}),
                         (0x0D, "i2c_mags:Qmc5883lEmulator", {})],
    "mpu6050+hmc5883l": [(0x68, "i2c_invensense:Mpu6050Emulator", {}),
                         (0x1E, "i2c_mags:Hmc5883lEmulator", {})],
}
EMULATOR_KWARGS = ("rate_scale", "asa")


def _load(spec: str) -> Any:
    import importlib

    module, _, attr = spec.partition(":")
    return getattr(importlib.import_module(f"drivers.emul.{module}"), attr)


def build_emulated_bus(name: str, feed: SensorFeed, clock: Clock | None = None, *,
                       rate_scale: float = 1.0, asa: tuple[int, int, int] | None = None) -> FakeI2CBus:
    """The fake bus for emulator ``name``; every chip starts at its power-on reset state.

    rate_scale : IMU oscillator rate relative to nominal (1.02 = runs 2 % fast).
    asa : AK8963 fuse-ROM sensitivity adjustment values.
    """
    if name not in EMULATED_I2C:
        raise DeviceError(f"emu:{name}: unknown I2C emulator (known: {', '.join(sorted(EMULATED_I2C))})")
    clock = clock if clock is not None else SystemClock()
    bus = FakeI2CBus("emu")
    imu = None
    for addr, cls_path, opts in EMULATED_I2C[name]:
        cls = _load(cls_path)
        kw: dict[str, Any] = {}
        if opts.get("behind_imu"):
            kw["present"] = imu.bypass_enabled
        if cls.name == "ak8963" and asa is not None:
            kw["asa"] = asa
        if imu is None:
            kw["rate_scale"] = rate_scale
        dev = bus.attach(addr, cls(feed, clock, **kw))
        if imu is None:
            imu = dev
    return bus


def open_emulated_i2c(name: str, uri: DeviceUri | None, *, feed: SensorFeed, clock: Clock | None = None,
                      **kw: Any):
    """Build (not yet open) the hardware I2CSource on the emulated bus of ``name``.

    ``kw``: ``rate_scale`` / ``asa`` configure the emulator; everything else goes to
    ``drivers.i2c.source.open_i2c_source`` (odr, gyro_dps, accel_g, lpf, mag_odr, imu_config, ...).
    """
    from ..i2c.source import open_i2c_source

    clock = clock if clock is not None else SystemClock()
    emu_kw = {k: kw.pop(k) for k in EMULATOR_KWARGS if k in kw}
    bus = build_emulated_bus(name, feed, clock, **emu_kw)
    options = dict(uri.options) if uri is not None else {}
    text = uri.text if uri is not None and uri.text else f"emu:{name}"
    source = open_i2c_source(DeviceUri("i2c", f"emu:{name}", options, text), bus=bus, clock=clock, **kw)
    source.emulated_bus = bus
    return source
