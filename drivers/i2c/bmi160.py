"""Bosch BMI160 accel/gyro: header-mode FIFO (Linux bmi160_core.c, Bosch BMI160_driver; devices.md 7).

CHIP_ID 0x00 = 0xD1. Init (kernel bmi160_chip_init): CMD soft reset 0xB6, 1 ms; check CHIP_ID; CMD
0x11 (accel normal), 3.8 ms; CMD 0x15 (gyro normal), 80 ms; ACC/GYR CONF + RANGE. After reset both
sensors are suspended (PMU_STATUS), so the driver checks that they reached normal mode.
FIFO (header mode, FIFO_CONFIG_1 = gyr_en | acc_en | header_en): 0x8C frames carry gyro (6) then
accel (6), s16 LE; 0x40 skip frame = number of frames the chip dropped while full (-> dropped
samples); 0x44 sensortime (3), 0x48 config change (1), 0x80 over-read (end). The FIFO carries no
temperature, so the TEMPERATURE register (T = 23 + raw/512 C) is read once per batch.
Low-pass: the BWP field (normal / OSR2 / OSR4); the 3 dB points are about 0.40 / 0.21 / 0.11 x ODR
(datasheet filter tables, approximate).
"""

from __future__ import annotations

import numpy as np

from ..errors import DeviceError
from .base import (DEG_TO_RAD, G0_M_S2, IDENTITY, ChipSettings, ImuBatch, ImuConfig, apply_mount,
                   check_whoami, pick_lpf, pick_odr, pick_range)
from .transport import I2CTransport

__all__ = ["Bmi160", "decode_bmi160_fifo", "REG"]

REG = {"CHIP_ID": 0x00, "ERR_REG": 0x02, "PMU_STATUS": 0x03, "DATA_GYR": 0x0C, "DATA_ACC": 0x12,
       "STATUS": 0x1B, "TEMPERATURE": 0x20, "FIFO_LENGTH": 0x22, "FIFO_DATA": 0x24, "ACC_CONF": 0x40,
       "ACC_RANGE": 0x41, "GYR_CONF": 0x42, "GYR_RANGE": 0x43, "FIFO_CONFIG_1": 0x47, "CMD": 0x7E}
CMD_SOFT_RESET, CMD_FIFO_FLUSH, CMD_ACC_NORMAL, CMD_GYR_NORMAL = 0xB6, 0xB0, 0x11, 0x15
ODR = {6: 25.0, 7: 50.0, 8: 100.0, 9: 200.0, 10: 400.0, 11: 800.0, 12: 1600.0}  # common acc/gyr codes
ACC_RANGE = {0x03: 2.0, 0x05: 4.0, 0x08: 8.0, 0x0C: 16.0}
ACC_LSB_PER_G = {2.0: 16384.0, 4.0: 8192.0, 8.0: 4096.0, 16.0: 2048.0}
GYR_RANGE = {0: 2000.0, 1: 1000.0, 2: 500.0, 3: 250.0, 4: 125.0}
GYR_LSB_PER_DPS = {2000.0: 16.4, 1000.0: 32.8, 500.0: 65.6, 250.0: 131.2, 125.0: 262.4}
BWP_RATIO = {2: 0.40, 1: 0.21, 0: 0.11}  # normal, OSR2, OSR4
FIFO_SIZE = 1024
FRAME_GA = 13
HDR_GA, HDR_G, HDR_A, HDR_SKIP, HDR_TIME, HDR_CFG, HDR_OVERREAD = 0x8C, 0x88, 0x84, 0x40, 0x44, 0x48, 0x80


def decode_bmi160_fifo(buf: bytes, gyro_lsb_rad_s: float, accel_lsb_m_s2: float, temp_C: float,
                       mat_bs: np.ndarray = IDENTITY) -> ImuBatch:
    """Pure: header-mode FIFO bytes -> SI batch. Fast path for a run of 0x8C frames; otherwise a
    frame walk that honours skip, sensortime, config and over-read frames."""
    n = len(buf) // FRAME_GA
    b = np.frombuffer(buf, dtype=np.uint8)
    skipped = invalid = 0
    if len(buf) == n * FRAME_GA and n and np.all(b[::FRAME_GA] == HDR_GA):
        payload = b.reshape(n, FRAME_GA)[:, 1:]
    else:
        rows = []
        i, end = 0, len(buf)
        while i < end:
            h = buf[i]
            if h == HDR_GA and i + FRAME_GA <= end:
                rows.append(i + 1)
                i += FRAME_GA
            elif h in (HDR_G, HDR_A) and i + 7 <= end:
                invalid += 1  # one sensor only: not a full sample
                i += 7
            elif h == HDR_SKIP and i + 2 <= end:
                skipped += buf[i + 1]
                i += 2
            elif h == HDR_TIME and i + 4 <= end:
                i += 4
            elif h == HDR_CFG and i + 2 <= end:
                i += 2
            elif h == HDR_OVERREAD:
                break
            else:  # unknown header or truncated frame: alignment lost
                invalid += 1
                break
        idx = np.array(rows, dtype=int)
        payload = b[idx[:, None] + np.arange(12)] if len(rows) else np.zeros((0, 12), dtype=np.uint8)
    raw = np.ascontiguousarray(payload).view("<i2").reshape(-1, 6)
    return ImuBatch(apply_mount(raw[:, 0:3], gyro_lsb_rad_s, mat_bs),
                    apply_mount(raw[:, 3:6], accel_lsb_m_s2, mat_bs),
                    np.full(len(raw), temp_C), invalid=invalid, skipped=skipped)


class Bmi160:
    name = "bmi160"
    default_addr = 0x68
    alt_addrs = (0x69,)
    fifo_size = FIFO_SIZE
    frame_bytes = FRAME_GA
    mat_bs = IDENTITY

    def __init__(self) -> None:
        self.settings: ChipSettings | None = None

    def configure(self, tr: I2CTransport, cfg: ImuConfig) -> ChipSettings:
        check_whoami(tr, REG["CHIP_ID"], 0xD1, self.name)
        tr.write_u8(REG["CMD"], CMD_SOFT_RESET)
        tr.sleep_s(0.001)
        check_whoami(tr, REG["CHIP_ID"], 0xD1, self.name)
        tr.write_u8(REG["CMD"], CMD_ACC_NORMAL)
        tr.sleep_s(0.0038)
        tr.write_u8(REG["CMD"], CMD_GYR_NORMAL)
        tr.sleep_s(0.080)
        pmu = tr.read_u8(REG["PMU_STATUS"])
        if (pmu >> 4) & 0x03 != 0x01 or (pmu >> 2) & 0x03 != 0x01:
            raise DeviceError(f"{tr.label}: BMI160 PMU_STATUS 0x{pmu:02X}: accel/gyro did not reach "
                              "normal mode")
        code, odr = pick_odr(ODR, cfg.odr_hz, self.name)
        arng, accel_range = pick_range(ACC_RANGE, cfg.accel_range_g, "accel")
        grng, gyro_range = pick_range(GYR_RANGE, cfg.gyro_range_dps, "gyro")
        bwp, bw = pick_lpf({k: r * odr for k, r in BWP_RATIO.items()}, cfg.lpf_hz, odr)
        tr.write_u8(REG["ACC_CONF"], (bwp << 4) | code)
        tr.write_u8(REG["ACC_RANGE"], arng)
        tr.write_u8(REG["GYR_CONF"], (bwp << 4) | code)
        tr.write_u8(REG["GYR_RANGE"], grng)
        err = tr.read_u8(REG["ERR_REG"])
        if err & 0x40:  # dropped_cmd_err / invalid configuration
            raise DeviceError(f"{tr.label}: BMI160 ERR_REG 0x{err:02X}: configuration rejected")
        tr.write_u8(REG["FIFO_CONFIG_1"], 0x80 | 0x40 | 0x10)  # gyr_en | acc_en | header_en
        self.reset_fifo(tr)
        self.settings = ChipSettings(
            chip=self.name, odr_hz=odr, gyro_range_dps=gyro_range, accel_range_g=accel_range, lpf_hz=bw,
            gyro_lsb_rad_s=DEG_TO_RAD / GYR_LSB_PER_DPS[gyro_range],
            accel_lsb_m_s2=G0_M_S2 / ACC_LSB_PER_G[accel_range], temp_lsb_C=1 / 512.0,
            codes={"ODR": code, "ACC_RANGE": arng, "GYR_RANGE": grng, "BWP": bwp})
        return self.settings

    def reset_fifo(self, tr: I2CTransport) -> None:
        tr.write_u8(REG["CMD"], CMD_FIFO_FLUSH)

    def enable_bypass(self, tr: I2CTransport) -> None:
        return None

    def read_fifo(self, tr: I2CTransport) -> tuple[ImuBatch, bool]:
        s = self.settings
        assert s is not None, "configure() first"
        lo, hi = tr.read_regs(REG["FIFO_LENGTH"], 2)
        length = lo | ((hi & 0x07) << 8)
        # header mode drops whole frames when full and reports them in a skip frame, so the FIFO
        # keeps its alignment: no reset, the loss is counted from ImuBatch.skipped
        if length == 0:
            return ImuBatch.empty(), False
        temp = 23.0 + int.from_bytes(tr.read_regs(REG["TEMPERATURE"], 2), "little", signed=True) / 512.0
        buf = tr.read_regs(REG["FIFO_DATA"], length)
        return decode_bmi160_fifo(buf, s.gyro_lsb_rad_s, s.accel_lsb_m_s2, temp, self.mat_bs), False
