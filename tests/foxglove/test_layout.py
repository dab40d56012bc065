"""The Foxglove layout (tools/foxglove/nutation-sim.layout.json) is well formed; the
demo test (test_foxglove_decode.py) resolves each of its paths in a demo bag."""

from __future__ import annotations

from layout_check import (
    PANEL_TYPES,
    TIMESTAMP_METHODS,
    leaves,
    load_layout,
    message_paths,
    scene_topics,
    scripts,
)


def test_layout_structure() -> None:
    layout = load_layout()
    assert set(layout) == {
        "configById",
        "globalVariables",
        "userNodes",
        "playbackConfig",
        "layout",
    }
    panels = leaves(layout["layout"])
    assert sorted(panels) == sorted(layout["configById"])  # every panel placed once
    assert {p.split("!", 1)[0] for p in panels} <= PANEL_TYPES
    for panel_id, config in layout["configById"].items():
        if panel_id.startswith("Plot!"):
            assert config["xAxisVal"] == "timestamp" and config["paths"]
            for series in config["paths"]:
                assert series["enabled"] is True
                assert series["timestampMethod"] in TIMESTAMP_METHODS
                assert series["value"].startswith("/") and "." in series["value"]


def test_layout_plots_the_rates_slider_estimate_and_attitude() -> None:
    layout = load_layout()
    plotted = {f"{topic}.{path}" for _, topic, path in message_paths(layout)}
    for wanted in (
        "/damper_state.p",
        "/damper_state.q",
        "/damper_state.r",
        "/damper_state.y",
        "/decay_estimate.t_hat",
        "/decay_estimate.t_hat_lower",
        "/decay_estimate.t_hat_upper",
        "/damper_state.orientation.w",
        "/studio_script/nutation_rate.log10_magnitude",
    ):
        assert wanted in plotted, wanted
    # |q + i r| comes from a user script reading q and r of the damper state
    assert scripts(layout) == {
        "/studio_script/nutation_rate": (["/damper_state"], ["q", "r", "header"])
    }


def test_layout_has_a_3d_panel_of_the_markers() -> None:
    """The 3D panel shows the dynamics node's ``visualization`` topic in the fixed
    frame the node's ``visualization.frame`` names by default, with the camera near
    the body (sizes of 0.1 m) rather than Foxglove's default of 20 m."""
    layout = load_layout()
    assert scene_topics(layout) == [("3D!exposure", "/visualization")]
    config = layout["configById"]["3D!exposure"]
    assert config["followTf"] == "world"
    assert 0.1 < config["cameraState"]["distance"] < 5.0
    assert config["cameraState"]["near"] <= 0.01  # the trace's circles are millimetres
    grid = [layer for layer in config["layers"].values() if layer["layerId"] == "foxglove.Grid"]
    assert grid and grid[0]["frameId"] == "world"


def test_layout_frame_is_the_nodes_default() -> None:
    import pytest

    pytest.importorskip("rclpy", reason="rclpy is not importable (run through `make test`)")
    from nutation_sim.nodes._tables import VISUALIZATION_PARAMETERS

    frame = next(p for p in VISUALIZATION_PARAMETERS if p.name == "visualization.frame")
    assert load_layout()["configById"]["3D!exposure"]["followTf"] == frame.default
