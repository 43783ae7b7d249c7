""""CSV lines" devices (a quick Arduino sketch printing one sample per line; devices.md 14.3).

Line format (ASCII, ``\\n`` or ``\\r\\n``), one sample per line, fields separated by ``,``::

    t,ax,ay,az,gx,gy,gz              7 fields
    t,ax,ay,az,gx,gy,gz,temp         8 fields (temp in degC)
    t,ax,ay,az,gx,gy,gz,mx,my,mz     10 fields
    t,ax,ay,az,gx,gy,gz,mx,my,mz,temp  11 fields

Lines starting with ``#`` (headers, comments) are skipped. Units are URI options (``serial:PORT?
protocol=csv&time=ms&accel=g&gyro=dps&mag=uT``): ``time`` = ``us`` | ``ms`` (default) | ``s``;
``accel`` = ``m_s2`` (default) | ``g``; ``gyro`` = ``rad_s`` (default) | ``dps``; ``mag`` = ``uT``
(default) | ``gauss`` | ``mG``. Axes are the board's (the sketch's) axes.

Rules: the first line after open is discarded (it is usually partial); a line with another field
count, an empty/NaN/inf field, a field that is not a number, a line longer than 256 bytes, or a time
that does not increase (or leaps more than max(200 periods, 1 s) ahead) is dropped and counted in
``framing_errors`` (its bytes in ``bytes_discarded``), unless the next line confirms the new time
base (a board reset, a real gap): then the stream continues from it, monotonic. ``t`` is the device's clock: integer ``us``/``ms`` counters wrap at 2^32
(``millis()``/``micros()`` on an Arduino) and are unwrapped. A time step of k nominal periods
counts k - 1 dropped samples (the period is learned from the stream).
"""

from __future__ import annotations

import math

from ..sample import ImuSample
from ..source import LinkStats

__all__ = ["CsvLinesDecoder", "TIME_UNITS", "ACCEL_UNITS", "GYRO_UNITS", "MAG_UNITS"]

TIME_UNITS = {"us": 1e-6, "ms": 1e-3, "s": 1.0}
ACCEL_UNITS = {"m_s2": 1.0, "g": 9.80665}
GYRO_UNITS = {"rad_s": 1.0, "dps": math.pi / 180.0}
MAG_UNITS = {"uT": 1.0, "gauss": 100.0, "mG": 0.1}
MAX_LINE = 256
MAX_GAP_PERIODS, MAX_GAP_S = 200, 1.0  # a longer forward leap needs a confirming next line
_FIELD_COUNTS = (7, 8, 10, 11)


def _unit(table: dict, value: str, what: str) -> float:
    try:
        return table[value]
    except KeyError:
        raise ValueError(f"{what}={value!r}: expected one of {', '.join(table)}") from None


class CsvLinesDecoder:
    """Stream decoder: ``feed(bytes, host_s) -> list[ImuSample]`` (pure: no I/O, no clock)."""

    def __init__(self, stats: LinkStats, *, time: str = "ms", accel: str = "m_s2", gyro: str = "rad_s",
                 mag: str = "uT", skip_first_line: bool = True) -> None:
        self.stats = stats
        self.k_t = _unit(TIME_UNITS, time, "time")
        self.k_a = _unit(ACCEL_UNITS, accel, "accel")
        self.k_g = _unit(GYRO_UNITS, gyro, "gyro")
        self.k_m = _unit(MAG_UNITS, mag, "mag")
        self.modulus = float(1 << 32) if time in ("us", "ms") else math.inf
        self._skip = skip_first_line
        self._buf = b""
        self._last_raw: float | None = None
        self._wraps = 0.0
        self._last_t: float | None = None
        self._period: float | None = None
        self._shift = 0.0
        self._cand: float | None = None
        self._seq = 0

    def _reject(self, nbytes: int) -> None:
        self.stats.framing_errors += 1
        self.stats.bytes_discarded += nbytes

    def feed(self, data: bytes, host_s: float) -> list[ImuSample]:
        buf = self._buf + data if self._buf else bytes(data)
        lines = buf.split(b"\n")
        rest = lines.pop()
        if len(rest) > MAX_LINE:
            self._reject(len(rest))
            rest = b""
        self._buf = rest
        out: list[ImuSample] = []
        host_ns = int(host_s * 1e9)
        for line in lines:
            if self._skip:
                self._skip = False
                self.stats.bytes_discarded += len(line) + 1
                continue
            s = self._line(line, host_ns)
            if s is not None:
                out.append(s)
        return out

    def _line(self, line: bytes, host_ns: int) -> ImuSample | None:
        n_bytes = len(line) + 1
        if line.endswith(b"\r"):
            line = line[:-1]
        if not line or line.startswith(b"#"):
            self.stats.bytes_discarded += n_bytes
            return None
        if len(line) > MAX_LINE:
            self._reject(n_bytes)
            return None
        fields = line.split(b",")
        nf = len(fields)
        if nf not in _FIELD_COUNTS:
            self._reject(n_bytes)
            return None
        try:
            v = [float(f) for f in fields]
        except ValueError:
            self._reject(n_bytes)
            return None
        if not all(math.isfinite(x) for x in v):
            self._reject(n_bytes)
            return None
        raw = v[0]
        if raw < 0 or raw >= self.modulus:
            self._reject(n_bytes)
            return None
        # unwrap the device counter
        wraps = self._wraps
        if self._last_raw is not None and raw < self._last_raw and self._last_raw - raw > self.modulus / 2:
            wraps += self.modulus
        t_s = (raw + wraps) * self.k_t + self._shift
        dropped = 0
        if self._last_t is not None:
            dt = t_s - self._last_t
            p = self._period
            jump = dt <= 0 or (p is not None and dt > max(MAX_GAP_PERIODS * p, MAX_GAP_S))
            if jump:
                # A time going backwards or leaping ahead is a corrupted line unless the next line
                # confirms it (a device reset, or a real long gap): then take the new time base.
                cand, self._cand = self._cand, t_s
                step = p if p is not None else 0.0
                if cand is None or not 0 < t_s - cand <= 10 * max(step, 1e-3):
                    self._reject(n_bytes)
                    return None
                self._cand = None
                if dt <= 0:
                    self._shift += self._last_t + step - t_s
                    t_s = self._last_t + step
                else:
                    dropped = max(0, round(dt / step) - 1)
                    self.stats.dropped_samples += dropped
            elif p is None:
                self._period = dt
            else:
                self._cand = None
                periods = dt / p
                if periods < 1.5:
                    self._period = p + 0.05 * (dt - p)
                else:
                    dropped = round(periods) - 1
                    self.stats.dropped_samples += dropped
        self._wraps, self._last_raw, self._last_t = wraps, raw, t_s
        ka, kg = self.k_a, self.k_g
        mag = temp = None
        if nf >= 10:
            km = self.k_m
            mag = (v[7] * km, v[8] * km, v[9] * km)
        if nf in (8, 11):
            temp = v[-1]
        self._seq += 1
        self.stats.samples += 1
        self.stats.frames_ok += 1
        return ImuSample(t_s=t_s, gyro_rad_s=(v[4] * kg, v[5] * kg, v[6] * kg),
                         accel_m_s2=(v[1] * ka, v[2] * ka, v[3] * ka), mag_uT=mag, temp_C=temp,
                         t_host_ns=host_ns, seq=self._seq, dropped_before=dropped)
