"""Automatic motion detection from windowed gyro/accelerometer statistics and step periodicity.

States: ``static`` (lying still), ``quasi_static`` (hand-held still: tremor only), ``walking``
(periodic steps), ``high_dynamics`` (anything else: handling, fast turns, transitions). The detector
also measures the stride period (one full gait cycle, two steps) by autocorrelation, which times the
stride-displacement constraint, and the motion statistics from which the calibrator adapts R.
Pure and deterministic: it sees only the samples it is given.
"""

from __future__ import annotations

from dataclasses import dataclass

import math

import numpy as np

from . import _core

try:  # numpy's FFT kernels (the ufuncs behind np.fft.rfft / irfft), for the compiled path
    from numpy.fft import _pocketfft_umath as _pfu
except ImportError:  # pragma: no cover - another numpy layout: np.fft then
    _pfu = None

__all__ = ["MotionDetector", "MotionStats"]


@dataclass(frozen=True, slots=True)
class MotionStats:
    state: str
    gyro_std_rad_s: float      # norm of per-axis std over the short window
    accel_std_m_s2: float      # std of |f| over the short window
    accel_dev_m_s2: float      # | mean |f| - g | over the short window
    stride_period_s: float     # 0 when not periodic
    periodicity: float         # autocorrelation peak (0..1) at the stride lag


class MotionDetector:
    """Feed epochs of samples with ``push``; ask ``evaluate`` for the current state.

    Parameters are in SI units; thresholds are for the short window (0.5 s) statistics.
    """

    def __init__(
        self,
        rate_hz: float,
        gravity_m_s2: float,
        *,
        window_s: float = 2.56,
        short_s: float = 0.5,
        static_gyro_rad_s: float = 0.012,
        static_accel_m_s2: float = 0.06,
        quasi_gyro_rad_s: float = 0.10,
        quasi_accel_m_s2: float = 0.6,
        walk_periodicity: float = 0.35,
        walk_accel_m_s2: float = 0.5,
        min_static_s: float = 1.0,
        compiled: bool = False,
    ) -> None:
        self.rate_hz = rate_hz
        self.g = gravity_m_s2
        self.n = max(32, int(round(window_s * rate_hz)))
        self.n_short = max(8, int(round(short_s * rate_hz)))
        # the autocorrelation's FFT length: at least 2n - 1 (no wrap-around), a power of two (2n itself
        # is 8 x 127 at 100 Hz and 4 x 5 x 101 at 200 Hz: 3-4x slower)
        self._nfft = 1 << (2 * self.n - 1).bit_length()
        # the window (|f|, gx, gy, gz; the newest row last) is the view _store[_end - n:_end] of a
        # longer buffer that new rows are appended to: no shift of the whole window every epoch, the
        # last n rows are moved to the front only when the buffer is full (the same values)
        self._store = np.zeros((self.n + max(4 * self.n, 1024), 4))
        self._end = self.n
        self._ws = _core.MotionWorkspace(self._store, self.n, self._nfft) if compiled else None
        self._inv_nfft = np.reciprocal(float(self._nfft))  # irfft's 1 / L (np.fft's normalisation)
        self.count = 0
        self.th = (static_gyro_rad_s, static_accel_m_s2, quasi_gyro_rad_s, quasi_accel_m_s2)
        self.walk_periodicity = walk_periodicity
        self.walk_accel = walk_accel_m_s2
        self.min_static_n = int(min_static_s * rate_hz)
        self._still_n = 0
        self._state = "high_dynamics"
        self._stride = 0.0
        self._period_q = 0.0
        self._period_age = 0
        self._new = 0

    def push(self, accel_m_s2: np.ndarray, gyro_rad_s: np.ndarray) -> None:
        k = accel_m_s2.shape[0]
        if k == 0:
            return
        rows = self.reserve(k)
        k = rows.shape[0]
        accel_m_s2, gyro_rad_s = accel_m_s2[-k:], gyro_rad_s[-k:]
        np.sqrt(np.einsum("ij,ij->i", accel_m_s2, accel_m_s2), out=rows[:, 0])
        rows[:, 1:] = gyro_rad_s

    def reserve(self, k: int) -> np.ndarray:
        """``push``'s bookkeeping for k > 0 new rows; returns the window rows to write (a view), for the
        newest min(k, n) of them: |f|, then the three rates (the compiled calibrator takes these steps in C
        and reports them with ``wrote``)."""
        self.count += k
        self._period_age += k
        self._new += k
        st, n, end = self._store, self.n, self._end
        if k >= n:  # only the newest n rows stay: they are the whole window
            k, end = n, 0
        elif end + k > st.shape[0]:
            st[:n] = st[end - n:end]
            end = n
        self._end = end + k
        return st[end:end + k]

    def wrote(self, k: int, end: int) -> None:
        """The counters of ``reserve`` for k new rows that the compiled calibrator wrote into the store in
        C with reserve's steps (``_core.Workspace.epochs``), ``end`` the store's new end."""
        self.count += k
        self._period_age += k
        self._new += k
        self._end = end

    @property
    def buf(self) -> np.ndarray:
        """The long window, oldest row first (a view)."""
        return self._store[self._end - self.n:self._end]

    def _periodicity(self) -> tuple[float, float]:
        """Stride period (s) and autocorrelation peak from the long window."""
        n = self.n
        # the stride (two steps) is the device's period; natural strides last 0.8-1.45 s
        lo, hi = int(0.75 * self.rate_hz), min(n - 2, int(1.7 * self.rate_hz))
        if hi <= lo + 2:
            return 0.0, 0.0
        ws = self._ws
        if ws is not None and _pfu is not None:
            # the same operations (standardisation in C in numpy's order, numpy's own FFT kernels on the
            # contiguous transposed window, without np.fft's per-call checks, the lag search in C), the
            # same bits, in the workspace's buffers
            spec = _pfu.rfft_n_even(ws.standardize(self._end), 1, out=ws.spec)  # L points: even
            ac_ch = _pfu.irfft((spec * spec.conj()).real, self._inv_nfft, out=ws.ac_ch)
            ac_f = ac_ch[0, :n]  # |f| alone
            ac, k = ws.stride_lag(lo, hi)
        else:
            x = self.buf - self.buf.mean(axis=0)
            # normalise each channel so gyro and accel contribute alike
            x = x / (x.std(axis=0) + 1e-9)
            spec = np.fft.rfft(x, n=self._nfft, axis=0)
            ac_ch = np.fft.irfft((spec * spec.conj()).real, axis=0)[:n]
            ac_f = ac_ch[:, 0]
            ac = ac_ch.sum(axis=1)
            ac = ac / (ac[0] + 1e-12)  # biased estimate: favours the shortest lag of equal peaks
            seg = ac[lo:hi]
            best = float(seg.max())
            # the first local maximum close to the best one (a stride, not three steps)
            k = int(np.argmax(seg)) + lo
            seg = seg.tolist()  # the same comparisons on Python floats: faster than numpy scalars
            for i in range(1, len(seg) - 1):
                if seg[i] >= seg[i - 1] and seg[i] >= seg[i + 1] and seg[i] >= 0.85 * best:
                    k = i + lo
                    break
        # the periodicity at that lag: of all channels together, or of |f| alone, whichever is
        # higher. Every step jolts |f|, so |f| repeats at the stride whatever the hand does; the
        # rates of a phone held in front of a slow walker (texting, phoning) follow the hand and
        # diluted the mean to 0.1-0.3 (Tyrex: "walking" on 8-28 % of such walks, 45-97 % with |f|)
        peak = max(float(ac[k]), float(ac_f[k] / (ac_f[0] + 1e-12))) * n / (n - k)
        # parabolic refinement of the lag
        if 0 < k < n - 1:
            a, b, c = ac[k - 1], ac[k], ac[k + 1]
            den = a - 2 * b + c
            frac = 0.5 * (a - c) / den if den != 0 else 0.0
        else:
            frac = 0.0
        return (k + frac) / self.rate_hz, peak

    def evaluate(self) -> MotionStats:
        ns = min(self.n_short, max(2, self.count))
        if self._ws is not None:  # the same sums in C, in numpy's order
            s = self._ws.short_stats(self._end, ns)
            mean0, var = s[0], s[4:]
        else:
            short = self._store[self._end - ns:self._end]
            mean = short.sum(axis=0) / ns
            var = np.einsum("ij,ij->j", short, short) / ns - mean * mean
            var = np.maximum(var, 0.0).tolist()
            mean0 = float(mean[0])
        gyro_std = math.sqrt(var[1] + var[2] + var[3])
        acc_std = math.sqrt(var[0])
        acc_dev = abs(mean0 - self.g)
        if self.count >= self.n and self._period_age >= self.rate_hz * 0.55:
            self._stride, self._period_q = self._periodicity()
            self._period_age = 0
        elif self.count < self.n:
            self._stride, self._period_q = 0.0, 0.0
        s_g, s_a, q_g, q_a = self.th
        still = gyro_std < s_g and acc_std < s_a
        self._still_n = self._still_n + self._new if still else 0
        self._new = 0
        if still and self._still_n >= self.min_static_n:
            state = "static"
        elif gyro_std < q_g and acc_std < q_a:
            state = "quasi_static"
        elif (self._period_q >= self.walk_periodicity and acc_std >= self.walk_accel) or (
            self._state == "walking" and self._period_q >= 0.6 * self.walk_periodicity
            and acc_std >= 0.5 * self.walk_accel
        ):
            state = "walking"  # with hysteresis: a turn or a stumble does not end the walk
        else:
            state = "high_dynamics"
        self._state = state
        stride = self._stride if self._period_q >= self.walk_periodicity else 0.0
        return MotionStats(state, gyro_std, acc_std, acc_dev, stride, self._period_q)
