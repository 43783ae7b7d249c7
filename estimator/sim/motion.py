"""Smooth, analytic device motion: a pedestrian walk per carrying context, and a bench session.

A motion is a pure function of time. ``pose(t)`` gives the device position relative to the walker's
mean path, ``p_rel_n`` (m, NED), and the attitude ``C_nb``; ``walker_vel(t)`` / ``walker_pos(t)`` give
the walker's mean horizontal path (analytic velocity, position by Gauss-Legendre quadrature). All
functions are C-infinity in t, so the kinematics module can differentiate them numerically to high
order. Frames: ``w`` = walker frame (x forward, y right, z down, yawed by the heading), ``t`` = torso
(``w`` with the step-synchronous torso rotation), ``l`` = limb (arm, thigh, head), ``b`` = device.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ._math import bump, exp_so3, frame_from_yz, log_so3, rot_x, rot_y, rot_z, smoothstep
from .realism import Realism, uniform

DEG = np.pi / 180.0
TWO_PI = 2.0 * np.pi

WALK_CONTEXTS = ("hold", "ear", "dangling", "pocket", "backpack")
MIXED_POSES = ("hold", "ear", "dangling", "pocket")

LABELS = ("static", "quasi_static", "walking", "high_dynamics")


def _matvec(m: np.ndarray, v: np.ndarray) -> np.ndarray:
    return np.einsum("...ij,...j->...i", m, v)


def _u(rng: np.random.Generator, lo: float, hi: float) -> float:
    return float(rng.uniform(lo, hi))


# ----------------------------------------------------------------------------------------------
# Small smooth signals
# ----------------------------------------------------------------------------------------------


class _SumOfSines:
    """A 3-axis sum of sinusoids with random frequencies and phases (tremor, sway)."""

    def __init__(self, rng: np.random.Generator, amp: float, f_lo: float, f_hi: float, n: int = 3,
                 axes: tuple[float, float, float] = (1.0, 1.0, 1.0)) -> None:
        self.f = rng.uniform(f_lo, f_hi, (3, n))
        self.ph = rng.uniform(0.0, TWO_PI, (3, n))
        # amplitude split so that the sum has about ``amp`` peak per axis
        self.a = amp * rng.uniform(0.5, 1.0, (3, n)) / n * np.asarray(axes)[:, None]

    def __call__(self, t: np.ndarray) -> np.ndarray:
        arg = TWO_PI * self.f[None] * t[:, None, None] + self.ph[None]
        return np.sum(self.a[None] * np.sin(arg), axis=-1)


class _BandSines:
    """A 3-axis sum of ``n`` sinusoids per axis, frequencies log-uniform in [f_lo, f_hi], scaled to an
    exact RMS per axis (of the signal, or of its time derivative with ``of_rate``). ``tilt`` > 0 makes
    the spectrum fall with frequency (amplitude ~ f^-tilt: 0.5 = power ~ 1/f, like postural sway)."""

    def __init__(self, rng: np.random.Generator, rms, f_lo: float, f_hi: float, n: int = 4,
                 of_rate: bool = False, tilt: float = 0.0) -> None:
        rms = np.broadcast_to(np.asarray(rms, float), (3,))
        self.f = np.exp(rng.uniform(np.log(f_lo), np.log(f_hi), (3, n)))
        self.ph = rng.uniform(0.0, TWO_PI, (3, n))
        w = rng.uniform(0.5, 1.0, (3, n)) * (self.f / f_lo) ** -tilt
        if of_rate:
            w = w / (TWO_PI * self.f)
            norm = np.sqrt(np.sum((w * TWO_PI * self.f) ** 2 / 2.0, axis=1, keepdims=True))
        else:
            norm = np.sqrt(np.sum(w * w / 2.0, axis=1, keepdims=True))
        self.a = w / norm * rms[:, None]

    def __call__(self, t: np.ndarray) -> np.ndarray:
        arg = TWO_PI * self.f[None] * np.asarray(t, float)[:, None, None] + self.ph[None]
        return np.sum(self.a[None] * np.sin(arg), axis=-1)

    def integral(self, t: np.ndarray, t0: float) -> np.ndarray:
        """Integral from ``t0`` to ``t`` (analytic)."""
        w = TWO_PI * self.f[None]
        t = np.asarray(t, float)[:, None, None]
        return np.sum(self.a[None] / w * (np.cos(w * t0 + self.ph[None]) - np.cos(w * t + self.ph[None])), axis=-1)


def _unit_rows(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v, axis=1, keepdims=True)


def _split(total_deg, weights) -> np.ndarray:
    """Per-axis RMS (rad) with the given axis weights whose root-sum-square is ``total_deg``."""
    w = np.asarray(weights, float)
    return float(total_deg) * DEG * w / np.linalg.norm(w)


@dataclass
class Gait:
    """Step timing shared by everything attached to the walker."""

    f_step_hz: float
    phase0: float
    t_start_s: float  # first movement
    t_stop_s: float  # standing still again
    ramp_s: float
    pauses: tuple = ()  # (a, b, ramp): slowing from a, standing from a + ramp to b, walking again by b + ramp
    cadence: object = None  # relative cadence variation c(t) (a _BandSines, first column), or None

    def envelope(self, t: np.ndarray) -> np.ndarray:
        """0 standing, 1 walking, smooth start and stop."""
        up = smoothstep((t - self.t_start_s) / self.ramp_s)
        down = 1.0 - smoothstep((t - (self.t_stop_s - self.ramp_s)) / self.ramp_s)
        env = up * down
        for a, b, r in self.pauses:
            env = env * (1.0 - smoothstep((t - a) / r) * (1.0 - smoothstep((t - b) / r)))
        return env

    def phase(self, t: np.ndarray) -> np.ndarray:
        """Step phase (rad): one cycle per step, half a cycle per stride... per leg: phi / 2."""
        if self.cadence is not None:
            drift = self.cadence.integral(t, self.t_start_s)[:, 0]
            return TWO_PI * self.f_step_hz * (t - self.t_start_s + drift) + self.phase0
        return TWO_PI * self.f_step_hz * (t - self.t_start_s) + self.phase0


# ----------------------------------------------------------------------------------------------
# Carrying poses in the torso frame
# ----------------------------------------------------------------------------------------------


class _Pose:
    """A device pose in the torso frame: ``p_t = anchor + R_limb(t) lever``, ``C_tb = R_limb C_lb W(t)``."""

    tremor_gain = 1.0
    hand_held = True
    wander_gain = 1.0  # pointing wander relative to the body (realism)
    heel_gain = 1.0  # fraction of the pelvis heel-strike jolt reaching the device (realism)
    ring_gain = (1.0, 1.0)  # (rotation, translation) gain of the post-strike ringing (realism)
    heel_rot_gain = 1.0  # extra gain of the heel-strike rotation jolt (realism)

    def __call__(self, t: np.ndarray, e: np.ndarray, phi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        r_limb = self.limb(t, e, phi)
        p = self.anchor[None] + _matvec(r_limb, self.lever[None]) + self.extra_offset(t, e, phi)
        c = r_limb @ self.c_lb[None]
        w = self.wobble(t, e, phi)
        return p, (c if w is None else c @ w)

    def extra_offset(self, t, e, phi):
        return 0.0

    def wobble(self, t, e, phi):
        return None


class HoldPose(_Pose):
    """In front at chest height, screen up, tilted 30-40 deg towards the face; ~0.3 m ahead. The arm
    absorbs part of the body's bounce; the wrist adds 2-5 deg (peak to peak) step-synchronous wobble."""

    tremor_gain = 1.0
    heel_gain = 0.55
    heel_rot_gain = 2.2
    ring_gain = (1.0, 0.85)

    def __init__(self, rng: np.random.Generator) -> None:
        self.anchor = np.array([0.0, 0.15, -0.50])  # right shoulder above the pelvis
        self.lever = np.array([_u(rng, 0.28, 0.35), _u(rng, -0.15, -0.08), _u(rng, 0.20, 0.28)])
        tilt = _u(rng, 30.0, 40.0) * DEG
        yaw = _u(rng, -10.0, 10.0) * DEG
        self.c_lb = frame_from_yz([1, 0, 0], [0, 0, -1]) @ rot_x(tilt) @ rot_z(yaw)
        self.amp = np.array([_u(rng, 0.5, 1.5), _u(rng, 0.5, 1.5), _u(rng, 0.5, 1.5)]) * DEG  # arm r p y
        self.wrist = np.array([_u(rng, 1.0, 2.5), _u(rng, 0.5, 1.5)]) * DEG  # wrist pitch, roll
        self.ph = rng.uniform(0.0, TWO_PI, 5)
        self.bounce_comp = _u(rng, 0.3, 0.6)  # fraction of the torso bounce the arm absorbs
        self.torso_bounce_m = 0.0  # set by the walk

    def limb(self, t, e, phi):
        roll = e * self.amp[0] * np.sin(0.5 * phi + self.ph[0])
        pitch = e * self.amp[1] * np.sin(phi + self.ph[1])
        yaw = e * self.amp[2] * np.sin(0.5 * phi + self.ph[2])
        return rot_z(yaw) @ rot_y(pitch) @ rot_x(roll)

    def wobble(self, t, e, phi):
        return rot_x(e * self.wrist[0] * np.sin(phi + self.ph[3])) @ rot_y(
            e * self.wrist[1] * np.sin(0.5 * phi + self.ph[4]))

    def extra_offset(self, t, e, phi):
        out = np.zeros((len(t), 3))
        out[:, 2] = self.bounce_comp * self.torso_bounce_m * e * np.cos(phi)
        return out


class EarPose(_Pose):
    """At the right ear, screen facing the head: device y roughly up, roll 70-90 deg; head bobbing."""

    tremor_gain = 0.7
    wander_gain = 0.5
    heel_gain = 0.7
    heel_rot_gain = 1.6
    ring_gain = (0.45, 0.4)
    head = None  # head turns and nods about the neck (realism): _BandSines, columns yaw, pitch

    def __init__(self, rng: np.random.Generator) -> None:
        self.anchor = np.array([0.0, 0.0, -0.55])  # neck
        self.lever = np.array([_u(rng, 0.02, 0.06), _u(rng, 0.09, 0.11), _u(rng, -0.14, -0.08)])
        top_back = _u(rng, 15.0, 35.0) * DEG
        face_up = _u(rng, 0.0, 20.0) * DEG
        self.c_lb = frame_from_yz([0, 0, -1], [0, -1, 0]) @ rot_z(-top_back) @ rot_x(face_up)
        self.amp = np.array([_u(rng, 1.0, 2.0), _u(rng, 1.0, 2.0), _u(rng, 1.0, 2.5)]) * DEG
        self.ph = rng.uniform(0.0, TWO_PI, 3)

    def limb(self, t, e, phi):
        roll = e * self.amp[0] * np.sin(0.5 * phi + self.ph[0])
        pitch = e * self.amp[1] * np.sin(phi + self.ph[1])
        yaw = e * self.amp[2] * np.sin(0.5 * phi + self.ph[2])
        r = rot_z(yaw) @ rot_y(pitch) @ rot_x(roll)
        if self.head is not None:
            h = self.head(t) * (0.15 + 0.85 * np.clip(e, 0.0, None))[:, None]
            r = rot_z(h[:, 0]) @ rot_y(h[:, 1]) @ r
        return r


class DanglingPose(_Pose):
    """In the swinging right hand: arm pendulum +-30-45 deg at stride frequency, ~0.6 m from the
    shoulder, device long axis along the arm."""

    tremor_gain = 0.5
    wander_gain = 0.7
    heel_gain = 1.1
    heel_rot_gain = 2.0
    ring_gain = (0.95, 0.6)

    def __init__(self, rng: np.random.Generator) -> None:
        self.anchor = np.array([0.0, 0.20, -0.45])
        self.lever = np.array([0.0, 0.0, _u(rng, 0.58, 0.66)])
        self.swing = _u(rng, 30.0, 45.0) * DEG
        self.swing2 = self.swing * _u(rng, 0.05, 0.15)
        self.mean = _u(rng, 0.0, 8.0) * DEG
        self.abduct = _u(rng, 3.0, 8.0) * DEG
        self.twist = _u(rng, 5.0, 10.0) * DEG
        self.ph = rng.uniform(0.0, TWO_PI, 3)
        y = [0, 0, rng.choice([-1.0, 1.0])]
        z = [0, rng.choice([-1.0, 1.0]), 0]
        self.c_lb = frame_from_yz(y, z) @ rot_y(_u(rng, -15.0, 15.0) * DEG)

    def limb(self, t, e, phi):
        swing = e * (self.mean + self.swing * np.sin(0.5 * phi + self.ph[0])
                     + self.swing2 * np.sin(phi + self.ph[1]))
        return rot_y(swing) @ rot_x(-self.abduct * np.ones_like(t))

    def wobble(self, t, e, phi):
        return rot_y(e * self.twist * np.sin(0.5 * phi + self.ph[2]))


class PocketPose(_Pose):
    """Front right trouser pocket, following the thigh (+-25-35 deg at stride frequency), long axis
    roughly vertical, ~0.3-0.4 m below the hip joint."""

    tremor_gain = 0.2
    hand_held = False
    wander_gain = 0.3
    heel_gain = 3.4
    heel_rot_gain = 2.0
    ring_gain = (1.75, 1.0)

    def __init__(self, rng: np.random.Generator) -> None:
        self.anchor = np.array([0.0, 0.10, 0.0])
        self.lever = np.array([_u(rng, 0.06, 0.09), _u(rng, 0.0, 0.04), _u(rng, 0.30, 0.40)])
        self.swing = _u(rng, 25.0, 35.0) * DEG
        self.swing2 = self.swing * _u(rng, 0.1, 0.2)
        self.mean = _u(rng, 0.0, 8.0) * DEG
        self.abd = _u(rng, 2.0, 5.0) * DEG
        self.rot = _u(rng, 3.0, 6.0) * DEG
        self.ph = rng.uniform(0.0, TWO_PI, 4)
        y = [0, 0, rng.choice([-1.0, 1.0])]
        z = [rng.choice([-1.0, 1.0]), 0, 0]
        self.c_lb = frame_from_yz(y, z) @ exp_so3(rng.uniform(-15.0, 15.0, 3) * DEG)

    def limb(self, t, e, phi):
        swing = e * (self.mean + self.swing * np.sin(0.5 * phi + self.ph[0])
                     + self.swing2 * np.sin(phi + self.ph[1]))
        abd = e * self.abd * np.sin(0.5 * phi + self.ph[2])
        rot = e * self.rot * np.sin(0.5 * phi + self.ph[3])
        return rot_y(swing) @ rot_x(abd) @ rot_z(rot)


class BackpackPose(_Pose):
    """On the back in a backpack: nearly fixed, small bounces and 2-4 deg sway."""

    tremor_gain = 0.2
    hand_held = False
    wander_gain = 0.3
    heel_gain = 0.8
    ring_gain = (0.6, 1.0)

    def __init__(self, rng: np.random.Generator) -> None:
        self.anchor = np.array([-0.20, 0.0, -0.40])
        self.lever = np.array([-0.05, _u(rng, -0.05, 0.05), 0.0])
        self.amp = np.array([_u(rng, 2.0, 4.0), _u(rng, 1.0, 2.5), _u(rng, 1.0, 2.0)]) * DEG
        self.bounce = _u(rng, 0.005, 0.010)
        self.ph = rng.uniform(0.0, TWO_PI, 4)
        lean = _u(rng, 5.0, 15.0) * DEG
        self.c_lb = frame_from_yz([0, 0, -1], [rng.choice([-1.0, 1.0]), 0, 0]) @ rot_x(lean)

    def limb(self, t, e, phi):
        roll = e * self.amp[0] * np.sin(0.5 * phi + self.ph[0])
        pitch = e * self.amp[1] * np.sin(phi + self.ph[1])
        yaw = e * self.amp[2] * np.sin(0.5 * phi + self.ph[2])
        return rot_z(yaw) @ rot_y(pitch) @ rot_x(roll)

    def extra_offset(self, t, e, phi):
        out = np.zeros((len(t), 3))
        out[:, 2] = -self.bounce * e * np.cos(phi + self.ph[3])
        return out


POSES = {"hold": HoldPose, "ear": EarPose, "dangling": DanglingPose, "pocket": PocketPose,
         "backpack": BackpackPose}


# ----------------------------------------------------------------------------------------------
# Walking motion
# ----------------------------------------------------------------------------------------------

_GL_X, _GL_W = np.polynomial.legendre.leggauss(6)


@dataclass
class _Interval:
    t0: float
    t1: float
    label: str
    what: str


class WalkMotion:
    """A walk with turns in one carrying context (or ``mixed``), framed by quasi-static periods.

    Timeline: stand still (2-3 s, quasi-static) -> walk legs of 10-30 s with 90-180 deg turns ->
    stop -> bring the device to the hand (high dynamics unless already hand-held) -> hold still in
    front for ``final_static_s`` (quasi-static). ``realism`` (with one generator per switch in
    ``streams``) adds the effects of ``Realism``; the base walk (route, poses, gestures) stays the
    one drawn from ``rng``.
    """

    def __init__(self, context: str, duration_s: float, final_static_s: float, rng: np.random.Generator,
                 realism: Realism | None = None, streams: dict | None = None):
        self.realism = realism = realism if realism is not None else Realism()
        self.context = context
        self.duration_s = float(duration_s)
        self.static_start_s = self.duration_s - float(final_static_s)
        self.poses = {name: cls(rng) for name, cls in POSES.items()}
        f_step = _u(rng, 1.7, 2.0)
        t_start = _u(rng, 2.0, 3.0)
        ramp = _u(rng, 1.2, 1.8)
        self.t_transfer_s = _u(rng, 1.5, 2.0)
        t_stop = self.static_start_s - self.t_transfer_s
        if t_stop - t_start < 2.0 * ramp + 1.0:
            raise ValueError(f"duration_s - final_static_s = {self.static_start_s:.1f} s leaves no time to walk")
        self.gait = Gait(f_step, _u(rng, 0.0, TWO_PI), t_start, t_stop, ramp)
        self.speed_m_s = _u(rng, 1.2, 1.5)
        self.pelvis_height_m = _u(rng, 0.95, 1.05)
        self.bounce_m = _u(rng, 0.015, 0.020)  # amplitude: 3-4 cm peak to peak
        self.sway_m = _u(rng, 0.02, 0.035)
        self.surge_m = _u(rng, 0.01, 0.02)
        self.torso_amp = np.array([_u(rng, 1.5, 3.0), _u(rng, 0.5, 1.5), _u(rng, 2.0, 4.0)]) * DEG
        self.lean = _u(rng, 2.0, 5.0) * DEG
        self.osc_ph = rng.uniform(0.0, TWO_PI, 6)
        self.body_sway = _SumOfSines(rng, 0.002, 0.1, 0.4, axes=(1.0, 1.0, 0.2))
        self.tremor_pos = _SumOfSines(rng, 0.002, 0.2, 1.0)
        self.tremor_pos_fast = _SumOfSines(rng, 1.5e-5, 8.0, 12.0)
        self.tremor_rot = _SumOfSines(rng, _u(rng, 0.1, 0.3) * DEG, 0.1, 0.6)
        self.tremor_rot_fast = _SumOfSines(rng, _u(rng, 0.003, 0.008) * DEG, 8.0, 11.0)
        self.poses["hold"].torso_bounce_m = self.bounce_m
        self.heading0 = _u(rng, -np.pi, np.pi)
        self._make_turns(rng)
        self._make_schedule(rng)
        self._make_gestures(rng)
        self._make_realism(realism, streams)
        self._make_quadrature()

    # -- realism ---------------------------------------------------------------------------------
    def _make_realism(self, r: Realism, streams):
        self.sway = self.hand_sway = self.tremor = self.wander = None
        self.speed_var = self.amp_var = None
        self.heel = None
        self.pauses = ()
        if not r.any:
            return
        if streams is None:
            raise ValueError("realism effects need their random streams")
        g = self.gait
        if r.gait_randomness:
            q = streams["gait_randomness"]
            c_rms = float(uniform(q, r.cadence_rms))
            slow = _BandSines(q, c_rms * np.sqrt(0.7), 0.005, 0.05, n=3)
            fast = _BandSines(q, c_rms * np.sqrt(0.3), 0.2, 0.8, n=4)
            cad = _BandSines.__new__(_BandSines)
            cad.f, cad.ph = np.hstack([slow.f, fast.f]), np.hstack([slow.ph, fast.ph])
            cad.a = np.hstack([slow.a, fast.a])
            g.cadence = cad
            self.speed_var = _BandSines(q, float(uniform(q, r.speed_rms)), 0.005, 0.1, n=3)
            self.amp_var = _BandSines(q, float(uniform(q, r.step_amplitude_rms)), 0.2, 1.0, n=4)
            self.bounce_m = 0.5 * float(uniform(q, r.bounce_pp_m))
            self.poses["hold"].torso_bounce_m = self.bounce_m
            g.f_step_hz = float(uniform(q, r.cadence_hz))
            self.speed_m_s = float(uniform(q, r.speed_m_s))
        if r.turns:
            self.turns = np.zeros((0, 4))  # the twisty route replaces the legacy turns; pauses first
        if r.pauses:
            self._make_pauses(streams["pauses"], r)
        if r.turns:
            self._make_twisty_turns(streams["turns"], r)
        if r.sway:
            q = streams["sway"]
            self.sway = _BandSines(q, _split(uniform(q, r.sway_trunk_rms_deg), (1.0, 1.0, 0.3)), 0.05, 1.0,
                                   n=5, tilt=0.5)
            self.hand_sway = _BandSines(q, _split(uniform(q, r.sway_hand_rms_deg), (1.0, 1.0, 1.0)), 0.2, 1.5,
                                        n=5, tilt=0.5)
            self.tremor = _BandSines(q, float(uniform(q, r.tremor_rate_rms_dps)) * DEG, 8.0, 12.0, n=4,
                                     of_rate=True)
        if r.pointing_wander:
            q = streams["pointing_wander"]
            self.wander = _BandSines(q, _split(uniform(q, r.wander_rms_deg), (1.0, 1.0, 1.0)), 0.02, 0.3, n=4, tilt=0.5)
            head = _BandSines(q, _split(uniform(q, r.head_rms_deg), (1.0, 1.0, 0.0)), 0.05, 0.5, n=4, tilt=0.5)
            self.poses["ear"].head = lambda t, h=head: h(t)[:, :2]
        if r.heel_strike:
            q = streams["heel_strike"]
            n_steps = int(np.ceil(2.3 * self.duration_s)) + 16
            sigma = float(uniform(q, r.heel_strike_sigma_s))
            peak = float(uniform(q, r.heel_strike_m_s2))
            axes = _unit_rows(q.standard_normal((n_steps, 3)))
            f_ring = float(uniform(q, r.ring_hz)) * q.uniform(0.85, 1.15, n_steps)
            w_ring = TWO_PI * f_ring
            ring_dir = _unit_rows(q.standard_normal((n_steps, 3)) * np.array([0.6, 0.6, 1.0]))
            ring_axes = _unit_rows(q.standard_normal((n_steps, 3)))
            self.heel = dict(
                to_rad=TWO_PI * g.f_step_hz,  # seconds -> step phase
                sigma_s=sigma,
                amp_m=peak * sigma * sigma * q.uniform(0.7, 1.3, n_steps),  # z = A exp(-x^2/2): z'' = A / sigma^2
                rot_rad=axes * (float(uniform(q, r.heel_strike_rot_deg)) * DEG * q.uniform(0.5, 1.5, n_steps))[:, None],
                phase=np.pi - 0.3,
                ring_sigma_s=float(uniform(q, r.ring_sigma_s)),
                ring_w=w_ring,
                ring_ph=q.uniform(0.0, TWO_PI, n_steps),
                ring_m=ring_dir * (float(uniform(q, r.ring_m_s2)) * q.uniform(0.6, 1.4, n_steps)
                                   / w_ring ** 2)[:, None],
                ring_rad=ring_axes * (float(uniform(q, r.ring_deg)) * DEG * q.uniform(0.6, 1.4, n_steps))[:, None],
            )

    def _make_pauses(self, q: np.random.Generator, r: Realism):
        g = self.gait
        walk_len = g.t_stop_s - g.t_start_s
        n = int(q.poisson(r.pauses_per_min * walk_len / 60.0))
        if walk_len > 40.0:
            n = max(n, 1)
        n = min(n, 6)
        busy = [(a - 2.0, b + 2.0) for a, b in self.windows]
        busy += [(t0 - 2.0, t0 + dur + 2.0) for t0, dur, *_ in self.turns]
        busy += [(t0 - 1.5, t0 + dur + 1.5) for t0, dur, *_ in self.gestures]
        lo, hi = g.t_start_s + g.ramp_s + 4.0, g.t_stop_s - g.ramp_s - 4.0
        pauses = []
        for _ in range(n):
            ramp = float(q.uniform(0.8, 1.5))
            stand = float(uniform(q, r.pause_s))
            for _try in range(30):
                a = float(q.uniform(lo, hi))
                b = a + ramp + stand
                if b + ramp < hi and all(b + ramp < x or a > y for x, y in busy):
                    pauses.append((a, b, ramp))
                    busy.append((a - 3.0, b + ramp + 3.0))
                    break
        self.pauses = tuple(sorted(pauses))
        g.pauses = self.pauses

    def _make_twisty_turns(self, q: np.random.Generator, r: Realism):
        """Turns as frequent as in the Tyrex walks: legs of ``turn_leg_s``, turns of ``turn_deg`` at
        ``turn_rate_dps``, either way (never inside a pause)."""
        g = self.gait
        blocked = [(a - 1.5, b + r_ + 1.5) for a, b, r_ in self.pauses]
        turns = []
        t = g.t_start_s + g.ramp_s + float(uniform(q, r.turn_leg_s))
        sign = q.choice([-1.0, 1.0])
        while True:
            ang = float(uniform(q, r.turn_deg)) * DEG
            dur = ang / (float(uniform(q, r.turn_rate_dps)) * DEG)
            if t + dur > g.t_stop_s - g.ramp_s - 1.0:
                break
            hit = [b for a, b in blocked if t < b and t + dur > a]
            if hit:
                t = max(hit) + float(q.uniform(0.5, 2.0))
                continue
            if q.uniform() < 0.5:
                sign = -sign
            dip = 0.15 + 0.25 * np.clip((ang / DEG - 90.0) / 90.0, 0.0, 1.0)
            turns.append((t, dur, sign * ang, dip))
            t += dur + float(uniform(q, r.turn_leg_s))
        self.turns = np.array(turns).reshape(-1, 4)

    def _heel_jolt(self, t, e, phi):
        """Heel-strike jolts: a sharp vertical pulse and rotation at each strike, then a Gabor-shaped
        ringing (4-8 Hz) of the limb and device. Returns the position offset (m, torso frame), the
        position offset of the ringing and the rotation vectors (rad) of the pulse and the ringing."""
        h = self.heel
        x = phi - h["phase"]
        k0 = np.floor(x / TWO_PI + 0.5)
        p_hs, p_ring = np.zeros((len(t), 3)), np.zeros((len(t), 3))
        r_hs, r_ring = np.zeros((len(t), 3)), np.zeros((len(t), 3))
        n = len(h["amp_m"])
        for dk in (-1.0, 0.0, 1.0):  # the nearest strike and its neighbours: smooth across steps
            k = k0 + dk
            tau = (x - TWO_PI * k) / h["to_rad"]  # time since strike k (s, at the nominal cadence)
            i = np.clip(k.astype(int) + 8, 0, n - 1)
            pulse = e * np.exp(-0.5 * (tau / h["sigma_s"]) ** 2)
            p_hs[:, 2] += pulse * h["amp_m"][i]
            r_hs += pulse[:, None] * h["rot_rad"][i]
            ts = tau - 1.5 * h["ring_sigma_s"]
            gab = e * np.exp(-0.5 * (ts / h["ring_sigma_s"]) ** 2) * np.sin(h["ring_w"][i] * ts + h["ring_ph"][i])
            p_ring += gab[:, None] * h["ring_m"][i]
            r_ring += gab[:, None] * h["ring_rad"][i]
        return p_hs, p_ring, r_hs, r_ring

    # -- path ----------------------------------------------------------------------------------
    def _make_turns(self, rng):
        g = self.gait
        turns = []
        t = g.t_start_s + g.ramp_s + _u(rng, 10.0, 30.0)
        sign = rng.choice([-1.0, 1.0])
        while True:
            ang = _u(rng, 90.0, 180.0) * DEG
            dur = ang / (_u(rng, 45.0, 70.0) * DEG)
            if t + dur > g.t_stop_s - g.ramp_s - 2.0:
                break
            if rng.uniform() < 0.3:
                sign = -sign
            dip = 0.15 + 0.25 * (ang / DEG - 90.0) / 90.0
            turns.append((t, dur, sign * ang, dip))
            t += dur + _u(rng, 10.0, 30.0)
        self.turns = np.array(turns).reshape(-1, 4)

    def heading(self, t: np.ndarray) -> np.ndarray:
        psi = np.full_like(t, self.heading0)
        for t0, dur, ang, _ in self.turns:
            psi = psi + ang * smoothstep((t - t0) / dur)
        return psi

    def speed(self, t: np.ndarray) -> np.ndarray:
        v = self.speed_m_s * self.gait.envelope(t)
        if self.speed_var is not None:
            v = v * (1.0 + self.speed_var(t)[:, 0])
        for t0, dur, _, dip in self.turns:
            v = v * (1.0 - dip * bump((t - t0) / dur))
        return v

    def walker_vel(self, t: np.ndarray) -> np.ndarray:
        """Mean horizontal velocity of the walker (NED, m/s)."""
        psi, v = self.heading(t), self.speed(t)
        return np.stack([v * np.cos(psi), v * np.sin(psi), np.zeros_like(v)], axis=-1)

    def _make_quadrature(self):
        self._hq = 0.05
        nodes = np.arange(-1.0, self.duration_s + 1.0 + self._hq, self._hq)
        a, b = nodes[:-1], nodes[1:]
        tq = 0.5 * (a + b)[:, None] + 0.5 * (b - a)[:, None] * _GL_X[None]
        vq = self.walker_vel(tq.ravel()).reshape(len(a), len(_GL_X), 3)
        inc = 0.5 * (b - a)[:, None] * np.einsum("k,nkd->nd", _GL_W, vq)
        self._nodes = nodes
        self._pnodes = np.vstack([np.zeros((1, 3)), np.cumsum(inc, axis=0)])
        self._p0 = self._interp_pos(np.array([0.0]))[0]

    def _interp_pos(self, t):
        k = np.clip(np.floor((t - self._nodes[0]) / self._hq).astype(int), 0, len(self._nodes) - 2)
        a = self._nodes[k]
        tq = a[:, None] + 0.5 * (t - a)[:, None] * (_GL_X[None] + 1.0)
        vq = self.walker_vel(tq.ravel()).reshape(len(t), len(_GL_X), 3)
        return self._pnodes[k] + 0.5 * (t - a)[:, None] * np.einsum("k,nkd->nd", _GL_W, vq)

    def walker_pos(self, t: np.ndarray) -> np.ndarray:
        """Mean horizontal position of the walker (NED, m; origin under the pelvis at t = 0)."""
        return self._interp_pos(np.asarray(t, float)) - self._p0

    # -- carrying schedule -----------------------------------------------------------------------
    def _make_schedule(self, rng):
        g = self.gait
        # segments: list of (pose name); windows[i] = (a, b) blends pose i -> pose i+1
        if self.context == "mixed":
            names = [str(rng.choice(MIXED_POSES))]
            windows = []
            t = _u(rng, 20.0, 40.0)
            while t + 2.0 < g.t_stop_s - 3.0:
                nxt = str(rng.choice([p for p in MIXED_POSES if p != names[-1]]))
                dur = _u(rng, 1.0, 2.0)
                names.append(nxt)
                windows.append((t, t + dur))
                t += dur + _u(rng, 20.0, 40.0)
        else:
            names, windows = [self.context], []
        names.append("hold")
        windows.append((g.t_stop_s, self.static_start_s))
        self.pose_names = names
        self.windows = windows

    def _make_gestures(self, rng):
        g = self.gait
        lo, hi = g.t_start_s + g.ramp_s + 2.0, g.t_stop_s - g.ramp_s - 3.0
        walk_len = g.t_stop_s - g.t_start_s
        n = 0 if walk_len < 20.0 or hi <= lo else max(1, int(round(walk_len / 60.0)))
        busy = [(a - 1.0, b + 1.0) for a, b in self.windows]
        gestures = []
        for _ in range(n):
            for _try in range(20):
                t0 = _u(rng, lo, hi)
                dur = _u(rng, 0.8, 1.2)
                if all(t0 + dur < a or t0 > b for a, b in busy):
                    break
            else:
                continue
            name = self.pose_at(t0)
            big = POSES[name].hand_held
            ang = _u(rng, 40.0, 80.0) if big else _u(rng, 15.0, 30.0)
            axis = rng.standard_normal(3)
            axis /= np.linalg.norm(axis)
            gestures.append((t0, dur, *(axis * ang * DEG)))
            busy.append((t0 - 1.0, t0 + dur + 1.0))
        self.gestures = np.array(gestures).reshape(-1, 5)

    def pose_at(self, t: float) -> str:
        k = sum(1 for a, _ in self.windows if t >= a)
        return self.pose_names[k]

    def _torso(self, t, e, phi):
        """Torso origin in the walker frame and torso rotation C_wt."""
        ph = self.osc_ph
        o = np.empty((len(t), 3))
        o[:, 0] = self.surge_m * e * np.sin(phi + ph[0])
        o[:, 1] = self.sway_m * e * np.sin(0.5 * phi + ph[1])
        o[:, 2] = -self.pelvis_height_m - self.bounce_m * e * np.cos(phi)
        o += self.body_sway(t)
        roll = e * self.torso_amp[0] * np.sin(0.5 * phi + ph[2])
        pitch = e * (self.lean + self.torso_amp[1] * np.sin(phi + ph[3]))
        yaw = e * self.torso_amp[2] * np.sin(0.5 * phi + ph[4])
        return o, rot_z(yaw) @ rot_y(pitch) @ rot_x(roll)

    def _carry(self, t, e, phi):
        """Device pose in the torso frame over the carrying schedule, with blends and tremor."""
        cache = {}

        def get(name, tt, ee, pp):
            return self.poses[name](tt, ee, pp)

        edges = [-np.inf] + [w for ab in self.windows for w in ab] + [np.inf]
        need = {name: np.zeros(len(t), bool) for name in self.pose_names}
        for i, name in enumerate(self.pose_names):  # each pose only where it is used
            need[name] |= (t >= edges[2 * i]) & (t < edges[2 * i + 1])
            if i > 0:
                need[name] |= (t >= edges[2 * i - 1]) & (t < edges[2 * i])
            if i + 1 < len(self.pose_names):
                need[name] |= (t >= edges[2 * i + 1]) & (t < edges[2 * i + 2])
        for name, m in need.items():
            pn, cn = np.zeros((len(t), 3)), np.zeros((len(t), 3, 3))
            if m.any():
                pn[m], cn[m] = get(name, t[m], e[m], phi[m])
            cache[name] = (pn, cn)
        p = np.empty((len(t), 3))
        c = np.empty((len(t), 3, 3))
        gain = np.empty(len(t))
        extra = {}  # realism gains per pose, blended like the tremor gain
        if self.realism.any:
            body = self.realism.body_tremor_gain
            extra = {"hand": lambda ps: 1.0 if ps.hand_held else 0.0,
                     "tremor": lambda ps: 1.0 if ps.hand_held else body,
                     "wander": lambda ps: ps.wander_gain, "heel": lambda ps: ps.heel_gain,
                     "ring_r": lambda ps: ps.ring_gain[0], "ring_t": lambda ps: ps.ring_gain[1],
                     "heel_r": lambda ps: ps.heel_gain * ps.heel_rot_gain}
        xg = {k: np.empty(len(t)) for k in extra}
        for i, name in enumerate(self.pose_names):  # steady parts
            sel = (t >= edges[2 * i]) & (t < edges[2 * i + 1])
            p[sel], c[sel] = cache[name][0][sel], cache[name][1][sel]
            gain[sel] = self.poses[name].tremor_gain
            for k, f in extra.items():
                xg[k][sel] = f(self.poses[name])
        for i, (a, b) in enumerate(self.windows):  # blends
            sel = (t >= a) & (t < b)
            if not sel.any():
                continue
            na, nb = self.pose_names[i], self.pose_names[i + 1]
            pa, ca = cache[na][0][sel], cache[na][1][sel]
            pb, cb = cache[nb][0][sel], cache[nb][1][sel]
            x = (t[sel] - a) / (b - a)
            s = smoothstep(x)
            tm = np.array([0.5 * (a + b)])
            em, pm = self.gait.envelope(tm), self.gait.phase(tm)
            d0 = get(na, tm, em, pm)[1][0].T @ get(nb, tm, em, pm)[1][0]
            r0 = log_so3(d0)
            delta = np.einsum("ji,njk->nik", d0, np.swapaxes(ca, 1, 2) @ cb)
            c[sel] = ca @ exp_so3(s[:, None] * r0[None]) @ exp_so3(s[:, None] * log_so3(delta))
            arc = np.array([0.0, 0.35, 0.0]) if "backpack" in (na, nb) else np.array([0.10, 0.15, 0.0])
            if na == nb:
                arc = np.zeros(3)
            p[sel] = (1.0 - s)[:, None] * pa + s[:, None] * pb + bump(x)[:, None] * arc[None]
            ga, gb = self.poses[na].tremor_gain, self.poses[nb].tremor_gain
            gain[sel] = (1.0 - s) * ga + s * gb
            for k, f in extra.items():
                xg[k][sel] = (1.0 - s) * f(self.poses[na]) + s * f(self.poses[nb])
        # gestures: quick device rotations about its own centre
        for t0, dur, *rv in self.gestures:
            sel = (t > t0) & (t < t0 + dur)
            if sel.any():
                c[sel] = c[sel] @ exp_so3(bump((t[sel] - t0) / dur)[:, None] * np.asarray(rv)[None])
        # hand tremor / body sway
        p += gain[:, None] * (self.tremor_pos(t) + self.tremor_pos_fast(t))
        c = c @ exp_so3(gain[:, None] * (self.tremor_rot(t) + self.tremor_rot_fast(t)))
        if not extra:
            return p, c
        rv = np.zeros((len(t), 3))
        if self.hand_sway is not None:
            rv += xg["hand"][:, None] * self.hand_sway(t) + xg["tremor"][:, None] * self.tremor(t)
        if self.wander is not None:
            rv += xg["wander"][:, None] * self.wander(t)
        if self.heel is not None:
            hp, pr, hr, rr = self._heel_jolt(t, e, phi)
            p += xg["heel"][:, None] * hp + xg["ring_t"][:, None] * pr
            rv += xg["heel_r"][:, None] * hr + xg["ring_r"][:, None] * rr
        return p, c @ exp_so3(rv)

    def pose(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Device position relative to ``walker_pos`` (NED, m) and attitude C_nb at times ``t``."""
        t = np.asarray(t, float)
        e, phi = self.gait.envelope(t), self.gait.phase(t)
        c_nw = rot_z(self.heading(t))
        e_amp = e if self.amp_var is None else e * (1.0 + self.amp_var(t)[:, 0])
        o_w, c_wt = self._torso(t, e_amp, phi)
        p_t, c_tb = self._carry(t, e_amp, phi)
        if self.sway is not None:  # the standing body sways about the ankles (walker-frame origin)
            r_sway = exp_so3((1.0 - e)[:, None] * self.sway(t))
            o_w = _matvec(r_sway, o_w)
            c_wt = r_sway @ c_wt
        p_rel = _matvec(c_nw, o_w + _matvec(c_wt, p_t))
        return p_rel, c_nw @ c_wt @ c_tb

    # -- labels --------------------------------------------------------------------------------
    def intervals(self) -> list[_Interval]:
        g = self.gait
        out = [_Interval(g.t_start_s, g.t_stop_s, "walking", "walk")]
        for (a, b), na, nb in zip(self.windows, self.pose_names[:-1], self.pose_names[1:]):
            if na != nb:
                out.append(_Interval(a, b, "high_dynamics", f"{na}->{nb}"))
        for t0, dur, *_ in self.gestures:
            out.append(_Interval(t0, t0 + dur, "high_dynamics", "gesture"))
        for a, b, r in self.pauses:
            out.append(_Interval(a + r, b, "quasi_static", "pause"))
        return out

    def labels(self, t: np.ndarray) -> np.ndarray:
        lab = np.full(len(t), "quasi_static", dtype="<U13")
        for iv in self.intervals():
            lab[(t >= iv.t0) & (t < iv.t1)] = iv.label
        return lab

    def walking_span_s(self) -> tuple[float, float]:
        return self.gait.t_start_s, self.gait.t_stop_s


# ----------------------------------------------------------------------------------------------
# Bench: a dev board on a table, picked up, turned about, put down in another orientation
# ----------------------------------------------------------------------------------------------

_FACES = {  # body axis pointing up -> C_nb
    "+z": rot_x(np.pi), "-z": np.eye(3), "+x": rot_y(np.pi / 2), "-x": rot_y(-np.pi / 2),
    "+y": rot_x(-np.pi / 2), "-y": rot_x(np.pi / 2),
}


class BenchMotion:
    """Bench session: rest on the table (static) / pick up / turn about in the hand / put down.

    Keyframes (position NED, C_nb, in-hand flag) joined by moves whose rotation is a body-frame
    rotation vector applied along a C-infinity profile; tremor fades in while in the hand.
    """

    def __init__(self, duration_s: float, final_static_s: float, rng: np.random.Generator):
        self.context = "bench"
        self.duration_s = float(duration_s)
        self.static_start_s = self.duration_s - float(final_static_s)
        self.tremor_pos = _SumOfSines(rng, 0.002, 0.2, 1.0)
        self.tremor_pos_fast = _SumOfSines(rng, 1.5e-5, 8.0, 12.0)
        self.tremor_rot = _SumOfSines(rng, _u(rng, 0.1, 0.3) * DEG, 0.1, 0.6)
        self.tremor_rot_fast = _SumOfSines(rng, _u(rng, 0.003, 0.008) * DEG, 8.0, 11.0)
        self.heading0 = _u(rng, -np.pi, np.pi)
        self._build(rng)

    def _rest_key(self, rng, face, centre):
        c = rot_z(_u(rng, -np.pi, np.pi)) @ _FACES[face] @ exp_so3(np.append(rng.uniform(-1, 1, 2) * 0.8 * DEG, 0.0))
        p = centre + np.array([_u(rng, -0.1, 0.1), _u(rng, -0.1, 0.1), 0.0])
        return p, c

    def _build(self, rng):
        table = np.array([0.0, 0.0, -0.75])
        keys_p, keys_c, keys_hand = [], [], []
        moves = []  # (t0, t1, rotvec(body), lift)

        def add_key(p, c, hand):
            keys_p.append(np.asarray(p, float))
            keys_c.append(np.asarray(c, float))
            keys_hand.append(float(hand))

        def add_move(t0, dur, p_to, c_to, hand_to, lift=0.0):
            r = log_so3(keys_c[-1].T @ c_to)
            moves.append((t0, t0 + dur, r, lift))
            add_key(p_to, c_to, hand_to)
            return t0 + dur

        p0, c0 = self._rest_key(rng, "+z", table)
        add_key(p0, c0, 0.0)
        t = _u(rng, 4.0, 8.0)
        face = "+z"
        final_pick = _u(rng, 1.2, 2.0)
        hold_tilt = _u(rng, 30.0, 40.0) * DEG
        c_final = rot_z(np.array(self.heading0)) @ frame_from_yz([1, 0, 0], [0, 0, -1]) @ rot_x(hold_tilt)
        while True:
            pick, put = _u(rng, 1.2, 2.0), _u(rng, 1.2, 2.0)
            n_rot = int(rng.integers(2, 4))
            rots = [(_u(rng, 1.0, 2.0), _u(rng, 1.0, 2.5)) for _ in range(n_rot)]
            hold0 = _u(rng, 1.0, 2.0)
            rest = _u(rng, 4.0, 10.0)
            need = pick + hold0 + sum(a + b for a, b in rots) + put + rest + final_pick
            if t + need > self.static_start_s:
                break
            # pick up: lift 0.3-0.4 m, tilt it towards the user
            p_hand = keys_p[-1] + np.array([_u(rng, -0.1, 0.1), _u(rng, -0.1, 0.1), -_u(rng, 0.30, 0.40)])
            tilt = exp_so3(np.array([rng.uniform(-1, 1), rng.uniform(-1, 1), 0.0]) * 35.0 * DEG)
            t = add_move(t, pick, p_hand, keys_c[-1] @ tilt, 1.0, lift=0.05) + hold0
            for dur, hold in rots:  # turn it about: 90-180 deg about one of its axes
                axis = np.zeros(3)
                axis[int(rng.integers(0, 3))] = rng.choice([-1.0, 1.0])
                r = axis * _u(rng, 90.0, 180.0) * DEG + rng.uniform(-1, 1, 3) * 10.0 * DEG
                t0 = t
                moves.append((t0, t0 + dur, r, 0.0))
                add_key(keys_p[-1] + rng.uniform(-0.03, 0.03, 3), keys_c[-1] @ exp_so3(r), 1.0)
                t = t0 + dur + hold
            face = str(rng.choice([f for f in _FACES if f != face]))
            p_rest, c_rest = self._rest_key(rng, face, table)
            t = add_move(t, put, p_rest, c_rest, 0.0, lift=0.05) + rest
        p_fin = keys_p[-1] + np.array([0.1, 0.0, -0.40])
        add_move(self.static_start_s - final_pick, final_pick, p_fin, c_final, 1.0, lift=0.05)
        self.keys_p = np.array(keys_p)
        self.keys_c = np.array(keys_c)
        self.keys_hand = np.array(keys_hand)
        self.moves_t = np.array([[m[0], m[1]] for m in moves])
        self.moves_r = np.array([m[2] for m in moves])
        self.moves_lift = np.array([m[3] for m in moves])

    def walker_vel(self, t):
        return np.zeros((len(t), 3))

    def walker_pos(self, t):
        return np.zeros((len(t), 3))

    def pose(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        t = np.asarray(t, float)
        starts, ends = self.moves_t[:, 0], self.moves_t[:, 1]
        i = np.searchsorted(starts, t, side="right") - 1
        in_move = (i >= 0) & (t < ends[np.maximum(i, 0)])
        key = np.where(in_move, i, i + 1)  # holding keyframe i+1 after move i
        key = np.clip(key, 0, len(self.keys_p) - 1)
        p = self.keys_p[key].copy()
        c = self.keys_c[key].copy()
        hand = self.keys_hand[key].copy()
        m = i[in_move]
        x = (t[in_move] - starts[m]) / (ends[m] - starts[m])
        s = smoothstep(x)
        pa, pb = self.keys_p[m], self.keys_p[m + 1]
        p[in_move] = (1 - s)[:, None] * pa + s[:, None] * pb
        p[in_move, 2] -= self.moves_lift[m] * bump(x)
        c[in_move] = self.keys_c[m] @ exp_so3(s[:, None] * self.moves_r[m])
        hand[in_move] = (1 - s) * self.keys_hand[m] + s * self.keys_hand[m + 1]
        p += hand[:, None] * (self.tremor_pos(t) + self.tremor_pos_fast(t))
        c = c @ exp_so3(hand[:, None] * (self.tremor_rot(t) + self.tremor_rot_fast(t)))
        return p - self.keys_p[0] * np.array([1.0, 1.0, 0.0]), c

    def intervals(self) -> list[_Interval]:
        out = []
        for k, (a, b) in enumerate(self.moves_t):
            # holding after move k at keyframe k+1
            nxt = self.moves_t[k + 1, 0] if k + 1 < len(self.moves_t) else self.duration_s + 1.0
            out.append(_Interval(a, b, "high_dynamics", "move"))
            out.append(_Interval(b, nxt, "quasi_static" if self.keys_hand[k + 1] else "static", "hold"))
        return out

    def labels(self, t: np.ndarray) -> np.ndarray:
        lab = np.full(len(t), "static", dtype="<U13")
        for iv in self.intervals():
            lab[(t >= iv.t0) & (t < iv.t1)] = iv.label
        return lab

    def walking_span_s(self) -> tuple[float, float]:
        return 0.0, 0.0


def build_motion(context: str, duration_s: float, final_static_s: float, rng: np.random.Generator,
                 realism: Realism | None = None, streams: dict | None = None):
    """The motion of one session; the bench (a board on a table, by design) ignores the motion switches."""
    if context == "bench":
        return BenchMotion(duration_s, final_static_s, rng)
    return WalkMotion(context, duration_s, final_static_s, rng, realism, streams)
