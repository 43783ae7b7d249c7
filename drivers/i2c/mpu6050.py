"""InvenSense MPU-6050 and MPU-6500/MPU-9250 (accel + gyro + temperature, 1024/512-byte FIFO).

Register map, scales and init order from Linux ``drivers/iio/imu/inv_mpu6050`` (inv_mpu_iio.h,
inv_mpu_core.c, inv_mpu_ring.c) as summarised in ``shared/docs/devices.md`` section 1. Chip variants are
data (``MpuVariant``), not subclasses. The FIFO carries accel (6), temp (2), gyro (6) = 14 bytes per
frame, big-endian, in register order. Overflow loses the frame alignment (the chip drops its oldest
bytes, devices.md 1.4), so the FIFO is reset, as the kernel does: on INT_STATUS.FIFO_OFLOW, and as soon
as no more than 3 frames of room are left, because more frames land between the FIFO_COUNT read and
the data read (Linux inv_mpu_ring.c ``inv_mpu6050_read_fifo``: "Reset if there is only 3 data set
free remaining to mitigate possible delay between reading fifo count and fifo data",
``fifo_count >= st->hw->fifo_size - 3 * bytes_per_datum``). A count that is not a multiple of 14 is a
frame being written: the whole frames are read and the partial one waits (same function,
``nb = fifo_count / bytes_per_datum``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .base import (DEG_TO_RAD, G0_M_S2, IDENTITY, ChipSettings, ImuBatch, ImuConfig, apply_mount,
                   check_whoami, pick_lpf, pick_range, read_fifo_burst)
from .transport import I2CTransport

__all__ = ["MpuVariant", "MPU6050", "MPU6500", "MPU9250", "MpuImu", "decode_mpu_fifo", "REG",
           "make_mpu6500", "make_mpu9250"]

REG = {
    "SMPLRT_DIV": 0x19, "CONFIG": 0x1A, "GYRO_CONFIG": 0x1B, "ACCEL_CONFIG": 0x1C,
    "ACCEL_CONFIG_2": 0x1D, "FIFO_EN": 0x23, "INT_PIN_CFG": 0x37, "INT_ENABLE": 0x38,
    "INT_STATUS": 0x3A, "ACCEL_XOUT_H": 0x3B, "TEMP_OUT_H": 0x41, "GYRO_XOUT_H": 0x43,
    "SIGNAL_PATH_RESET": 0x68, "USER_CTRL": 0x6A, "PWR_MGMT_1": 0x6B, "PWR_MGMT_2": 0x6C,
    "FIFO_COUNTH": 0x72, "FIFO_R_W": 0x74, "WHO_AM_I": 0x75,
}
PWR1_H_RESET, PWR1_SLEEP, PWR1_CLK_PLL = 0x80, 0x40, 0x01
USER_FIFO_EN, USER_I2C_MST_EN, USER_FIFO_RST = 0x40, 0x20, 0x04
FIFO_EN_TEMP, FIFO_EN_GYRO, FIFO_EN_ACCEL = 0x80, 0x70, 0x08
INT_FIFO_OFLOW, INT_DATA_RDY = 0x10, 0x01
INT_PIN_BYPASS_EN = 0x02

GYRO_FS = {0: 250.0, 1: 500.0, 2: 1000.0, 3: 2000.0}  # FS_SEL -> dps
GYRO_LSB_PER_DPS = {0: 131.0, 1: 65.5, 2: 32.8, 3: 16.4}  # datasheet sensitivities (devices.md 1.3)
ACCEL_FS = {0: 2.0, 1: 4.0, 2: 8.0, 3: 16.0}  # AFS_SEL -> g
ACCEL_LSB_PER_G = {0: 16384.0, 1: 8192.0, 2: 4096.0, 3: 2048.0}
# DLPF_CFG -> gyro bandwidth, Hz, for the codes that keep the 1 kHz internal rate (devices.md 1.2)
DLPF_6050 = {1: 188.0, 2: 98.0, 3: 42.0, 4: 20.0, 5: 10.0, 6: 5.0}
DLPF_6500 = {1: 184.0, 2: 92.0, 3: 41.0, 4: 20.0, 5: 10.0, 6: 5.0}
INTERNAL_RATE_HZ = 1000.0
FRAME_BYTES = 14
FIFO_MARGIN_FRAMES = 3  # inv_mpu_ring.c inv_mpu6050_read_fifo


@dataclass(frozen=True)
class MpuVariant:
    """Chip table entry (the kernel's ``inv_mpu6050_hw``)."""

    name: str
    whoami: int
    fifo_size: int
    temp_offset_lsb: float  # T = (raw + offset) / sensitivity + base
    temp_lsb_per_C: float
    temp_base_C: float
    has_accel_config2: bool
    dlpf: dict[int, float]


MPU6050 = MpuVariant("mpu6050", 0x68, 1024, 12420.0, 340.0, 0.0, False, DLPF_6050)
MPU6500 = MpuVariant("mpu6500", 0x70, 512, 0.0, 333.87, 21.0, True, DLPF_6500)
MPU9250 = MpuVariant("mpu9250", 0x71, 512, 0.0, 333.87, 21.0, True, DLPF_6500)


def decode_mpu_fifo(buf: bytes, gyro_lsb_rad_s: float, accel_lsb_m_s2: float, variant: MpuVariant,
                    mat_bs: np.ndarray = IDENTITY) -> ImuBatch:
    """Pure: whole 14-byte FIFO frames (accel, temp, gyro; s16 BE) -> SI batch in the body frame."""
    n = len(buf) // FRAME_BYTES
    raw = np.frombuffer(buf, dtype=">i2", count=n * 7).reshape(n, 7)
    accel = apply_mount(raw[:, 0:3], accel_lsb_m_s2, mat_bs)
    gyro = apply_mount(raw[:, 4:7], gyro_lsb_rad_s, mat_bs)
    temp = (raw[:, 3] + variant.temp_offset_lsb) / variant.temp_lsb_per_C + variant.temp_base_C
    return ImuBatch(gyro, accel, temp)


class MpuImu:
    """MPU-6050 / MPU-6500 / MPU-9250 driver (one instance per chip).

    Raises DeviceError (through the transport and ``check_whoami``) naming bus and address.
    """

    alt_addrs = (0x69,)
    default_addr = 0x68
    frame_bytes = FRAME_BYTES
    mat_bs = IDENTITY

    def __init__(self, variant: MpuVariant = MPU6050) -> None:
        self.variant = variant
        self.name = variant.name
        self.fifo_size = variant.fifo_size
        self.settings: ChipSettings | None = None
        self.max_burst_frames = 64

    def configure(self, tr: I2CTransport, cfg: ImuConfig) -> ChipSettings:
        v = self.variant
        check_whoami(tr, REG["WHO_AM_I"], v.whoami, v.name)
        tr.write_u8(REG["PWR_MGMT_1"], PWR1_H_RESET)
        tr.sleep_s(0.100)  # INV_MPU6050_POWER_UP_TIME
        tr.write_u8(REG["PWR_MGMT_1"], PWR1_CLK_PLL)  # wake, PLL with gyro X reference
        tr.sleep_s(0.010)
        fs, gyro_range = pick_range(GYRO_FS, cfg.gyro_range_dps, "gyro")
        afs, accel_range = pick_range(ACCEL_FS, cfg.accel_range_g, "accel")
        div = int(round(INTERNAL_RATE_HZ / cfg.odr_hz)) - 1
        div = min(max(div, 0), 255)
        odr = INTERNAL_RATE_HZ / (1 + div)
        dlpf, bw = pick_lpf(v.dlpf, cfg.lpf_hz, odr)
        tr.write_u8(REG["GYRO_CONFIG"], fs << 3)
        tr.write_u8(REG["CONFIG"], dlpf)
        if v.has_accel_config2:
            tr.write_u8(REG["ACCEL_CONFIG_2"], dlpf)  # the kernel uses the gyro code for accel too
        tr.write_u8(REG["SMPLRT_DIV"], div)
        tr.write_u8(REG["ACCEL_CONFIG"], afs << 3)
        tr.write_u8(REG["PWR_MGMT_2"], 0x00)  # all axes on
        tr.sleep_s(0.070)  # gyro start-up (6500: 70 ms, 6050: 60 ms)
        self.reset_fifo(tr)
        self.settings = ChipSettings(
            chip=v.name, odr_hz=odr, gyro_range_dps=gyro_range, accel_range_g=accel_range, lpf_hz=bw,
            gyro_lsb_rad_s=DEG_TO_RAD / GYRO_LSB_PER_DPS[fs], accel_lsb_m_s2=G0_M_S2 / ACCEL_LSB_PER_G[afs],
            temp_lsb_C=1.0 / v.temp_lsb_per_C,
            codes={"FS_SEL": fs, "AFS_SEL": afs, "DLPF_CFG": dlpf, "SMPLRT_DIV": div})
        return self.settings

    def reset_fifo(self, tr: I2CTransport) -> None:
        """Disable, reset and re-enable the FIFO with accel + temp + gyro (kernel order)."""
        tr.write_u8(REG["FIFO_EN"], 0x00)
        tr.write_u8(REG["USER_CTRL"], USER_FIFO_RST)
        tr.read_u8(REG["INT_STATUS"])  # clear a stale FIFO_OFLOW
        tr.write_u8(REG["FIFO_EN"], FIFO_EN_ACCEL | FIFO_EN_TEMP | FIFO_EN_GYRO)
        tr.write_u8(REG["USER_CTRL"], USER_FIFO_EN)

    def enable_bypass(self, tr: I2CTransport) -> None:
        """Auxiliary bus straight to the host pins (I2C_MST_EN = 0, BYPASS_EN = 1): AK8963 at 0x0C."""
        tr.update_bits(REG["USER_CTRL"], USER_I2C_MST_EN, 0)
        tr.update_bits(REG["INT_PIN_CFG"], INT_PIN_BYPASS_EN, INT_PIN_BYPASS_EN)

    def read_fifo(self, tr: I2CTransport) -> tuple[ImuBatch, bool]:
        s = self.settings
        assert s is not None, "configure() first"
        status = tr.read_u8(REG["INT_STATUS"])
        count = int.from_bytes(tr.read_regs(REG["FIFO_COUNTH"], 2), "big")
        if status & INT_FIFO_OFLOW or count >= self.fifo_size - FIFO_MARGIN_FRAMES * FRAME_BYTES:
            self.reset_fifo(tr)
            return ImuBatch.empty(), True
        data = read_fifo_burst(tr, REG["FIFO_R_W"], count // FRAME_BYTES, FRAME_BYTES, self.max_burst_frames)
        if not data:
            return ImuBatch.empty(), False
        return decode_mpu_fifo(data, s.gyro_lsb_rad_s, s.accel_lsb_m_s2, self.variant,
                               self.mat_bs), False


def make_mpu6500() -> MpuImu:
    return MpuImu(MPU6500)


def make_mpu9250() -> MpuImu:
    return MpuImu(MPU9250)
