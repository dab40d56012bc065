"""Basilisk (``bsk`` from PyPI, AVS Lab) as a host of the damper (no rclpy here).

- :mod:`~nutation_sim.hosts.basilisk.hub`: the hub adapter. :class:`BasiliskHub`, a
  ``Spacecraft`` hub alone stepped in lockstep under an external wrench;
  :class:`BasiliskPlant`, the same behind the shared lockstep host (the
  ``basilisk_host`` node's core); :func:`cosimulate_basilisk`, that lockstep without
  ROS; the import helpers and the MRP <-> quaternion conversions.
- :mod:`~nutation_sim.hosts.basilisk.reference`: :class:`BasiliskReference`, the
  peer's monolithic model (the hub with Basilisk's own
  ``linearTranslationOneDOFStateEffector``), and its telemetry :class:`ReferenceRun`.

Basilisk is an optional extra (``make setup BASILISK=1``): importing this package does
not import it; building a simulation does, and raises
:class:`BasiliskUnavailableError` when it is missing.
"""

from __future__ import annotations

from nutation_sim.hosts.basilisk.hub import (
    ACCELERATIONS,
    INSTALL_HINT,
    BasiliskHub,
    BasiliskPlant,
    BasiliskUnavailableError,
    HubMotion,
    HubSpec,
    basilisk_version,
    cosimulate_basilisk,
    import_basilisk,
    mrp_to_quaternion,
    quaternion_to_mrp,
)
from nutation_sim.hosts.basilisk.reference import (
    SLIDER_INERTIA_FRACTION,
    BasiliskReference,
    ReferenceRun,
)

__all__ = [
    "ACCELERATIONS",
    "INSTALL_HINT",
    "SLIDER_INERTIA_FRACTION",
    "BasiliskHub",
    "BasiliskPlant",
    "BasiliskReference",
    "BasiliskUnavailableError",
    "HubMotion",
    "HubSpec",
    "ReferenceRun",
    "basilisk_version",
    "cosimulate_basilisk",
    "import_basilisk",
    "mrp_to_quaternion",
    "quaternion_to_mrp",
]
