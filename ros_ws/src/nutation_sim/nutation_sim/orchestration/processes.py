"""Running the suite's nodes as separate processes and waiting on the ROS graph.

What the demo (and any other orchestration, e.g. a co-simulation) needs: start an
installed executable with its log captured to a file, notice when it dies early,
stop it the way ``ros2 launch`` does (SIGINT, then SIGKILL after a timeout), and
wait for conditions on the ROS graph (subscriber counts, services, replies) with a
deadline, never on a fixed sleep. rclpy is imported lazily so the module can be
imported without a ROS 2 environment.
"""

from __future__ import annotations

import signal
import subprocess
import time
from collections.abc import Callable, Iterable
from pathlib import Path
from types import TracebackType
from typing import Any

from nutation_sim.errors import NutationSimError


class OrchestrationError(NutationSimError):
    """A node process died early, a wait timed out, or a node exited with an error."""


class NodeProcess:
    """One node started as a process, stdout and stderr captured to ``<name>.log``."""

    def __init__(self, name: str, argv: list[str], log_dir: Path) -> None:
        self.name = name
        self.log_path = log_dir / f"{name}.log"
        self._log = self.log_path.open("w")
        self.proc = subprocess.Popen(argv, stdout=self._log, stderr=subprocess.STDOUT)

    def check_alive(self) -> None:
        """Raises:
        OrchestrationError: the process has exited (with the last lines of its log).
        """
        code = self.proc.poll()
        if code is None:
            return
        tail = self.log_path.read_text(errors="replace").strip().splitlines()[-5:]
        detail = ": " + " | ".join(tail) if tail else ""
        raise OrchestrationError(f"{self.name} exited early with code {code}{detail}")

    def stop(self, timeout: float = 20.0) -> int:
        """SIGINT, wait up to ``timeout`` [s], then SIGKILL; the exit code."""
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGINT)
            try:
                self.proc.wait(timeout=timeout)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        self._log.close()
        return int(self.proc.returncode)


class GraphSession:
    """An rclpy context with one helper node, for watching and driving the graph.

    Use as a context manager; ``processes`` started through :meth:`start` are
    checked on every wait (a dead node ends the wait at once with its log) and
    stopped by :meth:`stop_all` in the order given.
    """

    def __init__(self, node_name: str, log_dir: Path) -> None:
        import rclpy
        from rclpy.context import Context
        from rclpy.executors import SingleThreadedExecutor

        self.log_dir = log_dir
        self.processes: list[NodeProcess] = []
        self.context = Context()
        rclpy.init(
            context=self.context, signal_handler_options=rclpy.signals.SignalHandlerOptions.NO
        )
        self.node: Any = rclpy.create_node(node_name, context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)

    def __enter__(self) -> GraphSession:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()

    def start(self, name: str, argv: list[str]) -> NodeProcess:
        process = NodeProcess(name, argv, self.log_dir)
        self.processes.append(process)
        return process

    def spin_until(self, what: str, condition: Callable[[], bool], limit: float) -> None:
        """Spin the helper node until ``condition()`` holds.

        Raises:
            OrchestrationError: a started process died, or ``limit`` [s] passed.
        """
        deadline = time.monotonic() + limit
        while not condition():
            for process in self.processes:
                process.check_alive()
            if time.monotonic() > deadline:
                raise OrchestrationError(f"timed out after {limit:.0f} s waiting for {what}")
            self.executor.spin_once(timeout_sec=0.02)

    def call(self, client: Any, request: Any, limit: float) -> Any:
        """Wait for the service, call it, wait for the reply; the reply."""
        self.spin_until(f"service {client.srv_name}", client.service_is_ready, limit)
        future = client.call_async(request)
        self.spin_until(f"reply of {client.srv_name}", future.done, limit)
        return future.result()

    def stop_all(self, order: Iterable[str] = ()) -> dict[str, int]:
        """Stop every process, those named in ``order`` first; their exit codes."""
        rank = {name: i for i, name in enumerate(order)}
        codes: dict[str, int] = {}
        for process in sorted(self.processes, key=lambda p: rank.get(p.name, len(rank))):
            codes[process.name] = process.stop()
        return codes

    def close(self) -> None:
        from rclpy.utilities import try_shutdown

        self.executor.shutdown()
        self.node.destroy_node()
        try_shutdown(context=self.context)
