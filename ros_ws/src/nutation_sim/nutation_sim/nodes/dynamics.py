"""The ``dynamics`` node: the spinning body and its nutation damper as a ROS 2 part.

A thin shell around :class:`nutation_sim.core.Simulator`: it declares and validates
parameters, paces the integration against a clock, converts inputs and outputs to
messages and publishes. Impulse times, the torque hold, the clock modes and restarts
are :mod:`nutation_sim.core.schedule`. All names are relative, so namespaces and
remaps work.

Publishes
  damper_state      nutation_msgs/DamperState   every output step
  imu               sensor_msgs/Imu             every output step (noisy gyro, true attitude)
  decay_prediction  nutation_msgs/DecayPrediction  transient-local; again on every parameter change
  /clock            rosgraph_msgs/Clock         when clock_mode is "publish"
Subscribes
  external_torque   geometry_msgs/WrenchStamped  torque in body axes [N m], held for
                    external_torque.hold [s] of simulation time after it arrives
  /clock            rosgraph_msgs/Clock          when clock_mode is "external" (lockstep)
Services
  apply_impulse     nutation_msgs/ApplyImpulse   angular impulse in body axes [N m s]
  reset             std_srvs/Trigger             back to the initial state, time 0
  predict_decay     nutation_msgs/PredictDecay   analytic prediction for given parameters

Clock modes (parameter ``clock_mode``, read-only):
  "internal"  simulation time runs from 0, paced against the wall clock by time_scale;
              stamps are the wall-clock time at start plus the simulation time.
  "publish"   as internal, and the node publishes /clock with the simulation time
              (stamps are simulation time): the time source for use_sim_time nodes.
  "external"  the node follows /clock: on each tick it integrates exactly up to the tick
              and publishes one state stamped with it. time_scale and publish_rate are
              then set by whoever publishes /clock.

Physical parameters default to the shipped ``config/spin_table.yaml``'s; setting one
changes the running system at once (the integration carries on from the current state).
"""

from __future__ import annotations

import math
import sys
from collections.abc import Mapping, Sequence
from typing import Any

from geometry_msgs.msg import Vector3, WrenchStamped
from nutation_msgs.msg import DamperState, DecayPrediction
from nutation_msgs.srv import ApplyImpulse, PredictDecay
from rclpy.clock import Clock as RclpyClock
from rclpy.clock_type import ClockType
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from std_srvs.srv import Trigger

from nutation_sim.config.paramfile import parameters_from_mapping
from nutation_sim.core import InitialState, Simulator, predict
from nutation_sim.core.params import MODEL_IDS, DamperParameters
from nutation_sim.core.schedule import SimulationClock, SimulatorRun, continue_from
from nutation_sim.errors import NutationSimError
from nutation_sim.nodes._common import (
    LATCHED,
    STATE_QOS,
    TolerantPublish,
    answer_predict_decay,
    prediction_to_msg,
    run_node,
    state_to_msg,
    time_msg,
    time_seconds,
)
from nutation_sim.nodes._imu import IMU_NAMES, ImuOutput
from nutation_sim.nodes._markers import MarkerOutput
from nutation_sim.nodes._parameters import NodeParameters
from nutation_sim.nodes._tables import (
    DYNAMICS_PARAMETERS,
    INITIAL_NAMES,
    PHYSICS_NAMES,
    dynamics_system_mapping,
)
from nutation_sim.suite.msgfill import init_damper_state

# Status bits of nutation_msgs/DamperState the node sets itself.
STATUS_INPUT_REJECTED = DamperState.STATUS_INPUT_REJECTED
STATUS_TORQUE_ACTIVE = DamperState.STATUS_TORQUE_ACTIVE

#: The node's parameters (ranges, units, read-only), as ``ros2 param describe`` shows them.
PARAMETERS = DYNAMICS_PARAMETERS
_SYSTEM_NAMES = PHYSICS_NAMES | INITIAL_NAMES


class DynamicsNode(Node):
    """Integrates the body-slider equations and publishes its state."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__("dynamics", **kwargs)
        self._config = NodeParameters(
            self, PARAMETERS, validate=self._check_parameters, apply=self._apply_parameters
        )
        self._values = self._config.values  # a live view: current values
        self._model: str = self._values["model"]
        self._frame_id: str = self._values["frame_id"]
        self._rate: float = self._values["publish_rate"]
        self._publish = TolerantPublish(self)
        self._imu = ImuOutput(self, self._values, self._rate, self._frame_id, self._publish)
        self._markers = MarkerOutput(self, self._values, self._stamp)  # visualization
        # Raises a NutationSimError (exit code 2) when the parameters are inconsistent.
        self._params, _, self._initial = self._physics_from(self._values)
        sim = self._simulator(self._params, self._values, self._initial)
        self._run = SimulatorRun(sim, on_impulse=self._log_impulse)
        self._step = 0  # output steps since start or reset
        self._rejected = 0  # inputs rejected since start
        self._rejected_since_publish = False
        self._waiting = False  # holding for wait_for_subscribers
        self._state_msg = init_damper_state(
            DamperState(), model_id=MODEL_IDS[self._model], frame_id=self._frame_id
        )
        self._state_pub = self.create_publisher(DamperState, "damper_state", STATE_QOS)
        self._prediction_pub = self.create_publisher(DecayPrediction, "decay_prediction", LATCHED)
        mode = self._values["clock_mode"]
        self._clock_pub = self.create_publisher(Clock, "/clock", 10) if mode == "publish" else None
        self.create_subscription(WrenchStamped, "external_torque", self._on_torque, 10)
        self.create_service(ApplyImpulse, "apply_impulse", self._on_impulse)
        self.create_service(Trigger, "reset", self._on_reset)
        self.create_service(PredictDecay, "predict_decay", self._on_predict)
        self._time = SimulationClock(mode, self._rate)
        if mode == "external":
            self.create_subscription(Clock, "/clock", self._on_clock, 1000)  # 10 s at 100 Hz
        else:  # paced against the wall clock, whatever use_sim_time says
            period = self._time.timer_period(float(self._values["time_scale"]))
            steady = RclpyClock(clock_type=ClockType.STEADY_TIME)
            self.create_timer(period, self._on_timer, clock=steady)
        self._publish_prediction()
        p = self._params
        self.get_logger().info(
            f"{self._model} model, sigma={p.inertia_ratio:.4g}, mu={p.mass_ratio:.4g}, "
            f"omega_n/p={p.frequency_ratio:.4g}, lambda={p.damping_ratio:.4g}; "
            f"{self._rate:g} Hz, clock {mode}"
        )

    def _simulator(
        self, params: DamperParameters, values: Mapping[str, Any], initial: InitialState | None
    ) -> Simulator:
        """A simulator of ``params`` from ``initial``, or (None) carrying on from the
        current state, the slider put back inside a travel that shrank."""
        if initial is None:
            initial = continue_from(self._run.sim.state, params.slider_travel)
        # 'flag': a failed step holds the last finite state and sets DIVERGED,
        # so nothing non-finite is ever published.
        return Simulator(
            params,
            model=self._model,
            initial=initial,
            on_failure="flag",
            max_torque=float(values["external_torque.max"]),
            max_impulse=float(values["max_impulse"]),
        )

    @staticmethod
    def _physics_from(values: Mapping[str, Any]) -> tuple[DamperParameters, str, InitialState]:
        return parameters_from_mapping(dynamics_system_mapping(values))

    def _check_parameters(
        self, candidate: Mapping[str, Any], changed: frozenset[str]
    ) -> str | None:
        """On-set validation: the new physical values must make a consistent system,
        and one the simulator can carry on with from the current state."""
        if changed & IMU_NAMES and (reason := self._imu.check(candidate)) is not None:
            return reason
        if not changed & _SYSTEM_NAMES:
            return None
        try:
            params, _, _ = self._physics_from(candidate)
            if changed & PHYSICS_NAMES:
                self._simulator(params, candidate, None)
        except NutationSimError as exc:
            return str(exc)
        return None

    def _apply_parameters(self, changed: frozenset[str]) -> None:
        """Post-set: pacing changes take effect from now on without a jump in time; a
        physical change restarts the integration from the current state."""
        if changed & IMU_NAMES:
            self._imu.restart(self._run.now)
        if changed - _SYSTEM_NAMES:
            self._time.anchor(self._step, float(self._values["time_scale"]))
        if not changed & _SYSTEM_NAMES:
            return
        params, _, initial = self._physics_from(self._values)
        if changed & PHYSICS_NAMES:
            self._run.carry_on(self._simulator(params, self._values, None))
        self._params, self._initial = params, initial
        self._publish_prediction()

    def _stamp(self, sim_time: float) -> Any:
        return time_msg(self._time.stamp(sim_time))

    def _held(self) -> bool:
        """Paused, or still waiting for subscribers to match (then pacing restarts
        when they have, so time does not jump)."""
        if self._values["paused"]:
            return True
        wanted = int(self._values["wait_for_subscribers"])
        if wanted > 0 and self._step == 0:
            if self._state_pub.get_subscription_count() < wanted:
                self._waiting = True
                return True
            if self._waiting:
                self._waiting = False
                self._time.anchor(self._step, float(self._values["time_scale"]))
                self.get_logger().info(f"{wanted} subscriber(s) matched: time starts")
        return False

    def _on_timer(self) -> None:
        if self._held():
            return
        scale = float(self._values["time_scale"])
        plan = self._time.plan(self._step, scale, int(self._values["max_steps_per_tick"]))
        if plan.dropped:
            # Falling behind: the backlog is dropped instead of bursting forever.
            self.get_logger().warning(
                f"cannot keep up with time_scale {scale:g} at {self._rate:g} Hz",
                throttle_duration_sec=5.0,
            )
        for k in range(max(plan.steps, 0)):
            self._advance_to((self._step + 1) * self._time.dt)
            if self._time.past(plan, k):
                break

    def _on_clock(self, msg: Clock) -> None:
        now = time_seconds(msg.clock)
        if not math.isfinite(now):
            self._count_rejected("non-finite /clock")
            return
        if self._held():
            return
        target, jumped_back = self._time.follow(now, self._run.now)
        if jumped_back:
            # A bag replay looped, a simulator was reset: start over.
            self.get_logger().info("external clock jumped back: resetting the simulation")
            self._do_reset()
        if target > self._run.now or self._step == 0:
            self._advance_to(target)

    def _advance_to(self, target: float) -> None:
        """Integrate exactly to ``target`` [s] (stopping at each event) and publish."""
        self._run.advance_to(target)
        self._step += 1
        if self._clock_pub is not None:
            self._clock_pub.publish(Clock(clock=time_msg(target)))
        self._publish_state(target)

    def _publish_state(self, sim_time: float) -> None:
        # One message object of each type is filled in place and reused: publish()
        # serialises it at once, and building fresh nested messages every step cost
        # more than the integration.
        sim = self._run.sim
        state, derived = sim.state, sim.derived()
        active = self._run.torque_active()
        status = int(state.status) | (STATUS_TORQUE_ACTIVE if active else 0)
        if self._rejected_since_publish:
            status |= STATUS_INPUT_REJECTED
            self._rejected_since_publish = False
        torque = self._run.schedule.torque.torque if active else (0.0, 0.0, 0.0)
        msg = state_to_msg(
            self._state_msg,
            self._stamp(sim_time),
            state,
            derived,
            external_torque=torque,
            contact_count=self._run.contact_count,
            status=status,
        )
        self._publish(self._state_pub, msg)
        self._imu.publish(sim_time, state, sim, self._stamp)
        self._markers.add(sim_time, derived.spin_axis, sim)

    def _publish_prediction(self) -> None:
        try:
            r0 = float(self._values["initial.r"])
            pred = predict(self._params, model=self._model, initial_r=r0 if r0 != 0.0 else None)
        except NutationSimError as exc:
            self.get_logger().warning(f"no analytic prediction for these parameters: {exc}")
            return
        stamp = self._stamp(self._run.now)
        self._prediction_pub.publish(prediction_to_msg(pred, stamp, self._frame_id))

    def _count_rejected(self, why: str) -> None:
        self._rejected += 1
        self._rejected_since_publish = True
        self.get_logger().warning(
            f"rejected input ({self._rejected} so far): {why}", throttle_duration_sec=2.0
        )

    def _on_torque(self, msg: WrenchStamped) -> None:
        t = msg.wrench.torque
        limit = float(self._values["external_torque.max"])
        hold = float(self._values["external_torque.hold"])
        refused = self._run.request_torque((float(t.x), float(t.y), float(t.z)), limit, hold)
        if refused is not None:
            self._count_rejected(refused)

    def _on_impulse(
        self, request: ApplyImpulse.Request, response: ApplyImpulse.Response
    ) -> ApplyImpulse.Response:
        v = request.impulse
        impulse = (float(v.x), float(v.y), float(v.z))
        limit = float(self._values["max_impulse"])
        outcome = self._run.request_impulse(impulse, float(request.time), limit)
        if outcome.refused is not None:
            self._count_rejected(outcome.refused)
        response.success, response.message = outcome.success, outcome.message
        response.time = outcome.time
        if outcome.scheduled:
            self.get_logger().info(outcome.message)
            response.angular_velocity = Vector3()
        else:
            s = self._run.sim.state
            response.angular_velocity = Vector3(x=float(s.p), y=float(s.q), z=float(s.r))
        return response

    def _log_impulse(self, impulse: tuple[float, float, float], t: float) -> None:
        self.get_logger().info(f"impulse {list(impulse)} N m s applied at t = {t:.6f} s")

    def _do_reset(self) -> None:
        self._run.restart(self._simulator(self._params, self._values, self._initial))
        self._imu.reset()
        self._step = 0
        self._time.restart()

    def _on_reset(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        self._do_reset()
        self._time.rearm()  # external clock: the next tick is time 0
        response.success = True
        response.message = "reset to the initial state at t = 0"
        self.get_logger().info(response.message)
        self._publish_prediction()
        return response

    def _on_predict(self, request: Any, response: Any) -> Any:
        return answer_predict_decay(request, response, self._stamp(self._run.now), self._frame_id)

    def close(self) -> None:
        behind = self._time.steps_behind_max
        if behind > 1:
            self.get_logger().info(f"largest backlog: {behind} output steps")


def main(args: Sequence[str] | None = None) -> int:
    return run_node(DynamicsNode, args)


if __name__ == "__main__":
    sys.exit(main())
