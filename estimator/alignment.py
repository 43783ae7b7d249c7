"""Initial alignment from the accelerometer and the magnetometer (the paper's eq. 7, TRIAD-like).

The accelerometer gives the down direction in the body frame (a device at rest measures specific
force f_b = -C_bn g_n). With a *calibrated* magnetometer the field direction fixes the heading
(magnetic north); without one the device is only levelled and the heading is set to zero.
"""

from __future__ import annotations

import numpy as np

from .rotation import quat_from_rotvec, quat_mul, quat_normalize, quat_to_dcm

__all__ = ["align_triad", "gyro_compensated_mean", "level_only"]


def _orthonormal_triad(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    t1 = a / np.linalg.norm(a)
    t2 = np.cross(a, b)
    t2 /= np.linalg.norm(t2)
    t3 = np.cross(t1, t2)
    return np.column_stack([t1, t2, t3])


def align_triad(f_b_m_s2, m_b_uT, dip_sign: float = 1.0) -> np.ndarray:
    """C_nb from one specific-force and one (calibrated) field vector, both in b.

    Reference vectors in NED: "up" (what f measures at rest, -g direction) = (0, 0, -1) and magnetic
    north with the field's vertical component (only its horizontal direction matters here).
    Eq. (7) of the paper: C_nb = [f^n m^n r^n] [f^b m^b r^b]^-1 with orthonormalised triads.
    """
    f_b = np.asarray(f_b_m_s2, float)
    m_b = np.asarray(m_b_uT, float)
    up_b = f_b / np.linalg.norm(f_b)
    # field direction in n: north, with a vertical part that matches the measured dip
    dip_cos = float(np.dot(m_b, -up_b) / np.linalg.norm(m_b))  # cos of angle to down
    m_n = np.array([np.sqrt(max(1e-9, 1 - dip_cos**2)), 0.0, dip_cos])
    Tb = _orthonormal_triad(up_b, m_b)
    Tn = _orthonormal_triad(np.array([0.0, 0.0, -1.0]), m_n)
    return Tn @ Tb.T


def level_only(f_b_m_s2, yaw_rad: float = 0.0) -> np.ndarray:
    """C_nb with roll and pitch from the specific force and the given yaw (no magnetometer)."""
    f = np.asarray(f_b_m_s2, float)
    d_b = -f / np.linalg.norm(f)  # down direction in b = third row of C_nb
    # choose the body axis least aligned with down to define north
    ref = np.eye(3)[int(np.argmin(np.abs(d_b)))]
    n_b = ref - np.dot(ref, d_b) * d_b
    n_b /= np.linalg.norm(n_b)
    e_b = np.cross(d_b, n_b)
    C_bn0 = np.column_stack([n_b, e_b, d_b])  # columns: n-axes in b
    C_nb = C_bn0.T
    cy, sy = np.cos(yaw_rad), np.sin(yaw_rad)
    Rz = np.array([[cy, -sy, 0.0], [sy, cy, 0.0], [0.0, 0.0, 1.0]])
    return Rz @ C_nb


def gyro_compensated_mean(data: np.ndarray, window_s: float) -> np.ndarray:
    """The mean specific force of the first ``window_s`` of ``data`` (rows t, gyro(3), accel(3), ...)
    in the body frame of the first sample: each sample's f turned back by the rotation the gyro
    measured since. A device that is moving at the start (an arm swinging, a walker mid-stride) has
    a body frame that turns by tens of degrees within a stride; the plain mean of f then levels it
    to its mean pose, not the pose at the start. Over whole strides the linear accelerations average
    out, and the gyro's unknown bias turns the result by at most its rate times the window."""
    t = data[:, 0]
    n = max(1, int(np.searchsorted(t, t[0] + window_s, side="right")))
    q = (1.0, 0.0, 0.0, 0.0)  # body at sample k -> body at the first sample, integrated as in the mechanization
    acc = np.zeros(3)
    for k in range(n):
        acc += quat_to_dcm(q) @ data[k, 4:7]
        if k + 1 < n:
            rx, ry, rz = (data[k, 1:4] * (t[k + 1] - t[k])).tolist()
            q = quat_normalize(quat_mul(q, quat_from_rotvec(rx, ry, rz)))
    return acc / n
