"""The constraints, one small piece each, all with one signature (the way PX4's EKF2 keeps one file
per aiding source).

Every filter epoch the calibrator builds an ``EpochView`` (time, motion statistics, attitude, the
last output epoch's samples, the constraint window) and asks each constraint in turn:

- ``observe(cal, ep) -> Observation | None``: build z, H and R (or ``None``: not applicable now;
  or an ``Observation`` with ``reject`` set: evaluated and refused, recorded with the reason);
- the calibrator applies it (gate, update, record, inject) and calls
  ``after(cal, ep, accepted)``, where a constraint restarts its window or keeps its own statistics.

A constraint reads the calibrator's estimates (``cal.r_n``, ``cal.v_n``, ``cal.bg``, ``cal.kf`` ...)
and never writes them: the only way into the state is the filter update. Error convention and state
names: ``layout.py``. Pure: numpy and math only.
"""

from __future__ import annotations

import collections
import math
from dataclasses import dataclass

import numpy as np

from .earth import DEG
from .layout import N_STATES, SL
from .motion import MotionStats
from .rotation import quat_to_dcm, skew

__all__ = ["EpochView", "Observation", "Constraint", "default_constraints"]

I3 = np.eye(3)
STILL = ("static", "quasi_static")


@dataclass(frozen=True, slots=True)
class EpochView:
    """What every constraint sees in one filter epoch."""

    t_s: float
    motion: MotionStats
    C_nb: np.ndarray            # attitude at the epoch's end (body -> NED)
    samples: np.ndarray         # the last output epoch's rows: t, gyro (3), accel (3), mag (3)
    window_kind: str            # "stride", "anchor" or "free" (chosen from the motion state)
    window_elapsed_s: float     # time since the current constraint window started
    mag_sample: np.ndarray | None   # newest raw magnetometer reading (uT), if one arrived
    q_at_mag: tuple | None      # attitude when it arrived


@dataclass(frozen=True, slots=True)
class Observation:
    """z = H dx + v, v ~ N(0, R); R is the diagonal (m,) or a full (m, m) matrix."""

    z: np.ndarray
    H: np.ndarray
    R: np.ndarray
    gate: bool = True
    reason: str = "ok"
    reject: str | None = None   # set: not applied, recorded as rejected with this reason
    nis: float = math.nan       # for a rejected observation whose NIS was already formed
    innovation_var: tuple = ()


class Constraint:
    """Base: a named aiding source."""

    name = ""

    def observe(self, cal, ep: EpochView) -> Observation | None:  # pragma: no cover - interface
        raise NotImplementedError

    def after(self, cal, ep: EpochView, accepted: bool) -> None:
        """Called after the update (accepted or not); the default does nothing."""


def _displacement(cal, elapsed: float):
    """z, H for r(t) - r_clone - v_walk * elapsed = 0."""
    H = np.zeros((3, N_STATES))
    H[:, SL.pos] = I3
    H[:, SL.r_clone] = -I3
    H[:, SL.v_walk] = -elapsed * I3
    z = -(np.array(cal.r_n) - cal.r_clone - cal.v_walk * elapsed)
    return z, H


class StrideDisplacement(Constraint):
    """Level 1 while walking (beyond the paper): the displacement over one gait cycle equals the
    walking velocity times the stride period, so the within-stride swing of velocity and position
    cancels (a per-epoch v = v_walk would repeat that swing every stride and read it as heading
    and bias information)."""

    name = "stride"

    def observe(self, cal, ep):
        cfg = cal.cfg
        ms = ep.motion
        if ep.window_kind != "stride" or not cfg.use_stride or ms.stride_period_s <= 0:
            return None
        elapsed = ep.window_elapsed_s
        if elapsed < ms.stride_period_s - 0.5 * cal.nominal_dt:
            return None
        z, H = _displacement(cal, elapsed)
        sig = cfg.stride_sigma_m + cfg.stride_periodicity_gain_m * (1.0 - ms.periodicity) + 0.02 * elapsed
        return Observation(z, H, np.full(3, sig**2))

    def after(self, cal, ep, accepted):
        cal.start_window("stride", ep.t_s)


class FreeDisplacement(Constraint):
    """Level 1 in high dynamics (handling, irregular gait, turns): the displacement over a short
    window follows the walking velocity, with a wider sigma that grows with the window."""

    name = "pseudo_position"

    def observe(self, cal, ep):
        cfg = cal.cfg
        if ep.window_kind != "free" or ep.window_elapsed_s < cfg.free_window_s:
            return None
        z, H = _displacement(cal, ep.window_elapsed_s)
        sig = cfg.free_sigma_m + cfg.free_sigma_rate_m_s * ep.window_elapsed_s
        return Observation(z, H, np.full(3, sig**2))

    def after(self, cal, ep, accepted):
        cal.start_window("free", ep.t_s)


class AnchorPosition(Constraint):
    """Level 1 when still (the paper's pseudo-position): r = the anchor, re-anchored every 10 s."""

    name = "pseudo_position"

    def observe(self, cal, ep):
        if ep.window_kind != "anchor":
            return None
        z, H = _displacement(cal, 0.0)  # v_walk is held at zero while still
        ms = ep.motion
        sig = 0.005 if ms.state == "static" else 0.01 + 0.05 * ms.accel_std_m_s2
        return Observation(z, H, np.full(3, sig**2))

    def after(self, cal, ep, accepted):
        if ep.window_elapsed_s > 10.0:
            cal.start_window("anchor", ep.t_s)


class PseudoVelocity(Constraint):
    """Level 1 (the paper's pseudo-velocity): v = 0 when still; v = v_walk while moving only where
    ``walk_pseudo_velocity`` asks for it, with R from the velocity spread of the last window."""

    name = "pseudo_velocity"

    def observe(self, cal, ep):
        cfg = cal.cfg
        ms = ep.motion
        H = np.zeros((3, N_STATES))
        H[:, SL.vel] = I3
        if ms.state in STILL:
            z = -np.array(cal.v_n)
            sig = 0.01 if ms.state == "static" else 0.02 + 0.1 * ms.accel_std_m_s2
        elif cfg.walk_pseudo_velocity:
            H[:, SL.v_walk] = -I3
            z = -(np.array(cal.v_n) - cal.v_walk)
            sig = 0.1 + cfg.pseudo_velocity_gain * cal.window_velocity_std_m_s
        else:
            return None
        return Observation(z, H, np.full(3, sig**2))


class WalkLevel(Constraint):
    """The walking velocity is zero when still (its vertical is held at zero by its covariance)."""

    name = "walk_level"

    def observe(self, cal, ep):
        if ep.motion.state not in STILL:
            return None
        H = np.zeros((3, N_STATES))
        H[:, SL.v_walk] = I3
        return Observation(-cal.v_walk, H, np.full(3, 0.02**2), gate=False)


class ZeroRate(Constraint):
    """Lying still (beyond the paper): the gyro measures its bias plus the earth rate."""

    name = "zero_rate"

    def observe(self, cal, ep):
        cfg = cal.cfg
        if ep.motion.state != "static" or not cfg.use_zero_rate:
            return None
        w = ep.samples[:, 1:4]
        w_meas = w.mean(axis=0)
        w_true_b = ep.C_nb.T @ cal.w_ie_n
        w_pred = w_true_b * (1.0 + cal.sg) + cal.bg
        H = np.zeros((3, N_STATES))
        H[:, SL.gyro_bias] = I3
        H[:, SL.gyro_scale] = np.diag(w_true_b)
        # white noise of the mean over this output epoch's samples (not the longer filter epoch)
        noise = (cfg.gyro_arw_dps_sqrt_hz * DEG) ** 2 / max(w.shape[0] * cal.nominal_dt, 1e-3)
        # a hand-held "still" device is not still: tremor and sway are correlated over the output
        # epoch (0.1 s), so their spread does not average down with the number of samples; the
        # per-axis spread of the raw rates enters R undivided (an upper bound)
        R = noise + w.var(axis=0) + (0.003 * DEG) ** 2
        return Observation(w_meas - w_pred, H, R)


def _accel_applies(cfg, state: str) -> bool:
    return state in STILL or (cfg.accel_when_walking and state == "walking") or (
        cfg.accel_when_dynamic and state == "high_dynamics")


def _accel_sigma_m_s2(cfg, ms: MotionStats) -> float:
    """R adapted to the linear acceleration measured (paper, level 2)."""
    return 0.05 + 0.3 * ms.accel_dev_m_s2 + cfg.accel_sigma_gain * ms.accel_std_m_s2


class AccelTight(Constraint):
    """Level 2, tightly coupled: the specific force predicts gravity in the body frame."""

    name = "accel_tight"

    def observe(self, cal, ep):
        cfg = cal.cfg
        if cfg.accel_coupling != "tight" or not _accel_applies(cfg, ep.motion.state):
            return None
        f_b = ep.samples[-1, 4:7]
        sig = _accel_sigma_m_s2(cfg, ep.motion)
        g_n = np.array([0.0, 0.0, cal.g])
        Cbn = ep.C_nb.T
        f_nom = -Cbn @ g_n
        f_pred = f_nom * (1.0 + cal.sa) + cal.ba
        H = np.zeros((3, N_STATES))
        H[:, SL.att] = -Cbn @ skew((0.0, 0.0, cal.g)) * (1.0 + cal.sa)[:, None]  # skew(g_n), from floats
        H[:, SL.accel_bias] = I3
        H[:, SL.accel_scale] = np.diag(f_nom)
        return Observation(f_b - f_pred, H, np.full(3, sig**2))


class AccelLoose(Constraint):
    """Level 2, loosely coupled: roll and pitch from the accelerometer as a 2-D tilt."""

    name = "accel_loose"

    def observe(self, cal, ep):
        cfg = cal.cfg
        if cfg.accel_coupling != "loose" or not _accel_applies(cfg, ep.motion.state):
            return None
        f_b = ep.samples[-1, 4:7]
        sig = _accel_sigma_m_s2(cfg, ep.motion)
        f_c = (f_b - cal.ba) / (1.0 + cal.sa)
        u = ep.C_nb @ (-f_c / np.linalg.norm(f_c))
        H = np.zeros((2, N_STATES))
        H[0, SL.att.start + 1] = -1.0
        H[1, SL.att.start + 0] = 1.0
        return Observation(u[:2], H, np.full(2, (sig / cal.g) ** 2))


class Magnetometer(Constraint):
    """Level 2: heading (or the whole field vector) from the magnetometer, with the hard iron
    learnt online and the heading reference taken once readings agree on it; evaluated before use: a disturbed field (norm, dip, a heading innovation that
    stays one-signed) is refused; where many readings are refused, the accepted ones get a wider R
    (they are the edges of the same disturbances); a field model that the data keep refusing is
    dropped and learnt again."""

    name = "mag"

    def __init__(self) -> None:
        self.ok_ema = 1.0
        self.nu_ema = 0.0
        self.persist_t0: float | None = None
        self.dist_ema = 0.0   # share of readings refused as disturbed (EMA)
        self.pending = None   # a hard-iron fit waiting for its heading offset to settle
        self.pending_t0 = 0.0
        self.recent: collections.deque = collections.deque()  # (t_s, m_b, C_nb) before the model is used

    def reset(self) -> None:
        self.ok_ema, self.nu_ema, self.persist_t0 = 1.0, 0.0, None
        self.dist_ema = 0.0

    def observe(self, cal, ep):
        cfg = cal.cfg
        if not cfg.use_mag or ep.mag_sample is None:
            return None
        C_at = quat_to_dcm(ep.q_at_mag)
        if not cal.mag_ready:
            cal.mag_collector.add(ep.t_s, ep.mag_sample, C_at[2, :])
            q = self.recent
            q.append((ep.t_s, ep.mag_sample, C_at))
            while q[0][0] < ep.t_s - cfg.mag_settle_span_s - 1.0:
                q.popleft()
            # output epochs that are multiples of 10 and filter epochs coincide every 3 s
            if self.pending is None and cal.epoch_counter % 10 == 0:
                fit = cal.mag_collector.fit()
                if fit is not None and cfg.mag_settle_span_s <= 0:  # the reading's own heading
                    cal.init_mag(fit, ep.mag_sample, C_at)
                    self.reset()
                elif fit is not None:
                    self.pending, self.pending_t0 = fit, ep.t_s
            if self.pending is not None:
                yaw_off = self._settle(cfg, ep.t_s)
                if yaw_off is not None:
                    cal.init_mag(self.pending, ep.mag_sample, C_at, yaw_off)
                    self.pending = None
                    self.recent.clear()
                    self.reset()
                elif ep.t_s - self.pending_t0 > cfg.mag_settle_timeout_s:
                    self.pending = None  # fit again from the samples collected since
            return None
        return self._observe_field(cal, ep.mag_sample, C_at, ep.t_s)

    def _settle(self, cfg, t_s: float) -> float | None:
        """The heading offset of the pending fit once the readings of the last mag_settle_span_s
        (``self.recent``) agree on it (the circular mean of those that fit the field), else None.
        A reading fits when its norm, the down component and the horizontal component (what the
        heading is read from) are within mag_settle_max_dev of the fit's field; at least 3 must,
        and at least mag_settle_min_share of the span's readings."""
        fit = self.pending
        ref = fit.field_uT
        tol = cfg.mag_settle_max_dev * ref
        h_ref = math.sqrt(max(ref * ref - fit.field_down_uT ** 2, 0.0))
        yaw, t_first, n_all = [], t_s, 0
        for t, m_b, C_nb in self.recent:
            if t < t_s - cfg.mag_settle_span_s:
                continue
            n_all += 1
            mc = m_b - fit.hard_iron_uT
            m_n = C_nb @ mc
            norm = math.sqrt(mc.dot(mc))
            h = math.hypot(float(m_n[0]), float(m_n[1]))
            if abs(norm - ref) > tol or abs(float(m_n[2]) - fit.field_down_uT) > tol or abs(h - h_ref) > tol:
                continue  # disturbed
            yaw.append(math.atan2(float(m_n[1]), float(m_n[0])))
            t_first = min(t_first, t)
        if len(yaw) < 3 or len(yaw) < cfg.mag_settle_min_share * n_all or t_s - t_first < 0.7 * cfg.mag_settle_span_s:
            return None
        yaw = np.array(yaw)
        mean = math.atan2(float(np.sin(yaw).sum()), float(np.cos(yaw).sum()))
        spread = np.abs((yaw - mean + math.pi) % (2 * math.pi) - math.pi).max()
        return mean if spread <= cfg.mag_settle_max_spread_deg * DEG else None

    def _observe_field(self, cal, m_b, C_nb, t_s):
        cfg = cal.cfg
        B_N, B_D = cal.field_nd.tolist()  # plain floats: arithmetic on numpy scalars costs ~10x
        m_n = np.array([B_N, 0.0, B_D])
        z = m_b - (C_nb.T @ m_n + cal.hard_iron)
        # disturbance: norm and dip of the calibrated field against the learnt reference
        mc = m_b - cal.hard_iron
        norm = math.sqrt(mc.dot(mc))  # np.linalg.norm's own sqrt(x.dot(x)), without its checks
        ref = math.sqrt(m_n.dot(m_n))
        dip = float(C_nb[2, :] @ mc) / max(norm, 1e-6)
        d_norm = abs(norm - ref)
        d_dip = abs(dip - cal.field_nd[1] / max(ref, 1e-6)) * ref  # a numpy scalar: so are sig and S (records)
        sig = (cfg.mag_sigma_uT + cfg.mag_dev_gain * (d_norm + d_dip)) * (1.0 + cfg.mag_env_gain * self.dist_ema)
        H = np.zeros((3, N_STATES))
        H[:, SL.att] = C_nb.T @ skew((B_N, 0.0, B_D))
        H[:, SL.mag_hard_iron] = I3
        H[:, SL.mag_field] = C_nb.T[:, ::2]  # north and down
        disturbed = d_norm > cfg.mag_max_dev * ref or d_dip > cfg.mag_max_dev * ref
        self.dist_ema += cfg.mag_env_alpha * (float(disturbed) - self.dist_ema)
        if disturbed:
            return Observation(z, H, np.full(3, sig**2), innovation_var=(math.nan,) * 3,
                               reject=f"mag disturbed: |B| off by {d_norm:.1f} uT, dip by {d_dip:.1f} uT")
        # keep only the component that a heading error creates: east in the nav frame
        zn = C_nb @ z
        cal.heading_check.observe(t_s, -float(zn[1]) / max(B_N, 1e-6))  # zn[1] = -B_N psi_D
        if cfg.mag_mode != "heading":
            return Observation(z, H, np.full(3, sig**2))
        Hn = C_nb @ H
        # persistence: a white innovation sequence has a zero-mean EMA of z / sqrt(S) with variance
        # a / (2 - a); a field rotated horizontally by a local disturbance keeps norm and dip but
        # gives same-signed innovations for as long as the walker is near it
        h = Hn[1]
        S = float(h @ cal.kf.P @ h) + sig**2
        a = cfg.mag_persist_alpha
        self.nu_ema += a * (float(zn[1]) / math.sqrt(S) - self.nu_ema)
        # a disturbance beside the path is walked past in a few seconds; an offset that stays
        # longer is the filter's own heading error, which the updates must be allowed to correct
        if not (a > 0 and abs(self.nu_ema) > cfg.mag_persist_max):
            self.persist_t0 = None
        elif self.persist_t0 is None:
            self.persist_t0 = t_s
        obs_z, obs_H, obs_R = zn[1:2], Hn[1:2], np.array([sig**2])
        if self.persist_t0 is not None and t_s - self.persist_t0 <= cfg.mag_persist_max_s:
            return Observation(obs_z, obs_H, obs_R, nis=float(zn[1]) ** 2 / S, innovation_var=(S,),
                               reject=f"mag disturbed: persistent heading innovation (EMA {self.nu_ema:+.2f} sigma)")
        return Observation(obs_z, obs_H, obs_R)

    def after(self, cal, ep, accepted):
        self.ok_ema += 0.02 * ((1.0 if accepted else 0.0) - self.ok_ema)
        if self.ok_ema < 0.3:
            cal.drop_mag(ep.t_s)
            self.reset()


def default_constraints() -> tuple[Constraint, ...]:
    """In the order they are applied each filter epoch: level 1, then level 2."""
    return (StrideDisplacement(), FreeDisplacement(), AnchorPosition(), PseudoVelocity(), WalkLevel(),
            ZeroRate(), AccelTight(), AccelLoose(), Magnetometer())
