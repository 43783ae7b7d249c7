"""The multi-level gyro calibrator: INS mechanization + error-state KF + adaptive constraints.

Data flow per epoch (``epoch_s``, 50 ms by default; epochs are cut on the samples' own time stamps so
the result never depends on how the input is chunked):

1. strapdown mechanization per sample in local-level NED (quaternion attitude with earth rate,
   velocity with gravity and Coriolis, position), on plain floats, with the current bias and
   scale-factor estimates removed from the raw samples (closed loop);
2. covariance propagation once per epoch with the exact epoch integrals of C_nb, C_nb diag(omega),
   C_nb diag(f) and f_n (so fast rotations inside an epoch are modelled right);
3. motion detection (static / quasi-static / walking / high dynamics, stride period);
4. constraints chosen by the motion state, each with R adapted to the measured motion:
   level 1 pseudo-position (r = anchor), pseudo-velocity (v = v_walk, zero when still), stride
   displacement (r(t1) - r(t0) = v_walk T over one gait cycle), zero rate when lying still; level 2
   accelerometer (tight: specific force; loose: roll/pitch as a 2-D tilt) and magnetometer (vector,
   with the hard iron learnt online and R adapted to the field's norm and dip);
5. evaluation: a bias axis is *published* only when its sigma is small and the recent innovations are
   consistent (NIS); every update yields an ``UpdateRecord``.

Pure and deterministic: numpy and math only, no I/O, no clocks, no random numbers.
"""

from __future__ import annotations

import bisect
import collections
import math
from dataclasses import dataclass, field

import numpy as np

from . import _core
from .alignment import gyro_compensated_mean, level_only
from .earth import DEG, earth_rate_n_rad_s, normal_gravity_m_s2
from .constraints import EpochView, Observation, default_constraints
from .eskf import ErrorStateFilter
from .heading_check import HeadingCheck
from .layout import N_STATES, SL
from .magcal import HardIronCollector, heading_offset_rad
from .motion import MotionDetector
from .rotation import dcm_to_quat, quat_from_rotvec, quat_mul, quat_normalize, quat_to_dcm, skew
from .types import CalibrationState, UpdateRecord

__all__ = ["CalibratorConfig", "Calibrator", "run_calibrator", "SCALE_MODES"]

NAN3 = (math.nan, math.nan, math.nan)
SCALE_MODES = ("off", "consider", "learn")
_WINDOW_BY_STATE = {"static": "anchor", "quasi_static": "anchor", "walking": "stride", "high_dynamics": "free"}


@dataclass(frozen=True)
class CalibratorConfig:
    """One configuration for every context (no per-context tuning). Units in the names."""

    latitude_deg: float = 45.0
    epoch_s: float = 0.1                     # output epoch (estimates are written at 10 Hz)
    filter_every: int = 3                    # propagation, detection and updates every 3rd epoch (3.3 Hz)
    accel_coupling: str = "tight"            # "tight" (specific force) or "loose" (roll/pitch)
    use_mag: bool = True
    use_stride: bool = True                  # beyond the paper: stride displacement constraint
    use_zero_rate: bool = True               # beyond the paper: zero-rate update when lying still
    # scale-factor errors: "off" (not modelled), "consider" (Schmidt: carried in the covariance, so
    # the bias sigma accounts for them, never corrected) or "learn" (consider until the bias sigma is
    # below scale_learning_bias_sigma_dps, estimated from then on). Real parts are 1-3 % per axis
    # (the Nexus 5 is better: |s| <= 0.4 % from its static poses), so the prior is 2 % and learnt:
    # on the hard simulator (1-3 % drawn per axis) a 0.5 % prior gave bias NEES 7 and 3-sigma
    # coverage >= 0.95 on 13 of 30 walks, 2 % learnt NEES 3.1 and 20 of 30 (considered: 20, but 0.6 %
    # false publishes on the Tyrex walks); on the Tyrex walks the wider sigma publishes fewer axes
    # (63 -> 42 %).
    # The accelerometer's (1 % prior, learnt with the gyro's): when the device turns to a new pose (a
    # pause, a change of grip) its scale error projects into the tilt differently, and the tilt jump
    # was read as gyro bias (hard sim dangling seed 1, no magnetometer: the vertical-axis sigma fell
    # 1.85 -> 0.57 deg/s in a 5 s pause while its error grew 3.3 -> 4.2). Measured off -> learn:
    # Tyrex 58 -> 59 walk-axes within 0.10 + 2 unc, mean RMS 0.069 -> 0.066, lowest coverage 0.96 ->
    # 0.98; hard sim coverage >= 0.95 with the magnetometer on 24 -> 29 / 27 -> 26 / 23 -> 24 / 25 ->
    # 24 of 30 walks (seeds 1-6 / 7-12 / 13-18 / 19-24), false publishes 0.06 -> 0.00 / 0.11 -> 0.91 /
    # 4.0 -> 2.8 / 1.0 -> 1.1 % of epochs; without it 77 of 90 either way (seeds 1-18); speed the same
    gyro_scale: str = "learn"
    accel_scale: str = "learn"
    # priors (1 sigma)
    gyro_bias_sigma0_dps: float = 6.0        # biases of up to 10 deg/s are learnt without retuning
    accel_bias_sigma0_m_s2: float = 0.2
    gyro_scale_sigma0: float = 0.02         # consumer MEMS: 1-3 % per axis
    accel_scale_sigma0: float = 0.01
    att_sigma0_deg: float = 5.0
    # Initial levelling: the mean specific force over the first align_window_s, each sample turned
    # back into the first sample's body frame by the rotation the gyro measured since
    # (alignment.gyro_compensated_mean); 0: the plain mean of the first 0.25 s (as before). Used when
    # the rate's spread in the first 0.25 s is above align_moving_dps; a still device keeps the plain
    # mean (which the gyro's own bias would tilt by bias x window / 2: 3 deg for a 4 deg/s bias) and
    # starts after 0.25 s as before. A device already moving at the start (the Tyrex Swinging walks
    # swing from the first sample, 50-125 deg/s RMS) was levelled to its mean pose over a quarter of
    # a swing (hard sim dangling arm: 25-66 deg off, now 3-15), and the tilt error went into the bias
    # at a confident sigma. Measured on the 20 Tyrex walks started as recorded and 0.5 / 1 / 1.5 / 2
    # / 3 s later (120 runs, benchmarks/robustness.py), 0 -> 1.5 s: walk-axes within bound 299 -> 326
    # of 360, coverage >= 0.95 on 107 -> 118 of 120, worst RMS 3.76 -> 1.30 deg/s, 95th percentile
    # 0.60 -> 0.29, published 67 -> 71 %, axes later than 60 s 100 -> 79, false publishes 0.00 either
    # way (Guillaume Swinging started 1 s later: 0.57/0.55/0.78 deg/s at coverage 0.00 -> 0.1 or
    # less at 1.00); as recorded alone 59/60 either way, median 0.053 -> 0.056, 7 -> 8 axes late. The
    # hard simulator (a standing start) is unchanged. 0.75 / 1.0 / 2.0 s: 317 / 324 / 323 of 360;
    # 1.0 s puts Dist Swinging x as recorded at 0.28 (0.13 before). A moving start's tilt sigma of 10
    # or 15 deg instead of att_sigma0_deg: 73-74 late of 360, but the as-recorded worst 0.33 -> 0.63
    align_window_s: float = 1.5
    align_moving_dps: float = 10.0  # the rate's spread (std, axes summed) in the first 0.25 s: moving
    vel_sigma0_m_s: float = 1.0
    # process noise
    gyro_arw_dps_sqrt_hz: float = 0.02       # includes unmodelled errors (quantisation, timing)
    accel_vrw_m_s2_sqrt_hz: float = 0.02
    gyro_bias_tau_s: float = 3600.0
    # drift of the bias (temperature, instability). 0.008 made the sigma of plain Tyrex walks
    # pessimistic (bias NEES 0.3-2 of 3) and held publishing back; with the |f| stride detector,
    # 0.008 / 0.006 / 0.005 / 0.004 publish 57 / 68 / 77 / 78 % of walk-axes, all with coverage
    # >= 0.95 on the 20 walks and no false publish; on the hard simulator NEES 2.6 / 2.9 / 3.2 (0.006 /
    # 0.005 / 0.004), false publishes 1.0 / 1.1 / 2.0 % of epochs (two walks with a bad hard-iron fit).
    # Measured again with the routes that turn nearly all the time, the settled heading reference and
    # the heading check (with mag_settle_span_s 1.5 s), 0.005 -> 0.004: Tyrex published 73 -> 77 %,
    # median RMS 0.053 either way, worst 0.323 -> 0.329, 59/60, coverage 20/20, no false publish;
    # hard sim with magnetometer seeds 1-6 coverage 25/30 either way, false publishes 0.18 -> 0.26 %,
    # published 61 -> 64 %; seeds 7-24 coverage 78 -> 77 of 90, false publishes 0.35 -> 0.27 %,
    # 111 axes late either way; without it (seeds 1-6) 28/30, no false publish either way. 0.003:
    # Tyrex published 77 % too (median 0.052, worst 0.337)
    gyro_bias_rw_dps_sqrt_s: float = 0.004
    accel_bias_tau_s: float = 3600.0
    accel_bias_rw_m_s2_sqrt_s: float = 0.001
    scale_tau_s: float = 36000.0
    v_walk_rw_m_s_sqrt_s: float = 0.15       # walking speed changes
    v_walk_restart_sigma_m_s: float = 1.5    # v_walk sigma when moving starts after a still period
    v_walk_turn_gain: float = 1.0            # extra v_walk noise from the turn-rate uncertainty
    # v_walk turns with the device's yaw rate, which carries the vertical-axis bias error: while that
    # bias is uncertain, a straight walk reads as a slow turn (stride innovations 5-8 cm sideways
    # at 3 deg/s), the stride constraint drags the INS velocity after v_walk (our reading), and the
    # vertical-axis sigma shrinks without the error
    # (simulated straight walk, no magnetometer: 2.9 deg/s off at sigma 0.85). Rates within k sigma of
    # that bias are not taken as a turn (its sigma along the down axis in the body): there 2.2 deg/s
    # off at sigma 1.0. Measured with k = 1 / 2: hard sim (seeds 1-12) false publishes 0.22 -> 0.09 /
    # 0.09 %, lowest coverage 0.38 -> 0.50 / 0.72 (seeds 1-6); Tyrex worst RMS 0.310 -> 0.280 / 0.286,
    # the rest unchanged. k = 3 breaks one ear walk (the head turns without the walker): 1.4 % false
    # publishes on seeds 1-6
    v_walk_turn_deadband_k: float = 2.0
    # Without a magnetometer the bias along the vertical is observable only through small changes of
    # the device's pose (a pause, a new grip: 3 deg on the hard simulator's backpack seed 18, where a
    # 5 s pause took that sigma from 1.2 to 0.6 deg/s with the error 3.4 off), and whatever the model
    # leaves out then passes for information. A random walk along the body's down axis keeps it
    # uncertain. Measured on the hard simulator without a magnetometer, 0 / 0.05 / 0.1 / 0.2 deg/s/
    # sqrt(s), seeds 1-6 | 7-12 | 13-18: false publishes 0.0 | 1.1 | 3.7 -> 0.0 | 0.4 | 1.5 -> 0.0 | 0.0
    # | 0.0 -> 0.0 | 0.0 | 0.0 % of epochs, coverage >= 0.95 on 28 | 25 | 24 -> 30 | 28 | 27 (0.1) of 30
    # walks, published 23 | 27 | 30 -> 12 | 14 | 19 % (0.1). Used until the hard-iron fit gives the
    # heading a reference (and again if the field model is dropped), no longer only until the first
    # magnetometer reading: on the hard simulator with near-continuous turns, the vertical error grew
    # before the fit at a shrinking sigma (pocket seed 5: +1.6 -> +3.4 deg/s at 30-40 s, sigma 2.8 ->
    # 1.2). Measured with the magnetometer, seeds 1-6 | 7-24: coverage >= 0.95 on 22 -> 24 | 74 -> 76,
    # false publishes 1.37 -> 0.76 | 0.39 -> 0.24 % of epochs, axes later than 60 s 42 -> 42 | 105 ->
    # 110; Tyrex 20 walks: median RMS 0.051 -> 0.053, worst 0.333 -> 0.326, 59/60 either way,
    # published 75 -> 73 %. (On the earlier straight-leg routes it was mixed: seeds 13-18 false
    # publishes 2.8 -> 2.1 %, seeds 1-6 0.0 -> 0.1 %.)
    # Not while static: there the zero-rate update measures the vertical axis as directly as the
    # others, and the random walk only eroded what it had learnt (mobgap lower-back recordings, no
    # magnetometer, RMS over the last 60 s against their static periods: x 0.122 -> 0.056 (HA/002)
    # and 0.252 -> 0.125 (MS/001); xio long walk z 0.111 -> 0.153, its x 0.116 -> 0.099; the hard
    # simulator, the Tyrex walks and the legacy simulator unchanged: they have no static period
    # before the magnetometer comes in). Left off in quasi-static too, MS/001 x is 0.103, but there
    # nothing measures the vertical axis directly, so it stays on
    no_mag_vertical_bias_rw_dps_sqrt_s: float = 0.1
    turn_rate_tau_s: float = 1.0             # averaging of the device's yaw rate (~ one stride)
    hard_iron_rw_uT_sqrt_s: float = 0.01
    field_rw_uT_sqrt_s: float = 0.02
    # constraint noise floors
    stride_sigma_m: float = 0.06
    stride_periodicity_gain_m: float = 0.4
    pseudo_velocity_gain: float = 1.2
    # per-epoch v = v_walk while walking: off. The velocity swings within each stride (0.2-0.5 m/s)
    # in step with the specific force, so its innovations repeat every stride and were read as
    # heading and bias information (Tyrex walks: NEES 5-20); the stride displacement constraint
    # averages over a whole gait cycle instead
    walk_pseudo_velocity: bool = False
    free_window_s: float = 1.0
    free_sigma_m: float = 0.15
    free_sigma_rate_m_s: float = 0.1
    # The heading error turns the integrated specific force, so horizontal accelerations make it
    # observable in velocity. A walker's within-stride accelerations (1-3 m/s^2, in step with a
    # velocity swing that v_walk does not model) then pass for heading information: without a
    # magnetometer the vertical-axis bias sigma fell to 0.05-0.07 deg/s with 0.6-0.9 deg/s errors
    # (hard simulator, hold). While the heading sigma is above heading_coupling_min_sigma_deg the
    # coupling is dropped from Phi and enters as velocity noise of its size instead (hard
    # simulator: NEES 31 -> 7, 3-sigma coverage >= 0.95 on 2 -> 12 of 30 walks; Tyrex walks:
    # coverage >= 0.95 on 16 -> 18 of 20, worst RMS 0.74 -> 0.47 deg/s). With a working heading
    # aid the sigma is below it and the coupling is modelled.
    heading_accel_coupling: bool = False
    heading_coupling_noise: float = 1.0      # gain on that velocity noise (0.3: the same within noise)
    heading_coupling_min_sigma_deg: float = 15.0
    accel_sigma_gain: float = 3.0
    accel_when_walking: bool = False
    accel_when_dynamic: bool = True
    mag_sigma_uT: float = 3.0
    mag_max_dev: float = 0.25               # refuse when |B| or the dip is off by more than this share
    # The heading reading's sigma grows by mag_dev_gain uT per uT that its norm and dip are off the
    # learnt field. A disturbance beside the path is walked along for seconds: its readings' errors
    # are one error, not many, and 1 uT per uT (as before) let them pass for independent heading
    # information (hard sim pocket seed 11: a 5-6 uT tail turned the field by 12-13 deg for 12 s
    # after the hard-iron fit, and the vertical bias became 4 sigma sure while 1.9 deg/s off; 2 uT
    # per uT widens that sigma by a fifth and does not cure the walk: its x axis is still published
    # 0.3 off). Measured, 1 -> 2 (1.5), with the magnetometer: hard sim seeds 7-24: coverage >= 0.95
    # on 73 -> 78 (74) of 90, false publishes 0.53 -> 0.32 (0.33) % of epochs (backpack seed 14's
    # z now held back, narrowly), published 78 -> 73 (77) %, 93 -> 101 (100) axes late; seeds
    # 25-42: coverage 79 -> 81, false publishes 0.44 -> 0.32 %, published 82 -> 76 %, 82 -> 87 late;
    # seeds 1-6: coverage 29 -> 28 of 30 (lowest 0.87 -> 0.61), published 70 -> 67 %, 36 -> 34 late,
    # no false publish. Tyrex 20 walks: median RMS 0.055 -> 0.051 (0.052), worst 0.240 -> 0.333
    # (0.288; Dist Phoning x, the one axis out of bound either way), published 77 -> 75 (75) %, axes
    # later than 60 s 8 -> 7 (6), lowest coverage 0.98 -> 1.00. 3: Tyrex published 67 %
    mag_dev_gain: float = 2.0
    # hard-iron fit: RMS residual of the kept samples. The horizontal-sigma gate below is what guards
    # the fit (the residual enters its covariance); on walks past magnets the dipoles' tails and the
    # 20-40 ms lag at a swinging arm's rates leave 5-8 uT in the kept samples, and at 4 uT the fit
    # never came on 6 of the 30 hard-sim walks (dangling: 4 of 6). Measured: Tyrex 20 walks unchanged
    # (every fit there passed at 4 uT); hard sim with magnetometer seeds 1-6: published 64 -> 69 %,
    # coverage 29/30, no false publish; seeds 7-24: false publishes 0.53 -> 0.53 %, 95 -> 94 of 270
    # axes late. 8 uT: lowest coverage 0.83 -> 0.53 on seeds 1-6
    mag_fit_max_residual_uT: float = 6.0
    # hard-iron fit: its covariance adds a block jackknife over time (4 blocks) to the least-squares
    # one, which treats the pairs as independent though soft iron, the field along the path and the
    # tilt error make them correlated (hard simulator: first fits 1.5-8 uT off horizontally while
    # claiming 0.3-1.2 uT; with it the claim is 0.5-3.5 uT). The fit is used once the horizontal
    # sigma is below mag_fit_max_h_sigma_uT. Measured (Tyrex 20 walks; hard sim seeds 1-12):
    # false publishes 0.93 -> 0.41 % of sim epochs (gate 4 uT: 0.52 %, 2.5 uT: Tyrex worst RMS 0.45)
    mag_fit_max_h_sigma_uT: float = 3.0     # hard-iron fit: sigma of its horizontal part
    mag_fit_jackknife_blocks: int = 4
    mag_fit_ransac_trials: int = 40         # hard-iron fit: RANSAC subsets before the trimmed fit
    mag_min_arc_spread: float = 0.06        # heading diversity needed before the hard-iron fit
    mag_mode: str = "heading"               # "vector" (3-D field) or "heading" (east component only)
    # A disturbed environment: where many readings are refused (norm or dip off), the accepted ones
    # near them are disturbed too, below the threshold. Every R is inflated by 1 + gain * the share
    # of refused readings (EMA over ~15 s). Tyrex walks: 3-sigma coverage >= 0.95 on 17 -> 20 of 20
    # (the Dist walks), worst RMS 0.32 -> 0.24 deg/s; hard simulator: coverage 20 -> 24 of 30.
    mag_env_gain: float = 8.0
    mag_env_alpha: float = 0.02
    # The new heading reference is taken from readings that agree, not from one: at the hard-iron
    # fit, the heading offset (magnetic minus the filter's heading) of each reading of the last
    # mag_settle_span_s that fit the field (norm, down and horizontal component each within
    # mag_settle_max_dev of the fit's |B|); when at least mag_settle_min_share of the span's readings
    # (and 3) fit and they agree within mag_settle_max_spread_deg, their circular mean is the offset;
    # else the next readings are waited for (a fit that does not settle in mag_settle_timeout_s is
    # made again).
    # mag_settle_span_s = 0: the reading at the fit alone (as before). Hard sim ear seed 1 with the
    # gyro cross-axis off: one reading 53 uT disturbed set the heading 111 deg off at a 20 deg sigma,
    # and the updates that pulled it back dragged the bias along down by 1.6 deg/s (486 epochs falsely
    # published). Measured: hard sim with magnetometer seeds 1-24, cross-axis off: false publishes
    # 0.30 -> 0.01 % of epochs; the benchmark's blocks (cross-axis on): seeds 1-6 coverage 29/30
    # (lowest 0.83 -> 0.87), 39 -> 36 axes late; seeds 7-24 false publishes 0.53 -> 0.53 %, 94 -> 93
    # late; Tyrex 20 walks: the same fits and times but two (2 and 1.5 s later), median RMS 0.053 ->
    # 0.055, worst 0.239 -> 0.240, 59/60 within bound either way. Spread 8 deg / norm 10 %: the
    # swinging and pocket walks wait 2-5 s (the field lags the attitude by 20-40 ms at an arm's
    # rates), Tyrex 57/60 within bound. Span 1.0 -> 1.5 s (later, with near-continuous turns and the
    # share rule below): hard sim seeds 1-6 coverage 24 -> 25/30, false publishes 0.76 -> 0.18 %, 42
    # -> 40 axes late; seeds 7-24 coverage 76 -> 78 of 90, false publishes 0.24 -> 0.35 %, 110 -> 111
    # late; Tyrex worst RMS 0.326 -> 0.323, the rest unchanged. 2.0 s: Tyrex 57/60; 3.0 s: seeds 1-6
    # coverage 26/30 with no false publish, but Tyrex 56/60, worst 0.41
    mag_settle_span_s: float = 1.5
    mag_settle_max_spread_deg: float = 20.0
    mag_settle_max_dev: float = 0.15
    # The horizontal-component test and the share (disturbed readings left out rather than holding
    # the whole span back) came after: hard sim dangling seed 6 with Tyrex-like near-continuous
    # turns, a steady 34 uT disturbance reversing the horizontal field passed norm and dip and set the
    # heading 145 deg off (its horizontal component was 14 uT off). Measured: that variant seeds 1-6
    # false publishes 2.61 -> 1.37 %, coverage 21 -> 22/30; standard hard sim seeds 1-6 coverage
    # 28/30, 34 -> 37 axes late, seeds 7-24 and the 20 Tyrex walks unchanged but two fit times
    # (Guillaume FrontPocket 20.1 s, Dist Swinging 37.8 s), median 0.051, worst 0.333, 59/60
    mag_settle_min_share: float = 0.6
    mag_init_heading_sigma_deg: float = 20.0  # the settled reference's heading error, 1 sigma
    mag_settle_timeout_s: float = 20.0
    mag_persist_alpha: float = 0.3          # EMA weight of the normalised heading innovation (~1 s)
    mag_persist_max: float = 1.3            # |EMA| above this (3 sigma of a white sequence): disturbed
    mag_persist_max_s: float = 3.0          # longer than this it is the filter's heading, not the field
    # Evaluation of the vertical axis against the magnetometer over a long baseline (estimator/
    # heading_check.py): where most readings are disturbed the filter's R is so wide that a bias
    # made confident by small pose changes stays wrong (hard sim backpack seed 18: 3.2 deg/s off at
    # sigma 0.2; the check read +2.7 +- 0.5). Measured (hard sim with magnetometer, seeds 7-24):
    # false publishes 1.67 -> 1.17 % of epochs holding the axes back, -> 0.53 % also widening the
    # sigma along down (0.73 % widening alone), lowest coverage 0.02 -> 0.16, published 79 -> 77 %;
    # seeds 1-6, without a magnetometer, and the 20 Tyrex walks unchanged. One independent value
    # per 10 s of the window: with 5 s, Thibaud Dist Texting read +0.53 +- 0.14 deg/s with the truth
    # at -0.1 (a field that changes slowly along the loop; the walker turning one way all along, so
    # a scale error looks like bias) and its z RMS went 0.086 -> 0.141; with 15 s, 0.81 % on the
    # sim. Window 30 / 60 s: 0.89 / 1.71 % (Tyrex unchanged); k = 2: 0.53 %, Tyrex median RMS 0.053 ->
    # 0.055, published 77 -> 75 %, one more axis later than 60 s
    heading_check_window_s: float = 40.0
    heading_check_max_dps: float = 0.15
    heading_check_k: float = 3.0
    heading_check_corr_s: float = 10.0
    # evaluation before publishing
    publish_sigma_dps: float = 0.067          # 3 sigma within 0.2 deg/s
    publish_stable_s: float = 20.0
    publish_stable_k: float = 1.0
    publish_nis_max: float = 3.0
    # scale factors learnt once every bias sigma is below this. Considered longer, a scale error of a
    # fast-turning axis (a swinging arm: 100 deg/s RMS) stays in the attitude and the constraints pull
    # the bias after it. Measured 0.3 -> 0.7 deg/s: Tyrex worst RMS 0.286 -> 0.241 (Thibaud Swinging z
    # 0.286 -> 0.205), 57 -> 58 walk-axes within 0.10 + 2 unc, 77 -> 78 % published; hard sim seeds
    # 1-12 the same within noise (coverage >= 0.95 on 50 -> 51 of 60, false publishes 0.06 / 0.11 %,
    # unchanged), its lowest coverage 0.72 -> 0.79 (seeds 1-6) and 0.62 -> 0.40 (seeds 7-12, one
    # pocket walk that fails both ways); 0.5 / 1.0 / always: Tyrex worst 0.234 / 0.245 / 0.255
    scale_learning_bias_sigma_dps: float = 0.7
    # saved calibration used as prior (rad/s), optional
    prior_gyro_bias_rad_s: tuple[float, float, float] | None = None
    prior_gyro_bias_sigma_rad_s: tuple[float, float, float] | None = None
    # "compiled": mechanization, covariance propagation and updates in C (estimator/_core.py);
    # "python": the plain-Python reference (the oracle; measured: the same estimates within 1e-12 rad/s)
    core: str = "compiled"


@dataclass
class _Epoch:
    """Integrals accumulated by the mechanization over one epoch."""

    dt: float = 0.0
    C: np.ndarray = field(default_factory=lambda: np.zeros((3, 3)))
    Cw: np.ndarray = field(default_factory=lambda: np.zeros((3, 3)))
    Cf: np.ndarray = field(default_factory=lambda: np.zeros((3, 3)))
    fn: np.ndarray = field(default_factory=lambda: np.zeros(3))
    yaw_rad: float = 0.0  # integral of the nav-frame rate about down over the epoch


class Calibrator:
    """Push samples in; get one ``CalibrationState`` per completed epoch.

    ``push(t_s, gyro_rad_s, accel_m_s2, mag_uT=None, temp_C=None)`` takes arrays of any length (a
    single sample is a length-1 batch). ``mag_uT`` rows of NaN mean "no new magnetometer reading".
    ``finish()`` processes the last partial epoch.
    """

    def __init__(self, config: CalibratorConfig | None = None) -> None:
        self.cfg = cfg = config or CalibratorConfig()
        if cfg.accel_coupling not in ("tight", "loose"):
            raise ValueError("accel_coupling must be 'tight' or 'loose'")
        for name in ("gyro_scale", "accel_scale"):
            if getattr(cfg, name) not in SCALE_MODES:
                raise ValueError(f"{name} must be one of {', '.join(SCALE_MODES)}")
        if cfg.core not in _core.CORES:
            raise ValueError(f"core must be one of {', '.join(_core.CORES)}")
        if cfg.core == "compiled":
            _core.load()  # a clear error now, not at the first epoch, when it was not built
        self._compiled = cfg.core == "compiled"
        self._gyro_scale_on = cfg.gyro_scale != "off"
        self._accel_scale_on = cfg.accel_scale != "off"
        lat = cfg.latitude_deg * DEG
        self.g = normal_gravity_m_s2(lat)
        self.w_ie_n = np.array(earth_rate_n_rad_s(lat))
        self._pending: list[np.ndarray] = []
        self._pending_n = 0
        self._t_epoch_end: float | None = None
        self._initialized = False
        self._last_t: float | None = None
        self.nominal_dt: float | None = None
        self._dts: list[float] = []
        self.n_epochs = 0
        self.n_samples = 0
        self.n_gaps = 0

    # ------------------------------------------------------------------ public API
    def push(self, t_s, gyro_rad_s, accel_m_s2, mag_uT=None, temp_C=None) -> list[CalibrationState]:
        t = np.atleast_1d(np.asarray(t_s, dtype=float))
        n = t.shape[0]
        if n == 0:
            return []
        block = np.full((n, 10), np.nan)
        block[:, 0] = t
        block[:, 1:4] = np.asarray(gyro_rad_s, dtype=float).reshape(n, 3)
        block[:, 4:7] = np.asarray(accel_m_s2, dtype=float).reshape(n, 3)
        if mag_uT is not None:
            block[:, 7:10] = np.asarray(mag_uT, dtype=float).reshape(n, 3)
        if not np.isfinite(block[:, :7]).all():
            raise ValueError("non-finite time, gyro or accelerometer value pushed")
        self._pending.append(block)
        self._pending_n += n
        return self._drain(final=False)

    def finish(self) -> list[CalibrationState]:
        return self._drain(final=True)

    # ------------------------------------------------------------------ epoch cutting
    def _drain(self, final: bool) -> list[CalibrationState]:
        if not self._pending:
            return []
        data = np.vstack(self._pending) if len(self._pending) > 1 else self._pending[0]
        self._pending, self._pending_n = [], 0
        out: list[CalibrationState] = []
        if not self._initialized:
            # wait for 0.25 s of data to learn the rate and level a still device; a moving one is
            # levelled over the alignment window (to within two sample periods)
            span = data[-1, 0] - data[0, 0]
            dt = span / max(data.shape[0] - 1, 1)
            if not final and (span < 0.25 or (self._moving_at_start(data)
                                              and span < self.cfg.align_window_s - 2.0 * dt)):
                self._pending, self._pending_n = [data], data.shape[0]
                return out
            self._initialize(data)
        i = 0
        n = data.shape[0]
        if self._compiled:
            i = self._drain_compiled(data, final, out)
            if i < n:
                self._pending, self._pending_n = [data[i:]], n - i
            return out
        t = data[:, 0].tolist()  # plain floats (numpy scalars cost ~10x per comparison)
        # An epoch closes with the sample that reaches its end to within half a sample period: that
        # sample belongs to it, so the epoch is out as soon as that sample is in, without waiting
        # for the next one (which a device sending 8 samples per frame delivers 40 ms later). The
        # rule looks at each sample's time only, so the result does not depend on the chunking.
        half = 0.5 * self.nominal_dt
        while i < n:
            end_t = self._t_epoch_end
            j = bisect.bisect_left(t, end_t - half)  # np.searchsorted's binary search, the same steps
            if j < n:
                if t[j] < end_t + half:
                    j += 1
                j = max(j, i + 1)
            elif not final:
                break  # epoch not complete yet: keep the rest pending
            else:
                j = n
            out.append(self._process_epoch(data[i:j]))
            i = j
            self._t_epoch_end = end_t + self.cfg.epoch_s
            while i < n and t[i] >= self._t_epoch_end + self.cfg.epoch_s - half:
                self._t_epoch_end += self.cfg.epoch_s  # gap: skip empty epochs
        if i < n:
            self._pending, self._pending_n = [data[i:]], n - i
        return out

    # ------------------------------------------------------------------ initialisation
    def _moving_at_start(self, data: np.ndarray) -> bool:
        """Whether the device turns in its first 0.25 s (the rate's spread, axes summed, above
        ``align_moving_dps``): then it is levelled over ``align_window_s`` with the gyro's rotation
        taken out. Only the first 0.25 s decide, so the result does not depend on the chunking."""
        if self.cfg.align_window_s <= 0:
            return False
        t = data[:, 0]
        head = data[: max(2, int(np.searchsorted(t, t[0] + 0.25, side="right")))]
        return math.sqrt(float(np.sum(head[:, 1:4].var(axis=0)))) > self.cfg.align_moving_dps * DEG

    def _initialize(self, data: np.ndarray) -> None:
        cfg = self.cfg
        t = data[:, 0]
        # only the first 0.25 s decide the alignment and the nominal rate, so the result does not
        # depend on how the input was chunked
        head = int(np.searchsorted(t, t[0] + 0.25, side="right"))
        dts = np.diff(t[: max(head, 2)])
        dts = dts[dts > 0]
        self.nominal_dt = float(np.median(dts)) if dts.size else 0.01
        rate = 1.0 / self.nominal_dt
        f0 = data[: max(1, head), 4:7].mean(axis=0)
        if self._moving_at_start(data):
            # turn each sample back to the first pose (a still device keeps the plain mean, which
            # the gyro's bias would otherwise tilt by bias x window / 2)
            f0 = gyro_compensated_mean(data, cfg.align_window_s)
        C_nb = level_only(f0)
        self.q_nb = dcm_to_quat(C_nb)
        self.v_n = [0.0, 0.0, 0.0]
        self.r_n = [0.0, 0.0, 0.0]
        self.v_walk = np.zeros(3)
        self.r_clone = np.zeros(3)
        self.bg = np.zeros(3)
        self.ba = np.zeros(3)
        self.sg = np.zeros(3)
        self.sa = np.zeros(3)
        self.hard_iron = np.zeros(3)
        self.field_nd = np.zeros(2)
        self.mag_ready = False
        P0 = np.zeros((N_STATES, N_STATES))

        def setd(sl, sig):
            idx = np.arange(sl.start, sl.stop)
            P0[idx, idx] = np.broadcast_to(np.asarray(sig, float) ** 2, (len(idx),))

        setd(SL.pos, 0.01)
        setd(SL.vel, cfg.vel_sigma0_m_s)
        setd(SL.att, [cfg.att_sigma0_deg * DEG] * 2 + [10 * DEG])
        bg_sig = cfg.gyro_bias_sigma0_dps * DEG
        if cfg.prior_gyro_bias_rad_s is not None:
            self.bg = np.array(cfg.prior_gyro_bias_rad_s, float)
            bg_sig = np.array(cfg.prior_gyro_bias_sigma_rad_s or [bg_sig] * 3, float)
        setd(SL.gyro_bias, bg_sig)
        setd(SL.accel_bias, cfg.accel_bias_sigma0_m_s2)
        setd(SL.gyro_scale, cfg.gyro_scale_sigma0 if self._gyro_scale_on else 0.0)
        setd(SL.accel_scale, cfg.accel_scale_sigma0 if self._accel_scale_on else 0.0)
        setd(SL.v_walk, [1.5, 1.5, 0.0])  # vertical held at zero: walking on a level floor
        self.kf = ErrorStateFilter(P0, core=cfg.core)
        self.kf.clone(SL.r_clone, SL.pos)
        self.kf.consider[SL.gyro_scale] = True
        self.kf.consider[SL.accel_scale] = True
        self.kf.consider[SL.mag_hard_iron] = True
        self.kf.consider[SL.mag_field] = True
        self.motion = MotionDetector(rate, self.g, compiled=self._compiled)
        self._setup_propagation()
        self.mag_collector = HardIronCollector(min_arc_spread=cfg.mag_min_arc_spread,
                                               ransac_trials=cfg.mag_fit_ransac_trials,
                                               max_residual_uT=cfg.mag_fit_max_residual_uT,
                                               max_horizontal_sigma_uT=cfg.mag_fit_max_h_sigma_uT,
                                               jackknife_blocks=cfg.mag_fit_jackknife_blocks,
                                               latitude_deg=cfg.latitude_deg)
        self._t_epoch_end = float(t[0]) + cfg.epoch_s
        self._last_t = float(t[0]) - self.nominal_dt
        self._window_t0 = float(t[0])
        self._window_kind = "none"
        self.epoch_counter = 0
        self._v_sum = np.zeros(3)
        self._v_sq = np.zeros(3)
        self._v_n = 0
        self.window_velocity_std_m_s = 0.5
        self._nis_ema = 1.0
        self.heading_check = HeadingCheck(cfg.heading_check_window_s, corr_s=cfg.heading_check_corr_s)
        self._heading_hold: tuple[bool, bool, bool] | None = None  # axes the heading check holds back
        self._published = [False, False, False]
        self._bias_hist: collections.deque = collections.deque()
        self._published_bias = list(NAN3)
        self._scale_learning = False
        self._t0 = float(t[0])
        self._yaw_rate_ema = 0.0
        self.n_mag_resets = 0
        self._records: list[UpdateRecord] = []
        self.constraints = default_constraints()
        self._ep_acc = None
        self._pending_mag = None
        self._last_motion = None
        self._slow_out = None
        self._initialized = True

    # ------------------------------------------------------------------ one epoch
    def _process_epoch(self, blk: np.ndarray) -> CalibrationState:
        """One output epoch on the Python core (the compiled one: ``_drain_compiled``)."""
        cfg = self.cfg
        self.n_epochs += 1
        self.epoch_counter += 1
        # the motion detector gets the raw rates: it uses only their spread (and mean-removed
        # periodicity), which a constant bias does not change; removing the current estimate would put a
        # step into its window each time an update moves the estimate, and a device lying still would
        # look moved
        ep, mag_sample, q_at_mag = self._mechanize(blk)
        self.motion.push(blk[:, 4:7], blk[:, 1:4])
        t_end = self._last_t
        if mag_sample is not None:
            self._pending_mag = (mag_sample, q_at_mag)
        acc = self._ep_acc  # the filter epoch's integrals
        if acc is None:
            self._ep_acc = acc = ep
        else:
            acc.dt += ep.dt; acc.C += ep.C; acc.Cw += ep.Cw; acc.Cf += ep.Cf; acc.fn += ep.fn
            acc.yaw_rad += ep.yaw_rad
        if self.epoch_counter % cfg.filter_every != 0:
            return self._state_out(t_end, self._last_motion, (), ())
        self._ep_acc = None
        return self._filter_epoch(blk, t_end, acc)

    def _drain_compiled(self, data: np.ndarray, final: bool, out: list) -> int:
        """``_drain``'s loop with ``_process_epoch``'s mechanization on the compiled core: the epoch
        cutting, the mechanization, the filter epoch's integrals and the motion window's rows of every
        output epoch up to the next filter epoch in one C call (``Workspace.epochs``), so the Python
        runs per output epoch only its bookkeeping and state (600 s 100 Hz walk of make bench: 97-103k ->
        109-114k samples/s against one C call per output epoch, measured in the same runs).
        Appends the states to ``out``; returns the first row not used."""
        cfg, ws, motion = self.cfg, self._ws, self.motion
        fe = cfg.filter_every
        data = np.ascontiguousarray(data, dtype=float)
        cut = self._cut
        cut[0] = self._t_epoch_end
        i, n = 0, data.shape[0]
        while i < n:
            epochs, gaps, end, mag = ws.epochs(data, i, final, fe - self.epoch_counter % fe, cut, self.bg, self.sg,
                                               self.ba, self.sa, self.q_nb, self.v_n, self.r_n, self._last_t,
                                               self._v_sum, self._v_sq, motion._store, motion._end, motion.n)
            if not epochs:
                break
            k, j_last = len(epochs), int(epochs[-1][0])
            motion.wrote(j_last - i, end)
            self.n_epochs += k
            self.epoch_counter += k
            self.n_samples += j_last - i
            self._v_n += k
            if mag is not None:
                self._pending_mag = (data[mag[0], 7:10].copy(), mag[1])
            filter_last = self.epoch_counter % fe == 0  # the last of epochs is a filter epoch
            g = 0
            for r in epochs:  # [end row, gaps, q_nb (4), v_n (3), r_n (3), last_t]
                if r[1]:  # P is not read by the mechanization: its gaps can be applied after it
                    for dt in gaps[g:g + int(r[1])]:
                        self.n_gaps += 1
                        self._gap(dt)
                    g += int(r[1])
                self.q_nb, self.v_n, self.r_n, self._last_t = (r[2], r[3], r[4], r[5]), r[6:9], r[9:12], r[12]
                j = int(r[0])
                if j != j_last or not filter_last:
                    out.append(self._state_out(r[12], self._last_motion, (), ()))
                else:
                    ep = _Epoch(float(ws.acc[30]), *ws.acc_views, float(ws.acc[31]))  # views: valid in this epoch
                    ws.first = True
                    out.append(self._filter_epoch(data[i:j], r[12], ep))
                i = j
        self._t_epoch_end = float(cut[0])
        return i

    def _filter_epoch(self, blk: np.ndarray, t_end: float, ep: _Epoch) -> CalibrationState:
        """The filter epoch ending with the output epoch ``blk`` (mechanized): propagation over ``ep``
        (the filter epoch's integrals), motion detection, constraints, evaluation."""
        cfg = self.cfg
        records: list[UpdateRecord] = []
        active: list[str] = []
        mag_sample, q_at_mag = self._pending_mag or (None, None)
        self._pending_mag = None
        self._propagate(ep)
        if self.mag_ready and ep.dt > 0:
            self.heading_check.advance(ep.dt, self.bg.tolist(), self._down_b())
        ms = self.motion.evaluate()
        self._last_motion = ms
        C_nb = quat_to_dcm(self.q_nb)

        # the walker's turn rate: the device's rate about down, averaged over ~ one stride (signed)
        if ep.dt > 0:
            a = min(1.0, ep.dt / cfg.turn_rate_tau_s)
            self._yaw_rate_ema += a * (ep.yaw_rad / ep.dt - self._yaw_rate_ema)

        # ---- constraints: each builds its z, H, R (constraints.py); applied in order -----------
        window_kind = _WINDOW_BY_STATE[ms.state]
        if window_kind != self._window_kind:
            if self._window_kind == "anchor" and cfg.v_walk_restart_sigma_m_s > 0:
                # a walk (re)starts: the walker's velocity is new, not the 0 it was held at while
                # still (a random walk of 0.15 m/s/sqrt(s) cannot follow 0 -> 1.3 m/s in a stride)
                s2 = cfg.v_walk_restart_sigma_m_s**2
                self.kf.reset_block(SL.v_walk, np.diag([s2, s2, 0.0]))
            self.start_window(window_kind, t_end)
        view = EpochView(t_end, ms, C_nb, blk, window_kind, t_end - self._window_t0, mag_sample, q_at_mag)
        self._records = records
        for c in self.constraints:
            obs = c.observe(self, view)
            if obs is None:
                continue
            c.after(self, view, self._apply(c.name, obs, t_end, records, active))
        state = ms.state
        self._check_heading(t_end, records)

        # ---- evaluation and publishing ------------------------------------------------------
        bg_sig = self.kf.sigma(SL.gyro_bias)
        if not self._scale_learning and float(bg_sig.max()) < cfg.scale_learning_bias_sigma_dps * DEG:
            self._scale_learning = True
            if cfg.gyro_scale == "learn":
                self.kf.consider[SL.gyro_scale] = False
            if cfg.accel_scale == "learn":
                self.kf.consider[SL.accel_scale] = False
        self._evaluate(t_end, state, bg_sig)
        self._slow_out = None
        return self._state_out(t_end, ms, tuple(active), tuple(records), bg_sig)

    def _evaluate(self, t_s: float, state: str, bg_sig: np.ndarray) -> None:
        """Evaluation before feedback: an axis is published when its sigma is small, the recent
        innovations are consistent (NIS), and the estimates have stayed put: over the last
        ``publish_stable_s`` it moved by less than ``publish_stable_k`` sigma (a sigma that is small
        while the estimate still travels - a heading axis pulled in by a late magnetometer - is
        not yet a calibration). Once published, an axis keeps its last evaluated value."""
        cfg = self.cfg
        hist = self._bias_hist
        bg = self.bg.tolist()  # plain floats: the same comparisons as on numpy arrays, faster
        hist.append((t_s, bg))
        while len(hist) > 2 and hist[1][0] <= t_s - cfg.publish_stable_s:
            hist.popleft()
        old_t, old_b = hist[0]
        if t_s - old_t < cfg.publish_stable_s - 1.0 or state == "high_dynamics":
            return
        if not self._nis_ema < cfg.publish_nis_max:
            return
        moved = [abs(b - o) for b, o in zip(bg, old_b)]
        sigma = bg_sig.tolist()
        # an axis that claims to be known (sigma below 0.5 deg/s) yet moved by several sigma shows
        # the filter inconsistent: its correlated axes are not published either (a heading axis
        # pulled in by a late magnetometer drags the axes that share the tilt with it)
        if any(sig < 0.5 * DEG and mv > 3.0 * sig for sig, mv in zip(sigma, moved)):
            return
        hold = self._heading_hold
        for ax in range(3):
            sig = sigma[ax]
            if hold is not None and hold[ax]:
                continue
            if sig < cfg.publish_sigma_dps * DEG and moved[ax] < cfg.publish_stable_k * sig:
                self._published[ax] = True
                self._published_bias[ax] = bg[ax]

    def _check_heading(self, t_s: float, records: list) -> None:
        """Evaluation of the vertical axis against the magnetometer (estimator/heading_check.py).
        When the bias along down is contradicted (off by more than heading_check_k sigma of the check
        and more than heading_check_max_dps), the filter is made that uncertain along down again, so
        the magnetometer can pull it in, and the axes it would move by more than heading_check_max_dps
        are held back from publishing while the contradiction stands. A contradiction is recorded
        (constraint "heading_check", not applied: innovation = the error along down in rad/s, its
        variance the check's), once per evaluation."""
        self._heading_hold = None
        if not self.mag_ready:
            return
        res = self.heading_check.evaluate(t_s, self.bg)
        if res is None:
            return
        cfg = self.cfg
        err, sig = res
        lim = cfg.heading_check_max_dps * DEG
        if abs(err) <= cfg.heading_check_k * sig or abs(err) <= lim:
            return
        d = self._down_b()
        self._heading_hold = (abs(d[0] * err) > lim, abs(d[1] * err) > lim, abs(d[2] * err) > lim)
        if self.heading_check.fresh:
            held = " ".join(a for a, h in zip("xyz", self._heading_hold) if h) or "none"
            records.append(UpdateRecord(
                t_s, "heading_check", (err,), (sig * sig,), (err / sig) ** 2, 1, (), False,
                f"heading check: over {cfg.heading_check_window_s:g} s the magnetometer puts the bias "
                f"along down {err / DEG:+.2f} +- {sig / DEG:.2f} deg/s off; holding {held}"))
        dv = np.array(d)
        bg = SL.gyro_bias
        var = float(dv @ self.kf.P[bg, bg] @ dv)
        if err * err > 9.0 * var:
            self._slow_out = None
            self.kf.P[bg, bg] += (err * err - var) * np.outer(dv, dv)

    def _apply(self, name: str, obs: Observation, t_s: float, records: list, active: list) -> bool:
        """Gate, update, record and inject one observation; True when it was accepted."""
        if obs.reject is not None:
            R = np.asarray(obs.R, float)
            R_diag = tuple((R if R.ndim == 1 else np.diag(R)).tolist())
            records.append(UpdateRecord(t_s, name, tuple(np.asarray(obs.z).tolist()), obs.innovation_var, obs.nis,
                                        len(obs.z), R_diag, False, obs.reject))
            return False
        dx, rec = self.kf.update(t_s, name, obs.z, obs.H, obs.R, gate=obs.gate, reason_if_ok=obs.reason)
        records.append(rec)
        if dx is None:
            return False
        self._inject(dx)
        if name not in active:
            active.append(name)
        r = rec.nis / max(1, rec.dof)
        self._nis_ema += 0.05 * (min(r, 20.0) - self._nis_ema)
        return True

    def _state_out(self, t_end, ms, active, records, bg_sig: np.ndarray | None = None) -> CalibrationState:
        """The output epoch's state; ``bg_sig``: the gyro bias sigma when the caller has it (of this P)."""
        if self._slow_out is None:  # P, the estimates and the verdicts change only in filter epochs (and gaps)
            bg = self.bg.tolist()
            if bg_sig is None:
                bg_sig = self.kf.sigma(SL.gyro_bias)
            self._slow_out = (
                tuple(bg_sig.tolist()), tuple(self.kf.sigma(SL.gyro_scale).tolist()),
                (bg[0], bg[1], bg[2]), tuple(self.sg.tolist()), tuple(self.ba.tolist()), tuple(self._published),
                tuple(self._published_bias), tuple(self.hard_iron.tolist()) if self.mag_ready else None)
        sig_bg, sig_sg, bg, sg, ba, published, published_bias, hard_iron = self._slow_out
        return CalibrationState(
            t_s=t_end,
            gyro_bias_rad_s=bg,
            gyro_bias_sigma_rad_s=sig_bg,
            gyro_scale=sg,
            gyro_scale_sigma=sig_sg,
            accel_bias_m_s2=ba,
            q_nb=tuple(self.q_nb),
            pos_n_m=tuple(self.r_n),
            vel_n_m_s=tuple(self.v_n),
            motion=ms.state if ms is not None else "high_dynamics",
            active=active,
            published=published,
            published_bias_rad_s=published_bias,
            mag_calibrated=self.mag_ready,
            mag_hard_iron_uT=hard_iron,
            stride_period_s=ms.stride_period_s if ms is not None else 0.0,
            records=records,
        )

    # ------------------------------------------------------------------ mechanization
    def _mechanize(self, blk: np.ndarray):
        """Strapdown over the epoch's samples (plain floats); returns the epoch integrals."""
        if self._compiled:
            return self._mechanize_compiled(blk)
        bgx, bgy, bgz = (float(v) for v in self.bg)
        sgx, sgy, sgz = (float(v) for v in self.sg)
        bax, bay, baz = (float(v) for v in self.ba)
        sax, say, saz = (float(v) for v in self.sa)
        kgx, kgy, kgz = 1.0 / (1.0 + sgx), 1.0 / (1.0 + sgy), 1.0 / (1.0 + sgz)
        kax, kay, kaz = 1.0 / (1.0 + sax), 1.0 / (1.0 + say), 1.0 / (1.0 + saz)
        wie = self.w_ie_n
        g = self.g
        w, x, y, z = self.q_nb
        sqrt, sin, cos = math.sqrt, math.sin, math.cos
        vN, vE, vD = self.v_n
        rN, rE, rD = self.r_n
        last_t = self._last_t
        nominal = self.nominal_dt
        max_dt = 5.0 * nominal
        scale_g, scale_a = self._gyro_scale_on, self._accel_scale_on
        C0 = C1 = C2 = C3 = C4 = C5 = C6 = C7 = C8 = 0.0  # integral of C_nb dt (locals: faster than a list)
        W0 = W1 = W2 = W3 = W4 = W5 = W6 = W7 = W8 = 0.0  # integral of C_nb diag(omega) dt
        F0 = F1 = F2 = F3 = F4 = F5 = F6 = F7 = F8 = 0.0  # integral of C_nb diag(f) dt
        fn0 = fn1 = fn2 = 0.0
        T = 0.0
        yaw = 0.0
        mag_sample = None
        q_at_mag = None
        rows = blk.tolist()
        wN, wE, wD = float(wie[0]), float(wie[1]), float(wie[2])
        for row in rows:
            t = row[0]
            dt = t - last_t
            if dt <= 0.0:
                continue
            if dt > max_dt:
                self.n_gaps += 1
                self._gap(dt)
                dt = nominal
            last_t = t
            gx = (row[1] - bgx) * kgx
            gy = (row[2] - bgy) * kgy
            gz = (row[3] - bgz) * kgz
            ax = (row[4] - bax) * kax
            ay = (row[5] - bay) * kay
            az = (row[6] - baz) * kaz
            # attitude: q <- q (x) exp(omega dt) (inlined; the earth rate is applied once per epoch)
            rx = gx * dt; ry = gy * dt; rz = gz * dt
            th2 = rx * rx + ry * ry + rz * rz
            if th2 < 0.01:  # |theta| < 0.1 rad: 4th-order series, error ~theta^6/46080
                qw = 1.0 - th2 * (0.125 - th2 / 384.0); k = 0.5 - th2 * (1.0 / 48.0 - th2 / 3840.0)
            else:
                th = sqrt(th2); qw = cos(0.5 * th); k = sin(0.5 * th) / th
            qx = rx * k; qy = ry * k; qz = rz * k
            w, x, y, z = (w * qw - x * qx - y * qy - z * qz, w * qx + x * qw + y * qz - z * qy,
                          w * qy - x * qz + y * qw + z * qx, w * qz + x * qy - y * qx + z * qw)
            c00 = 1 - 2 * (y * y + z * z); c01 = 2 * (x * y - w * z); c02 = 2 * (x * z + w * y)
            c10 = 2 * (x * y + w * z); c11 = 1 - 2 * (x * x + z * z); c12 = 2 * (y * z - w * x)
            c20 = 2 * (x * z - w * y); c21 = 2 * (y * z + w * x); c22 = 1 - 2 * (x * x + y * y)
            fN = c00 * ax + c01 * ay + c02 * az
            fE = c10 * ax + c11 * ay + c12 * az
            fD = c20 * ax + c21 * ay + c22 * az
            # velocity: specific force + gravity (Coriolis, ~1e-4 m/s^2, is added once per epoch)
            nN = vN + fN * dt; nE = vE + fE * dt; nD = vD + (fD + g) * dt
            rN += 0.5 * (vN + nN) * dt; rE += 0.5 * (vE + nE) * dt; rD += 0.5 * (vD + nD) * dt
            vN, vE, vD = nN, nE, nD
            # epoch integrals for the covariance propagation
            C0 += c00 * dt; C1 += c01 * dt; C2 += c02 * dt
            C3 += c10 * dt; C4 += c11 * dt; C5 += c12 * dt
            C6 += c20 * dt; C7 += c21 * dt; C8 += c22 * dt
            if scale_g:  # integrals of C diag(omega) and C diag(f): only where scale factors are modelled
                W0 += c00 * rx; W1 += c01 * ry; W2 += c02 * rz
                W3 += c10 * rx; W4 += c11 * ry; W5 += c12 * rz
                W6 += c20 * rx; W7 += c21 * ry; W8 += c22 * rz
            if scale_a:
                axd, ayd, azd = ax * dt, ay * dt, az * dt
                F0 += c00 * axd; F1 += c01 * ayd; F2 += c02 * azd
                F3 += c10 * axd; F4 += c11 * ayd; F5 += c12 * azd
                F6 += c20 * axd; F7 += c21 * ayd; F8 += c22 * azd
            fn0 += fN * dt; fn1 += fE * dt; fn2 += fD * dt
            yaw += (c20 * gx + c21 * gy + c22 * gz) * dt
            T += dt
            if row[7] == row[7]:  # a new magnetometer reading (not NaN)
                mag_sample = np.array(row[7:10])
                q_at_mag = (w, x, y, z)
        if T > 0.0:  # the navigation frame turns with the earth: q <- exp(-omega_ie T) (x) q
            q = quat_mul(quat_from_rotvec(-wN * T, -wE * T, -wD * T), (w, x, y, z))
        else:
            q = (w, x, y, z)
        self.q_nb = quat_normalize(q)
        # Coriolis over the epoch, -2 omega_ie x v (first order; the position term is negligible)
        cN, cE, cD = -2 * (wE * vD - wD * vE) * T, -2 * (wD * vN - wN * vD) * T, -2 * (wN * vE - wE * vN) * T
        self.v_n = [vN + cN, vE + cE, vD + cD]
        self.r_n = [rN, rE, rD]
        self._last_t = last_t
        self.n_samples += len(rows)
        # velocity spread over the current window (pseudo-velocity R), from the epoch-end values
        self._v_sum += (vN, vE, vD)
        self._v_sq += (vN * vN, vE * vE, vD * vD)
        self._v_n += 1
        ep = _Epoch(T, np.array(((C0, C1, C2), (C3, C4, C5), (C6, C7, C8))),
                    np.array(((W0, W1, W2), (W3, W4, W5), (W6, W7, W8))),
                    np.array(((F0, F1, F2), (F3, F4, F5), (F6, F7, F8))), np.array((fn0, fn1, fn2)), yaw)
        return ep, mag_sample, q_at_mag

    def _mechanize_compiled(self, blk: np.ndarray):
        """``_mechanize`` in C (estimator/_core.py): the same floating-point operations, bit for bit.
        The epoch's integrals are also added into the filter epoch's in C (``Workspace.acc``)."""
        (self.q_nb, self.v_n, self.r_n, self._last_t, mag_row, q_at_mag,
         gaps) = self._ws.epoch(blk, self.bg, self.sg, self.ba, self.sa, self.q_nb, self.v_n, self.r_n,
                                self._last_t, self._v_sum, self._v_sq)
        for dt in gaps:  # P is not read in the loop, so the gaps can be applied after it, in order
            self.n_gaps += 1
            self._gap(dt)
        self.n_samples += blk.shape[0]
        self._v_n += 1
        mag_sample = blk[mag_row, 7:10].copy() if mag_row >= 0 else None
        o = self._ws.out[:32].copy()
        return (_Epoch(float(o[30]), o[0:9].reshape(3, 3), o[9:18].reshape(3, 3), o[18:27].reshape(3, 3), o[27:30],
                       float(o[31])), mag_sample, q_at_mag)

    def _gap(self, dt: float) -> None:
        """A gap in the data: the motion during it is unknown, so inflate attitude and velocity."""
        self._slow_out = None
        P = self.kf.P
        idx = np.arange(SL.att.start, SL.att.stop)
        P[idx, idx] += (0.5 * dt) ** 2  # up to ~30 deg/s of unseen rotation
        idx = np.arange(SL.vel.start, SL.vel.stop)
        P[idx, idx] += (1.0 * dt) ** 2

    # ------------------------------------------------------------------ covariance propagation
    def _propagate(self, ep: _Epoch) -> None:
        """P <- Phi P Phi^T + Q over one filter epoch, Phi from the epoch integrals (first order in
        the epoch, with the second-order coupling of the bias into velocity and position)."""
        cfg = self.cfg
        T = ep.dt
        if T <= 0:
            return
        Phi = self._Phi
        s_head = math.sqrt(max(float(self.kf.P[SL.att.start + 2, SL.att.start + 2]), 0.0))
        decouple = not cfg.heading_accel_coupling and s_head > cfg.heading_coupling_min_sigma_deg * DEG
        if self._compiled:
            self._propagate_compiled(ep, T, s_head, decouple)
            self._vertical_bias_noise(T)
            return
        Fn = skew(ep.fn.tolist())  # integral of [f_n x] (from plain floats: faster, the same array)
        if decouple:
            Fn[:, 2] = 0.0
        Phi[:] = self._I
        Wie = skew(self.w_ie_n) * T
        a, v, r = SL.att, SL.vel, SL.pos
        bg, ba, sg, sa = SL.gyro_bias, SL.accel_bias, SL.gyro_scale, SL.accel_scale
        Phi[a, a] -= Wie
        Phi[a, bg] = -ep.C
        Phi[v, a] = -Fn
        Phi[v, v] -= 2.0 * Wie
        Phi[v, ba] = -ep.C
        Phi[v, bg] = 0.5 * Fn @ ep.C
        Phi[r, v] = self._I3 * T
        Phi[r, a] = -0.5 * Fn * T
        Phi[r, ba] = -0.5 * ep.C * T
        if self._gyro_scale_on:
            Phi[a, sg] = -ep.Cw
            Phi[v, sg] = 0.5 * Fn @ ep.Cw
        if self._accel_scale_on:
            Phi[v, sa] = -ep.Cf
        d = self._gm_idx
        Phi[d, d] = np.repeat([math.exp(-T / cfg.gyro_bias_tau_s), math.exp(-T / cfg.accel_bias_tau_s),
                               math.exp(-T / cfg.scale_tau_s), math.exp(-T / cfg.scale_tau_s)], 3)
        _, _, Rz, qvw = self._turn_walk(T)
        Phi[SL.v_walk, SL.v_walk] = Rz
        Q = self._Qrate * T
        Q[SL.v_walk] = (qvw, qvw, 0.0)
        if not self.mag_ready:
            Q[SL.mag_hard_iron] = 0.0
            Q[SL.mag_field] = 0.0
        if decouple and cfg.heading_coupling_noise > 0.0:
            Q[SL.vel.start:SL.vel.start + 2] += self._heading_coupling_q(ep, s_head)
        P = Phi @ self.kf.P @ Phi.T
        P[self._diag] += Q
        self.kf.P = 0.5 * (P + P.T)
        self._vertical_bias_noise(T)

    def _down_b(self) -> tuple[float, float, float]:
        """The down axis in the body frame: quat_to_dcm(q_nb)'s last row, in plain floats."""
        w, x, y, z = self.q_nb
        return 2.0 * (x * z - w * y), 2.0 * (y * z + w * x), 1.0 - 2.0 * (x * x + y * y)

    def _vertical_bias_noise(self, T: float) -> None:
        """Without a heading reference (no magnetometer, or none fitted yet): a random walk of the
        bias along the body's down axis (d d^T), so that the axis no walk can observe without one
        stays uncertain (see ``CalibratorConfig.no_mag_vertical_bias_rw_dps_sqrt_s``); not while the
        device lies still (static), where the zero-rate update measures that axis like the others."""
        q = self.cfg.no_mag_vertical_bias_rw_dps_sqrt_s
        if q <= 0.0 or self.mag_ready:
            return
        lm = self._last_motion
        if lm is not None and lm.state == "static":
            return  # lying still, the zero-rate update observes every axis of the bias directly
        d = np.array(self._down_b())
        bg = SL.gyro_bias
        self.kf.P[bg, bg] += (q * DEG) ** 2 * T * np.outer(d, d)

    def _turn_walk(self, T: float):
        """v_walk turns with the walker: v <- Rz(yaw_rate T) v (applied here), the yaw rate less
        ``v_walk_turn_deadband_k`` sigma of the vertical-axis bias; the turn-rate error feeds its noise.
        Returns (cos, sin, Rz, the v_walk noise variance over T)."""
        cfg = self.cfg
        rate = self._yaw_rate_ema
        if cfg.v_walk_turn_deadband_k > 0.0:
            # the yaw rate carries the vertical-axis bias error: below k sigma of it, no turn is known
            # plain floats, quat_to_dcm's last row (the down axis in the body) and d^T P d written out:
            # 2.6 us against 8.5 us for quat_to_dcm and numpy's quadratic form, once per filter epoch
            d0, d1, d2 = self._down_b()
            i = SL.gyro_bias.start
            (p00, p01, p02), (p10, p11, p12), (p20, p21, p22) = self.kf.P[i:i + 3, i:i + 3].tolist()
            var = (d0 * (p00 * d0 + p01 * d1 + p02 * d2) + d1 * (p10 * d0 + p11 * d1 + p12 * d2)
                   + d2 * (p20 * d0 + p21 * d1 + p22 * d2))
            s_v = math.sqrt(max(var, 0.0))
            rate = math.copysign(max(0.0, abs(rate) - cfg.v_walk_turn_deadband_k * s_v), rate)
        ang = rate * T
        c, s_ = math.cos(ang), math.sin(ang)
        Rz = np.array([[c, -s_, 0.0], [s_, c, 0.0], [0.0, 0.0, 1.0]])
        self.v_walk = Rz @ self.v_walk
        speed = math.hypot(float(self.v_walk[0]), float(self.v_walk[1]))
        turn = cfg.v_walk_turn_gain * speed * (0.05 + 0.3 * abs(self._yaw_rate_ema))
        return c, s_, Rz, (cfg.v_walk_rw_m_s_sqrt_s**2 + turn**2) * T

    def _heading_coupling_q(self, ep: _Epoch, s_head: float) -> float:
        """With the heading decoupled, the heading error still turns the integrated specific force:
        not a source of information, but horizontal velocity noise of that size (heading sigma
        capped at 1 rad)."""
        f_h = math.hypot(float(ep.fn[0]), float(ep.fn[1]))
        return (self.cfg.heading_coupling_noise * min(1.0, s_head) * f_h) ** 2

    def _propagate_compiled(self, ep: _Epoch, T: float, s_head: float, decouple: bool) -> None:
        """``_propagate`` with Phi and Q built in C (``_core.Workspace.propagate_epoch``) element by
        element as above; the 3x3 products and v_walk's turn stay in numpy (their rounding)."""
        cfg = self.cfg
        ws = self._ws
        if ep.C is not ws.acc_views[0]:  # an epoch from elsewhere (_mechanize): its integrals into acc
            ws.acc[:] = (*ep.C.ravel(), *ep.Cw.ravel(), *ep.Cf.ravel(), *ep.fn, T, ep.yaw_rad)
        c, s_, _, qvw = self._turn_walk(T)
        q_h = 0.0  # added to Q's horizontal velocity when decoupled (+ 0.0: no change)
        if decouple and cfg.heading_coupling_noise > 0.0:
            q_h = self._heading_coupling_q(ep, s_head)
        # 0.5 * Fn (0.5 * Fn @ C is (0.5 * Fn) @ C) from plain floats: 0.5 * skew(fn), its third column
        # zeroed when decoupled, the same elements (signed zeros included) without skew's array and numpy's
        # multiply and assignment (2.7 -> 1.4 us)
        f0, f1, f2 = ep.fn.tolist()
        h = np.array(((0.0, 0.5 * -f2, 0.0 if decouple else 0.5 * f1), (0.5 * f2, 0.0, 0.0 if decouple else 0.5 * -f0),
                      (0.5 * -f1, 0.5 * f0, 0.0)))
        FnC = h @ ep.C
        FnCw = h @ ep.Cw if self._gyro_scale_on else None
        self.kf.P = ws.propagate_epoch(
            self.kf.P, decouple, self._gyro_scale_on, self._accel_scale_on, math.exp(-T / cfg.gyro_bias_tau_s),
            math.exp(-T / cfg.accel_bias_tau_s), math.exp(-T / cfg.scale_tau_s), c, s_, qvw, self.mag_ready, q_h,
            FnC, FnCw)

    def _setup_propagation(self) -> None:
        cfg = self.cfg
        self._I = np.eye(N_STATES)
        self._I3 = np.eye(3)
        self._Phi = np.eye(N_STATES)
        self._diag = np.diag_indices(N_STATES)
        self._gm_idx = np.r_[SL.gyro_bias, SL.accel_bias, SL.gyro_scale, SL.accel_scale]
        q = np.zeros(N_STATES)  # continuous-time noise rates (per second)
        q[SL.att] = (cfg.gyro_arw_dps_sqrt_hz * DEG) ** 2
        q[SL.vel] = cfg.accel_vrw_m_s2_sqrt_hz**2
        q[SL.gyro_bias] = (cfg.gyro_bias_rw_dps_sqrt_s * DEG) ** 2
        q[SL.accel_bias] = cfg.accel_bias_rw_m_s2_sqrt_s**2
        q[SL.mag_hard_iron] = cfg.hard_iron_rw_uT_sqrt_s**2
        q[SL.mag_field] = cfg.field_rw_uT_sqrt_s**2
        self._Qrate = q
        if self._compiled:  # the buffers of the per-epoch C calls
            blocks = (SL.pos, SL.vel, SL.att, SL.gyro_bias, SL.accel_bias, SL.gyro_scale, SL.accel_scale, SL.v_walk,
                      SL.mag_hard_iron, SL.mag_field)
            if [b.stop - b.start for b in blocks] != [3] * 9 + [2]:  # gc_propagate_epoch's block sizes
                raise RuntimeError("the compiled propagation expects 3-state blocks and a 2-state mag_field")
            lay = [b.start for b in blocks]
            self._ws = _core.Workspace(N_STATES, lay, q, (*self.w_ie_n.tolist(), self.g, self.nominal_dt,
                                            1.0 if self._gyro_scale_on else 0.0, 1.0 if self._accel_scale_on else 0.0))
            self._Phi = self._ws.Phi  # written by the C: the Phi of the last propagation, as on the Python core
            self._cut = np.array([0.0, 0.5 * self.nominal_dt, cfg.epoch_s])  # _drain's epoch end, half, epoch_s

    # ------------------------------------------------------------------ constraints helpers
    def start_window(self, kind: str, t_s: float) -> None:
        """Start a constraint window: clone the position, restart the velocity statistics."""
        self.r_clone = np.array(self.r_n)
        self.kf.clone(SL.r_clone, SL.pos)
        self._window_kind = kind
        self._window_t0 = t_s
        if self._v_n > 2:
            mean = self._v_sum / self._v_n
            var = np.maximum(self._v_sq / self._v_n - mean**2, 0.0)
            self.window_velocity_std_m_s = float(np.sqrt(var[:2].sum()))
        self._v_sum[:] = 0.0
        self._v_sq[:] = 0.0
        self._v_n = 0

    def init_mag(self, fit, m_b: np.ndarray, C_nb: np.ndarray, yaw_off_rad: float | None = None) -> None:
        """Start using the magnetometer: set hard iron and field, re-reference heading to magnetic
        north, forget the (meaningless so far) heading and its correlations. The heading offset is
        ``yaw_off_rad`` (the settled one, constraints.Magnetometer), else that of the reading ``m_b``
        taken at attitude ``C_nb``."""
        self.hard_iron = fit.hard_iron_uT.copy()
        if yaw_off_rad is None:
            yaw_off_rad = heading_offset_rad(m_b - self.hard_iron, C_nb)
        self._rotate_nav(-yaw_off_rad)
        B_d = fit.field_down_uT
        B_h = math.sqrt(max(fit.field_uT**2 - B_d**2, 1.0))
        self.field_nd = np.array([B_h, B_d])
        w, V = np.linalg.eigh(fit.cov_uT2 + np.eye(3) * 0.5**2)
        cov_h = (V * np.minimum(w, 100.0**2)) @ V.T  # cap the unobservable direction at 100 uT
        self.kf.reset_block(SL.mag_hard_iron, cov_h)
        P = self.kf.P
        self.kf.reset_block(SL.mag_field, np.diag([2.0**2, 3.0**2]))
        if fit.field_down_sigma_uT is not None:
            # B_down came from a prior, not the data: it and h along down share that error
            iD = SL.mag_field.start + 1
            P[iD, iD] = 3.0**2 + fit.field_down_sigma_uT**2
            P[SL.mag_hard_iron, iD] = fit.cov_h_down_uT2
            P[iD, SL.mag_hard_iron] = fit.cov_h_down_uT2
        # The new reference's heading error (mag_init_heading_sigma_deg, 1 sigma) is one rotation of every n-frame vector
        # that was turned to it: psi_D about down, so dv = psi_D (-v_E, v_N, 0) for the velocity, the
        # position, v_walk and the clone; the old heading and its correlations are forgotten.
        # Measured against forgetting only the heading (Tyrex 20 walks): median RMS 0.054 -> 0.053,
        # worst 0.250 -> 0.239 deg/s, axes later than 60 s 9 -> 8; hard simulator (seeds 1-24) the
        # same within noise
        iz = SL.att.start + 2
        J = np.zeros(N_STATES)
        for sl, vec in ((SL.vel, self.v_n), (SL.pos, self.r_n), (SL.v_walk, self.v_walk), (SL.r_clone, self.r_clone)):
            J[sl.start] = -vec[1]
            J[sl.start + 1] = vec[0]
        J[iz] = 1.0
        P[iz, :] = 0.0
        P[:, iz] = 0.0
        P += (self.cfg.mag_init_heading_sigma_deg * DEG) ** 2 * np.outer(J, J)
        self.kf.consider[SL.mag_hard_iron] = False
        self.kf.consider[SL.mag_field] = False
        self.mag_ready = True
        self.heading_check.reset()

    def drop_mag(self, t_s: float) -> None:
        """Forget the field model (persistently refused) and learn the hard iron again."""
        self._records.append(UpdateRecord(t_s, "mag", (), (), math.nan, 0, (), False,
                                    "mag model dropped: persistently rejected, relearning hard iron"))
        self.mag_ready = False
        self.heading_check.reset()
        self.mag_collector.clear()
        self.kf.reset_block(SL.mag_hard_iron, np.zeros((3, 3)))
        self.kf.reset_block(SL.mag_field, np.zeros((2, 2)))
        self.kf.consider[SL.mag_hard_iron] = True
        self.kf.consider[SL.mag_field] = True
        self.n_mag_resets += 1

    def _rotate_nav(self, yaw: float) -> None:
        """Rotate the navigation frame about down by ``yaw`` (a new heading reference)."""
        c, s = math.cos(yaw), math.sin(yaw)
        Rz = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
        self.q_nb = quat_normalize(quat_mul(dcm_to_quat(Rz), self.q_nb))
        self.v_n = list(Rz @ np.array(self.v_n))
        self.r_n = list(Rz @ np.array(self.r_n))
        self.v_walk = Rz @ self.v_walk
        self.r_clone = Rz @ self.r_clone
        T = np.eye(N_STATES)
        for sl in (SL.pos, SL.vel, SL.att, SL.v_walk, SL.r_clone):
            T[sl, sl] = Rz
        self.kf.transform(T)

    # ------------------------------------------------------------------ closed-loop injection
    def _inject(self, dx: np.ndarray) -> None:
        d = dx[SL.pos]
        self.r_n = [self.r_n[0] + d[0], self.r_n[1] + d[1], self.r_n[2] + d[2]]
        d = dx[SL.vel]
        self.v_n = [self.v_n[0] + d[0], self.v_n[1] + d[1], self.v_n[2] + d[2]]
        psi = dx[SL.att]
        self.q_nb = quat_normalize(quat_mul(quat_from_rotvec(psi[0], psi[1], psi[2]), self.q_nb))
        self.bg = self.bg + dx[SL.gyro_bias]
        self.ba = self.ba + dx[SL.accel_bias]
        self.sg = self.sg + dx[SL.gyro_scale]
        self.sa = self.sa + dx[SL.accel_scale]
        self.v_walk = self.v_walk + dx[SL.v_walk]
        self.r_clone = self.r_clone + dx[SL.r_clone]
        if self.mag_ready:
            self.hard_iron = self.hard_iron + dx[SL.mag_hard_iron]
            self.field_nd = self.field_nd + dx[SL.mag_field]
            self.heading_check.correct(float(dx[SL.att.start + 2]))


def run_calibrator(t_s, gyro_rad_s, accel_m_s2, mag_uT=None, config: CalibratorConfig | None = None,
                   chunk: int = 4096) -> list[CalibrationState]:
    """Convenience: run over whole arrays and return every epoch's state (records included)."""
    cal = Calibrator(config)
    out: list[CalibrationState] = []
    n = len(t_s)
    for i in range(0, n, chunk):
        sl = slice(i, min(n, i + chunk))
        out.extend(cal.push(t_s[sl], gyro_rad_s[sl], accel_m_s2[sl], None if mag_uT is None else mag_uT[sl]))
    out.extend(cal.finish())
    return out
