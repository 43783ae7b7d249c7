"""HID pads as :class:`drivers.source.Source`: ``hid:ds4``, ``hid:dualsense``, ``hid:switch-pro`` or
``hid:VID:PID`` (hex, e.g. ``hid:054C:05C4``).

URI options: ``factory_bias=1`` subtracts the pad's factory gyro bias (default 0: raw gyro, the bias
is what gyrocal estimates); ``path=...`` picks one hidraw path when several pads are plugged in;
``bus=bt`` reads a pad paired over Bluetooth (DS4 0x11 / DualSense 0x31 reports with their CRC-32,
Switch Pro 0x30 without the USB handshake). Bluetooth pads are only visible to hidapi's Linux hidraw
backend (the ``hidraw`` module of the ``hidapi`` package; its ``hid`` module is libusb and sees USB
only), so ``bus=bt`` enumerates and opens with that one. An enumeration entry that carries hidapi's
``bus_type`` (2 = Bluetooth) selects Bluetooth by itself.

``open_hid_source(uri, device=fake)`` is how emulators plug in: ``device`` is an unopened object with
the ``hid.device`` API; everything from :class:`HidapiTransport` up is the code that runs on hardware.
"""

from __future__ import annotations

import math
from typing import Any

from ..clock import Clock, SystemClock
from ..raw import RawTap
from ..errors import DeviceError
from ..registry import DeviceUri, parse_uri
from ..sample import ImuSample
from ..source import DeviceInfo, LinkStats
from . import playstation as ps
from . import switch as sw
from .playstation import PsCalibration
from .ids import KNOWN_PADS, PAD_NAMES, PadId, format_vid_pid, pad_for_vid_pid
from .transport import HidapiTransport, enumerate_hid, import_hid

__all__ = ["HidPadSource", "open_hid_source", "resolve_pad"]

MAX_REPORT_LEN = 78  # Bluetooth DS4/DualSense reports; USB ones are 64
MAX_REPORTS_PER_READ = 512
CALIBRATION_TRIES = 5  # SDL HIDAPI_DriverPS4_LoadOfficialCalibrationData: 5 tries, 2 ms apart
HIDAPI_BUS_BLUETOOTH = 2  # hidapi hid_bus_type HID_API_BUS_BLUETOOTH


def bus_from(option: str | None, entry: dict | None) -> bool:
    """True for Bluetooth: the ``bus=`` URI option, else the enumeration entry's ``bus_type``."""
    if option is not None:
        opt = option.lower()
        if opt in ("bt", "bluetooth"):
            return True
        if opt == "usb":
            return False
        raise DeviceError(f"hid: bus={option!r}: expected bus=usb or bus=bt")
    return bool(entry) and entry.get("bus_type") == HIDAPI_BUS_BLUETOOTH


def resolve_pad(target: str) -> tuple[str, list[PadId]]:
    """``ds4`` / ``dualsense`` / ``switch-pro`` / ``VID:PID`` -> (family, candidate IDs)."""
    name = target.lower()
    if name in PAD_NAMES:
        return name, [p for p in KNOWN_PADS if p.model == name]
    vid_s, sep, pid_s = name.partition(":")
    try:
        vid, pid = int(vid_s, 16), int(pid_s, 16)
    except ValueError:
        vid = pid = -1
    if not sep or vid < 0:
        raise DeviceError(f"hid:{target}: expected a pad name ({', '.join(PAD_NAMES)}) or VID:PID in hex")
    pad = pad_for_vid_pid(vid, pid)
    if pad is None:
        known = ", ".join(f"{format_vid_pid(p.vendor_id, p.product_id)} {p.label}" for p in KNOWN_PADS)
        raise DeviceError(f"hid:{target}: {format_vid_pid(vid, pid)} is not a supported pad (known: {known})")
    return pad.model, [pad]


class HidPadSource:
    """One pad: opens the transport, reads its calibration, streams its IMU reports."""

    def __init__(self, uri: str, pad: PadId, *, device: Any = None, path: bytes | None = None,
                 clock: Clock | None = None, subtract_factory_bias: bool = False,
                 first_report_timeout_s: float = 1.0, bluetooth: bool = False) -> None:
        self.uri = uri
        self.pad = pad
        self.bluetooth = bluetooth
        self.clock = clock or SystemClock()
        self._device = device
        self._path = path
        self.subtract_factory_bias = subtract_factory_bias
        self.first_report_timeout_s = first_report_timeout_s
        where = f" path {path.decode(errors='replace')}" if path else ""
        bt = " Bluetooth" if bluetooth else ""
        self.name = f"{uri} ({format_vid_pid(pad.vendor_id, pad.product_id)}{bt}{where})"
        self.stats = LinkStats()
        self.raw = RawTap("hid-report")
        self.info = DeviceInfo(uri=uri, driver=f"drivers.hid.{'switch' if pad.model == 'switch-pro' else 'playstation'}",
                               chip=pad.label)
        self.transport: HidapiTransport | None = None
        self._decode = None
        self._ps_decoder: ps.PsReportDecoder | None = None
        self._pending: list[ImuSample] = []
        self.info.extra["connection"] = "bluetooth" if bluetooth else "usb"

    # -- open ---------------------------------------------------------------------------------------
    def open(self) -> None:
        dev = self._device if self._device is not None else import_hid(
            "hidraw" if self.bluetooth else "hid").device()
        self.transport = HidapiTransport(dev, self.name)
        self.transport.open(path=self._path, vendor_id=self.pad.vendor_id, product_id=self.pad.product_id)
        try:
            self.info.serial = self.transport.serial_number()
            if self.pad.model == "switch-pro":
                self._open_switch()
            else:
                self._open_playstation()
            self._await_first_report()
        except BaseException:
            self.transport.close()
            raise

    def _read_ps_calibration(self) -> PsCalibration:
        """The factory calibration feature report: USB DS4 0x02 / DualSense 0x05, Bluetooth 0x05
        with its CRC-32 (seed 0xA3, hid-playstation.c ps_get_report). An all-zero report is read
        again, up to 5 times 2 ms apart (SDL; "usually immediately after connection with the PS4
        Dongle"), a CRC failure likewise (hid-sony.c retries those); after that the nominal scales
        are used and ``calibration`` says why (``gyrocal devices`` shows it)."""
        model = ps.DS4 if self.pad.model == "ds4" else ps.DUALSENSE
        if self.bluetooth:
            rid, n = ps.BT_CALIBRATION_REPORT_ID, ps.BT_CALIBRATION_REPORT_LEN
        else:
            rid, n = model.calibration_report_id, model.calibration_report_len
        order = ps.ds4_calibration_order(self.pad.product_id, self.bluetooth) if model is ps.DS4 else "usb"
        if self.bluetooth and model is ps.DS4:
            # SDL reads 0x02 first over Bluetooth too: "this report switches them into advanced
            # report mode" (0x11 reports); the kernel reads only 0x05. Its content is not used.
            try:
                self.transport.get_feature_report(model.calibration_report_id, model.calibration_report_len)
            except DeviceError:
                pass
        why = ""
        for attempt in range(1, CALIBRATION_TRIES + 1):
            buf = self.transport.get_feature_report(rid, n)
            if len(buf) < 35 or buf[0] != rid:
                raise DeviceError(f"{self.name}: calibration feature report 0x{rid:02X} not answered "
                                  f"(got {len(buf)} bytes); is it a genuine pad?")
            if self.bluetooth and not ps.check_ps_crc(ps.PS_FEATURE_CRC32_SEED, bytes(buf[:n])):
                why = f"calibration report 0x{rid:02X} failed its CRC-32 {CALIBRATION_TRIES} times"
            elif ps.calibration_is_blank(buf):
                why = f"calibration report 0x{rid:02X} all zeros {CALIBRATION_TRIES} times"
            else:
                cal = ps.parse_ps_calibration(buf, order=order)
                self.info.extra["calibration_reads"] = attempt
                self.info.extra["calibration_field_order"] = order
                return cal
            self.clock.sleep(0.002)
        self.info.extra["calibration_reads"] = CALIBRATION_TRIES
        return ps.default_ps_calibration(why)

    def _apply_ps_calibration(self, cal: PsCalibration) -> None:
        rad = math.pi / 180.0
        self.info.scale_factors = {f"gyro_{a}_rad_s_per_lsb": s * rad for a, s in zip("xyz", cal.gyro_dps_per_lsb)}
        self.info.scale_factors.update(
            {f"accel_{a}_m_s2_per_lsb": s * ps.G0_M_S2 for a, s in zip("xyz", cal.accel_g_per_lsb)})
        self.info.extra.update(
            calibration=cal.source,
            nominal_scales=cal.source.startswith("default"),
            factory_gyro_bias_rad_s=[b * s * rad for b, s in zip(cal.gyro_bias_lsb, cal.gyro_dps_per_lsb)],
            factory_gyro_bias_subtracted=self.subtract_factory_bias,
            accel_bias_lsb=list(cal.accel_bias_lsb))

    def _open_playstation(self) -> None:
        model = ps.DS4 if self.pad.model == "ds4" else ps.DUALSENSE
        cal = self._read_ps_calibration()
        dec = ps.PsReportDecoder(model, cal, self.stats, subtract_factory_bias=self.subtract_factory_bias,
                                 bluetooth=self.bluetooth, dongle=self.pad.product_id == ps.DS4_DONGLE_PID)
        self._ps_decoder = dec

        def decode(rep: bytes, host_s: float, fresh: bool = True) -> list[ImuSample]:
            s = dec.decode(rep, host_s)
            if dec.needs_calibration:  # a pad connected to the adapter: read its calibration first
                dec.set_calibration(cal2 := self._read_ps_calibration())
                self._apply_ps_calibration(cal2)
            return [s] if s is not None else []

        self._decode = decode
        self.info.gyro_range_dps = 2000.0
        self.info.accel_range_g = 32768.0 / ps.ACCEL_LSB_PER_G
        self.info.odr_hz = 1.0 / model.report_period_s
        self._apply_ps_calibration(cal)
        self.info.extra["body_frame"] = "x right, y out of the top face, z towards the holder"

    def _open_switch(self) -> None:
        proto = sw.SwitchProtocol(self.transport, clock=self.clock,
                                  report_len=sw.BT_REPORT_LEN if self.bluetooth else sw.REPORT_LEN)
        if not self.bluetooth:  # the 0x80 commands are USB-only (SDL; hid-nintendo JC_USB_CMD_*)
            proto.usb_command(sw.USB_HANDSHAKE)
            proto.usb_command(sw.USB_BAUD_3M)
            proto.usb_command(sw.USB_HANDSHAKE)
            proto.usb_command(sw.USB_NO_TIMEOUT, reply=False)
        info = proto.subcommand(sw.SUBCMD_DEVICE_INFO)
        if len(info) >= 3:
            self.info.firmware = f"{info[0]}.{info[1]:02d}"
            self.info.extra["controller_type"] = info[2]
        factory = proto.spi_read(sw.FACTORY_IMU_CAL_ADDR, 24)
        cal = sw.parse_switch_calibration(factory, "factory")
        if proto.spi_read(sw.USER_IMU_CAL_MAGIC_ADDR, 2) == sw.USER_CAL_MAGIC:
            user = sw.parse_switch_calibration(proto.spi_read(sw.USER_IMU_CAL_ADDR, 24), "user")
            if not user.source.startswith("default"):
                cal = user
        proto.subcommand(sw.SUBCMD_SET_REPORT_MODE, b"\x30")
        proto.subcommand(sw.SUBCMD_ENABLE_IMU, b"\x01")
        # +-2000 deg/s, +-8 g (the ranges the SPI calibration is for), 208 Hz gyro rate, 100 Hz AA filter.
        proto.subcommand(sw.SUBCMD_IMU_SENSITIVITY, bytes([3, 0, 1, 1]))
        dec = sw.SwitchReportDecoder(cal, self.stats, gyro_range_dps=2000.0, accel_range_g=8.0,
                                     subtract_factory_bias=self.subtract_factory_bias)
        self._decode = dec.decode
        rad = math.pi / 180.0
        self.info.gyro_range_dps, self.info.accel_range_g = 2000.0, 8.0
        self.info.odr_hz = 1.0 / sw.SAMPLE_PERIOD_S
        self.info.scale_factors = {f"gyro_{a}_rad_s_per_lsb": s * rad for a, s in zip("xyz", cal.gyro_dps_per_lsb)}
        self.info.scale_factors.update(
            {f"accel_{a}_m_s2_per_lsb": s * sw.G0_M_S2 for a, s in zip("xyz", cal.accel_g_per_lsb)})
        self.info.extra.update(
            calibration=cal.source,
            nominal_scales=cal.source.startswith("default"),
            factory_gyro_bias_rad_s=[b * s * rad for b, s in zip(cal.gyro_offset_lsb, cal.gyro_dps_per_lsb)],
            factory_gyro_bias_subtracted=self.subtract_factory_bias,
            sample_order_oldest_first=sw.SAMPLE_ORDER_OLDEST_FIRST,
            sample_timing="measured host report interval / 3 (hid-nintendo), not the timer byte",
            body_frame="x forward (away from the holder), y left, z out of the top face")

    def _await_first_report(self) -> None:
        deadline = self.clock.now_s() + self.first_report_timeout_s
        while not self._pending:
            left = deadline - self.clock.now_s()
            if left <= 0:
                dec = self._ps_decoder
                if dec is not None and dec.no_pad_reports and not dec.pad_connected:
                    raise DeviceError(f"{self.name}: the USB wireless adapter reports no DualShock 4 connected "
                                      f"({dec.no_pad_reports} reports with byte 31 bit 2 set); pair or switch on a pad")
                raise DeviceError(f"{self.name}: no IMU input report within {self.first_report_timeout_s} s "
                                  "(device not answering)")
            rep = self.transport.read(MAX_REPORT_LEN, left)
            if rep:
                self._pending.extend(self._decode_burst([rep]))

    def _decode_burst(self, reports: list[bytes]) -> list[ImuSample]:
        """Decode what one read call drained: only the last report was the newest in the queue, so
        only its host time is close to its arrival (the Switch decoder measures the cadence on those)."""
        now = self.clock.now_s()
        out: list[ImuSample] = []
        last = len(reports) - 1
        for i, rep in enumerate(reports):
            self.raw.add(rep)
            out.extend(self._decode(rep, now, i == last))
        return out

    # -- stream -------------------------------------------------------------------------------------
    def read(self, timeout_s: float) -> list[ImuSample]:
        if self.transport is None:
            raise DeviceError(f"{self.name}: read before open")
        out, self._pending = self._pending, []
        t = self.transport
        burst: list[bytes] = []
        if not out:
            rep = t.read(MAX_REPORT_LEN, max(timeout_s, 0.0))
            if rep:
                burst.append(rep)
        for _ in range(MAX_REPORTS_PER_READ):  # drain what is queued, without waiting
            rep = t.read(MAX_REPORT_LEN, 0)
            if not rep:
                break
            burst.append(rep)
        if burst:
            out.extend(self._decode_burst(burst))
        return out

    def close(self) -> None:
        if self.transport is not None:
            self.transport.close()
            self.transport = None


def open_hid_source(uri: DeviceUri | str, *, device: Any = None, clock: Clock | None = None,
                    **kw: Any) -> HidPadSource:
    """Build (not open) the Source for ``hid:NAME|VID:PID``. With ``device`` (an unopened
    ``hid.device``-like object, e.g. an emulator's) no enumeration is done."""
    if isinstance(uri, str):
        uri = parse_uri(uri)
    family, candidates = resolve_pad(uri.target)
    opts = dict(uri.options)
    subtract = kw.pop("subtract_factory_bias", opts.get("factory_bias", "0") in ("1", "true", "yes"))
    entry = kw.pop("entry", None)
    path = opts.get("path")
    path_b = path.encode() if path else None
    bus_opt = opts.get("bus")
    if device is not None:
        pad = candidates[0]
        if entry is not None:
            pad = pad_for_vid_pid(entry["vendor_id"], entry["product_id"]) or pad
        return HidPadSource(uri.text, pad, device=device, path=path_b, clock=clock,
                            subtract_factory_bias=subtract, bluetooth=bus_from(bus_opt, entry), **kw)
    want_bt = bus_from(bus_opt, None)
    found = []
    for e in enumerate_hid(backend="hidraw" if want_bt else "hid"):
        pad = pad_for_vid_pid(e["vendor_id"], e["product_id"])
        if pad is not None and pad in candidates and (path_b is None or e["path"] == path_b):
            if bus_opt is None or bus_from(bus_opt, e) == want_bt:
                found.append((pad, e))
    if not found:
        ids = "/".join(format_vid_pid(p.vendor_id, p.product_id) for p in candidates)
        how = "pair it and check hidraw permissions" if want_bt else "check the USB cable and hidraw permissions"
        raise DeviceError(f"{uri.text}: no {family} pad found (VID:PID {ids}{', path ' + path if path else ''}"
                          f"{', Bluetooth' if want_bt else ''}); {how}")
    pad, e = found[0]
    return HidPadSource(uri.text, pad, path=e["path"], clock=clock, subtract_factory_bias=subtract,
                        bluetooth=bus_from(bus_opt, e), **kw)
