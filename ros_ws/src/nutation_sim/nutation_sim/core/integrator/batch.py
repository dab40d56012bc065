"""A whole scenario offline: :func:`simulate` samples a :class:`Simulator` run into
the suite's columnar :class:`~nutation_sim.core.telemetry.Telemetry`.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from nutation_sim.core.integrator.simulator import Simulator
from nutation_sim.core.integrator.state import Derived, InitialState, SimState
from nutation_sim.core.params import DamperParameters
from nutation_sim.core.telemetry import Telemetry
from nutation_sim.errors import ParameterError

__all__ = ["TorqueInput", "simulate"]

FloatArray = NDArray[np.float64]
#: A body torque for :func:`simulate`: none, a constant [N m], or a function of t [s].
TorqueInput = None | ArrayLike | Callable[[float], ArrayLike]


def simulate(
    params: DamperParameters,
    model: str = "paper",
    initial: InitialState | None = None,
    duration: float = 10.0,
    rate: float = 100.0,
    impulses: Sequence[tuple[float, ArrayLike]] = (),
    torque: TorqueInput = None,
    **options: object,
) -> Telemetry:
    """Run a scenario and sample it at ``rate`` [Hz] from 0 to ``duration`` [s].

    Returns every column of :class:`~nutation_sim.core.telemetry.Telemetry`
    (``external_torque``: the torque held over the interval ending at each sample),
    with ``model`` and ``parameters`` set.

    Args:
        params, model, initial: as for :class:`Simulator`.
        duration: simulated time [s]; rate: samples per second [Hz].
        impulses: (time [s], angular impulse in body axes [N m s]) pairs; an
            impulse at a sample time is applied before that sample is recorded.
        torque: None, a constant body torque [N m], or a function of t [s]
            returning one, sampled at the start of each output interval.
        options: keyword options of :class:`Simulator` (rtol, atol, restitution...).
    """
    if not (math.isfinite(duration) and duration >= 0.0):
        raise ParameterError(f"duration must be finite and >= 0 s, got {duration!r}")
    if not (math.isfinite(rate) and rate > 0.0):
        raise ParameterError(f"rate must be finite and positive [Hz], got {rate!r}")
    n = math.floor(duration * rate + 1e-9) + 1
    if n > 50_000_000:
        raise ParameterError(f"{n} samples requested: lower the rate or the duration")
    sim = Simulator(params, model, initial, **options)  # type: ignore[arg-type]
    events = sorted(((float(t), v) for t, v in impulses), key=lambda e: e[0])
    for t_imp, _ in events:
        if not (math.isfinite(t_imp) and 0.0 <= t_imp <= duration):
            raise ParameterError(f"impulse time {t_imp!r} s is outside [0, {duration!r}]")
    times = np.arange(n) / rate
    samples = _Samples(n)
    pending = 0

    def torque_at(t: float) -> ArrayLike:
        if torque is None:
            return (0.0, 0.0, 0.0)
        if callable(torque):
            return torque(t)
        return torque

    current_torque: ArrayLike = torque_at(0.0)
    for i, t_i in enumerate(times):
        while pending < len(events) and events[pending][0] <= t_i:
            sim.advance(events[pending][0], current_torque)
            sim.apply_impulse(events[pending][1])
            pending += 1
        samples.record(i, sim.advance(float(t_i), current_torque), sim.derived())
        current_torque = torque_at(float(t_i))
    return samples.telemetry(times, sim.model, params)


class _Samples:
    """The columns of :func:`simulate`, filled one sample at a time."""

    def __init__(self, n: int) -> None:
        self.x = np.empty((n, 9))
        self.contact = np.zeros(n, dtype=np.int64)
        self.status = np.zeros(n, dtype=np.int64)
        self.counts = np.zeros(n, dtype=np.int64)
        self.energy = np.empty(n)
        self.hbody = np.empty((n, 3))
        self.spin_axis = np.empty((n, 3))
        self.offset = np.empty(n)
        self.torques = np.empty((n, 3))

    def record(self, i: int, state: SimState, derived: Derived) -> None:
        self.x[i] = state.as_array()
        self.contact[i] = state.contact
        self.status[i] = state.status
        self.counts[i] = state.contact_count
        self.energy[i] = derived.energy
        self.hbody[i] = derived.angular_momentum_body
        self.spin_axis[i] = derived.spin_axis
        self.offset[i] = derived.spin_axis_offset
        self.torques[i] = derived.external_torque

    def telemetry(self, times: FloatArray, model: str, params: DamperParameters) -> Telemetry:
        x, hbody = self.x, self.hbody
        return Telemetry(
            t=times,
            p=x[:, 0],
            q=x[:, 1],
            r=x[:, 2],
            y=x[:, 3],
            y_dot=x[:, 4],
            quaternion=x[:, 5:9],
            contact=self.contact,
            status=self.status,
            energy=self.energy,
            angular_momentum=np.linalg.norm(hbody, axis=1),
            angular_momentum_body=hbody,
            nutation_angle=np.arctan2(np.hypot(hbody[:, 1], hbody[:, 2]), hbody[:, 0]),
            spin_axis=self.spin_axis,
            spin_axis_offset=self.offset,
            external_torque=self.torques,
            contact_count=self.counts,
            model=model,
            parameters=params,
        )
