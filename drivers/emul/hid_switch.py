"""Emulated Nintendo Switch Pro Controller on USB or Bluetooth (devices.md 13.4).

Bluetooth (``bus="bt"``): no 0x80 USB commands (they are not answered) and none needed: the pad
answers subcommands and, once in mode 0x30, streams reports of 49 bytes (SDL
k_unSwitchBluetoothPacketLength) with the same layout as on USB; arrivals are not quantised by USB
polls.

Behaviour modelled: no input reports until the USB handshake (0x80 0x02 / 0x03 / 0x02 answered by
0x81 echoes, then 0x80 0x04 "force USB HID"); output report 0x01 carries a subcommand that is answered
by an input 0x21 (ACK bit, echoed id, data); subcommands 0x02 device info, 0x03 report mode (0x3F
simple HID by default, 0x30 full with IMU), 0x10 SPI flash read (a 512 KiB flash image, 0xFF when
blank, factory IMU calibration at 0x6020, optional user calibration with magic at 0x8026), 0x40 IMU
on/off (off = zeros in the IMU fields; enabling resets the ranges to +-8 g / +-2000 deg/s), 0x41
sensitivity (changes the raw scale), 0x48 vibration, 0x30 player lights. Values come from the feed
in the pad's raw IMU frame.

Timing, as the references describe real pads (Linux hid-nintendo.c joycon_parse_imu_report): in mode
0x30 the pad makes a report every ``report_interval_s`` (15 ms on USB; hid-nintendo also saw 11 ms)
holding three IMU samples spaced ``report_interval_s / 3`` ("even when sending every 11ms, none of
the samples are duplicates"), sample 0 the oldest (dekuNukem; hid-nintendo). The USB host picks a
report up at its next poll (``usb_poll_s`` = 8 ms), so reports arrive irregularly, 8 or 16 ms apart,
as USB captures show. The timer byte is a free-running counter of ``timer_tick_s`` (default 4 ms,
deliberately not the 5 ms per sample an earlier driver assumed: hid-nintendo says "it is not
entirely clear what rate it increments at"), stamped when the report is made.
"""

from __future__ import annotations

import math
import struct

from ..clock import Clock
from ..feed import SensorFeed
from .hid_device import FakeHidDevice

__all__ = ["EmulatedSwitchPro", "SWITCH_FACTORY_CAL"]

G0_M_S2 = 9.80665
RAD_TO_DEG = 180.0 / math.pi
GYRO_RANGE = {0: 250.0, 1: 500.0, 2: 1000.0, 3: 2000.0}
ACCEL_RANGE = {0: 8.0, 1: 4.0, 2: 2.0, 3: 16.0}

# accel origin xyz, accel coeff xyz, gyro offset xyz, gyro coeff xyz (s16 LE at SPI 0x6020).
SWITCH_FACTORY_CAL = (-180, 95, 310, 16290, 16452, 16600, 14, -22, 7, 13520, 13290, 13410)


def _s16(v: float) -> int:
    return max(-32768, min(32767, int(round(v))))


class EmulatedSwitchPro(FakeHidDevice):
    report_period_s = 0.015

    def __init__(self, feed: SensorFeed, clock: Clock | None = None, *, answer: bool = True,
                 factory_cal: tuple[int, ...] = SWITCH_FACTORY_CAL, user_cal: tuple[int, ...] | None = None,
                 timer_start: int = 0xF0, report_interval_s: float = 0.015, usb_poll_s: float | None = None,
                 timer_tick_s: float = 0.004, bus: str = "usb", lose_every: int = 0) -> None:
        if bus not in ("usb", "bt"):
            raise ValueError(f"Switch emulator: bus must be 'usb' or 'bt', not {bus!r}")
        self.bus = bus
        self.lose_every = lose_every  # every Nth 0x30 report is lost on the way (radio, USB errors)
        self.reports_lost = 0
        self.report_len = 49 if bus == "bt" else 64
        if usb_poll_s is None:
            usb_poll_s = 0.0 if bus == "bt" else 0.008
        self.report_period_s = report_interval_s
        self.sample_period_s = report_interval_s / 3.0
        self.usb_poll_s = usb_poll_s
        self.timer_tick_s = timer_tick_s
        super().__init__(feed, clock, vendor_id=0x057E, product_id=0x2009, manufacturer="Nintendo Co., Ltd.",
                         product="Pro Controller", serial="000000000001", answer=answer)
        self.flash = bytearray(b"\xff" * 0x80000)
        self.flash[0x6020:0x6038] = struct.pack("<12h", *factory_cal)
        self.active_cal = factory_cal
        if user_cal is not None:
            self.flash[0x8026:0x8028] = b"\xb2\xa1"
            self.flash[0x8028:0x8040] = struct.pack("<12h", *user_cal)
            self.active_cal = user_cal  # the console would use the user calibration
        self.timer_start = timer_start
        self.usb_forced = False
        self.report_mode = 0x3F
        self.imu_enabled = False
        self.gyro_code, self.accel_code = 3, 0
        c = self.active_cal
        self._acc_lsb_per_g_8g = [(c[3 + k] - c[k]) / 4.0 for k in range(3)]
        self._gyro_lsb_per_dps_2000 = [(c[9 + k] - c[6 + k]) / 936.0 for k in range(3)]

    def streaming(self) -> bool:
        return self.answer and (self.usb_forced or self.bus == "bt")

    def enumerate_entry(self) -> dict:
        e = super().enumerate_entry()
        e["bus_type"] = 2 if self.bus == "bt" else 1  # hidapi HID_API_BUS_BLUETOOTH / _USB
        return e

    def timer(self, t_dev_s: float) -> int:
        return (self.timer_start + int(t_dev_s / self.timer_tick_s)) & 0xFF

    def available_s(self, k: int) -> float:
        if not self.usb_poll_s:
            return k * self.report_period_s
        return math.ceil(k * self.report_period_s / self.usb_poll_s - 1e-9) * self.usb_poll_s

    def _header(self, rid: int, t_dev_s: float) -> bytearray:
        rep = bytearray(self.report_len)
        rep[0] = rid
        rep[1] = self.timer(t_dev_s)
        rep[2] = 0x91  # battery full, USB powered
        rep[6:12] = bytes([0x00, 0x08, 0x80, 0x00, 0x08, 0x80])  # sticks centred (12-bit packed 0x800)
        return rep

    def _imu_sample(self, t_dev_s: float) -> list[int]:
        if not self.imu_enabled:
            return [0] * 6
        v = self.feed.at(t_dev_s)
        ka = 8.0 / ACCEL_RANGE[self.accel_code]
        kg = 2000.0 / GYRO_RANGE[self.gyro_code]
        acc = [_s16(v.accel_m_s2[k] / G0_M_S2 * self._acc_lsb_per_g_8g[k] * ka) for k in range(3)]
        gyro = [_s16(v.gyro_rad_s[k] * RAD_TO_DEG * self._gyro_lsb_per_dps_2000[k] * kg) for k in range(3)]
        return acc + gyro

    def make_input_report(self, k: int, t_dev_s: float) -> bytes | None:
        if self.report_mode == 0x3F:
            return bytes([0x3F, 0x00, 0x00, 0x08, 0x00, 0x80, 0x00, 0x80, 0x00, 0x80, 0x00, 0x80])
        if self.report_mode != 0x30:
            return None
        if self.lose_every and k % self.lose_every == 0:
            self.reports_lost += 1
            return None
        rep = self._header(0x30, t_dev_s)
        samples = []
        for i in range(3):  # sample 0 is the oldest
            samples += self._imu_sample(t_dev_s - (2 - i) * self.sample_period_s)
        struct.pack_into("<18h", rep, 13, *samples)
        return bytes(rep)

    def _reply(self, sub_id: int, ack: int, data: bytes = b"") -> None:
        rep = self._header(0x21, self.device_time_s())
        rep[13] = ack
        rep[14] = sub_id
        rep[15:15 + len(data)] = data
        self.push_report(bytes(rep))

    def handle_output(self, data: bytes) -> None:
        if not data:
            return
        if data[0] == 0x80 and self.bus == "bt":
            return  # USB-only commands: a Bluetooth pad does not know them
        if data[0] == 0x80 and len(data) > 1:
            cmd = data[1]
            if cmd == 0x04:
                self.usb_forced = True  # no reply (SDL sends it without waiting)
            elif cmd in (0x01, 0x02, 0x03):
                rep = bytearray(64)
                rep[0], rep[1] = 0x81, cmd
                if cmd == 0x01:
                    rep[3] = 0x03
                    rep[4:10] = bytes([0x98, 0xB6, 0xE9, 0x00, 0x00, 0x01])
                self.push_report(bytes(rep))
            elif cmd == 0x05:
                self.usb_forced = False
            return
        if data[0] != 0x01 or len(data) < 11:
            return  # 0x10 rumble-only and unknown outputs have no reply
        sub_id, args = data[10], data[11:]
        if sub_id == 0x02:
            self._reply(sub_id, 0x82, bytes([0x04, 0x21, 0x03, 0x02, 0x98, 0xB6, 0xE9, 0x00, 0x00, 0x01, 0x01, 0x01]))
        elif sub_id == 0x03:
            if args[0] in (0x30, 0x3F, 0x31):
                self.report_mode = args[0]
            self._reply(sub_id, 0x80)
        elif sub_id == 0x10:
            addr, length = struct.unpack_from("<IB", args, 0)
            if length > 0x1D or addr + length > len(self.flash):
                self._reply(sub_id, 0x00)  # NACK
            else:
                self._reply(sub_id, 0x90, struct.pack("<IB", addr, length) + bytes(self.flash[addr:addr + length]))
        elif sub_id == 0x40:
            self.imu_enabled = bool(args[0])
            if self.imu_enabled:
                self.gyro_code, self.accel_code = 3, 0
            self._reply(sub_id, 0x80)
        elif sub_id == 0x41:
            if args[0] in GYRO_RANGE and args[1] in ACCEL_RANGE:
                self.gyro_code, self.accel_code = args[0], args[1]
                self._reply(sub_id, 0x80)
            else:
                self._reply(sub_id, 0x00)
        elif sub_id in (0x30, 0x48, 0x08, 0x38):
            self._reply(sub_id, 0x80)
        else:
            self._reply(sub_id, 0x00)
