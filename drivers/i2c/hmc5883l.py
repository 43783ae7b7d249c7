"""Honeywell HMC5883L magnetometer at 0x1E (ESPHome hmc5883l; Honeywell datasheet; devices.md 11).

CRA 0x00 (averaging, data rate 0.75..75 Hz), CRB 0x01 (gain GN 7:5), MODE 0x02 (0 = continuous),
data 0x03..0x08 in the order **X, Z, Y**, s16 **BE**; STATUS 0x09 RDY b0; ID 0x0A..0x0C = "H43".
Gains 1370/1090/820/660/440/390/330/230 LSB/gauss; a channel reading -4096 has overflowed.
Axes: as the breakout's silkscreen (mag_mount overrides).
"""

from __future__ import annotations

import struct

import numpy as np

from ..errors import DeviceError
from .base import IDENTITY, ChipSettings, mount_vec, MagConfig, MagReading, check_whoami, pick_odr, pick_range
from .transport import I2CTransport

__all__ = ["Hmc5883l", "decode_hmc5883l"]

REG = {"CRA": 0x00, "CRB": 0x01, "MODE": 0x02, "DATA": 0x03, "STATUS": 0x09, "ID_A": 0x0A}
ODR = {0: 0.75, 1: 1.5, 2: 3.0, 3: 7.5, 4: 15.0, 5: 30.0, 6: 75.0}
LSB_PER_GAUSS = {0: 1370.0, 1: 1090.0, 2: 820.0, 3: 660.0, 4: 440.0, 5: 390.0, 6: 330.0, 7: 230.0}
RANGE_UT = {0: 88.0, 1: 130.0, 2: 190.0, 3: 250.0, 4: 400.0, 5: 470.0, 6: 560.0, 7: 810.0}
OVERFLOW = -4096


def decode_hmc5883l(data: bytes, lsb_uT: float, mat_bs: np.ndarray = IDENTITY) -> MagReading:
    """Pure: 6 bytes X, Z, Y (s16 BE) -> body-frame reading; -4096 in any channel -> overflow."""
    x, z, y = struct.unpack_from(">3h", data)
    if OVERFLOW in (x, y, z):
        return MagReading(None, overflow=True)
    return MagReading(mount_vec(mat_bs, (x * lsb_uT, y * lsb_uT, z * lsb_uT)))


class Hmc5883l:
    name = "hmc5883l"
    default_addr = 0x1E
    mat_bs = IDENTITY

    def __init__(self) -> None:
        self.lsb_uT = 100.0 / LSB_PER_GAUSS[1]

    def configure(self, tr: I2CTransport, cfg: MagConfig) -> ChipSettings:
        ident = tr.read_regs(REG["ID_A"], 3)
        check_whoami(tr, REG["ID_A"], 0x48, self.name, value=ident[0])
        if ident != b"H43":
            raise DeviceError(f"{tr.label}: identification {ident!r}, expected b'H43' (hmc5883l): "
                              "check wiring/address")
        odr_code, odr = pick_odr(ODR, cfg.odr_hz, self.name)
        gn, rng_uT = pick_range(RANGE_UT, cfg.range_uT, self.name)
        tr.write_u8(REG["CRA"], odr_code << 2)  # 1 sample averaged, normal measurement
        tr.write_u8(REG["CRB"], gn << 5)
        tr.write_u8(REG["MODE"], 0x00)  # continuous
        tr.sleep_s(0.006)
        self.lsb_uT = 100.0 / LSB_PER_GAUSS[gn]
        return ChipSettings(chip=self.name, odr_hz=odr, mag_lsb_uT=self.lsb_uT, mag_range_uT=rng_uT,
                            codes={"CRA": odr_code << 2, "CRB": gn << 5})

    def read(self, tr: I2CTransport) -> MagReading | None:
        if not tr.read_u8(REG["STATUS"]) & 0x01:
            return None
        return decode_hmc5883l(tr.read_regs(REG["DATA"], 6), self.lsb_uT, self.mat_bs)
