"""The dynamics node's ``imu`` output: the ``imu.*`` parameters and the gyro they configure.

The gyro model itself is :mod:`nutation_sim.core.gyro` (every term off by default);
``imu.gyro_noise_density`` is its angle random walk and ``imu.gyro_bias.{x,y,z}`` its
turn-on bias. A change of any ``imu.*`` parameter takes effect at once: the gyro
restarts from the current simulation time with a seed derived from ``seed`` and the
number of restarts (deterministic for a given sequence of changes).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from typing import Any

from builtin_interfaces.msg import Time as TimeMsg
from rclpy.node import Node
from rclpy.qos import QoSPresetProfiles
from sensor_msgs.msg import Imu

from nutation_sim.core.gyro import GyroSpec, ImuStream
from nutation_sim.errors import NutationSimError, ParameterError
from nutation_sim.nodes._parameters import Param
from nutation_sim.suite.msgfill import fill_imu, init_imu


def _per_axis(prefix: str, what: str, unit: str, bound: float) -> tuple[Param, ...]:
    """``prefix.x``, ``.y``, ``.z``: float parameters, default 0, within +-``bound``
    [``unit``], described as ``what`` followed by the axis."""
    return tuple(
        Param(f"{prefix}.{a}", 0.0, f"{what}{a} [{unit}]", range=(-bound, bound)) for a in "xyz"
    )


#: imu.* parameters of the flight-like gyro and the accelerometer (units in brackets).
IMU_PARAMETERS = (
    Param(
        "imu.gyro_noise_density",
        0.0,
        "Gyro white-noise density [rad/s/sqrt(Hz)]",
        range=(0.0, 10.0),
    ),
    *_per_axis("imu.gyro_bias", "Gyro bias about ", "rad/s", 10.0),
    Param(
        "imu.bias_instability",
        0.0,
        "Gyro bias instability: stationary sigma of a first-order Gauss-Markov bias [rad/s]",
        range=(0.0, 1.0),
    ),
    Param(
        "imu.bias_correlation_time",
        100.0,
        "Correlation time of the Gauss-Markov bias [s]",
        range=(1e-3, 1e7),
    ),
    Param(
        "imu.rate_random_walk",
        0.0,
        "Gyro rate random walk [rad/s^2/sqrt(Hz)]",
        range=(0.0, 1.0),
    ),
    *_per_axis("imu.scale_factor", "Gyro scale-factor error about ", "ppm", 1e5),
    Param(
        "imu.misalignment",
        [0.0] * 9,
        "Gyro axis misalignment, 3x3 small-angle matrix added to the identity, row-major, "
        "each entry within +-0.1 [rad]",
        range=(-0.1, 0.1),
    ),
    Param("imu.quantization", 0.0, "Gyro output LSB, 0 = none [rad/s]", range=(0.0, 1.0)),
    Param(
        "imu.saturation",
        0.0,
        "Gyro measurement range +-, 0 = unlimited; clipped samples are logged [rad/s]",
        range=(0.0, 1e4),
    ),
    Param(
        "imu.rate",
        0.0,
        "Gyro output rate, 0 = publish_rate; at most publish_rate [Hz]",
        range=(0.0, 1e5),
        read_only=True,
    ),
    Param(
        "imu.timestamp_jitter",
        0.0,
        "Standard deviation of the gyro's sampling instants (stamped as sampled) [s]",
        range=(0.0, 1.0),
    ),
    Param(
        "imu.drop_probability",
        0.0,
        "Probability that a gyro sample is lost [1]",
        range=(0.0, 0.99),
    ),
    Param(
        "imu.accelerometer",
        False,
        "Publish the specific force at imu.position in linear_acceleration (else the "
        "field is marked absent, REP 145)",
    ),
    *_per_axis("imu.position", "IMU mounting point, body ", "m", 1e3),
)
IMU_NAMES = frozenset(p.name for p in IMU_PARAMETERS)
_RESTART_SEED_STRIDE = 1_000_003  # a gyro restart's seed: seed + k * stride


def gyro_spec(values: Mapping[str, Any], restarts: int = 0) -> GyroSpec:
    """The :class:`GyroSpec` of the node's parameters (ParameterError if invalid)."""
    return GyroSpec(
        angle_random_walk=float(values["imu.gyro_noise_density"]),
        bias_instability=float(values["imu.bias_instability"]),
        bias_correlation_time=float(values["imu.bias_correlation_time"]),
        rate_random_walk=float(values["imu.rate_random_walk"]),
        turn_on_bias=tuple(float(values[f"imu.gyro_bias.{a}"]) for a in "xyz"),  # type: ignore[arg-type]
        scale_factor=tuple(float(values[f"imu.scale_factor.{a}"]) for a in "xyz"),  # type: ignore[arg-type]
        misalignment=tuple(float(v) for v in values["imu.misalignment"]),  # type: ignore[arg-type]
        quantization=float(values["imu.quantization"]),
        saturation=float(values["imu.saturation"]),
        rate=float(values["imu.rate"]),
        timestamp_jitter=float(values["imu.timestamp_jitter"]),
        drop_probability=float(values["imu.drop_probability"]),
        seed=(int(values["seed"]) + restarts * _RESTART_SEED_STRIDE) % 2**63,
    )


def imu_stream(
    values: Mapping[str, Any], host_rate: float, t0: float, restarts: int = 0
) -> ImuStream:
    """The gyro + accelerometer of the node's parameters, starting at t0 [s]."""
    spec = gyro_spec(values, restarts)
    if spec.rate > host_rate:
        raise ParameterError(
            f"imu.rate ({spec.rate:g} Hz) must not exceed publish_rate ({host_rate:g} Hz)"
        )
    position = tuple(float(values[f"imu.position.{a}"]) for a in "xyz")
    return ImuStream(spec, host_rate, t0=t0, position=position)


class ImuOutput:
    """The ``imu`` topic of a node integrating the body: the gyro stream of the
    node's ``imu.*`` parameters, its restarts, and one reused sensor_msgs/Imu.

    Args:
        node: the node (publisher and logger).
        values: the node's live parameter values.
        rate: the node's output rate [Hz], the gyro's host rate.
        frame_id: frame of the messages.
        publish: ``publish(publisher, msg)``, the node's way of publishing.
    Raises:
        ParameterError: the ``imu.*`` values make no gyro.
    """

    def __init__(
        self,
        node: Node,
        values: Mapping[str, Any],
        rate: float,
        frame_id: str,
        publish: Callable[[Any, Any], None],
    ) -> None:
        self._node = node
        self._values = values
        self._rate = rate
        self._publish = publish
        self.restarts = 0  # gyro restarts after imu.* changes (seeds the next one)
        self.saturated = 0  # gyro samples clipped at imu.saturation
        self.stream = imu_stream(values, rate, 0.0)
        self._msg = init_imu(Imu(), frame_id=frame_id)
        self.publisher = node.create_publisher(Imu, "imu", QoSPresetProfiles.SENSOR_DATA.value)

    def check(self, candidate: Mapping[str, Any]) -> str | None:
        """Why ``candidate`` values make no gyro, or None."""
        try:
            imu_stream(candidate, self._rate, 0.0)
        except NutationSimError as exc:
            return str(exc)
        return None

    def restart(self, t_now: float) -> None:
        """A new gyro from the current ``imu.*`` values, starting at ``t_now`` [s]."""
        self.restarts += 1
        self.stream = imu_stream(self._values, self._rate, t_now, self.restarts)

    def reset(self) -> None:
        """The gyro starts over at time 0 (same seed sequence)."""
        self.stream = imu_stream(self._values, self._rate, 0.0, self.restarts)

    def publish(
        self,
        sim_time: float,
        state: Any,
        sim: Any,
        stamp: Callable[[float], TimeMsg],
    ) -> None:
        """Publish the gyro samples due by ``sim_time`` [s] (every step unless
        ``imu.rate`` is lower or samples are dropped), with the specific force at
        ``imu.position`` when ``imu.accelerometer`` is on (the body origin's
        acceleration included: 0 on a pivot, the slider's reaction when free) and
        REP 145 covariances; ``sim`` is the core Simulator, ``state`` its state."""
        stream = self.stream
        accelerometer = bool(self._values["imu.accelerometer"])
        origin = sim.origin_acceleration() if accelerometer else (0.0, 0.0, 0.0)
        samples = stream.step(sim_time, state.rates, sim.rate_derivative(), origin)
        sigma = math.sqrt(stream.gyro.spec.rate_variance(stream.gyro.rate))
        for sample in samples:
            if sample.saturated:
                self.saturated += 1
                self._node.get_logger().warning(
                    f"gyro saturated at imu.saturation ({self.saturated} samples so far)",
                    throttle_duration_sec=5.0,
                )
            msg = fill_imu(
                self._msg,
                stamp(sample.t),
                quaternion=state.quaternion,
                angular_velocity=sample.gyro,
                sigma=sigma,
                linear_acceleration=sample.specific_force if accelerometer else None,
            )
            self._publish(self.publisher, msg)
