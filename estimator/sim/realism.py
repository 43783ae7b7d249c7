"""Switches that make a simulated walk as hard as a real one (issue 10).

``Realism.legacy()`` (= ``Realism()``, every switch off) reproduces the original walks bit for bit;
``Realism.hard()`` turns every effect on. Each effect's size is drawn per seed, uniformly in the
``(lo, hi)`` range next to its switch, from its own random stream (spawned from the walk's seed), so
turning one switch on or off never changes what the others draw. Units are in the names; angles in
degrees, rates in deg/s, fractions as fractions (0.01 = 1 %). RMS values are of the signal itself;
angle RMS values are totals over the axes (root-sum-square), rate RMS values per axis.

- ``sway``: a standing person is never still. Whenever the walker stands (the start, the pauses, the
  final hand-held period) the body sways about the ankles (``sway_trunk_rms_deg``, mostly roll and
  pitch, 0.05-1 Hz, power falling as 1/f); at all times a hand-held device has postural hand sway
  (``sway_hand_rms_deg``, 0.2-1.5 Hz) and physiological tremor (``tremor_rate_rms_dps`` per axis of
  rate, 8-12 Hz); a device in a pocket or backpack gets ``body_tremor_gain`` of the tremor. Together
  0.5-1.5 deg/s RMS of rate while standing, which the motion detector never reads as static.
- ``pointing_wander``: the device slowly re-points relative to the body (``wander_rms_deg``,
  0.02-0.3 Hz; ``wander_gain`` per pose); at the ear the head also turns and nods (``head_rms_deg``
  yaw and pitch about the neck, 0.05-0.5 Hz; 15 % of it while standing).
- ``gait_randomness``: cadence drifts and varies stride to stride (``cadence_rms``: 70 % of the
  variance at 0.005-0.05 Hz, 30 % at 0.2-0.8 Hz), walking speed drifts (``speed_rms``, 0.005-0.1 Hz),
  the amplitude of every step-synchronous motion varies stride to stride (``step_amplitude_rms``,
  0.2-1 Hz), the pelvis bounce is ``bounce_pp_m`` peak to peak, and the mean cadence and speed are
  redrawn from the wider ``cadence_hz`` and ``speed_m_s`` (the Tyrex walkers step at 1.4-1.9 Hz).
- ``heel_strike``: a short (``heel_strike_sigma_s`` Gaussian) vertical jolt at every heel strike of
  ``heel_strike_m_s2`` peak at the pelvis, passed to the device by each pose's ``heel_gain``, plus a
  rotation jolt of ``heel_strike_rot_deg`` about a random axis per step; then the limb rings: a
  Gabor wavelet (``ring_hz`` carrier, ``ring_sigma_s`` envelope) of ``ring_deg`` rotation about a
  random axis and ``ring_m_s2`` acceleration in a random direction, per pose ``ring_gain``. This is
  what fills the 3-40 Hz bands of the real walks' rate and specific force.
- ``pauses``: the walker stops ``pauses_per_min`` times a minute of walking (at least once on walks
  longer than 40 s), ``pause_s`` long each, standing (sway applies), then walks on.
- ``turns``: a route as twisty as the Tyrex walks, which turn nearly all the time: short legs of
  ``turn_leg_s`` between turns of ``turn_deg`` at ``turn_rate_dps``, either way, replacing the legacy
  route's turns every 10-30 s. The walker's heading rate (|rate about gravity|, 2 s mean, walking
  time): Tyrex median 12-37 deg/s, below 2 deg/s on 2-11 % of the time, RMS 24-45; here median 13-23,
  below 2 deg/s on 11-31 % (the pauses and the standing start), RMS 24-33. The earlier straight legs
  of 1.5-6 s between sharp turns at 45-90 deg/s had the RMS but a median of 1-7 deg/s. With gyro
  scale errors of 1-3 %, this is what makes the scale matter.
- ``scale_errors``: gyro scale factor error ``gyro_scale`` per axis (random sign) and cross-axis
  sensitivity ``gyro_cross_axis`` per off-diagonal element (random sign): measured = (I + S + M) w.
- ``accel_errors``: accelerometer bias ``accel_bias_m_s2``, scale ``accel_scale`` and cross-axis
  ``accel_cross_axis`` per axis (random signs) and white noise ``accel_noise_ug_sqrt_hz``, replacing
  the SensorErrors values.
- ``mag_disturbances``: localized dipole field sources (ferrous furniture, magnets) placed beside the
  path, ``mag_sources_per_min`` per minute of walking, each of ``mag_source_peak_uT`` (log-uniform) at
  the device's closest approach over the whole walk (placed ``mag_source_offset_m`` to the side of
  the path, +-0.6 m in height, with a 0.15 m core), replacing SensorErrors' Gaussian anomalies.
  Sized after the Tyrex ``Dist`` walks: |m| excursions of 60-460
  uT lasting 2-13 s, dip excursions of 30-120 deg.
- ``mag_lag``: each magnetometer reading shows the field as it was ``mag_lag_s`` before its time stamp
  (drawn per seed). Measured on the 20 Tyrex walks (``benchmarks.sim_realism``: the rate that the
  field's rotation implies against the gyro's): the Nexus 5's readings lag its gyro by 25-35 ms on
  every walk; at the 100-300 deg/s of a swinging arm that is 3-10 deg of attitude.

The sensor switches (``scale_errors``, ``accel_errors``, ``mag_disturbances``) replace the matching
``SensorErrors`` values even when these are ``SensorErrors.none()``; switch them off for a perfect
sensor on hard motion (``Realism.hard().with_(scale_errors=False, ...)``).
"""

from __future__ import annotations

from dataclasses import dataclass, fields, replace

import numpy as np

__all__ = ["Realism", "SWITCHES"]

Range = tuple[float, float]

SWITCHES = ("sway", "pointing_wander", "gait_randomness", "heel_strike", "pauses", "scale_errors",
            "accel_errors", "mag_disturbances", "turns", "mag_lag")
"""The switches, in the order their random streams are spawned (new switches go at the end)."""


@dataclass(frozen=True)
class Realism:
    """Which realism effects a simulated walk has, and the per-seed ranges of their sizes."""

    sway: bool = False
    pointing_wander: bool = False
    gait_randomness: bool = False
    heel_strike: bool = False
    pauses: bool = False
    turns: bool = False
    scale_errors: bool = False
    accel_errors: bool = False
    mag_disturbances: bool = False
    mag_lag: bool = False

    # --- sway and tremor ---
    sway_trunk_rms_deg: Range = (0.2, 0.4)
    sway_hand_rms_deg: Range = (0.1, 0.2)
    tremor_rate_rms_dps: Range = (0.4, 0.6)
    body_tremor_gain: float = 1.0
    # --- pointing wander and head motion ---
    wander_rms_deg: Range = (1.0, 2.0)
    head_rms_deg: Range = (3.0, 8.0)
    # --- gait ---
    cadence_rms: Range = (0.01, 0.025)
    speed_rms: Range = (0.02, 0.04)
    step_amplitude_rms: Range = (0.05, 0.12)
    bounce_pp_m: Range = (0.025, 0.040)
    cadence_hz: Range = (1.5, 2.0)
    speed_m_s: Range = (1.0, 1.5)
    # --- heel strike ---
    heel_strike_m_s2: Range = (1.5, 3.0)
    heel_strike_sigma_s: Range = (0.008, 0.014)
    heel_strike_rot_deg: Range = (0.08, 0.2)
    ring_hz: Range = (3.5, 6.5)
    ring_sigma_s: Range = (0.07, 0.10)
    ring_deg: Range = (1.0, 2.0)
    ring_m_s2: Range = (3.0, 6.0)
    # --- pauses ---
    pauses_per_min: float = 0.7
    pause_s: Range = (2.0, 6.0)
    # --- twisty route ---
    turn_leg_s: Range = (0.3, 1.0)
    turn_deg: Range = (60.0, 180.0)
    turn_rate_dps: Range = (20.0, 45.0)
    # --- gyro scale and cross-axis ---
    gyro_scale: Range = (0.01, 0.03)
    gyro_cross_axis: Range = (0.0025, 0.0075)
    # --- accelerometer ---
    accel_bias_m_s2: Range = (0.05, 0.25)
    accel_scale: Range = (0.005, 0.02)
    accel_cross_axis: Range = (0.001, 0.005)
    accel_noise_ug_sqrt_hz: Range = (150.0, 300.0)
    # --- magnetic disturbances ---
    mag_sources_per_min: Range = (4.0, 7.0)
    mag_source_peak_uT: Range = (20.0, 400.0)
    mag_source_offset_m: Range = (0.5, 1.2)
    # --- magnetometer lag ---
    mag_lag_s: Range = (0.02, 0.04)

    @classmethod
    def legacy(cls) -> "Realism":
        """Every switch off: the original simulator, bit for bit."""
        return cls()

    @classmethod
    def hard(cls) -> "Realism":
        """Every switch on: as hard as a real walk."""
        return cls(**{name: True for name in SWITCHES})

    @classmethod
    def parse(cls, name: str) -> "Realism":
        """``"hard"`` or ``"legacy"`` (the ``--realism`` values); ValueError otherwise."""
        presets = {"hard": cls.hard, "legacy": cls.legacy}
        if name not in presets:
            raise ValueError(f"unknown realism {name!r}; expected one of {', '.join(presets)}")
        return presets[name]()

    def with_(self, **changes) -> "Realism":
        """A copy with some fields changed (``dataclasses.replace``)."""
        return replace(self, **changes)

    @property
    def any(self) -> bool:
        return any(getattr(self, name) for name in SWITCHES)

    @property
    def name(self) -> str:
        on = [n for n in SWITCHES if getattr(self, n)]
        defaults = all(getattr(self, f.name) == f.default for f in fields(self) if f.name not in SWITCHES)
        if not on:
            return "legacy"
        if len(on) == len(SWITCHES) and defaults:
            return "hard"
        return "+".join(on) + ("" if defaults else " (custom ranges)")

    def streams(self, seed_sequence: np.random.SeedSequence) -> dict[str, np.random.Generator]:
        """One generator per switch, spawned in a fixed order (whether the switch is on or not)."""
        return {name: np.random.default_rng(s) for name, s in zip(SWITCHES, seed_sequence.spawn(len(SWITCHES)))}


def uniform(rng: np.random.Generator, r: Range, size=None):
    lo, hi = float(r[0]), float(r[1])
    return rng.uniform(lo, hi, size)


def signed(rng: np.random.Generator, r: Range, size) -> np.ndarray:
    """Magnitudes uniform in ``r`` with random signs."""
    return rng.uniform(float(r[0]), float(r[1]), size) * rng.choice([-1.0, 1.0], size)


def log_uniform(rng: np.random.Generator, r: Range, size=None):
    return np.exp(rng.uniform(np.log(float(r[0])), np.log(float(r[1])), size))
