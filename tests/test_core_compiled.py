"""The compiled core (estimator/_core.py, estimator/_c/gyrocore.c) against the Python reference it
replaces, on the same inputs: ``Calibrator._mechanize``, ``Calibrator._propagate`` and
``ErrorStateFilter.update`` are the oracles (agreement to 1e-12, the mechanization bit for bit)."""

from __future__ import annotations

import copy
import dataclasses
import math

import numpy as np
import pytest

from estimator import _core
from estimator.calibrator import Calibrator, CalibratorConfig
from estimator.eskf import CHI2_999, ErrorStateFilter
from estimator.layout import N_STATES, SL

DEG = math.pi / 180.0


def _python_config(**cfg) -> CalibratorConfig:
    """The reference: the plain-Python core (``core="python"`` once the switch is wired in)."""
    if "core" in {f.name for f in dataclasses.fields(CalibratorConfig)}:
        cfg["core"] = "python"
    return CalibratorConfig(**cfg)


def _walk_rows(seed: int, n: int = 4000, rate_hz: float = 100.0) -> np.ndarray:
    """Rows t, gyro, accel, mag with fast rotations (both branches of the attitude series), a gap,
    repeated and backwards time stamps, and a magnetometer reading every 4th row."""
    rng = np.random.default_rng(seed)
    t = np.arange(n) / rate_hz
    t[1500:] += 0.3                       # a gap of 30 sample periods
    t[2001] = t[2000]                     # a repeated time stamp
    t[2500] = t[2499] - 0.004             # one backwards
    ph = 2 * np.pi * 1.8 * t
    gyro = np.column_stack([3.0 * np.sin(ph), 2.0 * np.cos(0.5 * ph), 8.0 * np.sin(0.3 * ph + 1.0)])
    gyro += rng.normal(0, 0.05, gyro.shape) + np.array([0.02, -0.03, 0.01])
    accel = np.column_stack([2.0 * np.sin(ph), 1.0 * np.cos(ph), -9.8 + 3.0 * np.sin(2 * ph)])
    accel += rng.normal(0, 0.2, accel.shape)
    mag = np.full((n, 3), np.nan)
    mag[::4] = rng.normal([20.0, 0.0, 40.0], 2.0, (len(mag[::4]), 3))
    return np.column_stack([t, gyro, accel, mag])


def _calibrator(rows: np.ndarray, **cfg) -> Calibrator:
    cal = Calibrator(_python_config(**cfg))
    cal._initialize(rows[:30])
    cal._last_t = float(rows[29, 0])
    cal.bg = np.array([0.01, -0.02, 0.005])
    cal.sg = np.array([0.003, -0.002, 0.001])
    cal.ba = np.array([0.05, -0.04, 0.02])
    cal.sa = np.array([0.004, 0.0, -0.003])
    return cal


def _compiled_mechanize(cal: Calibrator, blk: np.ndarray):
    return _core.mechanize(blk, cal.bg, cal.sg, cal.ba, cal.sa, cal.w_ie_n, cal.g, cal.nominal_dt,
                           cal._gyro_scale_on, cal._accel_scale_on, cal.q_nb, cal.v_n, cal.r_n, cal._last_t)


@pytest.mark.parametrize("gyro_scale,accel_scale", [("consider", "off"), ("off", "consider"), ("learn", "learn")])
def test_mechanization_is_bit_for_bit_the_python_loop(gyro_scale, accel_scale):
    rows = _walk_rows(1)
    cal = _calibrator(rows, gyro_scale=gyro_scale, accel_scale=accel_scale)
    ref = copy.deepcopy(cal)
    n_big = 0
    for i in range(30, rows.shape[0], 37):  # epochs of 37 rows, like uneven chunking
        blk = rows[i:i + 37]
        (q, v, r, last_t, C, W, F, fn, T, yaw, v_end, mag_row, q_at_mag,
         gaps) = _compiled_mechanize(ref, blk)
        gaps_before, v_sum_before = ref.n_gaps, ref._v_sum.copy()
        ep, mag_sample, q_mag_py = ref._mechanize(blk)
        assert ref.n_gaps - gaps_before == len(gaps)  # the Python loop's gaps, reported in order
        assert q == ref.q_nb and v == ref.v_n and r == ref.r_n and last_t == ref._last_t
        assert np.array_equal(C, ep.C) and np.array_equal(W, ep.Cw) and np.array_equal(F, ep.Cf)
        assert np.array_equal(fn, ep.fn) and T == ep.dt and yaw == ep.yaw_rad
        assert np.array_equal(ref._v_sum, v_sum_before + np.array(v_end))
        if mag_sample is None:
            assert mag_row == -1 and q_at_mag is None
        else:
            assert np.array_equal(blk[mag_row, 7:10], mag_sample) and q_at_mag == q_mag_py
        n_big += np.any(np.abs(blk[:, 1:4]) * 0.01 > 0.06)
    assert n_big > 10  # the large-angle branch ran
    assert ref.n_gaps == 1


def test_mechanization_reports_each_gap_with_its_dt():
    rows = _walk_rows(2)
    cal = _calibrator(rows)
    cal._last_t = rows[1499, 0]
    gaps = _compiled_mechanize(cal, rows[1500:1510])[-1]
    assert gaps == [rows[1500, 0] - rows[1499, 0]]
    ref = copy.deepcopy(cal)
    P0 = ref.kf.P.copy()
    ref._mechanize(rows[1500:1510])
    cal._gap(gaps[0])  # applying the reported gap to P gives the Python loop's P
    assert np.array_equal(ref.kf.P, cal.kf.P) and not np.array_equal(P0, ref.kf.P)


def _state_while_walking(seed: int):
    """A calibrator 30 s into a simulated walk, and the integrals of its next filter epoch."""
    from estimator.sim import simulate_walk

    w = simulate_walk("pocket", 40.0, seed)
    rows = np.column_stack([w.t_s, w.gyro_rad_s, w.accel_m_s2, w.mag_uT])
    cal = Calibrator(_python_config())
    cal.push(w.t_s[:3000], w.gyro_rad_s[:3000], w.accel_m_s2[:3000], w.mag_uT[:3000])
    cal.finish()
    ep, _, _ = cal._mechanize(rows[3000:3030])
    return cal, ep


@pytest.mark.parametrize("seed", [3, 4])
def test_propagation_matches_phi_p_phi_transpose(seed):
    """The Phi that ``Calibrator._propagate`` builds and the P it propagates; the oracle is its own
    numpy expression, sym(Phi P Phi^T + diag Q). Agreement within 1e-12 of |Phi| |P| |Phi|^T (the
    size of the terms summed: cancellation in the position block makes a plain relative bound
    meaningless)."""
    cal, ep = _state_while_walking(seed)
    P0 = cal.kf.P.copy()
    cal._propagate(ep)               # fills cal._Phi for this epoch
    Phi = cal._Phi.copy()
    assert np.count_nonzero(Phi) < 0.25 * Phi.size  # the structure the kernel relies on
    Q = np.random.default_rng(seed).uniform(0.0, 1e-4, P0.shape[0])
    ref = Phi @ P0 @ Phi.T
    ref[np.diag_indices_from(ref)] += Q
    ref = 0.5 * (ref + ref.T)
    P_c = _core.propagate(P0, Phi, Q)
    bound = 1e-12 * (np.abs(Phi) @ np.abs(P0) @ np.abs(Phi).T + np.diag(Q)) + 1e-300
    assert np.all(np.abs(P_c - ref) <= bound)
    assert np.array_equal(P_c, P_c.T)


def _spd(rng, n: int) -> np.ndarray:
    A = rng.normal(size=(n, n)) * np.exp(rng.uniform(-4, 1, n))
    return A @ A.T + np.diag(rng.uniform(1e-6, 1e-2, n))


@pytest.mark.parametrize("seed", range(8))
def test_update_matches_the_python_filter(seed):
    rng = np.random.default_rng(seed)
    n = N_STATES
    P = _spd(rng, n)
    if seed % 2:
        P[SL.mag_field, :] = 0.0  # inert states (zero rows and columns)
        P[:, SL.mag_field] = 0.0
    m = [1, 2, 3, 3, 2, 1, 6, 3][seed]
    H = np.zeros((m, n))
    for a in range(m):
        cols = rng.choice(n, size=rng.integers(1, 7), replace=False)
        H[a, cols] = rng.normal(size=cols.size)
    R = rng.uniform(0.01, 0.5, m) if seed % 3 else (lambda B: B @ B.T + 0.1 * np.eye(m))(rng.normal(size=(m, m)))
    z = rng.normal(size=m) * (0.3 if seed != 5 else 30.0)
    consider = np.zeros(n, bool)
    if seed % 4 != 3:
        consider[SL.gyro_scale] = consider[SL.accel_scale] = True
    if seed == 6:
        consider[SL.mag_field] = True
    kf = ErrorStateFilter(P.copy())
    kf.consider[:] = consider
    dx_py, rec = kf.update(1.0, "t", z, H, R)
    status, nis, s_diag, dx, P_new = _core.update(P, H, R, z, consider, True, CHI2_999.get(m, 3.0 * m + 10.0))
    assert s_diag == pytest.approx(rec.innovation_var, rel=1e-13)
    assert nis == pytest.approx(rec.nis, rel=1e-11)
    assert (status == 0) == rec.accepted
    if rec.accepted:
        assert np.max(np.abs(dx - dx_py)) <= 1e-12 * max(1.0, np.max(np.abs(dx_py)))
        scale = np.sqrt(np.outer(np.diag(P), np.diag(P))) + 1e-300
        assert np.max(np.abs(P_new - kf.P) / scale) < 1e-12
        assert np.array_equal(P_new[np.ix_(consider, consider)], P[np.ix_(consider, consider)]) or not (
            np.diag(P)[consider].any())
    else:
        assert status == 2 and dx is None and seed == 5


def test_update_rejects_a_singular_innovation_covariance_like_the_python():
    n = N_STATES
    P = np.zeros((n, n))
    H = np.zeros((2, n))
    H[0, 0] = H[1, 1] = 1.0
    for R, m in ((np.zeros(2), 2), (np.zeros(1), 1)):
        kf = ErrorStateFilter(P.copy())
        dx_py, rec = kf.update(0.0, "t", np.ones(m), H[:m], R)
        status, nis, s_diag, dx, P_new = _core.update(P, H[:m], R, np.ones(m), kf.consider, True, 10.0)
        assert dx_py is None and rec.reason == "singular innovation covariance"
        assert status == 1 and nis == math.inf and dx is None and s_diag == rec.innovation_var


def test_update_without_gate_accepts_an_outlier():
    rng = np.random.default_rng(9)
    P = _spd(rng, N_STATES)
    H = np.zeros((1, N_STATES))
    H[0, SL.att.start + 2] = 1.0
    z = np.array([100.0])
    kf = ErrorStateFilter(P.copy())
    dx_py, rec = kf.update(0.0, "t", z, H, np.array([1e-4]), gate=False)
    status, nis, _, dx, P_new = _core.update(P, H, np.array([1e-4]), z, kf.consider, False, 10.0)
    assert rec.accepted and status == 0 and nis == pytest.approx(rec.nis, rel=1e-12)
    assert np.allclose(dx, dx_py, rtol=1e-12, atol=0)


def test_bad_shapes_are_refused_with_a_message():
    P = np.eye(N_STATES)
    with pytest.raises(ValueError, match="H must be"):
        _core.update(P, np.zeros((2, 3)), np.ones(2), np.ones(2), np.zeros(N_STATES, bool), True, 1.0)
    with pytest.raises(ValueError, match="blk must be"):
        _core.mechanize(np.zeros((3, 7)), *([np.zeros(3)] * 5), 9.8, 0.01, True, False,
                        (1.0, 0, 0, 0), [0, 0, 0], [0, 0, 0], 0.0)


@pytest.mark.parametrize("rate_hz", [100.0, 101.26, 199.3])
def test_motion_detector_compiled_statistics_are_bit_for_bit_numpys(rate_hz):
    """MotionDetector(compiled=True) (window standardisation and short-window statistics in C, numpy's
    FFT kernels called directly) gives numpy's bits, at window lengths whose FFT size is a power of
    two and ones that are not (2 * 259 = 518 points at 101.26 Hz); pushes of uneven sizes, one longer
    than the window, exercise the append buffer's wrap."""
    from estimator.motion import MotionDetector

    rng = np.random.default_rng(5)
    n = int(200 * rate_hz)
    t = np.arange(n) / rate_hz
    ph = 2 * np.pi * 0.9 * t
    accel = np.column_stack([2.0 * np.sin(ph), np.cos(2 * ph), -9.8 + 3.0 * np.sin(2 * ph)]) + rng.normal(0, 0.3, (n, 3))
    gyro = np.column_stack([np.sin(ph), 0.5 * np.cos(ph), 0.2 * np.sin(0.5 * ph)]) + rng.normal(0, 0.05, (n, 3))
    accel[: int(5 * rate_hz)] = rng.normal([0.0, 0.0, -9.8], 0.01, (int(5 * rate_hz), 3))  # lying still first
    gyro[: int(5 * rate_hz)] = rng.normal(0.0, 0.002, (int(5 * rate_hz), 3))
    det = {c: MotionDetector(rate_hz, 9.8, compiled=c) for c in (False, True)}
    i, k, periodic = 0, 0, 0
    while i < n:
        step = 3000 if k == 40 else int(rng.integers(5, 25))
        for d in det.values():
            d.push(accel[i:i + step], gyro[i:i + step])
        i += step
        k += 1
        a, b = det[False].evaluate(), det[True].evaluate()
        assert repr(a) == repr(b), (i, a, b)  # repr: every float exactly
        assert np.array_equal(det[False].buf, det[True].buf)
        periodic += a.periodicity > 0.0
    assert periodic > 100  # the periodicity was evaluated (and compared) many times


def test_stride_lag_is_the_numpy_search():
    """MotionWorkspace.stride_lag (the channel sum, normalisation and lag search of
    MotionDetector._periodicity in C) against the numpy code: the same ac bits and the same lag, with ties
    (the first wins), plateaus and a NaN (numpy's max and argmax: the first NaN)."""
    rng = np.random.default_rng(11)
    n, lo, hi = 254, 74, 168
    ws = _core.MotionWorkspace(np.zeros((4 * n, 4)), n, 2 * n)
    for trial in range(300):
        ac_ch = rng.normal(0.0, 1.0, (4, 2 * n))
        ac_ch[:, 0] += 40.0
        if trial % 3 == 1:
            ac_ch[:, lo + 5:lo + 12] = ac_ch[:, lo + 5:lo + 6]  # a plateau
        if trial % 7 == 2:
            ac_ch[1, lo + int(rng.integers(0, hi - lo))] = np.nan
        ac_ref = ac_ch[:, :n].sum(axis=0)
        ac_ref = ac_ref / (ac_ref[0] + 1e-12)
        seg = ac_ref[lo:hi]
        best = float(seg.max())
        k_ref = int(np.argmax(seg)) + lo
        s = seg.tolist()
        for i in range(1, len(s) - 1):
            if s[i] >= s[i - 1] and s[i] >= s[i + 1] and s[i] >= 0.85 * best:
                k_ref = i + lo
                break
        ws.ac_ch[:] = ac_ch
        ac, k = ws.stride_lag(lo, hi)
        assert k == k_ref
        assert np.array_equal(ac, ac_ref, equal_nan=True)


def test_epochs_cut_mechanize_and_write_the_motion_window_as_the_python_loop():
    """Workspace.epochs (Calibrator._drain's loop on the compiled core, in C) against the Python: the
    epochs of _drain's cutting rule (bisect on the whole of t), Workspace.epoch's mechanization of each,
    and the window and counters of MotionDetector.push, bit for bit: epochs shorter than, as long as and
    longer than the window, rows the mechanization skips (repeated and backwards time stamps), a gap."""
    import bisect

    from estimator.motion import MotionDetector

    rows = _walk_rows(2, n=3000)
    cal = Calibrator(CalibratorConfig(core="compiled"))
    cal._initialize(rows[:30])
    ref_ws = copy.deepcopy(cal._ws)
    ws = cal._ws
    ref, det = (MotionDetector(100.0, 9.8, compiled=True) for _ in range(2))
    data = np.ascontiguousarray(rows[30:])
    t = data[:, 0].tolist()
    n = len(t)
    half = 0.005
    cut = np.array([t[0] + 0.1, half, 0.1])
    est = dict(bg=np.array([0.01, -0.02, 0.005]), sg=np.array([0.003, -0.002, 0.001]),
               ba=np.array([0.05, -0.04, 0.02]), sa=np.array([0.004, 0.0, -0.003]))
    state = ((1.0, 0.0, 0.0, 0.0), [0.0, 0.0, 0.0], [0.0, 0.0, 0.0], t[0] - 0.01)
    v_ref, v = (np.zeros(3), np.zeros(3)), (np.zeros(3), np.zeros(3))
    rng = np.random.default_rng(3)
    i, k, n_gaps = 0, 0, 0
    while i < n:
        cut[2] = {5: 2.56, 9: 3.0}.get(k, float(rng.uniform(0.02, 0.3)))  # 256 and 300 rows: the window's n
        end_t, epoch_s = float(cut[0]), float(cut[2])
        j = bisect.bisect_left(t, end_t - half)  # _drain's rule
        if j < n:
            j = max(j + 1 if t[j] < end_t + half else j, i + 1)
        else:
            j = n
        blk = data[i:j]
        ref.push(blk[:, 4:7], blk[:, 1:4])
        ref_ws.first = True
        q, vn, rn, last_t, mag_row, q_mag, gaps = ref_ws.epoch(blk, *est.values(), *state, *v_ref)
        epochs, gaps_c, end, mag = ws.epochs(data, i, True, 1, cut, *est.values(), *state, *v, det._store, det._end,
                                             det.n)
        ws.first = True
        det.wrote(j - i, end)
        assert epochs == [[j, len(gaps), *q, *vn, *rn, last_t]] and list(gaps_c) == list(gaps)
        assert mag == ((i + mag_row, q_mag) if mag_row >= 0 else None)
        assert np.array_equal(ws.acc, ref_ws.acc) and np.array_equal(v[0], v_ref[0]) and np.array_equal(v[1], v_ref[1])
        assert np.array_equal(det.buf, ref.buf)
        assert (det.count, det._period_age, det._new, det._end) == (ref.count, ref._period_age, ref._new, ref._end)
        state = (q, vn, rn, last_t)
        n_gaps += len(gaps)
        i = j
        cut_ref = end_t + epoch_s
        while i < n and t[i] >= cut_ref + epoch_s - half:
            cut_ref += epoch_s
        assert cut[0] == cut_ref
        k += 1
    assert n_gaps == 1 and k > 20
