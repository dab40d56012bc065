"""An online decay estimate fed by a live stream of stamped body rates (no rclpy).

:class:`EstimationSession` keeps an :class:`~nutation_sim.estimation.OnlineDecayEstimator`
going over a stream whose samples may be bad, late, or from a system that changes:

- a sample with a NaN or infinite rate is dropped and counted, never fed;
- a sample at or before the latest stamp is dropped and counted as out of order,
  unless it is more than ``time_jump_tolerance`` before it (the source was reset, a
  replay looped): then the estimate starts over from it;
- the estimate also starts over on an analytic prediction of a different system,
  on the inertia arriving after the filter started, and when the owner changes a
  setting of the filter (:data:`FILTER_KEYS`, see :meth:`EstimationSession.start_over`);
- a gap longer than a nutation period restarts the online fit inside the estimator
  (unless ``bridge_gaps``): flagged, counted in ``gap_restarts``.

Starting over is reported once through ``publish_reset`` (status RESET), after which
the estimate is WAITING until the filter has data. The samples fed before the filter
starts are kept (up to :data:`STARTUP_MAX_SAMPLES`), so that a prior arriving late
(the first prediction) rebuilds the filter with it from the same data. All samples
since the start are also kept, thinned, for the batch cross-check.

Settings come from a mapping keyed by the estimator node's parameter names
(``converge_rel_std``, ``skip_transient``, ``noise_std``, ``nutation_frequency``,
``bridge_gaps``, ``bias_drift_std``, ``bias_correlation_time``,
``time_jump_tolerance``, ``batch_modes``); it is read each time it is needed, so a
live view of the parameters works.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from enum import Enum
from typing import Any, Protocol

import numpy as np

from nutation_sim.errors import NutationSimError
from nutation_sim.estimation.batch import fit_decay
from nutation_sim.estimation.lateral import axis_ratio
from nutation_sim.estimation.online import OnlineDecayEstimator
from nutation_sim.estimation.result import DecayFit, FitStatus, damping_time_std

BATCH_MAX_SAMPLES = 4096  # the batch buffer is thinned by 2 when it reaches this
STARTUP_MAX_SAMPLES = 4096  # samples kept for a replay until the filter has started
BATCH_MIN_SAMPLES = 16  # fewer samples than this: no batch cross-check
#: Changing one of these settings rebuilds the filter: the estimate starts over.
FILTER_KEYS = frozenset(
    {
        "converge_rel_std",
        "skip_transient",
        "noise_std",
        "nutation_frequency",
        "bridge_gaps",
        "bias_drift_std",
        "bias_correlation_time",
    }
)


class Log(Protocol):
    """Where a session reports restarts (e.g. a node's logger)."""

    def info(self, message: str, /) -> object: ...

    def warning(self, message: str, /) -> object: ...


class Drop(Enum):
    """Why a sample was not fed to the filter."""

    NON_FINITE = "non-finite"
    OUT_OF_ORDER = "out of order"


@dataclass(frozen=True)
class PredictionPrior:
    """What the estimate takes from an analytic prediction of the system."""

    system: object
    """The predicted system (e.g. its model and parameters): a different one (``!=``)
    starts the estimate over."""
    nutation_frequency: float
    """Predicted body-frame nutation frequency [rad/s]; 0: none."""
    t_hat: float | None
    """Predicted damping time to 10 % [s]; None: none."""
    inertia: tuple[float, float, float] | None
    """(Ix, Iy, Iz) [kg m^2]; None: unknown or unusable."""


def prediction_inertia(
    spin: float, transverse: float, transverse_z: float
) -> tuple[float, float, float] | None:
    """(Ix, Iy, Iz) [kg m^2] from a prediction's inertia fields (``transverse_z`` 0
    means Iy); None if that is not a usable inertia."""
    iy = float(transverse)
    inertia = (float(spin), iy, float(transverse_z) or iy)
    try:
        axis_ratio(inertia)
    except NutationSimError:
        return None
    return inertia


def describe(fit: DecayFit) -> str:
    """A fit in a few words: t_hat with its standard deviation and the status."""
    if fit.t_hat is None:
        return fit.status.name
    std = damping_time_std(fit.alpha, fit.alpha_std) or 0.0
    return f"t_hat = {fit.t_hat:.4g} +- {std:.2g} s ({fit.status.name})"


def batch_text(fit: DecayFit, online: DecayFit) -> str:
    """The log line of a batch cross-check against the online estimate."""
    return (
        f"batch cross-check ({fit.method}, {fit.samples} samples): "
        f"{describe(fit)}; ekf: {describe(online)}"
    )


class EstimationSession:
    """The online estimate of one stream of body rates, across restarts.

    Args:
        values: the settings (see the module docstring); read when needed.
        gyro: the rates come from a gyro: a bias per lateral axis is estimated (and
            its drift with ``bias_drift_std``); otherwise they are the truth.
        publish_reset: called with the stamp [s] (None: now) when the estimate starts
            over or the online fit restarts after a gap.
        log: gets the restarts (info) and the gap restarts (warning).

    Raises:
        ParameterError: the settings do not make a filter.
    """

    def __init__(
        self,
        values: Mapping[str, Any],
        *,
        gyro: bool,
        publish_reset: Callable[[float | None], None],
        log: Log,
    ) -> None:
        self.values = values
        self.gyro = gyro
        self._publish_reset = publish_reset
        self._log = log
        self.prediction: PredictionPrior | None = None
        self.inertia: tuple[float, float, float] | None = None
        self.estimator = self.new_estimator()
        self.collect_batch = False
        """Keep the samples for :meth:`batch_check` (set while the cross-check is on)."""
        self._startup: list[tuple[float, float, float]] | None = []
        self._batch: list[tuple[float, float, float]] = []
        self._batch_stride = 1
        self._batch_skip = 0
        self.t_last: float | None = None
        """Stamp of the latest sample fed [s]; None since the start or a restart."""
        self._announced_convergence = False
        self.received = 0  # samples offered since start
        self.rejected = 0  # non-finite samples dropped since start
        self.out_of_order = 0  # samples at or before the latest stamp
        self.restarts = 0  # times the estimate started over
        self.gap_restarts = 0  # online fits restarted after a gap

    # --- configuration ------------------------------------------------------
    def prior(self, values: Mapping[str, Any] | None = None) -> float | None:
        """The prior nutation frequency [rad/s]: the setting, else the prediction's,
        else None (from the data)."""
        omega = float((self.values if values is None else values)["nutation_frequency"])
        if omega != 0.0:
            return omega
        if self.prediction is not None and self.prediction.nutation_frequency != 0.0:
            return float(self.prediction.nutation_frequency)
        return None

    def new_estimator(self, values: Mapping[str, Any] | None = None) -> OnlineDecayEstimator:
        """A filter of ``values`` (default: the session's), the prior and the inertia.

        Raises:
            ParameterError: the settings do not make a filter.
        """
        v = self.values if values is None else values
        noise = float(v["noise_std"])
        return OnlineDecayEstimator(
            nutation_frequency=self.prior(v),
            inertia=self.inertia,
            noise_std=noise if noise > 0.0 else None,
            converge_rel_std=float(v["converge_rel_std"]),
            skip_transient=float(v["skip_transient"]),
            bridge_gaps=bool(v["bridge_gaps"]),
            bias=self.gyro,
            bias_drift_std=float(v["bias_drift_std"]) if self.gyro else 0.0,
            bias_correlation_time=float(v["bias_correlation_time"]),
        )

    def check(self, candidate: Mapping[str, Any], changed: frozenset[str]) -> str | None:
        """Why the ``candidate`` settings cannot be taken, or None."""
        if changed & FILTER_KEYS:
            try:
                self.new_estimator(candidate)
            except NutationSimError as exc:
                return str(exc)
        return None

    # --- samples ------------------------------------------------------------
    def offer(self, t: float, p: float, q: float, r: float) -> Drop | None:
        """Take the sample stamped ``t`` [s] with body rates p, q, r [rad/s]; why it
        was dropped, or None when it was fed (after starting over on a jump back)."""
        self.received += 1
        if not all(math.isfinite(v) for v in (p, q, r)):
            self.rejected += 1
            return Drop.NON_FINITE
        if self.t_last is not None and t <= self.t_last:
            if self.t_last - t > self.values["time_jump_tolerance"]:
                self.start_over(f"time jumped back from {self.t_last:.6g} s to {t:.6g} s", stamp=t)
            else:
                self.out_of_order += 1
                return Drop.OUT_OF_ORDER
        self.t_last = t
        self._feed(t, float(q), float(r))
        return None

    def _feed(self, t: float, q: float, r: float, *, batch: bool = True) -> None:
        # offer() drops samples at or before the latest one, so the estimator never
        # sees a jump back (its own backward_reset never fires).
        est = self.estimator
        gaps = est.gap_restarts
        est.update(t, q, r)
        if est.gap_restarts > gaps:
            self._gap_restarted(t)
        if self._startup is not None:
            # Kept until the filter starts, to replay them if a prior arrives first.
            if est.initialised:
                self._startup = None
            elif len(self._startup) < STARTUP_MAX_SAMPLES:
                self._startup.append((t, q, r))
            else:
                self._startup = None
        if batch and self.collect_batch:
            # All samples since the start: fit_decay skips the transient itself.
            self._batch_skip += 1
            if self._batch_skip >= self._batch_stride:
                self._batch_skip = 0
                self._batch.append((t, q, r))
                if len(self._batch) >= BATCH_MAX_SAMPLES:
                    # Thin out rather than drop the start: the span is what fixes alpha.
                    self._batch = self._batch[::2]
                    self._batch_stride *= 2

    def _gap_restarted(self, t: float) -> None:
        """Flag a restart of the online fit after a gap: logged, and one RESET."""
        self.gap_restarts += 1
        self._announced_convergence = False
        self._log.warning(
            f"no sample for more than a nutation period before {t:.6g} s: the online fit "
            f"starts over ({self.gap_restarts} such gaps so far)"
        )
        self._publish_reset(t)

    # --- restarts -----------------------------------------------------------
    def on_prediction(self, prediction: PredictionPrior) -> None:
        """Take an analytic prediction: the first one configures the filter (its
        prior and inertia, replaying the samples so far if it has not started); one
        of a different system starts the estimate over."""
        old = self.prediction
        changed = old is not None and old.system != prediction.system
        self.prediction = prediction
        new_inertia = prediction.inertia != self.inertia
        self.inertia = prediction.inertia
        if changed:
            self.start_over("the dynamics' parameters changed")
            return
        if old is not None:
            return  # the same system republished (e.g. after a reset)
        if self._startup is not None:
            replay, self._startup = self._startup, []
            self.estimator = self.new_estimator()
            for t, q, r in replay:
                self._feed(t, q, r, batch=False)
        elif (
            new_inertia and prediction.inertia is not None and axis_ratio(prediction.inertia) != 1.0
        ):
            self.start_over("the inertia arrived after the filter started")

    def start_over(self, why: str, *, stamp: float | None = None) -> None:
        """Start the estimate over with a new filter (of the current settings):
        counted, logged, and one RESET stamped ``stamp`` [s] (None: now)."""
        self.restarts += 1
        self._log.info(f"starting over: {why}")
        self.estimator = self.new_estimator()
        self._startup = []
        self._batch = []
        self._batch_stride, self._batch_skip = 1, 0
        self.t_last = None
        self._announced_convergence = False
        self._publish_reset(stamp)

    # --- outputs ------------------------------------------------------------
    def convergence(self, fit: DecayFit) -> str | None:
        """The line announcing that ``fit`` (the current estimate) converged, once
        per run of the filter; None otherwise."""
        if not fit.converged or self._announced_convergence:
            return None
        self._announced_convergence = True
        lo, hi = fit.t_hat_interval or (0.0, None)
        upper = f"{hi:.4g}" if hi is not None else "inf"
        return (
            f"converged after {fit.samples} samples: t_hat = {fit.t_hat or 0.0:.4g} s "
            f"[{lo:.4g}, {upper}] (95 %), Omega = {fit.nutation_frequency:.4g} rad/s"
        )

    def batch_check(self) -> tuple[DecayFit, DecayFit] | None:
        """The batch fit (matrix pencil + least squares) of the samples since the
        start, with its amplitude and time carried to the latest sample, and the online
        estimate it is checked against; None with too few samples.

        Raises:
            NutationSimError: the batch fit failed.
        """
        if len(self._batch) < BATCH_MIN_SAMPLES:
            return None
        data = np.asarray(self._batch)
        online = self.estimator.estimate()
        hint = self.prior()
        if online.nutation_frequency != 0.0 and online.status is not FitStatus.WAITING:
            hint = online.nutation_frequency
        noise = float(self.values["noise_std"])
        fit = fit_decay(
            data[:, 0],
            data[:, 1],
            data[:, 2],
            inertia=self.inertia,
            skip_transient=float(self.values["skip_transient"]),
            modes=int(self.values["batch_modes"]),
            noise_std=noise if noise > 0.0 else None,
            nutation_frequency=hint,
            converge_rel_std=float(self.values["converge_rel_std"]),
            bias=self.gyro,
        )
        # fit_decay's amplitude refers to the first fitted sample; carry it to the last
        # one, so that as for the online estimate the time is the latest sample's.
        t_end = float(data[-1, 0])
        growth = math.exp(min(fit.alpha * (t_end - fit.time), 700.0))
        fit = dataclasses.replace(fit, amplitude=fit.amplitude * growth, time=t_end)
        return fit, online

    def closing_text(self) -> str:
        """The counts of the session in one line."""
        return (
            f"{self.rejected} non-finite and {self.out_of_order} out-of-order samples "
            f"dropped, {self.restarts} restarts, {self.gap_restarts} after a gap"
        )


__all__ = [
    "FILTER_KEYS",
    "Drop",
    "EstimationSession",
    "PredictionPrior",
    "batch_text",
    "describe",
    "prediction_inertia",
]
