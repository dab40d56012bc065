"""Basilisk (``bsk`` from PyPI, AVS Lab) hub adapter: the host of the co-simulated damper.

:class:`BasiliskHub` is a ``spacecraft.Spacecraft`` hub alone (the body without the
slider) with an ``extForceTorque`` effector, stepped one lockstep interval at a time:
the caller sets the wrench for [t_k, t_k + step] with :meth:`BasiliskHub.set_wrench`,
then :meth:`BasiliskHub.advance` integrates to t_{k+1} (``ConfigureStopTime`` +
``ExecuteSimulation`` over exactly one task tick) and returns the new
:class:`HubMotion`, read from ``scStateOutMsg``. :class:`BasiliskPlant` puts it behind
the shared lockstep host (:class:`nutation_sim.core.cosim.HostPlant`): the
``basilisk_host`` node is a thin rclpy shell over it, :func:`cosimulate_basilisk` the
same loop without ROS. This module never imports rclpy, and imports Basilisk only when
a simulation is built (:func:`import_basilisk`).

Mapping from :class:`~nutation_sim.core.DamperParameters` (SI units):

* hub mass ``mHub`` = ``body_mass`` M [kg] (required: a Basilisk spacecraft floats
  free, so the matching suite model is ``mount: free``); hub centre of mass at the
  body frame's origin B (``r_BcB_B`` = 0); ``IHubPntBc_B`` = diag(Ix, Iy, Iz), the
  body alone about its own centre of mass, as the suite's ``inertia.*``.
* initial ``omega_BN_BInit`` = (p, q0, r0) [rad/s] and ``sigma_BNInit`` the MRP of
  the initial attitude quaternion.

Timing (read from Basilisk's ``Spacecraft::postIntegration``): ``omega_BN_B`` and
``sigma_BN`` are the states at t_k; ``omegaDot_BN_B`` and
``nonConservativeAccelpntB_B`` are the averages over the step that ended at t_k
(velocity differences divided by the step), zero at t_0. :class:`HubMotion` carries
them as Basilisk reports them.
"""

from __future__ import annotations

import importlib
import math
from collections.abc import Sequence
from dataclasses import dataclass
from types import ModuleType
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from nutation_sim.core.attitude import normalise
from nutation_sim.core.cosim import CoSimRun, check_request, run_lockstep
from nutation_sim.core.effector import ZERO3, BodyMotionSample, Wrench
from nutation_sim.core.integrator import InitialState
from nutation_sim.core.params import DamperParameters
from nutation_sim.errors import IntegrationError, NutationSimError, ParameterError

__all__ = [
    "ACCELERATIONS",
    "INSTALL_HINT",
    "BasiliskHub",
    "BasiliskPlant",
    "BasiliskUnavailableError",
    "HubMotion",
    "HubSpec",
    "basilisk_version",
    "cosimulate_basilisk",
    "import_basilisk",
    "mrp_to_quaternion",
    "quaternion_to_mrp",
]

Vector3 = tuple[float, float, float]
Quaternion = tuple[float, float, float, float]

#: How to get Basilisk into the venv (README, "Basilisk").
INSTALL_HINT = "install the optional extra with `make setup BASILISK=1` (bsk from PyPI)"
#: Largest wrench component the hub accepts [N, N m]: a bigger one is a bug upstream.
MAX_WRENCH = 1e6
#: How :meth:`BasiliskHub.lockstep_motion` turns Basilisk's readings into the motion
#: at t_k that nutation_msgs/BodyMotion carries (see there).
ACCELERATIONS: tuple[str, ...] = ("corrected", "basilisk", "held")


class BasiliskUnavailableError(NutationSimError, ImportError):
    """Basilisk (``bsk``) is not importable in this environment."""


@dataclass(frozen=True)
class _Bsk:
    sim_base: ModuleType
    macros: ModuleType
    spacecraft: ModuleType
    ext_force_torque: ModuleType
    translation: ModuleType


def import_basilisk() -> _Bsk:
    """The Basilisk modules this wrapper uses; BasiliskUnavailableError if absent."""
    names = {
        "sim_base": "Basilisk.utilities.SimulationBaseClass",
        "macros": "Basilisk.utilities.macros",
        "spacecraft": "Basilisk.simulation.spacecraft",
        "ext_force_torque": "Basilisk.simulation.extForceTorque",
        "translation": "Basilisk.simulation.linearTranslationOneDOFStateEffector",
    }
    modules: dict[str, ModuleType] = {}
    for key, name in names.items():
        try:
            modules[key] = importlib.import_module(name)
        except ImportError as exc:
            raise BasiliskUnavailableError(
                f"Basilisk is not available ({name}: {exc}); {INSTALL_HINT}"
            ) from None
    return _Bsk(**modules)


def basilisk_version() -> str | None:
    """The installed ``bsk`` distribution's version, or None when it is absent."""
    from importlib import metadata

    try:
        return metadata.version("bsk")
    except metadata.PackageNotFoundError:
        return None


# ---------------------------------------------------------------------------------
# Attitude: Basilisk's MRP sigma_BN <-> the suite's body->inertial quaternion


def mrp_to_quaternion(sigma: ArrayLike) -> Quaternion:
    """MRP sigma_BN (B relative to N) -> quaternion (x, y, z, w), body to inertial.

    The Euler parameters of B relative to N are the suite's body->inertial
    quaternion: q_vec = 2 sigma / (1 + |sigma|^2), q_w = (1 - |sigma|^2) / (1 + |sigma|^2).
    """
    s = np.asarray(sigma, dtype=np.float64).reshape(-1)
    if s.shape != (3,) or not np.all(np.isfinite(s)):
        raise ParameterError(f"an MRP has 3 finite components, got {sigma!r}")
    s2 = float(s @ s)
    d = 1.0 + s2
    return (2.0 * s[0] / d, 2.0 * s[1] / d, 2.0 * s[2] / d, (1.0 - s2) / d)


def quaternion_to_mrp(q: ArrayLike) -> Vector3:
    """Quaternion (x, y, z, w), body to inertial -> MRP sigma_BN with |sigma| <= 1."""
    u = normalise(q)
    if u[3] < 0.0:  # the short rotation: |sigma| <= 1
        u = -u
    d = 1.0 + float(u[3])
    return (float(u[0]) / d, float(u[1]) / d, float(u[2]) / d)


# ---------------------------------------------------------------------------------
# The hub


def _vector3(name: str, value: ArrayLike, unit: str, limit: float = math.inf) -> Vector3:
    arr = np.asarray(value, dtype=np.float64).reshape(-1)
    if arr.shape != (3,):
        raise ParameterError(f"{name} needs 3 components [{unit}], got {value!r}")
    if not np.all(np.isfinite(arr)):
        raise ParameterError(f"{name} must be finite [{unit}], got {arr.tolist()!r}")
    if np.any(np.abs(arr) > limit):
        raise ParameterError(f"{name} {arr.tolist()!r} exceeds {limit!r} {unit} per axis")
    return (float(arr[0]), float(arr[1]), float(arr[2]))


@dataclass(frozen=True)
class HubSpec:
    """The Basilisk hub: the body without the slider.

    Attributes:
        mass: hub mass [kg].
        inertia: principal moments (Ix, Iy, Iz) about the hub's centre of mass, which
            is the body frame's origin [kg m^2].
        omega: initial angular velocity, body axes [rad/s].
        attitude: initial attitude quaternion (x, y, z, w), body to inertial [1].
    """

    mass: float
    inertia: Vector3
    omega: Vector3
    attitude: Quaternion = (0.0, 0.0, 0.0, 1.0)

    def __post_init__(self) -> None:
        if not (math.isfinite(self.mass) and self.mass > 0.0):
            raise ParameterError(f"hub mass must be finite and > 0 kg, got {self.mass!r}")
        inertia = _vector3("hub inertia", self.inertia, "kg m^2")
        if min(inertia) <= 0.0:
            raise ParameterError(f"hub inertia must be > 0 kg m^2 on every axis, got {inertia}")
        object.__setattr__(self, "inertia", inertia)
        object.__setattr__(self, "omega", _vector3("initial omega", self.omega, "rad/s"))
        quat = normalise(self.attitude)
        object.__setattr__(self, "attitude", tuple(float(c) for c in quat))

    @classmethod
    def from_parameters(
        cls, params: DamperParameters, initial: InitialState | None = None
    ) -> HubSpec:
        """The hub of ``params``: body mass and inertia, spin rate and initial rates.

        Raises ParameterError when ``params`` has no body mass: Basilisk's spacecraft
        floats free and needs one.
        """
        if params.body_mass is None:
            raise ParameterError(
                "body.mass is required [kg]: a Basilisk spacecraft floats free (the "
                "suite's mount 'free'); set body.mass in the parameter file"
            )
        init = initial or InitialState()
        p = params.spin_rate if init.p is None else init.p
        return cls(
            mass=params.body_mass,
            inertia=(params.inertia_spin, params.inertia_transverse, params.iz),
            omega=(p, init.q, init.r),
            attitude=init.attitude,
        )


@dataclass(frozen=True)
class HubMotion:
    """The hub at t_k as Basilisk's ``scStateOutMsg`` reports it (SI, body axes).

    Attributes:
        t: simulation time t_k [s]; sequence: k [1].
        omega: omega_BN_B [rad/s].
        omega_dot: omegaDot_BN_B, the average over the step ending at t_k [rad/s^2].
        acceleration: nonConservativeAccelpntB_B, the non-gravitational acceleration
            of the body frame's origin averaged over that step [m/s^2].
        quaternion: attitude, body to inertial (x, y, z, w), from sigma_BN [1].
        angular_momentum: the hub's rotational angular momentum about its centre of
            mass, inertial axes [N m s]; energy: its rotational energy [J].
    """

    t: float
    sequence: int
    omega: Vector3
    omega_dot: Vector3
    acceleration: Vector3
    quaternion: Quaternion
    angular_momentum: Vector3
    energy: float


def as_column(v: Sequence[float]) -> list[list[float]]:
    """A 3-vector as the 3x1 nested list Basilisk's attributes and setters take."""
    return [[float(v[0])], [float(v[1])], [float(v[2])]]


def as_diagonal(v: Sequence[float]) -> list[list[float]]:
    """diag(v) as the 3x3 nested list Basilisk's attributes and setters take."""
    return [[float(v[0]), 0.0, 0.0], [0.0, float(v[1]), 0.0], [0.0, 0.0, float(v[2])]]


def _flat3(value: Any) -> Vector3:
    arr = np.asarray(value, dtype=np.float64).reshape(-1)
    return (float(arr[0]), float(arr[1]), float(arr[2]))


def _step_nanos(step: float) -> int:
    if not (math.isfinite(step) and 1e-6 <= step <= 1.0):
        raise ParameterError(f"step must be finite and within [1e-6, 1] s, got {step!r}")
    nanos = round(step * 1e9)
    if abs(nanos * 1e-9 - step) > 1e-12 * max(1.0, step):
        raise ParameterError(f"step {step!r} s is not a whole number of nanoseconds")
    return nanos


class HubSimulation:
    """One Basilisk process with one task of period ``step`` [s] holding the hub.

    Shared by :class:`BasiliskHub` and the monolithic reference
    (:mod:`nutation_sim.hosts.basilisk.reference`), which adds its slider effector
    before :meth:`start` and takes ``inertia_removed`` [kg m^2] off each hub moment
    for the slider's own inertia.
    """

    def __init__(self, spec: HubSpec, step: float, inertia_removed: float = 0.0) -> None:
        self.bsk = import_basilisk()
        self.step_ns = _step_nanos(step)
        self.step = self.step_ns * 1e-9
        self.sim: Any = self.bsk.sim_base.SimBaseClass()
        process = self.sim.CreateNewProcess("nutation_sim")
        process.addTask(self.sim.CreateNewTask("dynamics", self.step_ns))
        sc: Any = self.bsk.spacecraft.Spacecraft()
        sc.ModelTag = "hub"
        sc.hub.mHub = spec.mass
        sc.hub.r_BcB_B = as_column((0.0, 0.0, 0.0))
        sc.hub.IHubPntBc_B = as_diagonal([i - inertia_removed for i in spec.inertia])
        sc.hub.omega_BN_BInit = as_column(spec.omega)
        sc.hub.sigma_BNInit = as_column(quaternion_to_mrp(spec.attitude))
        self.sc = sc
        self.sequence = 0

    def start(self) -> None:
        """Initialise and run the t = 0 tick (writes the initial state messages)."""
        self.sim.AddModelToTask("dynamics", self.sc, 100)
        self.sim.InitializeSimulation()
        self.sim.ConfigureStopTime(0)
        self.sim.ExecuteSimulation()

    @property
    def t(self) -> float:
        return self.sequence * self.step

    def tick(self) -> None:
        """Integrate exactly one task period: [t_k, t_{k+1}]."""
        self.sequence += 1
        self.sim.ConfigureStopTime(self.sequence * self.step_ns)
        self.sim.ExecuteSimulation()

    def motion(self) -> HubMotion:
        msg = self.sc.scStateOutMsg.read()
        omega = _flat3(msg.omega_BN_B)
        sigma = _flat3(msg.sigma_BN)
        values = (*omega, *sigma, *_flat3(msg.omegaDot_BN_B))
        if not all(math.isfinite(v) for v in values):
            raise IntegrationError(f"Basilisk's hub state is not finite at t = {self.t!r} s")
        return HubMotion(
            t=self.t,
            sequence=self.sequence,
            omega=omega,
            omega_dot=_flat3(msg.omegaDot_BN_B),
            acceleration=_flat3(msg.nonConservativeAccelpntB_B),
            quaternion=mrp_to_quaternion(sigma),
            angular_momentum=_flat3(self.sc.totRotAngMomPntC_N),
            energy=float(self.sc.totRotEnergy),
        )


class BasiliskHub:
    """A Basilisk hub alone, driven by an external wrench, stepped in lockstep.

    Args:
        spec: the hub (see :meth:`HubSpec.from_parameters`).
        step: the lockstep interval [s], a whole number of nanoseconds; Basilisk's
            RK4 integrates each interval in one step.

    Raises:
        BasiliskUnavailableError: Basilisk is not installed.
        ParameterError: a bad spec or step.
    """

    def __init__(self, spec: HubSpec, step: float) -> None:
        self.spec = spec
        self._step_request = step
        self.reset()

    def reset(self) -> None:
        """A new Basilisk simulation from the initial state at t = 0, zero wrench."""
        self._sim = HubSimulation(self.spec, self._step_request)
        ext: Any = self._sim.bsk.ext_force_torque.ExtForceTorque()
        ext.ModelTag = "damper_wrench"
        self._sim.sc.addDynamicEffector(ext)
        self._sim.sim.AddModelToTask("dynamics", ext, 200)
        self._ext = ext
        self._force: Vector3 = (0.0, 0.0, 0.0)
        self._torque: Vector3 = (0.0, 0.0, 0.0)
        self.set_wrench((0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
        self._sim.start()
        self._motion = self._sim.motion()
        self._previous: HubMotion | None = None
        self._held: tuple[Vector3, Vector3] = (self._force, self._torque)

    @property
    def step(self) -> float:
        """The lockstep interval [s]."""
        return self._sim.step

    @property
    def t(self) -> float:
        """Current simulation time t_k [s]."""
        return self._sim.t

    @property
    def sequence(self) -> int:
        """Current step counter k [1]."""
        return self._sim.sequence

    @property
    def wrench(self) -> tuple[Vector3, Vector3]:
        """The (force [N], torque about the body origin [N m]) applied next, body axes."""
        return self._force, self._torque

    def motion(self) -> HubMotion:
        """The hub's motion at t_k."""
        return self._motion

    def set_wrench(self, force: ArrayLike, torque: ArrayLike) -> None:
        """Apply ``force`` [N] and ``torque`` about the body origin [N m], body axes,
        over the next interval (held until set again).

        Raises ParameterError (and keeps the previous wrench) on a non-finite or
        absurd (> :data:`MAX_WRENCH` per axis) component.
        """
        f = _vector3("force", force, "N", MAX_WRENCH)
        n = _vector3("torque", torque, "N m", MAX_WRENCH)
        self._ext.extForce_B = as_column(f)
        self._ext.extTorquePntB_B = as_column(n)
        self._force, self._torque = f, n

    def advance(self) -> HubMotion:
        """Integrate [t_k, t_{k+1}] with the current wrench; the motion at t_{k+1}."""
        self._held = (self._force, self._torque)
        self._sim.tick()
        self._previous = self._motion
        self._motion = self._sim.motion()
        return self._motion

    def lockstep_motion(self, mode: str = "corrected") -> tuple[Vector3, Vector3]:
        """(angular acceleration [rad/s^2], origin's acceleration [m/s^2]) at t_k,
        body axes, for nutation_msgs/BodyMotion.

        ``mode``:

        ``"basilisk"``
            ``omegaDot_BN_B`` and ``nonConservativeAccelpntB_B`` as Basilisk
            reports them: averages over the step that ended at t_k, the latter of
            the inertial acceleration expressed in the body axes at t_k. With a
            constant body-axes force F that is (1/h) int exp(-[w x] s) ds F/M, i.e.
            F/M turned back by about w h / 2: a first-order error of the lockstep.
        ``"corrected"`` (default)
            Basilisk's readings brought to what the lockstep needs: the origin's
            acceleration turned forward by half a step, a + (h/2) w_mid x a (the
            step average in body axes to O(h^2), F/M for a hub alone), and the
            angular acceleration extrapolated from the last two step averages to
            t_k, 1.5 w'_k - 0.5 w'_{k-1} (O(h^2)); before two steps exist, Euler's
            equation with the held wrench.
        ``"held"``
            From the hub's own equations with the wrench held over the last step:
            w' = I^-1 (T - w x I w), a = F / M (exact for a hub alone, blind to any
            other Basilisk effector).
        """
        m = self._motion
        if mode == "basilisk":
            return m.omega_dot, m.acceleration
        if mode not in ACCELERATIONS:
            raise ParameterError(f"acceleration must be one of {', '.join(ACCELERATIONS)}")
        force, torque = self._held
        inertia = np.array(self.spec.inertia)
        w = np.array(m.omega)
        euler = (np.array(torque) - np.cross(w, inertia * w)) / inertia
        if mode == "held":
            return _flat3(euler), _flat3(np.array(force) / self.spec.mass)
        prev = self._previous
        if prev is None:
            return _flat3(euler), _flat3(np.array(force) / self.spec.mass)
        a = np.array(m.acceleration)
        w_mid = 0.5 * (w + np.array(prev.omega))
        accel = a + 0.5 * self.step * np.cross(w_mid, a)
        if prev.sequence == 0:  # Basilisk's average at t_0 is zero: no second point
            return _flat3(euler), _flat3(accel)
        omega_dot = 1.5 * np.array(m.omega_dot) - 0.5 * np.array(prev.omega_dot)
        return _flat3(omega_dot), _flat3(accel)

    def apply_impulse(self, angular_impulse: ArrayLike) -> HubMotion:
        """Add an angular impulse [N m s], body axes, to the hub at the current time:
        omega += I^-1 H (the hub's inertia about its centre of mass)."""
        h = _vector3("angular impulse", angular_impulse, "N m s", MAX_WRENCH)
        state: Any = self._sim.sc.dynManager.getStateObject(self._sim.sc.hub.nameOfHubOmega)
        omega = _flat3(state.getState())
        inertia = self.spec.inertia
        new = tuple(w + hi / i for w, hi, i in zip(omega, h, inertia, strict=True))
        state.setState(as_column(new))
        m = self._motion
        self._motion = HubMotion(
            t=m.t,
            sequence=m.sequence,
            omega=(new[0], new[1], new[2]),
            omega_dot=m.omega_dot,
            acceleration=m.acceleration,
            quaternion=m.quaternion,
            angular_momentum=m.angular_momentum,
            energy=m.energy,
        )
        return self._motion


# ---------------------------------------------------------------------------------
# The lockstep host's plant (nutation_sim.core.cosim.HostPlant) over BasiliskHub


class BasiliskPlant:
    """:class:`BasiliskHub` with the methods the shared lockstep host drives
    (:class:`nutation_sim.core.cosim.HostPlant`; SI units, body axes). The wrench
    of each step is the damper's plus any external torque, applied through
    ``extForceTorque`` (force [N], torque about the body origin [N m]).

    Args:
        spec: the hub; step: the lockstep interval [s]; acceleration: how the motion
            at t_k is read from Basilisk (:meth:`BasiliskHub.lockstep_motion`).
    """

    def __init__(self, spec: HubSpec, step: float, acceleration: str = "corrected") -> None:
        if acceleration not in ACCELERATIONS:
            raise ParameterError(
                f"acceleration must be one of {', '.join(ACCELERATIONS)}, got {acceleration!r}"
            )
        self.acceleration = acceleration
        self.hub = BasiliskHub(spec, step)
        #: Current simulation time t_k [s] (kept equal to the hub's).
        self.t = self.hub.t

    @property
    def omega(self) -> Vector3:
        """Angular velocity at t_k, body axes [rad/s]."""
        return self.hub.motion().omega

    @property
    def quaternion(self) -> Quaternion:
        """Attitude at t_k, body to inertial (x, y, z, w) [1]."""
        return self.hub.motion().quaternion

    def _check_step(self, step: float) -> None:
        if abs(step - self.hub.step) > 1e-12 * max(1.0, step):
            raise ParameterError(
                f"step {step!r} s differs from the Basilisk task's {self.hub.step!r} s"
            )

    def motion(self, step: float) -> BodyMotionSample:
        """The hub's motion at t_k for the step [t_k, t_k + step]."""
        self._check_step(step)
        omega_dot, accel = self.hub.lockstep_motion(self.acceleration)
        return BodyMotionSample(
            t=self.hub.t, omega=self.omega, omega_dot=omega_dot, accel=accel, step=step
        )

    def advance(self, step: float, wrench: Wrench, external_torque: Vector3 = ZERO3) -> None:
        """Integrate [t_k, t_k + step] with ``wrench`` plus ``external_torque`` [N m]
        held (raises ParameterError on a non-finite one, IntegrationError if
        Basilisk's state stops being finite)."""
        self._check_step(step)
        t = wrench.torque
        e = external_torque
        self.hub.set_wrench(wrench.force, (t[0] + e[0], t[1] + e[1], t[2] + e[2]))
        self.hub.advance()
        self.t = self.hub.t

    def apply_impulse(self, impulse: tuple[float, float, float]) -> None:
        """An angular impulse on the hub, body axes [N m s]."""
        self.hub.apply_impulse(impulse)

    def reset(self) -> None:
        """Start over from the initial state at t = 0."""
        self.hub.reset()
        self.t = self.hub.t


def cosimulate_basilisk(
    params: DamperParameters,
    initial: InitialState | None = None,
    *,
    duration: float,
    step: float,
    coupling: str = "predictor",
    acceleration: str = "corrected",
) -> CoSimRun:
    """The lockstep of ``basilisk_host`` and ``damper`` without ROS: a
    :class:`BasiliskPlant` in :func:`nutation_sim.core.cosim.run_lockstep`, the loop
    :func:`nutation_sim.core.cosim.cosimulate` runs with the built-in rigid body.
    ``params`` must be free-floating with a body mass; sampled at every step [s]
    (``step`` rounded to Basilisk's whole nanoseconds)."""
    check_request(params, duration, step)
    init = initial or InitialState()
    plant = BasiliskPlant(HubSpec.from_parameters(params, init), step, acceleration)
    return run_lockstep(
        plant, params, init, duration=duration, step=plant.hub.step, coupling=coupling
    )
