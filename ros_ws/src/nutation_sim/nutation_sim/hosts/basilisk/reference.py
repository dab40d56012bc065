"""The peer's monolithic Basilisk model: the hub with Basilisk's own slider.

:class:`BasiliskReference` is the same ``spacecraft.Spacecraft`` hub as
:class:`~nutation_sim.hosts.basilisk.hub.BasiliskHub` (same mapping of the body) with
Basilisk's ``linearTranslationOneDOFStateEffector`` as the slider, integrated by
Basilisk alone, without co-simulation: an independent implementation of the suite's
coupled free-floating model. Its telemetry is a :class:`ReferenceRun`. ROS-free; it
imports Basilisk only when it is built.

Mapping of the slider from :class:`~nutation_sim.core.DamperParameters` (SI units):
mass m, ``k`` = K [N/m], ``c`` = c [N s/m], rail direction ``fHat_B`` = +y, neutral
point ``r_F0B_B`` = (a, 0, 0) [m], ``rhoInit`` = y0 [m], ``rhoDotInit`` = y0' [m/s].
The effector's ``IPntFc_F`` defaults to the identity (1 kg m^2, far from a point
mass) and zero is rejected, so the slider gets :data:`SLIDER_INERTIA_FRACTION` times
the smallest body moment on each axis and the hub gives up the same amount: the F
frame only translates with respect to B, so that inertia moves rigidly with the body
and the total is exactly the suite's point mass on a rigid body.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from nutation_sim.core.integrator import InitialState
from nutation_sim.core.params import DamperParameters
from nutation_sim.errors import InputFileError, ParameterError
from nutation_sim.hosts.basilisk.hub import HubSimulation, HubSpec, as_column, as_diagonal

__all__ = ["SLIDER_INERTIA_FRACTION", "BasiliskReference", "ReferenceRun"]

FloatArray = NDArray[np.float64]

#: Inertia given to the slider on each axis (and taken off the hub), as a fraction
#: of the body's smallest principal moment [1]: Basilisk rejects zero.
SLIDER_INERTIA_FRACTION = 1e-9


@dataclass(frozen=True)
class ReferenceRun:
    """Telemetry of :class:`BasiliskReference`, N samples, SI units.

    Attributes:
        t [s]; omega (N, 3) hub rates, body axes [rad/s]; quaternion (N, 4) body to
        inertial [1]; rho [m] and rho_dot [m/s] the slider on its rail;
        angular_momentum (N, 3) of the whole spacecraft about its centre of mass,
        inertial axes [N m s]; energy: rotational energy [J]; parameters; step [s].
    """

    t: FloatArray
    omega: FloatArray
    quaternion: FloatArray
    rho: FloatArray
    rho_dot: FloatArray
    angular_momentum: FloatArray
    energy: FloatArray
    parameters: DamperParameters
    step: float

    @property
    def momentum_drift(self) -> float:
        """max | |H(t)| - |H(0)| | / |H(0)| over the run [1]."""
        norm = np.linalg.norm(self.angular_momentum, axis=1)
        return float(np.max(np.abs(norm - norm[0])) / norm[0])

    @property
    def max_travel(self) -> float:
        """max |rho| over the run [m] (Basilisk's effector has no end stops)."""
        return float(np.max(np.abs(self.rho)))

    def write_csv(self, path: Path) -> Path:
        """Write the run as CSV, header ``t,p,q,r,y,y_dot,qx,qy,qz,qw,H`` [s, rad/s,
        m, m/s, 1, N m s], the columns ``nutation-sim fit`` reads; raises
        InputFileError when the file cannot be written."""
        h = np.linalg.norm(self.angular_momentum, axis=1)
        table = np.column_stack((self.t, self.omega, self.rho, self.rho_dot, self.quaternion, h))
        try:
            with Path(path).open("w", encoding="utf-8") as handle:
                handle.write("t,p,q,r,y,y_dot,qx,qy,qz,qw,H\n")
                for row in table:
                    handle.write(",".join(f"{v:.17g}" for v in row) + "\n")
        except OSError as exc:
            raise InputFileError(f"{path}: cannot write the run: {exc.strerror}") from None
        return Path(path)


class BasiliskReference:
    """The hub with Basilisk's own slider (``linearTranslationOneDOFStateEffector``).

    Args:
        params: the suite's parameters (body mass required).
        initial: initial rates [rad/s] and slider state [m, m/s].
        step: Basilisk's integration step (RK4) [s].
    """

    def __init__(
        self, params: DamperParameters, initial: InitialState | None = None, step: float = 1e-3
    ) -> None:
        self.params = params
        init = initial or InitialState()
        spec = HubSpec.from_parameters(params, init)
        eps = SLIDER_INERTIA_FRACTION * min(spec.inertia)
        self._sim = HubSimulation(spec, step, inertia_removed=eps)
        slider: Any = self._sim.bsk.translation.LinearTranslationOneDOFStateEffector()
        slider.ModelTag = "slider"
        slider.setMass(params.slider_mass)
        slider.setK(params.slider_stiffness)
        slider.setC(params.slider_damping)
        slider.setRhoInit(init.y)
        slider.setRhoDotInit(init.y_dot)
        slider.setFHat_B(as_column((0.0, 1.0, 0.0)))
        slider.setR_F0B_B(as_column((params.slider_offset, 0.0, 0.0)))
        slider.setR_FcF_F(as_column((0.0, 0.0, 0.0)))
        slider.setIPntFc_F(as_diagonal((eps, eps, eps)))
        self._sim.sc.addStateEffector(slider)
        self._sim.sim.AddModelToTask("dynamics", slider, 50)
        self._slider = slider
        self._total_mass = spec.mass + params.slider_mass
        self._sim.start()

    def _sample(self) -> tuple[list[float], list[float], float, float, list[float], float]:
        m = self._sim.motion()
        # The slider's state from the spacecraft's centre of mass (hub's at B, the
        # slider's at r_F0B + rho fHat, fHat = +y): rho = c_y m_SC / m and
        # rho' = c'_y m_SC / m. (translatingBodyOutMsg would do, but its first
        # read returns the zero payload.)
        manager: Any = self._sim.sc.dynManager
        scale = self._total_mass / self.params.slider_mass
        rho = float(manager.getPropertyReference("centerOfMassSC")[1][0]) * scale
        rho_dot = float(manager.getPropertyReference("centerOfMassPrimeSC")[1][0]) * scale
        return (
            list(m.omega),
            list(m.quaternion),
            rho,
            rho_dot,
            list(m.angular_momentum),
            m.energy,
        )

    def run(self, duration: float, rate: float = 100.0) -> ReferenceRun:
        """Integrate from t = 0 to ``duration`` [s], sampling at ``rate`` [Hz] (a
        whole number of steps per sample)."""
        if not (math.isfinite(duration) and duration > 0.0):
            raise ParameterError(f"duration must be finite and > 0 s, got {duration!r}")
        if not (math.isfinite(rate) and rate > 0.0):
            raise ParameterError(f"rate must be finite and > 0 Hz, got {rate!r}")
        per_sample = max(1, round(1.0 / (rate * self._sim.step)))
        n = int(duration / (per_sample * self._sim.step) + 1e-9) + 1
        if n > 10_000_000:
            raise ParameterError(f"{n} samples requested: lower the rate or the duration")
        rows = [self._sample()]
        times = [self._sim.t]
        for _ in range(n - 1):
            for _ in range(per_sample):
                self._sim.tick()
            rows.append(self._sample())
            times.append(self._sim.t)
        return ReferenceRun(
            t=np.array(times),
            omega=np.array([r[0] for r in rows]),
            quaternion=np.array([r[1] for r in rows]),
            rho=np.array([r[2] for r in rows]),
            rho_dot=np.array([r[3] for r in rows]),
            angular_momentum=np.array([r[4] for r in rows]),
            energy=np.array([r[5] for r in rows]),
            parameters=self.params,
            step=self._sim.step,
        )
