"""Time integration of the damper models, with end stops, impulses and torques.

* :mod:`~nutation_sim.core.integrator.stepper`: the Dormand-Prince 5(4) pair on
  plain floats, its dense output and step-size control.
* :mod:`~nutation_sim.core.integrator.state`: :class:`InitialState`,
  :class:`SimState`, :class:`Derived` and the DamperState contact/status codes.
* :mod:`~nutation_sim.core.integrator.simulator`: :class:`Simulator`, the stepping
  object a ROS node drives (end stops, pinning, impulses, failure handling).
* :mod:`~nutation_sim.core.integrator.batch`: :func:`simulate`, a whole scenario
  into a :class:`~nutation_sim.core.telemetry.Telemetry`.
"""

from nutation_sim.core.integrator.batch import simulate
from nutation_sim.core.integrator.simulator import Simulator
from nutation_sim.core.integrator.state import (
    CONTACT_LOWER,
    CONTACT_NONE,
    CONTACT_UPPER,
    STATUS_DIVERGED,
    STATUS_END_STOP,
    STATUS_INPUT_REJECTED,
    STATUS_OK,
    STATUS_PINNED,
    STATUS_TORQUE_ACTIVE,
    Derived,
    InitialState,
    SimState,
)

__all__ = [
    "CONTACT_LOWER",
    "CONTACT_NONE",
    "CONTACT_UPPER",
    "STATUS_DIVERGED",
    "STATUS_END_STOP",
    "STATUS_INPUT_REJECTED",
    "STATUS_OK",
    "STATUS_PINNED",
    "STATUS_TORQUE_ACTIVE",
    "Derived",
    "InitialState",
    "SimState",
    "Simulator",
    "simulate",
]
