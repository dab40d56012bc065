"""Errors about the suite's data in a bag (its telemetry topics and stored run), as
opposed to the bag's storage (:mod:`nutation_sim.bag.errors`). Both are
:class:`~nutation_sim.errors.BagError` subclasses, so a caller that reports any bag
problem in one line catches them all.

* :class:`TelemetryTopicError`: no usable telemetry topic (none of a telemetry
  type, not the one named, of a wrong type, ambiguous, or without a usable
  sample). Name the topic (``--topic``).
* :class:`RunInfoError`: the bag stores no run parameters, or invalid ones. Give
  them (a parameter file).
"""

from __future__ import annotations

from nutation_sim.errors import BagError

__all__ = ["RunInfoError", "TelemetryTopicError"]


class TelemetryTopicError(BagError):
    """No usable telemetry topic: none of a telemetry type, not the named one, one of
    the wrong type, several candidates (name one), or no message with a usable stamp."""


class RunInfoError(BagError):
    """The bag stores no run info (parameters), or stored run info that is not valid."""
