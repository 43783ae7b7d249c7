"""Magnetometer hard-iron initialisation from the attitude diversity of the walk.

Phone and dev-board magnetometers carry hard-iron offsets of tens to hundreds of uT (the Tyrex Nexus 5:
~420 uT). Before the filter may use the magnetometer, a linear least-squares fit gives the offset
``h`` (b frame) from two invariants of an undisturbed field, using the down direction ``d_b`` that the
filter knows well from gravity:

- sphere: ``|m - h|^2 = B^2``                 ->  ``2 m.h + c = |m|^2`` with ``c = B^2 - |h|^2``
- dip:    ``(m - h).d_b = B_down``             ->  ``d_b.h + B_down = m.d_b``

Unknowns ``(h, c, B_down)`` enter linearly. With rotation about the vertical only (a phone held flat
while turning), only ``d.h + B_down`` is determined, not the two apart: the vertical component of ``h``
is then learnt only from the few degrees of tilt of the walk, where the errors of ``d`` (the filter's
attitude) and the field's departures from a sphere (soft iron, noise) dominate, and an unconstrained
fit lands tens of uT off (the Tyrex Texting walk: ``h_z`` 378 instead of 412 uT, ``|B|`` 23 instead of
42 uT, while claiming 3.6 uT). So when the down direction sweeps less than ``min_tilt_spread`` (rad,
RMS about its mean), ``B_down`` is not fitted but taken from a dipole model of the Earth's field at the
configured latitude (``2 B0 sin(lat)``, B0 = 30 uT) with a wide sigma, and the fit reports that sigma
and the correlation it implies (``h`` along down and ``B_down`` move together), so the filter keeps the
vertical uncertain and refines it if the walk tilts later. The sensitivity of the whole ``h`` to the
assumed ``B_down`` enters its covariance, so a fit whose horizontal part leans on the prior (a short arc)
fails the horizontal-sigma check and waits for more data. Every fit must also give a plausible Earth
field strength (``field_range_uT``). A local disturbance walked past while the pairs were collected is
an outlier of both invariants: pairs beyond 3 robust sigma (median absolute deviation, at least 2 uT)
are dropped and the fit repeated, starting from the better half of the pairs (at most eight fits). The fit is accepted only when the horizontal
part of ``h`` is determined to ~1 uT and the residuals look like an undisturbed field. Afterwards
``h`` is a filter state refined by every magnetometer update.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = ["HardIronFit", "HardIronCollector"]


def heading_offset_rad(m_cal_b_uT: np.ndarray, C_nb: np.ndarray) -> float:
    """Magnetic minus the filter's heading: the azimuth (rad, from the n frame's north, positive
    towards east) of the calibrated field ``m_cal_b_uT`` seen at attitude ``C_nb``."""
    m_n = C_nb @ m_cal_b_uT
    return math.atan2(float(m_n[1]), float(m_n[0]))


@dataclass(frozen=True)
class HardIronFit:
    hard_iron_uT: np.ndarray      # (3,) b frame
    cov_uT2: np.ndarray           # (3, 3)
    field_uT: float               # |B|
    field_down_uT: float          # B_down
    residual_rms_uT: float
    n: int
    field_down_sigma_uT: float | None = None   # None: determined by the data (the filter's default)
    cov_h_down_uT2: np.ndarray | None = None    # (3,) cross-covariance of h and B_down


class HardIronCollector:
    """Collects (raw field, down direction) pairs, decimated, and fits the hard iron."""

    def __init__(self, *, max_pairs: int = 900, min_pairs: int = 60, min_span_s: float = 8.0,
                 prior_sigma_uT: float = 300.0, max_horizontal_sigma_uT: float = 1.2,
                 max_residual_uT: float = 4.0, min_arc_spread: float = 0.25, latitude_deg: float = 45.0,
                 min_tilt_spread: float = 0.15, field_down_prior_sigma_uT: float = 15.0,
                 field_range_uT: tuple[float, float] = (22.0, 67.0), max_rounds: int = 8,
                 ransac_trials: int = 0, ransac_inlier_uT: float = 4.0, jackknife_blocks: int = 0) -> None:
        self.jackknife_blocks = jackknife_blocks
        self.max_rounds = max_rounds
        self.ransac_trials = ransac_trials
        self.ransac_inlier_uT = ransac_inlier_uT
        self.m = np.zeros((max_pairs, 3))
        self.d = np.zeros((max_pairs, 3))
        self.t = np.zeros(max_pairs)
        self.k = 0
        self.last_reason = "no field samples yet"
        self.max_pairs = max_pairs
        self.min_pairs = min_pairs
        self.min_span_s = min_span_s
        self.prior_sigma = prior_sigma_uT
        self.max_h_sigma = max_horizontal_sigma_uT
        self.max_residual = max_residual_uT
        self.min_arc_spread = min_arc_spread
        self.field_down_prior = 2.0 * 30.0 * math.sin(math.radians(latitude_deg))  # dipole, uT
        self.field_down_prior_sigma = field_down_prior_sigma_uT
        self.min_tilt_spread = min_tilt_spread
        self.field_range = field_range_uT

    def clear(self) -> None:
        self.k = 0

    def add(self, t_s: float, m_b_uT: np.ndarray, down_b: np.ndarray) -> None:
        i = self.k % self.max_pairs
        self.m[i] = m_b_uT
        self.d[i] = down_b
        self.t[i] = t_s
        self.k += 1

    def fit(self) -> HardIronFit | None:
        """The fit, or None with the reason in ``last_reason``."""
        n = min(self.k, self.max_pairs)
        if n < self.min_pairs:
            self.last_reason = f"{n} field samples of {self.min_pairs}"
            return None
        m, d, t = self.m[:n], self.d[:n], self.t[:n]
        if t.max() - t.min() < self.min_span_s:
            self.last_reason = "collecting"
            return None
        d_mean = d.mean(axis=0)
        d_mean /= np.linalg.norm(d_mean) + 1e-12
        # tilt diversity: RMS angle of the down direction about its mean
        tilt_spread = float(np.sqrt(np.mean(np.sum((d - d_mean) ** 2, axis=1))))
        fixed_down = tilt_spread < self.min_tilt_spread
        # a local disturbance passed while collecting is an outlier of the sphere and dip: fit, drop
        # the pairs whose residual is beyond 3 robust sigma (at least 2 uT), fit again
        # The first refit keeps the better half (a least-trimmed-squares start: disturbances of
        # 100-300 uT walked past on a third of the walk, as in the Tyrex Dist walks, bias a plain
        # least-squares start so far that trimming around it keeps the wrong pairs), then the
        # pairs within 3 robust sigma of the current fit, until the set stops changing
        keep = np.ones(n, dtype=bool)
        start = 0
        if self.ransac_trials > 0:
            consensus = self._consensus(m, d, fixed_down)
            if consensus is not None and consensus.sum() >= self.min_pairs:
                keep, start = consensus, 1  # the MAD rounds go on from the consensus set
        for rnd in range(start, self.max_rounds):
            sol = self._solve(m[keep], d[keep], fixed_down)
            if sol is None:
                self.last_reason = "singular fit"
                return None
            x, N, dh_dBd = sol
            res = m - x[:3]
            B = np.linalg.norm(res, axis=1)
            B_mean = float(np.median(B[keep])) if rnd == 0 else float(B[keep].mean())
            dip_res = np.einsum("ij,ij->i", res, d) - x[4]
            dev = np.maximum(np.abs(B - B_mean), np.abs(dip_res))
            if rnd == 0:
                new_keep = dev <= float(np.median(dev))
            else:
                mad = 1.4826 * float(np.median(dev[keep]))
                new_keep = dev <= max(3.0 * mad, 2.0)
            if rnd == self.max_rounds - 1 or new_keep.sum() < self.min_pairs or np.array_equal(new_keep, keep):
                break
            keep = new_keep
        B_mean = float(B[keep].mean())
        h = x[:3]
        resid = np.concatenate([B[keep] - B_mean, dip_res[keep]])
        rms = float(np.sqrt(np.mean(resid**2)))
        sigma2 = max(rms, 1.0) ** 2
        cov = sigma2 * np.linalg.inv(N)[:3, :3]
        down_sigma, cov_hd = None, None
        if fixed_down:
            # consider the prior's error: h moves with B_down (along down, d.h + B_down is what was fitted)
            s2 = self.field_down_prior_sigma**2
            cov = cov + s2 * np.outer(dh_dBd, dh_dBd)
            down_sigma, cov_hd = self.field_down_prior_sigma, s2 * dh_dBd
        Pp = np.eye(3) - np.outer(d_mean, d_mean)
        # the least-squares covariance treats the pairs as independent; the block jackknife shows
        # how much the fit leans on any one stretch of the walk (horizontal part: the vertical one
        # is the prior's or the tilt's, and a heading-only filter cannot refine it)
        cov_jk = self._jackknife_cov(m, d, t, keep, fixed_down)
        if cov_jk is not None:
            cov = cov + Pp @ cov_jk @ Pp
        h_sigma = float(np.sqrt(np.max(np.linalg.eigvalsh(Pp @ cov @ Pp))))
        lo, hi = self.field_range
        if rms > self.max_residual or h_sigma > self.max_h_sigma or not (lo <= B_mean <= hi):
            self.last_reason = (f"residual {rms:.1f} uT (max {self.max_residual:g}), horizontal sigma "
                                f"{h_sigma:.1f} uT (max {self.max_h_sigma:g}), |B| {B_mean:.0f} uT")
            return None
        # heading diversity: the field directions must cover a wide arc (>~200 deg of turning),
        # otherwise the centre of a short arc is guesswork even when the residuals are small
        u = res[keep] / B[keep, None]
        lam = np.sort(np.linalg.eigvalsh(np.cov(u.T)))[::-1]
        cos2_dip = max(0.05, 1.0 - (x[4] / B_mean) ** 2)
        if lam[1] < self.min_arc_spread * cos2_dip:
            self.last_reason = f"heading arc {lam[1]:.3f} of {self.min_arc_spread * cos2_dip:.3f}"
            return None
        self.last_reason = "ok"
        return HardIronFit(h, cov, B_mean, float(x[4]), rms, int(keep.sum()), down_sigma, cov_hd)

    def _jackknife_cov(self, m, d, t, keep, fixed_down):
        """Block jackknife over time: the pairs' residuals are correlated along the walk (soft iron
        seen at one heading, a field that varies along the path, the filter's tilt error), so
        the least-squares covariance, which treats them as independent, is several times too small
        (hard simulator: first-fit errors 1.5-8 uT horizontal against a claimed 0.3-1.2). Leaving
        out one time block at a time shows how much the fit leans on any one stretch of the walk."""
        K = self.jackknife_blocks
        idx = np.nonzero(keep)[0]
        if K < 2 or idx.size < 2 * K:
            return None
        idx = idx[np.argsort(t[idx], kind="stable")]
        hs = []
        for blk in np.array_split(np.arange(idx.size), K):
            sub = np.delete(idx, blk)
            sol = self._solve(m[sub], d[sub], fixed_down)
            if sol is None:
                return None
            hs.append(sol[0][:3])
        dh = np.array(hs) - np.mean(hs, axis=0)
        return (K - 1) / K * dh.T @ dh

    def _consensus(self, m: np.ndarray, d: np.ndarray, fixed_down: bool) -> np.ndarray | None:
        """RANSAC: fits on small random subsets (three runs of four consecutive pairs); the pairs
        within ``ransac_inlier_uT`` of the fit that most pairs agree with. A field disturbed on more than half of the pairs (walking
        past magnets for most of a minute) defeats a trimmed least-squares start, but the clean
        pairs still agree on one sphere and dip while the disturbed ones agree on none.
        Deterministic: the subsets come from a generator seeded with the number of pairs."""
        n = m.shape[0]
        blocks, length = 3, 4  # a disturbance lasts seconds: consecutive pairs are clean or not together
        if n < 4 * blocks * length:
            return None
        if self.ransac_trials <= 0:
            return None
        rng = np.random.default_rng(n)
        starts = rng.integers(0, n - length + 1, size=(self.ransac_trials, blocks))
        idx = (starts[:, :, None] + np.arange(length)[None, None, :]).reshape(self.ransac_trials, -1)
        X = self._solve_batch(m[idx], d[idx], fixed_down)  # (trials, 5): all subsets at once
        if X is None:
            return None

        # each candidate's field strength: the median over its own subset
        B_ref = np.median(np.linalg.norm(m[idx] - X[:, None, :3], axis=2), axis=1)
        # score every candidate on at most 300 of the samples, then take the winner's inliers
        sel = np.arange(0, n, max(1, n // 300))
        res = m[None, sel, :] - X[:, None, :3]
        dev = np.maximum(np.abs(np.linalg.norm(res, axis=2) - B_ref[:, None]),
                         np.abs(np.einsum("kij,ij->ki", res, d[sel]) - X[:, 4:5]))
        count = (dev <= self.ransac_inlier_uT).sum(axis=1)
        k = int(np.lexsort((np.median(dev, axis=1), -count))[0])  # most inliers, then smallest median
        res = m - X[k, :3]
        dev_k = np.maximum(np.abs(np.linalg.norm(res, axis=1) - B_ref[k]), np.abs(np.einsum("ij,ij->i", res, d) - X[k, 4]))
        return dev_k <= self.ransac_inlier_uT

    def _solve_batch(self, m: np.ndarray, d: np.ndarray, fixed_down: bool) -> np.ndarray | None:
        """``_solve`` for a stack of subsets (K, s, 3): the solutions x (K, 5), the same equations."""
        K, n, _ = m.shape
        mean = m.mean(axis=1)
        scale = 2.0 * (np.linalg.norm(m - mean[:, None, :], axis=2).mean(axis=1) + 1e-6)
        A1 = np.concatenate([2.0 * m, np.ones((K, n, 1)), np.zeros((K, n, 1))], axis=2) / scale[:, None, None]
        y1 = np.einsum("kij,kij->ki", m, m) / scale[:, None]
        A2 = np.concatenate([d, np.zeros((K, n, 1)), np.ones((K, n, 1))], axis=2)
        y2 = np.einsum("kij,kij->ki", m, d)
        reg = np.zeros((K, 3, 5))
        reg[:, :, :3] = np.eye(3) / self.prior_sigma
        A = np.concatenate([A1, A2, reg], axis=1)
        y = np.concatenate([y1, y2, mean / self.prior_sigma], axis=1)
        if fixed_down:
            y = y - A[:, :, 4] * self.field_down_prior
            A = A[:, :, :4]
        N = np.einsum("kri,krj->kij", A, A)
        b = np.einsum("kri,kr->ki", A, y)
        try:
            x = np.linalg.solve(N, b[:, :, None])[:, :, 0]
        except np.linalg.LinAlgError:
            return None
        if fixed_down:
            x = np.concatenate([x, np.full((K, 1), self.field_down_prior)], axis=1)
        return x

    def _solve(self, m: np.ndarray, d: np.ndarray, fixed_down: bool):
        """Linear least squares of the sphere and dip rows: (x = [h, c, B_down], N, dh/dB_down)."""
        n = m.shape[0]
        scale = 2.0 * float(np.mean(np.linalg.norm(m - m.mean(axis=0), axis=1)) + 1e-6)
        # rows: sphere (scaled to uT) then dip; unknowns [h(3), c, B_down]
        A1 = np.hstack([2.0 * m, np.ones((n, 1)), np.zeros((n, 1))]) / scale
        y1 = np.einsum("ij,ij->i", m, m) / scale
        A2 = np.hstack([d, np.zeros((n, 1)), np.ones((n, 1))])
        y2 = np.einsum("ij,ij->i", m, d)
        A = np.vstack([A1, A2])
        y = np.concatenate([y1, y2])
        # weak prior on h around the mean raw field (keeps the unobservable direction bounded)
        reg = np.zeros((3, 5))
        reg[:, :3] = np.eye(3) / self.prior_sigma
        A = np.vstack([A, reg])
        y = np.concatenate([y, m.mean(axis=0) / self.prior_sigma])
        try:
            if fixed_down:  # B_down from the dipole model: move its column to the right-hand side
                a4 = A[:, 4]
                y = y - a4 * self.field_down_prior
                A = A[:, :4]
            N = A.T @ A
            x = np.linalg.solve(N, A.T @ y)
        except np.linalg.LinAlgError:
            return None
        dh_dBd = None
        if fixed_down:
            dh_dBd = -np.linalg.solve(N, A.T @ a4)[:3]  # how h moves with the assumed B_down
            x = np.append(x, self.field_down_prior)
        return x, N, dh_dBd
