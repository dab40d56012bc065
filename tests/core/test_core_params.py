"""DamperParameters: validation, groups, dict round trips."""

from __future__ import annotations

import math

import numpy as np
import pytest
from core_cases import SPIN_TABLE_GROUPS

from nutation_sim.core import DamperParameters
from nutation_sim.errors import NutationSimError, ParameterError

BASE = {
    "inertia_spin": 1.2,
    "inertia_transverse": 1.0,
    "slider_mass": 0.5,
    "slider_offset": 0.1,
    "slider_stiffness": 100.0,
    "slider_damping": 2.0,
    "spin_rate": 10.0,
}


def test_groups_round_trip(spin_table: DamperParameters) -> None:
    groups = spin_table.to_groups()
    for name, value in SPIN_TABLE_GROUPS.items():
        assert groups[name] == pytest.approx(value, rel=1e-12)
    assert spin_table.mass_ratio == pytest.approx(spin_table.slider_mass * 0.15**2 / 0.4, rel=1e-12)
    assert spin_table.nutation_frequency == pytest.approx(6 * math.pi * 0.2, rel=1e-12)
    assert spin_table.omega_n == pytest.approx(1.1 * 6 * math.pi, rel=1e-12)


def test_derived_quantities() -> None:
    p = DamperParameters(**BASE)
    assert p.iz == 1.0
    assert p.omega_n == pytest.approx(math.sqrt(200.0))
    assert p.damping_ratio == pytest.approx(2.0 / (2 * math.sqrt(100.0 * 0.5)))
    free = p.replace(mount="free", body_mass=4.5)
    assert free.effective_slider_mass == pytest.approx(0.5 * 4.5 / 5.0)
    assert free.mass_ratio == p.mass_ratio  # the paper's group uses m itself


def test_zero_damping_allowed_and_numpy_scalars_normalised() -> None:
    p = DamperParameters(**{**BASE, "slider_damping": 0, "spin_rate": np.float64(3.0)})
    assert p.damping_ratio == 0.0
    assert type(p.spin_rate) is float


@pytest.mark.parametrize(
    ("changes", "needle"),
    [
        ({"slider_mass": -0.5}, "slider_mass must be positive"),
        ({"slider_mass": 0.0}, "slider_mass must be positive"),
        ({"inertia_spin": math.nan}, "inertia_spin must be finite"),
        ({"slider_stiffness": math.inf}, "slider_stiffness must be finite"),
        ({"slider_travel": math.inf}, "slider_travel must be finite"),
        ({"slider_travel": 0.0}, "slider_travel must be positive"),
        ({"slider_damping": -1.0}, "slider_damping must be zero or positive"),
        ({"spin_rate": -10.0}, "spin_rate must be positive"),
        ({"slider_offset": True}, "slider_offset must be a real number"),
        ({"inertia_transverse": "1.0"}, "inertia_transverse must be a real number"),
        ({"mount": "floating"}, "mount must be 'pivot' or 'free'"),
        ({"mount": "free"}, "mount 'free' needs body_mass"),
        ({"body_mass": -3.0}, "body_mass must be positive"),
        ({"inertia_transverse_z": 0.0}, "inertia_transverse_z must be positive"),
        ({"inertia_spin": 2.5}, "no rigid body has these inertias"),
    ],
)
def test_bad_parameter_rejected(changes: dict[str, object], needle: str) -> None:
    with pytest.raises(ParameterError) as info:
        DamperParameters(**{**BASE, **changes})  # type: ignore[arg-type]
    assert needle in str(info.value)
    assert isinstance(info.value, NutationSimError)


@pytest.mark.parametrize(
    ("changes", "model", "needle"),
    [
        ({"inertia_transverse_z": 1.1}, "paper", "assumes Iz = Iy"),
        ({}, "lagrange", "model must be one of"),
    ],
)
def test_model_checks(changes: dict[str, float], model: str, needle: str) -> None:
    params = DamperParameters(**{**BASE, **changes})
    with pytest.raises(ParameterError, match=needle):
        params.check_for_model(model)


@pytest.mark.parametrize("inertia_spin", [0.8, 1.0])
def test_paper_model_accepts_any_inertia_ratio(inertia_spin: float) -> None:
    """The paper's equations hold for a minor-axis spinner and for sigma = 1; only the
    uses that need a decay check the major axis."""
    params = DamperParameters(**{**BASE, "inertia_spin": inertia_spin})
    assert params.check_for_model("paper") == "paper"
    with pytest.raises(ParameterError, match="sigma > 1"):
        params.require_major_axis()


def test_coupled_accepts_minor_axis_and_asymmetric_body() -> None:
    params = DamperParameters(**{**BASE, "inertia_spin": 0.8, "inertia_transverse_z": 1.1})
    assert params.check_for_model("coupled") == "coupled"
    with pytest.raises(ParameterError, match="major-axis"):
        params.require_major_axis()


def test_replace_revalidates() -> None:
    params = DamperParameters(**BASE)
    assert params.replace(slider_mass=1.0).slider_mass == 1.0
    with pytest.raises(ParameterError, match="slider_mass"):
        params.replace(slider_mass=-1.0)
    with pytest.raises(ParameterError, match="unknown parameter"):
        params.replace(slider_weight=1.0)


@pytest.mark.parametrize(
    "bad",
    [
        {"mass_ratio": -1e-3},
        {"frequency_ratio": math.nan},
        {"damping_ratio": -0.1},
        {"spin_rate": math.inf},
    ],
)
def test_from_groups_rejects(bad: dict[str, float]) -> None:
    with pytest.raises(ParameterError, match=next(iter(bad))):
        DamperParameters.from_groups(**{**SPIN_TABLE_GROUPS, **bad})


def test_dict_round_trip_uses_ros_names() -> None:
    params = DamperParameters(**BASE, inertia_transverse_z=1.05, slider_travel=0.02)
    data = params.to_dict()
    assert data["inertia.spin"] == 1.2
    assert data["slider.travel"] == 0.02
    assert "body.mass" not in data
    assert DamperParameters.from_dict(data) == params
    # ROS messages cannot carry None: 0 means "not set" for Iz and M.
    assert (
        DamperParameters.from_dict({**data, "inertia.transverse_z": 0.0}).inertia_transverse_z
        is None
    )
    with pytest.raises(ParameterError, match=r"unknown damper parameter 'slider.mas'"):
        DamperParameters.from_dict({**data, "slider.mas": 1.0})
    missing = dict(data)
    del missing["slider.stiffness"]
    with pytest.raises(ParameterError, match=r"missing damper parameter.*slider.stiffness"):
        DamperParameters.from_dict(missing)
