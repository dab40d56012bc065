"""Fixtures of the node tests (see ros_harness.py for the helpers)."""

from __future__ import annotations

from collections.abc import Iterator

import pytest

pytest.importorskip("rclpy", reason="rclpy is not importable (run through `make test`)")
pytest.importorskip("nutation_msgs", reason="nutation_msgs is not built (run `make setup`)")

from ros2_tools import ros2_tools  # noqa: F401 (upstream ros2cli and launch, for children)
from ros_harness import RosHarness


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    for item in items:
        if "tests/nodes/" in str(item.fspath):
            item.add_marker(pytest.mark.ros)


@pytest.fixture
def ros() -> Iterator[RosHarness]:
    harness = RosHarness()
    try:
        yield harness
    finally:
        harness.close()
