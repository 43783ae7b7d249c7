"""The simulator's realism switches (``estimator.sim.Realism``): each one changes the signal the way it
should, ``Realism.legacy()`` is the original simulator bit for bit, everything is seeded."""

from __future__ import annotations

import hashlib
import math
from functools import lru_cache

import numpy as np
import pytest

from estimator.motion import MotionDetector
from estimator.sim import CONTEXTS, SWITCHES, Realism, SensorErrors, simulate_walk
from estimator.sim._math import quat_to_dcm
from estimator.sim.motion import build_motion

DEG = math.pi / 180.0
WALKS = ("hold", "ear", "dangling", "pocket", "backpack")
LEGACY = Realism.legacy()
HARD = Realism.hard()

# sha256 (first 16 hex digits) of every output and truth array of simulate_walk(ctx, 40 s, seed 3,
# final_static_s=10) with the default errors and of (ctx, 60 s, seed 8, SensorErrors.none(), 10 s),
# computed on the simulator before the realism switches existed (numpy of uv.lock).
LEGACY_SHA = {
    "hold": ("b8f2546f2c0a1050", "1aad21f4715754dd"),
    "ear": ("021dc0366c849da4", "97289584b97ed6f6"),
    "dangling": ("0ac027abe324c92e", "870e5f1d3951d563"),
    "pocket": ("26e3794e9759b89f", "10445d4773fac55a"),
    "backpack": ("bed92981548018c1", "708900826c346b82"),
    "mixed": ("6032735e1ca47bdc", "a4d8527092e8bf23"),
    "bench": ("26e7dc9c8d44402f", "3057071f144b245a"),
}
FIELDS = ("t_s", "gyro_rad_s", "accel_m_s2", "mag_uT", "temp_C", "gyro_bias_rad_s", "gyro_scale_error",
          "accel_bias_m_s2", "q_nb", "pos_n_m", "vel_n_m_s", "omega_ib_b_rad_s", "f_b_m_s2", "label",
          "mag_hard_iron_uT", "mag_soft_iron", "mag_earth_n_uT", "accel_scale_error", "mag_disturbance_n_uT",
          "temp_true_C")


def _sha(w) -> str:
    m = hashlib.sha256()
    for f in FIELDS:
        m.update(f.encode())
        m.update(np.ascontiguousarray(getattr(w, f)).tobytes())
    m.update(repr((w.static_start_s, w.context, w.seed)).encode())
    return m.hexdigest()[:16]


@lru_cache(maxsize=None)
def walk(context: str, seed: int = 4, realism: Realism = HARD, duration: float = 60.0,
         errors: SensorErrors | None = None, rate_hz: float = 100.0):
    return simulate_walk(context, duration, seed, final_static_s=10.0, realism=realism, errors=errors,
                         rate_hz=rate_hz)


def _angle_deg(q_a, q_b):
    return np.degrees(2.0 * np.arccos(np.abs(np.sum(q_a * q_b, axis=1)).clip(max=1.0)))


def _detector_states(w, t_lo, t_hi):
    md = MotionDetector(w.rate_hz, 9.806)
    out = []
    for k in range(0, len(w.t_s), 10):
        md.push(w.accel_m_s2[k:k + 10], w.gyro_rad_s[k:k + 10])
        s = md.evaluate().state
        t = w.t_s[min(k + 9, len(w.t_s) - 1)]
        if t_lo <= t < t_hi:
            out.append(s)
    return out


# ------------------------------------------------------------------------------------------------
# Legacy, presets, determinism
# ------------------------------------------------------------------------------------------------


@pytest.mark.parametrize("context", CONTEXTS)
def test_legacy_is_the_original_simulator_bit_for_bit(context):
    a = simulate_walk(context, 40.0, 3, final_static_s=10.0)
    b = simulate_walk(context, 40.0, 3, final_static_s=10.0, realism=Realism.legacy())
    c = simulate_walk(context, 60.0, 8, errors=SensorErrors.none(), final_static_s=10.0, realism=LEGACY)
    assert (_sha(a), _sha(c)) == LEGACY_SHA[context]
    assert _sha(b) == _sha(a)
    assert "realism" not in a.meta() and not a.gyro_misalignment.any() and a.pauses_s == ()


def test_presets_and_parse():
    assert Realism() == Realism.legacy() and not Realism().any and Realism().name == "legacy"
    assert all(getattr(HARD, s) for s in SWITCHES) and HARD.name == "hard"
    assert Realism.parse("hard") == HARD and Realism.parse("legacy") == LEGACY
    with pytest.raises(ValueError, match="unknown realism"):
        Realism.parse("medium")
    assert LEGACY.with_(sway=True).name == "sway"
    assert walk("hold").meta()["realism"] == "hard"


@pytest.mark.parametrize("context", CONTEXTS)
def test_hard_walks_are_seeded(context):
    a = simulate_walk(context, 30.0, 9, final_static_s=5.0, realism=HARD)
    b = simulate_walk(context, 30.0, 9, final_static_s=5.0, realism=HARD)
    for name in FIELDS:
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)
    c = simulate_walk(context, 30.0, 10, final_static_s=5.0, realism=HARD)
    assert not np.array_equal(a.gyro_scale_error, c.gyro_scale_error)


def test_each_switch_draws_from_its_own_stream():
    """Turning one switch on changes nothing that the others draw; the base walk stays the same."""
    only_scale = walk("hold", realism=LEGACY.with_(scale_errors=True))
    scale_and_sway = walk("hold", realism=LEGACY.with_(scale_errors=True, sway=True))
    np.testing.assert_array_equal(only_scale.gyro_scale_error, scale_and_sway.gyro_scale_error)
    np.testing.assert_array_equal(only_scale.gyro_misalignment, scale_and_sway.gyro_misalignment)
    np.testing.assert_array_equal(only_scale.gyro_bias_rad_s, walk("hold", realism=LEGACY).gyro_bias_rad_s)
    # the sensor switches leave the motion alone
    np.testing.assert_array_equal(only_scale.q_nb, walk("hold", realism=LEGACY).q_nb)


def test_truth_stays_consistent_with_every_switch_on():
    """Re-integrating the hard walk's truth rate and specific force (at 400 Hz, which resolves the
    heel-strike jolts) gives back its attitude and position."""
    from tests.test_sim import ATT_TOL_DEG, POS_TOL_M, reintegrate

    w = simulate_walk("pocket", 30.0, 3, final_static_s=5.0, rate_hz=400.0, errors=SensorErrors.none(),
                      realism=HARD)
    att, pos = reintegrate(w, 25.0)
    assert att < ATT_TOL_DEG and pos < POS_TOL_M, (att, pos)


# ------------------------------------------------------------------------------------------------
# Motion switches
# ------------------------------------------------------------------------------------------------


@pytest.mark.parametrize("context", WALKS)
def test_sway_makes_the_standing_start_move_like_a_person(context):
    for seed in (1, 2, 3):
        w = walk(context, seed, LEGACY.with_(sway=True))
        stand = w.t_s < 1.9
        rate = np.degrees(w.omega_ib_b_rad_s[stand] - w.omega_ib_b_rad_s[stand].mean(axis=0))
        rms = float(np.sqrt(np.mean(np.sum(rate * rate, axis=1))))
        assert 0.5 <= rms <= 1.5, (seed, rms)
        states = _detector_states(w, 1.0, 1.9)
        assert states and "static" not in states, states
        # still hand-held-still, not walking: quasi-static
        assert set(states) <= {"quasi_static", "high_dynamics"}
    legacy = walk(context, 1, LEGACY)
    assert _detector_states(legacy, 1.0, 1.9).count("static") > 5  # the issue: today's start is "static"


def test_sway_keeps_the_final_period_quasi_static_but_never_still():
    w = walk("hold", 2, LEGACY.with_(sway=True))
    states = _detector_states(w, w.static_start_s + 3.0, w.t_s[-1])
    assert "static" not in states
    fin = w.t_s >= w.static_start_s
    assert np.all(w.label[fin] == "quasi_static")
    assert _angle_deg(w.q_nb[fin], w.q_nb[fin][:1]).max() < 3.0


def test_pointing_wander_re_points_the_device_slowly():
    base, wan = walk("hold", 5, LEGACY), walk("hold", 5, LEGACY.with_(pointing_wander=True))
    np.testing.assert_allclose(base.pos_n_m[:, :2], wan.pos_n_m[:, :2], atol=1e-9)  # same route
    ang = _angle_deg(base.q_nb, wan.q_nb)  # the wander rotation itself (hold: gain 1)
    rms = float(np.sqrt(np.mean(ang ** 2)))
    assert 0.5 < rms < 2.6, rms
    # slow: the relative rotation rate stays far below the walk's
    d_rate = np.degrees(np.linalg.norm(wan.omega_ib_b_rad_s - base.omega_ib_b_rad_s, axis=1))
    assert np.sqrt(np.mean(d_rate ** 2)) < 2.0
    # at the ear the head turns as well: a larger re-pointing
    ear_ang = _angle_deg(walk("ear", 5, LEGACY).q_nb, walk("ear", 5, LEGACY.with_(pointing_wander=True)).q_nb)
    assert np.sqrt(np.mean(ear_ang ** 2)) > 1.0


def _motion(context, seed, realism, duration=120.0):
    ss = np.random.SeedSequence([seed, CONTEXTS.index(context)])
    rng_motion = np.random.default_rng(ss.spawn(5)[0])
    return build_motion(context, duration, 10.0, rng_motion, realism, realism.streams(ss.spawn(1)[0]))


def test_gait_randomness_drifts_cadence_speed_and_bounce():
    r = LEGACY.with_(gait_randomness=True)
    cad_cv, spd_cv = [], []
    for seed in range(1, 6):
        m = _motion("hold", seed, r)
        g = m.gait
        t = np.arange(g.t_start_s + g.ramp_s + 1.0, g.t_stop_s - g.ramp_s - 1.0, 0.01)
        if len(m.turns):  # away from the turns (their speed dips are not the drift)
            t = t[np.all([np.abs(t - (t0 + 0.5 * d)) > 0.5 * d + 1.0 for t0, d, *_ in m.turns], axis=0)]
        f = np.gradient(g.phase(t), t) / (2 * np.pi)
        cad_cv.append(f.std() / f.mean())
        v = m.speed(t)
        spd_cv.append(v.std() / v.mean())
        assert 1.5 <= g.f_step_hz <= 2.0 and 1.0 <= m.speed_m_s <= 1.5
        assert 0.0125 <= m.bounce_m <= 0.020  # 2.5-4 cm peak to peak
    assert 0.004 < min(cad_cv) and max(cad_cv) < 0.04, cad_cv
    assert 0.008 < min(spd_cv) and max(spd_cv) < 0.07, spd_cv
    legacy = _motion("hold", 1, LEGACY)
    t = np.linspace(10.0, 60.0, 500)
    assert np.ptp(np.gradient(legacy.gait.phase(t), t)) < 1e-6  # constant cadence without the switch


def _band_power(x, rate_hz, lo, hi):
    x = x - x.mean()
    f = np.fft.rfftfreq(len(x), 1.0 / rate_hz)
    p = np.abs(np.fft.rfft(x * np.hanning(len(x)))) ** 2
    return float(p[(f >= lo) & (f < hi)].sum() / p.sum() * np.var(x))


@pytest.mark.parametrize("context", ("hold", "pocket"))
def test_heel_strikes_put_power_above_3_hz(context):
    on = walk(context, 2, LEGACY.with_(heel_strike=True), rate_hz=200.0)
    off = walk(context, 2, LEGACY, rate_hz=200.0)
    walking = on.label == "walking"
    for a, b in ((3.0, 10.0), (10.0, 40.0)):
        p_on = _band_power(np.linalg.norm(on.f_b_m_s2[walking], axis=1), 200.0, a, b)
        p_off = _band_power(np.linalg.norm(off.f_b_m_s2[walking], axis=1), 200.0, a, b)
        assert p_on > 4 * p_off and p_on > 0.02, (a, b, p_on, p_off)
    g_on = _band_power(on.omega_ib_b_rad_s[walking, 0], 200.0, 3.0, 10.0)
    g_off = _band_power(off.omega_ib_b_rad_s[walking, 0], 200.0, 3.0, 10.0)
    assert g_on > 10 * g_off


def test_pauses_stop_the_walker_mid_walk():
    w = walk("dangling", 3, LEGACY.with_(pauses=True), duration=90.0)
    assert 1 <= len(w.pauses_s) <= 6
    speed = np.linalg.norm(w.vel_n_m_s[:, :2], axis=1)
    for a, b in w.pauses_s:
        assert 2.0 <= b - a <= 6.0
        inside = (w.t_s > a + 0.2) & (w.t_s < b - 0.2)
        assert np.all(w.label[inside] == "quasi_static")
        # the walker stands: what is left is the hanging arm settling and the device sway
        assert np.median(speed[inside]) < 0.1
        before = (w.t_s > a - 6.0) & (w.t_s < a - 2.0)
        assert np.median(speed[before]) > 0.8
    assert (w.label == "walking").mean() > 0.5


# ------------------------------------------------------------------------------------------------
# Sensor switches
# ------------------------------------------------------------------------------------------------


def test_gyro_scale_and_cross_axis_errors_at_real_sizes():
    e = SensorErrors.none()
    for seed in (1, 2, 3):
        w = walk("ear", seed, LEGACY.with_(scale_errors=True), errors=e)
        s = np.abs(w.gyro_scale_error)
        assert np.all((s >= 0.01) & (s <= 0.03)), s
        m = w.gyro_misalignment
        assert not np.diag(m).any()
        off = np.abs(m[~np.eye(3, dtype=bool)])
        assert np.all((off >= 0.0025) & (off <= 0.0075)), off
        expect = w.omega_ib_b_rad_s @ (np.eye(3) + np.diag(w.gyro_scale_error) + m).T
        np.testing.assert_allclose(w.gyro_rad_s, expect, rtol=0, atol=1e-15)
    legacy = walk("ear", 1, LEGACY)
    assert np.abs(legacy.gyro_scale_error).max() < 0.03 and not legacy.gyro_misalignment.any()


def test_accelerometer_errors_at_real_sizes():
    e = SensorErrors().with_(accel_bits=None, accel_temp_coeff_m_s2_per_C=0.0)
    w = walk("pocket", 2, LEGACY.with_(accel_errors=True), errors=e)
    b = np.abs(w.accel_bias_m_s2[0])
    assert np.all((b >= 0.05) & (b <= 0.25)), b
    s = np.abs(w.accel_scale_error)
    assert np.all((s >= 0.005) & (s <= 0.02)), s
    res = w.accel_m_s2 - w.f_b_m_s2 @ (np.eye(3) + np.diag(w.accel_scale_error) + w.accel_misalignment).T \
        - w.accel_bias_m_s2
    density_ug = res.std(axis=0) / np.sqrt(w.rate_hz) / 9.80665 * 1e6
    assert np.all((density_ug > 140) & (density_ug < 310)), density_ug


def test_magnetic_sources_rotate_and_stretch_the_field_like_the_dist_walks():
    peaks, rotations = [], []
    for seed in (1, 2, 3, 4):
        w = walk("hold", seed, LEGACY.with_(mag_disturbances=True), duration=120.0)
        d = w.mag_disturbance_n_uT
        m = w.mag_earth_n_uT[None] + d
        peaks.append(np.linalg.norm(d, axis=1).max())
        cosang = m @ w.mag_earth_n_uT / np.linalg.norm(m, axis=1) / np.linalg.norm(w.mag_earth_n_uT)
        rotations.append(np.degrees(np.arccos(cosang.clip(-1, 1))).max())
        strong = np.linalg.norm(d, axis=1) > 10.0
        assert 0.01 < strong.mean() < 0.6  # localised: seconds near each source
        # the sensor sees exactly the disturbed field
        rows = ~np.isnan(w.mag_uT[:, 0])
        c_bn = np.swapaxes(quat_to_dcm(w.q_nb[rows]), 1, 2)
        expect = np.einsum("ij,njk,nk->ni", w.mag_soft_iron, c_bn, m[rows]) + w.mag_hard_iron_uT
        assert np.abs(w.mag_uT[rows] - expect).std() < 0.6
    assert all(20.0 <= p <= 400.0 * 1.001 for p in peaks), peaks
    assert max(peaks) > 60.0 and max(rotations) > 30.0, (peaks, rotations)
    # without the switch: the legacy 5-20 uT Gaussian anomalies
    assert np.linalg.norm(walk("hold", 1, LEGACY, duration=120.0).mag_disturbance_n_uT, axis=1).max() < 21.0


def test_hard_walk_is_harder_than_legacy_everywhere():
    """A hard walk's gyro differs from the legacy one of the same seed in every regime."""
    h, l_ = walk("hold", 6, HARD, duration=90.0), walk("hold", 6, LEGACY, duration=90.0)
    stand = h.t_s < 1.9
    assert np.degrees(h.gyro_rad_s[stand].std(axis=0)).min() > 2 * np.degrees(l_.gyro_rad_s[stand].std(axis=0)).min()
    assert len(h.pauses_s) >= 1 and np.abs(h.gyro_scale_error).min() >= 0.01


def test_twisty_route_turns_as_often_as_the_tyrex_walks():
    """The Tyrex walkers' heading rate is 23-45 deg/s RMS, median 12-37 deg/s, below 2 deg/s on 2-11 %
    of the time (|rate about gravity|, 2 s means): they turn nearly all the time. The legacy route's
    RMS is ~20; straight legs of 1.5-6 s between sharp turns had the RMS but a median of 1-7 deg/s
    (gyro-measured; the route alone 0-0.4, now 7-18)."""
    def heading_rate_rms(m):
        g = m.gait
        t = np.arange(g.t_start_s + g.ramp_s, g.t_stop_s - g.ramp_s, 0.01)
        return float(np.degrees(np.sqrt(np.mean(np.gradient(m.heading(t), t) ** 2))))

    def heading_rate_median(m):
        g = m.gait
        t = np.arange(g.t_start_s + g.ramp_s + 1.0, g.t_stop_s - g.ramp_s - 1.0, 0.01)
        return float(np.degrees(np.median(np.abs(m.heading(t + 1.0) - m.heading(t - 1.0)) / 2.0)))

    r = LEGACY.with_(turns=True, pauses=True)
    rms_twisty, rms_legacy = [], []
    for seed in (1, 2, 3):
        m, legacy = _motion("backpack", seed, r, duration=90.0), _motion("backpack", seed, LEGACY, duration=90.0)
        rms_twisty.append(heading_rate_rms(m))
        assert heading_rate_median(m) > 5.0, heading_rate_median(m)  # the straight legs: 0-0.4
        rms_legacy.append(heading_rate_rms(legacy))
        ang = np.degrees(np.abs(m.turns[:, 2]))
        assert len(m.turns) > 8 and np.all((ang >= 60.0) & (ang <= 180.0))
        assert len(m.pauses) >= 1
        for a, b, ramp in m.pauses:  # no turn while standing
            assert not np.any((m.turns[:, 0] < b + ramp) & (m.turns[:, 0] + m.turns[:, 1] > a))
    assert min(rms_twisty) > 30.0 and np.mean(rms_twisty) > 1.3 * np.mean(rms_legacy), (rms_twisty, rms_legacy)


def test_realism_check_metrics():
    """benchmarks.sim_realism measures what it says: band power of a known sine, the sim's cadence."""
    from benchmarks.sim_realism import band_power, walk_metrics

    t = np.arange(0.0, 60.0, 1.0 / 200.0)
    x = np.column_stack([2.0 * np.sin(2 * np.pi * 5.0 * t), 0.5 * np.sin(2 * np.pi * 0.2 * t + 1.0), np.zeros_like(t)])
    p = band_power(x, 200.0)
    np.testing.assert_allclose(p, [0.125, 0.0, 2.0, 0.0], atol=0.01)
    w = walk("pocket", 3, LEGACY.with_(gait_randomness=True), duration=90.0, rate_hz=200.0)
    m = _motion("pocket", 3, LEGACY.with_(gait_randomness=True), duration=90.0)
    sel = (w.t_s > 8.0) & (w.t_s < w.static_start_s - 3.0)
    got = walk_metrics(w.t_s[sel], w.gyro_rad_s[sel], w.accel_m_s2[sel], w.mag_uT[sel], w.mag_hard_iron_uT)
    assert abs(got["cadence_hz"] - m.gait.f_step_hz) < 0.05 * m.gait.f_step_hz, (got["cadence_hz"], m.gait.f_step_hz)
    assert got["mag_norm_range_uT"] < 30.0  # legacy 5-20 uT anomalies only


def test_mag_lag_is_drawn_per_seed_and_measurable_from_the_readings():
    """The Tyrex Nexus 5's magnetometer lags its gyro by 25-35 ms (benchmarks.sim_realism); the
    switch reproduces it, and the measurement finds the drawn lag (and none without the switch)."""
    from benchmarks.sim_realism import mag_lag_ms

    lagged = simulate_walk("dangling", 60.0, 4, final_static_s=5.0, realism=HARD)
    plain = simulate_walk("dangling", 60.0, 4, final_static_s=5.0, realism=HARD.with_(mag_lag=False))
    assert 0.02 <= lagged.mag_lag_s <= 0.04 and plain.mag_lag_s == 0.0
    assert np.array_equal(lagged.gyro_rad_s, plain.gyro_rad_s)  # only the readings move
    for w, want_ms in ((lagged, 1000.0 * lagged.mag_lag_s), (plain, 0.0)):
        sel = w.t_s < w.static_start_s
        got = mag_lag_ms(w.t_s[sel], w.gyro_rad_s[sel], w.mag_uT[sel], w.mag_hard_iron_uT)
        assert abs(got - want_ms) < 5.0, (got, want_ms)


def test_disturbance_episodes_are_timed_from_the_readings():
    """The realism check's disturbance measure: runs of readings off the median field, timed on the
    readings' clock; a lone reading past the threshold is not an episode."""
    from benchmarks.sim_realism import _episode_lengths_s

    t = np.arange(0.0, 20.0, 0.1)
    on = np.zeros(t.size, dtype=bool)
    on[10:30] = True    # 2.0 s
    on[50:55] = True    # 0.5 s
    on[80] = True       # 0.1 s: noise
    on[150:] = True     # 5.0 s, to the end of the walk
    med, longest = _episode_lengths_s(t, on)
    assert longest == pytest.approx(4.9) and med == pytest.approx(2.0)
    assert _episode_lengths_s(t, np.zeros(t.size, dtype=bool)) == [0.0, 0.0]
