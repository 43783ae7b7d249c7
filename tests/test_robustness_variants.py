"""The other-phone variants of benchmarks/robustness.py change a recording as documented."""

import math

import numpy as np
import pytest

from benchmarks.robustness import NOISY_TOLD, VARIANTS, variant_input

DEG = math.pi / 180.0


def _recording(n=40):
    t = np.arange(n) * 0.005
    rng = np.random.default_rng(3)
    g = rng.normal(0.0, 0.5, (n, 3))
    a = rng.normal(0.0, 1.0, (n, 3)) + [0.0, 0.0, -9.81]
    m = np.full((n, 3), np.nan)
    m[1::4] = rng.normal(0.0, 30.0, (n // 4, 3))  # every 4th row, odd rows, as on the Tyrex walks
    return t, g, a, m


def test_the_lower_rates_average_blocks_and_keep_every_magnetometer_reading():
    t, g, a, m = _recording()
    b = np.array([0.01, -0.02, 0.07])
    t2, g2, a2, m2, shift = variant_input("100 Hz", t, g, a, m, b)
    assert len(t2) == 20 and t2[0] == t[1] and np.all(shift == 0.0)
    np.testing.assert_allclose(g2.sum(axis=0) * 0.01, g.sum(axis=0) * 0.005)  # the integral is kept
    np.testing.assert_allclose(a2[3], a[6:8].mean(axis=0))
    assert (~np.isnan(m2[:, 0])).sum() == (~np.isnan(m[:, 0])).sum()
    np.testing.assert_allclose(m2[0], m[1])
    t4, g4, _, m4, _ = variant_input("50 Hz", t, g, a, m, b)
    assert len(t4) == 10 and (~np.isnan(m4[:, 0])).all()
    np.testing.assert_allclose(g4[2], g[8:12].mean(axis=0))


def test_dropping_samples_keeps_the_phase_that_holds_the_magnetometer():
    t, g, a, m = _recording()
    t2, g2, _, m2, _ = variant_input("100 Hz, no low-pass", t, g, a, m, np.zeros(3))
    np.testing.assert_allclose(g2, g[1::2])
    assert (~np.isnan(m2[:, 0])).sum() == 10
    m_even = np.roll(m, -1, axis=0)  # the readings on even rows instead
    _, g3, _, m3, _ = variant_input("100 Hz, no low-pass", t, g, a, m_even, np.zeros(3))
    np.testing.assert_allclose(g3, g[0::2])
    assert (~np.isnan(m3[:, 0])).sum() == 10


def test_scale_bias_noise_and_no_magnetometer():
    t, g, a, m = _recording()
    b = np.array([0.01, -0.02, 0.07])
    _, gs, _, _, shift = variant_input("gyro scale +2/-2/+1 %", t, g, a, m, b)
    np.testing.assert_allclose(gs - g, (g - b) * [0.02, -0.02, 0.01])
    assert np.all(shift == 0.0)  # the bias truth is not moved by a scale error
    _, gb, _, _, shift = variant_input("gyro bias +2/-2/-3 deg/s", t, g, a, m, b)
    np.testing.assert_allclose(shift, np.array([2.0, -2.0, -3.0]) * DEG)
    np.testing.assert_allclose(gb - g, np.tile(shift, (len(t), 1)))
    _, gn, _, _, _ = variant_input("gyro noise +0.05 deg/s/sqrt(Hz)", t, g, a, m, b, seed=1)
    _, gn2, _, _, _ = variant_input("gyro noise +0.05 deg/s/sqrt(Hz)", t, g, a, m, b, seed=1)
    np.testing.assert_array_equal(gn, gn2)  # seeded
    assert 0.5 < np.std(gn - g) / (0.05 * DEG * math.sqrt(200.0)) < 1.5
    assert variant_input("no magnetometer", t, g, a, m, b)[3] is None
    _, gt, _, _, _ = variant_input(NOISY_TOLD, t, g, a, m, b, seed=1)
    np.testing.assert_array_equal(gt, gn)  # told the noise: the same data
    assert len(VARIANTS) == 14
    with pytest.raises(ValueError):
        variant_input("a phone from the future", t, g, a, m, b)


def test_a_later_start_leaves_out_the_first_seconds_and_changes_nothing_else():
    t, g, a, m = _recording(n=800)  # 4 s at 200 Hz
    b = np.array([0.01, -0.02, 0.07])
    t1, g1, a1, m1, shift = variant_input("started 1 s later", t, g, a, m, b)
    assert t1[0] == pytest.approx(1.0) and len(t1) == 600 and np.all(shift == 0.0)
    np.testing.assert_array_equal(g1, g[200:])
    np.testing.assert_array_equal(a1, a[200:])
    np.testing.assert_array_equal(m1, m[200:])
    t2, *_ = variant_input("started 3 s later", t, g, a, None, b)
    assert t2[0] == pytest.approx(3.0) and len(t2) == 200
