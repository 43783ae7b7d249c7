"""Register-level emulators of the magnetometers: AK8963, AK09916, LIS3MDL, QMC5883L, HMC5883L.

Behaviour from ``shared/docs/devices.md`` sections 1.5, 2, 5 and 11. Each chip's body-to-chip axis
table is written here from the documented mounting (not imported from the driver), so the contract test
checks the driver's matrices against an independent statement of the same fact.
"""

from __future__ import annotations

from typing import Callable

import numpy as np

from ..feed import FeedValue
from .i2c_bus import RegisterDevice, s16_be, s16_le, to_counts

__all__ = ["Ak8963Emulator", "Ak09916Emulator", "Qmc5883lEmulator", "Hmc5883lEmulator"]  # LIS3MDL: i2c_st

# AK8963 in an MPU-9250: chip x = MPU y, chip y = MPU x, chip z = -MPU z (kernel inv_mpu_magn.c)
C_SB_AK8963 = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
# AK09916 in an ICM-20948: chip = diag(+1, -1, -1) x ICM axes (Zephyr icm20948_ak09916.c)
C_SB_AK09916 = np.diag([1.0, -1.0, -1.0])
# Separate breakouts: the board's silkscreen axes are taken to be the IMU's
C_SB_ALIGNED = np.eye(3)


def _mag_or_zero(value: FeedValue) -> np.ndarray:
    return np.zeros(3) if value.mag_uT is None else np.asarray(value.mag_uT, dtype=float)


class Ak8963Emulator(RegisterDevice):
    """AK8963: WIA 0x48, ST1 DRDY/DOR, data latched until ST2 is read, HOFL, fuse-ROM ASA, modes.

    ``present`` says whether the chip is reachable (the MPU-9250's bypass switch).
    """

    name = "ak8963"
    FUSE = (0x10, 0x11, 0x12)

    def __init__(self, feed, clock=None, *, asa: tuple[int, int, int] = (176, 177, 165),
                 present: Callable[[], bool] | None = None, **kw) -> None:
        self.asa = asa
        self.present = present
        self._latched = False
        super().__init__(feed, clock, **kw)

    def acks(self) -> bool:
        return self.present is None or self.present()

    def reset(self) -> None:
        super().reset()
        self.regs[0x00], self.regs[0x01] = 0x48, 0x9A  # WIA, INFO
        self._latched = False

    def mode(self) -> int:
        return self.regs[0x0A] & 0x0F

    def sample_period_s(self) -> float | None:
        return {0x01: 0.0072, 0x02: 1 / 8.0, 0x06: 1 / 100.0}.get(self.mode())

    def read_reg(self, reg: int) -> int:
        if reg in self.FUSE:
            return self.asa[reg - 0x10] if self.mode() == 0x0F else 0x00
        v = self.regs[reg]
        if reg == 0x09:  # ST2 read: end of the data read, releases the latch
            self.regs[0x02] &= ~0x03
            self._latched = False
        return v

    def write_reg(self, reg: int, value: int) -> None:
        if reg == 0x0B:
            if value & 0x01:  # SRST
                self.reset()
            return
        if reg in (0x0A, 0x0C):
            self.regs[reg] = value
        # everything else is read-only

    def produce(self, t_s: float, value: FeedValue) -> None:
        r = self.regs
        if self._latched:  # previous data not read out to ST2: measurement lost
            r[0x02] |= 0x02  # DOR
            return
        sixteen = bool(r[0x0A] & 0x10)
        lsb_uT = 0.15 if sixteen else 0.6
        limit = 32760 if sixteen else 8190
        adj = (np.asarray(self.asa, dtype=float) + 128) / 256.0
        h = C_SB_AK8963 @ _mag_or_zero(value)
        raw = np.rint(h / (lsb_uT * adj))
        hofl = bool(np.any(np.abs(h) > 4912.0))
        raw = np.clip(raw, -limit, limit).astype(np.int64)
        r[0x03:0x09] = s16_le(raw)
        r[0x09] = (0x10 if sixteen else 0) | (0x08 if hofl else 0)
        r[0x02] |= 0x01
        self._latched = True
        if self.mode() == 0x01:  # single measurement: back to power-down
            r[0x0A] &= 0xF0
            self._period = None


class Ak09916Emulator(RegisterDevice):
    """AK09916 (inside the ICM-20948): WIA1/2 0x48/0x09, ST1 0x10, data 0x11..0x16 LE, ST2 0x18
    (read releases the data), CNTL2 0x31 modes, CNTL3 0x32 SRST, 0.15 uT/LSB, no ASA."""

    name = "ak09916"

    def __init__(self, feed, clock=None, *, present: Callable[[], bool] | None = None, **kw) -> None:
        self.present = present
        self._latched = False
        super().__init__(feed, clock, **kw)

    def acks(self) -> bool:
        return self.present is None or self.present()

    def reset(self) -> None:
        super().reset()
        self.regs[0x00], self.regs[0x01] = 0x48, 0x09
        self._latched = False

    def sample_period_s(self) -> float | None:
        return {0x01: 0.0077, 0x02: 0.1, 0x04: 0.05, 0x06: 0.02, 0x08: 0.01}.get(self.regs[0x31] & 0x1F)

    def read_reg(self, reg: int) -> int:
        v = self.regs[reg]
        if reg == 0x18:
            self.regs[0x10] &= ~0x03
            self._latched = False
        return v

    def write_reg(self, reg: int, value: int) -> None:
        if reg == 0x32:
            if value & 0x01:
                self.reset()
            return
        if reg == 0x31:
            self.regs[reg] = value

    def produce(self, t_s: float, value: FeedValue) -> None:
        r = self.regs
        if self._latched:
            r[0x10] |= 0x02
            return
        h = C_SB_AK09916 @ _mag_or_zero(value)
        raw = np.clip(np.rint(h / 0.15), -32752, 32752).astype(np.int64)
        r[0x11:0x17] = s16_le(raw)
        r[0x18] = 0x08 if np.any(np.abs(h) > 4912.0) else 0x00
        r[0x10] |= 0x01
        self._latched = True
        if r[0x31] & 0x1F == 0x01:
            r[0x31] = 0x00
            self._period = None


class Qmc5883lEmulator(RegisterDevice):
    """QMC5883L: standby after reset, CONTROL_1 mode/ODR/range/OSR, STATUS DRDY/OVL/DOR (cleared by
    reading the data), temperature (100 LSB/C, offset arbitrary), pointer roll-over (ROL_PNT), chip ID
    0xFF at 0x0D, soft reset."""

    name = "qmc5883l"
    ODR_HZ = (10.0, 50.0, 100.0, 200.0)
    LSB_PER_GAUSS = (12000.0, 3000.0)
    RANGE_UT = (200.0, 800.0)

    def reset(self) -> None:
        super().reset()
        self.regs[0x0D] = 0xFF

    def sample_period_s(self) -> float | None:
        c1 = self.regs[0x09]
        if c1 & 0x03 != 0x01:
            return None
        return 1.0 / self.ODR_HZ[(c1 >> 2) & 0x03]

    def next_reg(self, reg: int, start: int) -> int:
        if reg == 0x06 and self.regs[0x0A] & 0x40:  # ROL_PNT: 0x00..0x06 ring
            return 0x00
        return (reg + 1) & 0xFF

    def read_reg(self, reg: int) -> int:
        v = self.regs[reg]
        if reg <= 0x05:
            self.regs[0x06] &= ~0x05  # DRDY and DOR reset by reading data
        return v

    def write_reg(self, reg: int, value: int) -> None:
        if reg == 0x0A and value & 0x80:
            self.reset()
            return
        if reg in (0x09, 0x0A, 0x0B):
            self.regs[reg] = value

    def produce(self, t_s: float, value: FeedValue) -> None:
        r = self.regs
        rng = (r[0x09] >> 4) & 0x01
        h = C_SB_ALIGNED @ _mag_or_zero(value)
        over = bool(np.any(np.abs(h) > self.RANGE_UT[rng]))
        r[0x00:0x06] = s16_le(to_counts(h, self.LSB_PER_GAUSS[rng] / 100.0))
        r[0x07:0x09] = s16_le([int(to_counts(value.temp_C * 100.0, 1.0))])
        dor = 0x04 if r[0x06] & 0x01 else 0x00
        r[0x06] = 0x01 | (0x02 if over else 0) | dor


class Hmc5883lEmulator(RegisterDevice):
    """HMC5883L: CRA/CRB/MODE with reset values 0x10/0x20/0x01 (single measurement), data X, Z, Y
    s16 BE saturating to -4096 on overflow, STATUS RDY (cleared when the data are read), ID "H43",
    pointer wrap 0x08 -> 0x03 for repeated data reads (datasheet)."""

    name = "hmc5883l"
    DO_HZ = (0.75, 1.5, 3.0, 7.5, 15.0, 30.0, 75.0, 75.0)
    GAIN = (1370.0, 1090.0, 820.0, 660.0, 440.0, 390.0, 330.0, 230.0)

    def reset(self) -> None:
        super().reset()
        r = self.regs
        r[0x00], r[0x01], r[0x02] = 0x10, 0x20, 0x01
        r[0x0A:0x0D] = b"H43"

    def sample_period_s(self) -> float | None:
        md = self.regs[0x02] & 0x03
        if md == 0x00:
            return 1.0 / self.DO_HZ[(self.regs[0x00] >> 2) & 0x07]
        if md == 0x01:
            return 0.006  # single measurement ready after ~6 ms
        return None

    def next_reg(self, reg: int, start: int) -> int:
        if reg == 0x08:
            return 0x03
        if reg == 0x0C:
            return 0x00
        return reg + 1

    def read_reg(self, reg: int) -> int:
        v = self.regs[reg]
        if 0x03 <= reg <= 0x08:
            self.regs[0x09] &= ~0x01
        return v

    def write_reg(self, reg: int, value: int) -> None:
        if reg in (0x00, 0x01, 0x02):
            self.regs[reg] = value

    def produce(self, t_s: float, value: FeedValue) -> None:
        r = self.regs
        gain = self.GAIN[(r[0x01] >> 5) & 0x07]
        h = C_SB_ALIGNED @ _mag_or_zero(value)
        c = np.rint(h * gain / 100.0).astype(np.int64)
        c = np.where((c < -2048) | (c > 2047), -4096, c)
        x, y, z = c.tolist()
        r[0x03:0x09] = s16_be([x, z, y])
        r[0x09] |= 0x01
        if r[0x02] & 0x03 == 0x01:  # single: back to idle
            r[0x02] = (r[0x02] & ~0x03) | 0x03
            self._period = None
