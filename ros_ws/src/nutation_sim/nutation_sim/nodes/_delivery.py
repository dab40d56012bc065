"""What a node's reliable publishers owe their subscribers when the node ends.

A reliable publisher that is destroyed right after it published takes its last
unacknowledged messages with it: a subscriber that was still receiving them (a
recorder on a busy machine) never gets them, and cannot know they existed. Every
node run by :func:`nutation_sim.nodes._common.run_node` therefore waits, after its
``close()``, until its subscribers have acknowledged what it published, for at most
:data:`DELIVER_TIME` in all.
"""

from __future__ import annotations

import contextlib
import time

from rclpy.duration import Duration
from rclpy.node import Node

#: Longest wait [s], in all, for the acknowledgements at a node's end.
DELIVER_TIME = 0.5


def deliver(node: Node, limit: float = DELIVER_TIME) -> None:
    """Wait until the subscribers of every reliable publisher of ``node`` have
    acknowledged every message, ``limit`` [s] at most in all (best-effort publishers
    return at once). Nothing happens once the node's context is shut down."""
    if not node.context.ok():
        return
    deadline = time.monotonic() + limit
    for publisher in list(node.publishers):
        left = deadline - time.monotonic()
        if left <= 0.0:
            return
        with contextlib.suppress(Exception):  # a destroyed publisher: nothing to deliver
            publisher.wait_for_all_acked(Duration(nanoseconds=int(left * 1e9)))


__all__ = ["DELIVER_TIME", "deliver"]
