"""Typed scene configuration: frozen dataclasses, TOML loading, validation.

A scene holds everything that defines a pack, in SI units. Every key is optional except
``domain.dimension``, ``domain.length`` and ``domain.height``; the defaults are the
paper's common data of its section 5 (docs/model.md §5). Unknown keys, wrong types and
out-of-range values raise :class:`~pypack.errors.ParameterError` naming the dotted key and
the allowed range.

Each field carries its range, choices, type, units and a one-line ``doc`` as metadata;
:mod:`pypack.scene_reference` turns them into the key reference docs/scene.md.
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, ClassVar

import tomli_w

from .errors import ParameterError

INF = math.inf


def _spec(default: Any, lo: float = -INF, hi: float = INF, *, lo_open: bool = False,
          hi_open: bool = False, choices: tuple[Any, ...] | None = None, units: str = "",
          kind: type | tuple[type, ...] = float, doc: str = "", default_doc: str = "",
          range_doc: str = "") -> Any:
    """A dataclass field with its allowed range, choices, type and units as metadata.

    ``doc`` (what the key means), ``default_doc`` (the default in words, where the value
    alone says too little, e.g. "required") and ``range_doc`` (the allowed values in words,
    where a cross-field check narrows them) are read only by the key reference.
    """
    meta = {"lo": lo, "hi": hi, "lo_open": lo_open, "hi_open": hi_open,
            "choices": choices, "units": units, "kind": kind, "doc": doc,
            "default_doc": default_doc, "range_doc": range_doc}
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
    #: Checks across keys of the section, in words (for the key reference).
    _rules: ClassVar[tuple[str, ...]] = ()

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
    _rules = ("`domain.width` is required in 3D and not allowed in 2D.",)
    dimension: int = _spec(
        None, choices=(2, 3), kind=int, default_doc="required",
        doc="Space dimension: 2 (discs in a rectangle, gravity along −y) or 3 (spheres in "
            "a brick, gravity along −z).")
    length: float = _spec(
        None, 0.0, lo_open=True, units="m", default_doc="required",
        doc="L, extent along x; walls at x = 0 and x = L.")
    height: float = _spec(
        None, 0.0, lo_open=True, units="m", default_doc="required",
        doc="H_d, the desired pack height: layers are added until the bed height reaches "
            "it, and φ counts the particle volume below it (eq. 22).")
    width: float | None = _spec(
        None, 0.0, lo_open=True, units="m", kind=(float, type(None)),
        default_doc="required in 3D",
        doc="B, extent along y (3D only); walls at y = 0 and y = B.")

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
    _rules = ("With `gaussian`: `particles.min` ≤ `particles.mean` ≤ `particles.max`.",)
    distribution: str = _spec(
        "congruent", choices=("congruent", "gaussian"), kind=str,
        doc="Radius law: one radius for every particle (`congruent`) or a Gaussian "
            "truncated to [`min`, `max`] (`gaussian`).")
    radius: float = _spec(0.01, 0.0, lo_open=True, units="m",
                          doc="The radius of every particle (`congruent` only).")
    mean: float = _spec(0.01, 0.0, lo_open=True, units="m",
                        doc="r_m, mean of the Gaussian before truncation (`gaussian` only).")
    std: float = _spec(0.001, 0.0, units="m",
                       doc="σ_r, standard deviation of the Gaussian before truncation "
                           "(`gaussian` only).")
    min: float = _spec(0.007, 0.0, lo_open=True, units="m",
                       doc="Smallest radius: lower truncation of the Gaussian "
                           "(`gaussian` only).")
    max: float = _spec(0.013, 0.0, lo_open=True, units="m",
                       doc="Largest radius: upper truncation of the Gaussian "
                           "(`gaussian` only).")
    density: float = _spec(1000.0, 0.0, lo_open=True, units="kg/m^3",
                           doc="ρ, mass density: mass ρ(4/3)πr³ and inertia (2/5)mr², "
                               "also in 2D.")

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
    """Contact material (docs/model.md §2). Wall values default to the particles' own."""

    _name = "material"
    young: float = _spec(1.0e8, 0.0, lo_open=True, units="Pa",
                         doc="E, Young's modulus of the particles (eq. 8).")
    poisson: float = _spec(0.25, -1.0, 0.5, lo_open=True, hi_open=True,
                           doc="ν, Poisson's ratio of the particles (eq. 8).")
    damping: float = _spec(0.1, 0.0, 1.0,
                           doc="ξ, damping ratio of the normal contact (Wellmann–Wriggers, "
                               "eq. 10).")
    friction: float = _spec(0.2, 0.0,
                            doc="μ_d, dynamic (sliding) friction coefficient between "
                                "particles (eq. 12); 0 turns friction off.")
    wall_young: float | None = _spec(None, 0.0, lo_open=True, units="Pa",
                                     kind=(float, type(None)), default_doc="`material.young`",
                                     doc="E of the walls.")
    wall_poisson: float | None = _spec(None, -1.0, 0.5, lo_open=True, hi_open=True,
                                       kind=(float, type(None)), default_doc="`material.poisson`",
                                       doc="ν of the walls.")
    wall_friction: float | None = _spec(None, 0.0, kind=(float, type(None)),
                                        default_doc="`material.friction`",
                                        doc="μ_d between a particle and a wall; 0 turns "
                                            "wall friction off.")


@dataclass(frozen=True)
class NearField(_Section):
    """Near-field force of the paper's eq. 5: (alpha1 d^-beta1 - alpha2 d^-beta2) along
    n_ij, the unit vector from i to j (docs/model.md §2)."""

    _name = "forces.nearfield"
    _rules = ("`forces.nearfield.cutoff` must be > 0 when `alpha1` or `alpha2` is not 0.",)
    alpha1: float = _spec(0.0, units="N m^beta1",
                          doc="α1 of eq. 5: the term α1 d^−β1 along n_ij, towards the other "
                              "particle (attractive for α1 > 0); d is the centre distance.")
    beta1: float = _spec(0.0, 0.0, doc="β1 of eq. 5, exponent of the α1 term.")
    alpha2: float = _spec(0.0, units="N m^beta2",
                          doc="α2 of eq. 5: the term −α2 d^−β2 along n_ij (repulsive for "
                              "α2 > 0).")
    beta2: float = _spec(0.0, 0.0, doc="β2 of eq. 5, exponent of the α2 term.")
    cutoff: float = _spec(0.0, 0.0, units="m",
                          doc="Centre distance from which on the near-field force is zero; "
                              "without one the force would cost O(N²).")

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
    _rules = ("`forces.fluid_velocity` has 2 components (x, y) in 2D, or 3 whose last is 0; "
              "3 components (x, y, z) in 3D.",)
    gravity: float = _spec(2.0, 0.0, units="m/s^2",
                           doc="g, magnitude of gravity, the jamming force (along −y in 2D, "
                               "−z in 3D).")
    drag: float = _spec(0.005, 0.0, units="N s/m",
                        doc="c_fluid of eq. 4: drag force −c_fluid (v − v_fluid) on every "
                            "particle.")
    fluid_velocity: tuple[float, ...] = field(
        default=(0.0, 0.0, 0.0),
        metadata={"units": "m/s", "range_doc": "a list of 2 (2D) or 3 (3D) finite numbers",
                  "doc": "v_fluid of eq. 4."})
    nearfield: NearField = field(
        default_factory=NearField,
        metadata={"range_doc": "a table", "default_doc": "no near-field force",
                  "doc": "The near-field force of eq. 5: the table `[forces.nearfield]`."})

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
    """Layer-by-layer growth, Algorithm 1 (docs/model.md §1)."""

    _name = "layers"
    thickness: float = _spec(0.1, 0.0, lo_open=True, units="m",
                             doc="h0, thickness of the slab each new layer is placed in by "
                                 "RSA, above the highest particle top.")
    density: float = _spec(0.4, 0.0, 1.0, lo_open=True, hi_open=True,
                           doc="φ0, the fraction of the slab RSA fills with particle volume "
                               "(disc area in 2D); RSA saturates near 0.547 (2D) and 0.38 "
                               "(3D), lower in thin slabs.")
    stop: str = _spec("surface", choices=("surface", "max"), kind=str,
                      doc="Bed height of the stop test: the mean of the column tops "
                          "(`surface`) or max(z + r) (`max`).")
    max_tries: int = _spec(200_000, 1, kind=int,
                           doc="Consecutive failed RSA tries before `RSASaturationError`.")
    #: False (the paper's Algorithm 1): each RSA try draws a new radius, so near
    #: saturation the placed radii lean small. True: a drawn radius is retried until placed
    #: (the exact size law), which can saturate in a slab only a few large diameters thick.
    keep_radius: bool = _spec(False, kind=bool,
                              doc="false: every RSA try draws a new radius (placed radii "
                                  "lean small near saturation); true: a drawn radius is "
                                  "retried until placed (the exact size law).")


@dataclass(frozen=True)
class Dynamics(_Section):
    """Time integration, Algorithm 2 (docs/model.md §3)."""

    _name = "dynamics"
    _rules = ("`dynamics.dt` must not exceed `dynamics.settle_time`.",)
    rotations: bool = _spec(True, kind=bool,
                            doc="Integrate the spins and the friction moments (true) or keep "
                                "ω = 0 (false).")
    dt: float | str = _spec(1.0e-4, 0.0, lo_open=True, units="s", kind=(float, str),
                            range_doc='(0, inf) or `"auto"`',
                            doc='Δt, or "auto": t_c/5 of eq. 23 for the smallest particles '
                                "at v_rel = √(2 g h0), or the drag time m/c_fluid where "
                                "shorter.")
    settle_time: float = _spec(1.0, 0.0, lo_open=True, units="s",
                               doc="Simulated settling time after each new layer.")
    theta: float = _spec(0.0, 0.0, 1.0, range_doc="0 (θ > 0 is refused)",
                         doc="θ of the trapezoidal rule (eqs. 17–21); only θ = 0, the "
                             "explicit scheme, is implemented.")
    integrator: str = _spec("algorithm2", choices=("algorithm2", "forward-euler"), kind=str,
                            doc="θ = 0 scheme: x advanced with v(t+Δt) (`algorithm2`, the "
                                "paper's Algorithm 2) or with v(t) (`forward-euler`).")
    skin: float = _spec(0.2, 0.0, 10.0, lo_open=True,
                        doc="Verlet skin of the neighbour list in units of the largest "
                            "radius; the list is rebuilt when a particle has moved half "
                            "of it.")
    max_overlap: float = _spec(0.1, 0.0, 1.0, lo_open=True,
                               doc="Largest overlap δ / min(r_i, r_j) (δ / r_i at a wall) "
                                   "before the run stops with `UnstableStepError`.")
    ke_stop: float = _spec(0.0, 0.0, units="J",
                           doc="End a settling stage early once the kinetic energy per "
                               "particle is below this (0: off); tested every 100 steps "
                               "after the layer's fall time √(2 h0 / g).")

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
                "(explicit) is available")


_SECTIONS: dict[str, type[_Section]] = {
    "domain": Domain, "particles": Particles, "material": Material,
    "forces": Forces, "layers": Layers, "dynamics": Dynamics,
}


@dataclass(frozen=True)
class Scene:
    """A complete, validated scene. Build it with :meth:`from_toml` or :meth:`from_dict`."""

    #: Checks across sections, in words (for the key reference); r_max and r_min are
    #: ``particles.radius`` (congruent) or ``particles.max`` and ``particles.min``.
    _rules: ClassVar[tuple[str, ...]] = (
        "`domain.length` (and `domain.width` in 3D) ≥ 2 r_max, one largest diameter.",
        "`domain.height` ≥ 2 r_min, one smallest diameter.",
        "`layers.thickness` ≥ 2 r_max.",
    )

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
        """Load a scene TOML file (SI units; every key in docs/scene.md)."""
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
        and, with damping xi >= 0.1 and Algorithm 2, dt = t_c / 3.2 (the paper's eq. 23). On the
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
