"""One time series of the spacecraft and its damper: :class:`Telemetry`.

Every producer and consumer of telemetry in the suite uses this one columnar type:
:func:`~nutation_sim.core.integrator.simulate` returns it, the bag reader
(:func:`nutation_sim.suite.read_telemetry`) returns it, and ``fit``, ``compare``, the
reports and the benchmarks take it.

Columns are numpy arrays with one row per sample (N samples, sorted by time). Units,
stated here once for every column (SI, REP 103; frames as in
``nutation_msgs/DamperState``):

==========================  ===========  ===========================================
column                      shape        unit, meaning
==========================  ===========  ===========================================
``t``                       (N,)         s, sample time (stamp)
``q``, ``r``                (N,)         rad/s, transverse body rates
``p``                       (N,)         rad/s, spin rate about body x
``quaternion``              (N, 4)       1, body -> inertial attitude, scalar last
``y``                       (N,)         m, slider displacement along its rail
``y_dot``                   (N,)         m/s, slider velocity relative to the rail
``spin_axis``               (N, 3)       1, body x in inertial axes (unit vector)
``nutation_angle``          (N,)         rad, body x to the angular momentum H
``spin_axis_offset``        (N,)         rad, spin axis from its direction at t = 0
``energy``                  (N,)         J, kinetic + spring energy
``angular_momentum``        (N,)         N m s, \\|H\\|
``angular_momentum_body``   (N, 3)       N m s, H in body axes
``external_torque``         (N, 3)       N m, applied torque in body axes
``contact``                 (N,) int     CONTACT_* of the end stops
``contact_count``           (N,) int     end-stop impacts since start (running count)
``status``                  (N,) int     STATUS_* bits
==========================  ===========  ===========================================

Only ``t``, ``q`` and ``r`` (what any decay fit needs) are required; every other
column is optional and ``None`` when the source does not carry it (an Imu topic has
no slider, a CSV file may have only ``t,q,r``). ``spin_axis`` is derived from
``quaternion`` when only the attitude is given. :meth:`Telemetry.need` returns a
column or raises :class:`MissingColumnError` with a one-line message naming what is
missing and where from.

Adding a column (a gyro bias, a slider force, an accelerometer): add an optional
field with a ``None`` default and one row to :data:`COLUMNS` (its unit, trailing
shape and kind); validation, :meth:`Telemetry.select`, :meth:`Telemetry.shifted`
and :meth:`Telemetry.columns` pick it up from there.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterator
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from nutation_sim.core.params import DamperParameters
from nutation_sim.errors import ParameterError

__all__ = ["COLUMNS", "Column", "MissingColumnError", "Telemetry"]

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]


class MissingColumnError(ParameterError):
    """A consumer needs a column that this telemetry does not carry."""


@dataclass(frozen=True)
class Column:
    """What a column holds: ``unit`` (SI), trailing ``shape`` per sample, ``kind``."""

    unit: str
    shape: tuple[int, ...] = ()
    kind: Literal["float", "int"] = "float"
    required: bool = False


#: Every column of :class:`Telemetry`, in field order, with its unit and shape.
COLUMNS: dict[str, Column] = {
    "t": Column("s", required=True),
    "q": Column("rad/s", required=True),
    "r": Column("rad/s", required=True),
    "p": Column("rad/s"),
    "quaternion": Column("1", (4,)),
    "y": Column("m"),
    "y_dot": Column("m/s"),
    "spin_axis": Column("1", (3,)),
    "nutation_angle": Column("rad"),
    "spin_axis_offset": Column("rad"),
    "energy": Column("J"),
    "angular_momentum": Column("N m s"),
    "angular_momentum_body": Column("N m s", (3,)),
    "external_torque": Column("N m", (3,)),
    "contact": Column("CONTACT_*", kind="int"),
    "contact_count": Column("1", kind="int"),
    "status": Column("STATUS_* bits", kind="int"),
}


def _body_x_inertial(quaternion: FloatArray) -> FloatArray:
    """First column of the rotation matrix of each body->inertial (x, y, z, w)."""
    qx, qy, qz, qw = (quaternion[:, k] for k in range(4))
    out: FloatArray = np.column_stack(
        (
            1.0 - 2.0 * (qy * qy + qz * qz),
            2.0 * (qx * qy + qz * qw),
            2.0 * (qx * qz - qy * qw),
        )
    )
    return out


@dataclass(frozen=True)
class Telemetry:
    """A sampled time series, one numpy array per column (see the module docstring
    for every column's unit and shape).

    Metadata (not columns): ``model`` (``'paper'``/``'coupled'``, or ``''`` when
    unknown) and ``parameters`` of the run; ``topic`` and ``type`` it was read from
    (``''`` for a simulation); ``total`` messages on that topic (None: the samples
    are all there were); ``duplicates`` and ``non_finite``: samples the reader
    dropped.
    """

    t: FloatArray
    q: FloatArray
    r: FloatArray
    p: FloatArray | None = None
    quaternion: FloatArray | None = None
    y: FloatArray | None = None
    y_dot: FloatArray | None = None
    spin_axis: FloatArray | None = None
    nutation_angle: FloatArray | None = None
    spin_axis_offset: FloatArray | None = None
    energy: FloatArray | None = None
    angular_momentum: FloatArray | None = None
    angular_momentum_body: FloatArray | None = None
    external_torque: FloatArray | None = None
    contact: IntArray | None = None
    contact_count: IntArray | None = None
    status: IntArray | None = None
    model: str = ""
    parameters: DamperParameters | None = field(default=None, compare=False)
    topic: str = ""
    type: str = ""
    total: int | None = None
    duplicates: int = 0
    non_finite: int = 0

    def __post_init__(self) -> None:
        n = int(np.asarray(self.t).reshape(-1).size)
        for name, column in COLUMNS.items():
            value = getattr(self, name)
            if value is None:
                continue
            dtype = np.int64 if column.kind == "int" else np.float64
            arr = np.asarray(value, dtype=dtype)
            if name == "t":
                arr = arr.reshape(-1)
            if arr.shape != (n, *column.shape):
                raise ParameterError(
                    f"telemetry column {name} [{column.unit}] has shape {arr.shape}; "
                    f"expected {(n, *column.shape)} for {n} samples"
                )
            object.__setattr__(self, name, arr)
        if self.spin_axis is None and self.quaternion is not None:
            object.__setattr__(self, "spin_axis", _body_x_inertial(self.quaternion))

    # -- access ------------------------------------------------------------------

    @property
    def samples(self) -> int:
        """Number of samples N."""
        return int(self.t.size)

    def __len__(self) -> int:
        return self.samples

    @property
    def dropped(self) -> dict[str, int]:
        """Samples the reader dropped: ``{'duplicates': ..., 'non_finite': ...}``."""
        return {"duplicates": self.duplicates, "non_finite": self.non_finite}

    def has(self, *names: str) -> bool:
        """True when every named column is present."""
        return all(getattr(self, name) is not None for name in names)

    def need(self, name: str) -> NDArray[Any]:
        """Column ``name``; raises :class:`MissingColumnError` when it is absent."""
        if name not in COLUMNS:
            raise KeyError(f"no telemetry column {name!r}; columns: {', '.join(COLUMNS)}")
        value: NDArray[Any] | None = getattr(self, name)
        if value is None:
            where = f"topic {self.topic} ({self.type})" if self.topic else "this telemetry"
            raise MissingColumnError(
                f"{where} has no {name} column [{COLUMNS[name].unit}], which is needed here"
            )
        return value

    def columns(self) -> Iterator[tuple[str, NDArray[Any]]]:
        """(name, array) of every column present, in :data:`COLUMNS` order."""
        for name in COLUMNS:
            value = getattr(self, name)
            if value is not None:
                yield name, value

    # -- derived series ----------------------------------------------------------

    def select(self, rows: slice | NDArray[np.bool_] | NDArray[np.int64]) -> Telemetry:
        """The same telemetry restricted to ``rows`` (a slice, mask or index array)."""
        changes: dict[str, Any] = {name: value[rows] for name, value in self.columns()}
        return dataclasses.replace(self, **changes)

    def window(self, start: float | None = None, end: float | None = None) -> Telemetry:
        """Samples with ``start <= t <= end`` [s] (either bound may be None)."""
        keep = np.ones(self.samples, dtype=bool)
        if start is not None:
            keep &= self.t >= start
        if end is not None:
            keep &= self.t <= end
        return self.select(keep)

    def shifted(self, origin: float) -> Telemetry:
        """Times measured from ``origin`` [s]: ``t - origin``, every other column kept."""
        return dataclasses.replace(self, t=self.t - float(origin))
