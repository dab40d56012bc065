"""The stack phase before separation: description, parameters, linear and nonlinear growth."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import pytest
from core_cases import CONFIG_DIR

from nutation_sim.config.stackfile import load_stack, stack_from_mapping
from nutation_sim.core import DamperParameters, predict
from nutation_sim.core.stack import Stack, predict_stack, stack_parameters
from nutation_sim.errors import InputFileError, ParameterError

STACK_FILE = CONFIG_DIR / "stack_spin_table.yaml"


def small_stack(**changes: object) -> Stack:
    """A prolate stack (sigma = 0.5) whose nutation grows by a factor ~5 in 20 s in the
    paper's model: quick to integrate, far enough from linear to test the comparison."""
    values: dict[str, object] = {
        "inertia_spin": 0.6,
        "inertia_transverse": 1.2,
        "slider_offset": 0.3,
        "separation_time": 20.0,
        "lateral_rate": 0.02,
        "mass": 40.0,
        "model": "paper",
    }
    values.update(changes)
    return Stack(**values)  # type: ignore[arg-type]


def test_shipped_stack_file_loads() -> None:
    stack, satellite = load_stack(STACK_FILE)
    assert stack.model == "coupled" and stack.mount == "free"
    assert stack.inertia_spin == 1.08 and stack.inertia_transverse == 5.93
    assert stack.slider_offset == 0.48 and stack.mass == 49.76
    assert stack.separation_time == 150.0 and stack.lateral_rate == 0.01
    params = stack_parameters(stack, satellite)
    # The satellite's damper, the stack's body.
    assert params.slider_mass == satellite.slider_mass
    assert params.slider_stiffness == satellite.slider_stiffness
    assert params.slider_damping == satellite.slider_damping
    assert params.spin_rate == satellite.spin_rate
    assert params.inertia_ratio == pytest.approx(1.08 / 5.93)
    assert params.effective_slider_mass == pytest.approx(
        satellite.slider_mass * 49.76 / (satellite.slider_mass + 49.76)
    )


def test_linear_and_nonlinear_angles_agree_while_the_growth_is_small(
    spin_table: DamperParameters,
) -> None:
    result = predict_stack(small_stack(), spin_table)
    pred = result.prediction
    assert pred.regime == "growth" and pred.growth_rate is not None
    assert result.growth_factor == pytest.approx(math.exp(pred.growth_rate * 20.0))
    assert result.growth_factor > 3.0
    # The nutation mode holds nearly all of r0: the linear response grows by about
    # exp(alpha t).
    assert result.rate_factor_linear == pytest.approx(result.growth_factor, rel=0.05)
    assert result.angle_linear == pytest.approx(
        math.atan(math.tan(result.initial_angle) * result.rate_factor_linear), rel=0.01
    )
    # The nonlinear run grows as the linear theory says (small angles, no end stops).
    assert result.end_stop_contacts == 0
    assert result.angle_nonlinear == pytest.approx(result.angle_linear, rel=2e-3)
    assert result.angle_nonlinear_max >= result.angle_nonlinear
    assert result.slider_max < result.parameters.slider_travel


@pytest.mark.parametrize("mount", ["pivot", "free"])
def test_the_coupled_stack_grows_slower_than_the_paper_says(
    mount: str, spin_table: DamperParameters
) -> None:
    stack = small_stack(mount=mount, separation_time=5.0)
    paper = predict_stack(stack, spin_table)
    coupled = predict_stack(dataclasses.replace(stack, model="coupled"), spin_table)
    assert paper.prediction.growth_rate is not None
    assert coupled.prediction.growth_rate is not None
    # To first order the ratio is 1 + 2 (sigma - 1)/(1 + (sigma - 1)^2) = 0.2 at sigma 0.5.
    ratio = coupled.prediction.growth_rate / paper.prediction.growth_rate
    assert 0.1 < ratio < 0.4
    assert coupled.angle_nonlinear == pytest.approx(coupled.angle_linear, rel=1e-4)


def test_growth_saturates_at_the_end_stops(spin_table: DamperParameters) -> None:
    """Past the linear range the slider meets its stops and the run's angle departs
    from the linear exp(alpha t); nothing in the result is NaN."""
    result = predict_stack(small_stack(lateral_rate=0.5, separation_time=30.0), spin_table)
    assert result.end_stop_contacts > 0
    assert result.slider_max <= result.parameters.slider_travel * (1 + 1e-9)
    values = result.to_dict()
    assert all(v is None or not isinstance(v, float) or math.isfinite(v) for v in values.values())
    assert result.angle_linear < math.pi / 2


def test_sigma_one_stack_is_not_driven_in_the_paper_model(spin_table: DamperParameters) -> None:
    stack = small_stack(inertia_spin=1.2, separation_time=2.0)
    result = predict_stack(stack, spin_table)
    assert result.prediction.regime == "not_driven"
    assert result.growth_factor == 1.0
    assert result.angle_nonlinear == pytest.approx(result.initial_angle, rel=0.01)


@pytest.mark.parametrize(
    ("changes", "needle"),
    [
        ({"separation_time": 0.0}, "separation_time must be finite and positive"),
        ({"separation_time": 1e9}, "exceeds"),
        ({"lateral_rate": math.nan}, "lateral_rate must be a finite number"),
        ({"slider_offset": -0.1}, "slider_offset must be finite and positive"),
        ({"mass": None}, "needs mass"),
        ({"mount": "tower"}, "mount must be"),
        ({"model": "lagrange"}, "model must be one of"),
        ({"inertia_spin": True}, "inertia_spin must be a number"),
    ],
)
def test_bad_stack_rejected(changes: dict[str, object], needle: str) -> None:
    with pytest.raises(ParameterError, match=needle):
        small_stack(**changes)


def test_impossible_stack_body_rejected(spin_table: DamperParameters) -> None:
    with pytest.raises(ParameterError, match="no rigid body"):
        stack_parameters(small_stack(inertia_spin=3.0), spin_table)


@pytest.mark.parametrize(
    ("body", "needle"),
    [
        ({"satelite": "x"}, "unknown stack key"),
        ({"satellite": "spin_table.yaml"}, "stack needs inertia"),
        (
            {
                "satellite": "spin_table.yaml",
                "inertia": {"spin": 1.0},
                "slider_offset": 0.1,
                "separation_time": 1.0,
                "lateral_rate": 0.1,
            },
            "spin and transverse",
        ),
    ],
)
def test_bad_stack_mapping_rejected(body: dict[str, object], needle: str) -> None:
    with pytest.raises(ParameterError, match=needle):
        stack_from_mapping(body)


def test_bad_stack_files(tmp_path: Path) -> None:
    with pytest.raises(InputFileError, match="not found"):
        load_stack(tmp_path / "none.yaml")
    bad = tmp_path / "bad.yaml"
    bad.write_text("stack: [1, 2]\n", encoding="utf-8")
    with pytest.raises(InputFileError, match="top-level 'stack:'"):
        load_stack(bad)
    lost = tmp_path / "lost.yaml"
    text = STACK_FILE.read_text(encoding="utf-8").replace("spin_table.yaml ", "nowhere.yaml ")
    lost.write_text(text, encoding="utf-8")
    with pytest.raises(InputFileError, match=r"nowhere\.yaml"):
        load_stack(lost)
    wrong = tmp_path / "wrong.yaml"
    wrong.write_text(
        STACK_FILE.read_text(encoding="utf-8").replace("150.0", "-1.0"), encoding="utf-8"
    )
    with pytest.raises(ParameterError, match=r"wrong\.yaml: stack separation_time"):
        load_stack(wrong)


def test_stack_prediction_matches_predict(spin_table: DamperParameters) -> None:
    stack = small_stack(separation_time=1.0)
    result = predict_stack(stack, spin_table)
    direct = predict(stack_parameters(stack, spin_table), "paper", stack.lateral_rate)
    assert result.prediction == direct
    data = result.to_dict()
    assert data["separation_over_t_grow"] == pytest.approx(1.0 / direct.t_grow)  # type: ignore[operator]


@pytest.mark.slow
def test_a_failed_nonlinear_run_is_reported_not_raised(spin_table: DamperParameters) -> None:
    """The paper's model (spring and friction only) does not survive a nutation grown
    to flat spin: the run's failure time is reported, every figure stays finite, and
    the linear angle saturates at 90 degrees instead of overflowing."""
    stack = small_stack(separation_time=300.0, lateral_rate=-0.02)
    result = predict_stack(stack, spin_table, sample_rate=10.0)
    assert result.diverged_at is not None and 0.0 < result.diverged_at < 300.0
    assert result.angle_linear == pytest.approx(math.pi / 2)
    for key, value in result.to_dict().items():
        if isinstance(value, float):
            assert math.isfinite(value), key
