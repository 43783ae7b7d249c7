"""Estimator unit tests: mechanization, filter algebra, determinism, motion detection, accuracy."""

import math

import numpy as np
import pytest

from estimator.calibrator import Calibrator, CalibratorConfig, run_calibrator
from estimator.eskf import ErrorStateFilter
from estimator.layout import LAYOUT, N_STATES, SL
from estimator.rotation import dcm_to_quat, quat_from_rotvec, quat_mul, quat_to_dcm, skew

DEG = math.pi / 180.0


def static_arrays(duration_s=20.0, rate_hz=100.0, bias_rad_s=(0.0, 0.0, 0.0), g=9.80619):
    n = int(duration_s * rate_hz)
    t = np.arange(n) / rate_hz
    gyro = np.tile(np.asarray(bias_rad_s, float), (n, 1))
    accel = np.tile([0.0, 0.0, g], (n, 1))  # lying flat, screen up
    return t, gyro, accel


def test_layout_table_is_contiguous_and_unique():
    end = 0
    for b in LAYOUT:
        assert b.start == end
        end += b.size
    assert end == N_STATES
    assert SL.gyro_bias == slice(9, 12)


def test_quaternion_dcm_round_trip():
    q = quat_mul(quat_from_rotvec(0.3, -0.2, 1.1), quat_from_rotvec(-0.5, 0.4, 0.1))
    q2 = dcm_to_quat(quat_to_dcm(q))
    assert np.allclose(q, q2, atol=1e-12)
    C = quat_to_dcm(q)
    assert np.allclose(C @ C.T, np.eye(3), atol=1e-12)


def test_static_mechanization_drift_follows_the_bias():
    # A 0.1 deg/s bias about body x on a level device tilts it by 0.1 deg/s * t; with every
    # constraint off, the velocity error grows as g * tilt * t^2 / 2 (eq. 4).
    cfg = CalibratorConfig(use_mag=False, use_stride=False, use_zero_rate=False)
    cal = Calibrator(cfg)
    lat = 45.0 * DEG
    w_ie_b = 7.292115e-5 * np.array([math.cos(lat), 0.0, math.sin(lat)])  # earth rate seen by a level gyro (x north)
    t, gyro, accel = static_arrays(10.0, bias_rad_s=np.array([0.1 * DEG, 0.0, 0.0]) + w_ie_b)
    cal._initialize(np.column_stack([t, gyro, accel, np.full((len(t), 3), np.nan)]))
    blk = np.column_stack([t, gyro, accel, np.full((len(t), 3), np.nan)])[1:]
    cal._mechanize(blk)
    tilt = 0.1 * DEG * (t[-1] - t[0])
    C = quat_to_dcm(cal.q_nb)
    # body x stays horizontal; the tilt shows in the third row of C_nb
    assert abs(abs(math.asin(C[2, 1])) - tilt) < 0.01 * tilt
    v_expected = 0.5 * 9.806 * tilt * (t[-1] - t[0])  # m/s, horizontal
    v_h = math.hypot(cal.v_n[0], cal.v_n[1])
    assert v_h == pytest.approx(v_expected, rel=0.05)  # first-order Euler velocity steps on a 10 s run
    # vertical: only the second-order loss g (1 - cos tilt) ~ g tilt^2 / 2, i.e. ~5 mm/s here
    assert abs(cal.v_n[2]) < 0.01


def _random_update_problem(seed):
    """A random SPD covariance and a 3-D measurement (H, R diagonal, z)."""
    rng = np.random.default_rng(seed)
    A = rng.normal(size=(N_STATES, N_STATES))
    P0 = A @ A.T + N_STATES * np.eye(N_STATES)
    return P0, rng.normal(size=(3, N_STATES)), np.array([0.5, 0.7, 0.9]), rng.normal(size=3)


def test_update_matches_filterpy():
    from filterpy.kalman import KalmanFilter

    P0, H, R, z = _random_update_problem(3)
    R = np.diag(R)
    ours = ErrorStateFilter(P0)
    ours.consider[:] = False
    dx, rec = ours.update(0.0, "test", z, H, R, gate=False)
    kf = KalmanFilter(dim_x=N_STATES, dim_z=3)
    kf.x = np.zeros((N_STATES, 1))
    kf.P = P0.copy()
    kf.update(z.reshape(-1, 1), R=R, H=H)
    assert np.allclose(dx, kf.x.ravel(), rtol=1e-9, atol=1e-12)
    assert np.allclose(ours.P, kf.P, rtol=1e-9, atol=1e-10)
    assert rec.nis == pytest.approx(float(z @ np.linalg.solve(H @ P0 @ H.T + R, z)))


def test_consider_states_are_not_corrected_but_keep_uncertainty():
    P0 = np.eye(N_STATES)
    kf = ErrorStateFilter(P0)
    kf.consider[SL.gyro_scale] = True
    H = np.zeros((1, N_STATES))
    H[0, SL.gyro_scale.start] = 1.0
    H[0, SL.gyro_bias.start] = 1.0
    dx, _ = kf.update(0.0, "t", np.array([1.0]), H, np.array([1.0]), gate=False)
    assert dx[SL.gyro_scale.start] == 0.0 and dx[SL.gyro_bias.start] != 0.0
    assert kf.P[SL.gyro_scale.start, SL.gyro_scale.start] == pytest.approx(1.0)


def test_consider_update_equals_the_joseph_form_with_the_consider_gain_rows_zeroed():
    P0, H, R, z = _random_update_problem(5)
    kf = ErrorStateFilter(P0)
    kf.consider[SL.gyro_scale] = True
    kf.consider[SL.mag_hard_iron] = True
    dx, _ = kf.update(0.0, "t", z, H, R, gate=False)
    S = H @ P0 @ H.T + np.diag(R)
    K = P0 @ H.T @ np.linalg.inv(S)
    K[kf.consider, :] = 0.0
    A_ = np.eye(N_STATES) - K @ H
    P_joseph = A_ @ P0 @ A_.T + K @ np.diag(R) @ K.T
    assert np.allclose(dx, K @ z, rtol=1e-9, atol=1e-12)
    assert np.allclose(kf.P, P_joseph, rtol=1e-9, atol=1e-9)


def test_gate_rejects_outliers_with_a_reason():
    kf = ErrorStateFilter(np.eye(N_STATES) * 1e-4)
    H = np.zeros((3, N_STATES))
    H[:, SL.vel] = np.eye(3)
    dx, rec = kf.update(1.0, "pseudo_velocity", np.array([5.0, 0, 0]), H, np.full(3, 0.01))
    assert dx is None and not rec.accepted and rec.reason.startswith("gate")


def _numeric_jacobian(f, x0, eps=1e-6):
    y0 = f(x0)
    J = np.zeros((y0.size, x0.size))
    for i in range(x0.size):
        dx = np.zeros_like(x0)
        dx[i] = eps
        J[:, i] = (f(x0 + dx) - f(x0 - dx)) / (2 * eps)
    return J


def test_accel_and_mag_measurement_jacobians_match_finite_differences():
    q = quat_from_rotvec(0.4, -0.3, 0.9)
    C_nb = quat_to_dcm(q)
    g_n = np.array([0.0, 0.0, 9.8])
    m_n = np.array([20.0, 0.0, 45.0])
    h = np.array([30.0, -10.0, 5.0])

    def true_C(psi):  # C_nb_true = exp(psi) C_nb_est (nav side)
        return quat_to_dcm(quat_mul(quat_from_rotvec(*psi), q))

    # specific force of a device at rest: f_b = -C_bn g_n; d f / d psi = -C^T [g x]
    J = _numeric_jacobian(lambda psi: -true_C(psi).T @ g_n, np.zeros(3))
    assert np.allclose(J, -C_nb.T @ skew(g_n), atol=1e-6)
    # magnetometer m_b = C_bn m_n + h; d m / d psi = C^T [m_n x]
    J = _numeric_jacobian(lambda psi: true_C(psi).T @ m_n + h, np.zeros(3))
    assert np.allclose(J, C_nb.T @ skew(m_n), atol=1e-5)


def test_covariance_stays_symmetric_positive_definite_and_replay_is_deterministic():
    from estimator.sim import simulate_walk

    w = simulate_walk("pocket", 40.0, 5)
    cfg = CalibratorConfig()
    a = run_calibrator(w.t_s, w.gyro_rad_s, w.accel_m_s2, w.mag_uT, cfg, chunk=777)
    cal = Calibrator(cfg)
    b = []
    for i in range(0, len(w.t_s), 131):
        sl = slice(i, i + 131)
        b.extend(cal.push(w.t_s[sl], w.gyro_rad_s[sl], w.accel_m_s2[sl], w.mag_uT[sl]))
    b.extend(cal.finish())
    assert [s.gyro_bias_rad_s for s in a] == [s.gyro_bias_rad_s for s in b]  # bit for bit
    P = cal.kf.P
    assert np.allclose(P, P.T)
    assert np.linalg.eigvalsh(P).min() > -1e-12


def test_static_device_learns_a_large_bias_with_zero_rate_updates():
    bias = np.array([8.0, -6.0, 9.0]) * DEG  # up to 10 deg/s without retuning
    # 25 s: an axis is published once its estimate has stayed put for 20 s (publish_stable_s)
    t, gyro, accel = static_arrays(25.0, bias_rad_s=bias)
    rng = np.random.default_rng(1)
    gyro = gyro + rng.normal(0, 0.05 * DEG, gyro.shape)
    accel = accel + rng.normal(0, 0.01, accel.shape)
    out = run_calibrator(t, gyro, accel, None, CalibratorConfig(use_mag=False))
    assert out[-1].motion == "static"
    err = (np.array(out[-1].gyro_bias_rad_s) - bias) / DEG
    assert np.all(np.abs(err) < 0.02)
    assert all(out[-1].published)


def test_motion_detector_labels_simulated_contexts():
    from estimator.sim import simulate_walk

    for ctx in ("hold", "dangling"):
        w = simulate_walk(ctx, 60.0, 2, final_static_s=15.0)
        out = run_calibrator(w.t_s, w.gyro_rad_s, w.accel_m_s2, w.mag_uT)
        t = np.array([o.t_s for o in out])
        lab = w.label[np.clip(np.searchsorted(w.t_s, t) - 1, 0, len(w.t_s) - 1)]
        mot = np.array([o.motion for o in out])
        walking = lab == "walking"
        still = np.isin(lab, ["static", "quasi_static"]) & (t > t[0] + 3.0)
        assert np.mean(mot[walking] == "walking") > 0.7, ctx
        assert np.mean(np.isin(mot[still], ["static", "quasi_static"])) > 0.8, ctx


@pytest.mark.slow
@pytest.mark.parametrize("ctx,seed", [
    ("hold", 11),
    ("backpack", 12),
    ("ear", 14),
    ("pocket", 13),
])
def test_bias_converges_while_walking_on_the_simulator(ctx, seed):
    """Seeded 90 s walk with +3/-3/+3 deg/s injected. The contract: the sigma is honest (|error| <=
    3 sigma + 0.02 deg/s in >= 90 % of the epochs after 10 s), and every axis whose sigma says it is
    observed (< 0.07 deg/s) is within the 0.2 deg/s band, all while walking (before the final rest).
    An axis that a short walk cannot observe (no magnetometer fit yet, vertical) must say so."""
    from estimator.sim import simulate_walk

    w = simulate_walk(ctx, 90.0, seed)
    inj = np.array([3.0, -3.0, 3.0]) * DEG
    out = run_calibrator(w.t_s, w.gyro_rad_s + inj, w.accel_m_s2, w.mag_uT)
    t = np.array([o.t_s for o in out])
    b = np.array([o.gyro_bias_rad_s for o in out])
    sig = np.array([o.gyro_bias_sigma_rad_s for o in out]) / DEG
    truth = np.column_stack([np.interp(t, w.t_s, w.gyro_bias_rad_s[:, i]) for i in range(3)]) + inj
    err = np.abs(b - truth) / DEG
    walking = (t > 10.0) & (t < w.static_start_s)
    covered = np.all(err[walking] <= 3 * sig[walking] + 0.02, axis=1)
    assert covered.mean() >= 0.9
    observed = walking & (t > 30.0)
    ok = err[observed] < 0.2
    confident = sig[observed] < 0.07
    assert ok[confident].all()
    assert confident.any()


@pytest.mark.slow
def test_real_tyrex_walk_from_zero_bias():
    """Real Nexus 5 walk at the ear (raw gyro, ~4.1 deg/s z bias, raw magnetometer): from zero initial
    bias the last-60-s RMS against the walk's own motion-capture bias (mocap-truth.json, +-0.04 deg/s)
    is within 0.25 deg/s per axis (measured 0.16 / 0.11 / 0.11), and the final sigma covers the
    final error at 3 sigma on every axis."""
    import json
    from pathlib import Path

    from app.io import load_recording

    root = Path(__file__).resolve().parents[2] / "shared/data/real/tyrex-attitude-smartphones"
    name = "Thibaud_Nexus5_NoDist_Phoning"
    if not (root / "android" / name).exists():
        pytest.skip(f"shared data not found at {root}")
    truth = json.loads((root / "mocap-truth.json").read_text())["walks"][name]
    rec = load_recording(root / "android" / name)
    out = run_calibrator(rec.t_s, rec.gyro_rad_s, rec.accel_m_s2, rec.mag_uT)
    ref = np.array(truth["bias_deg_s"])
    unc = np.array(truth["bias_unc_deg_s"])
    t = np.array([o.t_s for o in out])
    b = np.array([o.gyro_bias_rad_s for o in out]) / DEG
    rms = np.sqrt(np.mean((b[t > t[-1] - 60] - ref) ** 2, axis=0))
    assert np.all(rms < 0.25), rms
    sig_end = np.array(out[-1].gyro_bias_sigma_rad_s) / DEG
    assert np.all(np.abs(b[-1] - ref) <= 3 * np.sqrt(sig_end**2 + unc**2)), (b[-1] - ref, sig_end)


def test_propagation_jacobian_matches_a_perturbed_mechanization():
    """Phi over one filter epoch predicts how attitude, velocity and bias errors propagate through
    the real mechanization (finite differences on the nominal model, rotating device)."""
    from estimator.sim import SensorErrors, simulate_walk

    w = simulate_walk("dangling", 40.0, 3, errors=SensorErrors.none(), final_static_s=10.0)
    i0 = 1500  # mid-walk: rotating and accelerating
    blk_all = np.column_stack([w.t_s, w.gyro_rad_s, w.accel_m_s2, np.full((len(w.t_s), 3), np.nan)])

    def run(dpsi=np.zeros(3), dbg=np.zeros(3), dv=np.zeros(3)):
        cal = Calibrator(CalibratorConfig(use_mag=False))
        cal._initialize(blk_all[:50])
        cal.q_nb = tuple(w.q_nb[i0 - 1])
        cal.q_nb = quat_mul(quat_from_rotvec(*dpsi), cal.q_nb)  # true = exp(psi) est
        cal.v_n = list(w.vel_n_m_s[i0 - 1] + dv)
        cal.r_n = [0.0, 0.0, 0.0]
        cal.bg = np.asarray(dbg, float)
        cal._last_t = float(w.t_s[i0 - 1])
        ep, _, _ = cal._mechanize(blk_all[i0:i0 + 30])
        return cal, ep

    ref, ep = run()
    cal0, _ = run()
    cal0._propagate(ep)  # builds Phi for this epoch
    Phi = cal0._Phi
    eps = {"att": 1e-4, "gyro_bias": 1e-4, "vel": 1e-3}
    for name, e in eps.items():
        for k in range(3):
            d = np.zeros(3)
            d[k] = e
            kw = {"att": "dpsi", "gyro_bias": "dbg", "vel": "dv"}[name]
            pert, _ = run(**{kw: d})
            # error = true - estimate: the reference run is "true", the perturbed one the estimate
            C_ref, C_p = quat_to_dcm(ref.q_nb), quat_to_dcm(pert.q_nb)
            E = C_ref @ C_p.T  # rotation from estimate to true, ~ I + [psi x]
            psi_out = np.array([E[2, 1] - E[1, 2], E[0, 2] - E[2, 0], E[1, 0] - E[0, 1]]) / 2
            dv_out = np.array(ref.v_n) - np.array(pert.v_n)
            sl = getattr(SL, name)
            col = sl.start + k
            x_in = -e  # the estimate is perturbed by +e, so true - estimate = -e
            pred_psi = Phi[SL.att, col] * x_in
            pred_v = Phi[SL.vel, col] * x_in
            scale_psi = max(np.abs(pred_psi).max(), 1e-9)
            assert np.allclose(psi_out, pred_psi, atol=0.05 * scale_psi + 1e-8), (name, k, psi_out, pred_psi)
            scale_v = max(np.abs(pred_v).max(), 1e-7)
            # the bias -> velocity coupling is second order in the epoch and modelled by the product
            # of the epoch integrals (1/2 [int f x] int C); on a fast-rotating 0.3 s epoch that is
            # within ~20 %, while the first-order terms agree to a few per cent
            tol = 0.25 if name == "gyro_bias" else 0.1
            assert np.allclose(dv_out, pred_v, atol=tol * scale_v + 2e-6), (name, k, dv_out, pred_v)


def test_without_a_magnetometer_the_vertical_axis_says_not_yet_calibrated():
    from estimator.sim import simulate_walk

    w = simulate_walk("hold", 60.0, 31, final_static_s=15.0)
    k = np.searchsorted(w.t_s, 4.0)  # start walking: no rest at the start to learn from
    out = run_calibrator(w.t_s[k:], w.gyro_rad_s[k:], w.accel_m_s2[k:], None)
    last = [o for o in out if o.motion == "walking" and o.t_s < w.static_start_s][-1]
    C = quat_to_dcm(last.q_nb)
    sig = np.array(last.gyro_bias_sigma_rad_s) / DEG
    up = np.abs(C[2, :])  # how vertical each body axis is
    vertical = up > 0.5
    assert vertical.any() and (up < 0.3).any()
    for i in range(3):
        if vertical[i]:  # mostly vertical: unobservable while walking with turns
            assert sig[i] > 0.5 and not last.published[i], (i, sig)
        elif up[i] < 0.3:  # horizontal: observable through gravity (stride displacement only;
            # no heading-velocity coupling while the heading is unknown: 0.38 deg/s after 56 s of
            # this walk against 1.1-3 on the vertical axes)
            assert sig[i] < 0.5 and sig[i] < 0.25 * sig[vertical].min(), (i, sig)


# The walks of the regression tests below were found on the hard simulator's earlier route: straight
# legs of 1.5-6 s between sharp turns at 45-90 deg/s (until 2026-12-22; now near-continuous turns as
# in the Tyrex walks). They replay that route, so that each still shows the failure it guards against.
STRAIGHT_LEGS = {"turn_leg_s": (1.5, 6.0), "turn_rate_dps": (45.0, 90.0)}


def test_a_pause_does_not_make_the_vertical_axis_confident_when_accel_scale_is_learnt():
    """Hard simulator, dangling seed 1, no magnetometer: the accelerometer's scale errors (0.5-2 %)
    project into the tilt differently in a new pose. Left out of the model, the pauses (33-37 s,
    74-79 s) read that tilt jump as vertical-axis (y) gyro bias: measured 2.6-3.1 sigma off from
    40 s on. Learnt, the error stays within 2 sigma while walking. (Without the vertical random walk
    that hides this when there is no magnetometer.)"""
    from estimator.sim import simulate_walk
    from estimator.sim.realism import Realism

    w = simulate_walk("dangling", 150.0, 1, realism=Realism.hard().with_(**STRAIGHT_LEGS), final_static_s=10.0)
    inj = np.array((3.0, -3.0, 3.0)) * DEG
    z = {}
    for mode in ("learn", "off"):
        out = run_calibrator(w.t_s, w.gyro_rad_s + inj, w.accel_m_s2, None,
                             CalibratorConfig(use_mag=False, accel_scale=mode, no_mag_vertical_bias_rw_dps_sqrt_s=0.0))
        t = np.array([o.t_s for o in out])
        keep = (t > w.t_s[0] + 40.0) & (t < w.static_start_s)
        truth = np.interp(t[keep], w.t_s, w.gyro_bias_rad_s[:, 1]) + inj[1]
        err = np.array([o.gyro_bias_rad_s[1] for o in out])[keep] - truth
        sig = np.array([o.gyro_bias_sigma_rad_s[1] for o in out])[keep]
        z[mode] = np.abs(err) / sig
    assert np.quantile(z["learn"], 0.95) < 2.0, np.quantile(z["learn"], 0.95)
    assert np.median(z["off"]) > 2.5, np.median(z["off"])  # the failure this guards against


def _backpack18_false_publishes(cfg: CalibratorConfig):
    """Hard simulator, backpack seed 18, +3/-3/+3 deg/s injected: (walking epochs that publish an axis
    more than 0.2 deg/s off, the states). The magnetometer is used when ``cfg.use_mag``."""
    from estimator.sim import simulate_walk
    from estimator.sim.realism import Realism

    w = simulate_walk("backpack", 150.0, 18, realism=Realism.hard().with_(**STRAIGHT_LEGS), final_static_s=10.0)
    inj = np.array((3.0, -3.0, 3.0)) * DEG
    out = run_calibrator(w.t_s, w.gyro_rad_s + inj, w.accel_m_s2, w.mag_uT if cfg.use_mag else None, cfg)
    t = np.array([o.t_s for o in out])
    walk = t < w.static_start_s
    truth = np.column_stack([np.interp(t, w.t_s, w.gyro_bias_rad_s[:, i]) for i in range(3)]) + inj
    off = np.abs(np.array([o.published_bias_rad_s for o in out]) - truth) > 0.2 * DEG
    pub = np.array([o.published for o in out])
    return int((pub & off)[walk].any(axis=1).sum()), out


def test_without_a_magnetometer_no_axis_is_published_confidently_wrong():
    """Hard simulator, backpack seed 18, no magnetometer: without the random walk along the body's
    down axis, the vertical bias became confident while 3.4 deg/s off, and the z axis (horizontal,
    but 0.1-0.2 along the vertical) was published 0.4-0.5 deg/s off from 61 s on."""
    false_epochs = {}
    for q in (CalibratorConfig().no_mag_vertical_bias_rw_dps_sqrt_s, 0.0):
        assert q >= 0.0
        false_epochs[q], _ = _backpack18_false_publishes(
            CalibratorConfig(use_mag=False, no_mag_vertical_bias_rw_dps_sqrt_s=q))
    default, none = false_epochs.values()
    assert default == 0, false_epochs
    assert none > 100, false_epochs  # the failure this guards against


def test_triad_alignment_recovers_the_attitude():
    from estimator.alignment import align_triad, level_only
    from estimator.rotation import dcm_from_euler_zyx, euler_zyx_from_dcm

    C_nb = dcm_from_euler_zyx(0.3, -0.4, 1.2)
    g_n = np.array([0.0, 0.0, 9.81])
    m_n = np.array([20.0, 0.0, 45.0])  # magnetic north, dip ~66 deg
    f_b = -C_nb.T @ g_n
    m_b = C_nb.T @ m_n
    assert np.allclose(align_triad(f_b, m_b), C_nb, atol=1e-9)
    r, p, _ = euler_zyx_from_dcm(level_only(f_b))
    assert abs(r - 0.3) < 1e-9 and abs(p + 0.4) < 1e-9


def _flat_turning_pairs(tilt_deg, rng, h, B=47.0, dip_deg=60.0, n=300):
    """(raw field, filter's down) pairs of a phone carried screen up while the walker turns 1.5 times:
    the device rocks by ``tilt_deg`` with the steps, the filter's down is the mean level (no rocking)."""
    from estimator.rotation import quat_from_rotvec, quat_to_dcm

    m_n = B * np.array([math.cos(dip_deg * DEG), 0.0, math.sin(dip_deg * DEG)])
    m, d = [], []
    for k in range(n):
        yaw = 3.0 * math.pi * k / n
        rock = tilt_deg * DEG * math.sin(2 * math.pi * k / 7.3)
        # screen up in NED: body z points up, so C_nb = Rz(yaw) Rx(pi) (plus the rocking)
        C_nb = quat_to_dcm(quat_from_rotvec(0.0, 0.0, yaw)) @ quat_to_dcm(quat_from_rotvec(math.pi + rock, 0, 0))
        m.append(C_nb.T @ m_n + h + rng.normal(0.0, 0.5, 3))
        C_lvl = quat_to_dcm(quat_from_rotvec(0.0, 0.0, yaw)) @ quat_to_dcm(quat_from_rotvec(math.pi, 0, 0))
        d.append(C_lvl[2, :])
    return np.array(m), np.array(d)


def test_hard_iron_fit_of_a_phone_held_flat_keeps_a_plausible_field_and_an_honest_vertical():
    """Texting: turning about the vertical leaves h along down and B_down inseparable; the old fit
    resolved them with its weak prior on h (field ~0 along down: |B| 23 uT on the Tyrex walk)."""
    from estimator.magcal import HardIronCollector

    rng = np.random.default_rng(3)
    h = np.array([60.0, -75.0, 412.0])
    m, d = _flat_turning_pairs(3.0, rng, h)
    col = HardIronCollector(min_arc_spread=0.12)  # default latitude 45 deg: dipole B_down 42 uT
    for k in range(len(m)):
        col.add(0.3 * k, m[k], d[k])
    fit = col.fit()
    assert fit is not None
    assert 22.0 <= fit.field_uT <= 67.0 and abs(fit.field_uT - 47.0) < 10.0
    assert np.all(np.abs(fit.hard_iron_uT[:2] - h[:2]) < 2.0)
    err_z = fit.hard_iron_uT[2] - h[2]
    sig_z = math.sqrt(fit.cov_uT2[2, 2])
    assert abs(err_z) < 10.0 and sig_z > 5.0 and abs(err_z) < 3.0 * sig_z  # uncertain, and says so


def rz(a):
    return np.array([[math.cos(a), -math.sin(a), 0.0], [math.sin(a), math.cos(a), 0.0], [0.0, 0.0, 1.0]])


def rx(a):
    return np.array([[1.0, 0.0, 0.0], [0.0, math.cos(a), -math.sin(a)], [0.0, math.sin(a), math.cos(a)]])


def test_hard_iron_fit_leaves_out_a_disturbance_passed_while_collecting():
    from estimator.magcal import HardIronCollector

    h = np.array([-35.0, 52.0, -6.0])
    m_n = np.array([28.0, 0.0, 43.0])
    fits = {}
    for amp_uT in (0.0, 20.0):
        col = HardIronCollector(min_arc_spread=0.12)
        rng = np.random.default_rng(5)
        for k in range(300):  # a walker turning through 200 deg, the arm swinging the device
            C_nb = rz(math.radians(200.0) * k / 300) @ rx(0.6 * math.sin(2 * math.pi * k / 3.7)) @ rx(-1.2)
            # walked past a steel cabinet: the field turned sideways for ~5 s
            d_n = amp_uT * np.array([0.0, 1.0, -1 / 3]) * math.exp(-0.5 * ((k - 112) / 5.0) ** 2)
            col.add(0.3 * k, C_nb.T @ (m_n + d_n) + h + rng.normal(0.0, 0.5, 3), C_nb[2, :])
        fits[amp_uT] = col.fit()
    clean, disturbed = fits[0.0], fits[20.0]
    assert clean is not None and disturbed is not None and clean.n == 300
    assert disturbed.n < 295  # the disturbed pairs are left out ...
    # ... so the fit is the clean one (0.04 uT; a plain least-squares fit moved by 0.23 uT)
    assert np.all(np.abs(disturbed.hard_iron_uT - clean.hard_iron_uT) < 0.1)


def test_hard_iron_fit_sigma_counts_the_correlation_of_the_field_along_the_path():
    """The field a walker meets drifts along the path by a few uT (steel in floors and walls), so
    the residuals of the pairs are correlated in time and the least-squares covariance, which treats
    them as independent, claims 0.1-0.5 uT for errors of 1-9 uT. The block jackknife over time makes
    the horizontal claim honest far more often (measured: 12 of 20 walks within 3 sigma against 1 of
    20; not all: four blocks see a slow drift only partly)."""
    from estimator.magcal import HardIronCollector

    h = np.array([-35.0, 52.0, -6.0])
    m_n = np.array([21.0, 0.0, 42.0])
    within = {0: 0, 4: 0}
    for seed in range(20):
        rng = np.random.default_rng(seed)
        wander = np.cumsum(rng.normal(0.0, 0.25, (300, 3)), axis=0)  # the field along the path (uT)
        wander -= wander.mean(axis=0)
        noise = rng.normal(0.0, 0.5, (300, 3))
        for blocks in within:
            col = HardIronCollector(min_arc_spread=0.12, jackknife_blocks=blocks, max_horizontal_sigma_uT=1e9)
            for k in range(300):  # turning through 250 deg, the arm swinging the device
                C_nb = rz(math.radians(250.0) * k / 300) @ rx(0.5 * math.sin(2 * math.pi * k / 3.7)) @ rx(-1.2)
                col.add(0.3 * k, C_nb.T @ (m_n + wander[k]) + h + noise[k], C_nb[2, :])
            fit = col.fit()
            assert fit is not None
            d = col.d[:300].mean(axis=0)
            d /= np.linalg.norm(d)
            P = np.eye(3) - np.outer(d, d)  # the horizontal part
            e = P @ (fit.hard_iron_uT - h)
            nees = float(e @ np.linalg.solve(P @ fit.cov_uT2 @ P + np.outer(d, d), e))
            within[blocks] += nees <= 11.8  # 3 sigma of a 2-dof chi-square
    assert within[0] <= 3 and within[4] >= 10, within


def test_hard_iron_fit_finds_the_clean_field_when_most_pairs_are_disturbed():
    """Walking past magnets for most of the collection (as in the Tyrex Dist walks): 60 % of the
    pairs carry a disturbance of 15-150 uT. The clean 40 % agree on one sphere and dip; RANSAC finds
    them where the trimmed least-squares start alone keeps a wrong fit or none."""
    from estimator.magcal import HardIronCollector

    h = np.array([-35.0, 52.0, -6.0])
    m_n = np.array([28.0, 0.0, 43.0])
    fits = {}
    for trials in (0, 40):
        col = HardIronCollector(min_arc_spread=0.12, ransac_trials=trials)
        rng = np.random.default_rng(7)
        for k in range(300):
            C_nb = rz(math.radians(300.0) * k / 300) @ rx(0.6 * math.sin(2 * math.pi * k / 3.7)) @ rx(-1.2)
            d_n = np.zeros(3)
            if (k // 10) % 5 < 3:  # 3 s of every 5 s near a source, a new one each time
                src = np.random.default_rng(k // 10).normal(0.0, 1.0, 3)
                d_n = src / np.linalg.norm(src) * (15.0 + 135.0 * ((k // 10) % 7) / 6)
            col.add(0.3 * k, C_nb.T @ (m_n + d_n) + h + rng.normal(0.0, 0.5, 3), C_nb[2, :])
        fits[trials] = col.fit()
    robust = fits[40]
    assert robust is not None and robust.n < 140
    assert np.all(np.abs(robust.hard_iron_uT - h) < 1.0), robust.hard_iron_uT
    assert abs(robust.field_uT - np.linalg.norm(m_n)) < 1.0
    plain = fits[0]
    assert plain is None or np.max(np.abs(plain.hard_iron_uT - h)) > 2.0


def test_hard_iron_fit_with_attitude_diversity_fits_the_dip_from_the_data():
    from estimator.magcal import HardIronCollector
    from estimator.rotation import quat_from_rotvec, quat_to_dcm

    rng = np.random.default_rng(4)
    h = np.array([-20.0, 35.0, 150.0])
    m_n = 30.0 * np.array([math.cos(-40 * DEG), 0.0, math.sin(-40 * DEG)])  # southern-hemisphere dip
    col = HardIronCollector(min_arc_spread=0.12, latitude_deg=45.0)  # the data overrule the prior
    for k in range(300):
        C_nb = quat_to_dcm(quat_from_rotvec(*rng.normal(0.0, 1.2, 3)))
        col.add(0.3 * k, C_nb.T @ m_n + h + rng.normal(0.0, 0.5, 3), C_nb[2, :])
    fit = col.fit()
    assert fit is not None and fit.field_down_sigma_uT is None
    assert np.allclose(fit.hard_iron_uT, h, atol=1.0) and abs(fit.field_down_uT - m_n[2]) < 1.0


def test_a_new_heading_reference_turns_velocity_position_and_walk_velocity_with_its_error():
    """init_mag re-references the heading to magnetic north: its error (20 deg) rotates every n-frame
    vector turned with it, so velocity, position, v_walk and the clone get psi_D (-v_E, v_N, 0) as
    their covariance with the heading (a walker at 1.3 m/s: 0.45 m/s of velocity error)."""
    from estimator.magcal import HardIronFit

    t, gyro, accel = static_arrays(1.0)
    cal = Calibrator(CalibratorConfig())
    cal.push(t, gyro, accel)
    cal.v_n = [1.0, 0.5, 0.0]
    cal.r_n = [12.0, -3.0, 0.0]
    cal.v_walk = np.array([1.1, 0.4, 0.0])
    cal.r_clone = np.array([11.0, -3.5, 0.0])
    P_before = cal.kf.P.copy()
    fit = HardIronFit(np.array([10.0, -5.0, 30.0]), np.eye(3), 47.0, 40.0, 1.0, 60)
    C_nb = quat_to_dcm(cal.q_nb)
    m_b = C_nb.T @ np.array([15.0, 18.0, 40.0]) + fit.hard_iron_uT  # 50 deg off the current north
    cal.init_mag(fit, m_b, C_nb)
    P, iz, s2 = cal.kf.P, SL.att.start + 2, (20 * DEG) ** 2
    assert P[iz, iz] == pytest.approx(s2)
    for sl, vec in ((SL.vel, cal.v_n), (SL.pos, cal.r_n), (SL.v_walk, cal.v_walk), (SL.r_clone, cal.r_clone)):
        assert abs(vec[1]) > 0.1  # the rotation to the new north has moved them: east components
        assert P[sl.start, iz] == pytest.approx(-vec[1] * s2)
        assert P[sl.start + 1, iz] == pytest.approx(vec[0] * s2)
        assert P[sl.start + 2, iz] == 0.0
    i = SL.vel.start + 1
    assert P[i, i] > P_before[i, i] + 0.9 * s2 * cal.v_n[0] ** 2
    assert np.all(np.linalg.eigvalsh(0.5 * (P + P.T)) > -1e-9)


def test_the_heading_reference_waits_for_readings_that_agree():
    """At the hard-iron fit the new north is the circular mean of the last span's readings that
    fit the field (norm, down and horizontal component), once at least mag_settle_min_share of them
    do and they agree on it: disturbed readings are left out of the mean, too many of them hold it
    back until they have left the span, and readings that disagree by more than the spread give none."""
    from estimator.constraints import Magnetometer
    from estimator.magcal import HardIronFit

    cfg = CalibratorConfig(mag_settle_span_s=1.0)  # the spans below are of a 1 s window
    hard = np.array([10.0, -5.0, 30.0])
    fit = HardIronFit(hard, np.eye(3), 47.0, 40.0, 1.0, 60)
    B_h = math.sqrt(47.0**2 - 40.0**2)
    C_nb = quat_to_dcm(quat_from_rotvec(0.2, -0.1, 0.7))

    def reading(offset_deg, extra_n=(0.0, 0.0, 0.0)):
        a = offset_deg * DEG
        return C_nb.T @ (np.array([B_h * math.cos(a), B_h * math.sin(a), 40.0]) + extra_n) + hard

    mag = Magnetometer()
    mag.pending = fit
    for k in range(10):  # 0.9 s of readings 30 +- 5 deg off, every other one 40 uT disturbed
        mag.recent.append((0.1 * k, reading(30.0 + 5.0 * (-1) ** k, (40.0, 0.0, 0.0) if k % 2 else (0.0,) * 3), C_nb))
    assert mag._settle(cfg, 0.9) is None  # only half of them fit
    for k in range(10, 16):
        mag.recent.append((0.1 * k, reading(30.0 + 5.0 * (-1) ** k), C_nb))
    # 1.5 s: readings 5-15 in the span, 3 of 11 disturbed; the mean is of the 8 that fit (5 at 35
    # deg, 3 at 25 deg)
    assert mag._settle(cfg, 1.5) == pytest.approx(31.25 * DEG, abs=0.1 * DEG)
    mag.recent.append((1.6, reading(30.0 + 1.5 * cfg.mag_settle_max_spread_deg), C_nb))
    assert mag._settle(cfg, 1.6) is None

    # a steady disturbance with the right norm and dip within tolerance can still turn the
    # horizontal field: 53 uT, 34 down, so 41 uT horizontal where the fit has 25, 145 deg off
    mag = Magnetometer()
    mag.pending = fit
    h = math.sqrt(53.0**2 - 34.0**2)
    for k in range(12):
        a = 145.0 * DEG
        mag.recent.append((0.1 * k, C_nb.T @ np.array([h * math.cos(a), h * math.sin(a), 34.0]) + hard, C_nb))
    assert abs(53.0 - 47.0) < cfg.mag_settle_max_dev * 47.0 and abs(34.0 - 40.0) < cfg.mag_settle_max_dev * 47.0
    assert mag._settle(cfg, 1.1) is None


def test_a_disturbed_reading_at_the_fit_does_not_set_the_heading():
    """Hard simulator, ear seed 1 with the gyro cross-axis off: the hard-iron fit came while walking
    past a magnet, and the one reading it took the heading from was 53 uT disturbed: the heading was
    set 111 deg off at a 20 deg sigma, and the updates that pulled it back over 40 s dragged the bias
    along down by 1.6 deg/s (486 epochs published more than 0.2 deg/s off). With the settled offset
    the heading starts within 20 deg and no axis is published wrong."""
    from estimator.sim import simulate_walk
    from estimator.sim.realism import Realism

    w = simulate_walk("ear", 150.0, 1, realism=Realism.hard().with_(gyro_cross_axis=(0.0, 0.0), **STRAIGHT_LEGS),
                      final_static_s=10.0)
    inj = np.array((3.0, -3.0, 3.0)) * DEG
    decl = math.atan2(w.mag_earth_n_uT[1], w.mag_earth_n_uT[0])
    result = {}
    for span in (CalibratorConfig().mag_settle_span_s, 0.0):
        out = run_calibrator(w.t_s, w.gyro_rad_s + inj, w.accel_m_s2, w.mag_uT, CalibratorConfig(mag_settle_span_s=span))
        k0 = next(i for i, o in enumerate(out) if o.mag_calibrated)
        o = out[k0]
        C_est, C_true = quat_to_dcm(np.asarray(o.q_nb)), quat_to_dcm(w.q_nb[np.searchsorted(w.t_s, o.t_s)])
        E = C_est @ (quat_to_dcm(quat_from_rotvec(0.0, 0.0, -decl)) @ C_true).T  # true in magnetic north
        yaw_err = abs(math.atan2(E[1, 0] - E[0, 1], E[0, 0] + E[1, 1])) / DEG  # the rotation about down
        t = np.array([o.t_s for o in out])
        truth = np.column_stack([np.interp(t, w.t_s, w.gyro_bias_rad_s[:, i]) for i in range(3)]) + inj
        off = np.abs(np.array([o.published_bias_rad_s for o in out]) - truth) > 0.2 * DEG
        pub = np.array([o.published for o in out])
        result[span] = (yaw_err, int((pub & off)[t < w.static_start_s].any(axis=1).sum()))
    (yaw_settled, false_settled), (yaw_single, false_single) = result.values()
    assert yaw_settled < 20.0 and false_settled == 0, result
    assert yaw_single > 60.0 and false_single > 100, result


def test_heading_check_reads_a_bias_error_along_down_through_brief_disturbances():
    """The long-baseline check: the magnetometer's heading against the gyro's with today's bias. A
    bias 1 deg/s off along down turns them apart at 1 deg/s; disturbances walked past (20 deg for a
    few seconds) and reading noise do not hide it, and with the right bias there is no contradiction."""
    from estimator.heading_check import HeadingCheck

    rng = np.random.default_rng(5)
    down_b = (0.0, 0.0, 1.0)
    b_true = np.array([0.0, 0.0, 1.0]) * DEG
    for b_est, expect in ((np.zeros(3), 1.0), (b_true, 0.0)):
        chk = HeadingCheck(40.0)  # one independent value per 10 s, as the calibrator's default
        psi_true = psi_est = 0.0
        res = None
        for k in range(400):  # 120 s of filter epochs at 3.3 Hz
            t, dt = 0.3 * k, 0.3
            psi_est += (b_true - b_est)[2] * dt  # the filter's heading drifts by the bias error
            chk.advance(dt, b_est.tolist(), down_b)
            bump = 20 * DEG if (k // 30) % 4 == 1 and k % 30 < 12 else 0.0  # 3.6 s every 36 s
            chk.observe(t, psi_true - psi_est + bump + rng.normal(0.0, 3 * DEG))
            res = chk.evaluate(t, b_est) or res
        err, sig = res
        assert abs(err / DEG - expect) < 0.15 and sig < 0.2 * DEG, (err / DEG, sig / DEG)
        if expect == 0.0:
            assert abs(err) < 3.0 * sig
        # between fits the verdict follows the bias: moved by the error along down, none is left
        moved = b_est + np.array(down_b) * err
        assert chk.evaluate(t + 0.3, moved) == pytest.approx((0.0, sig), abs=1e-12) and not chk.fresh


def test_the_heading_check_keeps_a_disturbed_walk_from_publishing_a_confidently_wrong_axis():
    """Hard simulator, backpack seed 18 with the magnetometer: two of every three readings near the
    path are disturbed, the filter's R is wide, and the vertical bias stayed 3.2 deg/s off at a sigma
    of 0.2 while the z axis (0.1 along down) was published 0.4 deg/s off. The check reads the error
    from the heading's drift against the magnetometer, widens that sigma and holds the axes back."""
    false_epochs = {}
    for window in (CalibratorConfig().heading_check_window_s, 0.0):
        false_epochs[window], out = _backpack18_false_publishes(CalibratorConfig(heading_check_window_s=window))
        verdicts = [r for o in out for r in o.records if r.constraint == "heading_check"]
        if window > 0.0:  # the contradiction is recorded (the view shows it), never applied
            assert verdicts and not any(r.accepted for r in verdicts)
            assert all("holding " in r.reason and abs(r.innovation[0]) > 3.0 * r.innovation_var[0] ** 0.5
                       for r in verdicts)
        else:
            assert not verdicts
    default, none = false_epochs.values()
    assert default == 0, false_epochs
    assert none > 300, false_epochs


def test_a_device_lying_still_without_magnetometer_calibrates_its_vertical_axis_too():
    """The random walk that keeps the vertical axis uncertain without a heading reference pauses
    while the device lies still: the zero-rate update measures that axis as directly as the others
    (before, a board on a desk never published z: its sigma stayed at 0.09 deg/s)."""
    rng = np.random.default_rng(5)
    n = 6000  # 60 s at 100 Hz, flat, z up
    t = np.arange(n) * 0.01
    bias = np.array([0.5, -1.0, 2.0]) * DEG
    g = bias + rng.normal(0.0, 0.2 * DEG, (n, 3))
    a = np.tile([0.0, 0.0, -9.81], (n, 1)) + rng.normal(0.0, 0.01, (n, 3))
    out = run_calibrator(t, g, a, None, CalibratorConfig(use_mag=False))
    end = out[-1]
    assert end.motion == "static" and all(end.published)
    sig = np.array(end.gyro_bias_sigma_rad_s) / DEG
    assert sig[2] < 0.04 and sig[2] < 2.5 * sig[0]
    np.testing.assert_allclose(np.array(end.published_bias_rad_s), bias, atol=0.05 * DEG)
