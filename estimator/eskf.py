"""The error-state Kalman filter core: covariance, updates with diagnostics, clones and resets.

Why not filterpy's ``KalmanFilter`` directly: the calibrator needs (1) Schmidt "consider" states (the
scale factors are carried with their uncertainty but not corrected until the biases have settled),
which needs the gain rows zeroed (done exactly, without the costlier Joseph product); (2) stochastic
cloning and heading re-anchoring, which edit P directly; (3) measurement sets of varying size per epoch. filterpy's update always forms
its own gain, imports ~1 s of scipy.stats, and silently broadcasts 1-D ``z`` (ecosystem.md). This core
implements the same update (checked against filterpy, and the consider case against the Joseph form
with the consider rows of the gain zeroed, in the tests) in ~60 lines.
"""

from __future__ import annotations

import math

import numpy as np

from . import _core
from .layout import N_STATES
from .types import UpdateRecord

__all__ = ["ErrorStateFilter", "CHI2_999"]

# chi-square 99.9 % quantiles by degrees of freedom
CHI2_999 = {1: 10.828, 2: 13.816, 3: 16.266, 4: 18.467, 5: 20.515, 6: 22.458}


class ErrorStateFilter:
    """Covariance of the error state and the measurement update. The error state itself is always
    zero between updates (closed loop): each accepted update returns ``dx`` for injection."""

    def __init__(self, P0: np.ndarray, core: str = "python") -> None:
        if P0.shape != (N_STATES, N_STATES):
            raise ValueError(f"P0 must be {N_STATES}x{N_STATES}")
        if core not in _core.CORES:
            raise ValueError(f"core must be one of {', '.join(_core.CORES)}")
        self._compiled = core == "compiled"
        self._uws = _core.UpdateWorkspace(N_STATES) if self._compiled else None
        self.P = np.array(P0, dtype=float)
        self.consider = np.zeros(N_STATES, dtype=bool)
        self._consider_key = b""
        self._consider_idx = (np.zeros(0, dtype=int), ())

    def propagate(self, Phi: np.ndarray, Qd: np.ndarray) -> None:
        P = Phi @ self.P @ Phi.T + Qd
        self.P = 0.5 * (P + P.T)

    def update(
        self,
        t_s: float,
        name: str,
        z: np.ndarray,
        H: np.ndarray,
        R: np.ndarray,
        *,
        gate: bool = True,
        reason_if_ok: str = "ok",
    ) -> tuple[np.ndarray | None, UpdateRecord]:
        """Kalman update (Schmidt for the consider states). ``z`` (m,), ``H`` (m, n), ``R`` (m, m) or (m,)
        diagonal.

        Returns (dx or None when rejected, record)."""
        z = np.asarray(z, dtype=float).reshape(-1)
        m = z.shape[0]
        R = np.asarray(R, dtype=float)
        if self._compiled:
            return self._update_compiled(t_s, name, z, H, R, gate, reason_if_ok)
        PHt = self.P @ H.T
        S = H @ PHt
        if R.ndim == 1:
            S[np.diag_indices(m)] += R
            R_diag = tuple(R.tolist())
        else:
            S += R
            R_diag = tuple(np.diag(R).tolist())
        S_diag = tuple(np.diag(S).tolist())
        try:
            if m == 1:  # the heading update: a scalar
                if not S[0, 0] > 0.0:
                    raise np.linalg.LinAlgError
                Sinv = 1.0 / S
            else:
                Sinv = np.linalg.inv(S)
        except np.linalg.LinAlgError:
            return None, UpdateRecord(t_s, name, tuple(z.tolist()), S_diag, math.inf, m, R_diag, False,
                                      "singular innovation covariance")
        Sz = Sinv @ z
        nis = float(z @ Sz)
        limit = CHI2_999.get(m, 3.0 * m + 10.0)
        if gate and not (nis <= limit):
            return None, UpdateRecord(t_s, name, tuple(z.tolist()), S_diag, nis, m, R_diag, False,
                                      f"gate: NIS {nis:.1f} > {limit:.1f}")
        K = PHt @ Sinv
        dx = PHt @ Sz
        key = self.consider.tobytes()
        if key != self._consider_key:
            self._consider_key = key
            ci = np.flatnonzero(self.consider)
            self._consider_idx = ci, np.ix_(ci, ci)
        ci, block = self._consider_idx
        if ci.size and self.P[ci, ci].any():
            # Schmidt consider states: carried with their uncertainty, never corrected (K_c = 0).
            # With the estimated states' gain optimal, the Joseph form for that gain reduces to the
            # optimal update with the consider-consider block left as it was: P_aa and P_ac get the
            # optimal correction, P_cc keeps its prior (exact; a 32x32 Joseph product costs 3x more)
            dx[ci] = 0.0
            Pcc = self.P[block]
            self.P = self.P - K @ PHt.T
            self.P[block] = Pcc
        else:
            self.P = self.P - K @ PHt.T  # optimal gain: P - K S K^T (symmetrised per epoch)
        return dx, UpdateRecord(t_s, name, tuple(z.tolist()), S_diag, nis, m, R_diag, True, reason_if_ok)

    def _update_compiled(self, t_s, name, z, H, R, gate, reason_if_ok):
        """``update`` in C (estimator/_core.py): the same gain, gate and consider handling."""
        m = z.shape[0]
        R_diag = tuple((R if R.ndim == 1 else np.diag(R)).tolist())
        limit = CHI2_999.get(m, 3.0 * m + 10.0)
        status, nis, S_diag, dx, P = self._uws.update(self.P, H, R, z, self.consider, gate, limit)
        zt = tuple(z.tolist())
        if status == 1:
            return None, UpdateRecord(t_s, name, zt, S_diag, math.inf, m, R_diag, False,
                                      "singular innovation covariance")
        if status == 2:
            return None, UpdateRecord(t_s, name, zt, S_diag, nis, m, R_diag, False,
                                      f"gate: NIS {nis:.1f} > {limit:.1f}")
        self.P = P
        return dx, UpdateRecord(t_s, name, zt, S_diag, nis, m, R_diag, True, reason_if_ok)

    # --- structural edits -------------------------------------------------------------------
    def clone(self, dst: slice, src: slice) -> None:
        """Stochastic cloning: the error of ``dst`` becomes equal to the error of ``src``."""
        P = self.P
        P[dst, :] = P[src, :]
        P[:, dst] = P[:, src]
        P[dst, dst] = P[src, src]

    def reset_block(self, sl: slice, cov: np.ndarray) -> None:
        """Forget a block: zero its cross-covariances and give it covariance ``cov``."""
        self.P[sl, :] = 0.0
        self.P[:, sl] = 0.0
        self.P[sl, sl] = cov

    def transform(self, T: np.ndarray) -> None:
        """P <- T P T^T (e.g. rotating the navigation frame)."""
        P = T @ self.P @ T.T
        self.P = 0.5 * (P + P.T)

    def sigma(self, sl: slice) -> np.ndarray:
        return np.sqrt(np.maximum(self.P.diagonal()[sl], 0.0))  # diagonal(): np.diag's values, no copy
