"""Replay a recording through the calibrator: the shared engine of replay, validate, compare, bench."""

from __future__ import annotations

import math
import sys
import time
from collections import Counter
from dataclasses import dataclass, field, replace

import numpy as np

from estimator.calibrator import Calibrator, CalibratorConfig
from estimator.types import CalibrationState

from .io.recording import Recording

__all__ = ["ReplayResult", "replay_recording", "replay_summary", "parse_dps_triplet"]

DEG = math.pi / 180.0


@dataclass
class ReplayResult:
    """Per-epoch estimates as arrays (rad/s), plus counters of the update records."""

    t_s: np.ndarray
    bias_rad_s: np.ndarray
    sigma_rad_s: np.ndarray
    scale: np.ndarray
    published: np.ndarray
    published_bias_rad_s: np.ndarray
    motion: list[str]
    active: list[str]
    mag_calibrated: np.ndarray
    accepted: Counter = field(default_factory=Counter)
    rejected: Counter = field(default_factory=Counter)
    reject_reasons: Counter = field(default_factory=Counter)
    samples: int = 0
    elapsed_s: float = 0.0
    injected_dps: tuple[float, float, float] = (0.0, 0.0, 0.0)
    last_state: CalibrationState | None = None

    @property
    def samples_per_s(self) -> float:
        return self.samples / self.elapsed_s if self.elapsed_s > 0 else math.nan


def parse_dps_triplet(text: str) -> tuple[float, float, float]:
    parts = [p.strip() for p in text.split(",")]
    if len(parts) != 3:
        raise ValueError(f"expected X,Y,Z in deg/s, got {text!r}")
    return tuple(float(p) for p in parts)  # type: ignore[return-value]


def replay_recording(
    rec: Recording,
    *,
    inject_gyro_bias_dps=None,
    config: CalibratorConfig | None = None,
    progress: bool | None = None,
    chunk: int = 2000,
    on_state=None,
) -> ReplayResult:
    """Run the calibrator over a recording; ``on_state(state)`` sees every epoch (records included)."""
    gyro = rec.gyro_rad_s
    inj = (0.0, 0.0, 0.0)
    if inject_gyro_bias_dps is not None:
        inj = tuple(float(v) for v in inject_gyro_bias_dps)
        gyro = gyro + np.asarray(inj) * DEG
    cal = Calibrator(config)
    n = len(rec)
    if progress is None:
        progress = sys.stderr.isatty() and rec.duration_s > 5.0
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=n, unit="sample", unit_scale=True, file=sys.stderr, desc="replay", leave=False)
    states: list[CalibrationState] = []
    acc, rej, why = Counter(), Counter(), Counter()

    def take(batch):
        for s in batch:
            for r in s.records:
                if r.accepted:
                    acc[r.constraint] += 1
                else:
                    rej[r.constraint] += 1
                    why[r.reason.split(":")[0]] += 1
            if on_state is not None:
                on_state(s)
            # keep the per-epoch estimates; the records were counted above (memory stays small)
            states.append(replace(s, records=()) if s.records else s)

    t0 = time.perf_counter()
    mag = rec.mag_uT
    for i in range(0, n, chunk):
        sl = slice(i, min(n, i + chunk))
        take(cal.push(rec.t_s[sl], gyro[sl], rec.accel_m_s2[sl], None if mag is None else mag[sl]))
        if bar is not None:
            bar.update(sl.stop - sl.start)
    take(cal.finish())
    elapsed = time.perf_counter() - t0
    if bar is not None:
        bar.close()
    res = ReplayResult(
        t_s=np.array([s.t_s for s in states]),
        bias_rad_s=np.array([s.gyro_bias_rad_s for s in states]).reshape(-1, 3),
        sigma_rad_s=np.array([s.gyro_bias_sigma_rad_s for s in states]).reshape(-1, 3),
        scale=np.array([s.gyro_scale for s in states]).reshape(-1, 3),
        published=np.array([s.published for s in states], bool).reshape(-1, 3),
        published_bias_rad_s=np.array([s.published_bias_rad_s for s in states]).reshape(-1, 3),
        motion=[s.motion for s in states],
        active=["+".join(s.active) for s in states],
        mag_calibrated=np.array([s.mag_calibrated for s in states], bool),
        accepted=acc,
        rejected=rej,
        reject_reasons=why,
        samples=n,
        elapsed_s=elapsed,
        injected_dps=inj,  # type: ignore[arg-type]
        last_state=states[-1] if states else None,
    )
    return res


def replay_summary(res: ReplayResult) -> dict:
    """The figures of a replay as plain JSON values (deg/s): ``replay --report``, the validate report."""
    last = res.last_state
    return {
        "samples": res.samples,
        "duration_s": float(res.t_s[-1] - res.t_s[0]) if res.t_s.size else 0.0,
        "samples_per_s": res.samples_per_s,
        "injected_gyro_bias_dps": list(res.injected_dps),
        "final_gyro_bias_dps": (res.bias_rad_s[-1] / DEG).tolist(),
        "final_sigma_dps": (res.sigma_rad_s[-1] / DEG).tolist(),
        "published": res.published[-1].tolist(),
        "published_gyro_bias_dps": (res.published_bias_rad_s[-1] / DEG).tolist(),
        "gyro_scale": res.scale[-1].tolist(),
        "mag_calibrated": bool(res.mag_calibrated[-1]),
        "mag_hard_iron_uT": list(last.mag_hard_iron_uT) if last and last.mag_hard_iron_uT else None,
        "motion_fraction": {m: res.motion.count(m) / len(res.motion) for m in sorted(set(res.motion))},
        "updates_accepted": dict(res.accepted),
        "updates_rejected": dict(res.rejected),
        "reject_reasons": dict(res.reject_reasons),
    }
