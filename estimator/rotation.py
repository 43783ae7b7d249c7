"""Rotations: Hamilton quaternions, scalar first (w, x, y, z), named destination first (``q_nb``).

Plain-float versions are used per sample in the mechanization (they are ~10x faster than numpy on
3-vectors); numpy versions serve the filter and the tests.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = [
    "quat_mul", "quat_from_rotvec", "quat_to_dcm", "dcm_to_quat", "skew", "quat_normalize",
    "euler_zyx_from_dcm", "dcm_from_euler_zyx",
]


def quat_mul(a, b):
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return (
        aw * bw - ax * bx - ay * by - az * bz,
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
    )


def quat_from_rotvec(rx: float, ry: float, rz: float):
    """exp map: rotation vector (rad) -> unit quaternion."""
    th2 = rx * rx + ry * ry + rz * rz
    if th2 < 1e-12:
        s = 0.5 - th2 / 48.0
        return (1.0 - th2 / 8.0, rx * s, ry * s, rz * s)
    th = math.sqrt(th2)
    s = math.sin(0.5 * th) / th
    return (math.cos(0.5 * th), rx * s, ry * s, rz * s)


def quat_normalize(q):
    n = math.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3])
    if q[0] < 0:
        n = -n
    return (q[0] / n, q[1] / n, q[2] / n, q[3] / n)


def quat_to_dcm(q) -> np.ndarray:
    """C_ab from q_ab (maps b-frame vectors into a)."""
    w, x, y, z = q
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def dcm_to_quat(C: np.ndarray):
    """q_ab from C_ab (Shepperd's method), scalar first, w >= 0."""
    tr = C[0, 0] + C[1, 1] + C[2, 2]
    cands = [tr, C[0, 0], C[1, 1], C[2, 2]]
    k = int(np.argmax(cands))
    if k == 0:
        w = 0.5 * math.sqrt(1 + tr)
        q = (w, (C[2, 1] - C[1, 2]) / (4 * w), (C[0, 2] - C[2, 0]) / (4 * w), (C[1, 0] - C[0, 1]) / (4 * w))
    elif k == 1:
        x = 0.5 * math.sqrt(1 + 2 * C[0, 0] - tr)
        q = ((C[2, 1] - C[1, 2]) / (4 * x), x, (C[0, 1] + C[1, 0]) / (4 * x), (C[0, 2] + C[2, 0]) / (4 * x))
    elif k == 2:
        y = 0.5 * math.sqrt(1 + 2 * C[1, 1] - tr)
        q = ((C[0, 2] - C[2, 0]) / (4 * y), (C[0, 1] + C[1, 0]) / (4 * y), y, (C[1, 2] + C[2, 1]) / (4 * y))
    else:
        z = 0.5 * math.sqrt(1 + 2 * C[2, 2] - tr)
        q = ((C[1, 0] - C[0, 1]) / (4 * z), (C[0, 2] + C[2, 0]) / (4 * z), (C[1, 2] + C[2, 1]) / (4 * z), z)
    return quat_normalize(tuple(float(v) for v in q))


def skew(v) -> np.ndarray:
    """[v x]: skew(v) @ u == cross(v, u)."""
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


def euler_zyx_from_dcm(C_nb: np.ndarray) -> tuple[float, float, float]:
    """(roll, pitch, yaw) in rad, ZYX convention, from C_nb."""
    roll = math.atan2(C_nb[2, 1], C_nb[2, 2])
    pitch = -math.asin(max(-1.0, min(1.0, C_nb[2, 0])))
    yaw = math.atan2(C_nb[1, 0], C_nb[0, 0])
    return roll, pitch, yaw


def dcm_from_euler_zyx(roll: float, pitch: float, yaw: float) -> np.ndarray:
    cr, sr, cp, sp, cy, sy = math.cos(roll), math.sin(roll), math.cos(pitch), math.sin(pitch), math.cos(yaw), math.sin(yaw)
    return np.array(
        [
            [cp * cy, sr * sp * cy - cr * sy, cr * sp * cy + sr * sy],
            [cp * sy, sr * sp * sy + cr * cy, cr * sp * sy - sr * cy],
            [-sp, sr * cp, cr * cp],
        ]
    )
