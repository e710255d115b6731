"""The sections of a scene: frozen dataclasses, one per TOML table, validated on
construction (docs/scene.md lists every key with its unit, default and range).

Each field carries its range, choices, type, units and a one-line ``doc`` as metadata
(:func:`pypack.scene.fields.spec`); :mod:`pypack.scene.reference` turns them into the key
reference. :class:`SceneLike` is the shape of a whole scene that the modules which only
read one (:mod:`~pypack.scene.physics`, :mod:`~pypack.scene.fast`) are typed against, so
that the container, which uses them, is not a dependency of theirs.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Protocol

from ..errors import ParameterError
from . import fields as _fields
from .fields import Section, spec
from .sizes import size_law

#: Largest r_max / r_min a scene may ask for (see Particles).
MAX_SIZE_RATIO = 30.0
#: Smallest periodic length, in largest radii: contact cells 2 r_max + skin wide must
#: fit twice, so that the minimum image is the only image in reach.
PERIODIC_MIN_RADII = 6.0
#: Largest value of the compiled core's default (32-bit) integers.
CORE_INT_MAX = 2**31 - 1


@dataclass(frozen=True)
class Domain(Section):
    """The container: a 2D rectangle or 3D brick (``shape = "box"``), or a vertical 3D
    cylinder (``shape = "cylinder"``), with a rigid floor and no lid.

    A box has rigid walls at x = 0, x = L (and y = 0, y = B in 3D), or, with
    ``periodic = true``, periodic lateral axes instead (periods L and B). A cylinder's
    axis is vertical through x = y = 0 and its curved wall at distance R from it.
    Gravity points along -y in 2D and -z in 3D.
    """

    _name = "domain"
    _rules = ("`domain.width` is required in a 3D box and not allowed in 2D.",
              "`domain.length` is required in a box; a cylinder takes `domain.radius` "
              "instead (3D only), and neither `length` nor `width`.",
              "`domain.periodic` is for boxes only.")
    dimension: int = spec(
        None, choices=(2, 3), kind=int, default_doc="required",
        doc="Space dimension: 2 (discs in a rectangle, gravity along −y) or 3 (spheres in "
            "a brick or a cylinder, gravity along −z).")
    height: float = spec(
        None, 0.0, lo_open=True, units="m", default_doc="required",
        doc="H_d, the desired pack height: layers are added until the bed height reaches "
            "it, and φ counts the particle volume below it (eq. 22).")
    shape: str = spec(
        "box", choices=("box", "cylinder"), kind=str,
        doc="The container: `box` (a rectangle in 2D, a brick in 3D) or `cylinder` (3D, "
            "axis vertical through x = y = 0).")
    length: float | None = spec(
        None, 0.0, lo_open=True, units="m", kind=(float, type(None)),
        default_doc="required in a box",
        doc="L, extent along x; walls at x = 0 and x = L, or the period along x.")
    width: float | None = spec(
        None, 0.0, lo_open=True, units="m", kind=(float, type(None)),
        default_doc="required in a 3D box",
        doc="B, extent along y (3D box only); walls at y = 0 and y = B, or the period "
            "along y.")
    radius: float | None = spec(
        None, 0.0, lo_open=True, units="m", kind=(float, type(None)),
        default_doc="required in a cylinder",
        doc="R, the cylinder's inner radius (cylinder only).")
    periodic: bool = spec(
        False, kind=bool,
        doc="Box only: the lateral axes (x in 2D; x and y in 3D) are periodic, with no side "
            "walls; the floor stays.")

    def __post_init__(self) -> None:
        for name in ("dimension", "height"):
            if getattr(self, name) is None:
                raise ParameterError(f"domain.{name} is required")
        super().__post_init__()

    def _check(self) -> None:
        if self.shape == "cylinder":
            if self.dimension != 3:
                raise ParameterError('domain.shape = "cylinder" is for 3D scenes only '
                                     "(domain.dimension = 3)")
            if self.radius is None:
                raise ParameterError("domain.radius is required in a cylinder (R, m)")
            for name in ("length", "width"):
                if getattr(self, name) is not None:
                    raise ParameterError(f"domain.{name} is for boxes; a cylinder takes "
                                         "domain.radius only")
            if self.periodic:
                raise ParameterError("domain.periodic is for boxes only")
            return
        if self.radius is not None:
            raise ParameterError('domain.radius is for domain.shape = "cylinder" only')
        if self.length is None:
            raise ParameterError("domain.length is required in a box (L, the extent along x, m)")
        if self.dimension == 3 and self.width is None:
            raise ParameterError("domain.width is required in 3D (B, the extent along y, m)")
        if self.dimension == 2 and self.width is not None:
            raise ParameterError("domain.width is for 3D scenes only; remove it in 2D")

    @property
    def cylinder(self) -> bool:
        """True for a cylindrical container."""
        return self.shape == "cylinder"

    @property
    def lateral(self) -> tuple[float, ...]:
        """Lateral extents of a box, (L,) in 2D, (L, B) in 3D, m (walls at 0 and at each
        extent, or the periods); a cylinder has none (see :attr:`floor_area`)."""
        if self.cylinder:
            raise ParameterError("a cylinder has no lateral extents (L, B); use its "
                                 "domain.radius")
        return (float(self.length),) if self.dimension == 2 else (float(self.length),
                                                                  float(self.width))

    @property
    def floor_area(self) -> float:
        """The floor's length L (2D, m), area L B (3D box, m^2) or π R² (cylinder, m^2)."""
        if self.cylinder:
            return math.pi * float(self.radius) ** 2
        return float(math.prod(self.lateral))

    @property
    def narrowest(self) -> float:
        """The smallest lateral size, m: min(L, B), or 2 R for a cylinder."""
        return 2.0 * float(self.radius) if self.cylinder else min(self.lateral)


@dataclass(frozen=True)
class Particles(Section):
    """Radius law and particle density (docs/model.md §1)."""

    _name = "particles"
    _rules = ("Each law takes its own keys besides `distribution` and `density` (the table "
              "below); a key of another law is an error, whatever its value.",
              "With `gaussian`: `particles.min` ≤ `particles.mean` ≤ `particles.max`; with "
              "`lognormal`: `particles.min` ≤ `particles.median` ≤ `particles.max`; with "
              "`uniform`: `particles.min` ≤ `particles.max`.",
              "With `discrete`: `radii` and `fractions` of the same length, fractions "
              "summing to 1.",
              "With `table`: `diameters` strictly increasing, `passing` of the same length, "
              "non-decreasing from 0 to 1.",
              "The largest radius is at most 30 times the smallest (r_max / r_min ≤ 30).")
    distribution: str = spec(
        "congruent", choices=("congruent", "gaussian", "lognormal", "uniform", "discrete",
                              "table"), kind=str,
        doc="Radius law: `congruent` (one radius), `gaussian` (normal, truncated to [`min`, "
            "`max`]), `lognormal` (ln r normal, truncated), `uniform` (by number on [`min`, "
            "`max`]), `discrete` (a mixture of `radii`) or `table` (a sieve curve).")
    radius: float = spec(0.01, 0.0, lo_open=True, units="m",
                          doc="The radius of every particle (`congruent` only).")
    mean: float = spec(0.01, 0.0, lo_open=True, units="m",
                        doc="r_m, mean of the Gaussian before truncation (`gaussian` only).")
    std: float = spec(0.001, 0.0, units="m",
                       doc="σ_r, standard deviation of the Gaussian before truncation "
                           "(`gaussian` only).")
    median: float = spec(0.01, 0.0, lo_open=True, units="m",
                          doc="The median radius before truncation (`lognormal` only).")
    sigma: float = spec(0.2, 0.0,
                         doc="Standard deviation of ln r before truncation (`lognormal` "
                             "only).")
    min: float = spec(0.007, 0.0, lo_open=True, units="m",
                       doc="Smallest radius: lower truncation (`gaussian`, `lognormal`) or "
                           "lower bound (`uniform`).")
    max: float = spec(0.013, 0.0, lo_open=True, units="m",
                       doc="Largest radius: upper truncation (`gaussian`, `lognormal`) or "
                           "upper bound (`uniform`).")
    radii: tuple[float, ...] | None = spec(
        None, 0.0, lo_open=True, units="m", kind=(list, type(None)),
        default_doc="required for `discrete`",
        doc="The radii of a mixture (`discrete` only).")
    fractions: tuple[float, ...] | None = spec(
        None, 0.0, 1.0, kind=(list, type(None)), default_doc="required for `discrete`",
        doc="The share of each radius, by `basis`, summing to 1 (`discrete` only).")
    basis: str = spec(
        "number", choices=("number", "volume"), kind=str,
        doc="What `fractions` count: particles (`number`) or particle volume (`volume`; "
            "for one density the mass) (`discrete` only).")
    diameters: tuple[float, ...] | None = spec(
        None, 0.0, lo_open=True, units="m", kind=(list, type(None)),
        default_doc="required for `table`",
        doc="Sieve apertures, strictly increasing (`table` only); within each class the "
            "diameters are spread uniformly in log d.")
    passing: tuple[float, ...] | None = spec(
        None, 0.0, 1.0, kind=(list, type(None)), default_doc="required for `table`",
        doc="Cumulative mass fraction passing each aperture, from 0 to 1, non-decreasing "
            "(`table` only).")
    density: float = spec(1000.0, 0.0, lo_open=True, units="kg/m^3",
                           doc="ρ, mass density: mass ρ(4/3)πr³ and inertia (2/5)mr², "
                               "also in 2D.")

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> Particles:
        """The section from a ``[particles]`` table: every key of it must belong to its
        law (:data:`LAW_KEYS`), whatever its value; a key of another law is an error."""
        cls.check_keys(data)
        _fields.check_law_keys(data)
        return cls(**data)

    def to_dict(self) -> dict[str, Any]:
        """The keys of the law, with ``distribution`` and ``density``."""
        return _fields.law_table(super().to_dict(), self.distribution)

    def _check(self) -> None:
        kind = self.distribution
        _fields.check_law_fields(self)
        if kind in ("gaussian", "lognormal", "uniform") and self.min > self.max:
            raise ParameterError(
                f"particles.min = {self.min:g} m must not exceed particles.max = {self.max:g} m")
        if kind == "lognormal" and not self.min <= self.median <= self.max:
            raise ParameterError(
                f"particles.median = {self.median:g} m must lie in [particles.min, "
                f"particles.max] = [{self.min:g}, {self.max:g}] m")
        if kind == "gaussian" and not self.min <= self.mean <= self.max:
            raise ParameterError(
                f"particles.mean = {self.mean:g} m must lie in [particles.min, particles.max]"
                f" = [{self.min:g}, {self.max:g}] m")
        if kind == "discrete":
            _fields.check_discrete(self)
        if kind == "table":
            _fields.check_table(self)
        ratio = self.r_max / self.r_min
        if ratio > MAX_SIZE_RATIO:
            raise ParameterError(
                f"[particles]: the largest radius {self.r_max:g} m is {ratio:.3g} times the "
                f"smallest {self.r_min:g} m, beyond {MAX_SIZE_RATIO:g}: the time step t_c/5 "
                "follows the smallest particle while the contact cells (2 r_max wide) fill "
                f"with up to ~{ratio**3:.3g} small ones each; narrow the law")

    @property
    def law(self) -> Any:
        """The radius law as a :class:`pypack.scene.sizes.SizeLaw` (draws radii, its CDF)."""
        return size_law(self)

    @property
    def r_min(self) -> float:
        """Smallest possible radius, m."""
        return self.radius if self.distribution == "congruent" else float(self.law.r_min)

    @property
    def r_max(self) -> float:
        """Largest possible radius, m."""
        return self.radius if self.distribution == "congruent" else float(self.law.r_max)


@dataclass(frozen=True)
class Material(Section):
    """Contact material (docs/model.md §2). Wall values default to the particles' own."""

    _name = "material"
    young: float = spec(1.0e8, 0.0, lo_open=True, units="Pa",
                         doc="E, Young's modulus of the particles (eq. 8).")
    poisson: float = spec(0.25, -1.0, 0.5, lo_open=True, hi_open=True,
                           doc="ν, Poisson's ratio of the particles (eq. 8).")
    damping: float = spec(0.1, 0.0, 1.0,
                           doc="ξ, damping ratio of the normal contact (Wellmann–Wriggers, "
                               "eq. 10).")
    friction: float = spec(0.2, 0.0,
                            doc="μ_d, friction coefficient between particles: the sliding "
                                "force μ_d F_n of eq. 12 (`tangential = \"sliding\"`) or the "
                                "Coulomb limit of the spring (`\"mindlin\"`); 0 turns friction "
                                "off.")
    wall_young: float | None = spec(None, 0.0, lo_open=True, units="Pa",
                                     kind=(float, type(None)), default_doc="`material.young`",
                                     doc="E of the walls.")
    wall_poisson: float | None = spec(None, -1.0, 0.5, lo_open=True, hi_open=True,
                                       kind=(float, type(None)), default_doc="`material.poisson`",
                                       doc="ν of the walls.")
    wall_friction: float | None = spec(None, 0.0, kind=(float, type(None)),
                                        default_doc="`material.friction`",
                                        doc="μ_d between a particle and a wall; 0 turns "
                                            "wall friction off.")
    tangential: str = spec("sliding", quiet_default=True, choices=("sliding", "mindlin"), kind=str,
                           doc="Tangential law: `sliding`, the paper's continuous sliding "
                               "μ_d F_n (eqs. 12–14; LAMMPS `tangential linear_nohistory` "
                               "with a large damping), or `mindlin`, the Hertz–Mindlin "
                               "no-slip spring k_t = 8 G* a with history, capped at μ F_n "
                               "(docs/model.md §2; LAMMPS `tangential mindlin NULL "
                               "x_gamma_t mu`, LIGGGHTS `tangential history`).")
    tangential_damping: float = spec(1.0, 0.0, quiet_default=True,
                                     doc="x_γ,t of `mindlin`: the tangential damping as a "
                                         "multiple of the normal one (LAMMPS's x_gamma_t; "
                                         "LIGGGHTS damps both alike, i.e. 1).")
    rolling: str = spec("none", quiet_default=True, choices=("none", "sds"), kind=str,
                        doc="Rolling resistance: `none`, or `sds`, a spring-dashpot-slider "
                            "on the rolling displacement with history, capped at μ_r F_n "
                            "(docs/model.md §2; LAMMPS `rolling sds k_roll gamma_roll "
                            "mu_roll`; LIGGGHTS's nearest is `rolling_friction epsd2`); "
                            "needs `dynamics.rotations = true`.")
    rolling_stiffness: float = spec(0.0, 0.0, quiet_default=True, units="N/m",
                                    range_doc="[0, inf) N/m, > 0 with `rolling = \"sds\"`",
                                    doc="k_roll of `sds` (LAMMPS's k_roll).")
    rolling_damping: float = spec(0.0, 0.0, quiet_default=True, units="N s/m",
                                  doc="γ_roll of `sds` (LAMMPS's gamma_roll).")
    rolling_friction: float = spec(0.0, 0.0, quiet_default=True,
                                   doc="μ_r of `sds`: the rolling force is capped at μ_r F_n, "
                                       "particles and walls alike (LAMMPS's mu_roll); 0 "
                                       "turns rolling resistance off.")

    def _check(self) -> None:
        if self.rolling == "sds" and self.rolling_stiffness <= 0.0:
            raise ParameterError(
                'material.rolling_stiffness must be > 0 N/m with material.rolling = "sds", '
                f"got {self.rolling_stiffness:g}")

    @property
    def history(self) -> bool:
        """Whether contacts keep a history (a Mindlin spring or rolling resistance)."""
        return self.tangential == "mindlin" or self.rolling == "sds"


@dataclass(frozen=True)
class NearField(Section):
    """Near-field force of the paper's eq. 5: (alpha1 d^-beta1 - alpha2 d^-beta2) along
    n_ij, the unit vector from i to j (docs/model.md §2)."""

    _name = "forces.nearfield"
    _rules = ("`forces.nearfield.cutoff` must be > 0 when `alpha1` or `alpha2` is not 0.",)
    alpha1: float = spec(0.0, units="N m^beta1",
                          doc="α1 of eq. 5: the term α1 d^−β1 along n_ij, towards the other "
                              "particle (attractive for α1 > 0); d is the centre distance.")
    beta1: float = spec(0.0, 0.0, doc="β1 of eq. 5, exponent of the α1 term.")
    alpha2: float = spec(0.0, units="N m^beta2",
                          doc="α2 of eq. 5: the term −α2 d^−β2 along n_ij (repulsive for "
                              "α2 > 0).")
    beta2: float = spec(0.0, 0.0, doc="β2 of eq. 5, exponent of the α2 term.")
    cutoff: float = spec(0.0, 0.0, units="m",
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
class Forces(Section):
    """Body and field forces: gravity (the jamming force), drag, near-field."""

    _name = "forces"
    _rules = ("`forces.fluid_velocity` has 2 components (x, y) in 2D, or 3 whose last is 0; "
              "3 components (x, y, z) in 3D.",)
    gravity: float = spec(2.0, 0.0, units="m/s^2",
                           doc="g, magnitude of gravity, the jamming force (along −y in 2D, "
                               "−z in 3D).")
    drag: float = spec(0.005, 0.0, units="N s/m",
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
class Layers(Section):
    """Layer-by-layer growth, Algorithm 1 (docs/model.md §1)."""

    _name = "layers"
    thickness: float = spec(0.1, 0.0, lo_open=True, units="m",
                             doc="h0, thickness of the slab each new layer is placed in by "
                                 "RSA, above the highest particle top.")
    density: float = spec(0.4, 0.0, 1.0, lo_open=True, hi_open=True,
                           doc="φ0, the fraction of the slab RSA fills with particle volume "
                               "(disc area in 2D); RSA saturates near 0.547 (2D) and 0.38 "
                               "(3D), lower in thin slabs.")
    stop: str = spec("surface", choices=("surface", "max"), kind=str,
                      doc="Bed height of the stop test: the mean of the column tops "
                          "(`surface`) or max(z + r) (`max`).")
    max_tries: int = spec(200_000, 1, CORE_INT_MAX, kind=int,
                          doc="RSA tries: with `placement = \"law\"` per radius (then it is "
                              "carried over), with `per-try` consecutive failures before "
                              "`RSASaturationError`; at most 2^31 − 1, the compiled core's "
                              "32-bit integer.")
    #: False (the paper's Algorithm 1): each RSA try draws a new radius, so near
    #: saturation the placed radii lean small. True: a drawn radius is retried until placed
    #: (the exact size law), which can saturate in a slab only a few large diameters thick.
    keep_radius: bool = spec(False, kind=bool,
                              doc="With `placement = \"per-try\"`: false, every RSA try draws "
                                  "a new radius (placed radii lean small near saturation); "
                                  "true, a drawn radius is retried until placed.")
    placement: str = spec(
        "law", choices=("law", "per-try"), kind=str,
        doc="How RSA chooses radii (docs/model.md §1): `law` draws each layer's radii "
            "first, places them largest first and carries what finds no place into the "
            "next layer, so the pack follows the size law; `per-try` draws a radius on "
            "every try, the paper's literal reading (`congruent` and `gaussian` only).")


@dataclass(frozen=True)
class Dynamics(Section):
    """Time integration, Algorithm 2 (docs/model.md §3)."""

    _name = "dynamics"
    _rules = ("`dynamics.dt` must not exceed `dynamics.settle_time`.",)
    rotations: bool = spec(True, kind=bool,
                            doc="Integrate the spins and the friction moments (true) or keep "
                                "ω = 0 (false).")
    dt: float | str = spec(1.0e-4, 0.0, lo_open=True, units="s", kind=(float, str),
                            range_doc='(0, inf) or `"auto"`',
                            doc='Δt, or "auto": t_c/5 of eq. 23 for the smallest particles '
                                "at v_rel = √(2 g h0), or the drag time m/c_fluid where "
                                "shorter.")
    settle_time: float = spec(1.0, 0.0, lo_open=True, units="s",
                               doc="Simulated settling time after each new layer.")
    final_settle_time: float = spec(0.0, 0.0, units="s",
                                     doc="Settling time of the layer that completes the bed, "
                                         "where longer than `settle_time` (0: "
                                         "`settle_time`).")
    theta: float = spec(0.0, 0.0, 1.0, range_doc="0 (θ > 0 is refused)",
                         doc="θ of the trapezoidal rule (eqs. 17–21); only θ = 0, the "
                             "explicit scheme, is implemented.")
    integrator: str = spec("algorithm2", choices=("algorithm2", "forward-euler"), kind=str,
                            doc="θ = 0 scheme: x advanced with v(t+Δt) (`algorithm2`, the "
                                "paper's Algorithm 2) or with v(t) (`forward-euler`).")
    skin: float = spec(0.2, 0.0, 10.0, lo_open=True,
                        doc="Verlet skin of the neighbour list in units of the largest "
                            "radius; the list is rebuilt when a particle has moved half "
                            "of it.")
    max_overlap: float = spec(0.1, 0.0, 1.0, lo_open=True,
                               doc="Largest overlap δ / min(r_i, r_j) (δ / r_i at a wall) "
                                   "before the run stops with `UnstableStepError`.")
    ke_stop: float = spec(0.0, 0.0, units="J",
                           doc="End a settling stage early once the kinetic energy per "
                               "moving particle is below this and every moving particle "
                               "touches a particle or a wall (0: off); tested every 100 "
                               "steps after the layer's fall time √(2 h0 / g).")
    settled_energy: float = spec(0.0, 0.0,
                                  doc="End a settling stage early once the kinetic energy of "
                                      "the moving particles is below this fraction of N m g d "
                                      "(N of them, m their mean mass, d their mean diameter; "
                                      "0: off); tested like `ke_stop`, which it overrides "
                                      "where larger.")
    active_depth: float | str = spec("off", 0.0, lo_open=True, kind=(float, str),
                                      range_doc='(0, inf) or `"off"`',
                                      doc="Active zone: in each stage integrate only the "
                                          "particles whose centres lie less than this many "
                                          "largest diameters below the bed top before the new "
                                          "layer; deeper ones are held fixed at rest as "
                                          'contact partners. `"off"`: the whole bed.')

    def _check(self) -> None:
        if isinstance(self.dt, str) and self.dt != "auto":
            raise ParameterError(f"dynamics.dt must be a number > 0 s or \"auto\", got {self.dt!r}")
        if isinstance(self.active_depth, str) and self.active_depth != "off":
            raise ParameterError(
                f"dynamics.active_depth must be a number > 0 (largest diameters) or \"off\", "
                f"got {self.active_depth!r}")
        if not isinstance(self.dt, str) and self.dt > self.settle_time:
            raise ParameterError(
                f"dynamics.dt = {self.dt:g} s is longer than dynamics.settle_time = "
                f"{self.settle_time:g} s: a settling stage would have no step")
        stage = max(self.settle_time, self.final_settle_time)
        if not isinstance(self.dt, str) and not math.isfinite(stage / self.dt):
            raise ParameterError(
                f"dynamics.dt = {self.dt:g} s makes a settling stage of {stage:g} s "
                "(dynamics.settle_time, dynamics.final_settle_time) infinitely many steps "
                "in double precision; use a larger dynamics.dt or shorter stages")
        if self.theta != 0.0:
            raise ParameterError(
                f"dynamics.theta = {self.theta:g} is not implemented; only theta = 0 "
                "(explicit) is available")


class SceneLike(Protocol):
    """A whole scene as the modules that read one see it: :class:`pypack.Scene` is one."""

    domain: Domain
    particles: Particles
    material: Material
    forces: Forces
    layers: Layers
    dynamics: Dynamics

    def replace(self, **changes: Any) -> Any:
        """A modified, validated copy (dotted keys)."""
        ...
