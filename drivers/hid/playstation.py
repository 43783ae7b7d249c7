"""Sony DualShock 4 and DualSense over USB and Bluetooth: report layouts, factory calibration, pure
decoders.

Sources (devices.md 13.2/13.3): Linux drivers/hid/hid-playstation.c, hid-sony.c, SDL
SDL_hidapi_ps4.c / _ps5.c.

Bluetooth (hid-playstation.c dualshock4_parse_report / dualsense_parse_report, SDL
HIDAPI_DriverPS4_IsPacketValid / VerifyCRC): DS4 full report 0x11 (78 bytes) has its common block at
byte 3 (two bytes more header than USB 0x01), the DualSense 0x31 (78 bytes) at byte 2 (one byte more:
not "likewise"). Both end in a CRC-32 (zlib) of the seed byte 0xA1 (PS_INPUT_CRC32_SEED, the HIDP
header) followed by the report without its last 4 bytes, stored LE; a report that fails it is
counted in ``crc_errors`` and dropped (the kernel returns -EILSEQ; SDL tolerates one while it has not
seen 3 good ones). Calibration over Bluetooth is feature 0x05 (41 bytes) with a CRC-32 seeded 0xA3
(PS_FEATURE_CRC32_SEED, ps_get_report). Until a calibration feature report is read the pads send the
short 0x01 report (10 bytes, no IMU), which is ignored.

Body frame ``b`` of both pads (the raw sensor axes; SDL applies no remap for them): x to the pad's
right, y out of the top face (the buttons side: a pad lying flat on a table reads accel
``(0, +9.81, 0)``), z towards the holder (from the light bar to the grips). Right-handed; rates are
positive counter-clockwise about each axis. No magnetometer.

Gyro output is *raw*: the factory calibration sets the scale (deg/s per LSB from the speed and
plus/minus points, as the kernel does) but the factory bias is not subtracted unless asked, because
the gyro bias is what gyrocal estimates; the factory bias is kept in ``DeviceInfo.extra``.
"""

from __future__ import annotations

import math
import struct
import zlib
from dataclasses import dataclass

from ..sample import ImuSample
from ..source import LinkStats
from .timestamps import CounterUnwrapper

__all__ = [
    "PsModel", "DS4", "DUALSENSE", "PsCalibration", "parse_ps_calibration", "default_ps_calibration",
    "PsReportDecoder", "ps_crc32", "check_ps_crc", "calibration_is_blank", "DS4_DONGLE_PID",
    "ds4_calibration_order",
    "PS_INPUT_CRC32_SEED", "PS_OUTPUT_CRC32_SEED", "PS_FEATURE_CRC32_SEED", "BT_REPORT_LEN",
    "BT_CALIBRATION_REPORT_ID", "BT_CALIBRATION_REPORT_LEN",
]

G0_M_S2 = 9.80665
DEG_TO_RAD = math.pi / 180.0

# Nominal scales without calibration (SDL defaults; kernel DS4_ACC_RES_PER_G 8192).
GYRO_LSB_PER_DPS = 16.0
ACCEL_LSB_PER_G = 8192.0

# CRC-32 seeds (hid-playstation.c PS_*_CRC32_SEED: the HIDP transaction header byte).
PS_INPUT_CRC32_SEED, PS_OUTPUT_CRC32_SEED, PS_FEATURE_CRC32_SEED = 0xA1, 0xA2, 0xA3
BT_REPORT_LEN = 78  # DS4_INPUT_REPORT_BT_SIZE / DS_INPUT_REPORT_BT_SIZE
BT_CALIBRATION_REPORT_ID, BT_CALIBRATION_REPORT_LEN = 0x05, 41  # DS4_FEATURE_REPORT_CALIBRATION_BT(_SIZE)
DS4_DONGLE_PID = 0x0BA0


def ps_crc32(seed: int, data: bytes) -> int:
    """CRC-32 (zlib) of ``seed`` followed by ``data`` (hid-playstation.c ps_check_crc32)."""
    return zlib.crc32(data, zlib.crc32(bytes([seed])))


def check_ps_crc(seed: int, buf: bytes) -> bool:
    """The last 4 bytes of ``buf`` (LE) are the CRC of the seed and the bytes before them."""
    if len(buf) < 5:
        return False
    return ps_crc32(seed, buf[:-4]) == int.from_bytes(buf[-4:], "little")


def calibration_is_blank(buf: bytes) -> bool:
    """All calibration words zero: SDL HIDAPI_DriverPS4_LoadOfficialCalibrationData ("In some
    cases this report returns all zeros. Usually immediately after connection with the PS4
    Dongle") retries such a read up to 5 times."""
    return len(buf) < 35 or not any(buf[1:35])


@dataclass(frozen=True, slots=True)
class PsModel:
    name: str
    input_report_id: int
    input_report_len: int
    imu_offset: int
    """Buffer offset of the first IMU field of the fixed layout (ID at [0])."""
    imu_struct: struct.Struct
    timestamp_first: bool
    """Field order of ``imu_struct``: timestamp, gyro xyz, accel xyz (DS4) or gyro, accel, ts."""
    timestamp_modulus: int
    timestamp_tick_s: float
    report_period_s: float
    calibration_report_id: int
    calibration_report_len: int
    bt_input_report_id: int
    bt_extra_header: int
    """Bytes between the report ID and the common block on Bluetooth (DS4 2, DualSense 1)."""


DS4 = PsModel(
    name="ds4", input_report_id=0x01, input_report_len=64,
    # USB: sensor_timestamp [10..11] u16 LE, temperature [12], gyro [13..18], accel [19..24].
    imu_offset=10, imu_struct=struct.Struct("<Hx6h"), timestamp_first=True,
    timestamp_modulus=1 << 16, timestamp_tick_s=16.0 / 3.0 * 1e-6,  # 5.33 us units (SDL)
    report_period_s=0.004,  # USB: fixed 4 ms (devices.md 13.2)
    calibration_report_id=0x02, calibration_report_len=37,
    bt_input_report_id=0x11, bt_extra_header=2,  # hid-playstation.c struct dualshock4_input_report_bt
)

DUALSENSE = PsModel(
    name="dualsense", input_report_id=0x01, input_report_len=64,
    # USB: gyro [16..21], accel [22..27], sensor_timestamp [28..31] u32 LE.
    imu_offset=16, imu_struct=struct.Struct("<6hI"), timestamp_first=False,
    timestamp_modulus=1 << 32, timestamp_tick_s=1.0 / 3.0 * 1e-6,  # 0.33 us units (kernel /3)
    report_period_s=0.004,  # assumed 250 Hz (devices.md 13.3: not verified); only seeds gap detection
    calibration_report_id=0x05, calibration_report_len=41,
    bt_input_report_id=0x31, bt_extra_header=1,  # dualsense_parse_report: &data[2] on BT, &data[1] on USB
)


@dataclass(frozen=True, slots=True)
class PsCalibration:
    """Per-axis conversion (x, y, z in the pad's frame)."""

    gyro_dps_per_lsb: tuple[float, float, float]
    gyro_bias_lsb: tuple[int, int, int]
    """Factory gyro bias (pitch, yaw, roll = x, y, z), used only in the scale's denominator."""
    accel_g_per_lsb: tuple[float, float, float]
    accel_bias_lsb: tuple[float, float, float]
    source: str
    """``factory`` or ``default (reason)``."""


def default_ps_calibration(reason: str) -> PsCalibration:
    return PsCalibration((1.0 / GYRO_LSB_PER_DPS,) * 3, (0, 0, 0), (1.0 / ACCEL_LSB_PER_G,) * 3,
                         (0.0, 0.0, 0.0), f"default ({reason})")


_CAL = struct.Struct("<17h")


def ds4_calibration_order(product_id: int, bluetooth: bool) -> str:
    """Gyro plus/minus field order of a DS4 calibration report.

    The USB wireless adapter (054C:0BA0) is a USB device that relays a Bluetooth pad; the
    references disagree on it. Bluetooth order, by the evidence: hid-sony.c, since Sony's
    Roderick Colenbrander's patch "HID: sony: Treat the ds4 dongle as a separate device" (2017:
    "handling of calibration data differs as the dongle behaves like Bluetooth"), reads it in the
    "BT + Dongle" branch of dualshock4_get_calibration_data; SDL SDL_hidapi_ps4.c
    HIDAPI_DriverPS4_LoadOfficialCalibrationData uses Bluetooth order for ``is_bluetooth ||
    is_dongle``. hid-playstation.c dualshock4_get_calibration_data picks the order by
    ``hdev->bus == BUS_USB`` and so reads the adapter in USB order, but its other branch is still
    commented "BT + Dongle", which is how it was meant. Verify on an adapter.
    """
    return "bt" if bluetooth or product_id == DS4_DONGLE_PID else "usb"


def parse_ps_calibration(buf: bytes, *, order: str = "usb") -> PsCalibration:
    """Factory calibration from the feature report (DS4 USB 0x02, DualSense 0x05; ID at [0]).

    ``order="usb"``: plus/minus interleaved per axis (DS4 over USB, DualSense); ``"bt"``: all plus
    then all minus (DS4 over Bluetooth, and the 054C:0BA0 USB wireless adapter: see
    :func:`ds4_calibration_order`). Math as hid-playstation.c / SDL; a calibration with a
    zero denominator, ``|bias| > 1024`` or a scale more than 50 % off nominal is rejected (SDL's
    checks) and the nominal scales are used instead (``source`` says why).
    """
    if len(buf) < 35:
        return default_ps_calibration(f"calibration report is {len(buf)} bytes, expected >= 35")
    v = _CAL.unpack_from(buf, 1)
    bias = v[0:3]
    if order == "usb":
        plus, minus = (v[3], v[5], v[7]), (v[4], v[6], v[8])
    elif order == "bt":
        plus, minus = v[3:6], v[6:9]
    else:
        raise ValueError(f"order must be 'usb' or 'bt', not {order!r}")
    speed_2x = v[9] + v[10]
    acc_plus, acc_minus = (v[11], v[13], v[15]), (v[12], v[14], v[16])

    gyro = []
    for k in range(3):
        denom = abs(plus[k] - bias[k]) + abs(minus[k] - bias[k])
        if denom == 0 or abs(bias[k]) > 1024:
            return default_ps_calibration(f"gyro axis {k}: bias {bias[k]}, denominator {denom}")
        scale = speed_2x / denom
        if abs(scale * GYRO_LSB_PER_DPS - 1.0) > 0.5:
            return default_ps_calibration(f"gyro axis {k}: scale {scale:.5f} deg/s/LSB")
        gyro.append(scale)
    acc_scale, acc_bias = [], []
    for k in range(3):
        rng = acc_plus[k] - acc_minus[k]
        if rng == 0:
            return default_ps_calibration(f"accel axis {k}: zero range")
        scale = 2.0 / rng
        if abs(scale * ACCEL_LSB_PER_G - 1.0) > 0.5:
            return default_ps_calibration(f"accel axis {k}: scale {scale:.3e} g/LSB")
        acc_scale.append(scale)
        acc_bias.append(acc_plus[k] - rng / 2.0)
    return PsCalibration(tuple(gyro), tuple(bias), tuple(acc_scale), tuple(acc_bias), "factory")


DS4_STATUS1_DONGLE_STATE = 0x04  # hid-playstation.c; raw byte 31 of the USB report (ID at [0])


class PsReportDecoder:
    """Pure decoder of one input report (USB 0x01, or Bluetooth 0x11 / 0x31) into one
    :class:`ImuSample`.

    Counts in ``stats``: wrong ID or short report -> ``framing_errors``; a Bluetooth report whose
    CRC-32 fails -> ``crc_errors`` and dropped; a repeated sensor timestamp (duplicated report) ->
    ``framing_errors`` and dropped; a timestamp gap of k report periods -> ``dropped_samples +=
    k - 1`` and ``dropped_before`` on the next sample. Bluetooth short 0x01 reports (no IMU) are
    ignored. ``dongle=True`` (054C:0BA0): a report with byte 31 bit 2 set says no pad is connected
    (hid-sony.c sony_raw_event / SDL HIDAPI_DriverPS4_IsPacketValid: "bit[2] of byte 31 indicates if
    a DS4 is actually connected (indicated by '0')"); it gives no sample and is counted in
    ``no_pad_reports``. When a pad connects (again), ``needs_calibration`` is set and reports are
    held back until :meth:`set_calibration` (hid-playstation.c keeps the dongle in
    DONGLE_CALIBRATING until dualshock4_dongle_calibration_work has read it), and the timestamp
    restarts (a new pad has its own counter).
    """

    def __init__(self, model: PsModel, calibration: PsCalibration, stats: LinkStats, *,
                 subtract_factory_bias: bool = False, bluetooth: bool = False, dongle: bool = False) -> None:
        self.model = model
        self.stats = stats
        self.bluetooth = bluetooth
        self.dongle = dongle
        self.subtract_factory_bias = subtract_factory_bias
        self._unwrap = CounterUnwrapper(model.timestamp_modulus, model.timestamp_tick_s)
        self._period_ticks = model.report_period_s / model.timestamp_tick_s
        if bluetooth:
            self._report_id, self._report_len = model.bt_input_report_id, BT_REPORT_LEN
            self._imu_offset = model.imu_offset + model.bt_extra_header
        else:
            self._report_id, self._report_len = model.input_report_id, model.input_report_len
            self._imu_offset = model.imu_offset
        self._seq = 0
        self._t_offset_s = 0.0  # keeps time increasing across a dongle reconnect
        self._t_last_s: float | None = None
        self.pad_connected: bool | None = None
        self.needs_calibration = False
        self.no_pad_reports = 0
        self.set_calibration(calibration)

    def set_calibration(self, calibration: PsCalibration) -> None:
        self.calibration = c = calibration
        self._kg = tuple(s * DEG_TO_RAD for s in c.gyro_dps_per_lsb)
        self._bg = c.gyro_bias_lsb if self.subtract_factory_bias else (0, 0, 0)
        self._ka = tuple(s * G0_M_S2 for s in c.accel_g_per_lsb)
        self._ba = c.accel_bias_lsb
        self.needs_calibration = False

    def decode(self, buf: bytes, host_s: float) -> ImuSample | None:
        m = self.model
        if self.bluetooth and buf and buf[0] == 0x01 and len(buf) < m.input_report_len:
            return None  # short BT report before the pad switched to full reports: no IMU
        if len(buf) < self._report_len or buf[0] != self._report_id:
            self.stats.framing_errors += 1
            return None
        if self.bluetooth and not check_ps_crc(PS_INPUT_CRC32_SEED, bytes(buf[:BT_REPORT_LEN])):
            self.stats.crc_errors += 1
            return None
        if self.dongle:
            connected = not buf[31] & DS4_STATUS1_DONGLE_STATE
            if not connected:
                self.no_pad_reports += 1
                if self.pad_connected:
                    self._unwrap.reset()
                self.pad_connected = False
                return None
            if self.pad_connected is False:
                self.needs_calibration = True  # a pad was (re)paired: its calibration first
            self.pad_connected = True
            if self.needs_calibration:
                return None
        v = m.imu_struct.unpack_from(buf, self._imu_offset)
        if m.timestamp_first:
            ts, gx, gy, gz, ax, ay, az = v
        else:
            gx, gy, gz, ax, ay, az, ts = v
        first = self._unwrap._ticks is None
        t_s, delta = self._unwrap.update(ts, host_s)
        dropped = 0
        if not first:
            if delta == 0:
                self.stats.framing_errors += 1
                return None
            periods = delta / self._period_ticks
            if 0.5 < periods < 1.5:  # learn the real report period (kernel does the same)
                self._period_ticks += 0.01 * (delta - self._period_ticks)
            dropped = max(0, round(periods) - 1)
            self.stats.dropped_samples += dropped
        elif self._t_last_s is not None:
            # first report of a pad connected after another one: continue after the last sample
            self._t_offset_s = self._t_last_s + self.model.report_period_s - t_s
        t_s += self._t_offset_s
        self._t_last_s = t_s
        self.stats.frames_ok += 1
        self.stats.samples += 1
        self._seq += 1
        kg, bg, ka, ba = self._kg, self._bg, self._ka, self._ba
        return ImuSample(
            t_s=t_s,
            gyro_rad_s=((gx - bg[0]) * kg[0], (gy - bg[1]) * kg[1], (gz - bg[2]) * kg[2]),
            accel_m_s2=((ax - ba[0]) * ka[0], (ay - ba[1]) * ka[1], (az - ba[2]) * ka[2]),
            mag_uT=None, temp_C=None, t_host_ns=int(host_s * 1e9), seq=self._seq,
            dropped_before=dropped,
        )
