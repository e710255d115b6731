"""Closed-form contact quantities (docs/model.md §2-3), used for time steps and messages;
each one derived from a scene is checked to be a finite number in double precision
(:func:`representable`), so that an extreme key value in range is named, not a traceback.

This module knows the scene only as a shape (:class:`pypack.scene.sections.SceneLike`): the
container uses it (``Scene.fast``), not the other way round."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from ..errors import ParameterError, UnstableStepError

if TYPE_CHECKING:
    from .sections import SceneLike

#: Safety factor of the paper: dt <= t_c / 5 (after eq. 23).
STEPS_PER_COLLISION = 5.0


# --------------------------------------------------------------------------------------
# Derived quantities that double precision can represent
# --------------------------------------------------------------------------------------

def key_values(scene: SceneLike, keys: Sequence[str]) -> str:
    """``"key = value unit"`` for each dotted key of the scene, comma-separated; the
    pseudo-keys ``r_min`` and ``r_max`` give the law's extreme radius and the keys it
    comes from."""
    out = []
    for key in keys:
        if key in ("r_min", "r_max"):
            out.append(_radius_text(scene, key))
            continue
        *path, name = key.split(".")
        section: Any = scene
        for part in path:
            section = getattr(section, part)
        value = getattr(section, name)
        meta = {f.name: f.metadata for f in dataclasses.fields(section)}[name]
        units = f" {meta['units']}" if meta.get("units") else ""
        out.append(f"{key} = {value:g}{units}" if isinstance(value, float)
                   else f"{key} = {value!r}{units}")
    return ", ".join(out)


def _radius_text(scene: SceneLike, which: str) -> str:
    p = scene.particles
    value = p.r_min if which == "r_min" else p.r_max
    source = {"congruent": "particles.radius",
              "discrete": "from particles.radii",
              "table": "from particles.diameters"}.get(
        p.distribution, "particles.min" if which == "r_min" else "particles.max")
    return f"{which} = {value:g} m ({source})"


def _material_keys(scene: SceneLike, wall: bool) -> list[str]:
    keys = ["material.young", "material.poisson"]
    if wall:
        keys += [k for k in ("material.wall_young", "material.wall_poisson")
                 if getattr(scene.material, k.split(".")[1]) is not None]
    return keys


def representable(compute: Callable[[], float], quantity: str, units: str, scene: SceneLike,
                  keys: Sequence[str], *, zero: bool = False) -> float:
    """``compute()``, a quantity derived from the scene, checked to be a finite number
    > 0 (or >= 0 with ``zero``) in double precision.

    Raises
    ------
    ParameterError
        Naming ``quantity``, its value (or that it over- or underflows) and the keys it
        is derived from with their values (:func:`key_values`).
    """
    try:
        with np.errstate(all="ignore"):
            value = float(compute())
        shown = f"{value:g} {units}".rstrip()
    except (OverflowError, ZeroDivisionError):
        value, shown = math.nan, "not computable (it over- or underflows)"
    if math.isfinite(value) and (value > 0.0 or (zero and value == 0.0)):
        return value
    need = ">= 0" if zero else "> 0"
    raise ParameterError(
        f"{quantity} is {shown} in double precision for {key_values(scene, keys)}; it "
        f"must be a finite number {need}: bring these values nearer to physical ones")


def effective_moduli(scene: SceneLike) -> tuple[float, float]:
    """(E* between two particles, E* between a particle and a wall), Pa, eq. 8
    (:func:`effective_modulus`), each checked by :func:`representable`."""
    m = scene.material
    pair = representable(lambda: effective_modulus(m.young, m.poisson, m.young, m.poisson),
                         "the effective modulus E* of eq. 8 between two particles", "Pa",
                         scene, _material_keys(scene, wall=False))
    wall = representable(
        lambda: effective_modulus(m.young, m.poisson, m.wall_young or m.young,
                                  m.poisson if m.wall_poisson is None else m.wall_poisson),
        "the effective modulus E* of eq. 8 between a particle and a wall", "Pa", scene,
        _material_keys(scene, wall=True))
    return pair, wall


def smallest_mass(scene: SceneLike) -> float:
    """The mass of the smallest particle, rho (4/3) pi r_min^3, kg (checked by
    :func:`representable`)."""
    p = scene.particles
    return representable(lambda: masses(np.array([p.r_min]), p.density)[0],
                         "the mass of the smallest particle rho (4/3) pi r_min^3", "kg",
                         scene, ["particles.density", "r_min"])


def masses(radii: np.ndarray, density: float) -> np.ndarray:
    """Sphere masses m = rho (4/3) pi r^3, kg (also in 2D: docs/model.md §2)."""
    return density * (4.0 / 3.0) * math.pi * np.asarray(radii, dtype=np.float64) ** 3


def effective_modulus(e_i: float, nu_i: float, e_j: float, nu_j: float) -> float:
    """E* = E_i E_j / (E_j (1 - nu_i^2) + E_i (1 - nu_j^2)), Pa."""
    return e_i * e_j / (e_j * (1.0 - nu_i**2) + e_i * (1.0 - nu_j**2))


def collision_time(mstar: float, rstar: float, estar: float, vrel: float) -> float:
    """Hertz collision time, the paper's eq. 23: 2.87 [(m*)^2 / (r* E*^2 v_rel)]^(1/5), s."""
    return 2.87 * (mstar**2 / (rstar * estar**2 * vrel)) ** 0.2


def impact_speed(scene: SceneLike) -> float:
    """Impact speed estimated from the fall through one layer, sqrt(2 g h0), m/s."""
    return math.sqrt(2.0 * scene.forces.gravity * scene.layers.thickness)


def collision_keys(scene: SceneLike, *, speed: bool = True) -> list[str]:
    """The keys the scene's Hertz collision time depends on, for :func:`key_values`
    (without those of the impact speed if ``speed`` is false)."""
    keys = ["particles.density", "r_min", *_material_keys(scene, wall=True)]
    return keys + (["forces.gravity", "layers.thickness"] if speed else [])


def scene_collision_time(scene: SceneLike, vrel: float | None = None) -> float:
    """Shortest Hertz collision time of the scene (smallest particles, pair or wall), s.

    Raises
    ------
    ParameterError
        Without an impact speed (``forces.gravity`` or ``layers.thickness`` 0), or when
        t_c or a quantity it is made of is 0, infinite or NaN in double precision
        (:func:`representable`, naming the keys and their values).
    """
    if vrel is None:
        if scene.forces.gravity <= 0.0:
            raise ParameterError(
                "the Hertz collision time t_c of eq. 23 (for dynamics.dt = \"auto\" and "
                "Scene.fast()) needs an impact speed sqrt(2 g h0): forces.gravity = "
                f"{scene.forces.gravity:g} m/s^2 must be > 0")
        v = representable(lambda: impact_speed(scene), "the impact speed sqrt(2 g h0)",
                          "m/s", scene, ["forces.gravity", "layers.thickness"])
    else:
        v = vrel
        if not (math.isfinite(v) and v > 0.0):
            raise ParameterError(f"the impact speed must be a finite number > 0 m/s, got {v!r}")
    r = scene.particles.r_min
    mass = smallest_mass(scene)
    e_pair, e_wall = effective_moduli(scene)
    keys = collision_keys(scene, speed=vrel is None)
    pair = representable(lambda: collision_time(mass / 2.0, r / 2.0, e_pair, v),
                         "the Hertz collision time t_c of eq. 23 between two particles", "s",
                         scene, keys)
    wall = representable(lambda: collision_time(mass, r, e_wall, v),
                         "the Hertz collision time t_c of eq. 23 against a wall", "s",
                         scene, keys)
    return min(pair, wall)


def spring_factor(scene: SceneLike) -> float:
    """How many times faster than the normal Hertz vibration the scene's stiffest history
    spring vibrates (1 without one): the time-step rules of t_c are divided by it
    (docs/model.md §3).

    - Mindlin (``material.tangential = "mindlin"``): at one overlap k_t = 8 G* a against the
      normal tangent stiffness 2 E* a, with a tangential inertia 1 + m r^2 / I = 7/2 times
      smaller than the normal one when the spins move (1 with rotations off):
      sqrt(4 G*/E* x 7/2) = 1.73 for nu = 0.25.
    - sds rolling: the rolling spring turns a sphere on a wall at sqrt(k_roll r^2 / I) =
      sqrt(5 k_roll / (2 m_min)), against the normal pi / t_c.
    """
    mat = scene.material
    factor = 1.0
    inertia = 3.5 if scene.dynamics.rotations else 1.0
    if mat.tangential == "mindlin" and (mat.friction > 0.0 or (mat.wall_friction or 0.0) > 0.0):
        nu, e = mat.poisson, mat.young
        nu_w = mat.poisson if mat.wall_poisson is None else mat.wall_poisson
        e_w = mat.wall_young or mat.young
        for e_j, nu_j in ((e, nu), (e_w, nu_w)):
            g_star = 1.0 / (2.0 * (2.0 - nu) * (1.0 + nu) / e + 2.0 * (2.0 - nu_j) * (1.0 + nu_j) / e_j)
            e_star = effective_modulus(e, nu, e_j, nu_j)
            factor = max(factor, math.sqrt(4.0 * g_star / e_star * inertia))
    if mat.rolling == "sds" and mat.rolling_friction > 0.0 and scene.forces.gravity > 0.0:
        omega = math.sqrt(2.5 * mat.rolling_stiffness / smallest_mass(scene))
        factor = max(factor, omega * scene_collision_time(scene) / math.pi)
    return factor


def hertz_step(scene: SceneLike, vrel: float | None = None) -> float:
    """The Hertz step t_c / 5 of the paper's eq. 23, s, over the :func:`spring_factor`
    of a history law."""
    return scene_collision_time(scene, vrel) / (STEPS_PER_COLLISION * spring_factor(scene))


def drag_step(scene: SceneLike) -> float:
    """m_min / c_fluid, s: half the explicit stability limit 2 m / c of the drag term
    (inf without drag). It rules only for very small particles (r ~ 1e-4 m here)."""
    c = scene.forces.drag
    if c <= 0.0:
        return math.inf
    mass = smallest_mass(scene)
    return representable(lambda: mass / c, "the drag step m_min / c_fluid", "s", scene,
                         ["particles.density", "r_min", "forces.drag"])


def time_step(scene: SceneLike) -> float:
    """The scene's dt, s: the given number, or for ``dt = "auto"`` the Hertz step t_c/5
    of the paper's eq. 23, or the drag step m_min / c_fluid where that is shorter.

    Raises
    ------
    ParameterError
        When a quantity the auto step is made of is not representable
        (:func:`representable`), or a settling stage of ``dynamics.settle_time`` (or
        ``final_settle_time``) at this dt has more steps than double precision counts.
    """
    dyn = scene.dynamics
    if dyn.dt == "auto":
        dt = min(hertz_step(scene), drag_step(scene))
        what = f'dynamics.dt = "auto" (t_c/5 of eq. 23 or m_min / c_fluid) = {dt:g} s'
    else:
        dt = float(dyn.dt)
        what = f"dynamics.dt = {dt:g} s"
    stage = max(dyn.settle_time, dyn.final_settle_time)
    if not math.isfinite(stage / dt):
        raise ParameterError(
            f"{what} makes a settling stage of {stage:g} s (dynamics.settle_time, "
            "dynamics.final_settle_time) infinitely many steps in double precision; use a "
            "larger dynamics.dt or shorter stages")
    return dt


#: Largest dt / t_c accepted before a pack is generated: Algorithm 2 collisions gain
#: energy from 0.315 t_c (xi = 0, workflows/stability); forward Euler is far worse.
MAX_STEP_FRACTION = {"algorithm2": 1.0 / 3.0, "forward-euler": 1.0 / 20.0}


#: The explicit drag term -c v of eq. 4 alone multiplies v by 1 - c dt / m each step:
#: stable for dt <= 2 m / c, i.e. this many drag steps m_min / c (:func:`drag_step`).
DRAG_STEPS_STABLE = 2.0


def check_step(scene: SceneLike, dt: float) -> None:
    """Raise UnstableStepError before a run whose dt is beyond the integrator's stable
    fraction of the Hertz collision time (needs gravity and a layer thickness), or
    beyond the stability limit 2 m_min / c_fluid of the explicit drag term."""
    if scene.forces.gravity > 0.0:
        tc = scene_collision_time(scene)
        factor = spring_factor(scene)
        limit = MAX_STEP_FRACTION[scene.dynamics.integrator] / factor
        spring = (f", over {factor:.2f} for the stiffer history springs of "
                  "material.tangential/rolling") if factor > 1.0 else ""
        if dt > limit * tc:
            raise UnstableStepError(
                f"dynamics.dt = {dt:.3e} s is {dt / tc:.2f} t_c, beyond the stable "
                f"{limit:.3g} t_c of {scene.dynamics.integrator}{spring} (t_c = {tc:.3e} s, "
                f"the paper's eq. 23); the Hertz step is {hertz_step(scene):.3e} s: "
                'use a smaller dynamics.dt or dt = "auto"')
    limit = DRAG_STEPS_STABLE * drag_step(scene)
    if dt > limit:
        raise UnstableStepError(
            f"dynamics.dt = {dt:.3e} s is beyond 2 m_min / c_fluid = {limit:.3e} s, the "
            "stability limit of the explicit drag term of eq. 4 for "
            f"{key_values(scene, ['particles.density', 'r_min', 'forces.drag'])}: use a "
            'smaller dynamics.dt, dt = "auto" or a smaller forces.drag')


def hertz_overlap(force: float, rstar: float, estar: float) -> float:
    """Static Hertz overlap under a normal force, m: F = (4/3) E* sqrt(r*) delta^(3/2)
    (the paper's eq. 7 without damping, docs/model.md §2) solved for delta."""
    return (3.0 * force / (4.0 * estar * math.sqrt(rstar))) ** (2.0 / 3.0)


#: The static overlap under the scene's own load must stay below max_overlap / LOAD_SAFETY.
#: The column load at full density is itself an upper bound: on 2D packs of the paper's
#: example 5.1 with E lowered to 1e7 ... 3e5 Pa (H_d = 0.5 m, h0 = 0.05 m), the largest
#: overlap of the finished pack, force chains included, was 0.6-0.9 of the estimate, and
#: the largest during the run, landing layers included, 1.1 times it where the load
#: rules (more where the impacts do, which the run itself checks).
LOAD_SAFETY = 1.25


def static_overlaps(scene: SceneLike) -> dict[str, float]:
    """Static Hertz overlaps at the bottom of the bed, in units of the smaller radius.

    The bottom particle of a column of height H_d carries about the weight of the column
    of its cross-section at full density, F = rho g H_d pi r^2 (more than the bed's
    weight per particle, since phi < 1; no wall friction). F uses the largest radius;
    the overlap is that of the smallest particle, on the floor (r* = r_min, the wall's
    E*) and under a largest one (r* = r_min r_max / (r_min + r_max), the pair's E*),
    over r_min. For one radius delta / r does not depend on r.

    Returns
    -------
    dict
        ``"pair"`` and ``"wall"``: delta / r_min; ``"force"``: F, N.
    """
    p = scene.particles
    r_lo, r_hi = p.r_min, p.r_max
    g = scene.forces.gravity
    load = ["particles.density", "forces.gravity", "domain.height", "r_max"]
    force = representable(lambda: p.density * g * scene.domain.height * math.pi * r_hi**2,
                          "the column load rho g H_d pi r_max^2", "N", scene, load,
                          zero=True)
    e_pair, e_wall = effective_moduli(scene)
    rstar = representable(lambda: r_lo * r_hi / (r_lo + r_hi),
                          "the reduced radius r_min r_max / (r_min + r_max)", "m", scene,
                          ["r_min", "r_max"])

    def overlap(radius: float, estar: float) -> float:
        # 4 E* sqrt(r*) can underflow to 0 only where the overlap is beyond any bound.
        if force == 0.0:
            return 0.0
        try:
            return hertz_overlap(force, radius, estar) / r_lo
        except ZeroDivisionError:
            return math.inf

    return {"pair": overlap(rstar, e_pair), "wall": overlap(r_lo, e_wall), "force": force}


def check_load(scene: SceneLike) -> None:
    """Raise ParameterError before a run whose own weight presses the contacts beyond
    ``dynamics.max_overlap`` / LOAD_SAFETY (:func:`static_overlaps`): no time step can
    fix that, only stiffer particles or a lighter load."""
    if scene.forces.gravity <= 0.0:
        return
    ov = static_overlaps(scene)
    bound = scene.dynamics.max_overlap
    worst = "pair" if ov["pair"] >= ov["wall"] else "wall"
    if LOAD_SAFETY * ov[worst] <= bound:
        return
    p = scene.particles
    where = ("between two particles" if worst == "pair" else "against the floor")
    young = ("material.young" if worst == "pair"
             else "material.young (and material.wall_young)")
    raise ParameterError(
        f"the load is too heavy for the contact stiffness: the bottom of a {scene.domain.height:g} m "
        f"bed carries about rho g H_d pi r^2 = {ov['force']:.3g} N per particle "
        f"(particles.density = {p.density:g} kg/m^3, forces.gravity = "
        f"{scene.forces.gravity:g} m/s^2), which by Hertz's law (eq. 7) presses a contact "
        f"{where} to a static overlap of {ov[worst]:.3g} r, above dynamics.max_overlap / "
        f"{LOAD_SAFETY:g} = {bound / LOAD_SAFETY:.3g} r (dynamics.max_overlap = {bound:g}, "
        f"safety factor {LOAD_SAFETY:g}). A smaller time step does not help: raise {young}, "
        "or lower the load (particles.density, forces.gravity, domain.height)")


def check_run(scene: SceneLike, dt: float) -> None:
    """The checks before any settling run of a scene at step ``dt`` (the packs, a LAMMPS
    deck): the load (:func:`check_load`), the step (:func:`check_step`), and a settling
    stage of at least one step."""
    check_load(scene)
    check_step(scene, dt)
    if scene.dynamics.settle_time < dt:
        raise ParameterError(
            f"dynamics.settle_time = {scene.dynamics.settle_time:g} s is shorter than the "
            f"step dt = {dt:.3g} s: a settling stage would have no step")
