"""The dynamics node's ``visualization`` markers, recorded by the recorder node, read
by Foxglove's own decoders: every MarkerArray decodes, the Foxglove layout's 3D
panel finds its topic, and the spin-axis trace is the paper's time exposure: its
angular radius about the angular momentum is the nutation angle damper_state
reports at the same stamps (to 1e-6 rad), and the damper shrinks it (Fig. 7)."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from foxglove_stack import Decoded, assert_complete, assert_same_messages, decode

pytestmark = [pytest.mark.ros, pytest.mark.slow]

POSITION = (0.5, -1.0, 0.25)  # visualization.position [m]
RATE = 100.0  # publish_rate [Hz]: one trace point per 10 ms


def _stamp(header: dict[str, Any]) -> float:
    return int(header["stamp"]["sec"]) + 1e-9 * int(header["stamp"]["nanosec"])


def _rotate(q: dict[str, float], v: np.ndarray) -> np.ndarray:
    u, s = np.array([q["x"], q["y"], q["z"]]), q["w"]
    t = 2.0 * np.cross(u, v)
    out: np.ndarray = v + s * t + np.cross(u, t)
    return out


def _angle(a: np.ndarray, b: np.ndarray) -> float:
    return math.atan2(float(np.linalg.norm(np.cross(a, b))), float(a @ b))


@pytest.fixture(scope="module")
def marker_bag(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Any]:
    pytest.importorskip("rclpy", reason="rclpy is not importable (run through `make test`)")
    pytest.importorskip("nutation_msgs", reason="nutation_msgs is not built (run `make setup`)")
    from studies.time_exposure import record_exposure_run

    bag = tmp_path_factory.mktemp("markers") / "bag"
    overrides = {"visualization.position": list(POSITION), "publish_rate": RATE}
    run = record_exposure_run(bag, duration=7.0, overrides=overrides, time_scale=2.0)
    return bag, run


@pytest.fixture(scope="module")
def decoded(node: str, marker_bag: tuple[Path, Any]) -> Decoded:
    return decode(marker_bag[0], node)


def test_markers_decode_in_foxglove_and_trace_radius_is_the_nutation_angle(
    decoded: Decoded, marker_bag: tuple[Path, Any]
) -> None:
    bag, run = marker_bag
    written = assert_complete(decoded, bag)
    assert written["/damper_state"] == run.steps
    assert written["/visualization"] == run.markers >= 20
    assert decoded.channels["/visualization"]["schema"] == "visualization_msgs/msg/MarkerArray"
    assert assert_same_messages(decoded, bag) == written
    states = {
        round(_stamp(e["message"]["header"]) * RATE): e["message"]
        for e in decoded.messages["/damper_state"]
    }
    checked = 0
    for entry in decoded.messages["/visualization"]:
        markers = {m["ns"]: m for m in entry["message"]["markers"]}
        assert set(markers) == {"body", "rail", "slider", "trace", "momentum"}
        assert {m["header"]["frame_id"] for m in markers.values()} == {"world"}
        body, trace = markers["body"], markers["trace"]
        assert [body["pose"]["position"][k] for k in "xyz"] == pytest.approx(POSITION)
        assert (body["type"], trace["type"], trace["action"]) == (3, 4, 0)  # CYLINDER, LINE_STRIP
        origin = np.array(POSITION)
        last = round(_stamp(trace["header"]) * RATE)
        points = trace["points"]
        assert len(points) == min(last, 500 + 1)  # 5 s of 10 ms steps, from the first step
        arrow = markers["momentum"]["points"]
        arrow_dir = np.array([arrow[1][k] - arrow[0][k] for k in "xyz"])
        for j, point in enumerate(reversed(points)):
            state = states[last - j]  # the damper_state of the same stamp
            h = _rotate(
                state["orientation"], np.array([state["angular_momentum_body"][k] for k in "xyz"])
            )
            tip = np.array([point[k] for k in "xyz"]) - origin
            assert _angle(tip, h) == pytest.approx(state["nutation_angle"], abs=1e-6)
            checked += 1
            if j == 0:  # the arrow: the angular momentum at the marker's stamp
                assert _angle(arrow_dir, h) < 1e-9
    assert checked > 20 * 400
    # Fig. 7: the impulse at 1 s makes circles; 6 s later the damper has shrunk them.
    angles = [states[k]["nutation_angle"] for k in sorted(states)]
    peak = max(angles)
    assert peak > 0.01 and angles[-1] < 0.1 * peak
    assert max(angles[: int(0.99 * RATE)]) < 1e-12  # nothing before the impulse


def test_layout_3d_panel_shows_the_recorded_markers(decoded: Decoded) -> None:
    from layout_check import check_scene_topics_in

    assert check_scene_topics_in(decoded.messages) >= 1
