"""The I2C source: one IMU (and optionally one magnetometer) on a Linux I2C bus -> ``ImuSample``s.

URI ``i2c:BUS:CHIP[+MAGCHIP][@ADDR][?odr=200&gyro_dps=500&accel_g=4&lpf=98&mag_odr=100&mag_addr=0x0d]``,
e.g. ``i2c:1:mpu6050+qmc5883l``, ``i2c:1:mpu9250`` (its AK8963 is used by default; ``+none`` skips
it), ``i2c:1:lsm6dsox+lis3mdl@0x6b``. ``@ADDR`` is the IMU's address; magnetometers use their default
address unless ``mag_addr`` is given.

The same ``I2CSource`` runs on hardware (``smbus2.SMBus(BUS)``, opened in ``open()``) and on the
emulators (a fake bus injected with ``bus=``): only the bus object differs. ``read`` polls the IMU FIFO
(resetting it on overflow and counting the loss), polls the magnetometer's data-ready flag and attaches a
new magnetometer reading to the newest IMU sample, and back-dates every FIFO batch from its read time
(``timestamps.FifoTimestamper``). ``t_s`` is on the injected clock's time base (host monotonic time for
``SystemClock``), strictly increasing.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..clock import Clock, SystemClock
from ..raw import RawTap
from ..errors import BackendUnavailableError, DeviceError
from ..registry import DeviceUri
from ..sample import ImuSample
from ..source import DeviceInfo, LinkStats
from .base import ImuConfig, MagConfig, MagReading
from .chips import BUILTIN_MAG, IMU_CHIPS, MAG_CHIPS, make_chip
from .timestamps import FifoTimestamper
from .transport import I2CTransport

__all__ = ["I2CSpec", "I2CSource", "parse_i2c_target", "open_i2c_source"]


@dataclass(frozen=True)
class I2CSpec:
    bus_id: int | str
    imu: str
    mag: str | None
    addr: int
    mag_addr: int | None


def _int(text: str, what: str, uri: str) -> int:
    try:
        return int(text, 0)
    except ValueError:
        raise DeviceError(f"{uri!r}: {what} {text!r} is not a number") from None


def parse_i2c_target(target: str, options: dict[str, str] | None = None, uri: str = "") -> I2CSpec:
    """``BUS:CHIP[+MAGCHIP][@ADDR]`` -> I2CSpec; DeviceError naming the URI when malformed."""
    options = options or {}
    uri = uri or f"i2c:{target}"
    bus_text, sep, rest = target.partition(":")
    if not sep or not bus_text or not rest:
        raise DeviceError(f"{uri!r}: expected i2c:BUS:CHIP[+MAGCHIP][@ADDR], e.g. i2c:1:mpu6050")
    bus_id: int | str = int(bus_text) if bus_text.isdigit() else bus_text
    chips, _, addr_text = rest.partition("@")
    imu, _, mag = chips.lower().partition("+")
    if imu not in IMU_CHIPS:
        raise DeviceError(f"{uri!r}: unknown IMU {imu!r} (known: {', '.join(sorted(IMU_CHIPS))})")
    if not mag:
        mag = BUILTIN_MAG.get(imu, "")
    if mag == "none":
        mag = ""
    if mag and mag not in MAG_CHIPS:
        raise DeviceError(f"{uri!r}: unknown magnetometer {mag!r} (known: {', '.join(sorted(MAG_CHIPS))})")
    addr = _int(addr_text, "address", uri) if addr_text else IMU_CHIPS[imu].addrs[0]
    if not 0x03 <= addr <= 0x77:
        raise DeviceError(f"{uri!r}: address 0x{addr:02x} is outside the 7-bit range 0x03..0x77")
    mag_addr = None
    if mag:
        mag_addr = _int(options["mag_addr"], "mag_addr", uri) if "mag_addr" in options else \
            MAG_CHIPS[mag].addrs[0]
    return I2CSpec(bus_id, imu, mag or None, addr, mag_addr)


def _float_option(options: dict[str, str], key: str, default: float | None, uri: str) -> float | None:
    if key not in options:
        return default
    try:
        return float(options[key])
    except ValueError:
        raise DeviceError(f"{uri!r}: option {key}={options[key]!r} is not a number") from None


class I2CSource:
    """A Source (drivers.source) over an I2C IMU + optional magnetometer.

    Parameters
    ----------
    spec : bus, chips and addresses.
    bus : an smbus2.SMBus-like object to use instead of opening ``/dev/i2c-BUS`` (emulators, tests);
        the caller keeps ownership.
    clock : time base of ``t_s`` and of the datasheet delays (SystemClock by default).
    imu_config, mag_config : requested rates and ranges (the chip picks its nearest codes).
    mag_mount : optional 3x3 matrix replacing the magnetometer's default ``mat_bs`` (separate
        breakouts mounted rotated relative to the IMU).
    """

    def __init__(self, spec: I2CSpec, *, bus: Any = None, clock: Clock | None = None,
                 imu_config: ImuConfig | None = None, mag_config: MagConfig | None = None,
                 mag_mount: Any = None, uri_text: str = "") -> None:
        self.spec = spec
        self.clock = clock if clock is not None else SystemClock()
        self.imu_config = imu_config or ImuConfig()
        self.mag_config = mag_config or MagConfig()
        self.mag_mount = None if mag_mount is None else np.asarray(mag_mount, dtype=float).reshape(3, 3)
        self._bus = bus
        self._owns_bus = False
        chip = spec.imu + (f"+{spec.mag}" if spec.mag else "")
        self.uri_text = uri_text or f"i2c:{spec.bus_id}:{chip}@0x{spec.addr:02x}"
        self.info = DeviceInfo(uri=self.uri_text, driver="drivers.i2c", chip=chip)
        self.stats = LinkStats()
        self.raw = RawTap("i2c-read")
        self.imu: Any = None
        self.mag: Any = None
        self.mag_overflows = 0
        self.poll_interval_s = 0.01
        self._tr: I2CTransport | None = None
        self._mtr: I2CTransport | None = None
        self._ts: FifoTimestamper | None = None
        self._pending_mag: MagReading | None = None
        self._pending_drop = 0
        self._last_temp: float | None = None

    @property
    def transport(self) -> I2CTransport | None:
        return self._tr

    def open(self) -> None:
        if self._bus is None:
            self._bus = self._open_bus()
            self._owns_bus = True
        try:
            self._configure()
        except BaseException:
            self.close()
            raise

    def _open_bus(self) -> Any:
        try:
            import smbus2
        except ImportError as err:
            raise BackendUnavailableError(f"i2c:{self.spec.bus_id}: smbus2 is not installed: {err}") from err
        path = f"/dev/i2c-{self.spec.bus_id}" if isinstance(self.spec.bus_id, int) else str(self.spec.bus_id)
        try:
            return smbus2.SMBus(self.spec.bus_id if isinstance(self.spec.bus_id, int) else path)
        except FileNotFoundError as err:
            raise DeviceError(f"i2c:{self.spec.bus_id}: {path} not found (is i2c-dev loaded and the bus "
                              "enabled?)") from err
        except PermissionError as err:
            raise DeviceError(f"i2c:{self.spec.bus_id}: {path}: permission denied (add the user to the "
                              "i2c group)") from err
        except OSError as err:
            raise DeviceError(f"i2c:{self.spec.bus_id}: {path}: {err.strerror or err}") from err

    def _configure(self) -> None:
        spec = self.spec
        tr = I2CTransport(self._bus, spec.bus_id, spec.addr, self.clock)
        self._tr = tr
        self.imu = make_chip(IMU_CHIPS[spec.imu])
        s = self.imu.configure(tr, self.imu_config)
        scale = {"gyro_rad_s_per_lsb": s.gyro_lsb_rad_s, "accel_m_s2_per_lsb": s.accel_lsb_m_s2}
        extra: dict[str, Any] = {"addr": spec.addr, "lpf_hz": s.lpf_hz, "codes": dict(s.codes),
                                 "bus": spec.bus_id}
        mag_odr = None
        if spec.mag:
            if BUILTIN_MAG.get(spec.imu) == spec.mag:
                self.imu.enable_bypass(tr)
            assert spec.mag_addr is not None
            self._mtr = tr.at(spec.mag_addr)
            self.mag = make_chip(MAG_CHIPS[spec.mag])
            if self.mag_mount is not None:
                self.mag.mat_bs = self.mag_mount
            ms = self.mag.configure(self._mtr, self.mag_config)
            mag_odr = ms.odr_hz
            scale["mag_uT_per_lsb"] = ms.mag_lsb_uT
            extra.update(mag_addr=spec.mag_addr, mag_odr_hz=ms.odr_hz, mag_range_uT=ms.mag_range_uT,
                         mag_codes=dict(ms.codes), mag_mat_bs=np.asarray(self.mag.mat_bs).tolist())
        self.info = DeviceInfo(uri=self.uri_text, driver="drivers.i2c", chip=self.info.chip,
                               gyro_range_dps=s.gyro_range_dps, accel_range_g=s.accel_range_g,
                               odr_hz=s.odr_hz, scale_factors=scale, extra=extra)
        period = 1.0 / s.odr_hz
        self._ts = FifoTimestamper(period)
        capacity = max(1, self.imu.fifo_size // self.imu.frame_bytes)
        interval = min(0.02, capacity * period / 4)
        if mag_odr:
            interval = min(interval, 0.5 / mag_odr)
        self.poll_interval_s = max(interval, min(period, 0.02))
        tr.tap = self.raw  # from here on every register read is a raw frame (the stream, not the setup)
        if self._mtr is not None:
            self._mtr.tap = self.raw

    def read(self, timeout_s: float) -> list[ImuSample]:
        if self._tr is None:
            raise DeviceError(f"{self.uri_text}: read() before open()")
        deadline = self.clock.now_s() + max(0.0, timeout_s)
        while True:
            out = self._poll()
            now = self.clock.now_s()
            if out or now >= deadline:
                return out
            self.clock.sleep(min(self.poll_interval_s, deadline - now))

    def _poll(self) -> list[ImuSample]:
        assert self._tr is not None and self._ts is not None
        batch, overflowed = self.imu.read_fifo(self._tr)
        if overflowed:
            self.stats.fifo_overflows += 1
            self._ts.restart()
            self._pending_drop = max(self._pending_drop, 1)
        if self.mag is not None and self._mtr is not None:
            reading = self.mag.read(self._mtr)
            if reading is not None:
                if reading.mag_uT is None:
                    self.mag_overflows += 1
                else:
                    self._pending_mag = reading
        host_ns = time.monotonic_ns()
        n = len(batch)
        self.stats.framing_errors += batch.invalid
        if n == 0:
            return []
        t_read = self.clock.now_s()
        if batch.skipped:  # the chip itself dropped frames while full (BMI160 skip frame)
            self.stats.fifo_overflows += 1
            self._ts.restart()
        ts, gap = self._ts.stamp(t_read, n)
        dropped = batch.skipped if batch.skipped else max(self._pending_drop, gap)
        self._pending_drop = 0
        if dropped:
            self.stats.dropped_samples += dropped
        self.stats.samples += n
        self.stats.frames_ok += n
        temps = batch.temp_C
        gyro, accel, t_list = batch.gyro_rad_s.tolist(), batch.accel_m_s2.tolist(), ts.tolist()
        temp_list = temps.tolist() if len(temps) == n else [math.nan] * n
        mag = self._pending_mag
        self._pending_mag = None
        out = []
        last_temp = self._last_temp
        for k in range(n):
            tc = temp_list[k]
            if tc == tc:  # not NaN
                last_temp = tc
            out.append(ImuSample(
                t_s=t_list[k], gyro_rad_s=tuple(gyro[k]), accel_m_s2=tuple(accel[k]),
                mag_uT=mag.mag_uT if (mag is not None and k == n - 1) else None,
                temp_C=last_temp, t_host_ns=host_ns, dropped_before=dropped if k == 0 else 0))
        self._last_temp = last_temp
        return out

    def close(self) -> None:
        if self._owns_bus and self._bus is not None:
            try:
                self._bus.close()
            finally:
                self._bus = None
                self._owns_bus = False
        self._tr = None


def open_i2c_source(uri: DeviceUri, *, bus: Any = None, clock: Clock | None = None, **kw: Any) -> I2CSource:
    """Build (not yet open) the I2CSource for ``i2c:BUS:CHIP[+MAGCHIP][@ADDR][?options]``.

    Options (URI query or keyword): odr, gyro_dps, accel_g, lpf, mag_odr, mag_range_uT. Keywords
    ``imu_config`` / ``mag_config`` / ``mag_mount`` pass through to I2CSource.
    """
    text = uri.text or f"i2c:{uri.target}"
    opts = {**uri.options, **{k: str(v) for k, v in kw.items()
                              if k in ("odr", "gyro_dps", "accel_g", "lpf", "mag_odr", "mag_range_uT",
                                       "mag_addr")}}
    spec = parse_i2c_target(uri.target, opts, text)
    d_imu, d_mag = ImuConfig(), MagConfig()
    imu_config = kw.get("imu_config") or ImuConfig(
        odr_hz=_float_option(opts, "odr", d_imu.odr_hz, text),
        gyro_range_dps=_float_option(opts, "gyro_dps", d_imu.gyro_range_dps, text),
        accel_range_g=_float_option(opts, "accel_g", d_imu.accel_range_g, text),
        lpf_hz=_float_option(opts, "lpf", d_imu.lpf_hz, text))
    mag_config = kw.get("mag_config") or MagConfig(
        odr_hz=_float_option(opts, "mag_odr", d_mag.odr_hz, text),
        range_uT=_float_option(opts, "mag_range_uT", d_mag.range_uT, text))
    return I2CSource(spec, bus=bus, clock=clock, imu_config=imu_config, mag_config=mag_config,
                     mag_mount=kw.get("mag_mount"), uri_text=text)
