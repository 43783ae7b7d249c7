"""ST LSM6DSOX accel/gyro with its tagged FIFO (ST lsm6dsox-pid, Linux st_lsm6dsx; devices.md 4).

WHO_AM_I 0x0F = 0x6C. Init: CTRL3_C SW_RESET and wait for the bit to self-clear, BDU + IF_INC,
CTRL9_XL I3C_disable, CTRL1_XL / CTRL2_G with ODR and full-scale codes (note the accel FS code order
00 = 2 g, 01 = 16 g, 10 = 4 g, 11 = 8 g). FIFO: batch data rates in FIFO_CTRL3, temperature batched at
52 Hz, continuous mode (FIFO_CTRL4 = 6). Each FIFO word is 7 bytes read from 0x78: tag byte
(TAG_SENSOR bits 7:3: 0x01 gyro, 0x02 accel, 0x03 temperature; TAG_CNT bits 2:1 = time slot), then
X, Y, Z s16 LE; one burst from 0x78 reads consecutive words (the address wraps 0x7E -> 0x78), as the
kernel does. Gyro and accel words of one slot are paired by TAG_CNT. The tag parity bit is not
checked. FIFO_STATUS2.FIFO_OVR_IA -> overflow: bypass mode (clears the FIFO), then continuous again.
"""

from __future__ import annotations

import numpy as np

from .base import (DEG_TO_RAD, G0_M_S2, IDENTITY, ChipSettings, ImuBatch, ImuConfig, apply_mount,
                   check_whoami, pick_lpf, pick_odr, pick_range, read_fifo_burst)
from .transport import I2CTransport

__all__ = ["Lsm6dsox", "decode_lsm6dsox_fifo", "REG"]

REG = {"FIFO_CTRL1": 0x07, "FIFO_CTRL3": 0x09, "FIFO_CTRL4": 0x0A, "WHO_AM_I": 0x0F,
       "CTRL1_XL": 0x10, "CTRL2_G": 0x11, "CTRL3_C": 0x12, "CTRL8_XL": 0x17, "CTRL9_XL": 0x18,
       "STATUS_REG": 0x1E, "OUT_TEMP_L": 0x20, "FIFO_STATUS1": 0x3A, "FIFO_DATA_OUT_TAG": 0x78}
ODR = {1: 12.5, 2: 26.0, 3: 52.0, 4: 104.0, 5: 208.0, 6: 416.0, 7: 833.0, 8: 1660.0, 9: 3330.0,
       10: 6660.0}
ACCEL_FS = {0: 2.0, 2: 4.0, 3: 8.0, 1: 16.0}  # FS_XL code -> g
ACCEL_MG_PER_LSB = {2.0: 0.061, 4.0: 0.122, 8.0: 0.244, 16.0: 0.488}
GYRO_FS = {0: 250.0, 1: 500.0, 2: 1000.0, 3: 2000.0, 4: 125.0}  # FS_G code (4 = FS_125 bit)
GYRO_MDPS_PER_LSB = {125.0: 4.375, 250.0: 8.75, 500.0: 17.5, 1000.0: 35.0, 2000.0: 70.0}
# LPF2_XL bandwidth as ODR divisor per CTRL8_XL.HPCF_XL (datasheet table, unverified); -1 = LPF2 off
ACCEL_LPF2_DIV = {-1: 2.0, 0: 4.0, 1: 10.0, 2: 20.0, 3: 45.0, 4: 100.0, 5: 200.0, 6: 400.0, 7: 800.0}
TAG_GYRO, TAG_ACCEL, TAG_TEMP = 0x01, 0x02, 0x03
KNOWN_TAGS = (0x01, 0x02, 0x03, 0x04, 0x05)  # gyro, accel, temperature, timestamp, config change
WORD_BYTES = 7
FIFO_WORDS = 512
STATUS2_OVR = 0x40


def decode_lsm6dsox_fifo(buf: bytes, gyro_lsb_rad_s: float, accel_lsb_m_s2: float,
                         mat_bs: np.ndarray = IDENTITY, last_temp_C: float = np.nan) -> ImuBatch:
    """Pure: 7-byte tagged words -> SI batch (one sample per slot holding both gyro and accel).

    Temperature words set the temperature of the samples that follow them (``last_temp_C`` before the
    first one). Unknown tags and unpaired words are counted in ``invalid``.
    """
    n = len(buf) // WORD_BYTES
    w = np.frombuffer(buf, dtype=np.uint8, count=n * WORD_BYTES).reshape(n, WORD_BYTES)
    tag = w[:, 0] >> 3
    cnt = (w[:, 0] >> 1) & 0x03
    data = np.ascontiguousarray(w[:, 1:]).view("<i2").reshape(n, 3)
    gi = np.flatnonzero(tag == TAG_GYRO)
    ai = np.flatnonzero(tag == TAG_ACCEL)
    unknown = int(np.count_nonzero(~np.isin(tag, KNOWN_TAGS)))
    # temperature in force at every word: forward-fill the temperature words
    is_t = tag == TAG_TEMP
    idx = np.where(is_t, np.arange(n), -1)
    np.maximum.accumulate(idx, out=idx)
    temp_word = np.where(idx >= 0, data[np.maximum(idx, 0), 0] / 256.0 + 25.0, last_temp_C)
    if len(gi) == len(ai) and np.array_equal(cnt[gi], cnt[ai]):
        pairs_g, pairs_a = gi, ai
        unpaired = 0
    else:  # slow path: pair by time slot in stream order
        pending: dict[int, dict[int, int]] = {}
        pg, pa = [], []
        for k in np.flatnonzero((tag == TAG_GYRO) | (tag == TAG_ACCEL)).tolist():
            slot = pending.setdefault(int(cnt[k]), {})
            slot[int(tag[k])] = k
            if TAG_GYRO in slot and TAG_ACCEL in slot:
                pg.append(slot[TAG_GYRO])
                pa.append(slot[TAG_ACCEL])
                del pending[int(cnt[k])]
        pairs_g, pairs_a = np.array(pg, dtype=int), np.array(pa, dtype=int)
        unpaired = len(gi) + len(ai) - 2 * len(pg)
    order = np.argsort(np.maximum(pairs_g, pairs_a), kind="stable")
    pairs_g, pairs_a = pairs_g[order], pairs_a[order]
    last = np.maximum(pairs_g, pairs_a)
    return ImuBatch(apply_mount(data[pairs_g], gyro_lsb_rad_s, mat_bs),
                    apply_mount(data[pairs_a], accel_lsb_m_s2, mat_bs),
                    temp_word[last] if len(last) else np.zeros(0), invalid=unknown + unpaired,
                    temp_after_C=float(temp_word[-1]) if n else last_temp_C)


class Lsm6dsox:
    name = "lsm6dsox"
    default_addr = 0x6A
    alt_addrs = (0x6B,)
    fifo_size = FIFO_WORDS * WORD_BYTES
    frame_bytes = 2 * WORD_BYTES
    mat_bs = IDENTITY
    max_burst_words = 72

    def __init__(self) -> None:
        self.settings: ChipSettings | None = None
        self.last_temp_C = float("nan")

    def configure(self, tr: I2CTransport, cfg: ImuConfig) -> ChipSettings:
        check_whoami(tr, REG["WHO_AM_I"], 0x6C, self.name)
        tr.write_u8(REG["CTRL3_C"], 0x01)  # SW_RESET
        for _ in range(50):  # the bit self-clears when the reset is done (Adafruit polls it)
            tr.sleep_s(0.001)
            if not tr.read_u8(REG["CTRL3_C"]) & 0x01:
                break
        tr.write_u8(REG["CTRL3_C"], 0x44)  # BDU | IF_INC
        tr.update_bits(REG["CTRL9_XL"], 0x02, 0x02)  # I3C_disable
        odr_code, odr = pick_odr(ODR, cfg.odr_hz, self.name)
        fs_g, gyro_range = pick_range(GYRO_FS, cfg.gyro_range_dps, "gyro")
        fs_xl, accel_range = pick_range(ACCEL_FS, cfg.accel_range_g, "accel")
        lpf_code, bw = pick_lpf({c: odr / d for c, d in ACCEL_LPF2_DIV.items()}, cfg.lpf_hz, odr)
        g_bits = 0x02 if fs_g == 4 else fs_g << 2
        tr.write_u8(REG["CTRL8_XL"], 0 if lpf_code < 0 else lpf_code << 5)
        tr.write_u8(REG["CTRL1_XL"], (odr_code << 4) | (fs_xl << 2) | (0x02 if lpf_code >= 0 else 0))
        tr.write_u8(REG["CTRL2_G"], (odr_code << 4) | g_bits)
        tr.write_u8(REG["FIFO_CTRL3"], (odr_code << 4) | odr_code)  # BDR_GY | BDR_XL
        tr.sleep_s(0.070)  # gyro turn-on
        self.reset_fifo(tr)
        self.settings = ChipSettings(
            chip=self.name, odr_hz=odr, gyro_range_dps=gyro_range, accel_range_g=accel_range, lpf_hz=bw,
            gyro_lsb_rad_s=GYRO_MDPS_PER_LSB[gyro_range] * 1e-3 * DEG_TO_RAD,
            accel_lsb_m_s2=ACCEL_MG_PER_LSB[accel_range] * 1e-3 * G0_M_S2, temp_lsb_C=1 / 256.0,
            codes={"ODR": odr_code, "FS_G": fs_g, "FS_XL": fs_xl, "HPCF_XL": lpf_code})
        return self.settings

    def reset_fifo(self, tr: I2CTransport) -> None:
        tr.write_u8(REG["FIFO_CTRL4"], 0x00)  # bypass: empties the FIFO, clears the flags
        tr.write_u8(REG["FIFO_CTRL4"], (0x03 << 4) | 0x06)  # temperature at 52 Hz, continuous mode

    def enable_bypass(self, tr: I2CTransport) -> None:  # LIS3MDL is a separate chip on the bus
        return None

    def read_fifo(self, tr: I2CTransport) -> tuple[ImuBatch, bool]:
        s = self.settings
        assert s is not None, "configure() first"
        st1, st2 = tr.read_regs(REG["FIFO_STATUS1"], 2)
        words = st1 | ((st2 & 0x03) << 8)
        if st2 & STATUS2_OVR or words >= FIFO_WORDS:
            self.reset_fifo(tr)
            return ImuBatch.empty(), True
        data = read_fifo_burst(tr, REG["FIFO_DATA_OUT_TAG"], words, WORD_BYTES, self.max_burst_words)
        if not data:
            return ImuBatch.empty(), False
        batch = decode_lsm6dsox_fifo(data, s.gyro_lsb_rad_s, s.accel_lsb_m_s2, self.mat_bs,
                                     self.last_temp_C)
        self.last_temp_C = batch.temp_after_C
        return batch, False
