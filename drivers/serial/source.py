"""Serial sources: ``serial:PORT[?baud=N&protocol=bridge|witmotion|csv&...]``.

``open_serial_source(uri, **kw)`` dispatches on ``protocol`` (default ``bridge``):

* ``bridge``: :class:`drivers.serial.bridge.BridgeSource` (our dev-board protocol, imported lazily);
  default 921600 baud.
* ``witmotion``: :class:`WitMotionSource`, default 115200 baud. Options: ``rate=HZ`` (sets RRATE after
  unlocking; not saved to flash), ``mag_uT_per_lsb=K`` (else the MAGTYPE register is read).
* ``csv``: :class:`CsvLinesSource`, default 115200 baud, unit options as in
  :mod:`drivers.serial.csvlines`.

Keyword arguments: ``clock`` (host time for timestamps and timeouts; default SystemClock) and
``serial_factory`` (default ``serial.Serial``; tests may pass ``serial.serial_for_url``).
"""

from __future__ import annotations

from typing import Any, Callable

from ..clock import Clock, SystemClock
from ..raw import RawTap
from ..errors import BackendUnavailableError, DeviceError
from ..registry import DeviceUri, parse_uri
from ..sample import ImuSample
from ..source import DeviceInfo, LinkStats
from . import witmotion as wm
from .csvlines import CsvLinesDecoder

__all__ = ["open_serial_source", "SerialStreamSource", "WitMotionSource", "CsvLinesSource", "PROTOCOLS"]

PROTOCOLS = ("bridge", "witmotion", "csv")
READ_CHUNK = 4096


def _serial_module():
    try:
        import serial  # noqa: PLC0415
    except ImportError as err:
        raise BackendUnavailableError(f"serial: pyserial cannot be imported ({err})") from err
    return serial


class SerialStreamSource:
    """A port plus a pure stream decoder (``feed(bytes, host_s) -> list[ImuSample]``)."""

    driver = "drivers.serial"
    chip = "serial stream"

    def __init__(self, uri: str, port: str, baud: int, *, clock: Clock | None = None,
                 serial_factory: Callable[..., Any] | None = None) -> None:
        self.uri, self.port, self.baud = uri, port, baud
        self.clock = clock or SystemClock()
        self._factory = serial_factory
        self.stats = LinkStats()
        self.raw = RawTap("serial-bytes")
        self.info = DeviceInfo(uri=uri, driver=self.driver, chip=self.chip)
        self.ser: Any = None
        self.decoder: Any = None
        self._pending: list[ImuSample] = []

    def make_decoder(self):
        raise NotImplementedError

    def configure(self) -> None:
        """Device-specific set-up after the port is open (default: none)."""

    def open(self) -> None:
        serial = _serial_module()
        factory = self._factory or serial.Serial
        try:
            self.ser = factory(self.port, baudrate=self.baud, timeout=0.1)
        except (serial.SerialException, OSError, ValueError) as err:
            raise DeviceError(f"{self.uri}: cannot open {self.port} at {self.baud} baud ({err})") from err
        self.decoder = self.make_decoder()
        try:
            self.configure()
        except BaseException:
            self.close()
            raise

    def _io_error(self, err: Exception, what: str) -> DeviceError:
        return DeviceError(f"{self.uri}: {what} {self.port} failed ({err}): device unplugged?")

    def write(self, data: bytes) -> None:
        serial = _serial_module()
        try:
            self.ser.write(data)
            self.ser.flush()
        except (serial.SerialException, OSError) as err:
            raise self._io_error(err, "write to") from err

    def _read_bytes(self, timeout_s: float) -> bytes:
        serial = _serial_module()
        ser = self.ser
        try:
            ser.timeout = max(timeout_s, 0.0)
            data = ser.read(1)
            if data:
                waiting = ser.in_waiting
                if waiting:
                    data += ser.read(min(waiting, READ_CHUNK))
                self.raw.add(data)
            return data
        except (serial.SerialException, OSError, TypeError) as err:
            # TypeError: pyserial on a closed fd; SerialException: the pty master closed (unplug)
            raise self._io_error(err, "read from") from err

    def read(self, timeout_s: float) -> list[ImuSample]:
        if self.ser is None:
            raise DeviceError(f"{self.uri}: read before open")
        out, self._pending = self._pending, []
        deadline = self.clock.now_s() + timeout_s
        while True:
            data = self._read_bytes(0.0 if out else max(deadline - self.clock.now_s(), 0.0))
            if data:
                out += self.decoder.feed(data, self.clock.now_s())
                continue
            if out or self.clock.now_s() >= deadline:
                return out

    def close(self) -> None:
        if self.ser is not None:
            try:
                self.ser.close()
            except Exception:  # noqa: BLE001  (closing a vanished port must not raise)
                pass
            self.ser = None


class WitMotionSource(SerialStreamSource):
    driver = "drivers.serial.witmotion"
    chip = "WitMotion WT901 (normal protocol)"

    def __init__(self, uri: str, port: str, baud: int = 115200, *, rate_hz: float | None = None,
                 mag_uT_per_lsb: float | None = None, first_packet_timeout_s: float = 2.0, **kw: Any) -> None:
        super().__init__(uri, port, baud, **kw)
        if rate_hz is not None and rate_hz not in wm.RATE_CODES:
            raise DeviceError(f"{uri}: rate={rate_hz:g} Hz not supported (one of "
                              f"{', '.join(f'{r:g}' for r in wm.RATE_CODES)})")
        self.rate_hz = rate_hz
        self.mag_uT_per_lsb = mag_uT_per_lsb
        self.first_packet_timeout_s = first_packet_timeout_s

    def make_decoder(self):
        return wm.WitMotionDecoder(self.stats, period_s=1.0 / self.rate_hz if self.rate_hz else None,
                                   mag_uT_per_lsb=self.mag_uT_per_lsb)

    def _wait(self, cond, timeout_s: float) -> bool:
        deadline = self.clock.now_s() + timeout_s
        while not cond():
            left = deadline - self.clock.now_s()
            if left <= 0:
                return False
            data = self._read_bytes(min(left, 0.05))
            if data:
                self._pending += self.decoder.feed(data, self.clock.now_s())
        return True

    def configure(self) -> None:
        dec = self.decoder
        if not self._wait(lambda: dec.stats.frames_ok > 0, self.first_packet_timeout_s):
            raise DeviceError(f"{self.uri}: no WitMotion packet within {self.first_packet_timeout_s:g} s at "
                              f"{self.baud} baud ({self.stats.bytes_discarded} bytes of garbage): wrong baud "
                              "rate or protocol?")
        if self.rate_hz is not None:
            self.write(wm.command(wm.REG_KEY, wm.KEY_UNLOCK))
            self.write(wm.command(wm.REG_RRATE, wm.RATE_CODES[self.rate_hz]))
            # Samples from before the new rate took effect would look like gaps: let a few arrive at
            # the new rate, then start the time base and the counters afresh.
            self._pending = []
            self._wait(lambda: len(self._pending) >= 3, 1.0 + 3.0 / self.rate_hz)
        if self.mag_uT_per_lsb is None:
            dec.expect_register_reply(wm.REG_MAGTYPE)
            self.write(wm.command(wm.REG_READ, wm.REG_MAGTYPE))
            if self._wait(lambda: wm.REG_MAGTYPE in dec.register_replies, 0.5):
                magtype = dec.register_replies[wm.REG_MAGTYPE]
                dec.mag_uT_per_lsb = self.mag_uT_per_lsb = wm.MAG_UT_PER_LSB.get(magtype)
                self.info.extra["magtype"] = magtype
        dec.timestamper = wm.PacedTimestamper(1.0 / self.rate_hz if self.rate_hz else None)
        dec._pending_drop = 0
        self._pending = []
        self.stats.dropped_samples = self.stats.samples = 0
        self.info.gyro_range_dps, self.info.accel_range_g = 2000.0, 16.0
        self.info.odr_hz = self.rate_hz
        self.info.scale_factors = {"gyro_rad_s_per_lsb": wm.GYRO_RAD_S_PER_LSB,
                                   "accel_m_s2_per_lsb": wm.ACCEL_M_S2_PER_LSB}
        if self.mag_uT_per_lsb is not None:
            self.info.scale_factors["mag_uT_per_lsb"] = self.mag_uT_per_lsb
        else:
            self.info.extra["mag"] = "not reported: MAGTYPE unknown, give mag_uT_per_lsb="


class CsvLinesSource(SerialStreamSource):
    driver = "drivers.serial.csvlines"
    chip = "CSV lines"

    def __init__(self, uri: str, port: str, baud: int = 115200, *, units: dict[str, str] | None = None,
                 **kw: Any) -> None:
        super().__init__(uri, port, baud, **kw)
        self.units = units or {}
        try:
            CsvLinesDecoder(LinkStats(), **self.units)
        except ValueError as err:
            raise DeviceError(f"{uri}: {err}") from err
        self.info.extra["units"] = dict(self.units)

    def make_decoder(self):
        return CsvLinesDecoder(self.stats, **self.units)


def _float_opt(uri: DeviceUri, key: str) -> float | None:
    if key not in uri.options:
        return None
    try:
        return float(uri.options[key])
    except ValueError:
        raise DeviceError(f"{uri.text}: {key}={uri.options[key]!r} is not a number") from None


def open_serial_source(uri: DeviceUri | str, **kw: Any):
    """Build (not open) the Source for a ``serial:`` URI."""
    if isinstance(uri, str):
        uri = parse_uri(uri)
    opts = uri.options
    protocol = opts.get("protocol", "bridge")
    if protocol not in PROTOCOLS:
        raise DeviceError(f"{uri.text}: protocol={protocol!r} unknown (one of {', '.join(PROTOCOLS)})")
    baud_opt = _float_opt(uri, "baud")
    clock = kw.pop("clock", None)
    factory = kw.pop("serial_factory", None)
    if protocol == "bridge":
        from .bridge import BridgeSource  # noqa: PLC0415  (another module's backend, loaded on use)

        extra = {"serial_factory": factory} if factory is not None else {}
        return BridgeSource(uri.target, baud=int(baud_opt or 921600), clock=clock, **extra, **kw)
    if protocol == "witmotion":
        rate = _float_opt(uri, "rate")
        return WitMotionSource(uri.text, uri.target, int(baud_opt or 115200), clock=clock, serial_factory=factory,
                               rate_hz=kw.pop("rate_hz", rate), mag_uT_per_lsb=kw.pop(
                                   "mag_uT_per_lsb", _float_opt(uri, "mag_uT_per_lsb")), **kw)
    units = {k: opts[k] for k in ("time", "accel", "gyro", "mag") if k in opts}
    return CsvLinesSource(uri.text, uri.target, int(baud_opt or 115200), units=units, clock=clock,
                          serial_factory=factory, **kw)
