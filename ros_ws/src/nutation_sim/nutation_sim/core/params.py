"""Physical parameters of a spinning body with a sliding mass-spring nutation damper.

:class:`DamperParameters` holds the values in SI units, validated once at
construction, and derives the paper's dimensionless groups from them. Field names
mirror ``nutation_msgs/DamperParameters``; :meth:`DamperParameters.to_dict` and
:meth:`DamperParameters.from_dict` use the dotted ROS parameter names of the
dynamics node (``inertia.spin``, ``slider.mass``, ...).

Conventions (see ``docs/models.md``): body axes x (spin and symmetry axis), y, z;
the rail is parallel to body y and its neutral point sits at ``slider_offset`` along
+x from the body's centre of mass. Inertias are those of the body *without* the
slider, about its centre of mass (the pivot).

Decisions documented here because every caller inherits them:

* ``spin_rate`` must be strictly positive: the spin is about +x by convention. A
  reversed spin is the same physics with the body axes turned over, and allowing a
  negative p would make every "imaginary part nearest Omega" choice ambiguous.
* ``slider_offset`` must be strictly positive; a rail on the -x side is the mirror
  image (y -> -y) of one on the +x side.
* ``slider_damping`` may be 0 (undamped: the energy-conservation checks use it) but
  not negative.
* ``slider_travel`` must be finite: a real rail has end stops.
* ``body_mass`` is required with ``mount='free'`` and ignored with ``'pivot'``.
"""

from __future__ import annotations

import dataclasses
import math
import numbers
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, Literal, cast

from nutation_sim.errors import ParameterError

__all__ = [
    "DEFAULT_SLIDER_TRAVEL",
    "MODELS",
    "MOUNTS",
    "DamperParameters",
    "Model",
    "Mount",
    "check_model",
    "unset_if_zero",
]

Mount = Literal["pivot", "free"]
Model = Literal["paper", "coupled"]
MOUNTS: tuple[str, ...] = ("pivot", "free")
#: nutation_msgs/DamperParameters MOUNT_* ids.
MOUNT_IDS: dict[str, int] = {"pivot": 0, "free": 1}
#: nutation_msgs MODEL_* ids.
MODEL_IDS: dict[str, int] = {"paper": 0, "coupled": 1}
MOUNT_NAMES: dict[int, Mount] = {0: "pivot", 1: "free"}
MODELS: tuple[str, ...] = ("paper", "coupled")

#: Default half-travel of the slider between its end stops [m].
DEFAULT_SLIDER_TRAVEL = 0.05

#: Fields whose ROS parameter value 0 means "not given" (a ROS parameter, like the
#: nutation_msgs/DamperParameters message, cannot carry None): Iz = Iy, no body mass.
ZERO_MEANS_UNSET = ("inertia_transverse_z", "body_mass")


def unset_if_zero(field: str, value: Any) -> Any:
    """``value`` of dataclass ``field`` as :class:`DamperParameters` takes it: None for a
    0 (or None) of a field in :data:`ZERO_MEANS_UNSET`, else ``value`` unchanged."""
    if field in ZERO_MEANS_UNSET and (
        value is None or (not isinstance(value, bool) and value == 0)
    ):
        return None
    return value


# Dataclass field name -> ROS parameter name of the dynamics node.
_ROS_NAMES: dict[str, str] = {
    "spin_rate": "spin_rate",
    "inertia_spin": "inertia.spin",
    "inertia_transverse": "inertia.transverse",
    "inertia_transverse_z": "inertia.transverse_z",
    "slider_mass": "slider.mass",
    "slider_offset": "slider.offset",
    "slider_stiffness": "slider.stiffness",
    "slider_damping": "slider.damping",
    "slider_travel": "slider.travel",
    "body_mass": "body.mass",
    "mount": "mount",
}
_FIELD_BY_ROS_NAME = {ros: field for field, ros in _ROS_NAMES.items()}

_UNITS: dict[str, str] = {
    "inertia_spin": "kg m^2",
    "inertia_transverse": "kg m^2",
    "inertia_transverse_z": "kg m^2",
    "slider_mass": "kg",
    "slider_offset": "m",
    "slider_stiffness": "N/m",
    "slider_damping": "N s/m",
    "spin_rate": "rad/s",
    "slider_travel": "m",
    "body_mass": "kg",
}


def _number(name: str, value: object) -> float:
    """Return ``value`` as a float, or raise naming the parameter and why."""
    # bool is an int subclass: True as a mass is a bug, never intended.
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise ParameterError(
            f"{name} must be a real number, got {value!r} ({type(value).__name__})"
        )
    number = float(value)
    if not math.isfinite(number):
        raise ParameterError(f"{name} must be finite, got {number!r}")
    return number


def _positive(name: str, value: object) -> float:
    number = _number(name, value)
    if number <= 0.0:
        raise ParameterError(f"{name} must be positive, got {number!r} {_UNITS.get(name, '')}")
    return number


def check_model(model: object) -> Model:
    """Return ``model`` if it is ``'paper'`` or ``'coupled'``, else raise ParameterError."""
    if model not in MODELS:
        raise ParameterError(f"model must be one of {', '.join(MODELS)}; got {model!r}")
    return cast(Model, model)


@dataclass(frozen=True, kw_only=True)
class DamperParameters:
    """Body, slider and spin of the damped spinning vehicle, SI units, validated.

    Attributes:
        inertia_spin: Ix, body moment of inertia about the spin axis x [kg m^2].
        inertia_transverse: Iy, body moment of inertia about y [kg m^2].
        inertia_transverse_z: Iz about z [kg m^2]; ``None`` means Iz = Iy (the
            paper's symmetric body). Only the "coupled" model accepts Iz != Iy.
        slider_mass: m, mass of the sliding weight [kg].
        slider_offset: a, distance along +x from the body's centre of mass to the
            slider's neutral point [m].
        slider_stiffness: K, spring constant [N/m].
        slider_damping: c, viscous damping coefficient [N s/m]; 0 allowed.
        spin_rate: p, nominal spin rate about x [rad/s]; strictly positive.
        slider_travel: L, the end stops are at y = +-L [m].
        body_mass: M, body mass [kg]; required for ``mount='free'``.
        mount: ``'pivot'`` (body's centre of mass held fixed, the paper's spin
            table) or ``'free'`` (free-floating: the slider enters with the reduced
            mass m M / (m + M)).
    """

    inertia_spin: float
    inertia_transverse: float
    inertia_transverse_z: float | None = None
    slider_mass: float
    slider_offset: float
    slider_stiffness: float
    slider_damping: float
    spin_rate: float
    slider_travel: float = DEFAULT_SLIDER_TRAVEL
    body_mass: float | None = None
    mount: Mount = "pivot"

    def __post_init__(self) -> None:
        # Normalise to plain floats (numpy scalars, ints) so that hashing,
        # equality and JSON output behave; object.__setattr__ because frozen.
        def put(name: str, value: object) -> None:
            object.__setattr__(self, name, value)

        for name in (
            "inertia_spin",
            "inertia_transverse",
            "slider_mass",
            "slider_offset",
            "slider_stiffness",
            "spin_rate",
            "slider_travel",
        ):
            put(name, _positive(name, getattr(self, name)))
        damping = _number("slider_damping", self.slider_damping)
        if damping < 0.0:
            raise ParameterError(f"slider_damping must be zero or positive, got {damping!r} N s/m")
        put("slider_damping", damping)
        if self.inertia_transverse_z is not None:
            put(
                "inertia_transverse_z",
                _positive("inertia_transverse_z", self.inertia_transverse_z),
            )
        if self.body_mass is not None:
            put("body_mass", _positive("body_mass", self.body_mass))
        if self.mount not in MOUNTS:
            raise ParameterError(f"mount must be 'pivot' or 'free', got {self.mount!r}")
        if self.mount == "free" and self.body_mass is None:
            raise ParameterError(
                "mount 'free' needs body_mass (the body's mass M in kg) for the reduced mass"
            )
        # A rigid body's principal moments obey the triangle inequality; a body
        # violating it cannot exist, and the coupled model would still integrate it.
        ix, iy, iz = self.inertia_spin, self.inertia_transverse, self.iz
        for name, big, s1, s2 in (
            ("inertia_spin", ix, iy, iz),
            ("inertia_transverse", iy, ix, iz),
            ("inertia_transverse_z", iz, ix, iy),
        ):
            if big > (s1 + s2) * (1.0 + 1e-12):
                raise ParameterError(
                    f"{name} = {big!r} kg m^2 exceeds the sum of the other two principal "
                    f"moments ({s1!r} + {s2!r}): no rigid body has these inertias"
                )

    # -- derived quantities -------------------------------------------------------

    @property
    def iz(self) -> float:
        """Iz actually used: ``inertia_transverse_z`` or Iy when it is ``None`` [kg m^2]."""
        return (
            self.inertia_transverse
            if self.inertia_transverse_z is None
            else (self.inertia_transverse_z)
        )

    @property
    def inertia_ratio(self) -> float:
        """sigma = Ix / Iy [1]; > 1 for a major-axis spinner, < 1 for a minor-axis
        (prolate) one such as a satellite on its upper stage."""
        return self.inertia_spin / self.inertia_transverse

    @property
    def mass_ratio(self) -> float:
        """mu = m a^2 / Iy with the slider's own mass m [1] (the paper's design group)."""
        return self.slider_mass * self.slider_offset**2 / self.inertia_transverse

    @property
    def effective_slider_mass(self) -> float:
        """m on a pivot, the reduced mass m M / (m + M) when free-floating [kg]."""
        if self.mount == "free":
            assert self.body_mass is not None  # guaranteed by validation
            return self.slider_mass * self.body_mass / (self.slider_mass + self.body_mass)
        return self.slider_mass

    @property
    def effective_mass_ratio(self) -> float:
        """m_eff a^2 / Iy [1]: the mass ratio the dynamics actually see."""
        return self.effective_slider_mass * self.slider_offset**2 / self.inertia_transverse

    @property
    def omega_n(self) -> float:
        """Undamped natural frequency of the slider, sqrt(K / m) [rad/s]."""
        return math.sqrt(self.slider_stiffness / self.slider_mass)

    @property
    def frequency_ratio(self) -> float:
        """omega_n / p [1]."""
        return self.omega_n / self.spin_rate

    @property
    def damping_ratio(self) -> float:
        """lambda = c / (2 sqrt(K m)) [1] (the paper's c(Km)^(1/2)/2 is a misprint)."""
        return self.slider_damping / (2.0 * math.sqrt(self.slider_stiffness * self.slider_mass))

    @property
    def nutation_frequency(self) -> float:
        """Omega = p (sigma - 1), body-frame nutation frequency of the rigid body [rad/s];
        negative for a minor-axis spinner (the nutation turns the other way in the body),
        0 at sigma = 1."""
        return self.spin_rate * (self.inertia_ratio - 1.0)

    # -- checks tied to a use ------------------------------------------------------

    def require_major_axis(self) -> None:
        """Raise ParameterError unless x is the major axis (Ix > Iy and Ix > Iz).

        A use that needs a decaying nutation (the free satellite's damping time)
        checks it; both models themselves accept a minor-axis spinner, whose
        nutation an energy sink makes grow (the stack before separation).
        """
        if self.inertia_spin <= max(self.inertia_transverse, self.iz):
            raise ParameterError(
                f"inertia_ratio sigma = Ix/Iy = {self.inertia_ratio!r} (Ix = "
                f"{self.inertia_spin!r}, Iy = {self.inertia_transverse!r}, Iz = {self.iz!r} "
                "kg m^2): a decaying nutation needs a major-axis spinner, sigma > 1"
            )

    def check_for_model(self, model: str) -> Model:
        """Check these parameters suit ``model``; return the model name.

        ``'paper'`` requires Iz = Iy (the published equations assume a symmetric
        body); its equations hold for any sigma = Ix/Iy, only the paper's
        nomenclature assumes sigma > 1. ``'coupled'`` takes any valid parameters.
        """
        checked = check_model(model)
        if (
            checked == "paper"
            and self.inertia_transverse_z is not None
            and not math.isclose(self.inertia_transverse_z, self.inertia_transverse, rel_tol=1e-12)
        ):
            raise ParameterError(
                f"inertia_transverse_z = {self.inertia_transverse_z!r} kg m^2 differs "
                f"from inertia_transverse = {self.inertia_transverse!r}: the paper's "
                "model assumes Iz = Iy; use model 'coupled' for an asymmetric body"
            )
        return checked

    # -- construction from and to other forms --------------------------------------

    @classmethod
    def from_groups(
        cls,
        *,
        spin_rate: float,
        inertia_ratio: float,
        mass_ratio: float,
        frequency_ratio: float,
        damping_ratio: float,
        inertia_transverse: float = 1.0,
        slider_offset: float = 0.1,
        slider_travel: float = DEFAULT_SLIDER_TRAVEL,
        mount: Mount = "pivot",
        body_mass: float | None = None,
    ) -> DamperParameters:
        """Build SI parameters from the paper's groups and a chosen scale.

        Args:
            spin_rate: p [rad/s].
            inertia_ratio: sigma = Ix / Iy [1].
            mass_ratio: mu = m a^2 / Iy [1], with the slider's own mass m.
            frequency_ratio: omega_n / p [1].
            damping_ratio: lambda = c / (2 sqrt(K m)) [1].
            inertia_transverse: Iy [kg m^2], the scale (the groups fix the rest).
            slider_offset: a [m].
            slider_travel: L [m].
            mount: ``'pivot'`` or ``'free'``.
            body_mass: M [kg], needed for ``'free'``.
        """
        values = {
            "spin_rate": spin_rate,
            "inertia_ratio": inertia_ratio,
            "mass_ratio": mass_ratio,
            "frequency_ratio": frequency_ratio,
            "inertia_transverse": inertia_transverse,
            "slider_offset": slider_offset,
        }
        checked = {name: _positive(name, value) for name, value in values.items()}
        lam = _number("damping_ratio", damping_ratio)
        if lam < 0.0:
            raise ParameterError(f"damping_ratio must be zero or positive, got {lam!r}")
        iy = checked["inertia_transverse"]
        a = checked["slider_offset"]
        p = checked["spin_rate"]
        m = checked["mass_ratio"] * iy / a**2
        omega_n = checked["frequency_ratio"] * p
        k = m * omega_n**2
        return cls(
            inertia_spin=checked["inertia_ratio"] * iy,
            inertia_transverse=iy,
            slider_mass=m,
            slider_offset=a,
            slider_stiffness=k,
            slider_damping=2.0 * lam * math.sqrt(k * m),
            spin_rate=p,
            slider_travel=slider_travel,
            mount=mount,
            body_mass=body_mass,
        )

    def to_groups(self) -> dict[str, float]:
        """The paper's groups: spin_rate [rad/s], inertia_ratio, mass_ratio,
        frequency_ratio, damping_ratio [1], plus omega_n and nutation_frequency [rad/s]."""
        return {
            "spin_rate": self.spin_rate,
            "inertia_ratio": self.inertia_ratio,
            "mass_ratio": self.mass_ratio,
            "frequency_ratio": self.frequency_ratio,
            "damping_ratio": self.damping_ratio,
            "omega_n": self.omega_n,
            "nutation_frequency": self.nutation_frequency,
        }

    def replace(self, **changes: Any) -> DamperParameters:
        """A copy with ``changes`` applied, validated again."""
        unknown = set(changes) - {f.name for f in dataclasses.fields(self)}
        if unknown:
            raise ParameterError(f"unknown parameter(s): {', '.join(sorted(unknown))}")
        return dataclasses.replace(self, **changes)

    def to_dict(self) -> dict[str, float | str]:
        """The parameters under their ROS parameter names; ``None`` values are left out."""
        out: dict[str, float | str] = {}
        for field, ros in _ROS_NAMES.items():
            value = getattr(self, field)
            if value is not None:
                out[ros] = value
        return out

    def to_fields(self) -> dict[str, float | str | None]:
        """The parameters under their field (and nutation_msgs) names."""
        return {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}

    def to_message_fields(self) -> dict[str, float | int]:
        """The fields of nutation_msgs/DamperParameters, which cannot carry None:
        Iz is written out (equal to Iy for a symmetric body), M is 0 on a pivot,
        the mount is its MOUNT_* id, and the paper's groups are included."""
        fields: dict[str, float | int] = {
            f.name: float(getattr(self, f.name))
            for f in dataclasses.fields(self)
            if f.name not in ("mount", "inertia_transverse_z", "body_mass")
        }
        fields["inertia_transverse_z"] = float(self.iz)
        fields["body_mass"] = float(self.body_mass or 0.0)
        fields["mount"] = MOUNT_IDS[self.mount]
        for group in ("inertia_ratio", "mass_ratio", "frequency_ratio", "damping_ratio"):
            fields[group] = float(getattr(self, group))
        return fields

    @classmethod
    def from_message_fields(cls, fields: Mapping[str, Any]) -> DamperParameters:
        """The inverse of :meth:`to_message_fields` (derived groups are ignored):
        Iz equal to 0 or to Iy is the symmetric body, M is used with MOUNT_FREE only.
        Raises ParameterError for an unknown mount id or invalid values."""
        mount_id = int(fields["mount"])
        mount = MOUNT_NAMES.get(mount_id)
        if mount is None:
            raise ParameterError(f"mount must be 0 (pivot) or 1 (free), got {mount_id}")
        iy = float(fields["inertia_transverse"])
        iz = float(fields["inertia_transverse_z"])
        return cls(
            inertia_spin=float(fields["inertia_spin"]),
            inertia_transverse=iy,
            inertia_transverse_z=None if iz in (0.0, iy) else iz,
            slider_mass=float(fields["slider_mass"]),
            slider_offset=float(fields["slider_offset"]),
            slider_stiffness=float(fields["slider_stiffness"]),
            slider_damping=float(fields["slider_damping"]),
            slider_travel=float(fields["slider_travel"]),
            body_mass=float(fields["body_mass"]) if mount == "free" else None,
            spin_rate=float(fields["spin_rate"]),
            mount=mount,
        )

    @classmethod
    def from_dict(cls, mapping: Mapping[str, object]) -> DamperParameters:
        """Build from ROS parameter names (``inertia.spin``...) or field names.

        Unknown keys raise ParameterError. ``inertia.transverse_z`` and
        ``body.mass`` equal to 0 mean "not given", as in the ROS message, which
        cannot carry None.
        """
        kwargs: dict[str, Any] = {}
        for key, value in mapping.items():
            field = _FIELD_BY_ROS_NAME.get(key, key if key in _ROS_NAMES else None)
            if field is None:
                raise ParameterError(
                    f"unknown damper parameter {key!r}; expected one of "
                    f"{', '.join(sorted(_FIELD_BY_ROS_NAME))}"
                )
            if field in kwargs:
                raise ParameterError(f"parameter {key!r} given twice")
            kwargs[field] = unset_if_zero(field, value)
        missing = [
            _ROS_NAMES[f.name]
            for f in dataclasses.fields(cls)
            if f.default is dataclasses.MISSING and f.name not in kwargs
        ]
        if missing:
            raise ParameterError(f"missing damper parameter(s): {', '.join(missing)}")
        return cls(**kwargs)

    def describe(self) -> str:
        """One line per parameter with units, for logs and the CLI."""
        lines = []
        for field in _ROS_NAMES:
            value = getattr(self, field)
            unit = _UNITS.get(field, "")
            lines.append(f"{field:22s} {value!s:>14s} {unit}".rstrip())
        return "\n".join(lines)


def ros_parameter_names() -> tuple[str, ...]:
    """The ROS parameter names :meth:`DamperParameters.from_dict` understands."""
    return tuple(_ROS_NAMES.values())
