"""The one columnar telemetry type: validation, optional columns, slicing, producers."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from nutation_sim.config.paramfile import load_parameters
from nutation_sim.core import DamperParameters, InitialState, Telemetry, simulate
from nutation_sim.core.attitude import rotate
from nutation_sim.core.telemetry import COLUMNS, MissingColumnError
from nutation_sim.errors import ParameterError

SPIN_TABLE = Path(__file__).resolve().parents[2] / "ros_ws/src/nutation_sim/config/spin_table.yaml"


@pytest.fixture(scope="module")
def table() -> DamperParameters:
    return load_parameters(SPIN_TABLE)[0]


def test_every_field_is_a_documented_column_or_metadata() -> None:
    names = [f.name for f in dataclasses.fields(Telemetry)]
    columns = [n for n in names if n in COLUMNS]
    assert columns == list(COLUMNS)  # the table follows the field order
    assert {n for n, c in COLUMNS.items() if c.required} == {"t", "q", "r"}
    doc = Telemetry.__module__
    import importlib

    text = importlib.import_module(doc).__doc__ or ""
    for name, column in COLUMNS.items():
        assert f"``{name}``" in text, f"{name} is not in the unit table"
        assert column.unit


def test_minimal_telemetry_and_missing_columns() -> None:
    t = np.linspace(0.0, 1.0, 5)
    tel = Telemetry(t=t, q=np.zeros(5), r=np.ones(5), topic="/rates", type="csv")
    assert tel.samples == len(tel) == 5
    assert tel.p is None and tel.spin_axis is None
    assert not tel.has("p") and tel.has("t", "q", "r")
    with pytest.raises(MissingColumnError, match=r"/rates \(csv\) has no y column \[m\]"):
        tel.need("y")
    with pytest.raises(KeyError):
        tel.need("nonsense")
    assert [name for name, _ in tel.columns()] == ["t", "q", "r"]


def test_shapes_and_dtypes_are_checked() -> None:
    t = np.arange(4.0)
    with pytest.raises(ParameterError, match=r"column q \[rad/s\] has shape \(3,\)"):
        Telemetry(t=t, q=np.zeros(3), r=np.zeros(4))
    with pytest.raises(ParameterError, match="quaternion"):
        Telemetry(t=t, q=np.zeros(4), r=np.zeros(4), quaternion=np.zeros((4, 3)))
    tel = Telemetry(t=[0, 1, 2, 3], q=[0, 0, 0, 0], r=[1, 1, 1, 1], contact_count=[0, 0, 1, 1])
    assert tel.t.dtype == np.float64 and tel.contact_count is not None
    assert tel.contact_count.dtype == np.int64


def test_spin_axis_derived_from_the_attitude() -> None:
    rng = np.random.default_rng(3)
    quat = rng.normal(size=(20, 4))
    quat /= np.linalg.norm(quat, axis=1, keepdims=True)
    tel = Telemetry(t=np.arange(20.0), q=np.zeros(20), r=np.zeros(20), quaternion=quat)
    expected = rotate(quat, np.array([1.0, 0.0, 0.0]))
    assert np.max(np.abs(tel.need("spin_axis") - expected)) < 1e-12


def test_select_window_and_shift_keep_every_column(table: DamperParameters) -> None:
    tr = simulate(table, "coupled", InitialState(r=0.1), duration=1.0, rate=100.0)
    part = tr.window(0.25, 0.5)
    assert part.samples == 26 and part.t[0] == pytest.approx(0.25)
    for name, value in tr.columns():
        assert np.array_equal(part.need(name), value[25:51]), name
    assert part.model == "coupled" and part.parameters is table
    moved = part.shifted(0.25)
    assert moved.t[0] == pytest.approx(0.0) and np.array_equal(moved.need("y"), part.need("y"))


def test_simulate_produces_every_column(table: DamperParameters) -> None:
    torque = (0.0, 0.0, 0.01)
    tr = simulate(table, "paper", InitialState(r=0.1), duration=0.5, rate=100.0, torque=torque)
    assert [name for name, _ in tr.columns()] == list(COLUMNS)
    assert tr.model == "paper" and tr.parameters is table
    assert np.all(tr.need("external_torque") == np.array(torque))
    # |H| column equals the norm of the body-axes H column.
    h = tr.need("angular_momentum_body")
    assert np.allclose(tr.need("angular_momentum"), np.linalg.norm(h, axis=1), rtol=1e-14)


def test_prediction_nutation_frequency_of_an_asymmetric_body(table: DamperParameters) -> None:
    """Omega = p (sigma - 1) assumes Iz = Iy; for an asymmetric body the prediction
    (predict --json, run info) gives its own nutation root's frequency, as the
    DecayPrediction message (the estimator's prior) does."""
    from nutation_sim.core import predict
    from nutation_sim.core.analytic import paper_not_applicable

    sym = predict(table, "coupled", 0.3)
    assert paper_not_applicable(table) is None
    assert sym.nutation_frequency == table.nutation_frequency  # unchanged
    asym = table.replace(inertia_transverse_z=0.45)
    reason = paper_not_applicable(asym)
    assert reason is not None and "Iz = Iy" in reason
    pred = predict(asym, "coupled", 0.3)
    assert pred.nutation_root is not None
    assert pred.nutation_frequency == pred.nutation_root.imag
    assert pred.to_message_fields()["nutation_frequency"] == pred.nutation_root.imag
    # The paper's formula would be off by far more than the damper's shift.
    assert abs(asym.nutation_frequency / pred.nutation_frequency - 1.0) > 1.0
    assert pred.t_hat_approx is None and pred.y_max_approx is None
