"""The ``dynamics`` node: the spinning body and its nutation damper as a ROS 2 part.

A thin shell around :class:`nutation_sim.core.Simulator`: it declares and validates
parameters, paces the integration against a clock, converts inputs and outputs to
messages and publishes. All names are relative, so namespaces and remaps work.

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
"""

from __future__ import annotations

import heapq
import itertools
import math
import sys
import time
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from geometry_msgs.msg import Vector3, WrenchStamped
from nutation_msgs.msg import DamperState, DecayPrediction
from nutation_msgs.srv import ApplyImpulse, PredictDecay
from rclpy._rclpy_pybind11 import RCLError
from rclpy.clock import Clock as RclpyClock
from rclpy.clock_type import ClockType
from rclpy.node import Node
from rclpy.qos import QoSPresetProfiles
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Imu
from std_srvs.srv import Trigger

from nutation_sim.config.paramfile import parameters_from_mapping
from nutation_sim.core import InitialState, Simulator, predict
from nutation_sim.core.params import MODEL_IDS
from nutation_sim.errors import NutationSimError
from nutation_sim.nodes._common import (
    LATCHED,
    MODEL_NAMES,
    STATE_QOS,
    parameters_from_msg,
    prediction_to_msg,
    run_node,
    time_msg,
    time_seconds,
)
from nutation_sim.nodes._imu import IMU_NAMES, IMU_PARAMETERS, imu_stream
from nutation_sim.nodes._parameters import NodeParameters, Param
from nutation_sim.suite.msgfill import fill_damper_state, fill_imu, init_damper_state, init_imu

# Status bits of nutation_msgs/DamperState.
STATUS_END_STOP = DamperState.STATUS_END_STOP
STATUS_INPUT_REJECTED = DamperState.STATUS_INPUT_REJECTED
STATUS_TORQUE_ACTIVE = DamperState.STATUS_TORQUE_ACTIVE


# Physical parameters. Defaults are the paper's spin-table test, equal to
# config/spin_table.yaml (which states the assumptions; a test keeps the two equal).
# Setting one changes the running system at once: the integration carries on from
# the current state.
_PHYSICS = (
    Param(
        "inertia.spin",
        0.48,
        "Ix, moment of inertia about the spin axis x [kg m^2]",
        range=(1e-9, 1e9),
    ),
    Param(
        "inertia.transverse",
        0.4,
        "Iy, moment of inertia about body y [kg m^2]",
        range=(1e-9, 1e9),
    ),
    Param(
        "inertia.transverse_z",
        0.0,
        "Iz about body z [kg m^2]; 0 means equal to Iy (coupled model only)",
        range=(0.0, 1e9),
    ),
    Param("slider.mass", 0.24, "m, slider mass [kg]", range=(1e-12, 1e6)),
    Param(
        "slider.offset",
        0.15,
        "a, offset of the slider's rail along x [m]",
        range=(1e-9, 1e3),
    ),
    Param(
        "slider.stiffness",
        103.1807922507486,
        "K, spring constant [N/m]",
        range=(1e-12, 1e12),
    ),
    Param(
        "slider.damping",
        4.976282763286233,
        "c, viscous damping coefficient [N s/m]",
        range=(0.0, 1e12),
    ),
    Param("slider.travel", 0.025, "L, end stops at y = +-L [m]", range=(1e-9, 1e3)),
    Param("body.mass", 20.0, "M, body mass for mount 'free' [kg]", range=(1e-9, 1e12)),
)
# Initial state: applied at start and on reset.
_INITIAL = (
    Param("initial.q", 0.0, "q at t = 0 and after reset [rad/s]", range=(-1e4, 1e4)),
    Param("initial.r", 0.0, "r at t = 0 and after reset [rad/s]", range=(-1e4, 1e4)),
    Param(
        "initial.y",
        0.0,
        "slider position at t = 0 and after reset [m]",
        range=(-1e3, 1e3),
    ),
    Param(
        "initial.y_dot",
        0.0,
        "slider velocity at t = 0 and after reset [m/s]",
        range=(-1e6, 1e6),
    ),
)
_PHYSICS_NAMES = frozenset(p.name for p in _PHYSICS)
_SYSTEM_NAMES = _PHYSICS_NAMES | frozenset(p.name for p in _INITIAL)

PARAMETERS = (
    Param("model", "paper", "Equations integrated.", choices=("paper", "coupled"), read_only=True),
    Param("mount", "pivot", "Body mounting.", choices=("pivot", "free"), read_only=True),
    Param(
        "spin_rate",
        6.0 * math.pi,
        "p, spin rate about x at start and reset [rad/s]",
        range=(1e-6, 1e5),
        read_only=True,
    ),
    *_PHYSICS,
    *_INITIAL,
    Param(
        "publish_rate",
        100.0,
        "Output rate in simulation time [Hz]",
        range=(1e-3, 1e5),
        read_only=True,
    ),
    Param(
        "paused",
        False,
        "Hold simulation time (no stepping, no messages) while true; lets a larger "
        "simulation bring every node up before time starts",
    ),
    Param(
        "wait_for_subscribers",
        0,
        "Hold time until damper_state has this many matched subscriptions, so a "
        "recorder started alongside misses nothing [1]",
        range=(0, 1000),
    ),
    Param(
        "time_scale",
        1.0,
        "Simulation seconds per wall second; 0 runs as fast as possible [1]",
        range=(0.0, 1e6),
    ),
    Param(
        "clock_mode",
        "internal",
        "Time source.",
        choices=("internal", "publish", "external"),
        read_only=True,
    ),
    Param("frame_id", "body", "frame_id of the published messages", read_only=True),
    Param(
        "imu.gyro_noise_density",
        0.0,
        "Gyro white-noise density [rad/s/sqrt(Hz)]",
        range=(0.0, 10.0),
    ),
    Param("imu.gyro_bias.x", 0.0, "Gyro bias about x [rad/s]", range=(-10.0, 10.0)),
    Param("imu.gyro_bias.y", 0.0, "Gyro bias about y [rad/s]", range=(-10.0, 10.0)),
    Param("imu.gyro_bias.z", 0.0, "Gyro bias about z [rad/s]", range=(-10.0, 10.0)),
    Param(
        "seed",
        0,
        "Seed of the gyro noise generator [1]",
        range=(0, 2**31 - 1),
        read_only=True,
    ),
    Param(
        "external_torque.hold",
        0.1,
        "How long a received torque is applied [s of simulation time]",
        range=(0.0, 1e6),
    ),
    Param(
        "external_torque.max",
        1e3,
        "Largest accepted torque magnitude; larger ones are rejected [N m]",
        range=(0.0, 1e9),
    ),
    Param(
        "max_impulse",
        1e3,
        "Largest accepted angular impulse magnitude [N m s]",
        range=(0.0, 1e9),
    ),
    Param(
        "max_steps_per_tick",
        10000,
        "Output steps integrated per timer tick at most (bounds the catch-up) [1]",
        range=(1, 10**7),
    ),
    *IMU_PARAMETERS,
)


class DynamicsNode(Node):
    """Integrates the body-slider equations and publishes its state."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__("dynamics", **kwargs)
        self._config = NodeParameters(
            self, PARAMETERS, validate=self._check_parameters, apply=self._apply_parameters
        )
        self._values = self._config.values  # a live view: current values
        self._model: str = self._values["model"]
        self._clock_mode: str = self._values["clock_mode"]
        self._frame_id: str = self._values["frame_id"]
        self._rate: float = self._values["publish_rate"]
        self._dt = 1.0 / self._rate
        self._imu_restarts = 0  # gyro restarts after imu.* changes (seeds the next one)
        self._imu_stream = imu_stream(self._values, self._rate, 0.0)
        self._saturated = 0  # gyro samples clipped at imu.saturation

        # Raises a NutationSimError (exit code 2) when the parameters are inconsistent.
        self._params, _, self._initial = self._physics_from(self._values)
        self._sim = self._new_simulator(self._initial)
        # A parameter change restarts the core's Simulator from the current state;
        # these carry simulation time and the contact count across such restarts.
        self._sim_t0 = 0.0  # simulation time at which self._sim started [s]
        self._contacts_before = 0
        self._step = 0  # output steps since start or reset
        self._rejected = 0  # inputs rejected since start
        self._rejected_since_publish = False
        self._publish_failures = 0
        self._waiting = False  # holding for wait_for_subscribers
        self._torque = np.zeros(3)
        # Impulses requested for a later simulation time: (time [s], sequence, impulse).
        self._scheduled: list[tuple[float, int, np.ndarray]] = []
        self._sequence = itertools.count()
        self._torque_until = -math.inf  # simulation time [s]
        self._clock_origin: float | None = None  # external clock time at sim t = 0 [s]

        self._new_messages()
        self._state_pub = self.create_publisher(DamperState, "damper_state", STATE_QOS)
        self._imu_pub = self.create_publisher(Imu, "imu", QoSPresetProfiles.SENSOR_DATA.value)
        self._prediction_pub = self.create_publisher(DecayPrediction, "decay_prediction", LATCHED)
        self._clock_pub = (
            self.create_publisher(Clock, "/clock", 10) if self._clock_mode == "publish" else None
        )
        self.create_subscription(WrenchStamped, "external_torque", self._on_torque, 10)
        self.create_service(ApplyImpulse, "apply_impulse", self._on_impulse)
        self.create_service(Trigger, "reset", self._on_reset)
        self.create_service(PredictDecay, "predict_decay", self._on_predict)

        self._wall_start = time.monotonic()
        self._epoch_start = time.time()
        self._steps_behind_max = 0
        if self._clock_mode == "external":
            self.create_subscription(Clock, "/clock", self._on_clock, 100)
            self._timer = None
        else:
            # The timer only paces; each tick integrates every output step due by
            # then, so the output rate in simulation time is exact whatever the
            # timer's jitter. time_scale 0 ticks as often as the executor allows.
            period = self._dt if self._values["time_scale"] <= 0 else 0.5 * self._dt
            # Pacing is against the wall clock, whatever use_sim_time says.
            self._timer = self.create_timer(
                max(min(period, 0.01), 1e-4),
                self._on_timer,
                clock=RclpyClock(clock_type=ClockType.STEADY_TIME),
            )
        self._publish_prediction()
        self.get_logger().info(
            f"{self._model} model, sigma={self._params.inertia_ratio:.4g}, "
            f"mu={self._params.mass_ratio:.4g}, omega_n/p={self._params.frequency_ratio:.4g}, "
            f"lambda={self._params.damping_ratio:.4g}; {self._rate:g} Hz, clock {self._clock_mode}"
        )

    # --- parameters -------------------------------------------------------
    def _new_simulator(
        self,
        initial: InitialState,
        params: Any = None,
        values: Mapping[str, Any] | None = None,
    ) -> Simulator:
        values = self._values if values is None else values
        # 'flag': a failed step holds the last finite state and sets DIVERGED,
        # so nothing non-finite is ever published.
        return Simulator(
            self._params if params is None else params,
            model=self._model,
            initial=initial,
            on_failure="flag",
            max_torque=float(values["external_torque.max"]),
            max_impulse=float(values["max_impulse"]),
        )

    def _simulator_from_here(self, params: Any, values: Mapping[str, Any]) -> Simulator:
        """A simulator of ``params`` that starts from the current state (the slider
        put back inside the new travel if it shrank)."""
        st = self._sim.state
        here = InitialState(
            q=st.q,
            r=st.r,
            y=max(-params.slider_travel, min(params.slider_travel, st.y)),
            y_dot=st.y_dot,
            p=st.p,
            attitude=st.quaternion,
        )
        return self._new_simulator(here, params, values)

    def _now(self) -> float:
        """Simulation time [s]."""
        return self._sim_t0 + self._sim.state.t

    def _physics_from(self, values: Mapping[str, Any]) -> tuple[Any, str, InitialState]:
        names = _SYSTEM_NAMES | {"model", "mount", "spin_rate"}
        mapping = {k: v for k, v in values.items() if k in names}
        if mapping.get("inertia.transverse_z") == 0.0:
            del mapping["inertia.transverse_z"]  # 0 means "equal to Iy"
        if mapping.get("mount") != "free":
            mapping.pop("body.mass", None)
        return parameters_from_mapping(mapping)

    def _check_parameters(
        self, candidate: Mapping[str, Any], changed: frozenset[str]
    ) -> str | None:
        """On-set validation: the new physical values must make a consistent system,
        and one the simulator can carry on with from the current state."""
        if changed & IMU_NAMES:
            try:
                imu_stream(candidate, self._rate, 0.0)
            except NutationSimError as exc:
                return str(exc)
        if not changed & _SYSTEM_NAMES:
            return None
        try:
            params, _, _ = self._physics_from(candidate)
            if changed & _PHYSICS_NAMES:
                self._simulator_from_here(params, candidate)
        except NutationSimError as exc:
            return str(exc)
        return None

    def _apply_parameters(self, changed: frozenset[str]) -> None:
        """Post-set: pacing changes take effect from now on without a jump in time; a
        physical change restarts the integration from the current state."""
        if changed & IMU_NAMES:
            self._imu_restarts += 1
            t_now = self._sim_t0 + self._sim.state.t
            self._imu_stream = imu_stream(self._values, self._rate, t_now, self._imu_restarts)
        if changed - _SYSTEM_NAMES:
            self._anchor_pacing()
        if not changed & _SYSTEM_NAMES:
            return
        params, _, initial = self._physics_from(self._values)
        if changed & _PHYSICS_NAMES:
            sim = self._simulator_from_here(params, self._values)
            self._sim_t0 += self._sim.state.t
            self._contacts_before += self._sim.state.contact_count
            self._sim = sim
        self._params, self._initial = params, initial
        self._publish_prediction()

    # --- time -------------------------------------------------------------
    def _stamp(self, sim_time: float) -> Any:
        if self._clock_mode == "external":
            # Before the first tick there is no origin yet: stamp with simulation time.
            return time_msg((self._clock_origin or 0.0) + sim_time)
        if self._clock_mode == "publish":
            return time_msg(sim_time)
        return time_msg(self._epoch_start + sim_time)

    def _anchor_pacing(self) -> None:
        """Restart the wall-clock pacing at the current simulation time."""
        scale = float(self._values["time_scale"])
        elapsed = self._step * self._dt / scale if scale > 0.0 else 0.0
        self._wall_start = time.monotonic() - elapsed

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
                self._anchor_pacing()
                self.get_logger().info(f"{wanted} subscriber(s) matched: time starts")
        return False

    def _on_timer(self) -> None:
        if self._held():
            return
        scale = float(self._values["time_scale"])
        budget = int(self._values["max_steps_per_tick"])
        if scale > 0.0:
            target = (time.monotonic() - self._wall_start) * scale
            due = int(target * self._rate) - self._step
            self._steps_behind_max = max(self._steps_behind_max, due)
            n = min(due, budget)
            if due > budget:
                # Falling behind: drop the backlog instead of bursting forever, and say so.
                self._wall_start += (due - budget) / (self._rate * scale)
                self.get_logger().warning(
                    f"cannot keep up with time_scale {scale:g} at {self._rate:g} Hz",
                    throttle_duration_sec=5.0,
                )
        else:
            # As fast as possible, yielding to the executor every few milliseconds
            # so services and subscriptions are still served.
            n = budget
            deadline = time.monotonic() + 0.005
        for k in range(max(n, 0)):
            self._advance_one()
            if scale <= 0.0 and k % 16 == 15 and time.monotonic() > deadline:
                break

    def _on_clock(self, msg: Clock) -> None:
        now = time_seconds(msg.clock)
        if not math.isfinite(now):
            self._count_rejected("non-finite /clock")
            return
        if self._held():
            return
        if self._clock_origin is None:
            self._clock_origin = now
        target = now - self._clock_origin
        if target < self._now() - 1e-12:
            # The clock jumped back (a bag replay looped, a simulator reset): start over.
            self.get_logger().info("external clock jumped back: resetting the simulation")
            self._do_reset()
            self._clock_origin = now
            target = 0.0
        if target > self._now() or self._step == 0:
            self._integrate_to(target)
            self._publish_state(target)

    def _advance_one(self) -> None:
        target = (self._step + 1) * self._dt
        self._integrate_to(target)
        self._publish_state(target)

    def _integrate_to(self, target: float) -> None:
        """Integrate exactly to ``target`` [s], stopping at every event on the way:
        the end of a held torque and each scheduled impulse."""
        zero = (0.0, 0.0, 0.0)
        while True:
            now = self._now()
            stop = target
            if now < self._torque_until < stop:
                stop = self._torque_until
            if self._scheduled and self._scheduled[0][0] < stop:
                stop = max(self._scheduled[0][0], now)
            torque = self._torque if now < self._torque_until else zero
            if stop > now:
                self._sim.advance(stop - self._sim_t0, torque=torque)
            while self._scheduled and self._scheduled[0][0] <= stop:
                _, _, impulse = heapq.heappop(self._scheduled)
                self._apply_impulse_now(impulse)
            if stop >= target:
                break
        self._step += 1
        if self._clock_pub is not None:
            self._clock_pub.publish(Clock(clock=time_msg(target)))

    # --- outputs ----------------------------------------------------------
    def _publish_state(self, sim_time: float) -> None:
        # One message object of each type is filled in place and reused: publish()
        # serialises it at once, and building fresh nested messages every step cost
        # more than the integration.
        state = self._sim.state
        derived = self._sim.derived()
        stamp = self._stamp(sim_time)
        active = self._now() < self._torque_until
        status = int(state.status)
        if active:
            status |= STATUS_TORQUE_ACTIVE
        if self._rejected_since_publish:
            status |= STATUS_INPUT_REJECTED
            self._rejected_since_publish = False
        msg = fill_damper_state(
            self._state_msg,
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
            external_torque=tuple(self._torque) if active else (0.0, 0.0, 0.0),
            contact=state.contact,
            contact_count=self._contacts_before + state.contact_count,
            status=status,
        )
        self._publish(self._state_pub, msg)
        self._publish_imu(state, sim_time)

    def _publish(self, publisher: Any, msg: Any) -> None:
        # A reliable subscriber that cannot keep up fills the writer's history;
        # the middleware then gives up on the sample after its blocking time. That
        # costs that subscriber a message; it must not stop the simulation.
        try:
            publisher.publish(msg)
        except RCLError as exc:
            if not self.context.ok():
                raise
            self._publish_failures += 1
            self.get_logger().warning(
                f"{publisher.topic_name}: publish failed ({self._publish_failures} so far; "
                f"a reliable subscriber is not keeping up?): {exc}",
                throttle_duration_sec=5.0,
            )

    def _publish_imu(self, state: Any, sim_time: float) -> None:
        """The gyro samples due by ``sim_time`` (every step unless ``imu.rate`` is
        lower or samples are dropped), with the specific force at ``imu.position``
        (with imu.accelerometer; the body origin's acceleration included: 0 on a
        pivot, the slider's reaction when free-floating) and REP 145 covariances."""
        stream = self._imu_stream
        accelerometer = bool(self._values["imu.accelerometer"])
        origin = self._sim.origin_acceleration() if accelerometer else (0.0, 0.0, 0.0)
        samples = stream.step(sim_time, state.rates, self._sim.rate_derivative(), origin)
        sigma = math.sqrt(stream.gyro.spec.rate_variance(stream.gyro.rate))
        for sample in samples:
            if sample.saturated:
                self._saturated += 1
                self.get_logger().warning(
                    f"gyro saturated at imu.saturation ({self._saturated} samples so far)",
                    throttle_duration_sec=5.0,
                )
            msg = fill_imu(
                self._imu,
                self._stamp(sample.t),
                quaternion=state.quaternion,
                angular_velocity=sample.gyro,
                sigma=sigma,
                linear_acceleration=sample.specific_force if accelerometer else None,
            )
            self._publish(self._imu_pub, msg)

    def _new_messages(self) -> None:
        """The reused output messages, with their constant fields."""
        self._state_msg = init_damper_state(
            DamperState(), model_id=MODEL_IDS[self._model], frame_id=self._frame_id
        )
        self._imu = init_imu(Imu(), frame_id=self._frame_id)

    def _publish_prediction(self) -> None:
        try:
            r0 = float(self._values["initial.r"])
            pred = predict(self._params, model=self._model, initial_r=r0 if r0 != 0.0 else None)
        except NutationSimError as exc:
            self.get_logger().warning(f"no analytic prediction for these parameters: {exc}")
            return
        self._prediction_pub.publish(
            prediction_to_msg(pred, self._stamp(self._now()), self._frame_id)
        )

    # --- inputs -----------------------------------------------------------
    def _count_rejected(self, why: str) -> None:
        self._rejected += 1
        self._rejected_since_publish = True
        self.get_logger().warning(
            f"rejected input ({self._rejected} so far): {why}", throttle_duration_sec=2.0
        )

    def _on_torque(self, msg: WrenchStamped) -> None:
        t = msg.wrench.torque
        torque = np.array([t.x, t.y, t.z], dtype=float)
        if not np.all(np.isfinite(torque)):
            self._count_rejected(f"non-finite external torque {torque.tolist()}")
            return
        limit = float(self._values["external_torque.max"])
        if float(np.linalg.norm(torque)) > limit:
            self._count_rejected(f"external torque |{torque.tolist()}| exceeds {limit:g} N m")
            return
        self._torque = torque
        hold = float(self._values["external_torque.hold"])
        self._torque_until = self._now() + hold if np.any(torque) else -math.inf

    def _on_impulse(
        self, request: ApplyImpulse.Request, response: ApplyImpulse.Response
    ) -> ApplyImpulse.Response:
        v = request.impulse
        impulse = np.array([v.x, v.y, v.z], dtype=float)
        limit = float(self._values["max_impulse"])
        if not np.all(np.isfinite(impulse)):
            response.success, response.message = False, "impulse must be finite"
            self._count_rejected(f"non-finite impulse {impulse.tolist()}")
        elif float(np.linalg.norm(impulse)) > limit:
            response.success = False
            response.message = f"impulse magnitude exceeds max_impulse = {limit:g} N m s"
            self._count_rejected(response.message)
        elif not math.isfinite(request.time):
            response.success, response.message = False, "time must be finite"
            self._count_rejected(f"non-finite impulse time {request.time}")
        elif request.time > self._now():
            heapq.heappush(self._scheduled, (float(request.time), next(self._sequence), impulse))
            response.success = True
            response.message = f"impulse {impulse.tolist()} N m s scheduled at t = {request.time} s"
            self.get_logger().info(response.message)
            response.angular_velocity = Vector3()
            response.time = float(request.time)
            return response
        else:
            try:
                self._apply_impulse_now(impulse)
            except NutationSimError as exc:
                response.success, response.message = False, str(exc)
                self._count_rejected(str(exc))
            else:
                response.success = True
                response.message = (
                    f"impulse {impulse.tolist()} N m s applied at t = {self._now():.6f} s"
                )
        s = self._sim.state
        response.angular_velocity = Vector3(x=float(s.p), y=float(s.q), z=float(s.r))
        response.time = float(self._now())
        return response

    def _apply_impulse_now(self, impulse: np.ndarray) -> None:
        self._sim.apply_impulse(impulse)
        self.get_logger().info(
            f"impulse {impulse.tolist()} N m s applied at t = {self._now():.6f} s"
        )

    def _do_reset(self) -> None:
        self._scheduled.clear()
        self._sim = self._new_simulator(self._initial)
        self._sim_t0 = 0.0
        self._contacts_before = 0
        self._imu_stream = imu_stream(self._values, self._rate, 0.0, self._imu_restarts)
        self._step = 0
        self._torque_until = -math.inf
        self._wall_start = time.monotonic()
        self._epoch_start = time.time()

    def _on_reset(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        self._do_reset()
        if self._clock_mode == "external":
            self._clock_origin = None  # restart at the next tick
        response.success = True
        response.message = "reset to the initial state at t = 0"
        self.get_logger().info(response.message)
        self._publish_prediction()
        return response

    def _on_predict(
        self, request: PredictDecay.Request, response: PredictDecay.Response
    ) -> PredictDecay.Response:
        model = MODEL_NAMES.get(request.model)
        r0 = float(request.initial_r)
        try:
            if model is None:
                raise NutationSimError(
                    f"model must be 0 (paper) or 1 (coupled), got {request.model}"
                )
            if not math.isfinite(r0):
                raise NutationSimError(f"initial_r must be finite, got {r0}")
            params = parameters_from_msg(request.parameters)
            pred = predict(params, model=model, initial_r=r0 if r0 != 0.0 else None)
        except NutationSimError as exc:
            response.success, response.message = False, str(exc)
            return response
        response.success, response.message = True, ""
        response.prediction = prediction_to_msg(pred, self._stamp(self._now()), self._frame_id)
        return response

    def close(self) -> None:
        if self._steps_behind_max > 1:
            self.get_logger().info(f"largest backlog: {self._steps_behind_max} output steps")


def main(args: Sequence[str] | None = None) -> int:
    return run_node(DynamicsNode, args)


if __name__ == "__main__":
    sys.exit(main())
