"""The campaign file (CAMPAIGN.yaml): parsing, validation and the per-run draws.

Keys (units in brackets; every other key is an error naming it):

``base`` (optional)
    path of a ROS 2 parameter file (the nodes' YAML), relative to the campaign
    file; its physics and ``initial.*`` values are the nominal point.
``parameters`` (optional)
    inline parameters under the nodes' names, nested or dotted
    (``slider: {damping: 5.0}`` or ``slider.damping: 5.0``), overriding ``base``.
``model``, ``mount``
    ``paper`` | ``coupled`` and ``pivot`` | ``free``; override ``base``.
``runs`` [1], ``seed`` [1]
    number of runs (>= 1) and the campaign's seed (integer >= 0).
``duration`` [s]
    simulated time of every run (> 0, <= 3600).
``output_rate`` [Hz] (default 50)
    rate at which each run is sampled for the fit and the metrics.
``impulse`` (optional)
    ``{time [s], x, y, z [N m s]}``: an angular impulse in body axes, as the
    paper's spin-table test; the free decay is fitted from it. Without it the
    decay starts at t = 0 from the ``initial.*`` rates.
``integrator`` (optional)
    ``{rtol [1], restitution [1]}`` of the simulator (defaults 1e-7 and 0.5).
``batch_size`` [runs] (optional)
    runs per Dask task; default chosen from the number of runs and workers.
``dispersions``
    map from a parameter name to a distribution. Names: the physical parameters
    as the nodes spell them (``spin_rate`` [rad/s], ``inertia.spin``,
    ``inertia.transverse``, ``inertia.transverse_z`` [kg m^2], ``slider.mass``
    [kg], ``slider.offset`` [m], ``slider.stiffness`` [N/m], ``slider.damping``
    [N s/m], ``slider.travel`` [m], ``body.mass`` [kg], ``mount``), the initial
    state (``initial.q``, ``initial.r`` [rad/s], ``initial.y`` [m],
    ``initial.y_dot`` [m/s]) and the impulse (``impulse.time`` [s],
    ``impulse.x``, ``impulse.y``, ``impulse.z`` [N m s]). Values are in the
    parameter's unit. Distributions:

    * ``{dist: normal, std: S}`` or ``{dist: normal, rel_std: R}`` (S in the
      parameter's unit, R [1] a fraction of the mean); ``mean`` defaults to the
      nominal value;
    * ``{dist: uniform, low: A, high: B}``;
    * ``{dist: truncnormal, std|rel_std, low, high[, mean]}``: the normal
      restricted to [low, high];
    * ``{dist: choice, values: [...][, weights: [...]]}``: one of the values, with
      the given relative weights (default equal).
``requirements``
    at least one of ``t_hat_max`` [s] (measured damping time to 10 %),
    ``nutation_angle_max: {value [rad], at [s]}`` (nutation angle at time ``at``),
    ``travel_margin`` [m] (y_max <= slider.travel - margin and no end-stop
    contact), ``no_pinning`` (true: the slider never rests pinned on a stop).

Reproducibility: parameter ``name`` of run ``i`` is drawn from
``numpy.random.SeedSequence(seed, spawn_key=(i, crc32(name)))``, a child of run
i's sequence ``SeedSequence(seed, spawn_key=(i,))`` keyed by the name: O(1) per
run, independent of workers, order and retries, and adding a dispersion on one
parameter leaves the draws of the others unchanged.
"""

from __future__ import annotations

import dataclasses
import difflib
import hashlib
import json
import math
import zlib
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from nutation_sim.campaign.errors import CampaignError
from nutation_sim.config.paramfile import INITIAL_KEYS, PHYSICS_KEYS, parameters_from_mapping
from nutation_sim.core.integrator import InitialState
from nutation_sim.core.params import MODELS, MOUNTS, DamperParameters, Model
from nutation_sim.errors import NutationSimError, ParameterError

__all__ = [
    "DISPERSIBLE",
    "CampaignSpec",
    "Dispersion",
    "Draw",
    "Requirements",
    "draw_run",
    "load_campaign",
    "parse_campaign",
]

IMPULSE_KEYS: tuple[str, ...] = ("impulse.time", "impulse.x", "impulse.y", "impulse.z")
#: Parameters a dispersion may name, with their units.
DISPERSIBLE: dict[str, str] = {
    "spin_rate": "rad/s",
    "inertia.spin": "kg m^2",
    "inertia.transverse": "kg m^2",
    "inertia.transverse_z": "kg m^2",
    "slider.mass": "kg",
    "slider.offset": "m",
    "slider.stiffness": "N/m",
    "slider.damping": "N s/m",
    "slider.travel": "m",
    "body.mass": "kg",
    "mount": "",
    "initial.q": "rad/s",
    "initial.r": "rad/s",
    "initial.y": "m",
    "initial.y_dot": "m/s",
    "impulse.time": "s",
    "impulse.x": "N m s",
    "impulse.y": "N m s",
    "impulse.z": "N m s",
}
TOP_KEYS = (
    "base",
    "parameters",
    "model",
    "mount",
    "runs",
    "seed",
    "duration",
    "output_rate",
    "impulse",
    "integrator",
    "batch_size",
    "dispersions",
    "requirements",
)
DIST_KEYS: dict[str, tuple[str, ...]] = {
    "normal": ("dist", "mean", "std", "rel_std"),
    "uniform": ("dist", "low", "high"),
    "truncnormal": ("dist", "mean", "std", "rel_std", "low", "high"),
    "choice": ("dist", "values", "weights"),
}
REQUIREMENT_KEYS = ("t_hat_max", "nutation_angle_max", "travel_margin", "no_pinning")
MAX_RUNS = 10_000_000
MAX_DURATION = 3600.0  # [s]
MAX_SAMPLES = 1_000_000  # per run
DEFAULT_OUTPUT_RATE = 50.0  # [Hz], see docs of CampaignSpec
DEFAULT_RTOL = 1e-7
DEFAULT_RESTITUTION = 0.5

Value = float | str


def _unknown(where: str, key: object, known: tuple[str, ...]) -> CampaignError:
    close = difflib.get_close_matches(str(key), known, n=1, cutoff=0.6)
    hint = f"; did you mean {close[0]!r}?" if close else f"; expected one of {', '.join(known)}"
    return CampaignError(f"{where}: unknown key {key!r}{hint}")


def _number(key: str, value: object, *, low: float | None = None, strict: bool = False) -> float:
    """A finite float (> low when strict, >= low otherwise), or an error naming ``key``."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise CampaignError(f"{key} must be a number, got {value!r}")
    number = float(value)
    if not math.isfinite(number):
        raise CampaignError(f"{key} must be finite, got {value!r}")
    if low is not None and (number <= low if strict else number < low):
        raise CampaignError(f"{key} must be {'>' if strict else '>='} {low:g}, got {number!r}")
    return number


def _integer(key: str, value: object, low: int, high: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int):
        raise CampaignError(f"{key} must be an integer, got {value!r}")
    if not low <= value <= high:
        raise CampaignError(f"{key} must be in [{low}, {high}], got {value}")
    return int(value)


def _mapping(key: str, value: object) -> Mapping[str, Any]:
    if not isinstance(value, Mapping):
        raise CampaignError(f"{key} must be a mapping, got {value!r}")
    for sub in value:
        if not isinstance(sub, str):
            raise CampaignError(f"{key}: key {sub!r} is not a string")
    return value


def _flatten(prefix: str, value: Any, out: dict[str, Any]) -> None:
    if isinstance(value, Mapping):
        for key, sub in value.items():
            _flatten(f"{prefix}.{key}" if prefix else str(key), sub, out)
    else:
        out[prefix] = value


@dataclass(frozen=True)
class Dispersion:
    """One dispersed parameter: its name, distribution and the distribution's values
    (in the parameter's unit; ``rel_std`` already turned into ``std``)."""

    name: str
    dist: str
    mean: float = 0.0
    std: float = 0.0
    low: float = -math.inf
    high: float = math.inf
    values: tuple[Value, ...] = ()
    weights: tuple[float, ...] = ()

    def draw(self, rng: np.random.Generator) -> Value:
        """One value from ``rng`` (a fixed number of draws per distribution)."""
        if self.dist == "normal":
            return self.mean + self.std * float(rng.standard_normal())
        if self.dist == "uniform":
            return self.low + (self.high - self.low) * float(rng.random())
        if self.dist == "truncnormal":
            from scipy.stats import truncnorm

            a = (self.low - self.mean) / self.std
            b = (self.high - self.mean) / self.std
            x = float(truncnorm.ppf(float(rng.random()), a, b, loc=self.mean, scale=self.std))
            return min(max(x, self.low), self.high)
        index = int(rng.choice(len(self.values), p=np.asarray(self.weights)))
        return self.values[index]

    def describe(self) -> str:
        """Short text for the report, e.g. ``normal(0.48, 0.0096)``."""
        if self.dist == "normal":
            return f"normal(mean {self.mean:.6g}, std {self.std:.4g})"
        if self.dist == "uniform":
            return f"uniform({self.low:.6g}, {self.high:.6g})"
        if self.dist == "truncnormal":
            return (
                f"truncnormal(mean {self.mean:.6g}, std {self.std:.4g}, "
                f"[{self.low:.6g}, {self.high:.6g}])"
            )
        return f"choice({', '.join(str(v) for v in self.values)})"


@dataclass(frozen=True)
class Requirements:
    """Pass/fail criteria of a run; None means not required.

    Attributes:
        t_hat_max: measured damping time to 10 % at most this [s].
        nutation_angle_max: nutation angle at ``nutation_angle_time`` at most this [rad].
        nutation_angle_time: when the nutation angle is checked [s].
        travel_margin: y_max <= slider.travel - margin and no end-stop contact [m].
        no_pinning: the slider never rests pinned on a stop.
    """

    t_hat_max: float | None = None
    nutation_angle_max: float | None = None
    nutation_angle_time: float | None = None
    travel_margin: float | None = None
    no_pinning: bool = False

    def names(self) -> list[str]:
        """The requirements that are set, as ``pass_<name>`` column suffixes."""
        out = []
        if self.t_hat_max is not None:
            out.append("t_hat")
        if self.nutation_angle_max is not None:
            out.append("nutation_angle")
        if self.travel_margin is not None:
            out.append("travel")
        if self.no_pinning:
            out.append("pinning")
        return out


@dataclass(frozen=True)
class CampaignSpec:
    """A validated campaign: everything a worker needs, with no file references.

    Attributes:
        base: the nominal parameters, flat under the nodes' names (base file, then
            ``parameters``, ``model``, ``mount``), already checked to be valid.
        model: 'paper' or 'coupled' (the nominal; ``base`` holds it too).
        runs, seed: see the module docstring.
        duration [s]; output_rate [Hz]: sampling of each run. 50 Hz is 8 samples
            per period of the spin table's fastest motion in body axes (the slider
            mode near omega_n = 21 rad/s, 3.3 Hz) and about 80 per nutation period:
            the fit's poles need a few samples per period, and y_max is sampled
            within 1 - cos(Omega / (2 rate)) < 0.1 % of its peak. Measured on the
            spin table: t_hat agrees to 1e-6 relative between 25, 50 and 100 Hz
            and rtol 1e-6 to 1e-9; a run takes about half the time of 100 Hz.
        rtol: default 1e-7 (same measurement: rtol 1e-7 changes t_hat by < 1e-6
            relative against 1e-9 at 60 % of the cost).
        impulse: (time [s], (x, y, z) [N m s]) or None.
        rtol [1], restitution [1]: simulator options.
        batch_size: runs per task, or None for automatic.
        dispersions: sorted by name.
        requirements: the pass/fail criteria.
        source: the campaign file (for the report).
    """

    base: dict[str, Any]
    model: Model
    runs: int
    seed: int
    duration: float
    output_rate: float = DEFAULT_OUTPUT_RATE
    impulse: tuple[float, tuple[float, float, float]] | None = None
    rtol: float = DEFAULT_RTOL
    restitution: float = DEFAULT_RESTITUTION
    batch_size: int | None = None
    dispersions: tuple[Dispersion, ...] = ()
    requirements: Requirements = field(default_factory=Requirements)
    source: str = ""

    def identity(self) -> dict[str, Any]:
        """What determines the rows: everything except runs, batch size and source."""
        out = dataclasses.asdict(self)
        for key in ("runs", "batch_size", "source"):
            out.pop(key)
        return out

    def fingerprint(self) -> str:
        """SHA-256 of :meth:`identity` as canonical JSON."""
        text = json.dumps(self.identity(), sort_keys=True, default=str)
        return hashlib.sha256(text.encode()).hexdigest()

    @property
    def dispersed(self) -> tuple[str, ...]:
        """Names of the dispersed parameters, sorted."""
        return tuple(d.name for d in self.dispersions)

    @property
    def nominal_travel(self) -> float:
        """slider.travel of the nominal point [m]."""
        return float(self.base["slider.travel"])


# ---------------------------------------------------------------------------------
# Parsing


def _nominal(name: str, base: Mapping[str, Any], impulse: Mapping[str, float]) -> Value | None:
    if name.startswith("impulse."):
        return impulse.get(name.split(".", 1)[1], 0.0)
    if name.startswith("initial."):
        return float(base.get(name, 0.0))
    if name == "inertia.transverse_z" and not base.get(name):
        return float(base["inertia.transverse"])
    value = base.get(name)
    if name == "body.mass" and not value:
        return None
    return value


def _spread(key: str, body: Mapping[str, Any], mean: float) -> float:
    has_std, has_rel = "std" in body, "rel_std" in body
    if has_std == has_rel:
        raise CampaignError(f"{key}: give exactly one of std [parameter's unit] or rel_std [1]")
    if has_std:
        return _number(f"{key}.std", body["std"], low=0.0, strict=True)
    rel = _number(f"{key}.rel_std", body["rel_std"], low=0.0, strict=True)
    if mean == 0.0:
        raise CampaignError(f"{key}.rel_std: the mean is 0, so a relative std means nothing")
    return rel * abs(mean)


def _parse_choice(key: str, name: str, body: Mapping[str, Any]) -> Dispersion:
    values = body.get("values")
    if not isinstance(values, list) or not values:
        raise CampaignError(f"{key}.values must be a non-empty list")
    parsed: list[Value] = []
    for j, v in enumerate(values):
        if name == "mount":
            if v not in MOUNTS:
                raise CampaignError(f"{key}.values[{j}] must be one of {MOUNTS}, got {v!r}")
            parsed.append(str(v))
        else:
            parsed.append(_number(f"{key}.values[{j}]", v))
    weights = body.get("weights", [1.0] * len(parsed))
    if not isinstance(weights, list) or len(weights) != len(parsed):
        raise CampaignError(f"{key}.weights must be a list as long as values ({len(parsed)})")
    w = [_number(f"{key}.weights[{j}]", x, low=0.0) for j, x in enumerate(weights)]
    total = sum(w)
    if total <= 0.0:
        raise CampaignError(f"{key}.weights must not all be 0")
    return Dispersion(
        name=name, dist="choice", values=tuple(parsed), weights=tuple(x / total for x in w)
    )


def _parse_dispersion(
    name: str, body: object, base: Mapping[str, Any], impulse: Mapping[str, float]
) -> Dispersion:
    key = f"dispersions.{name}"
    if name not in DISPERSIBLE:
        raise _unknown("dispersions", name, tuple(DISPERSIBLE))
    spec = _mapping(key, body)
    dist = spec.get("dist")
    if dist not in DIST_KEYS:
        raise CampaignError(f"{key}.dist must be one of {', '.join(DIST_KEYS)}, got {dist!r}")
    for sub in spec:
        if sub not in DIST_KEYS[dist]:
            raise _unknown(f"{key} ({dist})", sub, DIST_KEYS[dist])
    if dist == "choice":
        return _parse_choice(key, name, spec)
    if name == "mount":
        raise CampaignError(f"{key}: mount takes only dist: choice")
    if dist == "uniform":
        if "low" not in spec or "high" not in spec:
            raise CampaignError(f"{key}: uniform needs low and high")
        low, high = _number(f"{key}.low", spec["low"]), _number(f"{key}.high", spec["high"])
        if not low < high:
            raise CampaignError(f"{key}: low ({low!r}) must be below high ({high!r})")
        return Dispersion(name=name, dist="uniform", low=low, high=high)
    nominal = _nominal(name, base, impulse)
    if "mean" in spec:
        mean = _number(f"{key}.mean", spec["mean"])
    elif isinstance(nominal, (int, float)) and not isinstance(nominal, bool):
        mean = float(nominal)
    else:
        raise CampaignError(f"{key}: {name} has no nominal value; give mean")
    std = _spread(key, spec, mean)
    if dist == "normal":
        return Dispersion(name=name, dist="normal", mean=mean, std=std)
    if "low" not in spec or "high" not in spec:
        raise CampaignError(f"{key}: truncnormal needs low and high")
    low, high = _number(f"{key}.low", spec["low"]), _number(f"{key}.high", spec["high"])
    if not low < high:
        raise CampaignError(f"{key}: low ({low!r}) must be below high ({high!r})")
    if not low <= mean <= high:
        raise CampaignError(f"{key}: the mean {mean!r} is outside [low, high]")
    return Dispersion(name=name, dist="truncnormal", mean=mean, std=std, low=low, high=high)


def _parse_requirements(body: object, duration: float, travel: float) -> Requirements:
    spec = _mapping("requirements", body)
    for key in spec:
        if key not in REQUIREMENT_KEYS:
            raise _unknown("requirements", key, REQUIREMENT_KEYS)
    if not spec:
        raise CampaignError(f"requirements: give at least one of {', '.join(REQUIREMENT_KEYS)}")
    t_hat_max = angle = angle_time = margin = None
    if "t_hat_max" in spec:
        t_hat_max = _number("requirements.t_hat_max", spec["t_hat_max"], low=0.0, strict=True)
    if "nutation_angle_max" in spec:
        nut = _mapping("requirements.nutation_angle_max", spec["nutation_angle_max"])
        for key in nut:
            if key not in ("value", "at"):
                raise _unknown("requirements.nutation_angle_max", key, ("value", "at"))
        if "value" not in nut or "at" not in nut:
            raise CampaignError("requirements.nutation_angle_max needs value [rad] and at [s]")
        angle = _number("requirements.nutation_angle_max.value", nut["value"], low=0.0, strict=True)
        if angle >= math.pi:
            raise CampaignError("requirements.nutation_angle_max.value must be below pi rad")
        angle_time = _number("requirements.nutation_angle_max.at", nut["at"], low=0.0)
        if angle_time > duration:
            raise CampaignError(
                f"requirements.nutation_angle_max.at = {angle_time!r} s is after the end of "
                f"the run (duration {duration!r} s)"
            )
    if "travel_margin" in spec:
        margin = _number("requirements.travel_margin", spec["travel_margin"], low=0.0)
        if margin >= travel:
            raise CampaignError(
                f"requirements.travel_margin = {margin!r} m leaves no travel "
                f"(slider.travel = {travel!r} m)"
            )
    pinning = spec.get("no_pinning", False)
    if not isinstance(pinning, bool):
        raise CampaignError(f"requirements.no_pinning must be true or false, got {pinning!r}")
    return Requirements(t_hat_max, angle, angle_time, margin, pinning)


def _parse_impulse(body: object, duration: float) -> dict[str, float]:
    spec = _mapping("impulse", body)
    for key in spec:
        if key not in ("time", "x", "y", "z"):
            raise _unknown("impulse", key, ("time", "x", "y", "z"))
    out = {k: _number(f"impulse.{k}", spec.get(k, 0.0)) for k in ("time", "x", "y", "z")}
    if not 0.0 <= out["time"] < duration:
        raise CampaignError(f"impulse.time = {out['time']!r} s must be in [0, duration)")
    return out


def _base_mapping(doc: Mapping[str, Any], directory: Path) -> dict[str, Any]:
    from nutation_sim.config.paramfile import load_parameter_file

    mapping: dict[str, Any] = {}
    if "base" in doc:
        base = doc["base"]
        if not isinstance(base, str) or not base:
            raise CampaignError(f"base must be a file path, got {base!r}")
        path = Path(base) if Path(base).is_absolute() else directory / base
        try:
            mapping.update(load_parameter_file(path, "dynamics"))
        except NutationSimError as exc:
            raise CampaignError(f"base: {exc}") from None
    if "parameters" in doc:
        inline: dict[str, Any] = {}
        _flatten("", _mapping("parameters", doc["parameters"]), inline)
        mapping.update(inline)
    for key in ("model", "mount"):
        if key in doc:
            mapping[key] = doc[key]
    if "model" in mapping and mapping["model"] not in MODELS:
        raise CampaignError(f"model must be one of {', '.join(MODELS)}, got {mapping['model']!r}")
    if "mount" in mapping and mapping["mount"] not in MOUNTS:
        raise CampaignError(f"mount must be one of {', '.join(MOUNTS)}, got {mapping['mount']!r}")
    known = (*PHYSICS_KEYS, *INITIAL_KEYS)
    physics = {k: v for k, v in mapping.items() if k in known}
    try:
        params, _, _ = parameters_from_mapping(mapping)
    except NutationSimError as exc:
        where = "base/parameters" if "base" in doc else "parameters"
        raise CampaignError(f"{where}: {exc}") from None
    physics.setdefault("model", "paper")
    physics["slider.travel"] = params.slider_travel
    return physics


def parse_campaign(doc: object, directory: Path | str = ".", source: str = "") -> CampaignSpec:
    """Validate a campaign document (the parsed YAML); relative paths from ``directory``.

    Raises:
        CampaignError: naming the key at fault.
    """
    top = _mapping("campaign", doc)
    for key in top:
        if key not in TOP_KEYS:
            raise _unknown("campaign", key, TOP_KEYS)
    for key in ("runs", "seed", "duration", "dispersions", "requirements"):
        if key not in top:
            raise CampaignError(f"campaign: missing key {key!r}")
    base = _base_mapping(top, Path(directory))
    runs = _integer("runs", top["runs"], 1, MAX_RUNS)
    seed = _integer("seed", top["seed"], 0, 2**63 - 1)
    duration = _number("duration", top["duration"], low=0.0, strict=True)
    if duration > MAX_DURATION:
        raise CampaignError(f"duration must be at most {MAX_DURATION:g} s, got {duration!r}")
    rate = _number("output_rate", top.get("output_rate", DEFAULT_OUTPUT_RATE), low=0, strict=True)
    if duration * rate > MAX_SAMPLES:
        raise CampaignError(
            f"duration x output_rate = {duration * rate:.0f} samples per run; at most "
            f"{MAX_SAMPLES}: lower output_rate"
        )
    impulse_map = _parse_impulse(top["impulse"], duration) if "impulse" in top else {}
    integ = _mapping("integrator", top.get("integrator", {}))
    for key in integ:
        if key not in ("rtol", "restitution"):
            raise _unknown("integrator", key, ("rtol", "restitution"))
    rtol = _number("integrator.rtol", integ.get("rtol", DEFAULT_RTOL), low=1e-13, strict=True)
    if rtol > 1e-3:
        raise CampaignError(f"integrator.rtol must be at most 1e-3, got {rtol!r}")
    restitution = _number("integrator.restitution", integ.get("restitution", 0.5), low=0.0)
    if restitution > 1.0:
        raise CampaignError(f"integrator.restitution must be in [0, 1], got {restitution!r}")
    batch = top.get("batch_size")
    batch_size = None if batch in (None, "auto") else _integer("batch_size", batch, 1, 100_000)
    disp = _mapping("dispersions", top["dispersions"])
    dispersions = tuple(
        _parse_dispersion(name, disp[name], base, impulse_map) for name in sorted(disp)
    )
    impulse = None
    if impulse_map or any(d.name.startswith("impulse.") for d in dispersions):
        im = impulse_map or {"time": 0.0, "x": 0.0, "y": 0.0, "z": 0.0}
        impulse = (im["time"], (im["x"], im["y"], im["z"]))
    requirements = _parse_requirements(top["requirements"], duration, float(base["slider.travel"]))
    return CampaignSpec(
        base=base,
        model=base["model"],
        runs=runs,
        seed=seed,
        duration=duration,
        output_rate=rate,
        impulse=impulse,
        rtol=rtol,
        restitution=restitution,
        batch_size=batch_size,
        dispersions=dispersions,
        requirements=requirements,
        source=source,
    )


def load_campaign(path: str | Path) -> CampaignSpec:
    """Read and validate CAMPAIGN.yaml; errors name the file and the key."""
    file = Path(path)
    try:
        text = file.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise CampaignError(f"{file}: campaign file not found") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise CampaignError(f"{file}: cannot read the campaign file ({exc})") from None
    try:
        doc = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise CampaignError(f"{file}: not valid YAML ({' '.join(str(exc).split())})") from None
    try:
        return parse_campaign(doc, file.parent, str(file))
    except CampaignError as exc:
        raise CampaignError(f"{file}: {exc}") from None


# ---------------------------------------------------------------------------------
# Draws


@dataclass(frozen=True)
class Draw:
    """Run ``index``'s drawn values and what they make: the parameters, or the reason
    they are impossible (``rejected``)."""

    index: int
    values: dict[str, Value]
    params: DamperParameters | None = None
    model: Model = "paper"
    initial: InitialState | None = None
    impulse: tuple[float, tuple[float, float, float]] | None = None
    rejected: str | None = None


def draw_values(spec: CampaignSpec, index: int) -> dict[str, Value]:
    """The dispersed values of run ``index`` (see the module docstring for the seeds)."""
    out: dict[str, Value] = {}
    for d in spec.dispersions:
        seq = np.random.SeedSequence(spec.seed, spawn_key=(index, zlib.crc32(d.name.encode())))
        out[d.name] = d.draw(np.random.Generator(np.random.PCG64(seq)))
    return out


def draw_run(spec: CampaignSpec, index: int) -> Draw:
    """Draw run ``index`` and build its parameters; an impossible draw (e.g.
    Ix > Iy + Iz, a negative mass, the slider outside its stops) is returned with
    ``rejected`` set to the reason, never redrawn."""
    values = draw_values(spec, index)
    mapping = dict(spec.base)
    impulse = spec.impulse
    for name, value in values.items():
        if name.startswith("impulse.") and impulse is not None:
            t, (x, y, z) = impulse
            parts = {"time": t, "x": x, "y": y, "z": z}
            parts[name.split(".", 1)[1]] = float(value)
            impulse = (parts["time"], (parts["x"], parts["y"], parts["z"]))
        else:
            mapping[name] = value
    try:
        params, model, initial = parameters_from_mapping(mapping)
        if abs(initial.y) > params.slider_travel:
            raise ParameterError(
                f"initial.y = {initial.y!r} m is outside the end stops +-{params.slider_travel!r} m"
            )
        if impulse is not None and not 0.0 <= impulse[0] < spec.duration:
            raise ParameterError(f"impulse.time = {impulse[0]!r} s is outside [0, duration)")
    except ParameterError as exc:
        return Draw(index=index, values=values, impulse=impulse, rejected=str(exc))
    return Draw(
        index=index, values=values, params=params, model=model, initial=initial, impulse=impulse
    )
