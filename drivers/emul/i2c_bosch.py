"""Register-level emulator of the Bosch BMI160 (devices.md 7; Linux bmi160_core.c, Bosch API).

CHIP_ID 0xD1; after reset both sensors are suspended (PMU_STATUS 0) and produce nothing; CMD 0x7E
(soft reset, FIFO flush, accel/gyro power modes); ACC/GYR CONF (ODR 100 * 2^(code-8) Hz) and RANGE
codes; data 0x0C.. gyro, 0x12.. accel (s16 LE); STATUS data-ready bits; 24-bit SENSORTIME
(39.0625 us); TEMPERATURE (23 C + raw/512); 1024-byte FIFO in header mode: 0x8C gyro+accel frames
(0x88 / 0x84 single sensor); when full the oldest frames are dropped and a 0x40 skip frame with the
dropped count is read first; reading past the end returns the 0x80 over-read header.
"""

from __future__ import annotations

import math

import numpy as np

from ..feed import FeedValue
from .i2c_bus import ByteFifo, RegisterDevice, s16_le, to_counts

__all__ = ["Bmi160Emulator"]

DEG = math.pi / 180.0
G0 = 9.80665
C_SB_BMI160 = np.eye(3)
ACC_LSB = {0x03: 16384.0, 0x05: 8192.0, 0x08: 4096.0, 0x0C: 2048.0}
GYR_LSB = {0: 16.4, 1: 32.8, 2: 65.6, 3: 131.2, 4: 262.4}


class Bmi160Emulator(RegisterDevice):
    name = "bmi160"
    FIFO_SIZE = 1024
    fifo_regs = frozenset({0x24})
    WRITABLE = frozenset({*range(0x40, 0x80)})

    def reset(self) -> None:
        super().reset()
        r = self.regs
        r[0x00], r[0x40], r[0x41], r[0x42], r[0x43] = 0xD1, 0x28, 0x03, 0x28, 0x00
        r[0x46], r[0x47] = 0x80, 0x10
        r[0x20:0x22] = s16_le([-32768])  # temperature invalid until a sensor runs
        self.acc_mode = self.gyr_mode = 0  # 0 suspend, 1 normal, 2 low power / fast start-up
        self.fifo = ByteFifo(self.FIFO_SIZE, drop_unit=13)
        self.skip = 0

    def _acc_hz(self) -> float:
        return 100.0 * 2 ** ((self.regs[0x40] & 0x0F) - 8) if self.acc_mode == 1 else 0.0

    def _gyr_hz(self) -> float:
        return 100.0 * 2 ** ((self.regs[0x42] & 0x0F) - 8) if self.gyr_mode == 1 else 0.0

    def sample_period_s(self) -> float | None:
        fast = max(self._acc_hz(), self._gyr_hz())
        return 1.0 / fast if fast > 0 else None

    def read_reg(self, reg: int) -> int:
        r = self.regs
        if reg == 0x03:
            return (self.acc_mode << 4) | (self.gyr_mode << 2)
        if reg in (0x22, 0x23):
            n = len(self.fifo) + (2 if self.skip else 0)
            return n & 0xFF if reg == 0x22 else (n >> 8) & 0x07
        if 0x0C <= reg <= 0x11:
            r[0x1B] &= ~0x40
        elif 0x12 <= reg <= 0x17:
            r[0x1B] &= ~0x80
        return r[reg]

    def read_fifo(self, reg: int, n: int) -> bytes:
        head = b""
        if self.skip:
            head = bytes([0x40, min(self.skip, 255)])  # skip frame: frames dropped while full
            self.skip = 0
        want = max(0, n - len(head))
        body = bytes(self.fifo.buf[:want])
        del self.fifo.buf[:want]
        if len(body) < want:  # over-read: 0x80 header, then zeros
            body += b"\x80" + bytes(want - len(body) - 1)
        return (head + body)[:n]

    def write_reg(self, reg: int, value: int) -> None:
        if reg == 0x7E:
            if value == 0xB6:
                self.reset()
            elif value == 0xB0:
                self.fifo.clear()
                self.skip = 0
            elif 0x10 <= value <= 0x12:
                self.acc_mode = value - 0x10
            elif 0x14 <= value <= 0x17:
                self.gyr_mode = {0x14: 0, 0x15: 1, 0x17: 3}.get(value, self.gyr_mode)
            return
        if reg in self.WRITABLE:
            self.regs[reg] = value

    def produce(self, t_s: float, value: FeedValue) -> None:
        r = self.regs
        frame_hdr = 0x80
        g_bytes = a_bytes = b""
        if self._gyr_hz():
            g = to_counts(C_SB_BMI160 @ np.asarray(value.gyro_rad_s), GYR_LSB.get(r[0x43] & 0x07, 16.4) / DEG)
            g_bytes = s16_le(g)
            r[0x0C:0x12] = g_bytes
            r[0x1B] |= 0x40
        if self._acc_hz():
            a = to_counts(C_SB_BMI160 @ np.asarray(value.accel_m_s2), ACC_LSB.get(r[0x41] & 0x0F, 16384.0) / G0)
            a_bytes = s16_le(a)
            r[0x12:0x18] = a_bytes
            r[0x1B] |= 0x80
        st = int(t_s / 39.0625e-6) & 0xFFFFFF
        r[0x18:0x1B] = st.to_bytes(3, "little")
        r[0x20:0x22] = s16_le([int(to_counts((value.temp_C - 23.0) * 512.0, 1.0))])
        cfg1 = r[0x47]
        payload = b""
        if cfg1 & 0x80 and g_bytes:
            frame_hdr |= 0x08
            payload += g_bytes
        if cfg1 & 0x40 and a_bytes:
            frame_hdr |= 0x04
            payload += a_bytes
        if not payload:
            return
        frame = (bytes([frame_hdr]) if cfg1 & 0x10 else b"") + payload
        self.fifo.drop_unit = len(frame)
        if self.fifo.push(frame):
            self.skip += 1

    def bypass_enabled(self) -> bool:
        return False
