"""The 3D view's geometry (nutation_sim.suite.visualization), without ROS: the trace
window, its thinning and restarts, the poses, and the trace's angular radius about
the angular momentum against the nutation angle of a real integration."""

from __future__ import annotations

import math

import numpy as np
import pytest

from nutation_sim.core import InitialState, Simulator
from nutation_sim.core.attitude import from_rotation_vector, rotate
from nutation_sim.core.params import DamperParameters
from nutation_sim.errors import ParameterError
from nutation_sim.suite.visualization import (
    BodyGeometry,
    ExposureSettings,
    ExposureTrace,
    angular_radii,
    body_pose,
    body_x_axis,
    momentum_direction,
    rail_pose,
    slider_pose,
    trace_tips,
)

VALUES = {
    "visualization.rate": 20.0,
    "visualization.exposure": 5.0,
    "visualization.frame": "world",
    "visualization.position": [1.0, -2.0, 0.5],
}


def test_settings_from_values_and_bad_values() -> None:
    s = ExposureSettings.from_values(VALUES)
    assert (s.rate, s.exposure, s.frame, s.position) == (20.0, 5.0, "world", (1.0, -2.0, 0.5))
    assert s.enabled and s.period == pytest.approx(0.05)
    assert not ExposureSettings.from_values({**VALUES, "visualization.rate": 0.0}).enabled
    bad = {
        "visualization.position": ([1.0, 2.0], r"3 finite numbers \[m\]"),
        "visualization.frame": ("", "frame id without blanks"),
        "visualization.exposure": (0.0, "exposure must be finite and > 0"),
        "visualization.rate": (math.nan, "rate must be finite"),
    }
    for name, (value, reason) in bad.items():
        with pytest.raises(ParameterError, match=reason):
            ExposureSettings.from_values({**VALUES, name: value})
    with pytest.raises(ParameterError, match="3 finite numbers"):
        ExposureSettings.from_values({**VALUES, "visualization.position": [0.0, math.inf, 0.0]})


def test_trace_keeps_the_last_exposure_seconds() -> None:
    trace = ExposureTrace(5.0)
    for k in range(1001):  # 10 s at 100 Hz
        trace.add(k * 0.01, (1.0, 0.0, 0.0))
    times = trace.times
    # the window is closed: t_now - 5 s .. t_now, one point per step
    assert len(trace) == 501
    assert times[0] == pytest.approx(5.0) and times[-1] == pytest.approx(10.0)
    assert np.allclose(np.diff(times), 0.01)


def test_trace_is_thinned_at_high_rates_and_restarts_when_time_goes_back() -> None:
    trace = ExposureTrace(1.0, max_points=100)
    for k in range(10001):  # 10 s at 1 kHz: thinned to one point per 10 ms
        trace.add(k * 1e-3, (1.0, 0.0, 0.0))
    assert len(trace) == 101
    assert np.allclose(np.diff(trace.times), 0.01)
    trace.add(0.0, (0.0, 1.0, 0.0))  # a reset
    assert trace.times == [0.0] and trace.axes == [(0.0, 1.0, 0.0)]
    with pytest.raises(ParameterError, match="exposure"):
        ExposureTrace(-1.0)
    with pytest.raises(ParameterError, match="max_points"):
        ExposureTrace(1.0, max_points=1)


def test_poses_follow_the_attitude() -> None:
    q = from_rotation_vector([0.0, 0.0, 0.3])  # 0.3 rad about z
    origin = (1.0, 2.0, 3.0)
    g = BodyGeometry(0.15, 0.025)
    assert body_x_axis(q) == pytest.approx(tuple(rotate(q, [1.0, 0.0, 0.0])), abs=1e-15)
    # the cylinder's own z axis lies along the body's x axis
    cyl = body_pose(origin, q)
    assert cyl.position == origin
    assert rotate(cyl.orientation, [0.0, 0.0, 1.0]) == pytest.approx(body_x_axis(q), abs=1e-15)
    rail = rail_pose(origin, q, g.arm)
    assert rail.position == pytest.approx(
        (1.0 + 0.15 * math.cos(0.3), 2.0 + 0.15 * math.sin(0.3), 3.0)
    )
    ball = slider_pose(origin, q, g.arm, 0.01)
    expected = np.add(origin, rotate(q, [0.15, 0.01, 0.0]))
    assert ball.position == pytest.approx(tuple(expected), abs=1e-15)
    assert ball.orientation == pytest.approx(tuple(q))
    # sizes from a and L: the rail spans the travel, the light sits at 2 a
    assert (g.body_radius, g.body_length, g.light_distance) == (0.15, 0.15, 0.3)
    assert g.slider_diameter < 2 * g.travel and g.line_width < g.slider_diameter
    with pytest.raises(ParameterError, match="travel"):
        BodyGeometry(0.15, 0.0)
    with pytest.raises(ParameterError, match="no direction"):
        momentum_direction(q, (0.0, 0.0, 0.0))


def test_trace_radius_is_the_nutation_angle_of_a_real_run() -> None:
    """A damped coning run: each trace point's angle from the angular momentum's
    direction (fixed in space: no torque) is the nutation angle at its time."""
    params = DamperParameters(
        spin_rate=6 * math.pi,
        inertia_spin=0.48,
        inertia_transverse=0.4,
        slider_mass=0.24,
        slider_offset=0.15,
        slider_stiffness=103.18,
        slider_damping=4.98,
        slider_travel=0.025,
    )
    sim = Simulator(params, model="coupled", initial=InitialState(r=0.3))
    trace = ExposureTrace(5.0)
    g = BodyGeometry(params.slider_offset, params.slider_travel)
    origin = (0.0, 0.0, 0.0)
    angles = []
    directions = []
    for k in range(1, 601):  # 6 s at 100 Hz
        sim.advance(k * 0.01)
        d = sim.derived()
        trace.add(sim.t, d.spin_axis)
        angles.append(d.nutation_angle)
        directions.append(momentum_direction(sim.state.quaternion, d.angular_momentum_body))
    tips = trace_tips(trace, origin, g)
    assert len(tips) == 501
    # the angular momentum does not move in space (coupled model, no torque)
    assert np.max(np.abs(np.subtract(directions, directions[-1]))) < 1e-8
    radii = angular_radii(tips, origin, directions[-1])
    assert np.max(np.abs(np.subtract(radii, angles[-501:]))) < 1e-6
    # the light at 2 a: the tips lie on a sphere of that radius
    assert np.allclose(np.linalg.norm(tips, axis=1), g.light_distance)
    # coning, then damped: the radius shrinks to a few percent in 6 s (the paper's Fig. 7)
    assert angles[-1] < 0.1 * max(angles)
