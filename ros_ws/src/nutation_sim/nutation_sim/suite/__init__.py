"""The suite's own data on top of the bag layer, without rclpy.

* :mod:`~nutation_sim.suite.msgfill`: the one place the fields of the suite's
  outgoing DamperState, Imu and DecayEstimate messages are set;
* :mod:`~nutation_sim.suite.writer`: those messages as CDR and bags in the suite's
  recording format (what ``nutation-sim simulate`` writes);
* :mod:`~nutation_sim.suite.telemetry`: a suite bag read back as
  :class:`~nutation_sim.core.telemetry.Telemetry`, slider states and the stored run;
* :mod:`~nutation_sim.suite.errors`: what can be wrong with that data.
"""

from nutation_sim.suite.errors import RunInfoError, TelemetryTopicError
from nutation_sim.suite.telemetry import (
    read_body_rates,
    read_damper_states,
    read_rates,
    read_slider_states,
    read_stored_run,
    read_telemetry,
    require_stored_run,
)

__all__ = [
    "RunInfoError",
    "TelemetryTopicError",
    "read_body_rates",
    "read_damper_states",
    "read_rates",
    "read_slider_states",
    "read_stored_run",
    "read_telemetry",
    "require_stored_run",
]
