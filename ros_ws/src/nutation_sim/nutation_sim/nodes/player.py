"""The ``player`` node: replays a rosbag2 MCAP bag (ours or any rosbag2 wrote).

Every message is published as the serialized bytes stored in the bag (raw
publish), with the recorded timing on an absolute schedule against the monotonic
clock, so lateness never accumulates (:class:`nutation_sim.bag.playback.Playback`).
A playback thread does the waiting and publishing; the executor serves the services.

Publishers use the QoS the bag's publishers offered (``offered_qos_profiles``):
best-effort if any of them was, transient-local if all were, so latched topics
such as ``decay_prediction`` are replayed latched. With a ``start_offset`` the
last message of each latched topic before the offset is published at the start.

Parameters
  bag                 bag directory or .mcap file (required)
  rate                playback speed factor (settable while playing) [1]
  loop                start again at the end
  start_offset        skip this much of the bag's beginning [s]
  topics              topics to play (unset: all)
  remap               "from:=to" renames of bag topics
  clock               publish /clock with the playback time
  clock_rate          /clock rate between messages [Hz]
  start_paused        wait for the resume service before playing
  wait_for_subscribers          delay the start until every topic with messages has a
                                subscriber
  wait_for_subscribers_timeout  ...but at most this long [s]
Services (std_srvs/Trigger)
  pause, resume, toggle_paused  pause keeps the playback time; resume goes on from it
  get_status                    the message says state, playback time and counts

A missing, corrupt or truncated bag is a one-line error and exit code 2. At the
end (without ``loop``) the node logs a summary and exits with code 0.
"""

from __future__ import annotations

import sys
import threading
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy
from rosgraph_msgs.msg import Clock
from std_srvs.srv import Trigger

from nutation_sim.bag import BagReader, SchemaStore
from nutation_sim.bag.errors import BagError, UnknownTypeError
from nutation_sim.bag.playback import (
    Playback,
    one_line,
    parse_remaps,
    select_topics,
    type_mismatch,
)
from nutation_sim.errors import ParameterError
from nutation_sim.nodes._bag_support import VOLATILE_DEPTH, get_message, replay_qos
from nutation_sim.nodes._common import EXIT_BAD_PARAMETERS, EXIT_OK, run_node
from nutation_sim.nodes._parameters import HUGE, NodeParameters, Param

CLOCK_TOPIC = "/clock"

_exit_status = EXIT_OK  # set by a player that failed while playing (read by main)


@dataclass
class _Track:
    """One bag topic being played."""

    bag_topic: str
    out_topic: str
    type: str
    publisher: Any
    latched: bool
    messages: int = 0
    """Messages of this topic in the bag."""
    published: int = 0


PARAMETERS = (
    Param("bag", "", "Bag directory or .mcap file (required)", read_only=True),
    Param("rate", 1.0, "Playback speed factor [1]", range=(1e-6, 1e6)),
    Param("loop", False, "Play again at the end", read_only=True),
    Param(
        "start_offset",
        0.0,
        "Skip this much of the bag's beginning [s]",
        range=(0.0, HUGE),
        read_only=True,
    ),
    Param("topics", Parameter.Type.STRING_ARRAY, "Bag topics to play; unset: all", read_only=True),
    Param(
        "remap",
        Parameter.Type.STRING_ARRAY,
        "Renames 'from:=to' of bag topics",
        read_only=True,
    ),
    Param("clock", False, "Publish /clock with the playback time", read_only=True),
    Param(
        "clock_rate",
        100.0,
        "/clock rate between messages [Hz]",
        range=(0.01, 1e4),
        read_only=True,
    ),
    Param("start_paused", False, "Start paused (call resume to play)", read_only=True),
    Param(
        "wait_for_subscribers",
        False,
        "Delay the start until every played topic has a subscriber",
        read_only=True,
    ),
    Param(
        "wait_for_subscribers_timeout",
        10.0,
        "Longest wait for subscribers; then play anyway [s]",
        range=(0.0, HUGE),
        read_only=True,
    ),
)


class PlayerNode(Node):
    """Replays a bag with its original timing."""

    def __init__(self, *, shutdown_on_end: bool = True, **kwargs: Any) -> None:
        super().__init__("player", **kwargs)
        self._config = NodeParameters(self, PARAMETERS, apply=self._apply_parameters)
        value = self._config
        self._shutdown_on_end = shutdown_on_end
        self._wait_subscribers = bool(value["wait_for_subscribers"])
        self._wait_timeout = float(value["wait_for_subscribers_timeout"])
        self._reader = self._open_bag()
        self._playback = Playback(
            self._reader,
            list(self._tracks),
            start_ns=self._start_ns,
            rate=float(value["rate"]),
            paused=bool(value["start_paused"]),
            loop=bool(value["loop"]),
            clock_period=1.0 / float(value["clock_rate"]),
        )
        self.finished = threading.Event()
        """Set when playback has ended (end of bag, error or close)."""
        self.error: str | None = None
        """The error that ended playback, if any."""

        self.create_service(Trigger, "pause", self._on_pause)
        self.create_service(Trigger, "resume", self._on_resume)
        self.create_service(Trigger, "toggle_paused", self._on_toggle)
        self.create_service(Trigger, "get_status", self._on_status)
        self.get_logger().info(self._describe())
        self._thread = threading.Thread(target=self._run, name="player", daemon=True)
        self._thread.start()

    # ------------------------------------------------------------------ set-up
    def _open_bag(self) -> BagReader:
        """The reader, its tracks set up and the start time fixed. A missing, corrupt
        or truncated bag raises BagError, bad parameters ParameterError (exit code 2)."""
        value = self._config
        path = str(value["bag"]).strip()
        if not path:
            raise ParameterError("bag is required: the bag directory, e.g. -p bag:=run1")
        try:
            reader = BagReader(path)
        except BagError as exc:
            exc.args = (one_line(str(exc)),)  # run_node prints it as one line
            raise
        self._reader = reader
        try:
            self._setup_tracks(value["topics"], value["remap"], bool(value["clock"]))
            offset = float(value["start_offset"])
            self._start_ns = reader.start_time_ns + round(offset * 1e9)
            if reader.message_count and self._start_ns > reader.end_time_ns:
                raise ParameterError(
                    f"start_offset {offset} s is beyond the end of the bag "
                    f"({reader.duration_ns / 1e9:.3f} s long)"
                )
        except BaseException:
            reader.close()
            raise
        return reader

    def _describe(self) -> str:
        names = ", ".join(
            t.bag_topic if t.out_topic == t.bag_topic else f"{t.bag_topic} -> {t.out_topic}"
            for t in self._tracks.values()
        )
        return (
            f"playing {self._reader.path} ({self._reader.message_count} messages, "
            f"{self._reader.duration_ns / 1e9:.3f} s) at rate {self._playback.rate:g}: {names}"
            + (" [paused]" if self._playback.paused else "")
        )

    def _setup_tracks(self, topics: Any, remap: Any, clock: bool) -> None:
        bag_topics = {t.name: t for t in self._reader.topics}
        wanted = select_topics(list(bag_topics), topics)
        renames = parse_remaps(remap, bag_topics, self.resolve_topic_name)
        self._clock_pub = self.create_publisher(Clock, CLOCK_TOPIC, 10) if clock else None
        store = SchemaStore()
        self._tracks: dict[str, _Track] = {}
        for name in wanted:
            info = bag_topics[name]
            out = renames.get(name, name)
            if clock and out == CLOCK_TOPIC:
                self.get_logger().warning(f"not playing {name}: the player publishes /clock")
                continue
            try:
                msg_type = get_message(info.type)
            except UnknownTypeError as exc:
                self.get_logger().warning(f"not playing {name}: {exc}")
                continue
            mismatch = type_mismatch(store, name, info.type, info.type_hash)
            if mismatch is not None:
                self.get_logger().warning(mismatch)
            qos = replay_qos(info.offered_qos_profiles)
            self._tracks[name] = _Track(
                bag_topic=name,
                out_topic=out,
                type=info.type,
                publisher=self.create_publisher(msg_type, out, qos),
                latched=qos.durability == DurabilityPolicy.TRANSIENT_LOCAL,
                messages=info.message_count,
            )
        if not self._tracks:
            raise ParameterError(f"nothing to play in {self._reader.path}")

    def _apply_parameters(self, changed: frozenset[str]) -> None:
        """Post-set: a new rate applies from the current playback time on."""
        if "rate" in changed:
            self._playback.rate = float(self._config["rate"])

    # ------------------------------------------------------------------ state
    @property
    def paused(self) -> bool:
        return self._playback.paused

    @property
    def published_count(self) -> int:
        return self._playback.published

    @property
    def playback_time_ns(self) -> int:
        return self._playback.time_ns

    def pause(self) -> bool:
        """Pause; False if already paused."""
        return self._playback.pause()

    def resume(self) -> bool:
        """Resume from the paused playback time; False if not paused."""
        return self._playback.resume()

    # ------------------------------------------------------------------ services
    def _reply(self, response: Trigger.Response, prefix: str = "") -> Any:
        response.success = True
        response.message = prefix + self._playback.status(finished=self.finished.is_set())
        return response

    def _on_pause(self, request: Trigger.Request, response: Trigger.Response) -> Any:
        return self._reply(response, "paused " if self.pause() else "already paused ")

    def _on_resume(self, request: Trigger.Request, response: Trigger.Response) -> Any:
        return self._reply(response, "resumed " if self.resume() else "not paused ")

    def _on_toggle(self, request: Trigger.Request, response: Trigger.Response) -> Any:
        if not self.pause():
            self.resume()
        return self._reply(response)

    def _on_status(self, request: Trigger.Request, response: Trigger.Response) -> Any:
        return self._reply(response)

    # ------------------------------------------------------------------ the playback thread
    def _publish_clock(self, bag_ns: int) -> None:
        if self._clock_pub is not None:
            msg = Clock()
            msg.clock.sec, msg.clock.nanosec = divmod(max(0, bag_ns), 1_000_000_000)
            self._clock_pub.publish(msg)

    def _wait_for_subscribers(self) -> None:
        if not self._wait_subscribers:
            return
        missing = self._playback.wait_for(
            lambda: [
                t.out_topic
                for t in self._tracks.values()
                if t.messages and int(t.publisher.get_subscription_count()) == 0
            ],
            self._wait_timeout,
        )
        if missing:
            self.get_logger().warning(
                f"no subscriber after {self._wait_timeout:g} s on {', '.join(missing)}; "
                "playing anyway"
            )

    def _publish(self, topic: str, data: Any) -> None:
        track = self._tracks[topic]
        track.publisher.publish(data if type(data) is bytes else bytes(data))
        track.published += 1

    def _run(self) -> None:
        global _exit_status
        playback = self._playback
        try:
            self._wait_for_subscribers()
            latched = [name for name, t in self._tracks.items() if t.latched]
            tick = self._publish_clock if self._clock_pub is not None else None
            if not playback.run(self._publish, latched=latched, tick=tick):
                return
            self.get_logger().info(self.summary())
        except BagError as exc:
            self.error = one_line(str(exc))
            _exit_status = EXIT_BAD_PARAMETERS
            self.get_logger().error(f"playback stopped: {self.error}")
        except Exception as exc:
            if self.context.ok() and not playback.stopped:
                self.error = f"{type(exc).__name__}: {exc}"
                _exit_status = EXIT_BAD_PARAMETERS
                self.get_logger().error(f"playback stopped: {self.error}")
            return
        finally:
            self.finished.set()
        if self._shutdown_on_end and not playback.stopped:
            self.context.try_shutdown()

    def summary(self) -> str:
        return self._playback.summary({t.out_topic: t.published for t in self._tracks.values()})

    def close(self) -> None:
        """Stop the playback thread and close the bag (idempotent)."""
        self._playback.stop()
        if self._thread.is_alive() and threading.current_thread() is not self._thread:
            self._thread.join(timeout=5.0)
        self._reader.close()


def main(args: Sequence[str] | None = None) -> int:
    code = run_node(PlayerNode, args)
    return code if code != EXIT_OK else _exit_status


if __name__ == "__main__":
    sys.exit(main())


__all__ = ["CLOCK_TOPIC", "PARAMETERS", "VOLATILE_DEPTH", "PlayerNode", "replay_qos"]
