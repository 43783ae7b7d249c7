"""Magnetometer axes against the IMU's: turn the device about each IMU axis and check the field turns
the right way in the driver's output (issue 12, item 4), plus the AK09916 bytes of the datasheet's
mounting decoded by hand."""

from __future__ import annotations

import struct

import numpy as np
import pytest

from drivers.clock import VirtualClock
from drivers.emul.i2c_emulators import open_emulated_i2c
from drivers.feed import FeedValue
from drivers.i2c.ak09916 import decode_ak09916

M0_UT = np.array([22.0, -6.0, 41.0])  # the field in the body frame at t = 0 (mid-latitude, all axes)
G_N = np.array([0.0, 0.0, 9.80665])
RATE_RAD_S = 0.8
T_START_S = 0.4  # the init sequence runs on the first, still part


def rot(axis: int, angle: float) -> np.ndarray:
    """Right-handed rotation by ``angle`` about body axis ``axis`` (the body-to-world DCM)."""
    c, s = np.cos(angle), np.sin(angle)
    i, j = (axis + 1) % 3, (axis + 2) % 3
    r = np.eye(3)
    r[i, i], r[i, j], r[j, i], r[j, j] = c, -s, s, c
    return r


class SpinFeed:
    """The device spins at RATE_RAD_S about body axis ``axis`` in a fixed world field: the gyro reads
    +RATE on that axis and the field seen by the device turns the opposite way, m_b = R(theta)^T m_0."""

    duration_s = 1e9

    def __init__(self, axis: int) -> None:
        self.axis = axis

    def at(self, t_s: float) -> FeedValue:
        theta = RATE_RAD_S * max(t_s - T_START_S, 0.0)
        w = np.zeros(3)
        if t_s > T_START_S:
            w[self.axis] = RATE_RAD_S
        r_t = rot(self.axis, theta).T
        return FeedValue(tuple(w), tuple(r_t @ G_N), tuple(r_t @ M0_UT), 25.0)


@pytest.mark.parametrize("name", ["icm20948", "mpu9250"])
@pytest.mark.parametrize("axis", [0, 1, 2])
def test_rotation_about_each_imu_axis_turns_the_field_the_right_way(name, axis):
    clock = VirtualClock(0.0)
    src = open_emulated_i2c(name, None, feed=SpinFeed(axis), clock=clock)
    src.open()
    samples = []
    while clock.now_s() < T_START_S + 1.6:
        samples += src.read(0.05)
    src.close()
    spin = [s for s in samples if s.t_s > T_START_S + 0.1]
    mags = [s for s in spin if s.mag_uT is not None]
    assert len(mags) > 20
    first, last = mags[0], mags[-1]
    # the rotation angle from the driver's own gyro between the two magnetometer readings
    t = np.array([s.t_s for s in spin])
    w = np.array([s.gyro_rad_s for s in spin])
    k0, k1 = spin.index(first), spin.index(last)
    theta = float(np.sum(w[k0 + 1:k1 + 1, axis] * np.diff(t[k0:k1 + 1])))
    assert theta == pytest.approx(RATE_RAD_S * (last.t_s - first.t_s), rel=0.02)
    assert np.abs(w[:, [a for a in range(3) if a != axis]]).max() < 0.01  # only this axis turns
    m1, m2 = np.array(first.mag_uT), np.array(last.mag_uT)
    # the field turned by -theta about the same axis: the component along it stays, the rest follows
    np.testing.assert_allclose(m2, rot(axis, theta).T @ m1, atol=1.5)
    assert m2[axis] == pytest.approx(m1[axis], abs=0.5)
    e = np.eye(3)[axis]
    p1, p2 = m1 - m1[axis] * e, m2 - m2[axis] * e  # the parts that turn
    sin_turn = np.dot(np.cross(p1, p2), e) / (np.linalg.norm(p1) * np.linalg.norm(p2))
    assert sin_turn == pytest.approx(-np.sin(theta), abs=0.03)  # the right way round: -theta


def _ak09916_block(chip_uT) -> bytes:
    raw = [int(round(v / 0.15)) for v in chip_uT]
    return bytes([0x01]) + struct.pack("<3h", *raw) + bytes([0x00, 0x00])


def test_ak09916_datasheet_mounting_by_hand():
    """A field along IMU +x reads + on the AK09916's x; along IMU +y it reads - on its y; along IMU +z
    - on its z (datasheet figure; InvenSense's CPASS_MTX = diag(+1, -1, -1)). Decoded back to IMU axes."""
    for imu_axis, chip in [(0, (30.0, 0.0, 0.0)), (1, (0.0, -30.0, 0.0)), (2, (0.0, 0.0, -30.0))]:
        got = decode_ak09916(_ak09916_block(chip)).mag_uT
        want = np.zeros(3)
        want[imu_axis] = 30.0
        np.testing.assert_allclose(got, want, atol=0.1)
