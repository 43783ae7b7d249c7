"""The estimates CSV (design.md's contract): one row per calibrator epoch, biases and sigmas in rad/s.

``write_estimates_csv`` writes a whole replay (``app.replay.ReplayResult``); ``EstimatesCsvWriter``
is the live pipeline's listener that writes the same rows as the epochs arrive.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from drivers.errors import GyrocalError
from estimator.types import CalibrationState

from .listener import Listener

if TYPE_CHECKING:
    from .replay import ReplayResult

__all__ = ["ESTIMATE_COLUMNS", "write_estimates_csv", "format_estimate_row", "EstimatesCsvWriter"]

ESTIMATE_COLUMNS = [
    "t", "bias_x", "bias_y", "bias_z", "sigma_x", "sigma_y", "sigma_z",
    "scale_x", "scale_y", "scale_z", "published_x", "published_y", "published_z",
    "motion", "active", "mag_calibrated",
]


def write_estimates_csv(path, res: ReplayResult) -> None:
    """The estimates CSV contract (design.md): rad/s, one row per epoch (20 per second of data)."""
    with open(path, "w", encoding="utf-8", newline="\n") as f:
        f.write(",".join(ESTIMATE_COLUMNS) + "\n")
        t = res.t_s.tolist()
        b, sg, sc, p = res.bias_rad_s.tolist(), res.sigma_rad_s.tolist(), res.scale.tolist(), res.published.tolist()
        for k in range(len(t)):
            f.write(
                f"{t[k]!r},{b[k][0]!r},{b[k][1]!r},{b[k][2]!r},{sg[k][0]!r},{sg[k][1]!r},{sg[k][2]!r},"
                f"{sc[k][0]!r},{sc[k][1]!r},{sc[k][2]!r},{int(p[k][0])},{int(p[k][1])},{int(p[k][2])},"
                f"{res.motion[k]},{res.active[k]},{int(res.mag_calibrated[k])}\n"
            )


def format_estimate_row(s: CalibrationState) -> str:
    """One row in ``ESTIMATE_COLUMNS`` layout, formatted as ``write_estimates_csv`` does."""
    b, sg, sc, p = s.gyro_bias_rad_s, s.gyro_bias_sigma_rad_s, s.gyro_scale, s.published
    return (f"{float(s.t_s)!r},{float(b[0])!r},{float(b[1])!r},{float(b[2])!r},"
            f"{float(sg[0])!r},{float(sg[1])!r},{float(sg[2])!r},"
            f"{float(sc[0])!r},{float(sc[1])!r},{float(sc[2])!r},{int(p[0])},{int(p[1])},{int(p[2])},"
            f"{s.motion},{'+'.join(s.active)},{int(s.mag_calibrated)}\n")


class EstimatesCsvWriter(Listener):
    """Writes every calibrator epoch to an estimates CSV (the replay layout). Wrap it in a
    ``ThreadedListener`` so that the disk never stalls the calibrator."""

    def __init__(self, path) -> None:
        self.path = path
        try:
            self._f = open(path, "w", encoding="utf-8", newline="\n")
        except OSError as err:
            raise GyrocalError(f"{path}: cannot write estimates ({err.strerror or err})") from err
        self._f.write(",".join(ESTIMATE_COLUMNS) + "\n")
        self.rows = 0

    def on_state(self, state: CalibrationState) -> None:
        self._f.write(format_estimate_row(state))
        self.rows += 1

    def stop(self) -> None:
        if not self._f.closed:
            self._f.close()
