"""Serial sources: ``serial:PORT[?baud=N&protocol=bridge|witmotion|csv&...]``.

``open_serial_source(uri, **kw)`` dispatches on ``protocol`` (default ``bridge``):

* ``bridge``: :class:`drivers.serial.bridge.BridgeSource` (our dev-board protocol, imported lazily);
  default 921600 baud.
* ``witmotion``: :class:`WitMotionSource`; without ``baud=`` the rate is probed (9600 factory,
  115200, ...). Options: ``rate=HZ`` (raises BAUD if the wire needs it, writes RRATE, then SAVE so it
  persists; ``save=0`` keeps it in RAM only), ``mag_uT_per_lsb=K`` (else the MAGTYPE register is read).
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
    """WitMotion module on a serial port (decoder: :mod:`drivers.serial.witmotion`).

    ``baud=None`` (the default) probes: the port is opened at each rate of ``wm.PROBE_BAUDS`` in turn
    (9600 = factory, 115200 = USB-enclosed modules, ...), a register read is sent, and the first rate
    at which ``PROBE_PACKETS`` checksummed 0x55 packets arrive is kept (the official SDK's
    ``AutoScanSensor``, Linux_C/normal/main.c). A port at the wrong rate reads garbage that fails the
    checksums. A given ``baud`` is used as is.

    ``rate_hz``: the output rate wanted. The module's RSW/RRATE/BAUD are read back first (``FF AA 27
    02 00``); when the baud rate cannot carry the rate (11 bytes per packet type, 25 % headroom) BAUD
    is raised to 115200 (or the next rate that can) and the port follows (wit_c_sdk.c WitSetUartBaud:
    unlock, write BAUD, wait 500 ms, re-open); then RRATE is written; if anything changed and
    ``save`` is true, SAVE (``FF AA 00 00 00``) stores it in flash so the next power-up starts there.
    The rate that actually arrives is measured: firmware that applies RRATE only at power-up (HWT905
    datasheet 5.2.9) gives a DeviceError saying the setting is saved and the module needs a power cycle.
    """

    driver = "drivers.serial.witmotion"
    chip = "WitMotion WT901 (normal protocol)"
    PROBE_PACKETS = 2
    PROBE_WINDOW_S = 0.35  # 3 cycles at the factory 10 Hz, plus the register-read reply
    BAUD_SWITCH_S = 0.5  # wit_c_sdk.c WitSetUartBaud waits 500 ms after the BAUD write
    COMMAND_GAP_S = 0.01  # wit_c_sdk.c waits 10 ms between the unlock and the write

    def __init__(self, uri: str, port: str, baud: int | None = None, *, rate_hz: float | None = None,
                 mag_uT_per_lsb: float | None = None, first_packet_timeout_s: float = 2.0,
                 save: bool = True, **kw: Any) -> None:
        super().__init__(uri, port, baud if baud is not None else wm.PROBE_BAUDS[0], **kw)
        if rate_hz is not None and rate_hz not in wm.RATE_CODES:
            raise DeviceError(f"{uri}: rate={rate_hz:g} Hz not supported (one of "
                              f"{', '.join(f'{r:g}' for r in wm.RATE_CODES)})")
        if baud is not None and baud not in wm.BAUD_CODES:
            raise DeviceError(f"{uri}: baud={baud} not a WitMotion rate (one of "
                              f"{', '.join(str(b) for b in wm.BAUD_CODES)})")
        self.probe = baud is None
        self.rate_hz = rate_hz
        self.mag_uT_per_lsb = mag_uT_per_lsb
        self.first_packet_timeout_s = first_packet_timeout_s
        self.save = save
        self.saved = False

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

    def _pause(self, duration_s: float) -> None:
        self._wait(lambda: False, duration_s)

    def _set_host_baud(self, baud: int) -> None:
        serial = _serial_module()
        try:
            self.ser.baudrate = baud
            self.ser.reset_input_buffer()
        except (serial.SerialException, OSError, ValueError) as err:
            raise DeviceError(f"{self.uri}: cannot set {self.port} to {baud} baud ({err})") from err
        self.baud = baud
        self.decoder = self.make_decoder()  # a fresh parser: no half packet from the old rate
        self._pending = []

    def _packets_at(self, baud: int, window_s: float) -> bool:
        """Port at ``baud``: do PROBE_PACKETS checksummed packets arrive within ``window_s``?

        A register read is sent at the start and half-way (the SDK's AutoScanSensor sends WitReadReg
        twice per rate): a module whose RRATE is 'none' or 'single' answers only those."""
        self._set_host_baud(baud)
        ok0 = self.stats.frames_ok
        enough = lambda: self.stats.frames_ok - ok0 >= self.PROBE_PACKETS  # noqa: E731
        for _ in range(2):
            self.write(wm.command(wm.REG_READ, wm.REG_RSW))
            if self._wait(enough, 0.5 * window_s):
                return True
        return False

    def _find_baud(self) -> None:
        if not self.probe:
            if not self._wait(lambda: self.decoder.stats.frames_ok > 0, self.first_packet_timeout_s):
                raise DeviceError(f"{self.uri}: no WitMotion packet within {self.first_packet_timeout_s:g} s at "
                                  f"{self.baud} baud ({self.stats.bytes_discarded} bytes of garbage): wrong baud "
                                  "rate or protocol?")
            return
        for baud in wm.PROBE_BAUDS:
            if self._packets_at(baud, self.PROBE_WINDOW_S):
                self.info.extra["baud_probed"] = baud
                return
        raise DeviceError(f"{self.uri}: no WitMotion packet on {self.port} at any of "
                          f"{', '.join(str(b) for b in wm.PROBE_BAUDS)} baud ({self.stats.bytes_discarded} bytes "
                          "of garbage): check wiring (TX/RX crossed?) and protocol")

    def _read_registers(self, reg: int, timeout_s: float = 0.5) -> dict[int, int] | None:
        """``FF AA 27 reg 00`` -> the 4 registers from ``reg`` (0x5F reply), or None."""
        dec = self.decoder
        for k in range(4):
            dec.register_replies.pop(reg + k, None)
        dec.expect_register_reply(reg)
        self.write(wm.command(wm.REG_READ, reg))
        if not self._wait(lambda: reg in dec.register_replies, timeout_s):
            return None
        return {reg + k: dec.register_replies[reg + k] for k in range(4)}

    def _write_reg(self, reg: int, value: int) -> None:
        self.write(wm.command(wm.REG_KEY, wm.KEY_UNLOCK))  # ignored by firmware without the lock
        self._pause(self.COMMAND_GAP_S)
        self.write(wm.command(reg, value))
        self._pause(self.COMMAND_GAP_S)

    def _measure_rate_hz(self, n: int, timeout_s: float) -> float | None:
        """Mean gyro-packet rate over ``n`` samples, from host arrival times."""
        self._pending = []
        self._wait(lambda: len(self._pending) >= n, timeout_s)
        s = self._pending
        if len(s) < 2:
            return None
        span = (s[-1].t_host_ns - s[0].t_host_ns) * 1e-9
        return (len(s) - 1) / span if span > 0 else None

    def _set_rate(self, regs: dict[int, int] | None) -> None:
        rate = self.rate_hz
        assert rate is not None
        rsw = regs.get(wm.REG_RSW, 0x1E) if regs else 0x1E
        changed = False
        if not wm.baud_carries(self.baud, rate, rsw):
            # 115200 first (the enclosed modules' default, any adapter does it); the SDK's
            # WitSetUartBaud accepts codes 4800..230400 only
            new = next((b for b in (115200, 230400) if wm.baud_carries(b, rate, rsw)), None)
            if new is None:
                raise DeviceError(f"{self.uri}: {rate:g} Hz of {wm.cycle_bytes(rsw)} bytes per cycle needs more "
                                  "than 230400 baud: enable fewer packet types (RSW)")
            self._write_reg(wm.REG_BAUD, wm.BAUD_CODES[new])
            self._pause(self.BAUD_SWITCH_S)
            if not self._packets_at(new, self.first_packet_timeout_s):
                raise DeviceError(f"{self.uri}: the module did not answer at {new} baud after the BAUD write "
                                  f"(was {self.baud}); it may need a power cycle")
            changed = True
        if regs is None or regs.get(wm.REG_RRATE) != wm.RATE_CODES[rate]:
            self._write_reg(wm.REG_RRATE, wm.RATE_CODES[rate])
            changed = True
        if changed and self.save:
            self._write_reg(wm.REG_SAVE, wm.SAVE_PARAM)
            self.saved = True
        # Samples from before the new rate took effect would look like gaps: measure the rate that
        # arrives now, then start the time base and the counters afresh.
        n = 8
        got = self._measure_rate_hz(n, 1.0 + 2.0 * n / rate)
        self.info.extra["measured_rate_hz"] = got
        if got is None or got < 0.7 * rate:
            saved = ("saved to flash" if self.saved else "not saved (save=0)") if changed else "already set"
            raise DeviceError(f"{self.uri}: asked {rate:g} Hz, the module sends "
                              f"{'nothing' if got is None else f'{got:.1f} Hz'} at {self.baud} baud; RRATE is "
                              f"{saved}: power-cycle the module (some firmware, e.g. HWT905, applies RRATE only "
                              "at power-up), then open it again")

    def configure(self) -> None:
        self._find_baud()
        regs = self._read_registers(wm.REG_RSW)
        if regs is not None:
            self.info.extra["registers"] = {"RSW": regs[wm.REG_RSW], "RRATE": regs[wm.REG_RRATE],
                                            "BAUD": regs[wm.REG_BAUD]}
        if self.rate_hz is not None:
            self._set_rate(regs)
        elif regs is not None:  # keep the module's rate if the wire carries it
            hz = next((h for h, c in wm.RATE_CODES.items() if c == regs[wm.REG_RRATE]), None)
            if hz is not None and wm.baud_carries(self.baud, hz, regs[wm.REG_RSW]):
                self.rate_hz = hz
        dec = self.decoder
        if self.mag_uT_per_lsb is None:
            mt = self._read_registers(wm.REG_MAGTYPE)
            if mt is not None:
                magtype = mt[wm.REG_MAGTYPE]
                dec.mag_uT_per_lsb = self.mag_uT_per_lsb = wm.MAG_UT_PER_LSB.get(magtype)
                self.info.extra["magtype"] = magtype
        dec.timestamper = wm.PacedTimestamper(1.0 / self.rate_hz if self.rate_hz else None)
        dec._pending_drop = 0
        dec._acc = None
        self._pending = []
        # the garbage read while probing and switching rates says nothing about the link: keep it
        # in info, count the stream from here
        self.info.extra["setup_bytes_discarded"] = self.stats.bytes_discarded
        self.info.extra["setup_crc_errors"] = self.stats.crc_errors
        self.stats.dropped_samples = self.stats.samples = 0
        self.stats.bytes_discarded = self.stats.crc_errors = 0
        self.info.extra["baud"] = self.baud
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
        save = opts.get("save", "1") not in ("0", "false", "no")
        return WitMotionSource(uri.text, uri.target, int(baud_opt) if baud_opt else None, clock=clock,
                               serial_factory=factory, rate_hz=kw.pop("rate_hz", rate), save=kw.pop("save", save),
                               mag_uT_per_lsb=kw.pop("mag_uT_per_lsb", _float_opt(uri, "mag_uT_per_lsb")), **kw)
    units = {k: opts[k] for k in ("time", "accel", "gyro", "mag") if k in opts}
    return CsvLinesSource(uri.text, uri.target, int(baud_opt or 115200), units=units, clock=clock,
                          serial_factory=factory, **kw)
