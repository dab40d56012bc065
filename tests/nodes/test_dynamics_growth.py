"""The dynamics node on a minor-axis spinner (sigma < 1, the stack before separation):
its DecayPrediction says the nutation grows, and the states it publishes grow at that
rate."""

from __future__ import annotations

import math

import numpy as np
import pytest
from nutation_msgs.msg import DamperState, DecayPrediction
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from ros_harness import Collector, RosHarness

from nutation_sim.core.analytic import predict
from nutation_sim.core.params import DamperParameters
from nutation_sim.estimation import FitStatus, fit_decay
from nutation_sim.nodes._common import time_seconds
from nutation_sim.nodes.dynamics import DynamicsNode

pytestmark = pytest.mark.ros

LATCHED = QoSProfile(
    depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL
)
#: sigma = 0.32 / 0.4 = 0.8 on the spin table's slider [kg m^2].
MINOR_AXIS = {"inertia.spin": 0.32, "initial.r": 0.05}


def make_dynamics(ros: RosHarness, model: str) -> DynamicsNode:
    values = {
        **MINOR_AXIS,
        "model": model,
        "publish_rate": 100.0,
        "time_scale": 1.0,
        "clock_mode": "publish",
    }
    params = [Parameter(k, value=v) for k, v in values.items()]
    return ros.add(DynamicsNode(context=ros.context, parameter_overrides=params))


def parameters_of(msg: DecayPrediction) -> DamperParameters:
    fields = msg.parameters.get_fields_and_field_types()
    return DamperParameters.from_message_fields(
        {name: getattr(msg.parameters, name) for name in fields}
    )


@pytest.mark.parametrize("model", ["paper", "coupled"])
def test_growing_nutation_published(ros: RosHarness, model: str) -> None:
    make_dynamics(ros, model)
    probe = ros.node("probe")
    preds = Collector(ros, probe, DecayPrediction, "decay_prediction", LATCHED)
    states = Collector(ros, probe, DamperState, "damper_state", 1000)
    pred = preds.wait_for(1)[0]
    expected = predict(parameters_of(pred), model, 0.05)
    assert expected.regime == "growth" and expected.t_grow is not None
    assert pred.regime == DecayPrediction.REGIME_GROWTH
    assert not pred.stable and not pred.has_t_hat and pred.t_hat == 0.0
    assert pred.has_t_grow and pred.t_grow == pytest.approx(expected.t_grow, rel=1e-12)
    assert pred.doubling_time == pytest.approx(math.log(2) / pred.nutation_alpha, rel=1e-12)
    assert pred.t_grow_approx == pytest.approx(expected.t_grow_approx, rel=1e-12)
    assert pred.nutation_alpha > 0.0
    # 3.5 s of simulated motion: the batch estimator, fed what the node published,
    # finds the predicted growth (GROWING, positive alpha).
    ros.wait_matched(states.sub)
    msgs = states.wait_for(351)
    t = np.array([time_seconds(m.header.stamp) for m in msgs])
    q, r = np.array([m.q for m in msgs]), np.array([m.r for m in msgs])
    assert np.all(np.isfinite(q)) and np.all(np.isfinite(r))
    fit = fit_decay(t, q, r, skip_transient=1.0)
    assert fit.status is FitStatus.GROWING and fit.t_hat is None
    assert fit.alpha == pytest.approx(pred.nutation_alpha, rel=1e-3)
    assert fit.t_grow == pytest.approx(pred.t_grow, rel=1e-3)
