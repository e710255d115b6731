"""Closed-form contact quantities (docs/model.md §2-3), used for time steps and messages.

This module knows the scene only as a type: :mod:`pypack.scene` uses it (``Scene.fast``),
not the other way round."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from .errors import ParameterError, UnstableStepError

if TYPE_CHECKING:
    from .scene import Scene

#: Safety factor of the paper: dt <= t_c / 5 (after eq. 23).
STEPS_PER_COLLISION = 5.0


def masses(radii: np.ndarray, density: float) -> np.ndarray:
    """Sphere masses m = rho (4/3) pi r^3, kg (also in 2D: docs/model.md §2)."""
    return density * (4.0 / 3.0) * math.pi * np.asarray(radii, dtype=np.float64) ** 3


def effective_modulus(e_i: float, nu_i: float, e_j: float, nu_j: float) -> float:
    """E* = E_i E_j / (E_j (1 - nu_i^2) + E_i (1 - nu_j^2)), Pa."""
    return e_i * e_j / (e_j * (1.0 - nu_i**2) + e_i * (1.0 - nu_j**2))


def collision_time(mstar: float, rstar: float, estar: float, vrel: float) -> float:
    """Hertz collision time, the paper's eq. 23: 2.87 [(m*)^2 / (r* E*^2 v_rel)]^(1/5), s."""
    return 2.87 * (mstar**2 / (rstar * estar**2 * vrel)) ** 0.2


def impact_speed(scene: Scene) -> float:
    """Impact speed estimated from the fall through one layer, sqrt(2 g h0), m/s."""
    return math.sqrt(2.0 * scene.forces.gravity * scene.layers.thickness)


def scene_collision_time(scene: Scene, vrel: float | None = None) -> float:
    """Shortest Hertz collision time of the scene (smallest particles, pair or wall), s."""
    m = scene.material
    v = impact_speed(scene) if vrel is None else vrel
    if v <= 0.0:
        raise ParameterError(
            'dynamics.dt = "auto" needs an impact speed: forces.gravity and layers.thickness '
            "must be > 0")
    r = scene.particles.r_min
    mass = float(masses(np.array([r]), scene.particles.density)[0])
    e_pair = effective_modulus(m.young, m.poisson, m.young, m.poisson)
    e_wall = effective_modulus(m.young, m.poisson, m.wall_young or m.young,
                               m.poisson if m.wall_poisson is None else m.wall_poisson)
    pair = collision_time(mass / 2.0, r / 2.0, e_pair, v)
    wall = collision_time(mass, r, e_wall, v)
    return min(pair, wall)


def hertz_step(scene: Scene, vrel: float | None = None) -> float:
    """The Hertz step t_c / 5 of the paper's eq. 23, s."""
    return scene_collision_time(scene, vrel) / STEPS_PER_COLLISION


def drag_step(scene: Scene) -> float:
    """m_min / c_fluid, s: half the explicit stability limit 2 m / c of the drag term
    (inf without drag). It rules only for very small particles (r ~ 1e-4 m here)."""
    c = scene.forces.drag
    if c <= 0.0:
        return math.inf
    return float(masses(np.array([scene.particles.r_min]), scene.particles.density)[0]) / c


def time_step(scene: Scene) -> float:
    """The scene's dt, s: the given number, or for ``dt = "auto"`` the Hertz step t_c/5
    of the paper's eq. 23, or the drag step m_min / c_fluid where that is shorter."""
    dt = scene.dynamics.dt
    return min(hertz_step(scene), drag_step(scene)) if dt == "auto" else float(dt)


#: Largest dt / t_c accepted before a pack is generated: Algorithm 2 collisions gain
#: energy from 0.315 t_c (xi = 0, workflows/stability); forward Euler is far worse.
MAX_STEP_FRACTION = {"algorithm2": 1.0 / 3.0, "forward-euler": 1.0 / 20.0}


def check_step(scene: Scene, dt: float) -> None:
    """Raise UnstableStepError before a run whose dt is beyond the integrator's stable
    fraction of the Hertz collision time (needs gravity and a layer thickness)."""
    if scene.forces.gravity <= 0.0:
        return
    tc = scene_collision_time(scene)
    limit = MAX_STEP_FRACTION[scene.dynamics.integrator]
    if dt > limit * tc:
        raise UnstableStepError(
            f"dynamics.dt = {dt:.3e} s is {dt / tc:.2f} t_c, beyond the stable "
            f"{limit:.3g} t_c of {scene.dynamics.integrator} (t_c = {tc:.3e} s, the paper's eq. 23); "
            f'the Hertz step t_c/5 is {tc / STEPS_PER_COLLISION:.3e} s: use a smaller '
            'dynamics.dt or dt = "auto"')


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


def static_overlaps(scene: Scene) -> dict[str, float]:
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
    p, m = scene.particles, scene.material
    r_lo, r_hi = p.r_min, p.r_max
    force = p.density * scene.forces.gravity * scene.domain.height * math.pi * r_hi**2
    e_pair = effective_modulus(m.young, m.poisson, m.young, m.poisson)
    e_wall = effective_modulus(m.young, m.poisson, m.wall_young or m.young,
                               m.poisson if m.wall_poisson is None else m.wall_poisson)
    pair = hertz_overlap(force, r_lo * r_hi / (r_lo + r_hi), e_pair) / r_lo
    wall = hertz_overlap(force, r_lo, e_wall) / r_lo
    return {"pair": pair, "wall": wall, "force": force}


def check_load(scene: Scene) -> None:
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
