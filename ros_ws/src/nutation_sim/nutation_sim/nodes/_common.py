"""Pieces every node shares: running a node, parameter descriptors, message conversion.

Nothing here does physics; it converts between the core's objects and ROS messages
and gives all nodes the same start-up and shutdown behaviour (exit code 0 on SIGINT
and SIGTERM, a one-line error and exit code 2 on bad parameters).
"""

from __future__ import annotations

import math
import signal
import sys
from collections.abc import Callable, Sequence
from typing import Any

import rclpy
from builtin_interfaces.msg import Time as TimeMsg
from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    SetParametersResult,
)
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from nutation_sim.core.params import MODEL_IDS
from nutation_sim.errors import NutationSimError

EXIT_OK = 0
EXIT_BAD_PARAMETERS = 2

# The suite's shared QoS: the latched decay_prediction, and damper_state deep enough
# that a recorder or estimator briefly descheduled on a busy machine catches up
# instead of losing states (213 B each: 1000 of them is nothing).
LATCHED = QoSProfile(
    depth=1,
    history=HistoryPolicy.KEEP_LAST,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
)
STATE_QOS = QoSProfile(depth=1000, history=HistoryPolicy.KEEP_LAST)

# Bounds used where a parameter has no physical upper limit: finite, so that
# rclpy's range check also rejects inf (and NaN, which fails every comparison).
HUGE = 1.0e12


def float_descriptor(
    description: str,
    low: float = 0.0,
    high: float = HUGE,
    *,
    read_only: bool = False,
) -> ParameterDescriptor:
    """A double parameter with an enforced range [low, high]."""
    return ParameterDescriptor(
        description=description,
        floating_point_range=[FloatingPointRange(from_value=low, to_value=high, step=0.0)],
        read_only=read_only,
    )


def int_descriptor(
    description: str, low: int, high: int, *, read_only: bool = False
) -> ParameterDescriptor:
    return ParameterDescriptor(
        description=description,
        integer_range=[IntegerRange(from_value=low, to_value=high, step=1)],
        read_only=read_only,
    )


def string_descriptor(
    description: str, choices: Sequence[str] | None = None, *, read_only: bool = False
) -> ParameterDescriptor:
    text = description if not choices else f"{description} One of: {', '.join(choices)}."
    return ParameterDescriptor(
        description=text,
        additional_constraints=f"one of {list(choices)}" if choices else "",
        read_only=read_only,
    )


def reject_non_finite(params: Sequence[Parameter[Any]]) -> SetParametersResult | None:
    """Reject NaN and inf for every double parameter (ranges catch them too; this
    also covers parameters declared without a range)."""
    for param in params:
        value = param.value
        if isinstance(value, float) and not math.isfinite(value):
            return SetParametersResult(
                successful=False, reason=f"{param.name} must be finite, got {value}"
            )
    return None


def time_msg(seconds: float) -> TimeMsg:
    """builtin_interfaces/Time from seconds (non-negative) [s]."""
    total_ns = round(seconds * 1e9)
    sec, nanosec = divmod(total_ns, 1_000_000_000)
    return TimeMsg(sec=int(sec), nanosec=int(nanosec))


def time_seconds(stamp: TimeMsg) -> float:
    return float(stamp.sec) + 1e-9 * float(stamp.nanosec)


def all_finite(*values: float) -> bool:
    return all(math.isfinite(v) for v in values)


def run_node(
    factory: Callable[..., Node], args: Sequence[str] | None = None, **node_kwargs: Any
) -> int:
    """Create a node, spin it, and shut down cleanly.

    SIGINT and SIGTERM only set a flag (a handler that raised inside a callback
    could leave a half-written bag); the spin loop sees it within 0.1 s, then the
    node's ``close()`` runs while the context is still valid (its last log lines
    still reach /rosout), and the process exits with code 0. A node may also end
    the loop itself by shutting its context down (the player at the end of a bag).
    Bad parameters end it with a one-line error and exit code 2.
    """
    stop: list[int] = []

    def request_stop(signum: int, _frame: object) -> None:
        stop.append(signum)

    rclpy.init(
        args=list(args) if args is not None else None,
        signal_handler_options=rclpy.signals.SignalHandlerOptions.NO,
    )
    previous = {sig: signal.signal(sig, request_stop) for sig in (signal.SIGINT, signal.SIGTERM)}
    node: Node | None = None
    try:
        try:
            node = factory(**node_kwargs)
        except NutationSimError as exc:
            print(f"[ERROR] {exc}", file=sys.stderr)
            return EXIT_BAD_PARAMETERS
        except rclpy.exceptions.ParameterException as exc:
            print(f"[ERROR] invalid parameter: {exc}", file=sys.stderr)
            return EXIT_BAD_PARAMETERS
        executor = SingleThreadedExecutor(context=node.context)
        executor.add_node(node)
        while not stop and node.context.ok():
            executor.spin_once(timeout_sec=0.1)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
        if node is not None:
            close = getattr(node, "close", None)
            if callable(close):
                close()
            node.destroy_node()
        rclpy.try_shutdown()
    return EXIT_OK


# --- conversions between the core's objects and nutation_msgs ----------------

MODEL_NAMES = {v: k for k, v in MODEL_IDS.items()}


def parameters_to_msg(params: Any) -> Any:
    """core DamperParameters -> nutation_msgs/DamperParameters."""
    from nutation_msgs.msg import DamperParameters as DamperParametersMsg

    return DamperParametersMsg(**params.to_message_fields())


def parameters_from_msg(msg: Any) -> Any:
    """nutation_msgs/DamperParameters -> core DamperParameters (validated).

    Raises the core's ParameterError with the reason when the values are invalid.
    """
    from nutation_sim.core import DamperParameters

    fields = {name: getattr(msg, name) for name in msg.get_fields_and_field_types()}
    return DamperParameters.from_message_fields(fields)


def prediction_to_msg(prediction: Any, stamp: TimeMsg, frame_id: str = "") -> Any:
    """core Prediction -> nutation_msgs/DecayPrediction (never NaN: see
    Prediction.to_message_fields)."""
    from nutation_msgs.msg import DecayPrediction

    fields = prediction.to_message_fields()
    parameters = parameters_to_msg(prediction.parameters)
    del fields["parameters"]
    msg = DecayPrediction(parameters=parameters, **fields)
    msg.header.stamp = stamp
    msg.header.frame_id = frame_id
    return msg
