"""AKM AK8963 magnetometer inside the MPU-9250, reached in bypass mode at 0x0C.

Linux ``inv_mpu_magn.c`` / ``ak8975.c`` (devices.md 1.5): WIA 0x48; reset, fuse-ROM mode to read the
ASA sensitivity adjustment, power-down, then continuous mode 2 (100 Hz) or 1 (8 Hz), 16-bit output
(0.15 uT/LSB). Data are latched until ST2 is read, so every read is one 8-byte burst ST1..ST2; a reading
with ST2.HOFL (magnetic overflow) is discarded. Axes: relative to the MPU accel/gyro frame,
mag_x = gyro y, mag_y = gyro x, mag_z = -gyro z (kernel ``inv_mpu_magn_set_orient``), hence ``mat_bs``.
"""

from __future__ import annotations

import struct

import numpy as np

from .base import ChipSettings, mount_vec, MagConfig, MagReading, check_whoami, pick_odr
from .transport import I2CTransport

__all__ = ["Ak8963", "decode_ak8963", "AK8963_MAT_BS", "REG"]

REG = {"WIA": 0x00, "ST1": 0x02, "HXL": 0x03, "ST2": 0x09, "CNTL1": 0x0A, "CNTL2": 0x0B, "ASAX": 0x10}
ST1_DRDY, ST1_DOR, ST2_HOFL, CNTL1_16BIT = 0x01, 0x02, 0x08, 0x10
MODE_POWER_DOWN, MODE_FUSE_ROM = 0x00, 0x0F
MODES = {0x02: 8.0, 0x06: 100.0}  # continuous measurement mode 1 / 2 -> Hz
LSB_UT_16BIT = 0.15
RANGE_UT = 4912.0

# b = mat_bs @ s: body x = mag y, body y = mag x, body z = -mag z
AK8963_MAT_BS = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])


def asa_factor(asa: int) -> float:
    """Fuse-ROM sensitivity adjustment: H_adj = H * (ASA + 128) / 256 (kernel, datasheet 8.3.11)."""
    return (asa + 128) / 256.0


def decode_ak8963(block: bytes, scale_uT: tuple[float, float, float], mat_bs: np.ndarray = AK8963_MAT_BS
                  ) -> MagReading | None:
    """Pure: the 8 bytes ST1..ST2 -> reading in the body frame (None when ST1.DRDY is clear).

    scale_uT : (3,) uT per LSB per chip axis (0.15 * ASA factor).
    """
    if not block[0] & ST1_DRDY:
        return None
    if block[7] & ST2_HOFL:
        return MagReading(None, overflow=True)
    x, y, z = struct.unpack_from("<3h", block, 1)
    sx, sy, sz = scale_uT
    return MagReading(mount_vec(mat_bs, (x * sx, y * sy, z * sz)))


class Ak8963:
    name = "ak8963"
    default_addr = 0x0C
    mat_bs = AK8963_MAT_BS

    def __init__(self) -> None:
        self.scale_uT = (LSB_UT_16BIT,) * 3
        self.asa = (128, 128, 128)

    def configure(self, tr: I2CTransport, cfg: MagConfig) -> ChipSettings:
        check_whoami(tr, REG["WIA"], 0x48, self.name)
        tr.write_u8(REG["CNTL2"], 0x01)  # soft reset
        tr.sleep_s(0.001)
        tr.write_u8(REG["CNTL1"], MODE_FUSE_ROM)
        tr.sleep_s(0.001)
        self.asa = tuple(tr.read_regs(REG["ASAX"], 3))
        self.scale_uT = tuple(LSB_UT_16BIT * asa_factor(a) for a in self.asa)
        tr.write_u8(REG["CNTL1"], MODE_POWER_DOWN)
        tr.sleep_s(0.0001)  # >= 100 us between mode changes (ak8975.c)
        mode, odr = pick_odr(MODES, cfg.odr_hz, "ak8963")
        tr.write_u8(REG["CNTL1"], CNTL1_16BIT | mode)
        return ChipSettings(chip=self.name, odr_hz=odr, mag_lsb_uT=LSB_UT_16BIT, mag_range_uT=RANGE_UT,
                            codes={"CNTL1": CNTL1_16BIT | mode, "ASAX": self.asa[0],
                                   "ASAY": self.asa[1], "ASAZ": self.asa[2]})

    def read(self, tr: I2CTransport) -> MagReading | None:
        return decode_ak8963(tr.read_regs(REG["ST1"], 8), self.scale_uT, self.mat_bs)
