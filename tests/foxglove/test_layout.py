"""The Foxglove layout (tools/foxglove/nutation-sim.layout.json) is well formed; the
demo test (test_foxglove_decode.py) resolves each of its paths in a demo bag."""

from __future__ import annotations

from layout_check import (
    PANEL_TYPES,
    TIMESTAMP_METHODS,
    leaves,
    load_layout,
    message_paths,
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
