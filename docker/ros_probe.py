"""A tiny rclpy talker and listener for checking that DDS reaches across containers.

    python docker/ros_probe.py talk   [--topic T] [--type pkg/msg/Name] [--rate HZ] [--duration S]
    python docker/ros_probe.py listen [--topic T] [--type pkg/msg/Name] [--count N] [--timeout S]

`talk` publishes default-constructed messages of the type (std_msgs/msg/String
carries a counter). `listen` exits 0 once it has received --count messages on the
topic, 1 if the timeout passes first; it prints one summary line either way.
Used by docker/docker-test.sh; with --type nutation_msgs/msg/DamperState and
--topic /damper_state it waits for the real dynamics node instead.
"""

from __future__ import annotations

import argparse
import importlib
import sys
import time
from typing import Any


def message_type(name: str) -> Any:
    """Import a ROS message class from its 'pkg/msg/Name' (or 'pkg.msg.Name') name."""
    parts = name.replace(".", "/").split("/")
    if len(parts) != 3:
        raise SystemExit(f"ros_probe: type must look like pkg/msg/Name, not {name!r}")
    package, kind, cls = parts
    return getattr(importlib.import_module(f"{package}.{kind}"), cls)


def talk(args: argparse.Namespace) -> int:
    import rclpy
    from rclpy.executors import ExternalShutdownException

    rclpy.init()
    node = rclpy.create_node("ros_probe_talker")
    msg_cls = message_type(args.type)
    pub = node.create_publisher(msg_cls, args.topic, 10)
    sent = 0

    def tick() -> None:
        nonlocal sent
        msg = msg_cls()
        if hasattr(msg, "data") and isinstance(msg.data, str):
            msg.data = f"ros_probe {sent}"
        pub.publish(msg)
        sent += 1

    node.create_timer(1.0 / args.rate, tick)
    end = time.monotonic() + args.duration if args.duration > 0 else float("inf")
    try:
        while rclpy.ok() and time.monotonic() < end:
            rclpy.spin_once(node, timeout_sec=0.1)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    print(f"ros_probe talk: sent {sent} {args.type} on {args.topic}", flush=True)
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


def listen(args: argparse.Namespace) -> int:
    import rclpy

    rclpy.init()
    node = rclpy.create_node("ros_probe_listener")
    got: list[float] = []
    start = time.monotonic()
    node.create_subscription(
        message_type(args.type), args.topic, lambda _m: got.append(time.monotonic()), 10
    )
    while time.monotonic() - start < args.timeout and len(got) < args.count:
        rclpy.spin_once(node, timeout_sec=0.1)
    ok = len(got) >= args.count
    first = f", first after {got[0] - start:.2f} s" if got else ""
    print(
        f"ros_probe listen: {'OK' if ok else 'TIMEOUT'}: received {len(got)}/{args.count} "
        f"{args.type} on {args.topic} within {args.timeout:g} s{first}",
        flush=True,
    )
    node.destroy_node()
    rclpy.try_shutdown()
    return 0 if ok else 1


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("mode", choices=["talk", "listen"])
    parser.add_argument("--topic", default="/ros_probe")
    parser.add_argument("--type", default="std_msgs/msg/String")
    parser.add_argument("--rate", type=float, default=20.0, help="talk: messages per second")
    parser.add_argument("--duration", type=float, default=0.0, help="talk: seconds (0: forever)")
    parser.add_argument("--count", type=int, default=5, help="listen: messages to wait for")
    parser.add_argument("--timeout", type=float, default=30.0, help="listen: seconds")
    args = parser.parse_args(argv)
    return talk(args) if args.mode == "talk" else listen(args)


if __name__ == "__main__":
    sys.exit(main())
