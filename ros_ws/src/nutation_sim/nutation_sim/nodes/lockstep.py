"""The host side of the co-simulation lockstep, shared by every host node.

A host node (``host``, ``basilisk_host``) owns a *plant* (a
:class:`nutation_sim.core.cosim.HostPlant`: the built-in
:class:`nutation_sim.core.rigid_body.RigidBody`, a Basilisk spacecraft) and hands
it to :class:`LockstepHost`, which does the ROS part of the protocol of
``nutation_msgs/BodyMotion`` (the ROS-free loop, :func:`nutation_sim.core.cosim.run_lockstep`,
does the same exchange without it):

1. before step 0 it waits (polling the graph on the wall clock) until
   ``body_motion`` has a matched subscription and ``damper_wrench`` a matched
   publisher;
2. at step k it publishes ``/clock`` = t_k, then ``body_motion`` (stamped t_k,
   ``sequence`` k, ``step`` h) and ``imu`` (attitude and rates at t_k);
3. it waits for the ``damper_wrench`` stamped t_k, integrates the plant to
   t_{k+1} with it held (plus any ``external_torque``), and goes on from the
   wrench's callback (no polling while the damper answers);
4. when no wrench for t_k comes within ``wrench_timeout`` [s, wall time], it holds
   the last wrench, counts the step as held, flags it (``held_steps``) and goes on:
   it never deadlocks. A non-finite wrench is rejected and counted; the host keeps
   waiting for a valid one until the timeout.
5. after ``duration`` [s] of simulation time (0: run until stopped) it publishes
   the final time and state, logs a summary and ends the node (exit code 0).

``follow_clock`` (a fleet on one time): no ``/clock`` is published; step k waits for
a /clock tick at or after t_k (:class:`~nutation_sim.core.schedule.ClockGate`): time
is the clock's from 0, never ahead of it; the clock jumping back resets the plant.

Angular impulses (service ``apply_impulse``, nutation_msgs/ApplyImpulse) are
applied at the first step boundary at or after the requested time; the service
``reset`` (std_srvs/Trigger) starts the plant over at t = 0, which the damper sees
as time jumping back.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from geometry_msgs.msg import Vector3, WrenchStamped
from nutation_msgs.msg import BodyMotion
from nutation_msgs.srv import ApplyImpulse
from rclpy.clock import Clock as RclpyClock
from rclpy.clock_type import ClockType
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Imu
from std_srvs.srv import Trigger

from nutation_sim.core.cosim import HostPlant
from nutation_sim.core.effector import Wrench
from nutation_sim.core.schedule import ClockGate, Schedule, boundary_index
from nutation_sim.errors import NutationSimError
from nutation_sim.nodes._common import STATE_QOS, time_msg, time_seconds
from nutation_sim.suite.msgfill import gyro_covariance, init_imu

__all__ = ["LockstepCounters", "LockstepHost", "latency_summary"]

Vec3 = tuple[float, float, float]


@dataclass
class LockstepCounters:
    """What happened so far (since start; ``reset`` keeps them)."""

    steps: int = 0
    held_steps: int = 0
    rejected_wrenches: int = 0
    stale_wrenches: int = 0
    latencies: list[float] = field(default_factory=list)  # wall s, publish to wrench


def _finite(*values: float) -> bool:
    return all(math.isfinite(v) for v in values)


class LockstepHost:
    """Runs the lockstep protocol for ``plant`` on ``node`` (see the module docstring).

    Args:
        node: the host node (publishers, subscriptions and timers are created on it).
        plant: the rigid body.
        step: lockstep interval h [s]; duration: simulation time to run [s] (0 = no
        end); wrench_timeout: wall time to wait for a wrench [s]; frame_id: the
        body frame; external_torque_hold: how long an external torque stays on [s
        of simulation time]; max_impulse, max_torque: plausibility limits [N m s,
        N m]; on_finish: called once when ``duration`` is reached; follow_clock:
        follow /clock instead of publishing it (see the module docstring).
    """

    def __init__(
        self,
        node: Node,
        plant: HostPlant,
        *,
        step: float,
        duration: float,
        wrench_timeout: float,
        frame_id: str = "body",
        external_torque_hold: float = 0.1,
        max_impulse: float = 1e3,
        max_torque: float = 1e3,
        on_finish: Callable[[], None] | None = None,
        wait_for_subscribers: int = 0,
        follow_clock: bool = False,
    ) -> None:
        self.node = node
        self.plant = plant
        self.step = float(step)
        self.duration = float(duration)
        self.wrench_timeout = float(wrench_timeout)
        self.frame_id = frame_id
        self.torque_hold = float(external_torque_hold)
        self.max_impulse, self.max_torque = float(max_impulse), float(max_torque)
        self.on_finish = on_finish
        self.wait_for_subscribers = int(wait_for_subscribers)
        self.counters = LockstepCounters()
        self.k = 0  # step index since start or reset
        self.started = False
        self.finished = False
        self._waiting = False
        self._sent_wall = 0.0
        self._wrench = Wrench()
        self._schedule: Schedule[Vec3] = Schedule()  # impulses at step boundaries
        self._motion_msg = BodyMotion()
        self._motion_msg.header.frame_id = frame_id
        # Truth, noise off: a tiny non-zero rate variance says "known" (REP 145).
        self._imu = init_imu(Imu(), frame_id=frame_id)
        self._imu.angular_velocity_covariance = gyro_covariance(0.0)
        self._gate = ClockGate() if follow_clock else None
        self._due = False  # t_k waits for its /clock tick (following)
        self.clock_pub = None if follow_clock else node.create_publisher(Clock, "/clock", 10)
        if follow_clock:
            node.create_subscription(Clock, "/clock", self._on_clock, 100)
        self.motion_pub = node.create_publisher(BodyMotion, "body_motion", STATE_QOS)
        self.imu_pub = node.create_publisher(Imu, "imu", STATE_QOS)
        self.wrench_sub = node.create_subscription(
            WrenchStamped, "damper_wrench", self._on_wrench, STATE_QOS
        )
        node.create_subscription(WrenchStamped, "external_torque", self._on_torque, 10)
        node.create_service(ApplyImpulse, "apply_impulse", self._on_impulse)
        node.create_service(Trigger, "reset", self._on_reset)
        period = max(1e-3, min(0.02, 0.25 * self.wrench_timeout))
        self._timer = node.create_timer(
            period, self._on_poll, clock=RclpyClock(clock_type=ClockType.STEADY_TIME)
        )

    # -- time --------------------------------------------------------------------
    @property
    def now(self) -> float:
        """Simulation time t_k [s]."""
        return self.k * self.step

    def _matched(self) -> bool:
        return (
            self.motion_pub.get_subscription_count() > 0
            and self.wrench_sub.get_publisher_count() > 0
            and self.imu_pub.get_subscription_count() >= self.wait_for_subscribers
        )

    def _on_poll(self) -> None:
        if self.finished:
            return
        if not self.started:
            if self._matched() and (self._gate is None or self._gate.allows(0.0)):
                self.started = True
                self.node.get_logger().info(
                    f"damper matched: lockstep starts, step {self.step:g} s"
                )
                self._send()
            return
        if self._waiting and time.monotonic() - self._sent_wall > self.wrench_timeout:
            self.counters.held_steps += 1
            self.node.get_logger().warning(
                f"no damper_wrench for t = {self.now:.6f} s within {self.wrench_timeout:g} s: "
                f"last wrench held ({self.counters.held_steps} steps so far)",
                throttle_duration_sec=2.0,
            )
            self._advance()

    def _on_clock(self, msg: Clock) -> None:
        tick = time_seconds(msg.clock)
        if self._gate is None or not math.isfinite(tick) or self.finished:
            return
        if self._gate.tick(tick) and self.started:  # the clock's owner was reset
            self._on_reset(Trigger.Request(), Trigger.Response())
        elif self._due:
            self._send_when_ticked()

    def _send_when_ticked(self) -> None:
        """Step k now, or (following a clock not yet at t_k) on its tick."""
        self._due = self._gate is not None and not self._gate.allows(self.now)
        if not self._due:
            self._send()

    def _send(self) -> None:
        """Publish /clock, body_motion and imu for t_k; then wait for the wrench."""
        t = self.now
        stamp = time_msg(t)
        self._publish_clock(stamp)
        sample = self.plant.motion(self.step)
        msg = self._motion_msg
        msg.header.stamp = stamp
        _put(msg.angular_velocity, sample.omega)
        _put(msg.angular_acceleration, sample.omega_dot)
        _put(msg.linear_acceleration, sample.accel)
        qx, qy, qz, qw = self.plant.quaternion
        o = msg.orientation
        o.x, o.y, o.z, o.w = qx, qy, qz, qw
        msg.step = self.step
        msg.sequence = self.k
        self._publish_imu(stamp)
        self._waiting = True
        self._sent_wall = time.monotonic()
        self.motion_pub.publish(msg)

    def _publish_clock(self, stamp: Any) -> None:
        if self.clock_pub is not None:
            self.clock_pub.publish(Clock(clock=stamp))

    def _publish_imu(self, stamp: Any) -> None:
        imu = self._imu
        imu.header.stamp = stamp
        qx, qy, qz, qw = self.plant.quaternion
        o = imu.orientation
        o.x, o.y, o.z, o.w = qx, qy, qz, qw
        _put(imu.angular_velocity, self.plant.omega)
        self.imu_pub.publish(imu)

    def _on_wrench(self, msg: WrenchStamped) -> None:
        if not self._waiting or self.finished:
            self.counters.stale_wrenches += 1
            return
        stamp = time_seconds(msg.header.stamp)
        if abs(stamp - self.now) > 0.5e-9 + 1e-12 * self.now:
            self.counters.stale_wrenches += 1  # an answer for another step (late)
            return
        f, tq = msg.wrench.force, msg.wrench.torque
        if not _finite(f.x, f.y, f.z, tq.x, tq.y, tq.z):
            self.counters.rejected_wrenches += 1
            self.node.get_logger().warning(
                f"non-finite damper_wrench rejected ({self.counters.rejected_wrenches} so far)",
                throttle_duration_sec=2.0,
            )
            return
        self.counters.latencies.append(time.monotonic() - self._sent_wall)
        self._wrench = Wrench(force=(f.x, f.y, f.z), torque=(tq.x, tq.y, tq.z))
        self._advance()

    def _advance(self) -> None:
        """Integrate to t_{k+1} with the held wrench; then the next step or the end."""
        self._waiting = False
        t = self.now
        torque = self._schedule.torque.at(t)
        try:
            self.plant.advance(self.step, self._wrench, torque)
        except NutationSimError as exc:
            self.node.get_logger().error(f"host integration failed at t = {t:.6f} s: {exc}")
            self._finish()
            return
        self.k += 1
        self.counters.steps += 1
        for impulse in self._schedule.impulses.pop_due(self.now + 1e-12):
            self.plant.apply_impulse(impulse)
            self.node.get_logger().info(f"impulse {list(impulse)} N m s at t = {self.now:.6f} s")
        if self.duration > 0.0 and self.now >= self.duration - 0.5 * self.step:
            self._finish()
            return
        self._send_when_ticked()

    def _finish(self) -> None:
        self.finished = True
        stamp = time_msg(self.now)
        self._publish_clock(stamp)
        self._publish_imu(stamp)
        c = self.counters
        self.node.get_logger().info(
            f"lockstep done at t = {self.now:.6f} s: {c.steps} steps, {c.held_steps} held, "
            f"{c.rejected_wrenches} wrenches rejected; {latency_summary(c.latencies)}"
        )
        if self.on_finish is not None:
            self.on_finish()

    # -- inputs ------------------------------------------------------------------
    def _on_torque(self, msg: WrenchStamped) -> None:
        t = msg.wrench.torque
        torque = (float(t.x), float(t.y), float(t.z))
        if not _finite(*torque) or math.sqrt(sum(v * v for v in torque)) > self.max_torque:
            self.counters.rejected_wrenches += 1
            self.node.get_logger().warning(f"external torque {list(torque)} rejected")
            return
        self._schedule.torque.hold(torque, self.now, self.torque_hold)

    def _on_impulse(
        self, request: ApplyImpulse.Request, response: ApplyImpulse.Response
    ) -> ApplyImpulse.Response:
        v = request.impulse
        impulse = (float(v.x), float(v.y), float(v.z))
        when = float(request.time)
        if not _finite(*impulse, when):
            response.success, response.message = False, "impulse and time must be finite"
        elif math.sqrt(sum(c * c for c in impulse)) > self.max_impulse:
            response.success = False
            response.message = f"impulse magnitude exceeds max_impulse = {self.max_impulse:g} N m s"
        else:
            # Applied at the first step boundary at or after the requested time.
            k_at = boundary_index(when, self.k, self.step, sent=self._waiting)
            if k_at <= self.k:
                self.plant.apply_impulse(impulse)
            else:
                self._schedule.impulses.push(k_at * self.step, impulse)
            response.success = True
            response.message = f"impulse {list(impulse)} N m s at t = {k_at * self.step:.6f} s"
            response.time = k_at * self.step
        w = self.plant.omega
        response.angular_velocity = Vector3(x=w[0], y=w[1], z=w[2])
        return response

    def _on_reset(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        self.plant.reset()
        self.k = 0
        self._wrench = Wrench()
        self._schedule.clear()
        response.success, response.message = True, "host reset to t = 0"
        self.node.get_logger().info(response.message)
        if self.started and not self.finished:
            self._send_when_ticked()  # an answer still due for the old time is stale
        return response


def latency_summary(latencies: list[float]) -> str:
    """``latency_ms p50=... p90=... p99=... max=...`` of wall-clock latencies [s]."""
    if not latencies:
        return "latency_ms none"
    lat = sorted(latencies)

    def pct(q: float) -> float:
        return 1e3 * lat[min(len(lat) - 1, int(q * len(lat)))]

    return (
        f"latency_ms p50={pct(0.5):.3f} p90={pct(0.9):.3f} p99={pct(0.99):.3f} "
        f"max={1e3 * lat[-1]:.3f}"
    )


def _put(vec: Any, values: tuple[float, float, float]) -> None:
    vec.x, vec.y, vec.z = float(values[0]), float(values[1]), float(values[2])
