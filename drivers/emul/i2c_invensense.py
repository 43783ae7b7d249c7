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
import numpy as np

from ..feed import FeedValue
from .i2c_bus import ByteFifo, RegisterDevice, s16_be, to_counts

__all__ = ["Mpu6050Emulator", "Mpu9250Emulator", "Icm20948Emulator", "Icm42688Emulator"]

DEG = math.pi / 180.0
G0 = 9.80665
C_SB_IMU = np.eye(3)  # chip axes = board axes


class Mpu6050Emulator(RegisterDevice):
    """MPU-6050 (devices.md 1.1-1.4): WHO_AM_I 0x68, 1024-byte FIFO, T = raw/340 + 36.53.

    FIFO overflow as the chip does it: the FIFO keeps its newest 1024 bytes, the oldest are lost byte
    by byte (1024 is not a multiple of the 14-byte frame, so the content no longer starts on a frame),
    FIFO_COUNT stays at 1024 and INT_STATUS.FIFO_OFLOW (0x10) is set until INT_STATUS is read
    (RM-MPU-6000A FIFO_R_W / INT_STATUS, DS; Linux inv_mpu_ring.c resets on it)."""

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
    """MPU-9250 accel/gyro die (WHO_AM_I 0x71, 512-byte FIFO, T = raw/333.87 + 21, ACCEL_CONFIG_2,
    CONFIG.FIFO_MODE bit 6: 1 = a full FIFO takes no more data, 0 = it overwrites its oldest bytes as
    the MPU-6050 does (RM-MPU-9250A CONFIG register, DS)).

    Its AK8963 is a separate register device at 0x0C that answers only in bypass mode.
    """

    name = "mpu9250"
    WHOAMI = 0x71
    FIFO_SIZE = 512
    TEMP_LSB_PER_C, TEMP_OFFSET_LSB, TEMP_BASE_C = 333.87, 0.0, 21.0

    def produce(self, t_s: float, value: FeedValue) -> None:
        self.fifo.overwrite = not self.regs[0x1A] & 0x40  # CONFIG.FIFO_MODE
        super().produce(t_s, value)

    def sample_period_s(self) -> float | None:
        if self.regs[0x6B] & 0x40:
            return None
        if self.regs[0x1B] & 0x03:  # FCHOICE_B != 0: DLPF bypassed, 32 kHz / 8 kHz paths
            return 1.0 / 32000.0
        dlpf = self.regs[0x1A] & 0x07
        internal = 8000.0 if dlpf in (0, 7) else 1000.0
        return (1 + self.regs[0x19]) / internal


class Icm20948Emulator(RegisterDevice):
    """ICM-20948 (devices.md 2): four register banks through REG_BANK_SEL 0x7F, WHO_AM_I 0xEA,
    PWR_MGMT_1 reset 0x41 (asleep), gyro rate 1.1 kHz/(1+GYRO_SMPLRT_DIV) with FCHOICE=1 (9 kHz
    without), FIFO frames of the enabled sensors in register order written at the gyro rate.

    The accelerometer runs on its own clock, 1.125 kHz/(1+ACCEL_SMPLRT_DIV[11:0]) with ACCEL_FCHOICE=1
    (4.5 kHz without), and the FIFO frame carries its latest sample: when the accel ODR is below the
    gyro's, consecutive frames repeat the same accel values (ArduPilot AP_InertialSensor_Invensensev2.cpp
    ``_accumulate_sensor_rate_sampling``: "the sensor gives us 9k samples/second. Every 2nd accel sample
    is a duplicate"); when it is above, accel samples are skipped.
    ``accel_repeats`` counts the FIFO frames whose accel sample is a repeat."""

    name = "icm20948"
    FIFO_SIZE = 512
    GYRO_LSB = (131.0, 65.5, 32.8, 16.4)
    ACCEL_LSB = (16384.0, 8192.0, 4096.0, 2048.0)
    fifo_regs = frozenset({0x72})
    READ_ONLY0 = frozenset({0x00, 0x1A, *range(0x2D, 0x3B), 0x70, 0x71, 0x72, 0x74})

    def reset(self) -> None:
        super().reset()
        self.banks = [bytearray(256) for _ in range(4)]
        self.regs = self.banks[0]
        b0, b2 = self.banks[0], self.banks[2]
        b0[0x00], b0[0x06], b0[0x05] = 0xEA, 0x41, 0x40
        b2[0x01], b2[0x14] = 0x01, 0x01  # GYRO_CONFIG_1 / ACCEL_CONFIG: FCHOICE = 1
        self.bank = 0
        self.fifo = ByteFifo(self.FIFO_SIZE, drop_unit=1)
        self._accel_period: float | None = None
        self._accel_t0 = 0.0
        self._accel_k = -1
        self._accel_b = bytes(6)
        self.accel_repeats = getattr(self, "accel_repeats", 0)

    def accel_period_s(self) -> float:
        b2 = self.banks[2]
        if not b2[0x14] & 0x01:  # ACCEL_FCHOICE = 0: DLPF bypassed
            return 1.0 / 4500.0 / self.rate_scale
        return (1 + (((b2[0x10] & 0x0F) << 8) | b2[0x11])) / 1125.0 / self.rate_scale

    def sample_period_s(self) -> float | None:
        b0, b2 = self.banks[0], self.banks[2]
        if b0[0x06] & 0x40 or (b0[0x07] & 0x07) == 0x07:  # SLEEP or all gyro axes disabled
            return None
        if not b2[0x01] & 0x01:
            return 1.0 / 9000.0
        return (1 + b2[0x00]) / 1100.0

    def read_reg(self, reg: int) -> int:
        if reg == 0x7F:
            return self.bank << 4
        b = self.banks[self.bank]
        if self.bank == 0:
            if reg == 0x70:
                return (len(self.fifo) >> 8) & 0x1F
            if reg == 0x71:
                return len(self.fifo) & 0xFF
            v = b[reg]
            if reg == 0x1A:
                b[0x1A] = 0
            return v
        return b[reg]

    def read_fifo(self, reg: int, n: int) -> bytes:
        if self.bank != 0:
            return bytes(self.banks[self.bank][reg:reg + 1]) * n
        return self.fifo.pop(n)

    def read(self, reg: int, n: int) -> bytes:
        if reg in self.fifo_regs and self.bank != 0:  # 0x72 is FIFO_R_W only in bank 0
            self.advance()
            out = bytearray(n)
            for i in range(n):
                out[i] = self.read_reg((reg + i) & 0xFF)
            return bytes(out)
        return super().read(reg, n)

    def write_reg(self, reg: int, value: int) -> None:
        if reg == 0x7F:
            self.bank = (value >> 4) & 0x03
            return
        b = self.banks[self.bank]
        if self.bank == 0:
            if reg == 0x06 and value & 0x80:  # DEVICE_RESET
                self.reset()
                return
            if reg == 0x68:  # FIFO_RST: asserted bits hold the FIFO in reset
                if value & 0x1F:
                    self.fifo.clear()
                b[reg] = value & 0x1F
                return
            if reg in self.READ_ONLY0:
                return
        b[reg] = value

    def produce(self, t_s: float, value: FeedValue) -> None:
        b0, b2 = self.banks[0], self.banks[2]
        g = to_counts(C_SB_IMU @ np.asarray(value.gyro_rad_s), self.GYRO_LSB[(b2[0x01] >> 1) & 3] / DEG)
        pm2 = b0[0x07]
        g = g if not pm2 & 0x07 else np.where([pm2 & 0x04, pm2 & 0x02, pm2 & 0x01], 0, g)
        # the accelerometer's own sample clock: the frame carries its latest sample (see the class doc)
        pa = self.accel_period_s()
        if pa != self._accel_period:
            self._accel_period, self._accel_t0, self._accel_k = pa, t_s, -1
        k = int(math.floor((t_s - self._accel_t0) / pa + 1e-9))
        repeat = k == self._accel_k
        if not repeat:
            self._accel_k = k
            ta = self._accel_t0 + k * pa
            av = value.accel_m_s2 if ta == t_s else self.feed.at(ta - self.t0_s).accel_m_s2
            a = to_counts(C_SB_IMU @ np.asarray(av), self.ACCEL_LSB[(b2[0x14] >> 1) & 3] / G0)
            a = a if not pm2 & 0x38 else np.where([pm2 & 0x20, pm2 & 0x10, pm2 & 0x08], 0, a)
            self._accel_b = s16_be(a)
        temp = int(to_counts((value.temp_C - 21.0) * 333.87 + 21.0, 1.0)) if not b0[0x06] & 0x08 else 0
        accel_b, gyro_b, temp_b = self._accel_b, s16_be(g), s16_be([temp])
        b0[0x2D:0x33], b0[0x33:0x39], b0[0x39:0x3B] = accel_b, gyro_b, temp_b
        b0[0x1A] |= 0x01  # RAW_DATA_0_RDY_INT
        b0[0x74] |= 0x01
        en = b0[0x67]
        if b0[0x03] & 0x40 and not b0[0x68] & 0x1F and en:
            frame = ((accel_b if en & 0x10 else b"") + (gyro_b[0:2] if en & 0x02 else b"")
                     + (gyro_b[2:4] if en & 0x04 else b"") + (gyro_b[4:6] if en & 0x08 else b"")
                     + (temp_b if en & 0x01 else b""))
            self.fifo.push(frame)
            if repeat and en & 0x10:
                self.accel_repeats += 1

    def bypass_enabled(self) -> bool:
        b0 = self.banks[0]
        return bool(b0[0x0F] & 0x02) and not b0[0x03] & 0x20


class Icm42688Emulator(RegisterDevice):
    """ICM-42688-P (devices.md 3): WHO_AM_I 0x47, bank select 0x76, sensors off after reset (data
    read -32768), INT_STATUS clear-on-read with RESET_DONE / DATA_RDY / FIFO_FULL, 2048-byte FIFO of
    16-byte packets (8-byte when one sensor), stream (drop oldest) and stop-on-full modes, endianness
    and count-in-records options of INTF_CONFIG0, FIFO flush."""

    name = "icm42688"
    FIFO_SIZE = 2048
    ODR = {1: 32000.0, 2: 16000.0, 3: 8000.0, 4: 4000.0, 5: 2000.0, 6: 1000.0, 7: 200.0, 8: 100.0,
           9: 50.0, 10: 25.0, 11: 12.5, 12: 6.25, 13: 3.125, 14: 1.5625, 15: 500.0}
    fifo_regs = frozenset({0x30})
    READ_ONLY0 = frozenset({*range(0x1D, 0x33), 0x75})

    def reset(self) -> None:
        super().reset()
        self.banks = [bytearray(256) for _ in range(5)]
        self.regs = self.banks[0]
        b0 = self.banks[0]
        b0[0x75], b0[0x4F], b0[0x50], b0[0x52], b0[0x4C] = 0x47, 0x06, 0x06, 0x11, 0x30
        b0[0x2D] = 0x10  # RESET_DONE
        b0[0x1D:0x2D] = s16_be([-32768] * 8)
        self.bank = 0
        self.fifo = ByteFifo(self.FIFO_SIZE, drop_unit=16)
        self._packet = 16

    def _gyro_on(self) -> bool:
        return (self.banks[0][0x4E] >> 2) & 0x03 == 0x03

    def _accel_on(self) -> bool:
        return self.banks[0][0x4E] & 0x03 in (0x02, 0x03)

    def sample_period_s(self) -> float | None:
        b0 = self.banks[0]
        if self._gyro_on():
            return 1.0 / self.ODR.get(b0[0x4F] & 0x0F, 1000.0)
        if self._accel_on():
            return 1.0 / self.ODR.get(b0[0x50] & 0x0F, 1000.0)
        return None

    def _fifo_count(self) -> int:
        n = len(self.fifo)
        return n // self._packet if self.banks[0][0x4C] & 0x40 else n

    def read_reg(self, reg: int) -> int:
        if reg == 0x76:
            return self.bank
        b = self.banks[self.bank]
        if self.bank == 0:
            if reg in (0x2E, 0x2F):
                c = self._fifo_count()
                big = bool(b[0x4C] & 0x20)
                hi, lo = (c >> 8) & 0xFF, c & 0xFF
                return (hi if reg == 0x2E else lo) if big else (lo if reg == 0x2E else hi)
            v = b[reg]
            if reg == 0x2D:
                b[0x2D] = 0
            return v
        return b[reg]

    def read_fifo(self, reg: int, n: int) -> bytes:
        if self.bank != 0:
            return bytes(self.banks[self.bank][reg:reg + 1]) * n
        return self.fifo.pop(n, filler=0x80)  # reading past the end: "FIFO empty" headers

    def write_reg(self, reg: int, value: int) -> None:
        if reg == 0x76:
            self.bank = value & 0x07 if value & 0x07 <= 4 else self.bank
            return
        b = self.banks[self.bank]
        if self.bank == 0:
            if reg == 0x11 and value & 0x01:  # SOFT_RESET_CONFIG
                self.reset()
                return
            if reg == 0x4B:  # SIGNAL_PATH_RESET
                if value & 0x02:
                    self.fifo.clear()
                return
            if reg in self.READ_ONLY0:
                return
        b[reg] = value

    def produce(self, t_s: float, value: FeedValue) -> None:
        b0 = self.banks[0]
        big = bool(b0[0x4C] & 0x10)
        dt = ">i2" if big else "<i2"
        gyro_fs = 2000.0 / 2 ** ((b0[0x4F] >> 5) & 7)
        accel_fs = 16.0 / 2 ** ((b0[0x50] >> 5) & 3)
        g_on, a_on = self._gyro_on(), self._accel_on()
        g = to_counts(C_SB_IMU @ np.asarray(value.gyro_rad_s), 32768.0 / gyro_fs / DEG, -32767) \
            if g_on else np.full(3, -32768)
        a = to_counts(C_SB_IMU @ np.asarray(value.accel_m_s2), 32768.0 / accel_fs / G0, -32767) \
            if a_on else np.full(3, -32768)
        temp16 = int(to_counts((value.temp_C - 25.0) * 132.48, 1.0)) if not b0[0x4E] & 0x20 else -32768
        b0[0x1D:0x1F] = np.array([temp16]).astype(dt).tobytes()
        b0[0x1F:0x25] = a.astype(dt).tobytes()
        b0[0x25:0x2B] = g.astype(dt).tobytes()
        b0[0x2D] |= 0x08  # DATA_RDY_INT
        mode = b0[0x16] >> 6
        cfg1 = b0[0x5F]
        if mode == 0 or not cfg1 & 0x03:
            return
        temp8 = int(to_counts((value.temp_C - 25.0) * 2.07, 1.0, -127, 127))
        ts = int(round(t_s * 1e6)) & 0xFFFF
        if (cfg1 & 0x03) == 0x03:
            packet = (bytes([0x68]) + a.astype(dt).tobytes() + g.astype(dt).tobytes()
                      + np.array([temp8], dtype="i1").tobytes() + ts.to_bytes(2, "big"))
        else:
            gyro_only = bool(cfg1 & 0x02) and g_on
            packet = (bytes([0x20 if gyro_only else 0x40]) + (g if gyro_only else a).astype(dt).tobytes()
                      + np.array([temp8], dtype="i1").tobytes())
        self._packet = len(packet)
        self.fifo.drop_unit = len(packet)
        self.fifo.overwrite = mode == 1
        if self.fifo.push(packet):
            b0[0x2D] |= 0x02  # FIFO_FULL_INT

    def bypass_enabled(self) -> bool:
        return False
