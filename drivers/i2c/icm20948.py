"""TDK ICM-20948 accel/gyro (register banks; AK09916 magnetometer behind its bypass switch).

Register map from SparkFun ICM_20948_REGISTERS.h / Zephyr icm20948_reg.h (devices.md section 2):
REG_BANK_SEL 0x7F (bank in bits 5:4) selects what every other address means. Rates: gyro
1.1 kHz / (1 + GYRO_SMPLRT_DIV), accel 1.125 kHz / (1 + ACCEL_SMPLRT_DIV) with the DLPF on (FCHOICE=1).

FIFO rate: the FIFO is written at the gyro rate and each frame carries the accelerometer's latest
sample, so an accel ODR below the gyro's repeats accel samples (ArduPilot
AP_InertialSensor_Invensensev2.cpp ``_accumulate_sensor_rate_sampling``: gyro 9 kHz, accel 4.5 kHz,
"Every 2nd accel sample is a duplicate"; issue 12 reports PX4 seeing the same, its source not re-read). ArduPilot avoids it by running
both at the same rate (``start``/``_set_filter_and_scaling``: GYRO_SMPLRT_DIV = 0 with ACCEL_SMPLRT_DIV_1/2
left at 0, both DLPFs on). Here the two are set equal where the two base clocks allow it
((1 + ACCEL_SMPLRT_DIV) / (1 + GYRO_SMPLRT_DIV) = 1125/1100 = 45/44, e.g. 25 Hz = 1100/44 = 1125/45),
otherwise the accel divider is the largest whose rate is still >= the gyro's (e.g. gyro 100 Hz,
accel 102.3 Hz): every frame then holds a fresh accel sample, never a repeat, at most one accel
period (< 10 ms) old. ``ChipSettings.codes`` reports both rates.
FIFO frame (register order): accel (6), gyro (6), temp (2), s16 BE. T = (raw - 21) / 333.87 + 21 C.
FIFO size is not verified (devices.md): 512 bytes is assumed for the near-full reset threshold; the
poll interval keeps the FIFO far below it in normal operation.
"""

from __future__ import annotations

import numpy as np

from .base import (DEG_TO_RAD, G0_M_S2, IDENTITY, ChipSettings, ImuBatch, ImuConfig, apply_mount,
                   check_whoami, pick_lpf, pick_range, read_fifo_burst)
from .transport import I2CTransport

__all__ = ["Icm20948", "decode_icm20948_fifo", "BANK0", "BANK2"]

REG_BANK_SEL = 0x7F
BANK0 = {"WHO_AM_I": 0x00, "USER_CTRL": 0x03, "PWR_MGMT_1": 0x06, "PWR_MGMT_2": 0x07,
         "INT_PIN_CFG": 0x0F, "INT_STATUS_1": 0x1A, "ACCEL_XOUT_H": 0x2D, "FIFO_EN_1": 0x66,
         "FIFO_EN_2": 0x67, "FIFO_RST": 0x68, "FIFO_MODE": 0x69, "FIFO_COUNTH": 0x70, "FIFO_R_W": 0x72}
BANK2 = {"GYRO_SMPLRT_DIV": 0x00, "GYRO_CONFIG_1": 0x01, "ACCEL_SMPLRT_DIV_1": 0x10,
         "ACCEL_SMPLRT_DIV_2": 0x11, "ACCEL_CONFIG": 0x14}
USER_FIFO_EN, USER_I2C_MST_EN = 0x40, 0x20
FIFO_EN_2_ALL = 0x1F  # ACCEL b4, GYRO_Z b3, GYRO_Y b2, GYRO_X b1, TEMP b0

GYRO_FS = {0: 250.0, 1: 500.0, 2: 1000.0, 3: 2000.0}
GYRO_LSB_PER_DPS = {0: 131.0, 1: 65.5, 2: 32.8, 3: 16.4}
ACCEL_FS = {0: 2.0, 1: 4.0, 2: 8.0, 3: 16.0}
ACCEL_LSB_PER_G = {0: 16384.0, 1: 8192.0, 2: 4096.0, 3: 2048.0}
# GYRO_DLPFCFG / ACCEL_DLPFCFG -> 3 dB bandwidth, Hz (SparkFun ICM_20948_ENUMERATIONS.h names)
GYRO_DLPF = {0: 196.6, 1: 151.8, 2: 119.5, 3: 51.2, 4: 23.9, 5: 11.6, 6: 5.7, 7: 361.4}
ACCEL_DLPF = {0: 246.0, 2: 111.4, 3: 50.4, 4: 23.9, 5: 11.5, 6: 5.7, 7: 473.0}
GYRO_BASE_HZ, ACCEL_BASE_HZ = 1100.0, 1125.0
FRAME_BYTES = 14
TEMP_OFFSET_LSB, TEMP_LSB_PER_C, TEMP_BASE_C = 21.0, 333.87, 21.0


def decode_icm20948_fifo(buf: bytes, gyro_lsb_rad_s: float, accel_lsb_m_s2: float,
                         mat_bs: np.ndarray = IDENTITY) -> ImuBatch:
    """Pure: whole 14-byte frames (accel, gyro, temp; s16 BE) -> SI batch, body frame."""
    n = len(buf) // FRAME_BYTES
    raw = np.frombuffer(buf, dtype=">i2", count=n * 7).reshape(n, 7)
    return ImuBatch(apply_mount(raw[:, 3:6], gyro_lsb_rad_s, mat_bs),
                    apply_mount(raw[:, 0:3], accel_lsb_m_s2, mat_bs),
                    (raw[:, 6] - TEMP_OFFSET_LSB) / TEMP_LSB_PER_C + TEMP_BASE_C)


class Icm20948:
    name = "icm20948"
    default_addr = 0x69
    alt_addrs = (0x68,)
    fifo_size = 512
    frame_bytes = FRAME_BYTES
    mat_bs = IDENTITY
    max_burst_frames = 64

    def __init__(self) -> None:
        self.settings: ChipSettings | None = None

    @staticmethod
    def bank(tr: I2CTransport, n: int) -> None:
        tr.write_u8(REG_BANK_SEL, n << 4)

    def configure(self, tr: I2CTransport, cfg: ImuConfig) -> ChipSettings:
        self.bank(tr, 0)
        check_whoami(tr, BANK0["WHO_AM_I"], 0xEA, self.name)
        tr.write_u8(BANK0["PWR_MGMT_1"], 0x80)  # DEVICE_RESET
        tr.sleep_s(0.050)
        self.bank(tr, 0)  # reset returns to bank 0; be explicit
        tr.write_u8(BANK0["PWR_MGMT_1"], 0x01)  # wake, auto clock, LP_EN off
        tr.sleep_s(0.010)
        tr.write_u8(BANK0["PWR_MGMT_2"], 0x00)  # accel and gyro on
        fs, gyro_range = pick_range(GYRO_FS, cfg.gyro_range_dps, "gyro")
        afs, accel_range = pick_range(ACCEL_FS, cfg.accel_range_g, "accel")
        div = min(max(int(round(GYRO_BASE_HZ / cfg.odr_hz)) - 1, 0), 255)
        odr = GYRO_BASE_HZ / (1 + div)
        # accel at least as fast as the FIFO (= gyro) rate, equal when 45/44 allows: no repeated accel
        adiv = min(max(int(ACCEL_BASE_HZ / odr - 1 + 1e-9), 0), 4095)
        gdlpf, bw = pick_lpf(GYRO_DLPF, cfg.lpf_hz, odr)
        adlpf, _ = pick_lpf(ACCEL_DLPF, bw, odr)
        self.bank(tr, 2)
        tr.write_u8(BANK2["GYRO_SMPLRT_DIV"], div)
        tr.write_u8(BANK2["GYRO_CONFIG_1"], (gdlpf << 3) | (fs << 1) | 0x01)
        tr.write_u8(BANK2["ACCEL_SMPLRT_DIV_1"], adiv >> 8)
        tr.write_u8(BANK2["ACCEL_SMPLRT_DIV_2"], adiv & 0xFF)
        tr.write_u8(BANK2["ACCEL_CONFIG"], (adlpf << 3) | (afs << 1) | 0x01)
        self.bank(tr, 0)
        tr.sleep_s(0.050)  # gyro start-up
        tr.write_u8(BANK0["FIFO_EN_1"], 0x00)
        tr.write_u8(BANK0["FIFO_MODE"], 0x00)  # stream
        self.reset_fifo(tr)
        self.settings = ChipSettings(
            chip=self.name, odr_hz=odr, gyro_range_dps=gyro_range, accel_range_g=accel_range, lpf_hz=bw,
            gyro_lsb_rad_s=DEG_TO_RAD / GYRO_LSB_PER_DPS[fs], accel_lsb_m_s2=G0_M_S2 / ACCEL_LSB_PER_G[afs],
            temp_lsb_C=1.0 / TEMP_LSB_PER_C,
            codes={"GYRO_FS_SEL": fs, "ACCEL_FS_SEL": afs, "GYRO_SMPLRT_DIV": div,
                   "ACCEL_SMPLRT_DIV": adiv, "GYRO_DLPFCFG": gdlpf, "ACCEL_DLPFCFG": adlpf,
                   "gyro_odr_hz": odr, "accel_odr_hz": ACCEL_BASE_HZ / (1 + adiv)})
        return self.settings

    def reset_fifo(self, tr: I2CTransport) -> None:
        tr.write_u8(BANK0["FIFO_EN_2"], 0x00)
        tr.write_u8(BANK0["FIFO_RST"], 0x1F)  # assert reset of all FIFOs, then release
        tr.write_u8(BANK0["FIFO_RST"], 0x00)
        tr.write_u8(BANK0["FIFO_EN_2"], FIFO_EN_2_ALL)
        tr.update_bits(BANK0["USER_CTRL"], USER_FIFO_EN, USER_FIFO_EN)

    def enable_bypass(self, tr: I2CTransport) -> None:
        self.bank(tr, 0)
        tr.update_bits(BANK0["USER_CTRL"], USER_I2C_MST_EN, 0)
        tr.update_bits(BANK0["INT_PIN_CFG"], 0x02, 0x02)  # BYPASS_EN: AK09916 at 0x0C

    def read_fifo(self, tr: I2CTransport) -> tuple[ImuBatch, bool]:
        s = self.settings
        assert s is not None, "configure() first"
        hi, lo = tr.read_regs(BANK0["FIFO_COUNTH"], 2)
        count = ((hi & 0x1F) << 8) | lo
        if count >= self.fifo_size - FRAME_BYTES + 1:
            self.reset_fifo(tr)
            return ImuBatch.empty(), True
        data = read_fifo_burst(tr, BANK0["FIFO_R_W"], count // FRAME_BYTES, FRAME_BYTES, self.max_burst_frames)
        if not data:
            return ImuBatch.empty(), False
        return decode_icm20948_fifo(data, s.gyro_lsb_rad_s, s.accel_lsb_m_s2, self.mat_bs), False
