"""Basilisk alone against the suite: fit the monolithic reference and compare.

:func:`compare_reference` runs :class:`~nutation_sim.hosts.basilisk.BasiliskReference`
(the hub with Basilisk's own ``linearTranslationOneDOFStateEffector``), fits its hub
rates with the suite's batch fit (:func:`fit_reference`) after the slider transient
(:func:`transient_time`), and sets t_hat and the nutation frequency against the
suite's coupled free-floating prediction (:class:`ReferenceComparison`). ROS-free;
needs the Basilisk extra (``make setup BASILISK=1``) to run a reference.
"""

from __future__ import annotations

from dataclasses import dataclass

from nutation_sim.core import DamperParameters, InitialState, predict
from nutation_sim.errors import IntegrationError, ParameterError
from nutation_sim.estimation import DecayFit, fit_decay
from nutation_sim.hosts.basilisk import BasiliskReference, ReferenceRun

__all__ = [
    "TRANSIENT_EFOLDS",
    "ReferenceComparison",
    "compare_reference",
    "fit_reference",
    "transient_time",
]

#: Slider modes are skipped in the fit until they have decayed by this factor
#: (e-folds of the slowest non-nutation root) [1].
TRANSIENT_EFOLDS = 14.0


def transient_time(params: DamperParameters) -> float:
    """Time [s] for the slider's own modes (the coupled model's non-nutation roots)
    to decay by :data:`TRANSIENT_EFOLDS` e-folds; 0 if there are none."""
    pred = predict(params, "coupled")
    nut = pred.nutation_root
    pair = () if nut is None else (nut, nut.conjugate())
    others = [-z.real for z in pred.roots if z.real < 0.0 and all(abs(z - w) > 1e-9 for w in pair)]
    return TRANSIENT_EFOLDS / min(others) if others else 0.0


def fit_reference(run: ReferenceRun, skip_transient: float | None = None) -> DecayFit:
    """The suite's batch fit (:func:`~nutation_sim.estimation.fit_decay`) on the
    hub's lateral rates, skipping the slider transient (default
    :func:`transient_time`, at most half the run)."""
    params = run.parameters
    skip = skip_transient
    if skip is None:
        skip = min(transient_time(params), 0.5 * float(run.t[-1] - run.t[0]))
    return fit_decay(
        run.t,
        run.omega[:, 1],
        run.omega[:, 2],
        inertia=(params.inertia_spin, params.inertia_transverse, params.iz),
        skip_transient=skip,
    )


@dataclass(frozen=True)
class ReferenceComparison:
    """Basilisk alone against the suite's coupled free-floating prediction.

    Attributes:
        t_hat: fitted damping time [s]; t_hat_predicted: the suite's [s];
        nutation_frequency, nutation_frequency_predicted [rad/s]; t_hat_ratio and
        frequency_ratio: fitted / predicted [1]; momentum_drift: relative |H| drift
        [1]; max_travel [m] against the rail's travel [m]; fit: the full fit.
    """

    t_hat: float
    t_hat_predicted: float
    nutation_frequency: float
    nutation_frequency_predicted: float
    momentum_drift: float
    max_travel: float
    travel: float
    fit: DecayFit

    @property
    def t_hat_ratio(self) -> float:
        return self.t_hat / self.t_hat_predicted

    @property
    def frequency_ratio(self) -> float:
        return self.nutation_frequency / self.nutation_frequency_predicted


def compare_reference(
    params: DamperParameters,
    initial: InitialState | None = None,
    *,
    duration: float | None = None,
    step: float = 1e-3,
    rate: float = 100.0,
) -> ReferenceComparison:
    """Run :class:`BasiliskReference` and fit it; compare with ``predict(params,
    'coupled')`` for the free-floating mount. ``duration`` defaults to the
    transient plus three predicted t_hat. Raises ParameterError when the
    prediction has no decaying nutation (nothing to compare)."""
    free = params if params.mount == "free" else params.replace(mount="free")
    pred = predict(free, "coupled")
    if pred.t_hat is None or pred.nutation_root is None:
        raise ParameterError("the coupled prediction has no decaying nutation to compare with")
    run_for = duration if duration is not None else transient_time(free) + 3.0 * pred.t_hat
    run = BasiliskReference(free, initial, step).run(run_for, rate)
    fit = fit_reference(run)
    if fit.t_hat is None:
        raise IntegrationError(f"the fit of Basilisk's run found no decay ({fit.status.name})")
    return ReferenceComparison(
        t_hat=fit.t_hat,
        t_hat_predicted=pred.t_hat,
        nutation_frequency=fit.nutation_frequency,
        nutation_frequency_predicted=abs(pred.nutation_root.imag),
        momentum_drift=run.momentum_drift,
        max_travel=run.max_travel,
        travel=free.slider_travel,
        fit=fit,
    )
