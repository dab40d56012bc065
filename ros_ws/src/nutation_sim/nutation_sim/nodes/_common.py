"""Pieces every node shares: running a node, the suite's QoS, message conversion.

Parameters are declared with :mod:`nutation_sim.nodes._parameters`; what the
recorder and the player share about bags is in :mod:`nutation_sim.nodes._bag_support`.

Nothing here does physics; it converts between the core's objects and ROS messages
and gives all nodes the same start-up and shutdown behaviour (exit code 0 on SIGINT
and SIGTERM, a one-line error and exit code 2 on bad parameters).
"""

from __future__ import annotations

import contextlib
import math
import os
import signal
import sys
from collections.abc import Callable, Sequence
from typing import Any

import rclpy
from builtin_interfaces.msg import Time as TimeMsg
from rclpy._rclpy_pybind11 import RCLError
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from nutation_sim.core.params import MODEL_IDS
from nutation_sim.errors import NutationSimError
from nutation_sim.nodes import _entry, _teardown
from nutation_sim.nodes._delivery import deliver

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


def time_msg(seconds: float) -> TimeMsg:
    """builtin_interfaces/Time from seconds (non-negative) [s]."""
    total_ns = round(seconds * 1e9)
    sec, nanosec = divmod(total_ns, 1_000_000_000)
    return TimeMsg(sec=int(sec), nanosec=int(nanosec))


def time_seconds(stamp: TimeMsg) -> float:
    return float(stamp.sec) + 1e-9 * float(stamp.nanosec)


def all_finite(*values: float) -> bool:
    return all(math.isfinite(v) for v in values)


class TolerantPublish:
    """``publish(publisher, msg)`` that survives a reliable subscriber falling behind.

    Such a subscriber fills the writer's history; the middleware then gives up on
    the sample after its blocking time. That costs that subscriber a message; it
    must not stop the node. Failures are counted and logged (throttled); while the
    context is shutting down they are raised.
    """

    def __init__(self, node: Node) -> None:
        self._node = node
        self.failures = 0

    def __call__(self, publisher: Any, msg: Any) -> None:
        try:
            publisher.publish(msg)
        except RCLError as exc:
            if not self._node.context.ok():
                raise
            self.failures += 1
            self._node.get_logger().warning(
                f"{publisher.topic_name}: publish failed ({self.failures} so far; "
                f"a reliable subscriber is not keeping up?): {exc}",
                throttle_duration_sec=5.0,
            )


_STOP_SIGNALS = _entry.STOP_SIGNALS


class _Shutdown:
    """The stop signals a process received, and in which phase of its life."""

    def __init__(self) -> None:
        self.phase = "starting"
        self.received: list[tuple[str, str]] = []  # (signal name, phase)
        #: Wakes the spinning executor (a guard condition's trigger) while it spins.
        self.wake: Callable[[], None] | None = None

    def on_signal(self, signum: int, _frame: object) -> None:
        # Only records, and wakes the executor: a handler that raised
        # (KeyboardInterrupt) or printed could interrupt a half-written bag or a
        # buffered write to stderr.
        self.received.append((signal.Signals(signum).name, self.phase))
        if self.wake is not None:
            with contextlib.suppress(Exception):  # its node torn down already: no one to wake
                self.wake()

    def __bool__(self) -> bool:
        return bool(self.received)

    def report(self, name: str) -> None:
        """One stderr line naming the signal that stopped the node and any later ones."""
        if not self.received:
            return
        (first, phase), late = self.received[0], self.received[1:]
        text = f"stopped by {first} while {phase}"
        if late:
            text += "; ignored " + ", ".join(f"{sig} while {when}" for sig, when in late)
        print(f"[INFO] [{name}]: {text}", file=sys.stderr)


def _first_line(exc: BaseException) -> str:
    lines = str(exc).strip().splitlines()
    return lines[0] if lines else type(exc).__name__


def _spin(node: Node, shutdown: _Shutdown) -> None:
    """Spin ``node`` until a stop signal or its context's shutdown. A signal triggers
    a guard condition of the node, so that ``spin_once`` returns with it at once
    rather than waiting in the executor for other work or its timeout."""
    executor = SingleThreadedExecutor(context=node.context)
    executor.add_node(node)
    guard = node.create_guard_condition(lambda: None)
    shutdown.wake = guard.trigger
    try:
        while not shutdown and node.context.ok():
            executor.spin_once(timeout_sec=0.1)
    except ExternalShutdownException:
        pass
    finally:
        shutdown.wake = None
        node.destroy_guard_condition(guard)
        executor.remove_node(node)
        # The executor's own guard conditions are destroyed here, while the context is
        # valid: left to the garbage collector they could be finalised after the context
        # is destroyed, inside the middleware (a crash seen rarely at shutdown).
        executor.shutdown(timeout_sec=0)


def _close(node: Node, shutdown: _Shutdown, name: str) -> None:
    shutdown.phase = "closing"
    if _entry.BOUNDED:
        _teardown.watch_close()
    close = getattr(node, "close", None)
    if callable(close):
        close()
    deliver(node)
    if _entry.BOUNDED:  # an executable: its work is saved, what is left is teardown
        _teardown.arm(name)  # (the node's context may be shut down: no get_name())
    shutdown.phase = "destroying the node"
    node.destroy_node()


def _shutdown_rclpy() -> None:
    """Shut rclpy down and destroy its context (which deletes the DDS participant) here,
    rather than whenever the interpreter collects it."""
    rclpy.try_shutdown()
    rclpy.utilities.get_default_context().destroy()


def run_node(
    factory: Callable[..., Node], args: Sequence[str] | None = None, **node_kwargs: Any
) -> int:
    """Run one node as the process's main function: create it, spin it, shut down.

    SIGINT and SIGTERM only record that they came (a handler that raised inside a
    callback could leave a half-written bag), from before rclpy starts until the
    process ends: any number of them, in any order and at any moment (``ros2
    launch`` sends SIGINT to the process group and then SIGINT again to each child,
    then SIGTERM after 5 s), end the node the same way. The spin loop sees the
    first within 0.1 s; then the node's ``close()`` runs while the context is still
    valid (its last log lines still reach /rosout), the node is destroyed, rclpy
    shut down, and the function returns 0. One line on stderr names the signal that
    stopped the node and those that came during shutdown. Signals the entry point
    (:mod:`nutation_sim.nodes._entry`) caught while the node's module was imported
    count too: then no node is created at all. Once stopped by a signal the process stays
    deaf to SIGINT and SIGTERM (it is ending); otherwise the previous handlers are
    restored. A node may also end the loop itself by shutting its context down
    (the player at the end of a bag). Bad parameters end it with a one-line error
    and exit code 2. Run as an executable (:mod:`nutation_sim.nodes._entry`), the
    process is sure to end within :data:`nutation_sim.nodes._teardown.LIMIT` of the
    node's ``close()`` (see :mod:`nutation_sim.nodes._teardown`).
    """
    shutdown = _Shutdown()
    previous = {sig: signal.signal(sig, shutdown.on_signal) for sig in _STOP_SIGNALS}
    # Signals caught by the entry point while the node's module was imported.
    early = [(signal.Signals(sig).name, "starting") for sig in _entry.EARLY]
    _entry.EARLY.clear()
    shutdown.received[:0] = early
    node: Node | None = None
    name = os.path.basename(sys.argv[0]) or "node"  # the node's name once it exists
    code = EXIT_OK
    try:
        if shutdown:
            return EXIT_OK  # stopped before it started: no node, no bag
        try:
            rclpy.init(
                args=list(args) if args is not None else None,
                signal_handler_options=rclpy.signals.SignalHandlerOptions.NO,
            )
        except RCLError as exc:  # e.g. a -p value that is not YAML
            print(f"[ERROR] invalid command-line arguments: {_first_line(exc)}", file=sys.stderr)
            return EXIT_BAD_PARAMETERS
        try:
            node = factory(**node_kwargs)
        except NutationSimError as exc:
            print(f"[ERROR] {exc}", file=sys.stderr)
            code = EXIT_BAD_PARAMETERS
        except rclpy.exceptions.ParameterException as exc:
            print(f"[ERROR] invalid parameter: {exc}", file=sys.stderr)
            code = EXIT_BAD_PARAMETERS
        if node is not None:
            name = node.get_name()
            shutdown.phase = "running"
            _spin(node, shutdown)
    finally:
        try:
            if node is not None:
                _close(node, shutdown, name)
        finally:
            shutdown.phase = "shutting rclpy down"
            _shutdown_rclpy()
            for sig, handler in previous.items():
                signal.signal(sig, signal.SIG_IGN if shutdown else handler)
            shutdown.report(name)
    return code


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


def answer_predict_decay(request: Any, response: Any, stamp: TimeMsg, frame_id: str) -> Any:
    """Fill a nutation_msgs/PredictDecay ``response``: the analytic prediction for
    the request's parameters, model and initial lateral rate (0: the default), or
    ``success`` false with the reason. Returns ``response``."""
    from nutation_sim.core import predict

    model = MODEL_NAMES.get(request.model)
    r0 = float(request.initial_r)
    try:
        if model is None:
            raise NutationSimError(f"model must be 0 (paper) or 1 (coupled), got {request.model}")
        if not math.isfinite(r0):
            raise NutationSimError(f"initial_r must be finite, got {r0}")
        params = parameters_from_msg(request.parameters)
        pred = predict(params, model=model, initial_r=r0 if r0 != 0.0 else None)
    except NutationSimError as exc:
        response.success, response.message = False, str(exc)
        return response
    response.success, response.message = True, ""
    response.prediction = prediction_to_msg(pred, stamp, frame_id)
    return response


def state_to_msg(
    msg: Any,
    stamp: TimeMsg,
    state: Any,
    derived: Any,
    *,
    external_torque: Sequence[float],
    contact_count: int,
    status: int,
) -> Any:
    """core SimState and its derived quantities -> nutation_msgs/DamperState, filled
    in place (:func:`nutation_sim.suite.msgfill.fill_damper_state`); returns ``msg``.

    ``external_torque`` [N m], ``contact_count`` [1] and ``status`` are the node's
    (the torque applied now, contacts over restarts, the node's status bits added).
    """
    from nutation_sim.suite.msgfill import fill_damper_state

    return fill_damper_state(
        msg,
        stamp,
        rates=state.rates,
        y=state.y,
        y_dot=state.y_dot,
        quaternion=state.quaternion,
        spin_axis=derived.spin_axis,
        nutation_angle=derived.nutation_angle,
        spin_axis_offset=derived.spin_axis_offset,
        energy=derived.energy,
        angular_momentum=derived.angular_momentum,
        angular_momentum_body=derived.angular_momentum_body,
        external_torque=external_torque,
        contact=state.contact,
        contact_count=contact_count,
        status=status,
    )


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
