"""Evaluation of the vertical axis against the magnetometer over a long baseline.

The bias along the body's down axis is the one a walk observes worst: before a heading reference
is trusted it is learnt from small changes of pose, and whatever the model leaves out then passes
for information (the hard simulator's backpack seed 18: 3.2 deg/s off at a sigma of 0.2 deg/s).
Once the magnetometer is in use, it should say so, but where most readings near the path are
disturbed the filter has widened its R so far that the updates barely move the bias.

This check does not rely on the filter's R. It compares two headings over the last ``window_s``:

- the magnetometer's, as the filter's heading plus the heading error each reading shows
  (``psi_obs``, true - estimate) and the heading corrections the updates have made since (``C``);
- the gyro's, integrated with today's bias estimate ``b``: the filter's heading minus
  ``integral (b(t) - b) . d(t) dt`` (``B - b . D`` from the running integrals ``B`` of ``b(t) . d(t)``
  and ``D`` of ``d(t)``).

If ``b`` is right, their difference stays put apart from disturbances walked past (bounded, brief);
if it is off by ``e`` along the down axis, they turn apart at ``e``. The slope comes from a robust
(Theil-Sen) fit over pairs at least a quarter window apart, its sigma from the residuals' spread
with one independent value per ``corr_s`` (disturbances last seconds). Pure and deterministic.
"""

from __future__ import annotations

import collections
import math

import numpy as np

__all__ = ["HeadingCheck"]


class HeadingCheck:
    """The long-baseline heading check; ``evaluate`` gives (bias error along down, its sigma) in rad/s."""

    def __init__(self, window_s: float, *, every_s: float = 3.0, corr_s: float = 10.0, min_points: int = 30,
                 max_points: int = 60) -> None:
        self.window_s = window_s
        self.every_s = every_s
        self.corr_s = corr_s
        self.min_points = min_points
        self.max_points = max_points
        self.reset()

    def reset(self) -> None:
        """Forget everything (a new heading reference)."""
        self._log: collections.deque = collections.deque()  # (t, psi_obs + C, B, D0, D1, D2)
        self._C = 0.0
        self._B = 0.0
        self._D = [0.0, 0.0, 0.0]
        self._next_t: float | None = None
        self._result: tuple[float, float] | None = None
        self._b_eval = np.zeros(3)   # the bias the result was computed for
        self._d_mean = np.zeros(3)   # the window's mean down direction (b frame)
        self.fresh = False  # the last ``evaluate`` computed a new result (not a repeat)

    def advance(self, dt_s: float, bias_rad_s, down_b) -> None:
        """One filter epoch of propagation: the integrals of ``b . d`` and ``d``."""
        b0, b1, b2 = bias_rad_s
        d0, d1, d2 = down_b
        self._B += dt_s * (b0 * d0 + b1 * d1 + b2 * d2)
        D = self._D
        self._D = [D[0] + dt_s * d0, D[1] + dt_s * d1, D[2] + dt_s * d2]

    def correct(self, dpsi_down_rad: float) -> None:
        """A heading correction injected by an update (psi about down, rad)."""
        self._C += dpsi_down_rad

    def observe(self, t_s: float, psi_obs_rad: float) -> None:
        """A magnetometer reading's heading error of the filter (true - estimate, rad)."""
        if self.window_s <= 0.0:
            return
        D = self._D
        self._log.append((t_s, psi_obs_rad + self._C, self._B, D[0], D[1], D[2]))
        while self._log[0][0] < t_s - self.window_s:
            self._log.popleft()

    def evaluate(self, t_s: float, bias_rad_s: np.ndarray) -> tuple[float, float] | None:
        """(error of ``bias_rad_s`` along down: true - estimate, its sigma), rad/s; None while the
        window holds too little. The fit is made every ``every_s``; in between, the error is carried
        to the bias of now (the slope is linear in the bias: d slope / d b = the window's mean down)."""
        if self.window_s <= 0.0:
            return None
        self.fresh = False
        if self._next_t is not None and t_s < self._next_t:
            if self._result is None:
                return None
            err, sig = self._result
            return err - float(self._d_mean @ (np.asarray(bias_rad_s, float) - self._b_eval)), sig
        self.fresh = True
        self._next_t = t_s + self.every_s
        self._result = None
        log = self._log
        if len(log) < self.min_points or log[-1][0] - log[0][0] < 0.75 * self.window_s:
            return None
        a = np.array(log)
        a = a[:: max(1, len(a) // self.max_points)]
        t = a[:, 0]
        r = a[:, 1] + a[:, 3:6] @ np.asarray(bias_rad_s, float) - a[:, 2]  # magnetometer - gyro heading
        i, j = np.triu_indices(len(t), 1)
        dt = t[j] - t[i]
        far = dt > 0.25 * self.window_s
        slope = float(np.median((r[j] - r[i])[far] / dt[far]))
        res = r - slope * t
        res = res - np.median(res)
        spread = 1.4826 * float(np.median(np.abs(res)))
        span = float(t[-1] - t[0])
        n_eff = max(2.0, span / self.corr_s)
        self._result = (-slope, spread * math.sqrt(12.0 / n_eff) / span)
        self._b_eval = np.array(bias_rad_s, float)
        self._d_mean = (a[-1, 3:6] - a[0, 3:6]) / max(float(t[-1] - t[0]), 1e-9)
        return self._result
