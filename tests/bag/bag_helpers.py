"""Helpers for the bag-layer tests: message factories and a bag builder."""

from __future__ import annotations

import os
import random
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np

from nutation_sim.bag import BagWriter, Qos, SchemaStore

REPO_ROOT = Path(__file__).resolve().parents[2]
VENV_PREFIX = Path("/tmp/exp/venv")
NUTATION_MSGS_INSTALL = REPO_ROOT / "ros_ws" / "install" / "nutation_msgs"
NUTATION_MSGS_SRC = REPO_ROOT / "ros_ws" / "src" / "nutation_msgs"

STRING = "std_msgs/msg/String"
VECTOR3_STAMPED = "geometry_msgs/msg/Vector3Stamped"
IMU = "sensor_msgs/msg/Imu"
DAMPER_STATE = "nutation_msgs/msg/DamperState"


def prefixes() -> list[Path]:
    env = [Path(p) for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]
    if not env and VENV_PREFIX.is_dir():
        env = [VENV_PREFIX]
    return env


class Messages:
    """Real CDR messages serialised with rosbags, deterministic from a seed."""

    def __init__(self, typestore: Any) -> None:
        self.ts = typestore
        t = typestore.types
        self._time = t["builtin_interfaces/msg/Time"]
        self._header = t["std_msgs/msg/Header"]
        self._vec = t["geometry_msgs/msg/Vector3"]
        self._quat = t["geometry_msgs/msg/Quaternion"]
        self._string = t[STRING]
        self._v3s = t[VECTOR3_STAMPED]
        self._imu = t[IMU]
        self._state = t[DAMPER_STATE]

    def header(self, i: int, frame: str = "body") -> Any:
        return self._header(
            stamp=self._time(sec=i // 100, nanosec=(i % 100) * 10_000_000), frame_id=frame
        )

    def string(self, i: int) -> bytes:
        data = bytes(self.ts.serialize_cdr(self._string(data=f"hello nutation {i}"), STRING))
        return data

    def vector3_stamped(self, i: int) -> bytes:
        msg = self._v3s(header=self.header(i), vector=self._vec(x=0.1 * i, y=-1.0, z=1e-9 * i))
        data = bytes(self.ts.serialize_cdr(msg, VECTOR3_STAMPED))
        return data

    def imu(self, i: int) -> bytes:
        rng = np.random.default_rng(i)
        msg = self._imu(
            header=self.header(i, "imu_link"),
            orientation=self._quat(x=0.0, y=0.0, z=float(np.sin(i * 1e-3)), w=1.0),
            orientation_covariance=rng.normal(size=9),
            angular_velocity=self._vec(x=3.0, y=float(rng.normal()), z=float(rng.normal())),
            angular_velocity_covariance=np.zeros(9),
            linear_acceleration=self._vec(x=0.0, y=0.0, z=9.81),
            linear_acceleration_covariance=np.full(9, -1.0),
        )
        data = bytes(self.ts.serialize_cdr(msg, IMU))
        return data

    def damper_state(self, i: int) -> bytes:
        v = self._vec
        msg = self._state(
            header=self.header(i),
            model=1,
            p=3.0,
            q=0.01 * np.cos(i * 0.1),
            r=0.01 * np.sin(i * 0.1),
            y=1e-3 * np.sin(i * 0.3),
            y_dot=1e-3 * np.cos(i * 0.3),
            orientation=self._quat(x=0.0, y=0.0, z=0.0, w=1.0),
            spin_axis=v(x=1.0, y=0.0, z=0.0),
            nutation_angle=0.01,
            spin_axis_offset=1e-4,
            energy=12.5,
            angular_momentum=4.2,
            angular_momentum_body=v(x=4.2, y=0.0, z=0.0),
            external_torque=v(x=0.0, y=0.0, z=0.0),
            contact=0,
            contact_count=0,
            status=0,
        )
        data = bytes(self.ts.serialize_cdr(msg, DAMPER_STATE))
        return data


def random_payload(i: int, rng: random.Random | None = None) -> bytes:
    """Random bytes of a length that varies with i (0 included), reproducible."""
    r = rng or random.Random(i)
    return bytes(r.getrandbits(8) for _ in range(r.randrange(0, 300)))


Written = list[tuple[str, int, bytes]]


def write_bag(
    path: Path,
    entries: Iterator[tuple[str, str, int, bytes]] | list[tuple[str, str, int, bytes]],
    *,
    store: SchemaStore,
    **options: Any,
) -> Written:
    """Write (topic, type, log_time_ns, data) entries; return what was written."""
    written: Written = []
    with BagWriter(path, schemas=store, **options) as bag:
        for topic, typ, t, data in entries:
            bag.add_topic(topic, typ, qos=Qos())
            bag.write(topic, data, t)
            written.append((topic, t, data))
    return written
