"""Register-level emulators of the ST parts: LSM6DSOX (tagged FIFO) and LIS3MDL (multi-read bit).

Behaviour from ``shared/docs/devices.md`` sections 4-5 (ST lsm6dsox-pid, Linux st_lsm6dsx and
st_magn, Adafruit). LSM6DSOX: WHO_AM_I 0x6C, CTRL3_C reset 0x04 (IF_INC), SW_RESET self-clearing,
register auto-increment only with IF_INC, ODR and full-scale codes, STATUS_REG data-ready bits,
FIFO of 512 seven-byte tagged words (gyro, accel and batched temperature, 2-bit slot counter),
bypass / FIFO / continuous modes, DIFF_FIFO count, OVR and FULL flags; a burst from 0x78 walks the
word and wraps to the next one. LIS3MDL: WHO_AM_I 0x3D, power-down after reset, no auto-increment
unless bit 7 of the sub-address is set, ZYXDA/ZYXOR, full-scale codes, temperature.
"""

from __future__ import annotations

import math

import numpy as np

from ..feed import FeedValue
from .i2c_bus import ByteFifo, RegisterDevice, s16_le, to_counts

__all__ = ["Lsm6dsoxEmulator", "Lis3mdlEmulator"]

DEG = math.pi / 180.0
G0 = 9.80665
C_SB_LSM6DSOX = np.eye(3)  # the IMU defines the board frame
C_SB_LIS3MDL = np.eye(3)  # breakout aligned with the IMU board
ODR = {1: 12.5, 2: 26.0, 3: 52.0, 4: 104.0, 5: 208.0, 6: 416.0, 7: 833.0, 8: 1660.0, 9: 3330.0,
       10: 6660.0}


def _parity_bit(byte7: int) -> int:
    return bin(byte7).count("1") & 1


class Lsm6dsoxEmulator(RegisterDevice):
    name = "lsm6dsox"
    FIFO_WORDS = 512
    ACCEL_MG = {0: 0.061, 2: 0.122, 3: 0.244, 1: 0.488}  # FS_XL code -> mg/LSB
    GYRO_MDPS = {0: 8.75, 1: 17.5, 2: 35.0, 3: 70.0}  # FS_G code -> mdps/LSB
    TEMP_BATCH_HZ = {0: 0.0, 1: 1.6, 2: 12.5, 3: 52.0}
    fifo_regs = frozenset({0x78})
    READ_ONLY = frozenset({0x0F, 0x1E, *range(0x20, 0x2E), 0x3A, 0x3B, *range(0x78, 0x7F)})

    def reset(self) -> None:
        super().reset()
        r = self.regs
        r[0x0F], r[0x12], r[0x18] = 0x6C, 0x04, 0xE0
        self.fifo = ByteFifo(self.FIFO_WORDS * 7, drop_unit=7)
        self.ovr = False
        self.slot = 0
        self.tick = 0

    def _odr_xl(self) -> float:
        return ODR.get(self.regs[0x10] >> 4, 0.0)

    def _odr_g(self) -> float:
        return ODR.get(self.regs[0x11] >> 4, 0.0)

    def sample_period_s(self) -> float | None:
        fast = max(self._odr_xl(), self._odr_g())
        return 1.0 / fast if fast > 0 else None

    def next_reg(self, reg: int, start: int) -> int:
        return (reg + 1) & 0xFF if self.regs[0x12] & 0x04 else reg  # CTRL3_C.IF_INC

    def _fifo_mode(self) -> int:
        return self.regs[0x0A] & 0x07

    def read_reg(self, reg: int) -> int:
        words = len(self.fifo) // 7
        if reg == 0x3A:
            return words & 0xFF
        if reg == 0x3B:
            wtm = self.regs[0x07] | ((self.regs[0x08] & 0x01) << 8)
            full = words >= self.FIFO_WORDS
            return ((words >> 8) & 0x03) | (0x80 if wtm and words >= wtm else 0) \
                | (0x40 if self.ovr else 0) | (0x20 if full else 0)
        v = self.regs[reg]
        if reg in (0x20, 0x21):
            self.regs[0x1E] &= ~0x04
        elif 0x22 <= reg <= 0x27:
            self.regs[0x1E] &= ~0x02
        elif 0x28 <= reg <= 0x2D:
            self.regs[0x1E] &= ~0x01
        return v

    def read_fifo(self, reg: int, n: int) -> bytes:
        words = -(-n // 7)
        return self.fifo.pop(words * 7)[:n]

    def write_reg(self, reg: int, value: int) -> None:
        if reg == 0x12 and value & 0x81:  # SW_RESET / BOOT: reset values, bits self-clear
            self.reset()
            return
        if reg == 0x0A and value & 0x07 == 0:  # bypass mode empties the FIFO
            self.fifo.clear()
            self.ovr = False
        if reg in self.READ_ONLY:
            return
        self.regs[reg] = value

    def _word(self, tag: int, counts: np.ndarray) -> bytes:
        t = (tag << 3) | (self.slot << 1)
        return bytes([t | _parity_bit(t)]) + s16_le(counts)

    def produce(self, t_s: float, value: FeedValue) -> None:
        r = self.regs
        fast = 1.0 / self._period * self.rate_scale if self._period else 0.0
        self.tick += 1
        g_due = self._odr_g() > 0 and self.tick % max(1, round(fast / self._odr_g())) == 0
        a_due = self._odr_xl() > 0 and self.tick % max(1, round(fast / self._odr_xl())) == 0
        words = []
        mode = self._fifo_mode()
        if g_due:
            fs = (r[0x11] >> 2) & 0x03
            mdps = 4.375 if r[0x11] & 0x02 else self.GYRO_MDPS[fs]
            g = to_counts(C_SB_LSM6DSOX @ np.asarray(value.gyro_rad_s), 1.0 / (mdps * 1e-3 * DEG))
            r[0x22:0x28] = s16_le(g)
            r[0x1E] |= 0x02
            if mode and ODR.get(r[0x09] >> 4, 0.0) > 0:
                words.append(self._word(0x01, g))
        if a_due:
            mg = self.ACCEL_MG[(r[0x10] >> 2) & 0x03]
            a = to_counts(C_SB_LSM6DSOX @ np.asarray(value.accel_m_s2), 1.0 / (mg * 1e-3 * G0))
            r[0x28:0x2E] = s16_le(a)
            r[0x1E] |= 0x01
            if mode and ODR.get(r[0x09] & 0x0F, 0.0) > 0:
                words.append(self._word(0x02, a))
        temp = int(to_counts((value.temp_C - 25.0) * 256.0, 1.0))
        r[0x20:0x22] = s16_le([temp])
        r[0x1E] |= 0x04
        t_hz = self.TEMP_BATCH_HZ[(r[0x0A] >> 4) & 0x03]
        if mode and t_hz and self.tick % max(1, round(fast / t_hz)) == 0:
            words.append(self._word(0x03, np.array([temp, 0, 0])))
        for w in words:
            if mode == 1 and len(self.fifo) + 7 > self.fifo.capacity:  # FIFO mode: stop when full
                self.ovr = True
                break
            if self.fifo.push(w):
                self.ovr = True
        if words:
            self.slot = (self.slot + 1) & 0x03

    def skipped(self, n: int) -> None:
        if self._fifo_mode():
            self.ovr = True


class Lis3mdlEmulator(RegisterDevice):
    name = "lis3mdl"
    LSB_PER_GAUSS = {0: 6842.0, 1: 3421.0, 2: 2281.0, 3: 1711.0}
    DO_HZ = (0.625, 1.25, 2.5, 5.0, 10.0, 20.0, 40.0, 80.0)
    FAST_HZ = {0: 1000.0, 1: 560.0, 2: 300.0, 3: 155.0}  # FAST_ODR by OM (LP, MP, HP, UHP)
    WRITABLE = frozenset({0x20, 0x21, 0x22, 0x23, 0x24, 0x30, 0x32, 0x33})

    def reset(self) -> None:
        super().reset()
        r = self.regs
        r[0x0F], r[0x20], r[0x22] = 0x3D, 0x10, 0x03  # WHO_AM_I, 10 Hz, power-down

    def sample_period_s(self) -> float | None:
        r = self.regs
        if r[0x22] & 0x03 not in (0x00, 0x01):
            return None
        if r[0x20] & 0x02:
            return 1.0 / self.FAST_HZ[(r[0x20] >> 5) & 0x03]
        return 1.0 / self.DO_HZ[(r[0x20] >> 2) & 0x07]

    def read(self, reg: int, n: int) -> bytes:
        self._multi = bool(reg & 0x80)
        return super().read(reg & 0x7F, n)

    def next_reg(self, reg: int, start: int) -> int:
        return (reg + 1) & 0x7F if self._multi else reg  # SUB bit 7 = auto-increment

    def read_reg(self, reg: int) -> int:
        v = self.regs[reg]
        if 0x28 <= reg <= 0x2D:
            self.regs[0x27] = 0x00  # data read: ZYXDA / ZYXOR cleared
        return v

    def write(self, reg: int, data: bytes) -> None:
        self._multi = bool(reg & 0x80)
        super().write(reg & 0x7F, data)

    def write_reg(self, reg: int, value: int) -> None:
        if reg == 0x21 and value & 0x0C:  # SOFT_RST / REBOOT
            self.reset()
            return
        if reg in self.WRITABLE:
            self.regs[reg] = value

    def produce(self, t_s: float, value: FeedValue) -> None:
        r = self.regs
        lsb_per_uT = self.LSB_PER_GAUSS[(r[0x21] >> 5) & 0x03] / 100.0
        mag = np.zeros(3) if value.mag_uT is None else np.asarray(value.mag_uT, dtype=float)
        raw = to_counts(C_SB_LIS3MDL @ mag, lsb_per_uT)
        r[0x28:0x2E] = s16_le(raw)
        if r[0x20] & 0x80:
            r[0x2E:0x30] = s16_le([int(to_counts((value.temp_C - 25.0) * 8.0, 1.0))])
        r[0x27] = 0x0F | (0xF0 if r[0x27] & 0x08 else 0x00)  # ZYXDA (+ ZYXOR if unread)
        if r[0x22] & 0x03 == 0x01:  # single conversion, then power-down
            r[0x22] = 0x03
            self._period = None
