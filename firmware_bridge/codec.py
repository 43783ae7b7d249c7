"""Bridge wire protocol v1 (``PROTOCOL.md``): COBS framing, CRC-32, message codecs, stream decoder.

This module is pure: no I/O, no threads, no clocks. The host receive time, when a caller has one, is
passed in as an argument. It owns the byte layout of every message; ``drivers/serial/bridge.py`` turns
decoded frames into ``ImuSample``s and ``firmware_bridge/c/`` produces the same bytes (checked against
the shared vectors in ``firmware_bridge/vectors/``).

Frame on the wire: ``COBS(header || payload || crc32_le(header || payload)) || 0x00``.
"""

from __future__ import annotations

import math
import struct
import zlib
from dataclasses import dataclass, field
from enum import IntEnum
from typing import ClassVar, Union

__all__ = [
    "PROTOCOL_VERSION", "MAX_FRAME_BYTES", "MAX_PAYLOAD_BYTES", "MAX_ENCODED_BYTES", "MAX_BATCH",
    "HEADER_BYTES", "CRC_BYTES", "MsgType", "HelloFlags", "ReplyResult", "DeviceState", "FrameError",
    "cobs_encode", "cobs_decode", "crc32", "axis_code", "Hello", "ImuBatch", "Status", "Reply",
    "RequestHello", "Start", "Stop", "SetOdr", "SetRanges", "Message", "Frame", "encode_frame",
    "encode_message", "decode_frame", "DeviceClock", "FrameDecoder",
]

PROTOCOL_VERSION = 1
HEADER = struct.Struct("<BBHI")  # version, msg_type, seq, device_time_us
HEADER_BYTES = HEADER.size  # 8
CRC_BYTES = 4
MAX_FRAME_BYTES = 512  # decoded: header + payload + CRC
MAX_PAYLOAD_BYTES = MAX_FRAME_BYTES - HEADER_BYTES - CRC_BYTES  # 500
MAX_ENCODED_BYTES = MAX_FRAME_BYTES + 1 + MAX_FRAME_BYTES // 254  # 515, delimiter not counted
IMU_BATCH_HEAD = struct.Struct("<BBH")  # n, content flags, period_us
MAX_BATCH = (MAX_PAYLOAD_BYTES - IMU_BATCH_HEAD.size) // 20  # 24 samples with mag and temperature

_U32 = 1 << 32
_HOST_RESOLVES_NS = 2_000_000_000_000  # 2000 s of host silence (< 2^31 us): count wraps by host time
_CRC = struct.Struct("<I")


class MsgType(IntEnum):
    HELLO = 0x01
    IMU_BATCH = 0x02
    STATUS = 0x03
    REPLY = 0x04
    REQUEST_HELLO = 0x10
    START = 0x11
    STOP = 0x12
    SET_ODR = 0x13
    SET_RANGES = 0x14


class HelloFlags(IntEnum):
    BOOT = 0x01  # first HELLO since reset: sequence and device clock restart
    STREAMING = 0x02
    HAS_MAG = 0x04
    HAS_TEMP = 0x08


class ReplyResult(IntEnum):
    OK = 0
    BAD_LENGTH = 1
    BAD_VALUE = 2
    UNKNOWN_COMMAND = 3
    SENSOR_ERROR = 4


class DeviceState(IntEnum):
    IDLE = 0
    STREAMING = 1
    SENSOR_ERROR = 2


class FrameError(ValueError):
    """One chunk between delimiters is not a valid frame; ``kind`` is ``"crc"`` or ``"framing"``."""

    def __init__(self, kind: str, message: str) -> None:
        super().__init__(message)
        self.kind = kind


# --------------------------------------------------------------------------------------- COBS, CRC


def cobs_encode(data: bytes) -> bytes:
    """COBS-encode ``data`` (Cheshire & Baker 1999); the result has no 0x00 and no delimiter."""
    out = bytearray()
    chunks = bytes(data).split(b"\x00")
    last = len(chunks) - 1
    for i, block in enumerate(chunks):
        while len(block) >= 254:
            out.append(0xFF)
            out += block[:254]
            block = block[254:]
            if not block and i == last:
                return bytes(out)
        out.append(len(block) + 1)
        out += block
    return bytes(out)


def cobs_decode(encoded: bytes) -> bytes:
    """Inverse of ``cobs_encode``; raises ``FrameError("framing", ...)`` on malformed input.

    Each code byte after the first sits exactly where the decoded data has its next zero (or
    nothing, after a 0xFF block), so decoding rewrites those bytes in place and drops the first.
    """
    if b"\x00" in encoded:
        raise FrameError("framing", "COBS: zero byte inside a frame")
    n = len(encoded)
    if n == 0:
        return b""
    out = bytearray(encoded)
    drop = None
    i = 0
    while True:
        code = encoded[i]
        j = i + code
        if j >= n:
            if j > n:
                raise FrameError("framing", "COBS: not enough input bytes for length code")
            break
        if code == 0xFF:
            if drop is None:
                drop = []
            drop.append(j)
        else:
            out[j] = 0
        i = j
    if drop:
        for j in reversed(drop):
            del out[j]
    del out[0]
    return bytes(out)


def crc32(data: bytes) -> int:
    """CRC-32/ISO-HDLC (zlib): poly 0x04C11DB7 reflected, init and xorout 0xFFFFFFFF; check 0xCBF43926."""
    return zlib.crc32(data) & 0xFFFFFFFF


def axis_code(sensor_axis: int, negate: bool) -> int:
    """Axis-map byte: bits 1:0 = sensor axis (0 x, 1 y, 2 z) feeding this body axis, bit 7 = negate."""
    return (sensor_axis & 0x03) | (0x80 if negate else 0)


# ------------------------------------------------------------------------------------- messages


def _cstr(text: str, size: int) -> bytes:
    raw = text.encode("ascii")
    if len(raw) > size:
        raise ValueError(f"{text!r} is longer than {size} bytes")
    return raw.ljust(size, b"\x00")


def _uncstr(raw: bytes) -> str:
    return raw.split(b"\x00", 1)[0].decode("ascii", errors="replace")


@dataclass(frozen=True, slots=True)
class Hello:
    """Device info (device -> host): sent at boot, on REQUEST_HELLO and after every config change.

    Physical value = raw count * scale (temperature: raw * temp_scale_C + temp_offset_C). Axis maps
    give, for body axes x, y, z, the sensor axis and sign (see ``axis_code``).
    """

    MSG_TYPE: ClassVar[MsgType] = MsgType.HELLO
    LAYOUT: ClassVar[struct.Struct] = struct.Struct("<BBBB16s8sBBHHHffffff3s3s")

    fw_version: tuple[int, int, int]
    flags: int
    chip: str
    fw_git: str
    who_am_i: int
    samples_per_frame: int
    gyro_range_dps: int
    accel_range_g: int
    mag_range_uT: int
    odr_hz: float
    gyro_scale_rad_s: float  # rad/s per LSB
    accel_scale_m_s2: float  # m/s^2 per LSB
    mag_scale_uT: float  # uT per LSB, 0 when there is no magnetometer
    temp_scale_C: float  # degC per LSB
    temp_offset_C: float  # degC at raw 0
    axis_map: tuple[int, int, int] = (0, 1, 2)
    mag_axis_map: tuple[int, int, int] = (0, 1, 2)

    def pack(self) -> bytes:
        return self.LAYOUT.pack(
            *self.fw_version, self.flags, _cstr(self.chip, 16), _cstr(self.fw_git, 8), self.who_am_i,
            self.samples_per_frame, self.gyro_range_dps, self.accel_range_g, self.mag_range_uT,
            self.odr_hz, self.gyro_scale_rad_s, self.accel_scale_m_s2, self.mag_scale_uT,
            self.temp_scale_C, self.temp_offset_C, bytes(self.axis_map), bytes(self.mag_axis_map))

    @classmethod
    def unpack(cls, payload: bytes) -> Hello:
        v = cls.LAYOUT.unpack(payload)
        for code in v[17] + v[18]:
            if code & 0x7C or code & 0x03 == 3:
                raise FrameError("framing", f"HELLO: bad axis-map byte 0x{code:02X}")
        return cls((v[0], v[1], v[2]), v[3], _uncstr(v[4]), _uncstr(v[5]), *v[6:17],
                   tuple(v[17]), tuple(v[18]))


@dataclass(frozen=True, slots=True)
class ImuBatch:
    """n consecutive samples, ``period_us`` apart; the header's device_time_us is the first sample's.

    ``records`` holds one tuple of raw s16 counts per sample, in the order
    (ax, ay, az, gx, gy, gz[, mx, my, mz][, temp]), sensor axes.
    """

    MSG_TYPE: ClassVar[MsgType] = MsgType.IMU_BATCH
    HAS_MAG: ClassVar[int] = 0x01
    HAS_TEMP: ClassVar[int] = 0x02

    period_us: int
    has_mag: bool
    has_temp: bool
    records: tuple[tuple[int, ...], ...]

    @staticmethod
    def record_struct(has_mag: bool, has_temp: bool) -> struct.Struct:
        return _RECORDS[(bool(has_mag), bool(has_temp))]

    def pack(self) -> bytes:
        rec = self.record_struct(self.has_mag, self.has_temp)
        flags = (self.HAS_MAG if self.has_mag else 0) | (self.HAS_TEMP if self.has_temp else 0)
        head = IMU_BATCH_HEAD.pack(len(self.records), flags, self.period_us)
        return head + b"".join(rec.pack(*r) for r in self.records)

    @classmethod
    def unpack(cls, payload: bytes) -> ImuBatch:
        if len(payload) < IMU_BATCH_HEAD.size:
            raise FrameError("framing", "IMU_BATCH: payload shorter than its head")
        n, flags, period_us = IMU_BATCH_HEAD.unpack_from(payload)
        if flags & ~0x03:
            raise FrameError("framing", f"IMU_BATCH: unknown content flags 0x{flags:02X}")
        has_mag, has_temp = bool(flags & cls.HAS_MAG), bool(flags & cls.HAS_TEMP)
        rec = _RECORDS[(has_mag, has_temp)]
        if n == 0 or n > MAX_BATCH or period_us == 0 or len(payload) != 4 + n * rec.size:
            raise FrameError("framing", f"IMU_BATCH: n={n}, period {period_us} us, {len(payload)} B")
        return cls(period_us, has_mag, has_temp, tuple(rec.iter_unpack(payload[4:])))


_RECORDS = {
    (False, False): struct.Struct("<6h"),
    (False, True): struct.Struct("<7h"),
    (True, False): struct.Struct("<9h"),
    (True, True): struct.Struct("<10h"),
}


@dataclass(frozen=True, slots=True)
class Status:
    """Device counters since boot (device -> host), sent every second and after each FIFO overflow."""

    MSG_TYPE: ClassVar[MsgType] = MsgType.STATUS
    LAYOUT: ClassVar[struct.Struct] = struct.Struct("<IIIHBB")

    dropped_samples: int
    fifo_overflows: int
    frames_sent: int
    rx_errors: int
    state: int

    def pack(self) -> bytes:
        return self.LAYOUT.pack(self.dropped_samples, self.fifo_overflows, self.frames_sent,
                                self.rx_errors, self.state, 0)

    @classmethod
    def unpack(cls, payload: bytes) -> Status:
        v = cls.LAYOUT.unpack(payload)
        return cls(*v[:5])


@dataclass(frozen=True, slots=True)
class Reply:
    """Answer to one command (device -> host); ``value`` is the applied ODR in Hz for SET_ODR."""

    MSG_TYPE: ClassVar[MsgType] = MsgType.REPLY
    LAYOUT: ClassVar[struct.Struct] = struct.Struct("<BBHf")

    cmd_type: int
    result: int
    cmd_seq: int
    value: float = 0.0

    def pack(self) -> bytes:
        return self.LAYOUT.pack(self.cmd_type, self.result, self.cmd_seq, self.value)

    @classmethod
    def unpack(cls, payload: bytes) -> Reply:
        return cls(*cls.LAYOUT.unpack(payload))


@dataclass(frozen=True, slots=True)
class _Empty:
    def pack(self) -> bytes:
        return b""

    @classmethod
    def unpack(cls, payload: bytes):
        if payload:
            raise FrameError("framing", f"{cls.__name__}: payload must be empty")
        return cls()


@dataclass(frozen=True, slots=True)
class RequestHello(_Empty):
    MSG_TYPE: ClassVar[MsgType] = MsgType.REQUEST_HELLO


@dataclass(frozen=True, slots=True)
class Start(_Empty):
    MSG_TYPE: ClassVar[MsgType] = MsgType.START


@dataclass(frozen=True, slots=True)
class Stop(_Empty):
    MSG_TYPE: ClassVar[MsgType] = MsgType.STOP


@dataclass(frozen=True, slots=True)
class SetOdr:
    """Set the output data rate (Hz); the device applies the nearest rate its chip supports."""

    MSG_TYPE: ClassVar[MsgType] = MsgType.SET_ODR
    LAYOUT: ClassVar[struct.Struct] = struct.Struct("<H")
    odr_hz: int

    def pack(self) -> bytes:
        return self.LAYOUT.pack(self.odr_hz)

    @classmethod
    def unpack(cls, payload: bytes) -> SetOdr:
        return cls(*cls.LAYOUT.unpack(payload))


@dataclass(frozen=True, slots=True)
class SetRanges:
    """Set full-scale ranges: gyro in deg/s, accel in g; 0 leaves that range unchanged."""

    MSG_TYPE: ClassVar[MsgType] = MsgType.SET_RANGES
    LAYOUT: ClassVar[struct.Struct] = struct.Struct("<HH")
    gyro_range_dps: int
    accel_range_g: int

    def pack(self) -> bytes:
        return self.LAYOUT.pack(self.gyro_range_dps, self.accel_range_g)

    @classmethod
    def unpack(cls, payload: bytes) -> SetRanges:
        return cls(*cls.LAYOUT.unpack(payload))


Message = Union[Hello, ImuBatch, Status, Reply, RequestHello, Start, Stop, SetOdr, SetRanges]
_BY_TYPE: dict[int, type] = {c.MSG_TYPE: c for c in
                             (Hello, ImuBatch, Status, Reply, RequestHello, Start, Stop, SetOdr,
                              SetRanges)}


# --------------------------------------------------------------------------------------- frames


@dataclass(slots=True)
class Frame:
    """One decoded frame.

    ``time_us`` is the device time extended past u32 wraps (int microseconds, set by
    ``FrameDecoder``; equal to ``device_time_us`` from ``decode_frame``). ``frames_lost_before`` and
    ``samples_lost_before`` count what the sequence and the device clock say is missing before it.
    """

    msg_type: int
    seq: int
    device_time_us: int
    message: Message
    time_us: int = 0
    frames_lost_before: int = 0
    samples_lost_before: int = 0
    t_host_ns: int | None = None


def encode_frame(msg_type: int, seq: int, device_time_us: int, payload: bytes) -> bytes:
    """Header, payload and CRC, COBS-encoded, with the trailing 0x00 delimiter."""
    if len(payload) > MAX_PAYLOAD_BYTES:
        raise ValueError(f"payload of {len(payload)} B exceeds {MAX_PAYLOAD_BYTES} B")
    body = HEADER.pack(PROTOCOL_VERSION, msg_type, seq & 0xFFFF, device_time_us % _U32) + payload
    return cobs_encode(body + _CRC.pack(crc32(body))) + b"\x00"


def encode_message(message: Message, seq: int, device_time_us: int = 0) -> bytes:
    return encode_frame(message.MSG_TYPE, seq, device_time_us, message.pack())


def decode_frame(chunk: bytes) -> Frame:
    """Decode one COBS chunk (no delimiter); raises ``FrameError`` naming what is wrong."""
    if len(chunk) > MAX_ENCODED_BYTES:
        raise FrameError("framing", f"frame of {len(chunk)} B exceeds {MAX_ENCODED_BYTES} B")
    raw = cobs_decode(chunk)
    if len(raw) < HEADER_BYTES + CRC_BYTES:
        raise FrameError("framing", f"frame of {len(raw)} B is shorter than header + CRC")
    body = raw[:-CRC_BYTES]
    if crc32(body) != _CRC.unpack_from(raw, len(body))[0]:
        raise FrameError("crc", "CRC-32 mismatch")
    version, msg_type, seq, t_us = HEADER.unpack_from(body)
    if version != PROTOCOL_VERSION:
        raise FrameError("framing", f"protocol version {version}, expected {PROTOCOL_VERSION}")
    cls = _BY_TYPE.get(msg_type)
    if cls is None:
        raise FrameError("framing", f"unknown message type 0x{msg_type:02X}")
    try:
        message = cls.unpack(body[HEADER_BYTES:])
    except struct.error as err:
        raise FrameError("framing", f"{cls.__name__}: {err}") from None
    return Frame(msg_type, seq, t_us, message, time_us=t_us)


# --------------------------------------------------------------------------------- device clock


class DeviceClock:
    """Extends the u32 microsecond device counter across wraps and tracks drift against the host.

    Wraps are detected by forward steps of less than half the range (2^31 us = 35.8 min): a frame
    arriving later than that after its predecessor is beyond any link's buffering. ``reboot()``
    starts a new epoch that continues after the last time seen, so extended times stay monotonic.

    The host clock is used only to estimate link latency: offset = host - device per frame; the
    lower envelope of offsets (minimum per 1 s of device time, least-squares line through the last
    ``window`` minima) is the drift-corrected zero-latency line.
    """

    def __init__(self, window: int = 64) -> None:
        self._last_raw: int | None = None
        self._base = 0  # extended = base + raw
        self._last_ext = -1
        self._last_host_ns: int | None = None
        self._window = window
        self._bins: list[tuple[int, float]] = []  # (bin index, min offset us)
        self._fit: tuple[float, float, float] | None = None  # (t_ref, offset at t_ref, slope)
        self.wraps = 0
        self.latency_us: float | None = None

    def extend(self, raw_us: int, t_host_ns: int | None = None) -> int:
        """Extended (64-bit) time of a device timestamp; backward steps return a time < the last.

        With host receive times, a silence longer than half the wrap period (host asleep, cable
        pulled for an hour) is resolved by the host clock: the number of wraps is the one that
        puts the device time closest to the host's elapsed time.
        """
        if self._last_raw is None:
            self._last_raw = raw_us
            self._last_ext = self._base + raw_us
            self._last_host_ns = t_host_ns
            return self._last_ext
        delta = (raw_us - self._last_raw) % _U32
        last_host = self._last_host_ns
        if t_host_ns is not None and last_host is not None and t_host_ns - last_host > _HOST_RESOLVES_NS:
            elapsed_us = (t_host_ns - last_host) / 1000.0
            k = round((elapsed_us - delta) / _U32)
            delta += max(k, 0) * _U32
        elif delta >= 1 << 31:  # backwards (stale frame): do not move the clock
            return self._last_ext - (_U32 - delta)
        ext = self._last_ext + delta
        self.wraps += (self._last_raw + delta) // _U32
        self._base = ext - raw_us
        self._last_raw = raw_us
        self._last_ext = ext
        self._last_host_ns = t_host_ns
        return ext

    def reboot(self) -> None:
        """The device restarted its counter: the next timestamp continues after the last one."""
        if self._last_raw is not None:
            self._base = self._last_ext + 1
            self._last_raw = None
        self._bins.clear()
        self._fit = None

    def observe(self, time_us: int, t_host_ns: int) -> None:
        """Record that device time ``time_us`` (extended) was received at host time ``t_host_ns``."""
        offset = t_host_ns / 1000.0 - time_us
        k = time_us // 1_000_000
        if self._bins and self._bins[-1][0] == k:
            if offset < self._bins[-1][1]:
                self._bins[-1] = (k, offset)
        else:
            self._bins.append((k, offset))
            del self._bins[:-self._window]
            self._refit()
        line = self._line(time_us)
        self.latency_us = offset - (offset if line is None else min(line, offset))

    @property
    def drift_ppm(self) -> float | None:
        """Device clock rate error against the host: positive = device slow (host gains)."""
        return None if self._fit is None else self._fit[2] * 1e6

    def _line(self, time_us: int) -> float | None:
        if self._fit is None:
            return None
        t_ref, off_ref, slope = self._fit
        return off_ref + slope * (time_us - t_ref)

    def _refit(self) -> None:
        pts = self._bins[:-1]  # the newest bin is still collecting its minimum
        if len(pts) < 3:
            return
        xs = [k * 1e6 for k, _ in pts]
        ys = [o for _, o in pts]
        mx, my = math.fsum(xs) / len(xs), math.fsum(ys) / len(ys)
        sxx = math.fsum((x - mx) ** 2 for x in xs)
        slope = math.fsum((x - mx) * (y - my) for x, y in zip(xs, ys)) / sxx
        # lower envelope: shift the line down to the lowest residual
        shift = min(y - (my + slope * (x - mx)) for x, y in zip(xs, ys))
        self._fit = (mx, my + shift, slope)


# ------------------------------------------------------------------------------ stream decoder


@dataclass
class DecoderCounters:
    frames_ok: int = 0
    crc_errors: int = 0
    framing_errors: int = 0
    bytes_discarded: int = 0
    duplicates: int = 0
    frames_lost: int = 0
    samples_lost: int = 0
    reboots: int = 0
    extra: dict[str, int] = field(default_factory=dict)


class FrameDecoder:
    """Splits a byte stream on 0x00, decodes each chunk, and checks sequence and device time.

    Bad chunks (COBS error, too long or short, bad version or type, CRC mismatch) are dropped and
    counted; since 0x00 never occurs inside a frame, the next frame after any damage decodes
    cleanly (resynchronisation within one frame). Until the first delimiter the input is a partial
    frame and is discarded, unless ``synced=True``.

    Per frame from the device: a sequence gap g = (seq - last - 1) mod 2^16 adds g to
    ``frames_lost``; a repeated or older frame is dropped as a duplicate (8 older frames in a row,
    or a HELLO with the BOOT flag, mean the device rebooted). For IMU batches the gap between the
    expected and the actual first-sample time, in periods, is ``samples_lost_before`` (this also
    counts samples the device itself lost, e.g. in a FIFO overflow).
    """

    REBOOT_AFTER_OLD_FRAMES = 8

    def __init__(self, *, synced: bool = False, max_encoded: int = MAX_ENCODED_BYTES) -> None:
        self.counters = DecoderCounters()
        self.clock = DeviceClock()
        self._buf = b""
        self._synced = synced
        self._max = max_encoded
        self._overlong = False
        self._last_seq: int | None = None
        self._old_in_row = 0
        self._next_sample_us: int | None = None  # extended time expected for the next IMU sample

    def feed(self, data: bytes, t_host_ns: int | None = None) -> list[Frame]:
        """Decode what ``data`` completes; ``t_host_ns`` (host receive time) feeds drift estimation."""
        c = self.counters
        buf = self._buf + data if self._buf else bytes(data)
        if b"\x00" in data:
            parts = buf.split(b"\x00")
            buf = parts.pop()
            if not self._synced or self._overlong:  # the rest of a partial or over-long run
                c.bytes_discarded += len(parts[0]) + 1
                self._synced, self._overlong = True, False
                del parts[0]
        else:
            parts = []
        if len(buf) > self._max:  # no delimiter within a maximal frame: drop the run
            c.bytes_discarded += len(buf)
            if not self._overlong:
                c.framing_errors += 1
            self._overlong = True
            buf = b""
        self._buf = buf
        frames: list[Frame] = []
        for chunk in parts:
            if not chunk:  # lone delimiter (the sender's sync byte): no frame, one byte
                c.bytes_discarded += 1
                continue
            try:
                frame = decode_frame(chunk) if len(chunk) <= self._max else None
                if frame is None:
                    raise FrameError("framing", "over-long frame")
            except FrameError as err:
                if err.kind == "crc":
                    c.crc_errors += 1
                else:
                    c.framing_errors += 1
                c.bytes_discarded += len(chunk) + 1
                continue
            frame.t_host_ns = t_host_ns
            if frame.msg_type < MsgType.REQUEST_HELLO and not self._track(frame):
                c.bytes_discarded += len(chunk) + 1
                continue
            c.frames_ok += 1
            frames.append(frame)
        return frames

    def _track(self, frame: Frame) -> bool:
        """Sequence, wrap and gap bookkeeping; False drops the frame as a duplicate."""
        c = self.counters
        boot = frame.msg_type == MsgType.HELLO and frame.message.flags & HelloFlags.BOOT
        if self._last_seq is not None and not boot:
            gap = (frame.seq - self._last_seq - 1) & 0xFFFF
            if gap >= 0x8000:  # repeated (gap 0xFFFF) or older frame
                self._old_in_row += 1
                if self._old_in_row < self.REBOOT_AFTER_OLD_FRAMES:
                    c.duplicates += 1
                    return False
                boot = True
            else:
                frame.frames_lost_before = gap
                c.frames_lost += gap
        if boot:
            if self._last_seq is not None:
                c.reboots += 1
                self.clock.reboot()
            self._next_sample_us = None
        self._old_in_row = 0
        self._last_seq = frame.seq
        frame.time_us = self.clock.extend(frame.device_time_us, frame.t_host_ns)
        if frame.msg_type == MsgType.IMU_BATCH:
            batch: ImuBatch = frame.message
            expected = self._next_sample_us
            if expected is not None:
                if frame.time_us < expected - batch.period_us // 2:
                    c.duplicates += 1  # overlaps samples already delivered
                    return False
                lost = round((frame.time_us - expected) / batch.period_us)
                if lost > 0:
                    frame.samples_lost_before = lost
                    c.samples_lost += lost
            self._next_sample_us = frame.time_us + len(batch.records) * batch.period_us
            if frame.t_host_ns is not None:
                self.clock.observe(self._next_sample_us - batch.period_us, frame.t_host_ns)
        return True
