"""The walking simulator: truth consistency (re-integration), sensor model, labels, determinism."""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np
import pytest

from estimator.sim import CONTEXTS, SensorErrors, SimWalk, simulate_walk
from estimator.sim import _earth
from estimator.sim._math import quat_to_dcm

DEG = math.pi / 180.0
LABELS = {"static", "quasi_static", "walking", "high_dynamics"}
WALKS = ("hold", "ear", "dangling", "pocket", "backpack", "mixed")


@lru_cache(maxsize=None)
def walk(context: str, seed: int = 3, duration: float = 60.0, errors: SensorErrors | None = None,
         **kw) -> SimWalk:
    return simulate_walk(context, duration, seed, final_static_s=10.0,
                         errors=SensorErrors.none() if errors is None else errors, **kw)


# ------------------------------------------------------------------------------------------------
# An independent strapdown integrator (plain floats): RK4 over each sample interval, with the rate
# and specific force at the interval midpoint from a cubic Lagrange fit through 4 samples. Both are
# 4th order, so at 100 Hz its own error stays far below the tolerances below.
# ------------------------------------------------------------------------------------------------


def _qmul(a, b):
    w1, x1, y1, z1 = a
    w2, x2, y2, z2 = b
    return (w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2, w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
            w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2, w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2)


def _rot(q, v):  # C(q) v
    w, x, y, z = q
    return (
        (1 - 2 * (y * y + z * z)) * v[0] + 2 * (x * y - w * z) * v[1] + 2 * (x * z + w * y) * v[2],
        2 * (x * y + w * z) * v[0] + (1 - 2 * (x * x + z * z)) * v[1] + 2 * (y * z - w * x) * v[2],
        2 * (x * z - w * y) * v[0] + 2 * (y * z + w * x) * v[1] + (1 - 2 * (x * x + y * y)) * v[2],
    )


def _rot_t(q, v):  # C(q)^T v
    return _rot((q[0], -q[1], -q[2], -q[3]), v)


A, E2, WIE = _earth.A_M, _earth.E2, _earth.OMEGA_IE_RAD_S


def _deriv(q, v, p, w_ib, f_b, lat0, r_m0):
    lat = lat0 + p[0] / (r_m0 - p[2])
    h = -p[2]
    s = math.sin(lat)
    d = 1.0 - E2 * s * s
    r_m, r_n = A * (1 - E2) / d**1.5, A / math.sqrt(d)
    wie = (WIE * math.cos(lat), 0.0, -WIE * s)
    wen = (v[1] / (r_n + h), -v[0] / (r_m + h), -v[1] * math.tan(lat) / (r_n + h))
    win = (wie[0] + wen[0], wie[1] + wen[1], wie[2] + wen[2])
    wb = _rot_t(q, win)
    w_nb = (0.0, w_ib[0] - wb[0], w_ib[1] - wb[1], w_ib[2] - wb[2])
    qd = tuple(0.5 * c for c in _qmul(q, w_nb))
    g = 9.7803253359 * (1.0 + 0.00193185265241 * s * s) / math.sqrt(d) - 3.086e-6 * h
    fn = _rot(q, f_b)
    c = (2 * wie[0] + wen[0], 2 * wie[1] + wen[1], 2 * wie[2] + wen[2])
    cor = (c[1] * v[2] - c[2] * v[1], c[2] * v[0] - c[0] * v[2], c[0] * v[1] - c[1] * v[0])
    vd = (fn[0] - cor[0], fn[1] - cor[1], fn[2] + g - cor[2])
    return qd, vd, v


def _midpoints(t, y):
    """Cubic Lagrange value at the middle of every interval (samples k-1..k+2, clamped at the ends)."""
    n = len(t)
    k = np.arange(n - 1)
    i0 = np.clip(k - 1, 0, n - 4)
    ts = np.stack([t[i0 + j] for j in range(4)], axis=1)
    x = 0.5 * (t[k] + t[k + 1])
    out = np.zeros((n - 1, y.shape[1]))
    for j in range(4):
        lj = np.ones(n - 1)
        for m in range(4):
            if m != j:
                lj *= (x - ts[:, m]) / (ts[:, j] - ts[:, m])
        out += lj[:, None] * y[i0 + j]
    return out


def reintegrate(w: SimWalk, t_end: float):
    """Integrate the truth rate and specific force from the true initial state; return the max
    attitude error (deg) and max position error (m) against the truth up to ``t_end``."""
    n = int(np.searchsorted(w.t_s, t_end))
    t = w.t_s[:n]
    om, fb = w.omega_ib_b_rad_s[:n], w.f_b_m_s2[:n]
    om_m, fb_m = _midpoints(t, om), _midpoints(t, fb)
    lat0 = w.latitude_deg * DEG
    s = math.sin(lat0)
    r_m0 = A * (1 - E2) / (1 - E2 * s * s) ** 1.5
    q = tuple(w.q_nb[0])
    v = tuple(w.vel_n_m_s[0])
    p = tuple(w.pos_n_m[0])
    om, fb, om_m, fb_m = om.tolist(), fb.tolist(), om_m.tolist(), fb_m.tolist()
    q_true, p_true = w.q_nb[:n], w.pos_n_m[:n]
    qs, ps = np.empty((n, 4)), np.empty((n, 3))
    qs[0], ps[0] = q, p
    for k in range(n - 1):
        dt = t[k + 1] - t[k]
        stages = ((om[k], fb[k], 0.0), (om_m[k], fb_m[k], 0.5), (om_m[k], fb_m[k], 0.5),
                  (om[k + 1], fb[k + 1], 1.0))
        ks = []
        for i, (wi, fi, c) in enumerate(stages):
            if i == 0:
                cq, cv, cp = q, v, p
            else:
                dq, dv, dp = ks[-1]
                h = c * dt
                cq = tuple(a + h * b for a, b in zip(q, dq))
                cv = tuple(a + h * b for a, b in zip(v, dv))
                cp = tuple(a + h * b for a, b in zip(p, dp))
            ks.append(_deriv(cq, cv, cp, wi, fi, lat0, r_m0))
        (q1, v1, p1), (q2, v2, p2), (q3, v3, p3), (q4, v4, p4) = ks
        h6 = dt / 6.0
        q = tuple(a + h6 * (b + 2 * c + 2 * d + e) for a, b, c, d, e in zip(q, q1, q2, q3, q4))
        v = tuple(a + h6 * (b + 2 * c + 2 * d + e) for a, b, c, d, e in zip(v, v1, v2, v3, v4))
        p = tuple(a + h6 * (b + 2 * c + 2 * d + e) for a, b, c, d, e in zip(p, p1, p2, p3, p4))
        nq = math.sqrt(sum(c * c for c in q))
        q = tuple(c / nq for c in q)
        qs[k + 1], ps[k + 1] = q, p
    dots = np.abs(np.sum(qs * q_true, axis=1)).clip(max=1.0)
    att_err_deg = np.degrees(2.0 * np.arccos(dots))
    pos_err = np.linalg.norm(ps - p_true, axis=1)
    return float(att_err_deg.max()), float(pos_err.max())


# Tolerances: the integrator above, on this simulator at 100 Hz, stays below 0.001 deg and 1 cm
# over 60 s in every context (measured: <= 3e-4 deg, <= 6 mm; dangling and pocket are the worst).
# 3 cm still fails on real truth errors: leaving out the Coriolis term (2 omega_ie x v ~ 2e-4 m/s^2)
# alone gives ~0.35 m after 60 s (tested below), and a rate error of 0.001 deg/s integrates to
# 0.06 deg of attitude, which tilts gravity into ~0.3 m of position error.
ATT_TOL_DEG = 0.05
POS_TOL_M = 0.03


@pytest.mark.parametrize("context", CONTEXTS)
def test_truth_reintegrates_to_attitude_and_position(context):
    w = walk(context)
    att, pos = reintegrate(w, 60.0)
    assert att < ATT_TOL_DEG, f"{context}: attitude error {att:.4f} deg"
    assert pos < POS_TOL_M, f"{context}: position error {pos:.4f} m"


def test_truth_reintegrates_with_jitter_and_dropouts():
    e = SensorErrors.none().with_(timestamp_jitter_s=0.2e-3, dropouts_per_min=3.0)
    w = walk("hold", seed=4, errors=e)
    dt = np.diff(w.t_s)
    assert dt.std() > 1e-4 and dt.max() > 1.5 / w.rate_hz  # jitter and at least one dropout
    att, pos = reintegrate(w, 60.0)
    assert att < ATT_TOL_DEG and pos < POS_TOL_M, (att, pos)


def test_reintegration_detects_a_missing_coriolis_term():
    """The check above can fail: the same walk with the Coriolis term dropped from f_b diverges."""
    w = walk("backpack")
    lat = w.latitude_deg * DEG
    wie = np.array([math.cos(lat), 0.0, -math.sin(lat)]) * WIE
    cor_n = np.cross(2 * wie, w.vel_n_m_s)
    c_bn = np.swapaxes(quat_to_dcm(w.q_nb), 1, 2)
    bad = SimWalk(**{**w.__dict__, "f_b_m_s2": w.f_b_m_s2 - np.einsum("nij,nj->ni", c_bn, cor_n)})
    _, pos = reintegrate(bad, 60.0)
    assert pos > 3 * POS_TOL_M


# ------------------------------------------------------------------------------------------------
# Physics of particular moments
# ------------------------------------------------------------------------------------------------


def test_flat_screen_up_at_rest_reads_plus_g_and_earth_rate():
    w = walk("bench")
    rest = (w.label == "static") & (w.t_s < 3.0)
    assert rest.sum() > 200
    f = w.f_b_m_s2[rest]
    g = _earth.gravity_m_s2(w.latitude_deg * DEG, -w.pos_n_m[rest, 2])
    assert np.all(np.abs(f[:, :2]) < 0.2)  # tilt below 1 deg
    np.testing.assert_allclose(np.linalg.norm(f, axis=1), g, rtol=1e-9)
    assert np.all(f[:, 2] > 9.79)
    np.testing.assert_allclose(np.linalg.norm(w.omega_ib_b_rad_s[rest], axis=1), WIE, rtol=1e-6)
    assert np.abs(w.vel_n_m_s[rest]).max() < 1e-9


def test_bench_rests_in_several_orientations_and_turns_fast():
    w = simulate_walk("bench", 120.0, 7, errors=SensorErrors.none())
    static = w.label == "static"
    # gravity direction per static sample, clustered to 10 deg
    up = w.f_b_m_s2[static] / np.linalg.norm(w.f_b_m_s2[static], axis=1, keepdims=True)
    dirs = np.unique(np.round(up * 3.0), axis=0)
    assert len(dirs) >= 2
    hd = w.label == "high_dynamics"
    assert np.degrees(np.linalg.norm(w.omega_ib_b_rad_s[hd], axis=1)).max() > 90.0
    assert not (w.label == "walking").any()
    assert np.all(np.linalg.norm(w.vel_n_m_s[static], axis=1) < 1e-9)


@pytest.mark.parametrize("context", WALKS)
def test_walk_labels_and_gait(context):
    w = walk(context, seed=5, duration=90.0)
    assert set(np.unique(w.label)) <= LABELS
    assert np.all(w.label[w.t_s < 1.9] == "quasi_static")
    final = w.t_s >= w.static_start_s
    assert np.all(w.label[final] == "quasi_static")
    assert w.static_start_s == pytest.approx(80.0)
    walking = w.label == "walking"
    assert walking.mean() > 0.6
    assert "high_dynamics" in w.label
    # walking pace and step frequency from the vertical specific force
    k = int(w.rate_hz)  # chord over ~1 s (about two steps) averages out the swing of a limb
    chord = np.linalg.norm(w.pos_n_m[k:, :2] - w.pos_n_m[:-k, :2], axis=1)[walking[k:] & walking[:-k]]
    assert 1.0 < np.median(chord) < 1.6
    c_nb = quat_to_dcm(w.q_nb)
    f_d = np.einsum("nij,nj->ni", c_nb, w.f_b_m_s2)[:, 2]
    seg = f_d[walking][:4096] - f_d[walking][:4096].mean()
    freq = np.fft.rfftfreq(len(seg), 1.0 / w.rate_hz)
    spec = np.abs(np.fft.rfft(seg * np.hanning(len(seg))))
    f_peak = freq[np.argmax(spec * (freq > 0.5))]
    assert 1.65 < f_peak < 2.05, f_peak
    # the walker goes round corners: the heading changes by well over 90 deg
    vel = w.vel_n_m_s[walking]
    heading = np.unwrap(np.arctan2(vel[:, 1], vel[:, 0]))
    assert np.ptp(heading) > 80 * DEG
    # the final period is held still in the hand: tremor only
    q_fin = w.q_nb[final]
    ang = np.degrees(2 * np.arccos(np.abs(q_fin @ q_fin[0]).clip(max=1.0)))
    assert ang.max() < 1.0
    assert np.ptp(w.pos_n_m[final], axis=0).max() < 0.01
    rate = np.degrees(np.linalg.norm(w.omega_ib_b_rad_s[final], axis=1))
    assert 0.01 < rate.mean() < 2.0
    # high dynamics are genuinely fast moments
    hd = w.label == "high_dynamics"
    assert np.degrees(np.linalg.norm(w.omega_ib_b_rad_s[hd], axis=1)).max() > 60.0


def test_context_poses():
    """Gravity in the device frame while standing at the start matches each carrying pose."""
    g = 9.806
    up = {c: walk(c, seed=6).f_b_m_s2[:150].mean(axis=0) / g for c in WALKS}
    assert up["hold"][2] > 0.7 and 0.4 < up["hold"][1] < 0.7  # screen up, tilted 30-40 deg
    assert up["ear"][1] > 0.8 and abs(up["ear"][2]) < 0.4  # y up, roll 70-90 deg
    assert abs(up["dangling"][1]) > 0.9  # long axis along the hanging arm
    assert abs(up["pocket"][1]) > 0.85  # long axis roughly vertical
    assert up["backpack"][1] > 0.9
    d = walk("dangling", seed=6)
    walking = d.label == "walking"
    # the swing axis of a dangling phone is its z axis here (screen towards the leg): +-30-45 deg
    assert np.degrees(np.abs(d.omega_ib_b_rad_s[walking, 2]).max()) > 150.0


def test_mixed_switches_poses():
    w = simulate_walk("mixed", 150.0, 2, errors=SensorErrors.none())
    walking = w.label == "walking"
    up = w.f_b_m_s2 / np.linalg.norm(w.f_b_m_s2, axis=1, keepdims=True)
    # 2 s moving averages of the gravity direction visit clearly different poses
    k = int(2 * w.rate_hz)
    sm = np.array([up[i:i + k].mean(axis=0) for i in range(0, len(up) - k, k) if walking[i:i + k].all()])
    sm /= np.linalg.norm(sm, axis=1, keepdims=True)
    angles = np.degrees(np.arccos((sm @ sm.T).clip(-1, 1)))
    assert angles.max() > 60.0
    hd = np.flatnonzero(np.diff((w.label == "high_dynamics").astype(int)) == 1)
    assert len(hd) >= 3  # transitions and gestures


# ------------------------------------------------------------------------------------------------
# Sensor model
# ------------------------------------------------------------------------------------------------


def test_magnetometer_model_matches_truth():
    e = SensorErrors().with_(mag_noise_uT=(0.0, 0.0), mag_lsb_uT=None, mag_anomalies_per_min=0.0)
    w = simulate_walk("pocket", 40.0, 11, final_static_s=10.0, errors=e)
    rows = ~np.isnan(w.mag_uT[:, 0])
    c_bn = np.swapaxes(quat_to_dcm(w.q_nb[rows]), 1, 2)
    expect = np.einsum("ij,njk,k->ni", w.mag_soft_iron, c_bn, w.mag_earth_n_uT) + w.mag_hard_iron_uT
    np.testing.assert_allclose(w.mag_uT[rows], expect, atol=1e-9)
    assert np.allclose(w.mag_soft_iron, w.mag_soft_iron.T)
    assert np.abs(w.mag_soft_iron - np.eye(3)).max() <= 0.05
    assert np.abs(w.mag_hard_iron_uT).max() <= 60.0
    f = np.linalg.norm(w.mag_earth_n_uT)
    assert 45 <= f <= 55 and 55 <= np.degrees(np.arcsin(w.mag_earth_n_uT[2] / f)) <= 65
    # magnetometer rows at ~50 Hz
    rate = rows.sum() / (w.t_s[-1] - w.t_s[0])
    assert 48.0 < rate < 51.0


def test_magnetic_anomalies_are_local_and_seconds_long():
    w = simulate_walk("hold", 240.0, 12)
    d = np.linalg.norm(w.mag_disturbance_n_uT, axis=1)
    assert 4.0 < d.max() < 21.0
    strong = d > 0.5 * d.max()
    assert 0.002 < strong.mean() < 0.2  # localised
    runs = np.diff(np.flatnonzero(np.diff(np.concatenate([[0], strong.astype(int), [0]]))))[::2]
    assert 0.5 < runs.max() / w.rate_hz < 15.0  # lasting seconds
    rows = ~np.isnan(w.mag_uT[:, 0])
    c_bn = np.swapaxes(quat_to_dcm(w.q_nb[rows]), 1, 2)
    m = w.mag_earth_n_uT[None] + w.mag_disturbance_n_uT[rows]
    expect = np.einsum("ij,njk,nk->ni", w.mag_soft_iron, c_bn, m) + w.mag_hard_iron_uT
    assert np.abs(w.mag_uT[rows] - expect).std() < 0.6  # noise + 0.15 uT quantisation


def test_gyro_and_accel_error_model():
    e = SensorErrors().with_(gyro_bits=None, accel_bits=None)
    w = simulate_walk("ear", 120.0, 21, final_static_s=10.0, errors=e)
    res = w.gyro_rad_s - (1 + w.gyro_scale_error) * w.omega_ib_b_rad_s - w.gyro_bias_rad_s
    sigma = res.std(axis=0) / np.sqrt(w.rate_hz)  # noise density
    assert np.all((sigma > 0.0065 * DEG) & (sigma < 0.0105 * DEG))
    assert abs(res.mean()) < 1e-3
    b = w.gyro_bias_rad_s
    assert np.abs(b[0]).max() < 1.1 * DEG
    drift = b - b[0]
    assert 0.002 * DEG < np.abs(drift).max() < 0.2 * DEG  # Gauss-Markov + temperature
    assert 0.3 < w.temp_true_C[-1] - w.temp_true_C[0] < 3.0  # warming up by 1-3 C
    assert np.abs(w.gyro_scale_error).max() < 0.03
    ares = w.accel_m_s2 - (1 + w.accel_scale_error) * w.f_b_m_s2 - w.accel_bias_m_s2
    asig = ares.std(axis=0) / np.sqrt(w.rate_hz) / 9.80665
    assert np.all((asig > 140e-6) & (asig < 210e-6))


def test_injected_bias_and_quantisation():
    inj = (3 * DEG, -3 * DEG, 3 * DEG)
    e = SensorErrors().with_(gyro_bias_offset_rad_s=inj)
    w = simulate_walk("backpack", 30.0, 5, final_static_s=10.0, errors=e)
    assert np.all(np.abs(w.gyro_bias_rad_s[0] - np.array(inj)) < 1.1 * DEG)
    lsb = 2 * 2000 * DEG / 65536
    k = w.gyro_rad_s / lsb
    np.testing.assert_allclose(k, np.round(k), atol=1e-6)
    alsb = 2 * 8 * 9.80665 / 65536
    np.testing.assert_allclose(w.accel_m_s2 / alsb, np.round(w.accel_m_s2 / alsb), atol=1e-6)


def test_error_free_run_is_exact():
    w = walk("dangling")
    np.testing.assert_array_equal(w.gyro_rad_s, w.omega_ib_b_rad_s)
    np.testing.assert_array_equal(w.accel_m_s2, w.f_b_m_s2)
    assert not w.gyro_bias_rad_s.any()
    np.testing.assert_allclose(np.diff(w.t_s), 1.0 / w.rate_hz, rtol=1e-9)


def test_timestamps_strictly_increasing_with_jitter_and_dropouts():
    w = simulate_walk("mixed", 180.0, 8)
    dt = np.diff(w.t_s)
    assert np.all(dt > 0)
    regular = dt < 1.5 / w.rate_hz
    assert 0.1e-3 < np.std(dt[regular]) / np.sqrt(2) < 0.3e-3
    assert 0 < (~regular).sum() < 20
    assert len(w.t_s) == len(w.gyro_rad_s) == len(w.label) == len(w.q_nb)
    np.testing.assert_allclose(np.linalg.norm(w.q_nb, axis=1), 1.0, atol=1e-12)
    assert np.all(np.sum(w.q_nb[1:] * w.q_nb[:-1], axis=1) > 0.9)  # continuous sign


# ------------------------------------------------------------------------------------------------
# Determinism, arguments, interfaces
# ------------------------------------------------------------------------------------------------

ARRAYS = ("t_s", "gyro_rad_s", "accel_m_s2", "mag_uT", "temp_C", "gyro_bias_rad_s", "q_nb", "pos_n_m",
          "vel_n_m_s", "omega_ib_b_rad_s", "f_b_m_s2", "label", "mag_hard_iron_uT", "mag_soft_iron")


@pytest.mark.parametrize("context", CONTEXTS)
def test_every_context_is_deterministic(context):
    a = simulate_walk(context, 30.0, 9, final_static_s=5.0)
    b = simulate_walk(context, 30.0, 9, final_static_s=5.0)
    for name in ARRAYS:
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)
    c = simulate_walk(context, 30.0, 10, final_static_s=5.0)
    assert not np.array_equal(a.q_nb[: len(c.q_nb)][:100], c.q_nb[:100])
    assert not np.array_equal(a.gyro_bias_rad_s[0], c.gyro_bias_rad_s[0])
    assert a.context == context and a.seed == 9 and a.rate_hz == 100.0


def test_errors_do_not_change_the_motion():
    e = SensorErrors().with_(timestamp_jitter_s=0.0, dropouts_per_min=0.0)
    a = simulate_walk("pocket", 30.0, 1, final_static_s=5.0, errors=e)
    b = simulate_walk("pocket", 30.0, 1, final_static_s=5.0, errors=SensorErrors.none())
    np.testing.assert_array_equal(a.pos_n_m, b.pos_n_m)
    np.testing.assert_array_equal(a.q_nb, b.q_nb)


def test_options():
    w = simulate_walk("hold", 30.0, 1, final_static_s=5.0, with_mag=False, rate_hz=200.0)
    assert w.mag_uT is None
    assert 5900 < len(w.t_s) <= 6000
    w = simulate_walk("hold", 30.0, 1, final_static_s=5.0, mag_rate_hz=100.0)
    assert not np.isnan(w.mag_uT).any()


def test_feed_arrays_drive_an_array_feed():
    from drivers.feed import ArrayFeed

    w = walk("hold", seed=2)
    feed = ArrayFeed(*w.to_feed_arrays())
    k = 1234
    v = feed.at(float(w.t_s[k] - w.t_s[0]))
    np.testing.assert_allclose(v.gyro_rad_s, w.gyro_rad_s[k])
    np.testing.assert_allclose(v.accel_m_s2, w.accel_m_s2[k])
    assert v.mag_uT is not None


@pytest.mark.parametrize("kwargs, match", [
    (dict(context="running"), "unknown context"),
    (dict(duration_s=0.0), "positive"),
    (dict(duration_s=-5.0), "positive"),
    (dict(duration_s=25.0), "at least"),
    (dict(rate_hz=0.0), "rate_hz"),
    (dict(seed=-1), "seed"),
])
def test_bad_arguments(kwargs, match):
    args = dict(context="hold", duration_s=60.0, seed=1) | kwargs
    with pytest.raises(ValueError, match=match):
        simulate_walk(args.pop("context"), args.pop("duration_s"), args.pop("seed"), **args)


def test_gauss_markov_matches_the_recursion():
    from estimator.sim.walk import _gauss_markov

    t = np.cumsum(np.random.default_rng(0).uniform(0.005, 0.015, 3000))
    sig, tau = np.array([1.0, 0.5]), np.array([0.5, 20.0])  # several blocks for the first column
    x = _gauss_markov(t, sig, tau, np.random.default_rng(1))
    w = np.random.default_rng(1).standard_normal((len(t), 2))
    y = np.empty_like(x)
    y[0] = sig * w[0]
    for k in range(1, len(t)):
        ph = np.exp(-(t[k] - t[k - 1]) / tau)
        y[k] = ph * y[k - 1] + sig * np.sqrt(1 - ph * ph) * w[k]
    np.testing.assert_allclose(x, y, atol=1e-12)
    assert 0.8 < x[:, 0].std() < 1.2


def test_benchmark_simulation_speed():
    """Benchmark (prints figures, asserts nothing about time): 180 s at 100 Hz per context."""
    import time

    for context in CONTEXTS:
        t0 = time.perf_counter()
        w = simulate_walk(context, 180.0, 1)
        dt = time.perf_counter() - t0
        print(f"\nsimulate_walk({context!r}, 180 s, 100 Hz): {dt:.3f} s, {len(w.t_s) / dt:,.0f} samples/s")
