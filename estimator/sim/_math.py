"""Vectorised rotation helpers and C-infinity blending functions for the simulator.

Conventions (design.md): rotation matrices map the frame named second into the frame named first
(``v_n = C_nb @ v_b``); quaternions are Hamilton, scalar first (w, x, y, z). Every function takes
stacked inputs: angles (M,), rotation vectors (M, 3), matrices (M, 3, 3).
"""

from __future__ import annotations

import numpy as np


def rot_x(a: np.ndarray) -> np.ndarray:
    """Rotation by angle ``a`` (rad) about x: columns are the rotated frame's axes."""
    a = np.asarray(a, float)
    c, s = np.cos(a), np.sin(a)
    m = np.zeros(a.shape + (3, 3))
    m[..., 0, 0] = 1.0
    m[..., 1, 1], m[..., 1, 2] = c, -s
    m[..., 2, 1], m[..., 2, 2] = s, c
    return m


def rot_y(a: np.ndarray) -> np.ndarray:
    a = np.asarray(a, float)
    c, s = np.cos(a), np.sin(a)
    m = np.zeros(a.shape + (3, 3))
    m[..., 1, 1] = 1.0
    m[..., 0, 0], m[..., 0, 2] = c, s
    m[..., 2, 0], m[..., 2, 2] = -s, c
    return m


def rot_z(a: np.ndarray) -> np.ndarray:
    a = np.asarray(a, float)
    c, s = np.cos(a), np.sin(a)
    m = np.zeros(a.shape + (3, 3))
    m[..., 2, 2] = 1.0
    m[..., 0, 0], m[..., 0, 1] = c, -s
    m[..., 1, 0], m[..., 1, 1] = s, c
    return m


def skew(v: np.ndarray) -> np.ndarray:
    v = np.asarray(v, float)
    m = np.zeros(v.shape[:-1] + (3, 3))
    m[..., 0, 1], m[..., 0, 2] = -v[..., 2], v[..., 1]
    m[..., 1, 0], m[..., 1, 2] = v[..., 2], -v[..., 0]
    m[..., 2, 0], m[..., 2, 1] = -v[..., 1], v[..., 0]
    return m


def exp_so3(r: np.ndarray) -> np.ndarray:
    """Rotation matrix of rotation vector ``r`` (rad), Rodrigues with a series near zero."""
    r = np.asarray(r, float)
    th2 = np.sum(r * r, axis=-1)
    th = np.sqrt(th2)
    small = th < 1e-4
    ths = np.where(small, 1.0, th)
    a = np.where(small, 1.0 - th2 / 6.0 + th2 * th2 / 120.0, np.sin(ths) / ths)
    b = np.where(small, 0.5 - th2 / 24.0 + th2 * th2 / 720.0, (1.0 - np.cos(ths)) / (ths * ths))
    k = skew(r)
    eye = np.broadcast_to(np.eye(3), k.shape)
    return eye + a[..., None, None] * k + b[..., None, None] * (k @ k)


def dcm_to_quat(c: np.ndarray) -> np.ndarray:
    """Unit quaternion (w, x, y, z) of rotation matrix ``c`` (Shepperd's method), sign with w >= 0
    where w is the largest component; callers needing continuity fix the sign themselves."""
    c = np.asarray(c, float)
    tr = c[..., 0, 0] + c[..., 1, 1] + c[..., 2, 2]
    cand = np.stack([tr, c[..., 0, 0], c[..., 1, 1], c[..., 2, 2]], axis=-1)
    k = np.argmax(cand, axis=-1)
    q = np.empty(c.shape[:-2] + (4,))
    # case w largest
    s = np.sqrt(np.maximum(1.0 + tr, 1e-300)) * 2.0
    qw = np.stack([0.25 * s, (c[..., 2, 1] - c[..., 1, 2]) / s, (c[..., 0, 2] - c[..., 2, 0]) / s,
                   (c[..., 1, 0] - c[..., 0, 1]) / s], axis=-1)
    s = np.sqrt(np.maximum(1.0 + c[..., 0, 0] - c[..., 1, 1] - c[..., 2, 2], 1e-300)) * 2.0
    qx = np.stack([(c[..., 2, 1] - c[..., 1, 2]) / s, 0.25 * s, (c[..., 0, 1] + c[..., 1, 0]) / s,
                   (c[..., 0, 2] + c[..., 2, 0]) / s], axis=-1)
    s = np.sqrt(np.maximum(1.0 - c[..., 0, 0] + c[..., 1, 1] - c[..., 2, 2], 1e-300)) * 2.0
    qy = np.stack([(c[..., 0, 2] - c[..., 2, 0]) / s, (c[..., 0, 1] + c[..., 1, 0]) / s, 0.25 * s,
                   (c[..., 1, 2] + c[..., 2, 1]) / s], axis=-1)
    s = np.sqrt(np.maximum(1.0 - c[..., 0, 0] - c[..., 1, 1] + c[..., 2, 2], 1e-300)) * 2.0
    qz = np.stack([(c[..., 1, 0] - c[..., 0, 1]) / s, (c[..., 0, 2] + c[..., 2, 0]) / s,
                   (c[..., 1, 2] + c[..., 2, 1]) / s, 0.25 * s], axis=-1)
    q[...] = qw
    for idx, cand_q in ((1, qx), (2, qy), (3, qz)):
        sel = k == idx
        q[sel] = cand_q[sel]
    q *= np.where(q[..., :1] < 0.0, -1.0, 1.0)
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def quat_to_dcm(q: np.ndarray) -> np.ndarray:
    """Rotation matrix of the unit quaternion ``q`` (w, x, y, z)."""
    q = np.asarray(q, float)
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    m = np.empty(q.shape[:-1] + (3, 3))
    m[..., 0, 0] = 1 - 2 * (y * y + z * z)
    m[..., 0, 1] = 2 * (x * y - w * z)
    m[..., 0, 2] = 2 * (x * z + w * y)
    m[..., 1, 0] = 2 * (x * y + w * z)
    m[..., 1, 1] = 1 - 2 * (x * x + z * z)
    m[..., 1, 2] = 2 * (y * z - w * x)
    m[..., 2, 0] = 2 * (x * z - w * y)
    m[..., 2, 1] = 2 * (y * z + w * x)
    m[..., 2, 2] = 1 - 2 * (x * x + y * y)
    return m


def log_so3(c: np.ndarray) -> np.ndarray:
    """Rotation vector (rad, angle in [0, pi]) of rotation matrix ``c``."""
    q = dcm_to_quat(c)
    v = q[..., 1:]
    n = np.linalg.norm(v, axis=-1)
    w = q[..., 0]
    small = n < 1e-12
    ang = 2.0 * np.arctan2(n, w)
    scale = np.where(small, 2.0 / np.where(w == 0, 1.0, w), ang / np.where(small, 1.0, n))
    return v * scale[..., None]


def continuous_quat(q: np.ndarray) -> np.ndarray:
    """Flip signs so that consecutive quaternions lie in the same hemisphere (q and -q are equal)."""
    q = np.array(q, float)
    if len(q) > 1:
        d = np.sum(q[1:] * q[:-1], axis=-1)
        flips = np.concatenate([[1.0], np.cumprod(np.where(d < 0.0, -1.0, 1.0))])
        q *= flips[:, None]
    return q


def smoothstep(x: np.ndarray) -> np.ndarray:
    """C-infinity step: 0 for x <= 0, 1 for x >= 1, f(x) / (f(x) + f(1 - x)) with f(x) = exp(-1/x)."""
    x = np.asarray(x, float)
    out = (x >= 1.0).astype(float)
    m = (x > 0.0) & (x < 1.0)
    if m.any():
        xm = x[m]
        a, b = np.exp(-1.0 / xm), np.exp(-1.0 / (1.0 - xm))
        out[m] = a / (a + b)
    return out


def bump(x: np.ndarray) -> np.ndarray:
    """C-infinity bump: 0 outside (0, 1), peak 1 at x = 0.5 (4 S (1 - S))."""
    s = smoothstep(x)
    return 4.0 * s * (1.0 - s)


def frame_from_yz(y_axis, z_axis) -> np.ndarray:
    """Rotation whose columns are the device axes (x = y cross z, y, z) expressed in the parent frame."""
    y = np.asarray(y_axis, float)
    z = np.asarray(z_axis, float)
    y = y / np.linalg.norm(y)
    z = z - y * np.dot(y, z)
    z = z / np.linalg.norm(z)
    return np.column_stack([np.cross(y, z), y, z])
