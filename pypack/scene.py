"""Typed scene configuration: frozen dataclasses, TOML loading, validation.

A scene holds everything that defines a pack, in SI units. Every key is optional except
``domain.dimension``, ``domain.length`` and ``domain.height``; the defaults are the
paper's common data (SPEC section 5). Unknown keys, wrong types and out-of-range values
raise :class:`~pypack.errors.ParameterError` naming the dotted key and the allowed range.
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import tomli_w

from .errors import ParameterError

INF = math.inf


def _spec(default: Any, lo: float = -INF, hi: float = INF, *, lo_open: bool = False,
          hi_open: bool = False, choices: tuple[Any, ...] | None = None, units: str = "",
          kind: type | tuple[type, ...] = float) -> Any:
    """A dataclass field with its allowed range, choices, type and units as metadata."""
    meta = {"lo": lo, "hi": hi, "lo_open": lo_open, "hi_open": hi_open,
            "choices": choices, "units": units, "kind": kind}
    return field(default=default, metadata=meta)


def _range_text(meta: dict[str, Any]) -> str:
    if meta["choices"] is not None:
        return "one of " + ", ".join(repr(c) for c in meta["choices"])
    lo, hi = meta["lo"], meta["hi"]
    left = "(" if meta["lo_open"] or lo == -INF else "["
    right = ")" if meta["hi_open"] or hi == INF else "]"
    text = f"{left}{lo:g}, {hi:g}{right}"
    return text + (f" {meta['units']}" if meta["units"] else "")


def _check_value(key: str, value: Any, meta: dict[str, Any]) -> Any:
    """Coerce and check one value; return it or raise ParameterError."""
    kind = meta["kind"]
    kinds = kind if isinstance(kind, tuple) else (kind,)
    if value is None and type(None) in kinds:
        return None
    if isinstance(value, str) and str in kinds:
        if meta["choices"] is not None and value not in meta["choices"]:
            raise ParameterError(f"{key} = {value!r} is not allowed; use {_range_text(meta)}")
        return value
    if isinstance(value, bool):
        if bool in kinds:
            return value
        raise ParameterError(f"{key} must be a number, got the boolean {value!r}")
    if bool in kinds and kinds == (bool,):
        raise ParameterError(f"{key} must be true or false, got {value!r}")
    if int in kinds and float not in kinds:
        if not isinstance(value, int):
            raise ParameterError(f"{key} must be an integer, got {value!r}")
    elif float in kinds:
        if not isinstance(value, int | float):
            allowed = _range_text(meta)
            raise ParameterError(f"{key} must be a number in {allowed}, got {value!r}")
        value = float(value)
    elif str in kinds and not isinstance(value, str):
        raise ParameterError(f"{key} must be a string, got {value!r}")
    if isinstance(value, int | float) and not isinstance(value, bool):
        if meta["choices"] is not None:
            if value not in meta["choices"]:
                raise ParameterError(f"{key} = {value!r} is not allowed; use {_range_text(meta)}")
            return value
        if not math.isfinite(value):
            raise ParameterError(f"{key} = {value!r} must be a finite number; allowed "
                                 f"{_range_text(meta)}")
        lo, hi = meta["lo"], meta["hi"]
        bad = (value < lo or value > hi
               or (meta["lo_open"] and value == lo) or (meta["hi_open"] and value == hi))
        if bad:
            raise ParameterError(f"{key} = {value!r} is out of range; allowed {_range_text(meta)}")
    return value


class _Section:
    """Validation shared by every section: each field checked against its metadata."""

    _name = ""

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            if "kind" not in f.metadata:
                continue
            value = _check_value(f"{self._name}.{f.name}", getattr(self, f.name), f.metadata)
            object.__setattr__(self, f.name, value)
        self._check()

    def _check(self) -> None:
        """Cross-field checks of the section (overridden where needed)."""

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> Any:
        names = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(data) - names)
        if unknown:
            raise ParameterError(
                f"unknown key {cls._name}.{unknown[0]}; allowed keys in [{cls._name}]: "
                + ", ".join(sorted(names)))
        return cls(**data)

    def to_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {}
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            if isinstance(value, _Section):
                out[f.name] = value.to_dict()
            elif value is not None:
                out[f.name] = list(value) if isinstance(value, tuple) else value
        return out


@dataclass(frozen=True)
class Domain(_Section):
    """Bulk domain: a 2D rectangle (length L by height) or a 3D brick (L x B x height).

    Rigid walls at x = 0, x = L (and y = 0, y = B in 3D) and a rigid floor; no lid.
    Gravity points along -y in 2D and -z in 3D.
    """

    _name = "domain"
    dimension: int = _spec(None, choices=(2, 3), kind=int)
    length: float = _spec(None, 0.0, lo_open=True, units="m")          #: L, along x
    height: float = _spec(None, 0.0, lo_open=True, units="m")          #: H_d, desired height
    width: float | None = _spec(None, 0.0, lo_open=True, units="m",
                                kind=(float, type(None)))              #: B, along y (3D)

    def __post_init__(self) -> None:
        for name in ("dimension", "length", "height"):
            if getattr(self, name) is None:
                raise ParameterError(f"domain.{name} is required")
        super().__post_init__()

    def _check(self) -> None:
        if self.dimension == 3 and self.width is None:
            raise ParameterError("domain.width is required in 3D (B, the extent along y, m)")
        if self.dimension == 2 and self.width is not None:
            raise ParameterError("domain.width is for 3D scenes only; remove it in 2D")

    @property
    def lateral(self) -> tuple[float, ...]:
        """Lateral extents (L,) in 2D, (L, B) in 3D, m."""
        return (self.length,) if self.dimension == 2 else (self.length, float(self.width))


@dataclass(frozen=True)
class Particles(_Section):
    """Radius law and particle density."""

    _name = "particles"
    distribution: str = _spec("congruent", choices=("congruent", "gaussian"), kind=str)
    radius: float = _spec(0.01, 0.0, lo_open=True, units="m")      #: congruent radius
    mean: float = _spec(0.01, 0.0, lo_open=True, units="m")        #: gaussian mean r_m
    std: float = _spec(0.001, 0.0, units="m")                      #: gaussian sigma
    min: float = _spec(0.007, 0.0, lo_open=True, units="m")        #: truncation, lower
    max: float = _spec(0.013, 0.0, lo_open=True, units="m")        #: truncation, upper
    density: float = _spec(1000.0, 0.0, lo_open=True, units="kg/m^3")

    def _check(self) -> None:
        if self.distribution == "gaussian":
            if self.min > self.max:
                raise ParameterError(
                    f"particles.min = {self.min:g} m must not exceed particles.max = {self.max:g} m")
            if not self.min <= self.mean <= self.max:
                raise ParameterError(
                    f"particles.mean = {self.mean:g} m must lie in [particles.min, particles.max]"
                    f" = [{self.min:g}, {self.max:g}] m")

    @property
    def r_min(self) -> float:
        """Smallest possible radius, m."""
        return self.radius if self.distribution == "congruent" else self.min

    @property
    def r_max(self) -> float:
        """Largest possible radius, m."""
        return self.radius if self.distribution == "congruent" else self.max


@dataclass(frozen=True)
class Material(_Section):
    """Contact material (SPEC section 2). Wall values default to the particles' own."""

    _name = "material"
    young: float = _spec(1.0e8, 0.0, lo_open=True, units="Pa")
    poisson: float = _spec(0.25, -1.0, 0.5, lo_open=True, hi_open=True)
    damping: float = _spec(0.1, 0.0, 1.0)                          #: xi, damping ratio
    friction: float = _spec(0.2, 0.0)                              #: mu_d
    wall_young: float | None = _spec(None, 0.0, lo_open=True, units="Pa",
                                     kind=(float, type(None)))
    wall_poisson: float | None = _spec(None, -1.0, 0.5, lo_open=True, hi_open=True,
                                       kind=(float, type(None)))
    wall_friction: float | None = _spec(None, 0.0, kind=(float, type(None)))  #: mu_d at walls


@dataclass(frozen=True)
class NearField(_Section):
    """Near-field force of SPEC eq. 5: (alpha1 d^-beta1 - alpha2 d^-beta2) along n_ij."""

    _name = "forces.nearfield"
    alpha1: float = _spec(0.0, units="N m^beta1")
    beta1: float = _spec(0.0, 0.0)
    alpha2: float = _spec(0.0, units="N m^beta2")
    beta2: float = _spec(0.0, 0.0)
    cutoff: float = _spec(0.0, 0.0, units="m")                     #: on the centre distance

    @property
    def active(self) -> bool:
        return self.alpha1 != 0.0 or self.alpha2 != 0.0

    def _check(self) -> None:
        if self.active and self.cutoff <= 0.0:
            raise ParameterError(
                "forces.nearfield.cutoff must be > 0 m when alpha1 or alpha2 is non-zero "
                "(without a cut-off the near-field force is O(N^2))")


@dataclass(frozen=True)
class Forces(_Section):
    """Body and field forces: gravity (the jamming force), drag, near-field."""

    _name = "forces"
    gravity: float = _spec(2.0, 0.0, units="m/s^2")
    drag: float = _spec(0.005, 0.0, units="N s/m")
    fluid_velocity: tuple[float, ...] = field(default=(0.0, 0.0, 0.0))
    nearfield: NearField = field(default_factory=NearField)

    def __post_init__(self) -> None:
        if isinstance(self.nearfield, dict):
            object.__setattr__(self, "nearfield", NearField.from_dict(self.nearfield))
        fv = self.fluid_velocity
        if (not isinstance(fv, list | tuple) or not 2 <= len(fv) <= 3
                or not all(isinstance(c, int | float) and not isinstance(c, bool)
                           and math.isfinite(c) for c in fv)):
            raise ParameterError(
                f"forces.fluid_velocity must be a list of 2 (2D) or 3 (3D) finite numbers, m/s; "
                f"got {fv!r}")
        object.__setattr__(self, "fluid_velocity", tuple(float(c) for c in fv))
        super().__post_init__()


@dataclass(frozen=True)
class Layers(_Section):
    """Layer-by-layer growth (SPEC section 1)."""

    _name = "layers"
    thickness: float = _spec(0.1, 0.0, lo_open=True, units="m")    #: h0
    density: float = _spec(0.4, 0.0, 1.0, lo_open=True, hi_open=True)  #: phi0 of RSA
    stop: str = _spec("surface", choices=("surface", "max"), kind=str)
    max_tries: int = _spec(200_000, 1, kind=int)   #: consecutive failed RSA draws allowed
    #: False (SPEC 1): each RSA try draws a new radius, so near saturation the placed radii
    #: lean small. True: a drawn radius is retried until placed (the exact size law), which
    #: can saturate in a slab only a few large diameters thick.
    keep_radius: bool = _spec(False, kind=bool)


@dataclass(frozen=True)
class Dynamics(_Section):
    """Time integration (SPEC section 3)."""

    _name = "dynamics"
    rotations: bool = _spec(True, kind=bool)
    dt: float | str = _spec(1.0e-4, 0.0, lo_open=True, units="s", kind=(float, str))
    settle_time: float = _spec(1.0, 0.0, lo_open=True, units="s")  #: per layer
    theta: float = _spec(0.0, 0.0, 1.0)
    integrator: str = _spec("algorithm2", choices=("algorithm2", "forward-euler"), kind=str)
    skin: float = _spec(0.2, 0.0, 10.0, lo_open=True)  #: Verlet skin, in units of r_max
    max_overlap: float = _spec(0.1, 0.0, 1.0, lo_open=True)  #: bound on delta / r_min
    ke_stop: float = _spec(0.0, 0.0, units="J")        #: end a stage below this KE/particle

    def _check(self) -> None:
        if isinstance(self.dt, str) and self.dt != "auto":
            raise ParameterError(f"dynamics.dt must be a number > 0 s or \"auto\", got {self.dt!r}")
        if not isinstance(self.dt, str) and self.dt > self.settle_time:
            raise ParameterError(
                f"dynamics.dt = {self.dt:g} s is longer than dynamics.settle_time = "
                f"{self.settle_time:g} s: a settling stage would have no step")
        if self.theta != 0.0:
            raise ParameterError(
                f"dynamics.theta = {self.theta:g} is not implemented; only theta = 0 "
                "(explicit, SPEC section 3) is available")


_SECTIONS: dict[str, type[_Section]] = {
    "domain": Domain, "particles": Particles, "material": Material,
    "forces": Forces, "layers": Layers, "dynamics": Dynamics,
}


@dataclass(frozen=True)
class Scene:
    """A complete, validated scene. Build it with :meth:`from_toml` or :meth:`from_dict`."""

    domain: Domain
    particles: Particles = field(default_factory=Particles)
    material: Material = field(default_factory=Material)
    forces: Forces = field(default_factory=Forces)
    layers: Layers = field(default_factory=Layers)
    dynamics: Dynamics = field(default_factory=Dynamics)

    def __post_init__(self) -> None:
        d = self.domain.dimension
        fv = self.forces.fluid_velocity
        if len(fv) == 3 and d == 2 and fv[2] != 0.0:
            raise ParameterError("forces.fluid_velocity has 2 components in 2D")
        r_max = self.particles.r_max
        if min(self.domain.lateral) < 2.0 * r_max:
            raise ParameterError(
                f"the domain ({min(self.domain.lateral):g} m across) is narrower than one "
                f"particle (diameter {2 * r_max:g} m); domain.length/width must be >= 2 r_max")
        if self.domain.height < 2.0 * self.particles.r_min:
            raise ParameterError(
                f"domain.height = {self.domain.height:g} m is below one particle "
                f"(diameter {2 * self.particles.r_min:g} m)")
        if self.layers.thickness < 2.0 * r_max:
            raise ParameterError(
                f"layers.thickness = {self.layers.thickness:g} m is smaller than the largest "
                f"diameter {2 * r_max:g} m; it must be >= 2 r_max")

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> Scene:
        """Build a scene from nested dicts shaped like the TOML file."""
        unknown = sorted(set(data) - set(_SECTIONS))
        if unknown:
            raise ParameterError(
                f"unknown section [{unknown[0]}]; allowed: " + ", ".join(_SECTIONS))
        if "domain" not in data:
            raise ParameterError("section [domain] is required (dimension, length, height)")
        parts = {}
        for name, section in _SECTIONS.items():
            raw = data.get(name, {})
            if not isinstance(raw, dict):
                raise ParameterError(f"[{name}] must be a table, got {raw!r}")
            parts[name] = section.from_dict(dict(raw))
        return cls(**parts)

    @classmethod
    def from_toml(cls, path: str | Path) -> Scene:
        """Load a scene TOML file (SI units; DESIGN section 3)."""
        with open(path, "rb") as fh:
            return cls.from_dict(tomllib.load(fh))

    @classmethod
    def from_toml_text(cls, text: str) -> Scene:
        return cls.from_dict(tomllib.loads(text))

    def to_dict(self) -> dict[str, Any]:
        return {name: getattr(self, name).to_dict() for name in _SECTIONS}

    def to_toml(self) -> str:
        """The scene as TOML text; ``Scene.from_toml_text(s.to_toml()) == s``."""
        return tomli_w.dumps(self.to_dict())

    def fast(self) -> Scene:
        """The "fast" settings measured by workflows/accuracy: 0.7 s of settling per layer
        and, with damping xi >= 0.1 and Algorithm 2, dt = t_c / 3.2 (SPEC eq. 23). On the
        paper's 2D material phi and the coordination stay within the packs' scatter of the
        converged values, for about half the cost of the paper's settings."""
        from .physics import scene_collision_time

        changes: dict[str, Any] = {"dynamics.settle_time": 0.7}
        if self.material.damping >= 0.1 and self.dynamics.integrator == "algorithm2":
            changes["dynamics.dt"] = scene_collision_time(self) / 3.2
        return self.replace(**changes)

    def replace(self, **changes: Any) -> Scene:
        """A modified copy; keys are dotted, e.g. ``replace(**{"dynamics.rotations": False})``."""
        data = self.to_dict()
        for key, value in changes.items():
            set_dotted(data, key, value)
        return Scene.from_dict(data)


def set_dotted(data: dict[str, Any], key: str, value: Any) -> None:
    """Set ``data["a"]["b"] = value`` for the dotted key ``"a.b"``, creating tables."""
    parts = key.split(".")
    node = data
    for part in parts[:-1]:
        node = node.setdefault(part, {})
        if not isinstance(node, dict):
            raise ParameterError(f"{key}: {part} is not a table")
    node[parts[-1]] = value
