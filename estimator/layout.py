"""The error-state layout: the ONE table that names every state (name, slice, unit, frame).

Error convention, the same for every state: ``dx = true - estimate``; after an update the estimate is
corrected by ``estimate += dx_hat`` and the error state is reset to zero (closed-loop feedback).
The attitude error ``psi`` (rad, n frame) is the small rotation taking the estimated attitude to the
true one on the navigation side: ``C_nb_true = (I + [psi x]) C_nb_est``; injection is
``q_nb <- exp(psi) (x) q_nb``. Its dynamics are the paper's eq. (4):
``psi' = -omega_in x psi - C_nb (db_g + diag(omega_b) ds_g)``, and
``dv' = -f_n x psi - C_nb (db_a + diag(f_b) ds_a) - 2 omega_ie x dv``, ``dr' = dv``.

Sensor model (paper eqs. 1-3): ``omega_meas = omega_true + b_g + diag(omega_meas) s_g + noise`` (and
likewise for the accelerometer), biases and scale factors first-order Gauss-Markov.

Beyond the paper's 21 states the filter carries:
- ``v_walk``: the walker's stride-averaged velocity (n frame), random walk, so that the displacement
  over one stride can be constrained (r(t1) - r(t0) = v_walk (t1 - t0));
- ``r_clone``: a stochastic clone of the position at the start of the current constraint window
  (stride window while walking, the anchor of the pseudo-position while still);
- ``mag_hard_iron`` (b frame) and ``mag_field`` (the local field in n, north and down components; the
  heading reference is magnetic north, east component zero by definition). These states stay inert
  (zero covariance, never updated) until the magnetometer model is initialised.
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["StateBlock", "LAYOUT", "N_STATES", "SL", "NAMES"]


@dataclass(frozen=True)
class StateBlock:
    name: str
    start: int
    size: int
    unit: str
    frame: str
    doc: str

    @property
    def sl(self) -> slice:
        return slice(self.start, self.start + self.size)


_TABLE: list[tuple[str, int, str, str, str]] = [
    # name,          size, unit,      frame, meaning
    ("pos",             3, "m",       "n", "position error (NED, local level)"),
    ("vel",             3, "m/s",     "n", "velocity error"),
    ("att",             3, "rad",     "n", "attitude error psi (phi-angle, nav side)"),
    ("gyro_bias",       3, "rad/s",   "b", "gyro bias error (Gauss-Markov)"),
    ("accel_bias",      3, "m/s^2",   "b", "accelerometer bias error (Gauss-Markov)"),
    ("gyro_scale",      3, "1",       "b", "gyro scale-factor error (Gauss-Markov)"),
    ("accel_scale",     3, "1",       "b", "accelerometer scale-factor error (Gauss-Markov)"),
    ("v_walk",          3, "m/s",     "n", "stride-averaged walking velocity"),
    ("r_clone",         3, "m",       "n", "position clone at the start of the constraint window"),
    ("mag_hard_iron",   3, "uT",      "b", "magnetometer hard-iron offset"),
    ("mag_field",       2, "uT",      "n", "local magnetic field: north and down components"),
]


def _build() -> tuple[tuple[StateBlock, ...], int]:
    blocks, start = [], 0
    for name, size, unit, frame, doc in _TABLE:
        blocks.append(StateBlock(name, start, size, unit, frame, doc))
        start += size
    return tuple(blocks), start


LAYOUT, N_STATES = _build()
NAMES = tuple(b.name for b in LAYOUT)
if len(set(NAMES)) != len(NAMES):  # pragma: no cover - guards edits of the table
    raise RuntimeError("duplicate state names in the layout table")


class _Slices:
    """Attribute access to the slices: ``SL.gyro_bias`` -> slice(9, 12)."""

    def __init__(self) -> None:
        for b in LAYOUT:
            setattr(self, b.name, b.sl)


SL = _Slices()
PAPER_STATES = 21  # pos .. accel_scale: the paper's states
