"""Emulated Sony DualShock 4 and DualSense on USB or Bluetooth, and the DS4 USB wireless adapter:
input reports at 250 Hz with the pad's sensor timestamp, and the calibration feature report.

* USB: input 0x01 (64 bytes); calibration DS4 0x02 (37 bytes) / DualSense 0x05 (41 bytes).
* Bluetooth (``bus="bt"``; hid-playstation.c, SDL): the short 0x01 report (10 bytes, no IMU) until a
  calibration feature report is read, then DS4 0x11 (common block at byte 3) / DualSense 0x31 (at
  byte 2), 78 bytes ending in CRC-32(0xA1 + report) LE; calibration 0x05 (41 bytes) ending in
  CRC-32(0xA3 + report). ``corrupt_crc_every=N`` flips a bit in the CRC of every Nth report.
* The USB wireless adapter (``dongle=True``, DS4 only, 054C:0BA0): USB reports, calibration in the
  Bluetooth field order (the adapter relays a Bluetooth pad: hid-sony.c, SDL); ``pad_connected``
  False sets byte 31 bit 2 ("no controller", hid-sony.c / SDL) and makes the calibration report
  all zeros. ``blank_calibration_reads=N``: the first N calibration reads return all zeros (SDL:
  "usually immediately after connection with the PS4 Dongle").

Byte layouts as documented in devices.md 13.2/13.3 (hid-playstation.c, SDL). The factory
calibration below is "measured at the factory": the emulated sensor's true sensitivity is derived
from these numbers here (independently of the driver's parser), so a driver that misreads the
report gets the scale wrong. Values come from the feed in the pad's body frame (x right, y out of the
top face, z towards the holder), so no axis remap is needed.
"""

from __future__ import annotations

import math
import struct
import zlib

from ..clock import Clock
from ..feed import SensorFeed
from .hid_device import FakeHidDevice

__all__ = ["EmulatedPlayStationPad", "DS4_FACTORY_CAL", "DUALSENSE_FACTORY_CAL", "ps_calibration_report"]

G0_M_S2 = 9.80665
RAD_TO_DEG = 180.0 / math.pi

# (gyro bias x,y,z; gyro plus x,y,z; gyro minus x,y,z; speed+, speed-; accel plus x,y,z; minus x,y,z)
DS4_FACTORY_CAL = dict(bias=(-6, 4, 9), plus=(8702, 8575, 8733), minus=(-8610, -8690, -8551),
                       speed=(540, 540), acc_plus=(8256, 8139, 8301), acc_minus=(-8117, -8250, -8080))
DUALSENSE_FACTORY_CAL = dict(bias=(2, -3, 1), plus=(8620, 8664, 8596), minus=(-8655, -8618, -8690),
                             speed=(540, 540), acc_plus=(8211, 8175, 8228), acc_minus=(-8170, -8205, -8160))


def _crc_le(seed: int, data: bytes) -> bytes:
    # CRC-32 (zlib) of the HIDP header byte then the report (hid-playstation.c ps_check_crc32)
    return struct.pack("<I", zlib.crc32(data, zlib.crc32(bytes([seed]))))


def ps_calibration_report(report_id: int, length: int, cal: dict, *, order: str = "usb",
                          crc: bool = False) -> bytes:
    """The feature report: ``order="usb"`` plus/minus interleaved per axis, ``"bt"`` all plus then
    all minus; ``crc=True`` ends it in CRC-32(0xA3 + report) as over Bluetooth."""
    b, p, m = cal["bias"], cal["plus"], cal["minus"]
    ap, am = cal["acc_plus"], cal["acc_minus"]
    if order == "usb":
        gyro = [p[0], m[0], p[1], m[1], p[2], m[2]]
    else:
        gyro = [*p, *m]
    words = [*b, *gyro, *cal["speed"], ap[0], am[0], ap[1], am[1], ap[2], am[2]]
    body = bytes([report_id]) + struct.pack("<17h", *words)
    body += bytes(length - len(body) - (4 if crc else 0))
    return body + _crc_le(0xA3, body) if crc else body


def _s16(v: float) -> int:
    return max(-32768, min(32767, int(round(v))))


class EmulatedPlayStationPad(FakeHidDevice):
    report_period_s = 0.004

    def __init__(self, model: str, feed: SensorFeed, clock: Clock | None = None, *, answer: bool = True,
                 calibration: dict | None = None, timestamp_start: int = 0xFF00, temp_raw: int = 0x1A,
                 bus: str = "usb", dongle: bool = False, pad_connected: bool = True,
                 corrupt_crc_every: int = 0, blank_calibration_reads: int = 0) -> None:
        if bus not in ("usb", "bt") or (dongle and (bus != "usb" or model != "ds4")):
            raise ValueError(f"PlayStation emulator: bus {bus!r}, dongle {dongle} for {model!r} is not a pad")
        self.bus, self.dongle, self.pad_connected = bus, dongle, pad_connected
        self.corrupt_crc_every = corrupt_crc_every
        self.blank_calibration_reads = blank_calibration_reads
        self.full_reports = bus == "usb"  # Bluetooth: short 0x01 reports until calibration is read
        self.calibration_reads = 0
        if model == "ds4":
            super().__init__(feed, clock, vendor_id=0x054C, product_id=0x0BA0 if dongle else 0x05C4,
                             manufacturer="Sony Interactive Entertainment", product="Wireless Controller",
                             serial="a4:ae:12:00:00:01", answer=answer)
            self.cal = calibration or DS4_FACTORY_CAL
            self.ts_modulus, self.ts_tick_s, self.cal_id, self.cal_len = 1 << 16, 16.0 / 3.0 * 1e-6, 0x02, 37
        elif model == "dualsense":
            super().__init__(feed, clock, vendor_id=0x054C, product_id=0x0CE6,
                             manufacturer="Sony Interactive Entertainment", product="DualSense Wireless Controller",
                             serial="e8:47:3a:00:00:02", answer=answer)
            self.cal = calibration or DUALSENSE_FACTORY_CAL
            self.ts_modulus, self.ts_tick_s, self.cal_id, self.cal_len = 1 << 32, 1.0 / 3.0 * 1e-6, 0x05, 41
        else:
            raise ValueError(f"unknown PlayStation pad {model!r}")
        self.model = model
        if dongle:
            self.product = "DUALSHOCK\u00ae4 USB Wireless Adaptor"
        if bus == "bt":
            self.path = b"/dev/hidraw-emulated-bt"
        self.timestamp_start = timestamp_start
        self.temp_raw = temp_raw
        c = self.cal
        speed_2x = c["speed"][0] + c["speed"][1]
        # LSB per deg/s and accel (LSB per g, offset LSB) of the emulated sensor, from the factory numbers.
        self.gyro_lsb_per_dps = [(abs(c["plus"][k] - c["bias"][k]) + abs(c["minus"][k] - c["bias"][k])) / speed_2x
                                 for k in range(3)]
        self.acc_lsb_per_g = [(c["acc_plus"][k] - c["acc_minus"][k]) / 2.0 for k in range(3)]
        self.acc_offset_lsb = [(c["acc_plus"][k] + c["acc_minus"][k]) / 2.0 for k in range(3)]

    def raw_imu(self, t_dev_s: float) -> tuple[list[int], list[int]]:
        v = self.feed.at(t_dev_s)
        gyro = [_s16(v.gyro_rad_s[k] * RAD_TO_DEG * self.gyro_lsb_per_dps[k]) for k in range(3)]
        acc = [_s16(v.accel_m_s2[k] / G0_M_S2 * self.acc_lsb_per_g[k] + self.acc_offset_lsb[k]) for k in range(3)]
        return gyro, acc

    def timestamp(self, t_dev_s: float) -> int:
        return (self.timestamp_start + int(round(t_dev_s / self.ts_tick_s))) % self.ts_modulus

    def make_input_report(self, k: int, t_dev_s: float) -> bytes:
        usb = self._usb_report(k, t_dev_s)
        if self.bus == "usb":
            return usb
        if not self.full_reports:
            return usb[:10]  # the short Bluetooth 0x01 report: sticks, buttons, triggers
        if self.model == "ds4":
            rep = bytes([0x11, 0xC0, 0x00]) + usb[1:]  # hw_control: HID data + CRC present
        else:
            rep = bytes([0x31, (k & 0x0F) << 4]) + usb[1:]  # sequence number in the upper nibble
        rep += bytes(74 - len(rep))
        crc = bytearray(_crc_le(0xA1, rep))
        if self.corrupt_crc_every and k % self.corrupt_crc_every == 0:
            crc[0] ^= 0x01
        return rep + bytes(crc)

    def _usb_report(self, k: int, t_dev_s: float) -> bytes:
        gyro, acc = self.raw_imu(t_dev_s)
        rep = bytearray(64)
        rep[0] = 0x01
        rep[1:5] = b"\x80\x80\x80\x80"  # sticks centred
        ts = self.timestamp(t_dev_s)
        if self.model == "ds4":
            rep[5] = 0x08  # hat released, no buttons
            rep[7] = (k & 0x3F) << 2  # 6-bit report counter
            struct.pack_into("<HB6h", rep, 10, ts, self.temp_raw, *gyro, *acc)
            rep[30] = 0x1B  # cable connected, battery level 11
            if self.dongle and not self.pad_connected:
                rep[10:25] = bytes(15)
                rep[31] |= 0x04  # hid-playstation DS4_STATUS1_DONGLE_STATE: no pad on the adapter
        else:
            rep[7] = k & 0xFF
            rep[8] = 0x08
            struct.pack_into("<6hIB", rep, 16, *gyro, *acc, ts, self.temp_raw)
            rep[33] = rep[37] = 0x80  # touch points inactive
            rep[53] = 0x1A
        return bytes(rep)

    def feature_report(self, report_id: int) -> bytes | None:
        if self.bus == "bt":
            ok = report_id == 0x05 or (self.model == "ds4" and report_id == 0x02)
        else:
            ok = report_id == self.cal_id
        if not ok:
            return None
        self.calibration_reads += 1
        self.full_reports = True  # SDL: "this report switches them into advanced report mode"
        blank = self.calibration_reads <= self.blank_calibration_reads or (self.dongle and not self.pad_connected)
        if self.bus == "bt" and report_id == 0x05:
            rep = ps_calibration_report(0x05, 41, self.cal, order="bt" if self.model == "ds4" else "usb", crc=True)
            if blank:
                rep = bytes([0x05]) + bytes(36)
                rep += _crc_le(0xA3, rep)
            return rep
        order = "bt" if self.dongle or self.bus == "bt" else "usb"
        if blank:
            return bytes([report_id]) + bytes(self.cal_len - 1)
        return ps_calibration_report(report_id, self.cal_len, self.cal, order=order)

    def enumerate_entry(self) -> dict:
        e = super().enumerate_entry()
        e["bus_type"] = 2 if self.bus == "bt" else 1  # hidapi HID_API_BUS_BLUETOOTH / _USB
        return e
