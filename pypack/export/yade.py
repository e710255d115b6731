"""A pack for Yade: the spheres as ``x y z r`` text that ``yade.ymport.text`` reads, and
a Yade script beside it (``pack.txt``, ``pack.yade.py``) with the scene's material and
walls."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from .._version import __version__
from ..errors import ParameterError
from .common import PathLike, description, flat_container, load, rows, write_text
from .settings import header, run_values

#: Suffix of the Yade script written beside the sphere file.
SCRIPT_SUFFIX = ".yade.py"
#: Facets of the polygon that stands for a cylinder's wall.
CYLINDER_FACETS = 180


def yade_wall_young(wall_modulus: float, young: float, poisson: float,
                    wall_poisson: float) -> float | None:
    """The wall E that gives Yade's wall contacts pypack's stiffness, or None if none does.

    Yade's ``Ig2_Wall_Sphere_ScGeom`` gives the wall the sphere's radius, so its Hertz
    contact has r* = r/2 where pypack's has r: the same stiffness needs E* sqrt(2) times
    pypack's wall E*, from E and nu of the particle and the wall (eq. 8)."""
    target = math.sqrt(2.0) * wall_modulus
    rest = 1.0 / target - (1.0 - poisson * poisson) / young
    return (1.0 - wall_poisson * wall_poisson) / rest if rest > 0.0 else None


def yade_script(pack: Any, spheres_name: str, *, duration: float | None = None) -> str:
    """The text of a Yade script that loads ``spheres_name`` with the scene's material
    (``FrictMat``: young, poisson, friction angle atan(mu), density), the container's walls
    (box: ``utils.wall`` planes; cylinder: a polygon of facets circumscribing the circle,
    and the floor), Hertz-Mindlin contacts with the restitution coefficient of
    ``material.damping``, gravity and drag, and runs ``duration`` (or the time given as
    its first argument); it writes ``<spheres>.final.txt`` (``x y z r`` per sphere).

    Raises
    ------
    ParameterError
        For a 2D or periodic pack, or a damping with no restitution coefficient.
    """
    flat_container(pack, "yade")
    dom = pack.scene.domain
    if dom.periodic:
        raise ParameterError("format yade takes a box with walls or a cylinder: Yade's "
                             "periodic cell cannot hold the floor (an infinite wall); "
                             "export a periodic pack with --format lammps or liggghts")
    v = run_values(pack, duration)
    wall_e = yade_wall_young(v.wall_modulus.value, v.young.value, v.poisson.value,
                             v.wall_poisson.value)
    wall_note = ("sqrt(2) E*_wall: Yade's wall contact has r* = r/2, pypack's r"
                 if wall_e is not None else
                 "material.wall_young (no E gives sqrt(2) E*_wall: wall contacts stiffer "
                 "in pypack)")
    wall_e = v.wall_young.value if wall_e is None else wall_e
    final = Path(spheres_name).with_suffix(".final.txt").name
    lines = [
        f"# Yade script written by pypack {__version__}: {description(pack)}",
        f"# Run it in the folder of {spheres_name}: yade -n -x <this file> [SECONDS]",
        "# Where each value comes from:",
        *header([("young", v.young), ("poisson", v.poisson),
                 ("frictionAngle = atan(mu)", v.friction),
                 ("wall young", type(v.young)(wall_e, wall_note)),
                 ("wall poisson", v.wall_poisson),
                 ("wall frictionAngle = atan(mu_w)", v.wall_friction),
                 ("density", v.density), ("en", v.restitution), ("g", v.gravity),
                 ("c (drag, PyRunner)", v.drag), ("O.dt", v.dt),
                 ("duration", v.duration)]),
        "# Hertz-Mindlin (Ip2_FrictMat_FrictMat_MindlinPhys): a static tangential spring, so",
        "# the bed stays at rest (the paper's continuous sliding would creep). Yade takes",
        "# the smaller friction angle of two materials at a contact.",
    ]
    if dom.cylinder:
        lines.append(f"# The cylinder's wall is a polygon of {CYLINDER_FACETS} facets "
                     "whose sides touch the circle R from outside.")
    lines += [
        "import math",
        "import sys",
        "",
        "from yade import geom, ymport",
        "",
        f"DURATION = float(sys.argv[1]) if len(sys.argv) > 1 else {v.duration.value!r}",
        f"grains = O.materials.append(FrictMat(young={v.young.value!r}, "
        f"poisson={v.poisson.value!r}, frictionAngle=math.atan({v.friction.value!r}), "
        f"density={v.density.value!r}, label='grains'))",
        f"walls = O.materials.append(FrictMat(young={wall_e!r}, "
        f"poisson={v.wall_poisson.value!r}, "
        f"frictionAngle=math.atan({v.wall_friction.value!r}), density={v.density.value!r}, "
        "label='walls'))",
        f"spheres = O.bodies.append(ymport.text({spheres_name!r}, material=grains))",
    ]
    if not v.rotations:
        lines.append("for i in spheres:\n    O.bodies[i].state.blockedDOFs = 'XYZ'")
    lines.append("O.bodies.append(utils.wall(0.0, axis=2, sense=1, material=walls))")
    if dom.cylinder:
        radius = float(dom.radius) / math.cos(math.pi / CYLINDER_FACETS)
        height = 2.0 * max(float(dom.height), float(np.max(pack.positions[:, 2]
                                                             + pack.radii)))
        lines.append(f"O.bodies.append(geom.facetCylinder((0.0, 0.0, {height / 2!r}), "
                     f"{radius!r}, {height!r}, segmentsNumber={CYLINDER_FACETS}, "
                     "wallMask=4, material=walls))")
    elif not dom.periodic:
        lines += [f"O.bodies.append(utils.wall({pos!r}, axis={axis}, sense={sense}, "
                  "material=walls))"
                  for axis, pos, sense in ((0, 0.0, 1), (0, float(dom.lateral[0]), -1),
                                           (1, 0.0, 1), (1, float(dom.lateral[1]), -1))]
    drag = v.drag.value
    lines += [
        "",
        "def drag():",
        "    for i in spheres:",
        f"        O.forces.addF(i, -{drag!r} * (O.bodies[i].state.vel - "
        f"Vector3{tuple(v.fluid_velocity)!r}))",
        "",
        "O.engines = [",
        "    ForceResetter(),",
        "    InsertionSortCollider([Bo1_Sphere_Aabb(), Bo1_Wall_Aabb(), Bo1_Facet_Aabb()]),",
        "    InteractionLoop(",
        "        [Ig2_Sphere_Sphere_ScGeom(), Ig2_Wall_Sphere_ScGeom(), "
        "Ig2_Facet_Sphere_ScGeom()],",
        f"        [Ip2_FrictMat_FrictMat_MindlinPhys(en={v.restitution.value!r}, "
        f"es={v.restitution.value!r})],",
        "        [Law2_ScGeom_MindlinPhys_Mindlin()]),",
        *(["    PyRunner(command='drag()', iterPeriod=1),"] if drag > 0.0 else []),
        f"    NewtonIntegrator(gravity=(0.0, 0.0, -{v.gravity.value!r}), damping=0.0),",
        "]",
        f"O.dt = {v.dt.value!r}",
        "O.run(int(round(DURATION / O.dt)), True)",
        f"with open({final!r}, 'w') as out:",
        "    for i in spheres:",
        "        b = O.bodies[i]",
        "        p = b.state.pos",
        "        out.write('%.17g %.17g %.17g %.17g\\n' % (p[0], p[1], p[2], b.shape.radius))",
        "print('pypack export: %d spheres, %d steps, t = %g s' % (len(spheres), O.iter, O.time))",
    ]
    return "\n".join(lines) + "\n"


def script_path(path: PathLike) -> Path:
    """The Yade script beside the sphere file: ``pack.txt`` -> ``pack.yade.py``."""
    return Path(path).with_name(Path(path).stem + SCRIPT_SUFFIX)


def to_yade(pack: Any, path: PathLike, *, duration: float | None = None) -> Path:
    """Write a 3D pack for Yade: ``x y z r`` lines (m) that ``ymport.text`` reads, and
    beside it the script :func:`yade_script` (``pack.txt`` and ``pack.yade.py``); run it
    as ``yade -n -x pack.yade.py`` in the files' folder.

    Parameters
    ----------
    pack : Pack, or the path of a pack netCDF file
    path : output sphere file (``.txt``)
    duration : float, s, the script's run (default ``dynamics.settle_time``)

    Returns
    -------
    Path of the sphere file
    """
    pack = load(pack)
    script = yade_script(pack, Path(path).name, duration=duration)
    pos = np.asarray(pack.positions, dtype=np.float64)
    text = f"# {description(pack)}\n# x y z r, m\n" + rows(
        [*pos.T, np.asarray(pack.radii, dtype=np.float64)], ["%.17g"] * 4)
    out = write_text(path, text)
    write_text(script_path(path), script)
    return out
