"""ST LIS3MDL magnetometer (Linux st_magn_core, Adafruit_LIS3MDL; devices.md 5).

WHO_AM_I 0x0F = 0x3D. Multi-byte reads need bit 7 of the sub-address set (kernel
``ST_SENSORS_I2C_MULTIREAD``), otherwise the chip repeats one register: the burst STATUS..TEMP is read
from 0x27 | 0x80. Init (Adafruit): soft reset, CTRL_REG1 = temp on + ultra-high-performance XY + ODR,
CTRL_REG4 = ultra-high-performance Z, CTRL_REG2 = full scale, CTRL_REG5 = BDU, CTRL_REG3 = continuous.
Scale 6842/3421/2281/1711 LSB/gauss at +/-4/8/12/16 gauss (1 gauss = 100 uT). A full-scale count is
reported as overflow. Axes: taken as the IMU's (separate breakout; override with ``mag_mount``).
"""

from __future__ import annotations

import struct

import numpy as np

from .base import IDENTITY, ChipSettings, mount_vec, MagConfig, MagReading, check_whoami, pick_odr, pick_range
from .transport import I2CTransport

__all__ = ["Lis3mdl", "decode_lis3mdl"]

REG = {"WHO_AM_I": 0x0F, "CTRL_REG1": 0x20, "CTRL_REG2": 0x21, "CTRL_REG3": 0x22, "CTRL_REG4": 0x23,
       "CTRL_REG5": 0x24, "STATUS": 0x27}
MULTI = 0x80
# ODR choice -> Hz; 0..7 = DO codes, 8 = FAST_ODR with ultra-high performance (155 Hz)
ODR = {0: 0.625, 1: 1.25, 2: 2.5, 3: 5.0, 4: 10.0, 5: 20.0, 6: 40.0, 7: 80.0, 8: 155.0}
FS_GAUSS = {0: 4.0, 1: 8.0, 2: 12.0, 3: 16.0}
LSB_PER_GAUSS = {0: 6842.0, 1: 3421.0, 2: 2281.0, 3: 1711.0}


def decode_lis3mdl(block: bytes, lsb_uT: float, mat_bs: np.ndarray = IDENTITY) -> MagReading | None:
    """Pure: STATUS, OUT_X..OUT_Z (s16 LE) [, TEMP] -> body-frame reading; None without ZYXDA."""
    if not block[0] & 0x08:
        return None
    x, y, z = struct.unpack_from("<3h", block, 1)
    if max(x, y, z) >= 32767 or min(x, y, z) <= -32768:
        return MagReading(None, overflow=True)
    temp = 25.0 + struct.unpack_from("<h", block, 7)[0] / 8.0 if len(block) >= 9 else None
    return MagReading(mount_vec(mat_bs, (x * lsb_uT, y * lsb_uT, z * lsb_uT)), temp_C=temp)


class Lis3mdl:
    name = "lis3mdl"
    default_addr = 0x1C
    mat_bs = IDENTITY

    def __init__(self) -> None:
        self.lsb_uT = 100.0 / LSB_PER_GAUSS[0]

    def configure(self, tr: I2CTransport, cfg: MagConfig) -> ChipSettings:
        check_whoami(tr, REG["WHO_AM_I"], 0x3D, self.name)
        tr.write_u8(REG["CTRL_REG2"], 0x04)  # SOFT_RST
        tr.sleep_s(0.010)
        code, odr = pick_odr(ODR, cfg.odr_hz, self.name)
        fs, rng_gauss = pick_range(FS_GAUSS, cfg.range_uT / 100.0, self.name)
        reg1 = 0x80 | 0x60 | ((code & 0x07) << 2 if code < 8 else 0x02)  # TEMP_EN | OM=UHP | DO/FAST
        tr.write_u8(REG["CTRL_REG1"], reg1)
        tr.write_u8(REG["CTRL_REG4"], 0x0C)  # OMZ = ultra-high performance
        tr.write_u8(REG["CTRL_REG2"], fs << 5)
        tr.write_u8(REG["CTRL_REG5"], 0x40)  # BDU
        tr.write_u8(REG["CTRL_REG3"], 0x00)  # continuous conversion
        self.lsb_uT = 100.0 / LSB_PER_GAUSS[fs]
        return ChipSettings(chip=self.name, odr_hz=odr, mag_lsb_uT=self.lsb_uT, mag_range_uT=rng_gauss * 100,
                            codes={"CTRL_REG1": reg1, "FS": fs})

    def read(self, tr: I2CTransport) -> MagReading | None:
        return decode_lis3mdl(tr.read_regs(REG["STATUS"] | MULTI, 9), self.lsb_uT, self.mat_bs)
