"""WitMotion WT901 / JY901 / HWT901B "normal protocol": 11-byte 0x55 packets (devices.md 14.1).

Packet: ``0x55, type, 4 x s16 LE, checksum`` with checksum = low byte of the sum of bytes 0..9.
Types decoded: 0x51 accel (+/-16 g) + temperature (/100 degC), 0x52 gyro (+/-2000 deg/s), 0x53 angle
(kept as the last value, not a sample field), 0x54 magnetometer (raw LSB; uT per LSB from the
MAGTYPE register 0x72, WitMotion SDK ``GetMagToUt``), 0x5F register read reply. Other valid types
(0x50 time, 0x55..0x5A) are checked and skipped.

Resync (the official SDK's rule): drop bytes until 0x55; a type outside 0x50..0x5A/0x5F or a bad
checksum drops only that first byte and rescans, so a lost or corrupted byte costs at most the packet
it hit. Counted in LinkStats: ``bytes_discarded`` (every byte not in a good packet),
``crc_errors`` (candidate packets with a bad checksum), ``frames_ok``.

Samples: one per gyro packet, with the accel/temperature packet of the same output cycle (0x51 comes
before 0x52); the magnetometer packet comes after the gyro, so it rides on the next sample
(``mag_uT`` is set only on samples that carry a new reading). A cycle whose gyro or accel packet was
lost is a dropped sample (``dropped_samples``, ``dropped_before``).

Body frame = the module's printed axes (accel, gyro and mag share them). The module has no sample
clock in these packets, so times come from :class:`PacedTimestamper` (host arrival, smoothed).

Configuration facts used by the source (:class:`drivers.serial.source.WitMotionSource`): factory
units ship at 9600 baud and 10 Hz (HWT905-TTL datasheet 5.2.9 RRATE "0x06:10Hz(default)", 5.2.10
BAUD "0x02:9600(default)"; WT901 manual 2.4.2); RRATE 0x03, BAUD 0x04, SAVE 0x00 (value 0 = save to flash, 0xFF = reboot),
KEY 0x69 = 0xB588 unlocks writes on newer firmware (REG.h; wit_c_sdk.c WitWriteReg/WitSetUartBaud/
WitSetOutputRate). The official examples find the baud rate by trying each one and keeping the one at
which a valid packet arrives (Linux_C/normal/main.c and wit_c_sdk_normal.ino ``AutoScanSensor``: send
a register read, wait 200 ms, feed the bytes to the checksummed parser).
"""

from __future__ import annotations

import math
import struct

from ..sample import ImuSample
from ..source import LinkStats

__all__ = ["WitMotionDecoder", "PacedTimestamper", "packet", "command", "MAG_UT_PER_LSB", "RATE_CODES",
           "BAUD_CODES", "VALID_TYPES", "PROBE_BAUDS", "FACTORY_BAUD", "FACTORY_RATE_HZ", "cycle_bytes",
           "baud_carries"]

G0_M_S2 = 9.80665
DEG_TO_RAD = math.pi / 180.0
ACCEL_M_S2_PER_LSB = 16.0 / 32768.0 * G0_M_S2
GYRO_RAD_S_PER_LSB = 2000.0 / 32768.0 * DEG_TO_RAD
VALID_TYPES = frozenset(range(0x50, 0x5B)) | {0x5F}
# MAGTYPE (register 0x72) -> uT per LSB (WitMotion SDK DipSensorMagHelper.GetMagToUt; partial table).
MAG_UT_PER_LSB = {2: 0.15, 3: 0.013, 4: 0.058, 5: 0.098, 6: 1.0 / 150.0, 7: 0.02}
RATE_CODES = {0.2: 1, 0.5: 2, 1: 3, 2: 4, 5: 5, 10: 6, 20: 7, 50: 8, 100: 9, 125: 0x0A, 200: 0x0B}
BAUD_CODES = {4800: 1, 9600: 2, 19200: 3, 38400: 4, 57600: 5, 115200: 6, 230400: 7, 460800: 8, 921600: 9}
REG_KEY, KEY_UNLOCK, REG_RSW, REG_RRATE, REG_READ, REG_MAGTYPE = 0x69, 0xB588, 0x02, 0x03, 0x27, 0x72
REG_SAVE, SAVE_PARAM, SAVE_REBOOT, REG_BAUD = 0x00, 0x0000, 0x00FF, 0x04
FACTORY_BAUD, FACTORY_RATE_HZ = 9600, 10.0
# Probe order: the factory rate, the USB-enclosed modules' 115200, then the others fastest first
# (the SDK's AutoScanSensor tries 4800..921600 in ascending order; the two common ones go first here).
PROBE_BAUDS = (9600, 115200, 230400, 460800, 921600, 57600, 38400, 19200, 4800)
UART_MARGIN = 1.25  # a rate needs 25 % headroom on the wire (start/stop bits are counted already)

_WORDS = struct.Struct("<4h")


def cycle_bytes(rsw: int) -> int:
    """Bytes per output cycle for an RSW output mask: 11 per enabled packet type (0x50.. = bit 0..)."""
    return 11 * bin(rsw & 0x7FF).count("1")


def baud_carries(baud: int, rate_hz: float, rsw: int) -> bool:
    """Whether ``baud`` (8N1: 10 bits a byte) carries ``rate_hz`` cycles of ``rsw`` with headroom."""
    return baud / 10.0 >= UART_MARGIN * rate_hz * cycle_bytes(rsw)


def packet(ptype: int, words) -> bytes:
    """Encode one packet (used by the emulator and the tests)."""
    body = bytes([0x55, ptype]) + _WORDS.pack(*words)
    return body + bytes([sum(body) & 0xFF])


def command(reg: int, value: int) -> bytes:
    """Host -> module command ``FF AA reg dataL dataH``."""
    return bytes([0xFF, 0xAA, reg, value & 0xFF, (value >> 8) & 0xFF])


class PacedTimestamper:
    """Times for a stream without a device clock (pure; host times are given).

    A sample's host receive time is an upper bound of its true time (bytes arrive after the fact,
    USB-serial adapters deliver bursts). The model ``t_k = t_{k-1} + P`` is kept at the lower envelope
    of the host times: never after the receive time (clamped if it would be), and moved later by half
    the smallest host lead seen over each window of 50 samples (spread over the next window), which
    also absorbs a small rate mismatch. A host gap of more than 3 periods re-anchors the model and
    counts the missing samples. ``P`` is the configured period, or learned from the mean host
    inter-arrival time of the first 200 samples.
    """

    WINDOW = 50

    def __init__(self, period_s: float | None = None) -> None:
        self.period_s = period_s
        self._learn = period_s is None
        self._last: float | None = None
        self._first_host = 0.0
        self._n = 0
        self._win_min = math.inf
        self._win_n = 0
        self._step = 0.0

    def stamp(self, host_s: float) -> tuple[float, int]:
        if self._last is None:
            self._last, self._first_host, self._n = host_s, host_s, 1
            return host_s, 0
        self._n += 1
        if self._learn and self._n <= 200 and host_s > self._first_host:
            self.period_s = (host_s - self._first_host) / (self._n - 1)
        p = self.period_s
        dropped = 0
        if p is None or p <= 0:
            t = max(host_s, self._last + 1e-6)
        else:
            pred = self._last + p + self._step
            lead = host_s - pred
            if lead > 3 * p and not (self._learn and self._n < 20):
                dropped = max(0, round((host_s - self._last) / p) - 1)
                t = host_s
                self._win_min, self._win_n, self._step = math.inf, 0, 0.0
            elif lead < 0:
                t = max(host_s, self._last + 0.25 * p)
                self._win_min = 0.0
            else:
                t = pred
                self._win_min = min(self._win_min, lead)
            self._win_n += 1
            if self._win_n >= self.WINDOW:
                self._step = 0.5 * self._win_min / self.WINDOW if math.isfinite(self._win_min) else 0.0
                self._win_min, self._win_n = math.inf, 0
        self._last = t
        return t, dropped


class WitMotionDecoder:
    """Stream decoder: ``feed(bytes, host_s) -> list[ImuSample]`` (pure: no I/O, no clock)."""

    def __init__(self, stats: LinkStats, *, period_s: float | None = None, mag_uT_per_lsb: float | None = None) -> None:
        self.stats = stats
        self.timestamper = PacedTimestamper(period_s)
        self.mag_uT_per_lsb = mag_uT_per_lsb
        self._buf = b""
        self._acc: tuple | None = None
        self._temp: float | None = None
        self._mag: tuple | None = None
        self._pending_drop = 0
        self.register_replies: dict[int, int] = {}
        self._angle_raw: tuple | None = None
        self._seq = 0

    def feed(self, data: bytes, host_s: float) -> list[ImuSample]:
        buf = self._buf + data if self._buf else bytes(data)
        n = len(buf)
        i = 0
        out: list[ImuSample] = []
        find, unpack, valid = buf.find, _WORDS.unpack_from, VALID_TYPES
        ok = discarded = crc = 0
        ka = ACCEL_M_S2_PER_LSB
        while True:
            j = find(0x55, i)
            if j < 0:
                discarded += n - i
                i = n
                break
            discarded += j - i
            if n - j < 11:
                i = j
                break
            ptype = buf[j + 1]
            if ptype not in valid:
                discarded += 1
                i = j + 1
                continue
            if sum(buf[j:j + 10]) & 0xFF != buf[j + 10]:
                crc += 1
                discarded += 1
                i = j + 1
                continue
            w = unpack(buf, j + 2)
            i = j + 11
            ok += 1
            if ptype == 0x52:
                s = self._gyro(w, host_s)
                if s is not None:
                    out.append(s)
            elif ptype == 0x51:
                if self._acc is not None:  # previous cycle's gyro packet was lost
                    self._drop()
                self._acc = (w[0] * ka, w[1] * ka, w[2] * ka)
                self._temp = w[3] / 100.0
            elif ptype == 0x54:
                k = self.mag_uT_per_lsb
                if k is not None:
                    self._mag = (w[0] * k, w[1] * k, w[2] * k)
            elif ptype == 0x53:
                self._angle_raw = w
            elif ptype == 0x5F:
                reg = self._last_read_reg
                if reg is not None:
                    for k in range(4):
                        self.register_replies[reg + k] = w[k] & 0xFFFF
        stats = self.stats
        stats.frames_ok += ok
        stats.bytes_discarded += discarded
        stats.crc_errors += crc
        self._buf = buf[i:]
        return out

    _last_read_reg: int | None = None

    @property
    def angle_deg(self) -> tuple[float, float, float] | None:
        """The module's own roll, pitch, yaw (deg) from the last 0x53 packet."""
        w = self._angle_raw
        return None if w is None else (w[0] / 32768.0 * 180.0, w[1] / 32768.0 * 180.0, w[2] / 32768.0 * 180.0)

    def expect_register_reply(self, reg: int) -> None:
        self._last_read_reg = reg

    def _drop(self) -> None:
        self._pending_drop += 1
        self.stats.dropped_samples += 1

    def _gyro(self, w, host_s: float) -> ImuSample | None:
        acc = self._acc
        if acc is None:  # this cycle's accel packet was lost
            self._drop()
            return None
        self._acc = None
        t_s, gap = self.timestamper.stamp(host_s)
        if gap:
            self.stats.dropped_samples += gap
        dropped = self._pending_drop + gap
        self._pending_drop = 0
        mag, self._mag = self._mag, None
        self._seq += 1
        self.stats.samples += 1
        k = GYRO_RAD_S_PER_LSB
        return ImuSample(t_s=t_s, gyro_rad_s=(w[0] * k, w[1] * k, w[2] * k), accel_m_s2=acc, mag_uT=mag,
                         temp_C=self._temp, t_host_ns=int(host_s * 1e9), seq=self._seq, dropped_before=dropped)
