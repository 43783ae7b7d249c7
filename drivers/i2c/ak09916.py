"""AKM AK09916 magnetometer inside the ICM-20948, reached at 0x0C in bypass mode.

devices.md section 2 (Linux ak8975.c, Zephyr icm20948_ak09916.c, SparkFun): WIA1/WIA2 0x48/0x09;
ST1 0x10 (DRDY b0), HXL..HZH 0x11..0x16 s16 LE, ST2 0x18 (HOFL b3; reading it releases the data), so
every read is one 9-byte burst ST1..ST2. CNTL2 0x31 continuous modes 10/20/50/100 Hz, CNTL3 0x32 SRST.
0.15 uT/LSB, no ASA.

Axes: the AK09916 die sits rotated 180 deg about x relative to the ICM-20948 accel/gyro, so
mag = diag(+1, -1, -1) x IMU axes (an involution: the same matrix maps back). Sources, kept on purpose
against the alternatives seen in flight stacks:

* TDK ICM-20948 datasheet DS-000189, "Orientation of axes of sensitivity and polarity of rotation"
  (the magnetometer's X along the accel X, its Y and Z opposite) -- quoted from the figure, not re-read
  here (devices.md marks datasheet memory as unverified);
* InvenSense's own compass mounting matrix, as written into the DMP by SparkFun
  ``src/ICM_20948.cpp`` ``ICM_20948::initializeDMP``: CPASS_MTX_00 = +1, CPASS_MTX_11 = -1,
  CPASS_MTX_22 = -1, all others 0 ("Value taken from InvenSense Nucleo example");
* Zephyr ``drivers/sensor/tdk/icm20948/icm20948_ak09916.c`` (the same diag(1, -1, -1), "vendor
  driver compass mounting matrix").

PX4's ICM20948_AK09916 publishes a different mapping, and ArduPilot's ``AP_Compass_AK09916.cpp``
(``AP_Compass_AK09916::_update``) applies none itself and leaves it to each board's ``ROTATION_*``;
neither is used here. ``tests/test_i2c_axes.py`` rotates the device about each IMU axis and checks
that the field turns the opposite way about the same axis in the driver's output.
"""

from __future__ import annotations

import struct

import numpy as np

from .base import ChipSettings, mount_vec, MagConfig, MagReading, check_whoami, pick_odr
from .transport import I2CTransport

__all__ = ["Ak09916", "decode_ak09916", "AK09916_MAT_BS"]

REG = {"WIA1": 0x00, "WIA2": 0x01, "ST1": 0x10, "HXL": 0x11, "ST2": 0x18, "CNTL2": 0x31, "CNTL3": 0x32}
MODES = {0x02: 10.0, 0x04: 20.0, 0x06: 50.0, 0x08: 100.0}
LSB_UT = 0.15
AK09916_MAT_BS = np.diag([1.0, -1.0, -1.0])  # body (= ICM-20948 axes) <- chip; see the module docstring


def decode_ak09916(block: bytes, mat_bs: np.ndarray = AK09916_MAT_BS) -> MagReading | None:
    """Pure: the 9 bytes ST1..ST2 -> body-frame reading (None without DRDY; HOFL -> overflow)."""
    if not block[0] & 0x01:
        return None
    if block[8] & 0x08:
        return MagReading(None, overflow=True)
    x, y, z = struct.unpack_from("<3h", block, 1)
    return MagReading(mount_vec(mat_bs, (x * LSB_UT, y * LSB_UT, z * LSB_UT)))


class Ak09916:
    name = "ak09916"
    default_addr = 0x0C
    mat_bs = AK09916_MAT_BS

    def configure(self, tr: I2CTransport, cfg: MagConfig) -> ChipSettings:
        check_whoami(tr, REG["WIA2"], 0x09, self.name)
        tr.write_u8(REG["CNTL3"], 0x01)  # soft reset
        tr.sleep_s(0.001)
        mode, odr = pick_odr(MODES, cfg.odr_hz, self.name)
        tr.write_u8(REG["CNTL2"], 0x00)
        tr.sleep_s(0.0001)
        tr.write_u8(REG["CNTL2"], mode)
        return ChipSettings(chip=self.name, odr_hz=odr, mag_lsb_uT=LSB_UT, mag_range_uT=4912.0,
                            codes={"CNTL2": mode})

    def read(self, tr: I2CTransport) -> MagReading | None:
        return decode_ak09916(tr.read_regs(REG["ST1"], 9), self.mat_bs)
