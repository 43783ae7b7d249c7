"""The walking simulator: ground truth for gyrocal's tests, benchmarks and device emulators.

Pure numpy; randomness only from generators spawned from the ``seed`` argument.

    from estimator.sim import simulate_walk, CONTEXTS, Realism, SimWalk, SensorErrors
    walk = simulate_walk("pocket", 180.0, seed=1)                          # the original walks
    hard = simulate_walk("pocket", 180.0, seed=1, realism=Realism.hard())  # as hard as a real walk

Conventions: body frame = device axes (phones: Android x right, y up the screen, z out of it);
navigation frame = local-level NED; ``q_nb`` Hamilton wxyz body -> NED; a device lying flat screen
up reads specific force (0, 0, +9.81) m/s^2; gyro bias = measured - true rate.
"""

from .errors import SensorErrors
from .motion import LABELS
from .realism import SWITCHES, Realism
from .walk import CONTEXTS, SIM_VERSION, SimWalk, simulate_walk, truth_kinematics

__all__ = ["simulate_walk", "CONTEXTS", "LABELS", "SimWalk", "SensorErrors", "SIM_VERSION", "truth_kinematics",
           "Realism", "SWITCHES"]
