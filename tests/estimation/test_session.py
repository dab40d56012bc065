"""The estimation session: dropped samples, restarts and their RESETs, the prior from
a prediction, the batch cross-check and the lines it logs."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest
from estimation_signals import ALPHA, OMEGA, Signal, make_signal

from nutation_sim.estimation import FitStatus, fit_decay
from nutation_sim.estimation.session import (
    BATCH_MAX_SAMPLES,
    FILTER_KEYS,
    Drop,
    EstimationSession,
    PredictionPrior,
    batch_text,
    describe,
    prediction_inertia,
)

#: The settings, keyed like the estimator node's parameters.
SETTINGS: dict[str, Any] = {
    "converge_rel_std": 0.1,
    "skip_transient": 0.0,
    "noise_std": 0.0,
    "nutation_frequency": 0.0,
    "bridge_gaps": False,
    "bias_drift_std": 0.0,
    "bias_correlation_time": 100.0,
    "time_jump_tolerance": 0.1,
    "batch_modes": 2,
}
PERIOD = 2.0 * math.pi / OMEGA  # [s]


class Log:
    """Collects what a session logs."""

    def __init__(self) -> None:
        self.infos: list[str] = []
        self.warnings: list[str] = []

    def info(self, message: str, /) -> object:
        self.infos.append(message)
        return None

    def warning(self, message: str, /) -> object:
        self.warnings.append(message)
        return None


class Harness:
    """A session with its RESET stamps and log lines."""

    def __init__(self, gyro: bool = False, **settings: Any) -> None:
        self.values = {**SETTINGS, **settings}
        self.resets: list[float | None] = []
        self.log = Log()
        self.session = EstimationSession(
            self.values, gyro=gyro, publish_reset=self.resets.append, log=self.log
        )

    def feed(self, s: Signal, start: int = 0, stop: int | None = None) -> None:
        for t, q, r in zip(s.t[start:stop], s.q[start:stop], s.r[start:stop], strict=True):
            assert self.session.offer(float(t), 0.0, float(q), float(r)) is None


def _prior(system: object = "a", omega: float = OMEGA, **kw: Any) -> PredictionPrior:
    return PredictionPrior(
        system=system,
        nutation_frequency=omega,
        t_hat=kw.get("t_hat", 5.8),
        inertia=kw.get("inertia"),
    )


@pytest.fixture
def sig() -> Signal:
    return make_signal(np.random.default_rng(7), duration=6.0)


def test_bad_and_late_samples_are_dropped_and_counted() -> None:
    h = Harness()
    s = h.session
    assert s.offer(1.0, 0.0, 0.01, 0.02) is None
    assert s.offer(1.01, 0.0, math.nan, 0.02) is Drop.NON_FINITE
    assert s.offer(1.02, math.inf, 0.0, 0.0) is Drop.NON_FINITE
    assert s.offer(1.0, 0.0, 0.01, 0.02) is Drop.OUT_OF_ORDER  # the same stamp
    assert s.offer(0.95, 0.0, 0.01, 0.02) is Drop.OUT_OF_ORDER  # within the tolerance
    assert (s.received, s.rejected, s.out_of_order, s.restarts) == (5, 2, 2, 0)
    assert s.t_last == 1.0 and s.estimator.samples == 1
    assert h.resets == [] and "0 restarts" in s.closing_text()
    assert s.closing_text() == (
        "2 non-finite and 2 out-of-order samples dropped, 0 restarts, 0 after a gap"
    )


def test_a_jump_back_starts_over_from_that_sample(sig: Signal) -> None:
    h = Harness()
    h.feed(sig, stop=200)
    assert h.session.offer(0.5, 0.0, 0.01, 0.02) is None
    assert h.session.restarts == 1 and h.resets == [0.5]
    assert h.log.infos == ["starting over: time jumped back from 1.99 s to 0.5 s"]
    assert h.session.t_last == 0.5 and h.session.estimator.samples == 1


def test_the_first_prediction_rebuilds_the_filter_from_the_samples_so_far(sig: Signal) -> None:
    h = Harness()
    h.feed(sig, stop=20)  # fewer than the filter needs to start
    before = h.session.estimator
    assert h.session.prior() is None
    h.session.on_prediction(_prior(inertia=(0.8, 0.4, 0.4)))
    assert h.session.estimator is not before and h.session.estimator.samples == 20
    assert h.session.prior() == OMEGA and h.session.inertia == (0.8, 0.4, 0.4)
    assert h.session.restarts == 0 and h.resets == []
    # The setting wins over the prediction's prior.
    assert h.session.prior({**h.values, "nutation_frequency": 2.0}) == 2.0
    # The same system again changes nothing; another one starts over.
    h.session.on_prediction(_prior())
    assert h.session.restarts == 0
    h.session.on_prediction(_prior(system="b"))
    assert h.session.restarts == 1 and h.resets == [None]
    assert h.log.infos == ["starting over: the dynamics' parameters changed"]


def test_an_asymmetric_inertia_after_the_filter_started_starts_over(sig: Signal) -> None:
    for inertia, restarts in (((0.8, 0.4, 0.4), 0), ((0.8, 0.4, 0.45), 1)):
        h = Harness()
        h.feed(sig)
        assert h.session.estimator.initialised
        h.session.on_prediction(_prior(inertia=inertia))
        assert h.session.restarts == restarts
    assert h.log.infos == ["starting over: the inertia arrived after the filter started"]


def test_a_gap_restarts_the_online_fit_flagged() -> None:
    sig = make_signal(np.random.default_rng(9), duration=12.0, alpha=-0.1)
    h = Harness()
    keep = (sig.t < 4.0) | (sig.t > 4.0 + 1.5 * PERIOD)
    gapped = Signal(t=sig.t[keep], q=sig.q[keep], r=sig.r[keep], noise_std=sig.noise_std)
    h.feed(gapped)
    after = float(gapped.t[np.argmax(gapped.t > 4.0)])
    assert h.session.gap_restarts == 1 and h.session.restarts == 0
    assert h.resets == [after]
    assert h.log.warnings == [
        f"no sample for more than a nutation period before {after:.6g} s: the online fit "
        "starts over (1 such gaps so far)"
    ]


def test_convergence_is_announced_once_per_run(sig: Signal) -> None:
    h = Harness()
    h.feed(sig)
    fit = h.session.estimator.estimate()
    assert fit.converged
    text = h.session.convergence(fit)
    assert text is not None and text.startswith(f"converged after {fit.samples} samples")
    assert h.session.convergence(fit) is None
    h.session.start_over("test")
    assert h.session.convergence(fit) is not None


def test_the_batch_check_refers_to_the_latest_sample(sig: Signal) -> None:
    h = Harness()
    h.feed(sig, stop=100)
    assert h.session.batch_check() is None  # no samples kept while it is off
    h.session.collect_batch = True
    h.feed(sig, start=100, stop=110)
    assert h.session.batch_check() is None  # too few
    h.feed(sig, start=110)
    checked = h.session.batch_check()
    assert checked is not None
    fit, online = checked
    assert online.status is not FitStatus.WAITING
    direct = fit_decay(
        sig.t[100:], sig.q[100:], sig.r[100:], modes=2, nutation_frequency=online.nutation_frequency
    )
    t_end = float(sig.t[-1])
    assert fit.time == t_end and fit.alpha == pytest.approx(direct.alpha)
    growth = math.exp(direct.alpha * (t_end - direct.time))
    assert fit.amplitude == pytest.approx(direct.amplitude * growth)
    assert abs(fit.alpha - ALPHA) < 5 * fit.alpha_std
    assert batch_text(fit, online) == (
        f"batch cross-check ({fit.method}, {fit.samples} samples): "
        f"{describe(fit)}; ekf: {describe(online)}"
    )


def test_the_batch_buffer_is_thinned_not_cut() -> None:
    long = make_signal(np.random.default_rng(8), duration=45.0, alpha=-0.05)
    h = Harness()
    h.session.collect_batch = True
    h.feed(long)
    checked = h.session.batch_check()
    assert checked is not None
    fit, _ = checked
    # Every other sample of the whole record, up to the latest one.
    assert fit.samples <= long.t.size // 2 + 1 < BATCH_MAX_SAMPLES
    assert fit.time == float(long.t[-1])


def test_settings_that_make_no_filter_are_refused() -> None:
    h = Harness()
    bad = {**h.values, "converge_rel_std": 0.0}
    assert "converge_rel_std" in (h.session.check(bad, frozenset({"converge_rel_std"})) or "")
    # Only the filter's own settings are checked by building one.
    assert h.session.check(bad, frozenset({"time_jump_tolerance"})) is None
    assert "converge_rel_std" in FILTER_KEYS and "time_jump_tolerance" not in FILTER_KEYS


def test_prediction_inertia() -> None:
    assert prediction_inertia(0.8, 0.4, 0.0) == (0.8, 0.4, 0.4)  # 0: Iz = Iy
    assert prediction_inertia(0.8, 0.4, 0.45) == (0.8, 0.4, 0.45)
    assert prediction_inertia(0.0, 0.0, 0.0) is None
    assert prediction_inertia(0.8, -0.4, 0.0) is None


def test_describe() -> None:
    h = Harness()
    assert describe(h.session.estimator.estimate()) == "WAITING"
