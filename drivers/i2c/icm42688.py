"""TDK ICM-42688-P accel/gyro: 2048-byte FIFO of 16-byte packets (Linux inv_icm42600, Zephyr).

devices.md section 3. Packet (both sensors, default resolution): header (b6 accel, b5 gyro present,
b7 = FIFO empty), accel X,Y,Z s16 BE, gyro X,Y,Z s16 BE, temp s8 (T = raw/2.07 + 25), 16-bit timestamp.
A sample whose three axes read -32768 is invalid. Full scales are exact powers of two
(gyro 2000/2^k dps, accel 16/2^k g; LSB = 32768/FS, the kernel's 2^15 convention).
Init (kernel): DEVICE_CONFIG soft reset, 1 ms; ranges/ODR; FIFO stream mode with accel+gyro+temp;
PWR_MGMT0 = 0x0F (both low-noise); gyro start-up 60 ms. Overflow: INT_STATUS.FIFO_FULL or a count
within one packet of 2048 -> FIFO flush (SIGNAL_PATH_RESET.FIFO_FLUSH).
"""

from __future__ import annotations

import numpy as np

from .base import (DEG_TO_RAD, G0_M_S2, IDENTITY, ChipSettings, ImuBatch, ImuConfig, apply_mount,
                   check_whoami, pick_lpf, pick_odr, pick_range, read_fifo_burst)
from .transport import I2CTransport

__all__ = ["Icm42688", "decode_icm42688_fifo", "REG", "PACKET_DTYPE"]

REG = {"DEVICE_CONFIG": 0x11, "FIFO_CONFIG": 0x16, "TEMP_DATA1": 0x1D, "ACCEL_DATA_X1": 0x1F,
       "GYRO_DATA_X1": 0x25, "INT_STATUS": 0x2D, "FIFO_COUNTH": 0x2E, "FIFO_DATA": 0x30,
       "SIGNAL_PATH_RESET": 0x4B, "INTF_CONFIG0": 0x4C, "PWR_MGMT0": 0x4E, "GYRO_CONFIG0": 0x4F,
       "ACCEL_CONFIG0": 0x50, "GYRO_ACCEL_CONFIG0": 0x52, "FIFO_CONFIG1": 0x5F, "WHO_AM_I": 0x75,
       "REG_BANK_SEL": 0x76}
INT_FIFO_FULL, INT_RESET_DONE = 0x02, 0x10
ODR = {1: 32000.0, 2: 16000.0, 3: 8000.0, 4: 4000.0, 5: 2000.0, 6: 1000.0, 7: 200.0, 8: 100.0,
       9: 50.0, 10: 25.0, 11: 12.5, 15: 500.0}
GYRO_FS = {k: 2000.0 / 2 ** k for k in range(8)}
ACCEL_FS = {k: 16.0 / 2 ** k for k in range(4)}
UI_FILT_DIV = {0: 2.0, 1: 4.0, 2: 5.0, 3: 8.0, 4: 10.0, 5: 16.0, 6: 20.0, 7: 40.0}
FIFO_SIZE = 2048
PACKET_BYTES = 16
PACKET_DTYPE = np.dtype([("header", "u1"), ("accel", ">i2", (3,)), ("gyro", ">i2", (3,)),
                         ("temp", "i1"), ("timestamp", ">u2")])
assert PACKET_DTYPE.itemsize == PACKET_BYTES


def filter_bw_hz(code: int, odr_hz: float) -> float:
    """UI filter bandwidth: code 0 = ODR/2, codes 1..7 = max(400 Hz, ODR)/div."""
    return odr_hz / 2 if code == 0 else max(400.0, odr_hz) / UI_FILT_DIV[code]


def decode_icm42688_fifo(buf: bytes, gyro_lsb_rad_s: float, accel_lsb_m_s2: float,
                         mat_bs: np.ndarray = IDENTITY) -> ImuBatch:
    """Pure: 16-byte packets -> SI batch, body frame; empty/partial/invalid packets are counted."""
    n = len(buf) // PACKET_BYTES
    p = np.frombuffer(buf, dtype=PACKET_DTYPE, count=n)
    h = p["header"]
    ok = ((h & 0x80) == 0) & ((h & 0x60) == 0x60)
    ok &= ~np.all(p["accel"] == -32768, axis=1) & ~np.all(p["gyro"] == -32768, axis=1)
    good = p[ok]
    return ImuBatch(apply_mount(good["gyro"], gyro_lsb_rad_s, mat_bs),
                    apply_mount(good["accel"], accel_lsb_m_s2, mat_bs),
                    good["temp"].astype(np.float64) / 2.07 + 25.0, invalid=int(n - ok.sum()))


class Icm42688:
    name = "icm42688"
    default_addr = 0x68
    alt_addrs = (0x69,)
    fifo_size = FIFO_SIZE
    frame_bytes = PACKET_BYTES
    mat_bs = IDENTITY
    max_burst_packets = 64

    def __init__(self) -> None:
        self.settings: ChipSettings | None = None

    def configure(self, tr: I2CTransport, cfg: ImuConfig) -> ChipSettings:
        tr.write_u8(REG["REG_BANK_SEL"], 0)
        check_whoami(tr, REG["WHO_AM_I"], 0x47, self.name)
        tr.write_u8(REG["DEVICE_CONFIG"], 0x01)  # SOFT_RESET_CONFIG
        tr.sleep_s(0.001)
        tr.read_u8(REG["INT_STATUS"])  # RESET_DONE, clears on read
        odr_code, odr = pick_odr({k: v for k, v in ODR.items() if v <= 8000.0}, cfg.odr_hz, self.name)
        fs, gyro_range = pick_range(GYRO_FS, cfg.gyro_range_dps, "gyro")
        afs, accel_range = pick_range(ACCEL_FS, cfg.accel_range_g, "accel")
        bw_code, bw = pick_lpf({c: filter_bw_hz(c, odr) for c in UI_FILT_DIV}, cfg.lpf_hz, odr)
        tr.write_u8(REG["GYRO_CONFIG0"], (fs << 5) | odr_code)
        tr.write_u8(REG["ACCEL_CONFIG0"], (afs << 5) | odr_code)
        tr.write_u8(REG["GYRO_ACCEL_CONFIG0"], (bw_code << 4) | bw_code)
        tr.write_u8(REG["INTF_CONFIG0"], 0x30)  # FIFO count and sensor data big-endian, count in bytes
        tr.write_u8(REG["FIFO_CONFIG1"], 0x07)  # TEMP | GYRO | ACCEL packets (16 bytes)
        tr.write_u8(REG["FIFO_CONFIG"], 0x40)  # stream-to-FIFO
        tr.write_u8(REG["PWR_MGMT0"], 0x0F)  # gyro and accel low-noise
        tr.sleep_s(0.060)  # gyro start-up (kernel GYRO_STARTUP_TIME_MS)
        self.flush(tr)
        self.settings = ChipSettings(
            chip=self.name, odr_hz=odr, gyro_range_dps=gyro_range, accel_range_g=accel_range, lpf_hz=bw,
            gyro_lsb_rad_s=gyro_range / 32768.0 * DEG_TO_RAD, accel_lsb_m_s2=accel_range / 32768.0 * G0_M_S2,
            temp_lsb_C=1 / 2.07, codes={"GYRO_FS_SEL": fs, "ACCEL_FS_SEL": afs, "ODR": odr_code,
                                        "UI_FILT_BW": bw_code})
        return self.settings

    def flush(self, tr: I2CTransport) -> None:
        tr.write_u8(REG["SIGNAL_PATH_RESET"], 0x02)  # FIFO_FLUSH
        tr.read_u8(REG["INT_STATUS"])

    def enable_bypass(self, tr: I2CTransport) -> None:  # no auxiliary magnetometer in this package
        return None

    def read_fifo(self, tr: I2CTransport) -> tuple[ImuBatch, bool]:
        s = self.settings
        assert s is not None, "configure() first"
        status = tr.read_u8(REG["INT_STATUS"])
        count = int.from_bytes(tr.read_regs(REG["FIFO_COUNTH"], 2), "big")
        if status & INT_FIFO_FULL or count > FIFO_SIZE - PACKET_BYTES:
            self.flush(tr)
            return ImuBatch.empty(), True
        data = read_fifo_burst(tr, REG["FIFO_DATA"], count // PACKET_BYTES, PACKET_BYTES, self.max_burst_packets)
        if not data:
            return ImuBatch.empty(), False
        return decode_icm42688_fifo(data, s.gyro_lsb_rad_s, s.accel_lsb_m_s2, self.mat_bs), False
