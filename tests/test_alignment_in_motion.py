"""Initial levelling of a device that is already moving (estimator.alignment.gyro_compensated_mean,
CalibratorConfig.align_window_s)."""

import math

import numpy as np

from estimator.alignment import gyro_compensated_mean
from estimator.calibrator import CalibratorConfig, run_calibrator
from estimator.rotation import quat_to_dcm
from estimator.sim import simulate_walk
from estimator.sim.realism import Realism


def _rot(axis, angle):
    axis = np.asarray(axis, float) / np.linalg.norm(axis)
    K = np.array([[0.0, -axis[2], axis[1]], [axis[2], 0.0, -axis[0]], [-axis[1], axis[0], 0.0]])
    return np.eye(3) + math.sin(angle) * K + (1.0 - math.cos(angle)) * (K @ K)


def test_the_compensated_mean_is_the_specific_force_of_the_first_pose():
    """A device turning at 90 deg/s about a tilted axis, gravity only: the plain mean of f over the
    second is its mean pose; turned back by the gyro, it is the first sample's f."""
    rate_hz, w = 200.0, np.radians(90.0) * np.array([0.6, 0.0, 0.8])
    t = np.arange(0.0, 1.5, 1.0 / rate_hz)
    C0 = _rot([1.0, 1.0, 0.0], 0.3)  # C_nb at t = 0
    g_n = np.array([0.0, 0.0, 9.81])
    f = np.array([-(C0 @ _rot(w, np.linalg.norm(w) * ti)).T @ g_n for ti in t])
    data = np.column_stack([t, np.tile(w, (t.size, 1)), f])
    got = gyro_compensated_mean(data, 1.0)
    plain = f[: int(rate_hz)].mean(axis=0)
    ang = lambda a, b: math.degrees(math.acos(np.clip(a @ b / np.linalg.norm(a) / np.linalg.norm(b), -1, 1)))
    assert ang(got, f[0]) < 0.5
    assert ang(plain, f[0]) > 20.0


def test_a_device_switched_on_mid_swing_is_levelled_to_its_pose_at_the_start():
    """A dangling arm (hard simulator, 100-110 deg/s RMS) started at three moments of the swing:
    the first state's tilt is within 10 deg of the truth (3-8 measured); with the plain mean of
    0.25 s (the old levelling, align_window_s = 0) it is 25-57 deg off."""
    w = simulate_walk("dangling", 40.0, 2, realism=Realism.hard(), final_static_s=5.0)
    for start_s in (12.3, 20.2, 25.0):
        k = w.t_s >= w.t_s[0] + start_s
        t, g, a = w.t_s[k][:400], w.gyro_rad_s[k][:400], w.accel_m_s2[k][:400]
        errs = []
        for window in (CalibratorConfig().align_window_s, 0.0):
            s0 = run_calibrator(t, g, a, None, CalibratorConfig(align_window_s=window, use_mag=False))[0]
            d_est = quat_to_dcm(np.array(s0.q_nb))[2, :]
            d_true = quat_to_dcm(w.q_nb[int(np.searchsorted(w.t_s, s0.t_s))])[2, :]
            errs.append(math.degrees(math.acos(np.clip(d_est @ d_true, -1.0, 1.0))))
        assert errs[0] < 10.0, (start_s, errs)
        assert errs[1] > 20.0, (start_s, errs)


def test_a_moving_start_gives_the_same_states_however_the_samples_are_chunked():
    """Live devices push a few samples at a time: the calibrator waits for the alignment window
    before it starts, and the states are the same bit for bit as from one push of the whole walk."""
    from estimator.calibrator import Calibrator

    w = simulate_walk("dangling", 40.0, 2, realism=Realism.hard(), final_static_s=5.0)
    k = w.t_s >= w.t_s[0] + 12.3
    t, g, a, m = w.t_s[k][:1200], w.gyro_rad_s[k][:1200], w.accel_m_s2[k][:1200], w.mag_uT[k][:1200]
    whole = run_calibrator(t, g, a, m, CalibratorConfig())
    cal = Calibrator(CalibratorConfig())
    chunked, first_at = [], None
    for i in range(0, len(t), 7):
        out = cal.push(t[i:i + 7], g[i:i + 7], a[i:i + 7], m[i:i + 7])
        if out and first_at is None:
            first_at = t[min(i + 6, len(t) - 1)] - t[0]
        chunked.extend(out)
    chunked.extend(cal.finish())
    assert [s.gyro_bias_rad_s for s in chunked] == [s.gyro_bias_rad_s for s in whole]
    assert [s.q_nb for s in chunked] == [s.q_nb for s in whole]
    assert 1.4 <= first_at <= 1.6  # the first state once the 1.5 s window is in
