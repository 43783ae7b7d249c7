"""The in-walk bias reference of the benchmarks (benchmarks/inwalk.py): it must find the bias of a
simulated walk without the calibrator, and follow an offset added to the gyro exactly."""

import numpy as np
import pytest

from benchmarks.inwalk import inwalk_bias, inwalk_reference, stride_period_s
from estimator.sim import simulate_walk


def _walk(context, seed):
    w = simulate_walk(context, 90.0, seed, final_static_s=2.0)
    ok = np.isfinite(w.mag_uT[:, 0])
    m_cal = np.linalg.solve(w.mag_soft_iron, (w.mag_uT[ok] - w.mag_hard_iron_uT).T).T
    m = np.column_stack([np.interp(w.t_s, w.t_s[ok], m_cal[:, i]) for i in range(3)])
    return w, m


@pytest.mark.parametrize("context", ["hold", "pocket"])
def test_inwalk_fit_finds_the_simulated_bias_from_half_a_degree_off(context):
    w, m = _walk(context, 1)
    inj = np.radians([3.0, -3.0, 3.0])
    truth = w.gyro_bias_rad_s.mean(axis=0) + inj
    r = inwalk_reference(w.t_s, w.gyro_rad_s + inj, w.accel_m_s2, m, b0_rad_s=truth + np.radians(0.5), n_boot=20)
    err_dps = np.degrees(r["bias_rad_s"] - truth)
    assert np.all(np.abs(err_dps) < 0.1), err_dps  # measured 0.02 deg/s on both walks
    assert np.all(r["sd_rad_s"] > 0)


def test_inwalk_fit_follows_an_offset_added_to_the_gyro():
    w, m = _walk("dangling", 1)
    L = stride_period_s(w.t_s, w.accel_m_s2)
    assert 0.8 < L < 1.6
    b0 = w.gyro_bias_rad_s.mean(axis=0)
    a = inwalk_bias(w.t_s, w.gyro_rad_s, w.accel_m_s2, m, L, b0_rad_s=b0, n_boot=0)
    off = np.radians([0.3, -0.3, 0.3])
    b = inwalk_bias(w.t_s, w.gyro_rad_s + off, w.accel_m_s2, m, L, b0_rad_s=b0, n_boot=0)
    assert np.allclose(np.degrees(b["bias_rad_s"] - a["bias_rad_s"]), [0.3, -0.3, 0.3], atol=0.005)


def test_inwalk_fit_refuses_a_walk_too_short():
    w, m = _walk("hold", 1)
    n = 400  # 4 s: a handful of gait cycles
    with pytest.raises(ValueError, match="too short"):
        inwalk_bias(w.t_s[:n], w.gyro_rad_s[:n], w.accel_m_s2[:n], m[:n], 1.1)
