"""Sample times for FIFO batches read by polling: back-dated from the read time.

The chips here have no usable device clock on the I2C data path, so a batch of ``n`` samples read at
host time ``t_read`` is stamped the way Linux ``inv_mpu6050`` / ``inv_sensors_timestamp`` does it: the last
sample is placed within the last period before the read time and the others are spaced backwards by
the sample period. The
period starts at the configured ODR's and is replaced by a measured estimate (read-time span divided by
the samples counted over it) only when that estimate lies within ``jitter`` (4 %, Linux
``INV_MPU6050_TS_PERIOD_JITTER``) of the nominal period, so a chip whose oscillator is a few percent off
is followed, but bursty reads never distort the spacing. A batch continues the previous one unless its
newest sample would fall outside (t_read - period, t_read]; then it is pulled back by at most
``jitter`` of a period per sample, which keeps the spacing inside ``period * (1 +/- jitter)`` and
``t_s`` strictly increasing.

Pure computation: the caller passes read times (from its clock) in, nothing here reads a clock.
"""

from __future__ import annotations

import numpy as np

__all__ = ["FifoTimestamper"]


class FifoTimestamper:
    """Back-dates FIFO batches.

    Parameters
    ----------
    nominal_period_s : 1 / configured ODR, s.
    jitter : accepted relative deviation of the measured period and per-sample correction bound.
    """

    def __init__(self, nominal_period_s: float, jitter: float = 0.04) -> None:
        if not nominal_period_s > 0:
            raise ValueError(f"period must be positive, got {nominal_period_s}")
        self.nominal_period_s = nominal_period_s
        self.jitter = jitter
        self.period_s = nominal_period_s
        self.t_last_s: float | None = None
        self._anchor: tuple[float, int] | None = None  # (read time, samples counted since)
        self._count = 0

    def restart(self) -> None:
        """The FIFO was reset: the next batch is anchored at its read time again (keeps t_last)."""
        self._anchor = None

    def stamp(self, t_read_s: float, n: int) -> tuple[np.ndarray, int]:
        """Times of ``n`` samples read at ``t_read_s``, and the number of samples the gap before the
        first one implies were lost (0 when the batch continues the previous one)."""
        if n <= 0:
            return np.zeros(0), 0
        p = self.period_s
        lo = 1.0 - self.jitter
        if self._anchor is None or self.t_last_s is None:
            t_end = t_read_s - 0.5 * p  # middle of the window the newest sample lies in
            if self.t_last_s is not None:
                t_end = max(t_end, self.t_last_s + (n - 1 + lo) * p)
            ts = t_end - p * np.arange(n - 1, -1, -1, dtype=float)
            gap = 0 if self.t_last_s is None else max(0, int(round((ts[0] - self.t_last_s) / p)) - 1)
            self._anchor, self._count = (t_read_s, 0), 0
        else:
            t0_read, counted = self._anchor
            counted += n
            if counted >= 100:  # quantisation error of the estimate <= 1 %
                est = (t_read_s - t0_read) / counted
                if abs(est - self.nominal_period_s) <= self.jitter * self.nominal_period_s:
                    self.period_s = p = est
            self._anchor = (t0_read, counted)
            # the newest sample is at most one period old when read: t_read - p < t_end <= t_read.
            # Inside that window the prediction stands (smooth spacing); outside it is pulled back
            # in, by at most jitter * p per sample.
            t_pred = self.t_last_s + n * p
            if t_pred > t_read_s:
                delta = t_read_s - t_pred
            elif t_pred < t_read_s - p:
                delta = t_read_s - p - t_pred
            else:
                delta = 0.0
            limit = self.jitter * p * n
            delta = min(max(delta, -limit), limit)
            step = p + delta / n
            nom = self.nominal_period_s
            step = min(max(step, nom * lo), nom * (1.0 + self.jitter))
            ts = self.t_last_s + step * np.arange(1, n + 1, dtype=float)
            gap = 0
        self.t_last_s = float(ts[-1])
        return ts, gap
