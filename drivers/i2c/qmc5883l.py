"""QST QMC5883L magnetometer at 0x0D (ESPHome qmc5883l; devices.md 11).

Data X, Y, Z s16 LE at 0x00..0x05; STATUS 0x06 (DRDY b0, OVL b1, DOR b2); CONTROL_1 0x09 (MODE,
ODR 10/50/100/200 Hz, RNG +/-2 or +/-8 gauss, OSR); CONTROL_2 0x0A (SOFT_RST b7, ROL_PNT b6);
SET/RESET period 0x0B = 0x01; chip ID 0x0D = 0xFF (datasheet, unverified). 12000 / 3000 LSB/gauss.
Many boards sold as "HMC5883L" carry this chip. Axes: as the breakout's silkscreen (mag_mount
overrides).
"""

from __future__ import annotations

import struct

import numpy as np

from .base import IDENTITY, ChipSettings, mount_vec, MagConfig, MagReading, check_whoami, pick_odr, pick_range
from .transport import I2CTransport

__all__ = ["Qmc5883l", "decode_qmc5883l"]

REG = {"DATA": 0x00, "STATUS": 0x06, "CONTROL_1": 0x09, "CONTROL_2": 0x0A, "SET_RESET": 0x0B,
       "CHIP_ID": 0x0D}
ODR = {0: 10.0, 1: 50.0, 2: 100.0, 3: 200.0}
RANGE_UT = {0: 200.0, 1: 800.0}
LSB_PER_GAUSS = {0: 12000.0, 1: 3000.0}
OSR_512 = 0


def decode_qmc5883l(status: int, data: bytes, lsb_uT: float, mat_bs: np.ndarray = IDENTITY
                    ) -> MagReading | None:
    """Pure: STATUS byte + 6 data bytes -> body-frame reading; None without DRDY; OVL -> overflow."""
    if not status & 0x01:
        return None
    if status & 0x02:
        return MagReading(None, overflow=True)
    x, y, z = struct.unpack_from("<3h", data)
    return MagReading(mount_vec(mat_bs, (x * lsb_uT, y * lsb_uT, z * lsb_uT)))


class Qmc5883l:
    name = "qmc5883l"
    default_addr = 0x0D
    mat_bs = IDENTITY

    def __init__(self) -> None:
        self.lsb_uT = 100.0 / LSB_PER_GAUSS[0]

    def configure(self, tr: I2CTransport, cfg: MagConfig) -> ChipSettings:
        check_whoami(tr, REG["CHIP_ID"], 0xFF, self.name)
        tr.write_u8(REG["CONTROL_2"], 0x80)  # SOFT_RST
        tr.sleep_s(0.010)
        odr_code, odr = pick_odr(ODR, cfg.odr_hz, self.name)
        rng, rng_uT = pick_range(RANGE_UT, cfg.range_uT, self.name)
        ctrl1 = (OSR_512 << 6) | (rng << 4) | (odr_code << 2) | 0x01  # continuous
        tr.write_u8(REG["CONTROL_1"], ctrl1)
        tr.write_u8(REG["CONTROL_2"], 0x00)
        tr.write_u8(REG["SET_RESET"], 0x01)
        self.lsb_uT = 100.0 / LSB_PER_GAUSS[rng]
        return ChipSettings(chip=self.name, odr_hz=odr, mag_lsb_uT=self.lsb_uT, mag_range_uT=rng_uT,
                            codes={"CONTROL_1": ctrl1})

    def read(self, tr: I2CTransport) -> MagReading | None:
        status = tr.read_u8(REG["STATUS"])
        if not status & 0x01:
            return None
        return decode_qmc5883l(status, tr.read_regs(REG["DATA"], 6), self.lsb_uT, self.mat_bs)
