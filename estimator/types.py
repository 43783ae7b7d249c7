"""What the estimator gives out: per-update diagnostic records and per-epoch calibration states.

The view and the recorder show these records; nothing else is invented for display (design.md).
"""

from __future__ import annotations

from dataclasses import dataclass, field

__all__ = ["UpdateRecord", "CalibrationState", "MOTION_STATES", "CONSTRAINTS"]

MOTION_STATES = ("static", "quasi_static", "walking", "high_dynamics")
CONSTRAINTS = (
    "zero_rate",        # static: the gyro measures its bias directly (beyond the paper)
    "pseudo_position",  # level 1: r = anchor (constant), re-anchored at each window
    "pseudo_velocity",  # level 1: v = v_walk (= 0 when still)
    "stride",           # level 1, beyond the paper: displacement over one stride = v_walk * T
    "walk_level",       # v_walk vertical = 0 (flat walking) and v_walk = 0 when still
    "accel_tight",      # level 2: specific force
    "accel_loose",      # level 2: accelerometer roll/pitch (tilt)
    "mag",              # level 2: magnetometer vector (heading) with learnt hard iron
)


@dataclass(frozen=True, slots=True)
class UpdateRecord:
    """One filter update: which constraint, its innovation, variance, NIS, R, and the verdict."""

    t_s: float
    constraint: str
    innovation: tuple[float, ...]
    innovation_var: tuple[float, ...]   # diagonal of S = H P H^T + R
    nis: float                          # normalised innovation squared nu^T S^-1 nu
    dof: int
    R_diag: tuple[float, ...]
    accepted: bool
    reason: str                         # "ok", "gate: NIS 41.2 > 16.3", "mag disturbed", ...


@dataclass(frozen=True, slots=True)
class CalibrationState:
    """The calibrator's output at the end of one output epoch (``CalibratorConfig.epoch_s``: 10 per
    second of data by default)."""

    t_s: float
    gyro_bias_rad_s: tuple[float, float, float]
    gyro_bias_sigma_rad_s: tuple[float, float, float]
    gyro_scale: tuple[float, float, float]            # scale-factor error (unitless)
    gyro_scale_sigma: tuple[float, float, float]
    accel_bias_m_s2: tuple[float, float, float]
    q_nb: tuple[float, float, float, float]           # wxyz, body -> NED
    pos_n_m: tuple[float, float, float]
    vel_n_m_s: tuple[float, float, float]
    motion: str                                        # one of MOTION_STATES
    active: tuple[str, ...]                            # constraints used in this epoch
    published: tuple[bool, bool, bool]                 # per axis: passed the evaluation
    published_bias_rad_s: tuple[float, float, float]   # last evaluated (NaN until first)
    mag_calibrated: bool
    mag_hard_iron_uT: tuple[float, float, float] | None
    stride_period_s: float
    records: tuple[UpdateRecord, ...] = field(default=())
