"""QoS profiles as rosbag2 stores them, without rclpy.

rosbag2 keeps the QoS profiles a topic's publishers offered in two places: the
MCAP channel metadata ``offered_qos_profiles`` (always a YAML string) and
``metadata.yaml`` (a YAML string up to metadata version 8, a YAML sequence from
version 9). Versions up to 8 spell policies as the rmw enum integers, version 9
as lower-case names (``keep_last``, ``reliable``, ``transient_local``...). This
module reads both spellings and writes the version-9 one.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import yaml

from nutation_sim.bag.errors import BagMetadataError

__all__ = ["Qos", "dump_qos_list", "dump_qos_string", "parse_qos"]

# rmw enum values (rmw/types.h) in the order of their integer codes.
_HISTORY = ("system_default", "keep_last", "keep_all", "unknown")
_RELIABILITY = ("system_default", "reliable", "best_effort", "unknown", "best_available")
_DURABILITY = ("system_default", "transient_local", "volatile", "unknown", "best_available")
_LIVELINESS = (
    "system_default",
    "automatic",
    "manual_by_node",
    "manual_by_topic",
    "unknown",
    "best_available",
)

#: rmw's RMW_DURATION_INFINITE as rosbag2 writes it, (sec, nsec).
DURATION_INFINITE = (9223372036, 854775807)
#: RMW_DURATION_UNSPECIFIED.
DURATION_UNSPECIFIED = (0, 0)


@dataclass(frozen=True)
class Qos:
    """One offered QoS profile; policies are rmw's lower-case names, durations (sec, nsec)."""

    history: str = "keep_last"
    depth: int = 10
    reliability: str = "reliable"
    durability: str = "volatile"
    deadline: tuple[int, int] = DURATION_UNSPECIFIED
    lifespan: tuple[int, int] = DURATION_UNSPECIFIED
    liveliness: str = "automatic"
    liveliness_lease_duration: tuple[int, int] = DURATION_UNSPECIFIED
    avoid_ros_namespace_conventions: bool = False

    @classmethod
    def latched(cls) -> Qos:
        """Reliable, transient-local, depth 1: a topic late joiners still receive."""
        return cls(depth=1, durability="transient_local")

    @classmethod
    def sensor_data(cls, depth: int = 5) -> Qos:
        """Best effort, volatile: rclpy's ``qos_profile_sensor_data``."""
        return cls(depth=depth, reliability="best_effort")

    def to_dict(self) -> dict[str, Any]:
        """The version-9 mapping, in rosbag2's key order."""
        return {
            "history": self.history,
            "depth": self.depth,
            "reliability": self.reliability,
            "durability": self.durability,
            "deadline": {"sec": self.deadline[0], "nsec": self.deadline[1]},
            "lifespan": {"sec": self.lifespan[0], "nsec": self.lifespan[1]},
            "liveliness": self.liveliness,
            "liveliness_lease_duration": {
                "sec": self.liveliness_lease_duration[0],
                "nsec": self.liveliness_lease_duration[1],
            },
            "avoid_ros_namespace_conventions": self.avoid_ros_namespace_conventions,
        }


def _policy(item: Mapping[str, Any], key: str, names: tuple[str, ...]) -> str:
    value = item.get(key, "system_default")
    if isinstance(value, bool):
        raise BagMetadataError(f"QoS policy {key!r} is a boolean, expected a name or an integer")
    if isinstance(value, int):
        return names[value] if 0 <= value < len(names) else "unknown"
    if isinstance(value, str):
        value = value.lower()
        return value if value in names else "unknown"
    raise BagMetadataError(f"QoS policy {key!r} has an unreadable value {value!r}")


def _duration(item: Mapping[str, Any], key: str) -> tuple[int, int]:
    value = item.get(key, {"sec": 0, "nsec": 0})
    if not isinstance(value, Mapping):
        raise BagMetadataError(f"QoS duration {key!r} is not a mapping of sec and nsec")
    sec, nsec = value.get("sec", 0), value.get("nsec", 0)
    if not isinstance(sec, int) or not isinstance(nsec, int):
        raise BagMetadataError(f"QoS duration {key!r} has non-integer sec/nsec")
    return (sec, nsec)


def parse_qos(value: object) -> list[Qos]:
    """Profiles from a YAML string (any metadata version) or an already-loaded sequence."""
    if value is None or value == "" or value == []:
        return []
    if isinstance(value, str):
        try:
            value = yaml.safe_load(value)
        except yaml.YAMLError as exc:
            raise BagMetadataError(f"offered_qos_profiles is not valid YAML: {exc}") from None
        if value is None:
            return []
    if not isinstance(value, Sequence) or isinstance(value, str):
        raise BagMetadataError("offered_qos_profiles is not a sequence of QoS profiles")
    profiles = []
    for item in value:
        if not isinstance(item, Mapping):
            raise BagMetadataError("an offered QoS profile is not a mapping")
        depth = item.get("depth", 0)
        if not isinstance(depth, int):
            raise BagMetadataError("QoS depth is not an integer")
        profiles.append(
            Qos(
                history=_policy(item, "history", _HISTORY),
                depth=depth,
                reliability=_policy(item, "reliability", _RELIABILITY),
                durability=_policy(item, "durability", _DURABILITY),
                deadline=_duration(item, "deadline"),
                lifespan=_duration(item, "lifespan"),
                liveliness=_policy(item, "liveliness", _LIVELINESS),
                liveliness_lease_duration=_duration(item, "liveliness_lease_duration"),
                avoid_ros_namespace_conventions=bool(
                    item.get("avoid_ros_namespace_conventions", False)
                ),
            )
        )
    return profiles


def dump_qos_list(profiles: Sequence[Qos]) -> list[dict[str, Any]]:
    """The version-9 ``metadata.yaml`` form: a sequence of mappings."""
    return [p.to_dict() for p in profiles]


def dump_qos_string(profiles: Sequence[Qos]) -> str:
    """The MCAP channel-metadata form: the same sequence as a YAML string."""
    if not profiles:
        return ""
    text: str = yaml.safe_dump(dump_qos_list(profiles), sort_keys=False, default_flow_style=False)
    return text.rstrip("\n")
