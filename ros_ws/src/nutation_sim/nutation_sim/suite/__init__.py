"""The suite's own data on top of the bag layer, without rclpy.

* :mod:`~nutation_sim.suite.msgfill`: the one place the fields of the suite's
  outgoing DamperState, Imu and DecayEstimate messages are set;
* :mod:`~nutation_sim.suite.writer`: those messages as CDR and bags in the suite's
  recording format (what ``nutation-sim simulate`` writes);
* :mod:`~nutation_sim.suite.telemetry`: a suite bag read back as
  :class:`~nutation_sim.core.telemetry.Telemetry`, slider states and the stored run;
* :mod:`~nutation_sim.suite.errors`: what can be wrong with that data.

The names below are imported from their submodules on first use, so that a
node needing only :mod:`~nutation_sim.suite.msgfill` does not load the bag reader.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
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

#: Public name -> the submodule that defines it.
_EXPORTS = {
    "RunInfoError": "errors",
    "TelemetryTopicError": "errors",
    "read_body_rates": "telemetry",
    "read_damper_states": "telemetry",
    "read_rates": "telemetry",
    "read_slider_states": "telemetry",
    "read_stored_run": "telemetry",
    "read_telemetry": "telemetry",
    "require_stored_run": "telemetry",
}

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


def __getattr__(name: str) -> Any:
    """Import the submodule that defines ``name`` on first use (PEP 562)."""
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(f"{__name__}.{module}"), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted({*globals(), *__all__})
