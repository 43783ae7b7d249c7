"""An in-walk gyro-bias reference for walks that have no static period (benchmark side only).

The Tyrex walks' static reference was taken 10-65 minutes before them. This batch fit gives a second,
independent reference *during* each walk, without the calibrator's motion model (no pseudo-velocity,
no stride constraint, no Kalman filter):

- ``R(t)`` is the body-to-world attitude integrated from ``gyro - b``.
- Over a window of a whole number of gait cycles the velocity change is about zero, so the
  window-mean world-frame specific force must be vertical, whatever the linear acceleration does
  inside the cycle; the window-mean world-frame magnetic field must be one constant vector.
- A bias error ``db`` tilts the integrated world frame by ``A(t) db`` with ``A(t) = int R dt``.
- Unknowns: ``db`` (3), the initial tilt (2), the field (3), and a walking velocity that is constant
  in the device's stride-averaged heading (2; it absorbs the acceleration of turning). Gauss-Newton,
  re-integrating the gyro at each step; the gravity and field rows are weighted by their residuals.
- Uncertainty: a moving-block bootstrap (10 s blocks) of the final linear system, combined with the
  spread over window choices (1, 2 or 3 cycles, half-window phase shift).

Checked in ``tests/test_inwalk.py``: on a simulated walk it recovers the true bias, and an offset
added to the gyro moves the fit by exactly that offset. On real walks its systematics (indoor
magnetic disturbances, non-constant walking velocity) are larger than the bootstrap: treat it as
+-0.1-0.2 deg/s per walk, +-0.3-0.4 where an axis is weakly constrained.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.spatial.transform import Rotation

__all__ = ["stride_period_s", "inwalk_bias", "inwalk_reference"]

G_M_S2 = 9.81


def stride_period_s(t_s: np.ndarray, accel_m_s2: np.ndarray) -> float:
    """The gait cycle (two steps), from the autocorrelation of the accelerometer norm (0.8-1.6 s)."""
    dt = float(np.median(np.diff(t_s)))
    x = np.linalg.norm(accel_m_s2, axis=1)
    x = x - x.mean()
    n = x.size
    ac = np.fft.irfft(np.abs(np.fft.rfft(x, 2 * n)) ** 2)[:n]
    lags = np.arange(n) * dt
    sel = (lags > 0.8) & (lags < 1.6)
    return float(lags[sel][np.argmax(ac[sel])])


def _integrate(t_s, gyro_rad_s, b_rad_s, R0):
    dt = np.diff(t_s)
    dR = Rotation.from_rotvec(0.5 * (gyro_rad_s[:-1] + gyro_rad_s[1:] - 2 * b_rad_s) * dt[:, None]).as_matrix()
    R = np.empty((t_s.size, 3, 3))
    R[0] = R0
    for k in range(dt.size):
        R[k + 1] = R[k] @ dR[k]
    return R


def _skew(v):
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


def _central_diff(a):
    d = np.empty_like(a)
    d[1:-1] = 0.5 * (a[2:] - a[:-2])
    d[0], d[-1] = a[1] - a[0], a[-1] - a[-2]
    return d


def inwalk_bias(t_s, gyro_rad_s, accel_m_s2, mag_cal_uT, stride_s, *, n_cycles: float = 1.0,
                phase: float = 0.0, b0_rad_s=None, iters: int = 12, n_boot: int = 200, seed: int = 0) -> dict:
    """Batch fit of a constant gyro bias over one walk. ``mag_cal_uT``: hard iron removed, at the gyro
    times. Returns ``bias_rad_s`` (3,), ``sd_boot_rad_s`` (3,), ``n_windows``, ``gravity_b`` (the mean
    gravity direction in body axes: the axis along it is constrained by the magnetometer only)."""
    t, om, f, m = (np.asarray(a, float) for a in (t_s, gyro_rad_s, accel_m_s2, mag_cal_uT))
    dt = float(np.median(np.diff(t)))
    step = stride_s * n_cycles / dt
    edges = np.arange(phase * step, t.size - 1, step).astype(int)
    W = list(zip(edges[:-1], edges[1:]))
    if len(W) < 10:
        raise ValueError(f"walk too short for the in-walk fit: {len(W)} windows")
    b = np.zeros(3) if b0_rad_s is None else np.array(b0_rad_s, float)
    f0 = f[W[0][0]:W[0][1]].mean(axis=0)
    z = f0 / np.linalg.norm(f0)
    x = np.cross([0.0, 1.0, 0.0], z)
    x /= np.linalg.norm(x)
    R0 = np.vstack([x, np.cross(z, x), z])  # level start, heading arbitrary
    g_mean = f.mean(axis=0) / np.linalg.norm(f.mean(axis=0))
    e = np.eye(3)[np.argmin(np.abs(g_mean))]
    h_b = e - e.dot(g_mean) * g_mean  # a body axis that stays roughly horizontal: the device's heading
    h_b /= np.linalg.norm(h_b)
    Tk = np.array([(j - i) * dt for i, j in W])
    wg = wm = 1.0
    for it in range(iters):
        R = _integrate(t, om, b, R0)
        A = np.concatenate([np.zeros((1, 3, 3)), np.cumsum(0.5 * (R[1:] + R[:-1]) * np.diff(t)[:, None, None], 0)])
        fw = np.einsum("nij,nj->ni", R, f)
        mw = np.einsum("nij,nj->ni", R, m)
        ug = np.array([fw[i:j].mean(0) for i, j in W]) / G_M_S2
        um = np.array([mw[i:j].mean(0) for i, j in W])
        Ak = np.array([A[i:j].mean(0) for i, j in W])
        Rk = np.array([R[i:j].mean(0) for i, j in W])
        m_ref = um.mean(0)
        m_norm = float(np.linalg.norm(m_ref))
        hw = Rk @ h_b
        psi = np.unwrap(np.arctan2(hw[:, 1], hw[:, 0]))
        dc, ds = _central_diff(np.cos(psi)), _central_diff(np.sin(psi))
        S = -_skew(m_ref) / m_norm
        rows, res, grp = [], [], []
        for k in range(len(W)):
            # gravity: horizontal part of the mean specific force = (tilt + A db) x e3 + dv / (g T)
            for comp, sgn, src in ((0, 1.0, 1), (1, -1.0, 0)):
                J = np.zeros(10)
                J[0:3] = sgn * Ak[k, src]
                J[3 + src] = sgn
                J[8:10] = (np.array([dc[k], -ds[k]]) if comp == 0 else np.array([ds[k], dc[k]])) / (G_M_S2 * Tk[k])
                rows.append(J * wg); res.append(ug[k, comp] * wg); grp.append(k)
            # field: constant in the world frame
            for comp in range(3):
                J = np.zeros(10)
                J[0:3] = S[comp] @ Ak[k]
                J[3:5] = S[comp, 0:2]
                J[5 + comp] = 1.0 / m_norm
                rows.append(J * wm); res.append((um[k, comp] - m_ref[comp]) / m_norm * wm); grp.append(k)
        J, r, grp = np.array(rows), np.array(res), np.array(grp)
        dx = np.linalg.lstsq(J, r, rcond=None)[0]
        b = b + dx[0:3]
        tilt = np.zeros(3)
        tilt[0:2] = dx[3:5]
        R0 = Rotation.from_rotvec(-tilt).as_matrix() @ R0
        rr = r - J @ dx
        is_g = np.arange(r.size) % 5 < 2  # rows per window: 2 gravity, then 3 field
        wg = 1.0 / math.sqrt(np.mean((rr[is_g] / wg) ** 2))
        wm = 1.0 / math.sqrt(np.mean((rr[~is_g] / wm) ** 2))
        if np.abs(dx[0:3]).max() < 1e-7 and it > 2:
            break
    rng = np.random.default_rng(seed)
    n_w = len(W)
    block = max(1, int(round(10.0 / (stride_s * n_cycles))))
    by_w = [np.flatnonzero(grp == k) for k in range(n_w)]
    boot = []
    for _ in range(n_boot):
        starts = rng.integers(0, n_w - block + 1, int(np.ceil(n_w / block)))
        ws = np.concatenate([np.arange(s, s + block) for s in starts])[:n_w]
        ii = np.concatenate([by_w[k] for k in ws])
        boot.append(np.linalg.lstsq(J[ii], r[ii], rcond=None)[0][0:3])
    sd = np.std(boot, axis=0) if boot else np.zeros(3)
    return {"bias_rad_s": b, "sd_boot_rad_s": sd, "n_windows": n_w, "gravity_b": g_mean}


def inwalk_reference(t_s, gyro_rad_s, accel_m_s2, mag_cal_uT, b0_rad_s=None, n_boot: int = 200) -> dict:
    """The fit plus its window-choice spread: ``bias_rad_s`` and ``sd_rad_s`` (bootstrap and spread).

    ``b0_rad_s``: where Gauss-Newton starts (e.g. a static reference). It must be within about 1 deg/s
    on the axis along gravity: from 4 deg/s off, the heading turns by 500 deg over a 2-minute walk and
    the linearisation fails."""
    L = stride_period_s(t_s, accel_m_s2)
    main = inwalk_bias(t_s, gyro_rad_s, accel_m_s2, mag_cal_uT, L, b0_rad_s=b0_rad_s, n_boot=n_boot)
    variants = [main["bias_rad_s"]]
    for kw in ({"n_cycles": 2.0}, {"n_cycles": 3.0}, {"phase": 0.5}):
        variants.append(inwalk_bias(t_s, gyro_rad_s, accel_m_s2, mag_cal_uT, L, b0_rad_s=main["bias_rad_s"],
                                    n_boot=0, **kw)["bias_rad_s"])
    spread = np.std(variants, axis=0)
    return {"bias_rad_s": main["bias_rad_s"], "sd_rad_s": np.hypot(main["sd_boot_rad_s"], spread),
            "stride_s": L, "gravity_b": main["gravity_b"]}
