"""HID pads as :class:`drivers.source.Source`: ``hid:ds4``, ``hid:dualsense``, ``hid:switch-pro`` or
``hid:VID:PID`` (hex, e.g. ``hid:054C:05C4``).

URI options: ``factory_bias=1`` subtracts the pad's factory gyro bias (default 0: raw gyro, the bias
is what gyrocal estimates); ``path=...`` picks one hidraw path when several pads are plugged in.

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
from .ids import KNOWN_PADS, PAD_NAMES, PadId, format_vid_pid, pad_for_vid_pid
from .transport import HidapiTransport, enumerate_hid, import_hid

__all__ = ["HidPadSource", "open_hid_source", "resolve_pad"]

MAX_REPORT_LEN = 64
MAX_REPORTS_PER_READ = 512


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
                 first_report_timeout_s: float = 1.0) -> None:
        self.uri = uri
        self.pad = pad
        self.clock = clock or SystemClock()
        self._device = device
        self._path = path
        self.subtract_factory_bias = subtract_factory_bias
        self.first_report_timeout_s = first_report_timeout_s
        where = f" path {path.decode(errors='replace')}" if path else ""
        self.name = f"{uri} ({format_vid_pid(pad.vendor_id, pad.product_id)}{where})"
        self.stats = LinkStats()
        self.raw = RawTap("hid-report")
        self.info = DeviceInfo(uri=uri, driver=f"drivers.hid.{'switch' if pad.model == 'switch-pro' else 'playstation'}",
                               chip=pad.label)
        self.transport: HidapiTransport | None = None
        self._decode = None
        self._pending: list[ImuSample] = []

    # -- open ---------------------------------------------------------------------------------------
    def open(self) -> None:
        dev = self._device if self._device is not None else import_hid().device()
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

    def _open_playstation(self) -> None:
        model = ps.DS4 if self.pad.model == "ds4" else ps.DUALSENSE
        buf = self.transport.get_feature_report(model.calibration_report_id, model.calibration_report_len)
        if len(buf) < 35 or buf[0] != model.calibration_report_id:
            raise DeviceError(f"{self.name}: calibration feature report 0x{model.calibration_report_id:02X} "
                              f"not answered (got {len(buf)} bytes); is it a genuine pad on USB?")
        # The USB wireless adapter reports the Bluetooth field order (SDL SDL_hidapi_ps4.c).
        cal = ps.parse_ps_calibration(buf, order="bt" if self.pad.product_id == 0x0BA0 else "usb")
        dec = ps.PsReportDecoder(model, cal, self.stats, subtract_factory_bias=self.subtract_factory_bias)
        self._decode = lambda rep, host_s, fresh=True: ([s] if (s := dec.decode(rep, host_s)) is not None else [])
        rad = math.pi / 180.0
        self.info.gyro_range_dps = 2000.0
        self.info.accel_range_g = 32768.0 / ps.ACCEL_LSB_PER_G
        self.info.odr_hz = 1.0 / model.report_period_s
        self.info.scale_factors = {f"gyro_{a}_rad_s_per_lsb": s * rad for a, s in zip("xyz", cal.gyro_dps_per_lsb)}
        self.info.scale_factors.update(
            {f"accel_{a}_m_s2_per_lsb": s * ps.G0_M_S2 for a, s in zip("xyz", cal.accel_g_per_lsb)})
        self.info.extra.update(
            calibration=cal.source,
            factory_gyro_bias_rad_s=[b * s * rad for b, s in zip(cal.gyro_bias_lsb, cal.gyro_dps_per_lsb)],
            factory_gyro_bias_subtracted=self.subtract_factory_bias,
            accel_bias_lsb=list(cal.accel_bias_lsb),
            body_frame="x right, y out of the top face, z towards the holder")

    def _open_switch(self) -> None:
        proto = sw.SwitchProtocol(self.transport, clock=self.clock)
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
    path = opts.get("path")
    path_b = path.encode() if path else None
    if device is not None:
        return HidPadSource(uri.text, candidates[0], device=device, path=path_b, clock=clock,
                            subtract_factory_bias=subtract, **kw)
    found = []
    for entry in enumerate_hid():
        pad = pad_for_vid_pid(entry["vendor_id"], entry["product_id"])
        if pad is not None and pad in candidates and (path_b is None or entry["path"] == path_b):
            found.append((pad, entry["path"]))
    if not found:
        ids = "/".join(format_vid_pid(p.vendor_id, p.product_id) for p in candidates)
        raise DeviceError(f"{uri.text}: no {family} pad found (VID:PID {ids}{', path ' + path if path else ''}); "
                          "check the USB cable and hidraw permissions")
    pad, p = found[0]
    return HidPadSource(uri.text, pad, path=p, clock=clock, subtract_factory_bias=subtract, **kw)
