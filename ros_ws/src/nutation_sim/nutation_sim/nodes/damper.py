"""The ``damper`` node: the sliding-mass damper as an effector inside a host's simulation.

A thin shell around :class:`nutation_sim.core.effector.RailEffector` (the rail
equation, end stops, the coupling scheme and its limits are documented there).

Subscribes
  body_motion    nutation_msgs/BodyMotion      the host's motion at t_k (lockstep)
Publishes
  damper_wrench  geometry_msgs/WrenchStamped   stamped t_k: force [N] and torque
                 about the body origin [N m] the slider exerts on the body, body
                 axes, the average over [t_k, t_k + step]
  slider_state   nutation_msgs/SliderState     stamped t_k + step: position,
                 velocity, contact, status bits and counters
Services
  apply_slider_impulse  nutation_msgs/ApplySliderImpulse  a linear impulse on the
                 slider along the rail [N s], applied at the first step boundary
                 t_k at or after the requested time: y' jumps by impulse / m and
                 the reaction on the body (-impulse e, and its torque about the
                 origin) is added, spread over the step, to the wrench answered for
                 t_k, so the host receives it (as ``apply_impulse`` of ``dynamics``
                 for the body; :meth:`RailEffector.apply_impulse`)

Time is the host's: the slider's state belongs to the stamps of body_motion (the
node's clock, ``use_sim_time`` true by default, only stamps its logs).

Bad input, as in ``dynamics``:
  * a body_motion with a non-finite field or a negative step is rejected and
    counted (STATUS_INPUT_REJECTED); the last wrench is answered again for its
    stamp so the host does not wait for its timeout; nothing non-finite is ever
    published;
  * a gap (t_k later than the end of the last interval: host messages were missed
    or came late) is bridged with the last motion held and extrapolated
    (STATUS_HOST_HELD, counted);
  * time jumping back (t_k before the last answered t_k: the host was reset, a
    bag looped) resets the slider to its initial state (STATUS_RESET, counted);
  * a repeated stamp is answered with the same wrench again;
  * a slider impulse that is not finite or larger than ``max_impulse`` is refused
    with the reason (nothing scheduled); pending impulses are dropped on a reset.

Parameters (read-only, ranges enforced; NaN and inf rejected): ``slider.mass``
[kg], ``slider.stiffness`` [N/m], ``slider.damping`` [N s/m], ``slider.travel``
[m], ``slider.offset`` [m] (the default rail position (offset, 0, 0)),
``slider.restitution`` [1], ``rail.position`` [m, 3 floats, body axes; empty =
(slider.offset, 0, 0)], ``rail.direction`` [3 floats, body axes, normalised],
``coupling`` (``predictor`` or ``zoh``), ``initial.y`` [m], ``initial.y_dot``
[m/s], ``step`` [s] (used when a message says step 0), ``max_impulse`` [N s].
"""

from __future__ import annotations

import math
import sys
from collections.abc import Sequence
from typing import Any

from geometry_msgs.msg import WrenchStamped
from nutation_msgs.msg import BodyMotion, SliderState
from nutation_msgs.srv import ApplySliderImpulse
from rclpy.node import Node
from rclpy.parameter import Parameter

from nutation_sim.core.effector import BodyMotionSample, RailEffector, SliderConfig, Wrench
from nutation_sim.core.schedule import ImpulseQueue, classify_stamp, stamp_tolerance
from nutation_sim.errors import ParameterError
from nutation_sim.nodes._common import STATE_QOS, run_node, time_msg, time_seconds
from nutation_sim.nodes._parameters import NodeParameters, Param
from nutation_sim.nodes._tables import DAMPER_PARAMETERS

__all__ = ["DamperNode", "main"]

#: The node's parameters (physical defaults: the shipped config/spin_table.yaml's).
PARAMETERS: tuple[Param, ...] = DAMPER_PARAMETERS

_STATUS_INPUT_REJECTED = SliderState.STATUS_INPUT_REJECTED
_STATUS_HOST_HELD = SliderState.STATUS_HOST_HELD
_STATUS_RESET = SliderState.STATUS_RESET


class DamperNode(Node):
    """The effector node (see the module docstring)."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__("damper", **kwargs)
        overrides = getattr(self, "_parameter_overrides", {})
        if "use_sim_time" not in overrides:
            self.set_parameters([Parameter("use_sim_time", Parameter.Type.BOOL, True)])
        values = NodeParameters(self, PARAMETERS).values
        coupling = str(values["coupling"])
        position = values["rail.position"]
        if position is None or len(position) == 0:
            position = [values["slider.offset"], 0.0, 0.0]
        direction = list(values["rail.direction"])
        for name, vec in (("rail.position", position), ("rail.direction", direction)):
            if len(vec) != 3:
                raise ParameterError(f"{name} must be 3 floats, got {list(vec)!r}")
        self._config = SliderConfig(
            mass=values["slider.mass"],
            stiffness=values["slider.stiffness"],
            damping=values["slider.damping"],
            travel=values["slider.travel"],
            position=(float(position[0]), float(position[1]), float(position[2])),
            direction=(float(direction[0]), float(direction[1]), float(direction[2])),
            restitution=values["slider.restitution"],
        )
        self.effector = RailEffector(
            self._config, coupling, values["initial.y"], values["initial.y_dot"]
        )
        self._default_step = values["step"]
        self._max_impulse = float(values["max_impulse"])
        self._impulses: ImpulseQueue[float] = ImpulseQueue()  # slider impulses [N s]
        self.rejected = 0
        self.held = 0
        self.resets = 0
        self._flags = 0
        self._last: tuple[float, Wrench] | None = None  # (t_k, wrench answered)
        self._wrench_msg = WrenchStamped()
        self._state_msg = SliderState()
        self._wrench_pub = self.create_publisher(WrenchStamped, "damper_wrench", STATE_QOS)
        self._state_pub = self.create_publisher(SliderState, "slider_state", STATE_QOS)
        self.create_subscription(BodyMotion, "body_motion", self._on_motion, STATE_QOS)
        self.create_service(ApplySliderImpulse, "apply_slider_impulse", self._on_impulse)
        self.get_logger().info(
            f"slider m = {self._config.mass:g} kg on a rail at {list(self._config.position)} m "
            f"along {list(self._config.direction)}, {coupling} coupling"
        )

    # -- input ---------------------------------------------------------------------
    def _sample(self, msg: BodyMotion) -> BodyMotionSample | None:
        w, wd, a, o = (
            msg.angular_velocity,
            msg.angular_acceleration,
            msg.linear_acceleration,
            msg.orientation,
        )
        numbers = (w.x, w.y, w.z, wd.x, wd.y, wd.z, a.x, a.y, a.z, o.x, o.y, o.z, o.w, msg.step)
        if not all(math.isfinite(v) for v in numbers):
            self._reject(f"non-finite body_motion (sequence {msg.sequence})")
            return None
        if msg.step < 0.0:
            self._reject(f"negative step {msg.step} s")
            return None
        step = msg.step if msg.step > 0.0 else self._default_step
        return BodyMotionSample(
            t=time_seconds(msg.header.stamp),
            omega=(w.x, w.y, w.z),
            omega_dot=(wd.x, wd.y, wd.z),
            accel=(a.x, a.y, a.z),
            step=step,
        )

    def _reject(self, why: str) -> None:
        self.rejected += 1
        self._flags |= _STATUS_INPUT_REJECTED
        self.get_logger().warning(
            f"rejected input ({self.rejected} so far): {why}", throttle_duration_sec=2.0
        )

    def _on_motion(self, msg: BodyMotion) -> None:
        t_k = time_seconds(msg.header.stamp)
        sample = self._sample(msg)
        if sample is None:
            # Answer the last wrench again for this stamp: the host goes on at once.
            held = self._last[1] if self._last is not None else Wrench()
            self._publish(msg, t_k, held, t_k)
            return
        eff = self.effector
        kind = classify_stamp(t_k, self._last[0] if self._last is not None else None, eff.t)
        if kind == "repeat" and self._last is not None:
            self._publish(msg, t_k, self._last[1], eff.t if eff.t is not None else t_k)
            return
        if kind in ("back", "inside"):
            # Back: the host was reset, a bag looped. Inside the last interval: the
            # host shortened its step. Either way the slider starts over there.
            eff.reset()
            self._impulses.clear()
            self.resets += 1
            self._flags |= _STATUS_RESET
            if kind == "back":
                self.get_logger().info(f"time jumped back to {t_k:.6f} s: slider reset")
        elif kind == "gap" and eff.t is not None:
            eff.bridge(t_k)
            self.held += 1
            self._flags |= _STATUS_HOST_HELD
            self.get_logger().warning(
                f"host messages missed before t = {t_k:.6f} s: gap bridged ({self.held} so far)",
                throttle_duration_sec=2.0,
            )
        if eff.t is None:
            eff.t = t_k
        reaction = self._due_impulses(t_k, stamp_tolerance(t_k))
        wrench = eff.answer(sample)
        if reaction is not None:  # the impulse's reaction, spread over the step
            wrench = wrench.plus(reaction, 1.0 / sample.step)
        self._last = (t_k, wrench)
        self._publish(msg, t_k, wrench, t_k + sample.step)

    def _due_impulses(self, t_k: float, tol: float) -> Wrench | None:
        """Apply the impulses due at t_k; their total reaction on the body [N s, N m s]."""
        total: Wrench | None = None
        for impulse in self._impulses.pop_due(t_k + tol):
            reaction = self.effector.apply_impulse(impulse)
            total = reaction if total is None else total.plus(reaction)
            self.get_logger().info(f"slider impulse {impulse:g} N s applied at t = {t_k:.6f} s")
        return total

    def _on_impulse(
        self, request: ApplySliderImpulse.Request, response: ApplySliderImpulse.Response
    ) -> ApplySliderImpulse.Response:
        impulse, when = float(request.impulse), float(request.time)
        if not (math.isfinite(impulse) and math.isfinite(when)):
            response.success, response.message = False, "impulse and time must be finite"
        elif abs(impulse) > self._max_impulse:
            response.success = False
            response.message = (
                f"slider impulse magnitude exceeds max_impulse = {self._max_impulse:g} N s"
            )
        else:
            now = self.effector.t
            due = max(when, now) if now is not None else when
            self._impulses.push(due, impulse)
            response.success = True
            response.message = (
                f"slider impulse {impulse:g} N s at the first step boundary at or after "
                f"t = {due:.6f} s"
            )
            response.time = due
        if not response.success:
            self.get_logger().warning(f"slider impulse refused: {response.message}")
        return response

    # -- output --------------------------------------------------------------------
    def _publish(self, motion: BodyMotion, t_k: float, wrench: Wrench, t_state: float) -> None:
        out = self._wrench_msg
        out.header.stamp = motion.header.stamp  # t_k exactly, as the host sent it
        out.header.frame_id = motion.header.frame_id
        f, tq = out.wrench.force, out.wrench.torque
        f.x, f.y, f.z = wrench.force
        tq.x, tq.y, tq.z = wrench.torque
        self._wrench_pub.publish(out)
        eff = self.effector
        st = self._state_msg
        st.header.stamp = time_msg(max(t_state, 0.0))
        st.header.frame_id = motion.header.frame_id
        st.position, st.velocity = float(eff.y), float(eff.y_dot)
        st.wrench = out.wrench
        st.contact = int(eff.contact)
        st.contact_count = int(eff.contact_count)
        st.status = int(eff.status) | self._flags
        st.sequence = int(motion.sequence)
        st.rejected_count = self.rejected
        st.held_count = self.held
        st.reset_count = self.resets
        self._flags = 0
        self._state_pub.publish(st)


def main(args: Sequence[str] | None = None) -> int:
    return run_node(DamperNode, args)


if __name__ == "__main__":
    sys.exit(main())
