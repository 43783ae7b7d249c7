"""Nintendo Switch Pro Controller over USB: init protocol, SPI calibration, report 0x30 decoder.

Sources (devices.md 13.4): Linux drivers/hid/hid-nintendo.c, SDL SDL_hidapi_switch.c,
dekuNukem/Nintendo_Switch_Reverse_Engineering.

Body frame ``b`` = the raw IMU axes (no remap; SDL remaps these to its own convention with
(-y, z, -x)): x forward (away from the holder, towards the shoulder buttons), y to the pad's left,
z out of the top face (a pad lying flat reads accel ``(0, 0, +9.81)``). Right-handed. No magnetometer.

Timing (the references' way, not the report's timer byte): a 0x30 report carries three IMU samples,
sample 0 the oldest (``SAMPLE_ORDER_OLDEST_FIRST``: Linux hid-nintendo.c joycon_parse_imu_report
submits i = 0, 1, 2 with increasing timestamps; dekuNukem imu_sensor_notes agrees; SDL
SDL_hidapi_switch.c HandleFullControllerState gives imuState[2] the earliest timestamp, so it
disagrees: verify on a pad). The samples are spaced by the *measured* host report interval / 3:
hid-nintendo ignores the timer byte ("it is not entirely clear what rate it increments at or if
it varies based on packet push rate") and spaces samples at its average report delta / 3, having
seen 15 ms and 11 ms report intervals on Pro Controllers (so 5 ms or 3.7 ms between samples); SDL
averages the host interval over 1000 samples. Here the report interval is the cumulative mean of
the host arrival times of *fresh* reports (read with the queue drained, so a burst read after a
stall does not compress it) since the start of the run, re-anchored after a gap. The timer byte is
used only to locate lost reports, in units of its own learned increment per report, and only when
the host gap agrees.

Gyro output is raw (scale from the SPI calibration, factory offset kept in ``DeviceInfo.extra`` and
subtracted only on request), as for the PlayStation pads.
"""

from __future__ import annotations

import math
import struct
from dataclasses import dataclass

from ..errors import DeviceError
from ..sample import ImuSample
from ..source import LinkStats

__all__ = [
    "SwitchCalibration", "parse_switch_calibration", "DEFAULT_SWITCH_CALIBRATION", "SwitchReportDecoder",
    "SwitchProtocol", "SAMPLE_ORDER_OLDEST_FIRST", "DEFAULT_REPORT_PERIOD_S", "SAMPLE_PERIOD_S",
    "GYRO_RANGE_CODES", "ACCEL_RANGE_CODES", "FACTORY_IMU_CAL_ADDR", "USER_IMU_CAL_MAGIC_ADDR",
    "USER_IMU_CAL_ADDR", "NEUTRAL_RUMBLE",
]

G0_M_S2 = 9.80665
DEG_TO_RAD = math.pi / 180.0

SAMPLE_ORDER_OLDEST_FIRST = True
SAMPLES_PER_REPORT = 3
# Prior report interval until enough reports were measured (hid-nintendo JC_IMU_DFLT_AVG_DELTA_MS 15).
DEFAULT_REPORT_PERIOD_S = 0.015
SAMPLE_PERIOD_S = DEFAULT_REPORT_PERIOD_S / SAMPLES_PER_REPORT  # nominal; the decoder measures the real one
# Reports between the anchor and a fresh report before the measured interval replaces the prior:
# with the 8 ms USB poll jitter of the arrival times the first estimate is within 8 ms / (20 * 15 ms) ~ 3 %,
# and it improves as 1/N (the whole run is the average).
MIN_REPORTS_FOR_PERIOD = 20
REPORT_LEN = 64  # USB input/output reports are padded to 64 bytes (SDL k_unSwitchUSBPacketLength)
BT_REPORT_LEN = 49  # over Bluetooth they are 49 bytes (SDL k_unSwitchBluetoothPacketLength)

FACTORY_IMU_CAL_ADDR = 0x6020
USER_IMU_CAL_MAGIC_ADDR = 0x8026
USER_IMU_CAL_ADDR = 0x8028
USER_CAL_MAGIC = b"\xb2\xa1"
NEUTRAL_RUMBLE = bytes([0x00, 0x01, 0x40, 0x40, 0x00, 0x01, 0x40, 0x40])

# Subcommand 0x41 argument codes -> full scale (devices.md 13.4). The SPI calibration is for the
# defaults after "enable IMU": +-2000 deg/s, +-8 g.
GYRO_RANGE_CODES = {0: 250.0, 1: 500.0, 2: 1000.0, 3: 2000.0}
ACCEL_RANGE_CODES = {0: 8.0, 1: 4.0, 2: 2.0, 3: 16.0}

SUBCMD_DEVICE_INFO = 0x02
SUBCMD_SET_REPORT_MODE = 0x03
SUBCMD_SPI_READ = 0x10
SUBCMD_ENABLE_IMU = 0x40
SUBCMD_IMU_SENSITIVITY = 0x41
USB_HANDSHAKE, USB_BAUD_3M, USB_NO_TIMEOUT = 0x02, 0x03, 0x04


@dataclass(frozen=True, slots=True)
class SwitchCalibration:
    accel_origin_lsb: tuple[int, int, int]
    accel_coeff_lsb: tuple[int, int, int]
    gyro_offset_lsb: tuple[int, int, int]
    gyro_coeff_lsb: tuple[int, int, int]
    source: str

    @property
    def accel_g_per_lsb(self) -> tuple[float, ...]:
        # SDL / dekuNukem: g = raw * 4 / (coeff - origin)
        return tuple(4.0 / (c - o) for c, o in zip(self.accel_coeff_lsb, self.accel_origin_lsb))

    @property
    def gyro_dps_per_lsb(self) -> tuple[float, ...]:
        # SDL / dekuNukem: deg/s = (raw - offset) * 936 / (coeff - offset)
        return tuple(936.0 / (c - o) for c, o in zip(self.gyro_coeff_lsb, self.gyro_offset_lsb))


# Linux DFLT_ACCEL_SCALE 16384 / DFLT_GYRO_SCALE 13371 with zero origin/offset.
DEFAULT_SWITCH_CALIBRATION = SwitchCalibration((0, 0, 0), (16384,) * 3, (0, 0, 0), (13371,) * 3, "default")

_CAL24 = struct.Struct("<12h")


def parse_switch_calibration(data: bytes, source: str) -> SwitchCalibration:
    """The 24-byte IMU calibration block (SPI 0x6020 factory or 0x8028 user). Blank flash (all 0xFF)
    or coefficients too close to the origin/offset fall back to the Linux defaults."""
    if len(data) != 24 or data == b"\xff" * 24:
        return _default(f"{source} blank or short")
    v = _CAL24.unpack(data)
    cal = SwitchCalibration(v[0:3], v[3:6], v[6:9], v[9:12], source)
    nominal_acc, nominal_gyro = 1.0 / 4096.0, 0.070
    if any(c - o == 0 for c, o in zip(cal.accel_coeff_lsb, cal.accel_origin_lsb)) or any(
            c - o == 0 for c, o in zip(cal.gyro_coeff_lsb, cal.gyro_offset_lsb)):
        return _default(f"{source}: zero denominator")
    if any(abs(s / nominal_acc - 1) > 0.5 for s in cal.accel_g_per_lsb) or any(
            abs(s / nominal_gyro - 1) > 0.5 for s in cal.gyro_dps_per_lsb):
        return _default(f"{source}: scale more than 50 % off nominal")
    return cal


def _default(reason: str) -> SwitchCalibration:
    d = DEFAULT_SWITCH_CALIBRATION
    return SwitchCalibration(d.accel_origin_lsb, d.accel_coeff_lsb, d.gyro_offset_lsb, d.gyro_coeff_lsb,
                             f"default ({reason})")


_IMU3 = struct.Struct("<18h")


class SwitchReportDecoder:
    """Pure decoder of one 0x30 input report into three :class:`ImuSample`s (oldest first).

    Sample times: a device-time accumulator advanced by one measured report interval per report
    (hid-nintendo joycon_parse_imu_report adds its average report delta per report and spaces the
    samples by delta / 3); ``report_period_s`` is the current estimate. Counts in ``stats``: wrong ID
    / short report -> ``framing_errors``; a repeated timer value (duplicated report) ->
    ``framing_errors``; lost reports (timer jump of k learned increments that the host gap allows)
    -> ``3 (k - 1)`` in ``dropped_samples`` and ``dropped_before``, and the time axis skips them.
    Other report IDs (0x21 subcommand replies, 0x81 USB replies, 0x3F simple reports) are not
    errors: they are ignored and return ``[]``.
    """

    def __init__(self, calibration: SwitchCalibration, stats: LinkStats, *, gyro_range_dps: float = 2000.0,
                 accel_range_g: float = 8.0, subtract_factory_bias: bool = False) -> None:
        self.calibration = calibration
        self.stats = stats
        kg = gyro_range_dps / 2000.0 * DEG_TO_RAD
        ka = accel_range_g / 8.0 * G0_M_S2
        self._kg = tuple(s * kg for s in calibration.gyro_dps_per_lsb)
        self._ka = tuple(s * ka for s in calibration.accel_g_per_lsb)
        self._bg = calibration.gyro_offset_lsb if subtract_factory_bias else (0, 0, 0)
        self._seq = 0
        self.report_period_s = DEFAULT_REPORT_PERIOD_S
        self.period_measured = False
        self._t_newest: float | None = None  # device time of the newest sample of the last report
        self._timer = 0
        self._host_prev = 0.0
        self._n = 0  # reports (received + lost) since the first
        self._anchor: tuple[int, float] | None = None  # (report number, host time) of a fresh report
        self._ticks_per_report: float | None = None  # learned mean timer increment per report
        self._first_increments: list[int] = []
        self._tick_sum = 0
        self._tick_count = 0

    @property
    def sample_period_s(self) -> float:
        return self.report_period_s / SAMPLES_PER_REPORT

    def _lost_reports(self, delta_ticks: int, host_gap_s: float) -> int:
        """Reports lost before this one: the timer jump in learned increments, with the whole
        8-bit wraps the host gap says were hidden (floor: a queued report makes the host gap longer,
        never shorter). 0 when the timer is not learned yet or the host gap is too short for it."""
        kappa = self._ticks_per_report
        if kappa is None:
            return 0
        host_reports = host_gap_s / self.report_period_s
        reports = delta_ticks / kappa
        wrap_reports = 256.0 / kappa
        # slack for the arrival jitter (USB polls: up to 8 ms late, ~0.53 of a 15 ms report)
        slack = 0.6
        if host_reports + slack >= wrap_reports:  # the host gap is long enough to hide whole wraps
            reports += math.floor((host_reports + slack - reports) / wrap_reports) * wrap_reports
        if reports <= 1.5:  # hid-nintendo: dropped_threshold = avg_delta * 3 / 2
            return 0
        if reports > host_reports + slack:
            return 0  # no time for those losses on the host: a corrupt timer, not a gap
        return max(0, round(reports) - 1)

    def _learn_ticks(self, delta_ticks: int) -> None:
        """Mean timer increment per report over the normal reports so far (exact to 1/N for any
        constant tick rate; the first 8 only seed it, so one odd increment cannot)."""
        kappa = self._ticks_per_report
        if kappa is None:
            self._first_increments.append(delta_ticks)
            if len(self._first_increments) >= 8:
                median = sorted(self._first_increments)[4]
                kept = [d for d in self._first_increments if 0.5 * median <= d <= 1.5 * median]
                self._tick_sum, self._tick_count = sum(kept), len(kept)
                self._ticks_per_report = self._tick_sum / self._tick_count
        elif 0.5 * kappa <= delta_ticks <= 1.5 * kappa:
            self._tick_sum += delta_ticks
            self._tick_count += 1
            self._ticks_per_report = self._tick_sum / self._tick_count

    def decode(self, buf: bytes, host_s: float, fresh: bool = True) -> list[ImuSample]:
        """``fresh``: the report was the newest queued one when read (the source passes False for
        the older reports of a burst), so its host time is close to its arrival time."""
        if not buf or buf[0] != 0x30:
            if buf and buf[0] in (0x21, 0x81, 0x3F):
                return []
            self.stats.framing_errors += 1
            return []
        if len(buf) < 49:
            self.stats.framing_errors += 1
            return []
        timer = buf[1]
        lost = 0
        if self._t_newest is None:
            self._t_newest = 0.0
            self._n = 0
        else:
            delta_ticks = (timer - self._timer) % 256
            if delta_ticks == 0:
                self.stats.framing_errors += 1
                return []
            lost = self._lost_reports(delta_ticks, host_s - self._host_prev)
            if lost:
                self._anchor = None  # re-anchor the interval measurement after a gap
            else:
                self._learn_ticks(delta_ticks)
            self._n += 1 + lost
        self._timer, self._host_prev = timer, host_s
        if fresh:
            if self._anchor is None:
                self._anchor = (self._n, host_s)
            elif self._n - self._anchor[0] >= MIN_REPORTS_FOR_PERIOD:
                period = (host_s - self._anchor[1]) / (self._n - self._anchor[0])
                if 0.002 < period < 0.1:  # a host clock step would give nonsense: keep the last value
                    self.report_period_s = period
                    self.period_measured = True
        if self._n:
            self._t_newest += (1 + lost) * self.report_period_s
        dropped = SAMPLES_PER_REPORT * lost
        self.stats.dropped_samples += dropped
        v = _IMU3.unpack_from(buf, 13)
        kg, ka, bg = self._kg, self._ka, self._bg
        order = (0, 1, 2) if SAMPLE_ORDER_OLDEST_FIRST else (2, 1, 0)
        host_ns = int(host_s * 1e9)
        dt = self.sample_period_s
        out = []
        for n, i in enumerate(order):  # n = 0 oldest
            o = 6 * i
            self._seq += 1
            out.append(ImuSample(
                t_s=self._t_newest - (2 - n) * dt,
                gyro_rad_s=((v[o + 3] - bg[0]) * kg[0], (v[o + 4] - bg[1]) * kg[1], (v[o + 5] - bg[2]) * kg[2]),
                accel_m_s2=(v[o] * ka[0], v[o + 1] * ka[1], v[o + 2] * ka[2]),
                mag_uT=None, temp_C=None, t_host_ns=host_ns, seq=self._seq,
                dropped_before=dropped if n == 0 else 0,
            ))
        self.stats.frames_ok += 1
        self.stats.samples += 3
        return out


class SwitchProtocol:
    """The USB init handshake and subcommand/SPI-read protocol over a :class:`HidTransport`
    (over Bluetooth the same subcommands, 49-byte output reports and no 0x80 commands)."""

    def __init__(self, transport, *, clock, timeout_s: float = 0.5, retries: int = 3,
                 report_len: int = REPORT_LEN) -> None:
        self.t = transport
        self.report_len = report_len
        self.clock = clock
        self.timeout_s = timeout_s
        self.retries = retries
        self._counter = 0

    def _await(self, match, what: str) -> bytes:
        deadline = self.clock.now_s() + self.timeout_s
        while True:
            left = deadline - self.clock.now_s()
            if left <= 0:
                return b""
            rep = self.t.read(REPORT_LEN, left)  # 64 >= the 49 bytes of Bluetooth reports
            if rep and match(rep):
                return rep

    def usb_command(self, cmd: int, *, reply: bool = True) -> None:
        for _ in range(self.retries):
            self.t.write(bytes([0x80, cmd]) + bytes(self.report_len - 2))
            if not reply:
                return
            if self._await(lambda r: r[0] == 0x81 and len(r) > 1 and r[1] == cmd, f"USB 0x80 {cmd:02X}"):
                return
        raise DeviceError(f"{self.t.name}: USB command 0x80 0x{cmd:02X} not answered "
                          f"({self.retries} tries, {self.timeout_s} s each)")

    def subcommand(self, sub_id: int, args: bytes = b"") -> bytes:
        """Send a subcommand (output 0x01), return the reply data (bytes 15.. of input 0x21)."""
        for _ in range(self.retries):
            pkt = bytes([0x01, self._counter]) + NEUTRAL_RUMBLE + bytes([sub_id]) + args
            self._counter = (self._counter + 1) & 0x0F
            self.t.write(pkt + bytes(self.report_len - len(pkt)))
            rep = self._await(lambda r: r[0] == 0x21 and len(r) >= 15 and r[14] == sub_id,
                              f"subcommand 0x{sub_id:02X}")
            if rep:
                if not rep[13] & 0x80:
                    raise DeviceError(f"{self.t.name}: subcommand 0x{sub_id:02X} refused (NACK 0x{rep[13]:02X})")
                return rep[15:]
        raise DeviceError(f"{self.t.name}: subcommand 0x{sub_id:02X} not answered "
                          f"({self.retries} tries, {self.timeout_s} s each)")

    def spi_read(self, addr: int, length: int) -> bytes:
        if not 0 < length <= 0x1D:
            raise ValueError(f"SPI read length {length} not in 1..29")
        data = self.subcommand(SUBCMD_SPI_READ, struct.pack("<IB", addr, length))
        got_addr, got_len = struct.unpack_from("<IB", data, 0) if len(data) >= 5 else (None, None)
        if got_addr != addr or got_len != length or len(data) < 5 + length:
            raise DeviceError(f"{self.t.name}: SPI read 0x{addr:04X}+{length}: bad reply "
                              f"(address {got_addr}, length {got_len})")
        return bytes(data[5:5 + length])
