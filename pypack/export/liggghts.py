"""A pack for LIGGGHTS 3.8: the data file (``atom_style granular``) and an input script
beside it with pypack's scene, mesh-free primitive walls (``pack.data``, ``pack.liggghts``)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from .._version import __version__
from .common import PathLike, beside, description, flat_container, load, write_text
from .lammps import WHY_MINDLIN, write_pack_data
from .settings import header, run_values

#: Suffix of the LIGGGHTS input script written beside the data file.
SCRIPT_SUFFIX = ".liggghts"


def liggghts_input(pack: Any, data_name: str, *, duration: float | None = None,
                   dump_name: str | None = None) -> str:
    """The text of a LIGGGHTS 3.8 input that reads ``data_name`` and runs the pack on:
    ``pair gran model hertz tangential history`` (Hertz-Mindlin with a Coulomb limit),
    the material as ``fix property/global`` per atom type (type 1 the particles, type 2
    the walls), the walls as ``fix wall/gran ... primitive`` planes (a cylinder as
    ``zcylinder``), gravity, drag, time step and skin. 3D packs only.

    Raises
    ------
    ParameterError
        For a 2D pack, or a damping with no restitution coefficient.
    """
    flat_container(pack, "liggghts")
    v = run_values(pack, duration)
    dom = pack.scene.domain
    e, mu, mu_w = v.restitution.value, v.friction.value, v.wall_friction.value
    boundary = "p p m" if dom.periodic else "f f m"
    dump = dump_name or Path(data_name).with_suffix(".final.dump").name
    model = "model hertz tangential history"
    limit = " limitForce on"
    lines = [
        f"# LIGGGHTS input written by pypack {__version__}: {description(pack)}",
        f"# Run it in the folder of {data_name}: liggghts -in <this file> "
        "[-var duration SECONDS]",
        "# Atom type 1: the particles; type 2: the walls. Where each value comes from:",
        *header([("youngsModulus 1", v.young), ("youngsModulus 2 (walls)", v.wall_young),
                 ("poissonsRatio 1", v.poisson), ("poissonsRatio 2", v.wall_poisson),
                 ("coefficientRestitution", v.restitution),
                 ("coefficientFriction 1-1", v.friction),
                 ("coefficientFriction 1-2", v.wall_friction),
                 ("density (in the data file)", v.density), ("g", v.gravity),
                 ("c (fix viscous)", v.drag), ("timestep", v.dt),
                 ("neighbor skin", v.skin), ("duration", v.duration),
                 ("boundary " + boundary, "domain; the vertical shrink-wraps (m)")]),
        *WHY_MINDLIN,
        "# LIGGGHTS's hertz damping is LAMMPS's coeff_restitution form: the same e.",
        "",
        "atom_style      granular",
        "atom_modify     map array",
        f"boundary        {boundary}",
        "newton          off",
        "communicate     single vel yes",
        "units           si",
        f"read_data       {data_name}",
        f"neighbor        {v.skin.value!r} bin",
        "neigh_modify    delay 0",
        f"fix             m1 all property/global youngsModulus peratomtype {v.young.value!r} "
        f"{v.wall_young.value!r}",
        f"fix             m2 all property/global poissonsRatio peratomtype "
        f"{v.poisson.value!r} {v.wall_poisson.value!r}",
        f"fix             m3 all property/global coefficientRestitution peratomtypepair 2 "
        f"{e!r} {e!r} {e!r} {e!r}",
        f"fix             m4 all property/global coefficientFriction peratomtypepair 2 "
        f"{mu!r} {mu_w!r} {mu_w!r} {mu_w!r}",
        f"pair_style      gran {model}{limit}",
        "pair_coeff      * *",
        f"timestep        {v.dt.value!r}",
        f"fix             floor all wall/gran {model} primitive type 2 zplane 0.0{limit}",
    ]
    if dom.cylinder:
        lines.append(f"fix             side all wall/gran {model} primitive type 2 "
                     f"zcylinder {float(dom.radius)!r} 0.0 0.0{limit}")
    elif not dom.periodic:
        for name, axis, hi in (("x0", "x", None), ("x1", "x", dom.lateral[0]),
                               ("y0", "y", None), ("y1", "y", dom.lateral[1])):
            lines.append(f"fix             wall{name} all wall/gran {model} primitive type 2 "
                         f"{axis}plane {0.0 if hi is None else hi!r}{limit}")
    lines.append(f"fix             gravity all gravity {v.gravity.value!r} vector 0.0 0.0 -1.0")
    if v.drag.value > 0.0:
        lines.append(f"fix             drag all viscous {v.drag.value!r}")
        push = [v.drag.value * c for c in v.fluid_velocity]
        if any(push):
            lines.append("fix             stream all addforce "
                         + " ".join(repr(p) for p in push))
    lines += [
        f"fix             integrate all {'nve/sphere' if v.rotations else 'nve'}",
        f"variable        duration index {v.duration.value!r}",
        "variable        steps equal round(v_duration/dt)",
        "thermo_style    custom step time atoms ke",
        "thermo          ${steps}",
        "run             ${steps}",
        f"write_dump      all custom {dump} id type radius x y z vx vy vz modify sort id",
    ]
    return "\n".join(lines) + "\n"


def to_liggghts(pack: Any, path: PathLike, *, velocities: bool = False,
                duration: float | None = None) -> Path:
    """Write a 3D pack for LIGGGHTS 3.8: the data file (two atom types: 1 the particles,
    2 the walls' material) and beside it the input script :func:`liggghts_input`
    (``pack.data`` and ``pack.liggghts``); run it as ``liggghts -in pack.liggghts`` in
    the files' folder.

    Parameters
    ----------
    pack : Pack, or the path of a pack netCDF file
    path : output data file (``.data``)
    velocities : bool, also write velocities and spins
    duration : float, s, the script's run (default ``dynamics.settle_time``)

    Returns
    -------
    Path of the data file
    """
    pack = load(pack)
    text = liggghts_input(pack, Path(path).name, duration=duration)
    out = write_pack_data(pack, path, velocities=velocities, atom_types=2,
                          dialect="LIGGGHTS")
    write_text(beside(path, SCRIPT_SUFFIX), text)
    return out
