"""Static / quasi-static reference detector on the shared static segments (data/real/*/SOURCE.md)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from estimator.reference import detect_static_periods, final_reference_period, reference_bias

REAL = Path(__file__).resolve().parents[2] / "shared" / "data" / "real"
if not REAL.is_dir():
    REAL = Path("/work/shared/data/real")
needs_data = pytest.mark.skipif(not REAL.is_dir(), reason="shared data not present")

# (recording, [(start, end) s from the first sample, segment mean deg/s], reference deg/s, tol deg/s)
CASES = [
    ("tyrex-attitude-smartphones/android/calib_gyr_Nexus5_d1",
     [((0.0, 21.0), (0.667, 0.006, 4.287))], (0.667, 0.006, 4.287), 0.03),
    ("tyrex-attitude-smartphones/android/calib_acc_Nexus5_d1",
     [((12.75, 16.0), (0.677, 0.031, 4.076)), ((19.5, 22.5), (0.717, 0.011, 4.065)),
      ((24.25, 27.5), (0.747, 0.003, 4.062)), ((42.75, 46.75), (0.743, 0.115, 4.230)),
      ((49.75, 52.75), (0.739, 0.093, 4.217))], (0.726, 0.055, 4.136), 0.03),
    ("xio-fusion-sample/sensor_data.csv",
     [((2.75, 7.25), (-0.003, 0.009, 0.018)), ((73.5, 78.5), (0.001, 0.001, 0.009)),
      ((120.25, 130.5), (0.013, -0.005, -0.004))], (0.007, -0.001, 0.004), 0.03),
    ("xio-gait-tracking-ngimu/short_walk.csv", [((0.75, 10.25), (-0.090, -0.149, -0.090))],
     (-0.090, -0.149, -0.090), 0.05),
    ("xio-gait-tracking-ngimu/long_walk.csv",
     [((1.25, 11.5), (-0.053, 0.061, -0.069)), ((58.5, 67.75), (0.105, 0.077, -0.002))],
     (0.021, 0.069, -0.038), 0.1),
    # Sitting/standing with the sensor on the body: sway; SOURCE gives 0.2-0.3 deg/s between segments.
    ("mobgap-example-lowerback/MS/001/TimeMeasure1_Test11_Trial1.csv",
     [((0.5, 7.75), None), ((83.5, 93.5), None), ((170.0, 184.0), None), ((183.5, 198.75), None)],
     (-0.456, -0.943, -0.178), 0.1),
    ("mobgap-example-lowerback/HA/002/TimeMeasure1_Test11_Trial1.csv",
     [((81.5, 86.0), None), ((85.75, 140.25), None)], (0.450, 0.327, -0.165), 0.1),
]


def _overlap(a, b):
    return max(0.0, min(a[1], b[1]) - max(a[0], b[0]))


@needs_data
@pytest.mark.parametrize("name,segments,ref_dps,tol", CASES, ids=[c[0].split("/")[-2] + "/" + c[0].split("/")[-1] for c in CASES])
def test_detects_listed_static_segments(name, segments, ref_dps, tol):
    from app.io import load_recording

    rec = load_recording(REAL / name)
    t0 = rec.t_s[0]
    periods = [(a - t0, b - t0) for a, b in detect_static_periods(rec.t_s, rec.gyro_rad_s, rec.accel_m_s2)]
    used = set()
    for seg, mean_dps in segments:
        best = max(periods, key=lambda p: _overlap(p, seg), default=None)
        assert best is not None and _overlap(best, seg) >= 0.6 * (seg[1] - seg[0]), (seg, periods)
        used.add(best)
        if mean_dps is not None:
            # Mean over the detected period against SOURCE's mean over the listed segment.
            m, s, n = reference_bias(rec.t_s - t0, rec.gyro_rad_s, *best)
            np.testing.assert_allclose(np.degrees(m), mean_dps, atol=max(tol, 0.05))
            assert n > 100 and np.all(s < 0.02)
    # Sample-weighted mean over the detected periods that cover listed segments = SOURCE's reference.
    stats = [reference_bias(rec.t_s - t0, rec.gyro_rad_s, *p) for p in sorted(used)]
    ref = sum(m * n for m, _, n in stats) / sum(n for _, _, n in stats)
    np.testing.assert_allclose(np.degrees(ref), ref_dps, atol=tol)


@needs_data
@pytest.mark.parametrize("motion", ["Texting", "Phoning", "Swinging", "FrontPocket", "BackPocket"])
def test_tyrex_walks_have_no_static_period(motion):
    from app.io import load_recording

    rec = load_recording(REAL / "tyrex-attitude-smartphones" / "android" / f"Thibaud_Nexus5_NoDist_{motion}")
    assert detect_static_periods(rec.t_s, rec.gyro_rad_s, rec.accel_m_s2) == []
    # Not even with the SOURCE.md relaxed thresholds (quasi-static, >= 2 s).
    assert detect_static_periods(
        rec.t_s, rec.gyro_rad_s, rec.accel_m_s2, gyro_std_max_rad_s=0.06, accel_std_max_m_s2=0.5
    ) == []
    assert final_reference_period(rec.t_s, rec.gyro_rad_s, rec.accel_m_s2) is None


@needs_data
def test_final_reference_period_of_walks_ending_at_rest():
    from app.io import load_recording

    rec = load_recording(REAL / "xio-gait-tracking-ngimu" / "long_walk.csv")
    p = final_reference_period(rec.t_s, rec.gyro_rad_s, rec.accel_m_s2, min_motion_before_s=20.0)
    assert p is not None
    assert _overlap((p[0] - rec.t_s[0], p[1] - rec.t_s[0]), (58.5, 67.75)) > 8.0
    # The x-io fusion sample ends resting (120-131 s).
    rec = load_recording(REAL / "xio-fusion-sample" / "sensor_data.csv")
    p = final_reference_period(rec.t_s, rec.gyro_rad_s, rec.accel_m_s2)
    assert p is not None and p[0] - rec.t_s[0] < 121.0 and p[1] > rec.t_s[-1] - 1.5


def _synthetic(seed=0, rate=100.0):
    """20 s: 8 s hand-held still (tremor), 6 s of walking-like motion, 6 s hand-held still; bias 3 deg/s."""
    rng = np.random.default_rng(seed)
    t = np.arange(int(20 * rate)) / rate
    bias = np.radians([3.0, -3.0, 3.0])
    tremor = 0.01 * np.sin(2 * np.pi * 8.0 * t)[:, None] * np.array([1.0, 0.7, 0.4])
    gyro = bias + tremor + rng.normal(0, 0.003, (t.size, 3))
    accel = np.array([0.3, 4.0, 8.9]) + rng.normal(0, 0.03, (t.size, 3))
    walk = (t >= 8.0) & (t < 14.0)
    step = np.sin(2 * np.pi * 1.8 * t[walk])
    gyro[walk] += 0.6 * step[:, None] * np.array([1.0, 0.3, 0.5])
    accel[walk] += 2.5 * step[:, None] * np.array([0.2, 0.5, 1.0])
    return t, gyro, accel, bias


def test_hand_held_quasi_static_detected_walking_not():
    t, gyro, accel, bias = _synthetic()
    periods = detect_static_periods(t, gyro, accel)
    assert len(periods) == 2
    (a0, a1), (b0, b1) = periods
    assert a0 < 1.0 and 6.5 < a1 <= 8.0 and 14.0 <= b0 < 15.5 and b1 > 18.5
    # Table-still thresholds reject the tremor.
    assert detect_static_periods(t, gyro, accel, gyro_std_max_rad_s=0.005) == []
    m, s, n = reference_bias(t, gyro, *periods[-1])
    np.testing.assert_allclose(m, bias, atol=np.radians(0.02))
    assert n == int(((t >= b0) & (t <= b1)).sum())
    assert final_reference_period(t, gyro, accel) == periods[-1]
    assert final_reference_period(t, gyro, accel, min_motion_before_s=30.0) is None


def test_slow_tilt_and_gaps_and_short_periods_rejected():
    t, gyro, accel, _ = _synthetic()
    # A slow steady tilt (2 deg/s about x) in the last part: windowed stds pass, the tilt check does not.
    last = t >= 14.0
    ang = np.radians(2.0) * (t[last] - 14.0)
    g = np.linalg.norm([0.3, 4.0, 8.9])
    accel[last] = np.column_stack([np.zeros(ang.size), g * np.sin(ang + 0.4), g * np.cos(ang + 0.4)])
    accel[last] += np.random.default_rng(1).normal(0, 0.03, (ang.size, 3))
    periods = detect_static_periods(t, gyro, accel)
    assert len(periods) == 1 and periods[0][1] < 8.0
    # A 3 s hole in the timestamps splits the first still part: neither side is long enough.
    t2, gyro2, accel2, _ = _synthetic()
    keep = (t2 < 2.5) | (t2 >= 5.5)
    periods = detect_static_periods(t2[keep], gyro2[keep], accel2[keep], min_duration_s=2.5)
    assert all(p[0] >= 5.5 for p in periods)
    with pytest.raises(ValueError, match="no samples"):
        reference_bias(t, gyro, 100.0, 101.0)
    assert detect_static_periods(t[:50], gyro[:50], accel[:50]) == []
