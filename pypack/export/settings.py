"""The values an exported run script takes from the scene, each with where it came from
(a scene key or a mapping), for the scripts' headers."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..scene.physics import effective_modulus, time_step
from .contact import restitution_coefficient, wall_modulus


@dataclass(frozen=True)
class Sourced:
    """A value and the scene key or mapping it came from."""

    value: float
    source: str


@dataclass(frozen=True)
class RunValues:
    """What a DEM code needs of the scene to run on from the pack, SI units.

    Attributes
    ----------
    dimension : 2 or 3
    young, poisson : E and nu of the particles (Pa, -)
    pair_modulus, wall_modulus : E* of eq. 8 between two particles, and a particle and a
        wall (Pa)
    wall_young, wall_poisson : the walls' E and nu (Pa, -; the particles' where unset)
    restitution : e of the normal damping (:func:`restitution_coefficient`)
    friction, wall_friction : mu_d between particles and at the walls
    density : rho (kg/m^3)
    gravity, drag : g (m/s^2) and c_fluid (N s/m)
    fluid_velocity : v_fluid (m/s), dimension components
    dt, skin, duration : the step (s), the neighbour skin (m) and the run's duration (s)
    rotations : whether spins are integrated
    """

    dimension: int
    young: Sourced
    poisson: Sourced
    pair_modulus: Sourced
    wall_modulus: Sourced
    wall_young: Sourced
    wall_poisson: Sourced
    restitution: Sourced
    friction: Sourced
    wall_friction: Sourced
    density: Sourced
    gravity: Sourced
    drag: Sourced
    fluid_velocity: tuple[float, ...]
    dt: Sourced
    skin: Sourced
    duration: Sourced
    rotations: bool


def run_values(pack: Any, duration: float | None = None) -> RunValues:
    """The scene's values for an exported run of ``pack`` (``duration``: the run's
    simulated time, default ``dynamics.settle_time``).

    Raises
    ------
    ParameterError
        If ``material.damping`` has no restitution coefficient
        (:func:`~pypack.export.contact.restitution_coefficient`).
    """
    scene = pack.scene
    m, f, dyn = scene.material, scene.forces, scene.dynamics
    xi = float(m.damping)
    e = restitution_coefficient(xi)
    wall_e = m.young if m.wall_young is None else m.wall_young
    wall_nu = m.poisson if m.wall_poisson is None else m.wall_poisson
    wall_mu = m.friction if m.wall_friction is None else m.wall_friction
    r_max = float(np.max(pack.radii)) if len(pack.radii) else float(scene.particles.r_max)
    if dyn.dt == "auto":
        dt = Sourced(time_step(scene), 'dynamics.dt = "auto": t_c/5 of eq. 23 for the '
                                       "smallest particles, or m_min / c_fluid if shorter")
    else:
        dt = Sourced(float(dyn.dt), "dynamics.dt")
    run = (Sourced(float(duration), "given to the export") if duration is not None else
           Sourced(float(dyn.settle_time), "dynamics.settle_time"))
    q = xi / math.sqrt(5.0 / 6.0)
    return RunValues(
        dimension=scene.domain.dimension,
        young=Sourced(float(m.young), "material.young"),
        poisson=Sourced(float(m.poisson), "material.poisson"),
        pair_modulus=Sourced(effective_modulus(m.young, m.poisson, m.young, m.poisson),
                             "E* of eq. 8, E / (2 (1 - nu^2))"),
        wall_modulus=Sourced(wall_modulus(m.young, m.poisson, m.wall_young, m.wall_poisson),
                             "E* of eq. 8 from material.young, poisson, wall_young, "
                             "wall_poisson"),
        wall_young=Sourced(float(wall_e), "material.wall_young" if m.wall_young is not None
                           else "material.wall_young = material.young"),
        wall_poisson=Sourced(float(wall_nu), "material.wall_poisson"
                             if m.wall_poisson is not None
                             else "material.wall_poisson = material.poisson"),
        restitution=Sourced(e, f"material.damping xi = {xi:g}: e = exp(-pi q / sqrt(1 - "
                               f"q^2)), q = xi / sqrt(5/6) = {q:.6g} (the same damping "
                               "force, docs/clients.md)"),
        friction=Sourced(float(m.friction), "material.friction"),
        wall_friction=Sourced(float(wall_mu), "material.wall_friction"
                              if m.wall_friction is not None
                              else "material.wall_friction = material.friction"),
        density=Sourced(float(scene.particles.density), "particles.density"),
        gravity=Sourced(float(f.gravity), "forces.gravity"),
        drag=Sourced(float(f.drag), "forces.drag"),
        fluid_velocity=tuple(float(v) for v in f.fluid_velocity),
        dt=dt,
        skin=Sourced(float(dyn.skin) * r_max, f"dynamics.skin = {dyn.skin:g} times the "
                                              f"largest radius {r_max:g} m"),
        duration=run,
        rotations=bool(dyn.rotations),
    )


def header(lines: list[tuple[str, Sourced | str]], comment: str = "#") -> list[str]:
    """Aligned ``# name = value   <- source`` lines."""
    out = []
    for name, item in lines:
        if isinstance(item, Sourced):
            text = f"{name} = {item.value!r}"
            out.append(f"{comment}   {text:<40s} <- {item.source}")
        else:
            out.append(f"{comment}   {name:<40s} <- {item}")
    return out
