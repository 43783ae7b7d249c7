"""What every I2C chip module shares: configuration types, decoded batches, mounting, helpers.

Chip modules are data plus three kinds of functions, in the Zephyr/Linux IIO shape:

* a register map and code tables (module constants, immutable);
* ``configure(transport, cfg)``: WHO_AM_I check, then the explicit init writes of the trusted driver
  named in the module docstring; returns the ``ChipSettings`` actually applied (codes, scales);
* ``read_*(transport)``: bus reads only; the bytes go to a **pure** ``decode_*`` function (numpy,
  vectorised over a FIFO batch) that applies the scale and the mounting matrix ``mat_bs``.

Frames: ``s`` = the chip's own axes, ``b`` = board body frame. ``mat_bs`` maps chip axes into the body
frame (``v_b = mat_bs @ v_s``, the IIO mount matrix). IMU chips are the board's reference (identity);
magnetometers carry the matrix that brings their axes onto the IMU's.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Protocol, Sequence

import numpy as np

from ..errors import DeviceError
from .transport import I2CTransport

__all__ = [
    "G0_M_S2", "DEG_TO_RAD", "ImuConfig", "MagConfig", "ChipSettings", "ImuBatch", "MagReading",
    "ImuChip", "MagChip", "check_whoami", "pick_range", "pick_odr", "pick_lpf", "IDENTITY",
    "apply_mount", "mount_vec",
]

G0_M_S2 = 9.80665
"""Standard gravity: the g in the chips' LSB/g sensitivities."""
DEG_TO_RAD = math.pi / 180.0
IDENTITY = np.eye(3)


@dataclass(frozen=True)
class ImuConfig:
    """What the user asks of an IMU; the chip module picks the nearest codes it supports.

    odr_hz : output data rate (nearest supported); gyro_range_dps / accel_range_g : smallest full scale
    that covers the request; lpf_hz : low-pass bandwidth (largest available <= the request), ``None``
    = the largest bandwidth not above ODR/2.
    """

    odr_hz: float = 200.0
    gyro_range_dps: float = 500.0
    accel_range_g: float = 4.0
    lpf_hz: float | None = None


@dataclass(frozen=True)
class MagConfig:
    """odr_hz : nearest supported continuous rate; range_uT : smallest full scale covering it."""

    odr_hz: float = 100.0
    range_uT: float = 200.0


@dataclass(frozen=True)
class ChipSettings:
    """What ``configure`` applied: rates, full scales and the SI value of one LSB."""

    chip: str
    odr_hz: float
    gyro_range_dps: float | None = None
    accel_range_g: float | None = None
    lpf_hz: float | None = None
    gyro_lsb_rad_s: float | None = None
    accel_lsb_m_s2: float | None = None
    mag_lsb_uT: float | None = None
    mag_range_uT: float | None = None
    temp_lsb_C: float | None = None
    codes: dict[str, int] = field(default_factory=dict)


@dataclass
class ImuBatch:
    """One FIFO batch decoded, body frame, oldest first.

    gyro_rad_s, accel_m_s2 : (N, 3); temp_C : (N,) (NaN where a frame carried none);
    invalid : frames the decoder had to discard (bad tag, invalid marker, truncated);
    skipped : samples the chip itself reports as lost before this batch (e.g. BMI160 skip frame).
    temp_after_C : temperature in force after the last word (chips that batch it separately).
    """

    gyro_rad_s: np.ndarray
    accel_m_s2: np.ndarray
    temp_C: np.ndarray
    invalid: int = 0
    skipped: int = 0
    temp_after_C: float = float("nan")  # temperature in force after the batch (LSM6DSOX temp words)

    @classmethod
    def empty(cls) -> "ImuBatch":
        return cls(np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0))

    def __len__(self) -> int:
        return len(self.gyro_rad_s)


@dataclass(frozen=True)
class MagReading:
    """A new magnetometer reading (body frame, uT) or an overflowed one (``mag_uT`` None)."""

    mag_uT: tuple[float, float, float] | None
    overflow: bool = False
    temp_C: float | None = None


class ImuChip(Protocol):
    name: str
    default_addr: int
    alt_addrs: tuple[int, ...]
    fifo_size: int
    frame_bytes: int

    def configure(self, tr: I2CTransport, cfg: ImuConfig) -> ChipSettings: ...

    def read_fifo(self, tr: I2CTransport) -> tuple[ImuBatch, bool]:
        """Decode what the FIFO holds; the bool says "overflowed: FIFO was reset"."""
        ...

    def enable_bypass(self, tr: I2CTransport) -> None:
        """Connect the auxiliary I2C bus to the host (for a magnetometer behind the IMU)."""
        ...


class MagChip(Protocol):
    name: str
    default_addr: int

    def configure(self, tr: I2CTransport, cfg: MagConfig) -> ChipSettings: ...

    def read(self, tr: I2CTransport) -> MagReading | None:
        """The new reading, or None when the chip has no new data."""
        ...


def read_fifo_burst(tr: I2CTransport, reg: int, units: int, unit_bytes: int, max_units: int) -> bytes:
    """Read ``units`` whole FIFO entries of ``unit_bytes`` from the FIFO data register ``reg``, at most
    ``max_units`` per transfer (the transport splits transfers over 32 bytes into ``i2c_rdwr``)."""
    chunks = []
    while units > 0:
        k = min(units, max_units)
        chunks.append(tr.read_regs(reg, k * unit_bytes))
        units -= k
    return b"".join(chunks)


def check_whoami(tr: I2CTransport, reg: int, expected: int | Sequence[int], chip: str,
                 value: int | None = None) -> int:
    """Read (or take) the identity register and raise the one-line DeviceError on a mismatch."""
    want = (expected,) if isinstance(expected, int) else tuple(expected)
    got = tr.read_u8(reg) if value is None else value
    if got not in want:
        exp = "/".join(f"0x{v:02X}" for v in want)
        raise DeviceError(f"{tr.label}: WHO_AM_I 0x{got:02X}, expected {exp} ({chip}): "
                          "check wiring/address")
    return got


def pick_range(table: dict[int, float], wanted: float, what: str) -> tuple[int, float]:
    """Smallest full scale >= ``wanted`` (the largest one if none covers it). table: code -> range."""
    if not wanted > 0:
        raise ValueError(f"{what}: range must be positive, got {wanted}")
    items = sorted(table.items(), key=lambda kv: kv[1])
    for code, rng in items:
        if rng >= wanted * (1 - 1e-9):
            return code, rng
    return items[-1]


def pick_odr(table: dict[int, float], wanted: float, what: str) -> tuple[int, float]:
    """Supported rate nearest to ``wanted`` (in log ratio). table: code -> Hz."""
    if not wanted > 0:
        raise ValueError(f"{what}: ODR must be positive, got {wanted}")
    return min(table.items(), key=lambda kv: abs(math.log(kv[1] / wanted)))


def pick_lpf(table: dict[int, float], wanted: float | None, odr_hz: float) -> tuple[int, float]:
    """Largest bandwidth <= wanted (default ODR/2); the smallest bandwidth if none is below."""
    limit = odr_hz / 2 if wanted is None else wanted
    below = [(c, bw) for c, bw in table.items() if bw <= limit * (1 + 1e-9)]
    if below:
        return max(below, key=lambda kv: kv[1])
    return min(table.items(), key=lambda kv: kv[1])


def mount_vec(mat_bs: np.ndarray, v: Sequence[float]) -> tuple[float, float, float]:
    """One vector, chip -> body axes, in plain floats (single magnetometer readings: no numpy
    overhead per call)."""
    m = mat_bs.tolist() if isinstance(mat_bs, np.ndarray) else mat_bs
    x, y, z = v
    return (m[0][0] * x + m[0][1] * y + m[0][2] * z, m[1][0] * x + m[1][1] * y + m[1][2] * z,
            m[2][0] * x + m[2][1] * y + m[2][2] * z)


def apply_mount(counts: np.ndarray, lsb: float, mat_bs: np.ndarray) -> np.ndarray:
    """(N, 3) raw counts in chip axes -> (N, 3) SI values in body axes."""
    values = counts.astype(np.float64) * lsb
    if mat_bs is IDENTITY:
        return values
    return values @ np.asarray(mat_bs, dtype=np.float64).T

