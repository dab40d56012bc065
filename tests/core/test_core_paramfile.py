"""ROS 2 parameter YAML files -> DamperParameters, model, InitialState."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from nutation_sim.config.paramfile import (
    load_parameter_file,
    load_parameters,
    parameters_from_mapping,
)
from nutation_sim.core import predict
from nutation_sim.errors import InputFileError, ParameterError

CONFIGS = ["spin_table.yaml", "fig3.yaml", "fig4.yaml", "fig5.yaml"]


@pytest.mark.parametrize("name", CONFIGS)
def test_shipped_configs_load_and_state_their_groups(name: str, config_dir: Path) -> None:
    params, model, initial = load_parameters(config_dir / name, "dynamics")
    assert model == "paper"
    assert initial.r > 0
    groups = params.to_groups()
    assert groups["frequency_ratio"] == pytest.approx(1.1, rel=1e-8)
    assert groups["damping_ratio"] == pytest.approx(0.5, rel=1e-8)
    assert groups["inertia_ratio"] == pytest.approx(1.2, rel=1e-12)
    if name == "spin_table.yaml":
        assert groups["mass_ratio"] == pytest.approx(1.35e-2, rel=1e-12)
        assert params.spin_rate == pytest.approx(6 * math.pi, rel=1e-12)
    else:
        assert groups["mass_ratio"] == pytest.approx(6.46e-4, rel=1e-12)
    pred = predict(params, model, initial.r)
    assert pred.y_max_approx is not None and pred.y_max_approx < params.slider_travel


def _write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "params.yaml"
    path.write_text(text, encoding="utf-8")
    return path


BODY = """
    spin_rate: 10.0
    inertia: {spin: 1.2, transverse: 1.0}
    slider:
      mass: 0.5
      offset: 0.1
      stiffness: 100.0
      damping: 2.0
"""


def test_wildcard_then_node_sections_and_flattening(tmp_path: Path) -> None:
    path = _write(
        tmp_path,
        "/**:\n  ros__parameters:" + BODY + "    publish_rate: 100.0\n"
        "/sim/dynamics:\n  ros__parameters:\n    slider: {travel: 0.02}\n    model: coupled\n"
        "estimator:\n  ros__parameters:\n    model: paper\n",
    )
    flat = load_parameter_file(path, "/sim/dynamics")
    assert flat["inertia.spin"] == 1.2 and flat["slider.travel"] == 0.02
    assert flat["model"] == "coupled"
    params, model, _ = parameters_from_mapping(flat)
    assert model == "coupled" and params.slider_travel == 0.02
    assert load_parameter_file(path, "estimator")["model"] == "paper"
    with pytest.raises(InputFileError, match="'model' differs between sections"):
        load_parameter_file(path)


def test_node_only_keys_are_ignored_and_misspelt_physics_rejected(tmp_path: Path) -> None:
    mapping = load_parameter_file(_write(tmp_path, "dynamics:\n  ros__parameters:" + BODY))
    extra = {"publish_rate": 1000.0, "imu.noise": 0.1, "use_sim_time": True, "frame_id": "body"}
    params, model, initial = parameters_from_mapping({**mapping, **extra, "initial.r": 0.2})
    assert model == "paper" and initial.r == 0.2 and params.slider_mass == 0.5
    with pytest.raises(
        ParameterError, match=r"unknown parameter 'slider.stifness'.*'slider.stiffness'"
    ):
        parameters_from_mapping({**mapping, "slider.stifness": 3.0})
    with pytest.raises(ParameterError, match=r"initial.r must be finite"):
        parameters_from_mapping({**mapping, "initial.r": math.inf})
    with pytest.raises(ParameterError, match="model must be one of"):
        parameters_from_mapping({**mapping, "model": "exact"})
    with pytest.raises(ParameterError, match="slider_mass must be positive"):
        parameters_from_mapping({**mapping, "slider.mass": -1.0})


@pytest.mark.parametrize(
    ("text", "needle"),
    [
        ("a: [1, 2\n", "not valid YAML"),
        ("- 1\n- 2\n", "at the top level"),
        ("dynamics:\n  params: {}\n", "no 'ros__parameters'"),
        ("dynamics:\n  ros__parameters: 3\n", "is not a mapping"),
    ],
)
def test_bad_files_name_the_path(tmp_path: Path, text: str, needle: str) -> None:
    path = _write(tmp_path, text)
    with pytest.raises(InputFileError, match=needle) as info:
        load_parameter_file(path)
    assert str(path) in str(info.value)


def test_missing_file(tmp_path: Path) -> None:
    with pytest.raises(InputFileError, match="not found") as info:
        load_parameters(tmp_path / "nope.yaml")
    assert "nope.yaml" in str(info.value)
