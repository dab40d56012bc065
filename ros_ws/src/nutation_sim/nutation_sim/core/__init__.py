"""The physics of nutation-sim, importable without rclpy (numpy, and scipy where a
computation needs it, imported inside that function so that importing the core stays
fast).

* :mod:`~nutation_sim.core.params`: :class:`DamperParameters`, SI values and the
  paper's groups, validated.
* :mod:`~nutation_sim.core.models`: right-hand sides of the "paper" and "coupled"
  models, energy, angular momentum, nutation angle.
* :mod:`~nutation_sim.core.analytic`: :class:`DynamicGroups`, the quartic, its roots
  (vectorised), t_hat, the paper's approximations, the exact linear response,
  :func:`predict`.
* :mod:`~nutation_sim.core.integrator`: the Dormand-Prince stepper,
  :class:`Simulator` (stepping, end stops, impulses) and :func:`simulate` (batch).
* :mod:`~nutation_sim.core.telemetry`: :class:`Telemetry`, the one columnar time
  series (numpy arrays per field, units stated once) every part of the suite uses.
* :mod:`~nutation_sim.core.attitude`: quaternion helpers (scalar last).
* :mod:`~nutation_sim.core.gyro`: a flight-like rate gyro (:class:`GyroSpec`,
  :class:`Gyro`), Allan deviation, and the accelerometer's specific force.
* :mod:`~nutation_sim.core.effector`, :mod:`~nutation_sim.core.rigid_body`,
  :mod:`~nutation_sim.core.cosim`: the co-simulation's rail effector, host body
  and lockstep loop.

The names below are the package's public API; everything else is reached through
its submodule (``nutation_sim.core.models.coupled_rhs``, ...).
"""

from nutation_sim.core.analytic import (
    DynamicGroups,
    Prediction,
    damping_time,
    damping_times,
    linear_response,
    linear_roots,
    nutation_root,
    optimal_omega_n,
    predict,
    quartic_coefficients,
)
from nutation_sim.core.gyro import (
    Gyro,
    GyroSpec,
)
from nutation_sim.core.integrator import (
    InitialState,
    Simulator,
    simulate,
)
from nutation_sim.core.params import (
    DamperParameters,
    Model,
    Mount,
)
from nutation_sim.core.telemetry import (
    Telemetry,
)

__all__ = [
    "DamperParameters",
    "DynamicGroups",
    "Gyro",
    "GyroSpec",
    "InitialState",
    "Model",
    "Mount",
    "Prediction",
    "Simulator",
    "Telemetry",
    "damping_time",
    "damping_times",
    "linear_response",
    "linear_roots",
    "nutation_root",
    "optimal_omega_n",
    "predict",
    "quartic_coefficients",
    "simulate",
]
