"""Register-level emulators of the InvenSense/TDK IMUs: MPU-6050, MPU-9250, ICM-20948, ICM-42688-P.

Behaviour from the register maps in ``shared/docs/devices.md`` sections 1-3 (Linux inv_mpu6050 and
inv_icm42600, SparkFun ICM-20948, Zephyr): reset values (asleep at power-on), WHO_AM_I, soft reset,
bank select, auto-increment, FIFO registers that pop without incrementing, clear-on-read status,
FIFO counts and overflow, data-ready bits, full-scale codes and sample-rate dividers.

Chip axes: these IMUs *define* the board frame, so their body-to-chip table is the identity. No
low-pass filter is simulated (the configured DLPF code is stored and reported, the feed is used as is).
"""

from __future__ import annotations

import math
from typing import Callable

import numpy as np

from ..feed import FeedValue
from .i2c_bus import ByteFifo, RegisterDevice, s16_be, to_counts

__all__ = ["Mpu6050Emulator", "Mpu9250Emulator", "Icm20948Emulator", "Icm42688Emulator"]

DEG = math.pi / 180.0
G0 = 9.80665
C_SB_IMU = np.eye(3)  # chip axes = board axes


class Mpu6050Emulator(RegisterDevice):
    """MPU-6050 (devices.md 1.1-1.4): WHO_AM_I 0x68, 1024-byte FIFO, T = raw/340 + 36.53."""

    name = "mpu6050"
    WHOAMI = 0x68
    FIFO_SIZE = 1024
    TEMP_LSB_PER_C, TEMP_OFFSET_LSB, TEMP_BASE_C = 340.0, 12420.0, 0.0
    GYRO_LSB = (131.0, 65.5, 32.8, 16.4)  # FS_SEL 0..3, LSB per dps
    ACCEL_LSB = (16384.0, 8192.0, 4096.0, 2048.0)  # AFS_SEL 0..3, LSB per g
    fifo_regs = frozenset({0x74})
    READ_ONLY = frozenset({0x3A, *range(0x3B, 0x49), 0x72, 0x73, 0x74, 0x75})

    def reset(self) -> None:
        super().reset()
        self.regs[0x6B] = 0x40  # SLEEP: powers up asleep
        self.regs[0x75] = self.WHOAMI
        self.fifo = ByteFifo(self.FIFO_SIZE, drop_unit=1)  # oldest bytes lost: alignment too

    def sample_period_s(self) -> float | None:
        if self.regs[0x6B] & 0x40:
            return None
        dlpf = self.regs[0x1A] & 0x07
        internal = 8000.0 if dlpf in (0, 7) else 1000.0
        return (1 + self.regs[0x19]) / internal

    def read_reg(self, reg: int) -> int:
        if reg == 0x72:
            return (len(self.fifo) >> 8) & 0xFF
        if reg == 0x73:
            return len(self.fifo) & 0xFF
        v = self.regs[reg]
        if reg == 0x3A:
            self.regs[0x3A] = 0  # INT_STATUS clears on read
        return v

    def read_fifo(self, reg: int, n: int) -> bytes:
        return self.fifo.pop(n)

    def write_reg(self, reg: int, value: int) -> None:
        if reg == 0x6B and value & 0x80:  # H_RESET: everything to reset values, bit self-clears
            self.reset()
            return
        if reg == 0x6A:
            if value & 0x04:  # FIFO_RST (self-clearing)
                self.fifo.clear()
            if value & 0x01:  # SIG_COND_RST clears the sensor registers
                self.regs[0x3B:0x49] = bytes(14)
            value &= ~0x0D
        if reg == 0x68:  # SIGNAL_PATH_RESET
            self.regs[0x3B:0x49] = bytes(14)
            return
        if reg in self.READ_ONLY:
            return
        self.regs[reg] = value

    def temp_counts(self, temp_C: float) -> int:
        raw = (temp_C - self.TEMP_BASE_C) * self.TEMP_LSB_PER_C - self.TEMP_OFFSET_LSB
        return int(to_counts(raw, 1.0))

    def produce(self, t_s: float, value: FeedValue) -> None:
        r = self.regs
        g = to_counts(C_SB_IMU @ np.asarray(value.gyro_rad_s), self.GYRO_LSB[(r[0x1B] >> 3) & 3] / DEG)
        a = to_counts(C_SB_IMU @ np.asarray(value.accel_m_s2), self.ACCEL_LSB[(r[0x1C] >> 3) & 3] / G0)
        pm2 = r[0x6C]
        a = np.where([pm2 & 0x20, pm2 & 0x10, pm2 & 0x08], 0, a)  # STBY_XA/YA/ZA
        g = np.where([pm2 & 0x04, pm2 & 0x02, pm2 & 0x01], 0, g)  # STBY_XG/YG/ZG
        temp = self.temp_counts(value.temp_C) if not r[0x6B] & 0x08 else 0  # TEMP_DIS
        accel_b, temp_b, gyro_b = s16_be(a), s16_be([temp]), s16_be(g)
        r[0x3B:0x41], r[0x41:0x43], r[0x43:0x49] = accel_b, temp_b, gyro_b
        r[0x3A] |= 0x01  # RAW_DATA_RDY_INT
        if r[0x6A] & 0x40:  # USER_CTRL.FIFO_EN
            en = r[0x23]
            frame = ((accel_b if en & 0x08 else b"") + (temp_b if en & 0x80 else b"")
                     + (gyro_b[0:2] if en & 0x40 else b"") + (gyro_b[2:4] if en & 0x20 else b"")
                     + (gyro_b[4:6] if en & 0x10 else b""))
            if frame and self.fifo.push(frame):
                r[0x3A] |= 0x10  # FIFO_OFLOW_INT

    def skipped(self, n: int) -> None:
        if self.regs[0x6A] & 0x40 and self.regs[0x23]:
            self.regs[0x3A] |= 0x10

    def bypass_enabled(self) -> bool:
        """INT_PIN_CFG.BYPASS_EN = 1 and USER_CTRL.I2C_MST_EN = 0: aux pins joined to the host bus."""
        return bool(self.regs[0x37] & 0x02) and not self.regs[0x6A] & 0x20


class Mpu9250Emulator(Mpu6050Emulator):
    """MPU-9250 accel/gyro die (WHO_AM_I 0x71, 512-byte FIFO, T = raw/333.87 + 21, ACCEL_CONFIG_2).

    Its AK8963 is a separate register device at 0x0C that answers only in bypass mode.
    """

    name = "mpu9250"
    WHOAMI = 0x71
    FIFO_SIZE = 512
    TEMP_LSB_PER_C, TEMP_OFFSET_LSB, TEMP_BASE_C = 333.87, 0.0, 21.0

    def sample_period_s(self) -> float | None:
        if self.regs[0x6B] & 0x40:
            return None
        if self.regs[0x1B] & 0x03:  # FCHOICE_B != 0: DLPF bypassed, 32 kHz / 8 kHz paths
            return 1.0 / 32000.0
        dlpf = self.regs[0x1A] & 0x07
        internal = 8000.0 if dlpf in (0, 7) else 1000.0
        return (1 + self.regs[0x19]) / internal


PresenceFn = Callable[[], bool]
