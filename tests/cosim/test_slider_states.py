"""compare on a co-simulation bag: the slider_state samples (stamped t_k + step) put
on the host's rate samples (stamped t_k), as :func:`with_slider_states` does."""

from __future__ import annotations

import numpy as np
import pytest

from nutation_sim.core import InitialState
from nutation_sim.core.telemetry import Telemetry
from nutation_sim.suite.telemetry import SliderStates, with_slider_states

STEP = 1e-3


def _slider(t: np.ndarray, y: np.ndarray, contacts: np.ndarray) -> SliderStates:
    return SliderStates(
        topic="/slider_state",
        t=t,
        position=y,
        velocity=10.0 * y,
        contact=(contacts % 2).astype(np.int64),
        contact_count=contacts.astype(np.int64),
        status=np.zeros(t.size, dtype=np.int64),
        rejected=0,
        held=0,
        resets=0,
    )


def _rates(t: np.ndarray) -> Telemetry:
    return Telemetry(t=t, p=np.full(t.size, 18.85), q=np.zeros(t.size), r=np.zeros(t.size))


def test_each_rate_sample_takes_the_slider_state_of_its_stamp() -> None:
    k = np.arange(11)
    t_imu = 1.7e9 + k * STEP  # a wall-clock origin: stamps are matched in nanoseconds
    t_slider = t_imu[1:]  # the damper stamps the end of the interval it answered
    y = 1e-3 * np.sin(k[1:].astype(float))
    tel = with_slider_states(
        _rates(t_imu), _slider(t_slider, y, k[1:] // 4), InitialState(y=2e-3, y_dot=-1e-2)
    )
    assert tel.y is not None and tel.y_dot is not None and tel.contact_count is not None
    # t_0 precedes every slider state: the run's initial slider state.
    assert tel.y[0] == 2e-3 and tel.y_dot[0] == -1e-2 and tel.contact_count[0] == 0
    np.testing.assert_array_equal(tel.y[1:], y)
    np.testing.assert_array_equal(tel.y_dot[1:], 10.0 * y)
    np.testing.assert_array_equal(tel.contact_count[1:], k[1:] // 4)
    np.testing.assert_array_equal(tel.q, np.zeros(11))  # the rates are kept


def test_a_missing_slider_sample_holds_the_last_one() -> None:
    t = np.arange(6) * STEP
    keep = np.array([1, 2, 4, 5])  # the state for t_3 was lost
    y = np.array([1.0, 2.0, 4.0, 5.0]) * 1e-3
    tel = with_slider_states(_rates(t), _slider(t[keep], y, np.zeros(4)))
    assert tel.y is not None
    np.testing.assert_array_equal(tel.y, np.array([0.0, 1.0, 2.0, 2.0, 4.0, 5.0]) * 1e-3)


@pytest.mark.parametrize("offset_ns", [-400, 400])
def test_stamps_a_rounding_apart_still_meet(offset_ns: int) -> None:
    t = np.arange(4) * STEP
    y = np.array([1.0, 2.0, 3.0]) * 1e-3
    tel = with_slider_states(_rates(t), _slider(t[1:] + offset_ns * 1e-9, y, np.zeros(3)))
    assert tel.y is not None
    np.testing.assert_array_equal(tel.y[1:], y)
