"""A pack for LAMMPS: the data file and a complete input script beside it that runs on
from the pack with pypack's scene (``lmp -in pack.in`` in the files' folder)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from .._version import __version__
from ..errors import ParameterError
from ..peer.law import SLIDING_MULTIPLIER, contact_models, lammps_wall_young, wall_and_force_commands
from .common import PathLike, beside, description, load, write_text
from .lammps_data import write_lammps_data
from .settings import RunValues, Sourced, header, run_values

#: The contact laws an exported script can use.
LAWS = ("mindlin", "sliding")

WHY_MINDLIN = [
    "# Tangential law: mindlin (Hertz-Mindlin with a Coulomb limit mu F_n). The paper's law",
    "# (--law sliding) is continuous sliding, mu F_n opposite the sliding velocity, with",
    "# no static friction: a bed at rest creeps under it in any code. With Mindlin's",
    "# tangential spring an exported bed stays at rest.",
]
WHY_SLIDING = [
    "# Tangential law: sliding, the paper's continuous sliding (docs/model.md §2): mu F_n",
    f"# for any sliding speed above mu F_n / ({SLIDING_MULTIPLIER:g} eta_n). It has no static",
    "# friction, so a bed at rest creeps (--law mindlin keeps it at rest).",
]


def check_law(law: str) -> None:
    """Refuse an unknown contact law (ParameterError naming the allowed ones)."""
    if law not in LAWS:
        raise ParameterError(f"--law must be one of {', '.join(LAWS)}, got {law!r}")


def _check_sliding(values: RunValues, law: str) -> None:
    """Refuse the sliding law without normal damping: LAMMPS's linear_nohistory friction
    is a multiple of it."""
    frictional = values.friction.value > 0.0 or values.wall_friction.value > 0.0
    if law == "sliding" and frictional and values.restitution.value == 1.0:
        raise ParameterError("--law sliding needs material.damping > 0: LAMMPS's "
                             "linear_nohistory friction is a multiple of the normal "
                             "damping; use --law mindlin")


def lammps_input(pack: Any, data_name: str, *, law: str = "mindlin",
                 duration: float | None = None, dump_name: str | None = None) -> str:
    """The text of a LAMMPS input that reads ``data_name`` and runs the pack on with its
    scene: walls, material, gravity, drag, time step and skin.

    Parameters
    ----------
    pack : Pack
    data_name : the data file as the script names it (relative to where LAMMPS runs)
    law : ``"mindlin"`` (default) or ``"sliding"`` (the paper's law)
    duration : simulated time of the run, s (default ``dynamics.settle_time``); the
        script's ``duration`` variable, which ``lmp -var duration T`` overrides
    dump_name : the final-state dump the script writes (default: the data file's stem
        with ``.final.dump``)

    Returns
    -------
    str, the script
    """
    check_law(law)
    values = run_values(pack, duration)
    dom = pack.scene.domain
    dim = dom.dimension
    wall_young = Sourced(lammps_wall_young(values.wall_modulus.value, values.poisson.value),
                         "2 (1 - nu^2) E*_wall: LAMMPS's wall modulus is E / (2 (1 - nu^2))")
    material = pack.scene.material
    _check_sliding(values, law)
    pair, wall = contact_models(pack.scene, law)     # the LAMMPS engine's words
    if dom.cylinder:
        where, boundary = f"cylinder R = {dom.radius!r} m, floor z = 0", "f f m"
    elif dom.periodic:
        where = "periodic " + ("x" if dim == 2 else "x and y") + ", floor at 0"
        boundary = "p m p" if dim == 2 else "p p m"
    else:
        where = "box with side walls and floor, no lid"
        boundary = "f m p" if dim == 2 else "f f m"
    dump = dump_name or Path(data_name).with_suffix(".final.dump").name
    sources: list[tuple[str, Sourced | str]] = [
        ("E (pairs)", values.young), ("nu", values.poisson),
        ("e (coeff_restitution)", values.restitution),
        ("mu (pairs)", values.friction),
        ("E (walls)", wall_young), ("  E*_wall", values.wall_modulus),
        ("mu (walls)", values.wall_friction),
        ("x_gamma_t (mindlin)", Sourced(float(material.tangential_damping),
                                        "material.tangential_damping")),
        ("rolling", f'material.rolling = "{material.rolling}"'
         + (" (sds: material.rolling_stiffness, rolling_damping, rolling_friction)"
            if material.rolling == "sds" else "")),
        ("density (in the data file)", values.density),
        ("g", values.gravity), ("c (fix viscous)", values.drag),
        ("timestep", values.dt), ("neighbor skin", values.skin),
        ("duration", values.duration),
        ("boundary " + boundary, f"domain: {where}; the vertical shrink-wraps "
                                 "(m), so no particle is lost above"),
        ("integrator", "dynamics.rotations = " + str(values.rotations).lower()
         + (": nve/sphere" if values.rotations else ": nve, spins stay 0")),
    ]
    lines = [f"# LAMMPS input written by pypack {__version__}: {description(pack)}",
             f"# Run it in the folder of {data_name}: lmp -in <this file> "
             "[-var duration SECONDS]",
             "# Where each value comes from (scene key, or mapping):",
             *header(sources), *(WHY_MINDLIN if law == "mindlin" else WHY_SLIDING)]
    nearfield = pack.scene.forces.nearfield
    if nearfield.alpha1 != 0.0 or nearfield.alpha2 != 0.0:
        lines.append("# NOT carried over: forces.nearfield (eq. 5); this script has no "
                     "near-field force")
    lines += [
        "",
        "units           si",
        f"dimension       {dim}",
        f"boundary        {boundary}",
        "atom_style      sphere",
        "comm_modify     vel yes",
        f"read_data       {data_name}",
        f"neighbor        {values.skin.value!r} bin",
        "neigh_modify    delay 0 every 1 check yes",
        "pair_style      granular",
        f"pair_coeff      * * {pair}",
    ]
    for command in wall_and_force_commands(pack.scene, wall):
        word, _, rest = command.partition(" ")
        lines.append(f"{word:<15} {rest}")
    lines += [
        f"timestep        {values.dt.value!r}",
        f"variable        duration index {values.duration.value!r}",
        "variable        steps equal round(v_duration/dt)",
        "thermo_style    custom step time atoms ke",
        "thermo          ${steps}",
        "run             ${steps}",
        f"write_dump      all custom {dump} id type radius x y z vx vy vz "
        "modify sort id format float %.17g",
    ]
    return "\n".join(lines) + "\n"


def to_lammps(pack: Any, path: PathLike, *, velocities: bool = False, law: str = "mindlin",
              script: bool = True, duration: float | None = None) -> Path:
    """Write a pack as a LAMMPS data file for ``atom_style sphere`` (``units si``) and,
    beside it, an input script (``pack.data`` and ``pack.in``) that runs on from it.

    ``Atoms # sphere`` lines are ``id type diameter density x y z`` (one atom type;
    diameter m, density kg/m^3 = ``particles.density``, so LAMMPS's mass
    ``4/3 pi r^3 density`` is pypack's sphere mass, in 2D too). The box is the domain:
    x in [0, L], y in [0, B] (3D), and the vertical from the floor 0 to the top of the
    highest particle (or H_d if higher). A 2D pack has y vertical and z = 0, in a thin
    z box ``[-r_max, r_max]``. ``velocities=True`` adds the ``Velocities`` section
    (``id vx vy vz wx wy wz``, m/s and rad/s; in 2D the spin is wz). The writer is
    :func:`write_lammps_data`, for particles given as plain arrays.

    A periodic box (``domain.periodic``): the box is exactly [0, L) along x (and
    [0, B) along y in 3D), the pack's positions are already wrapped into it, and every
    atom line ends with the image flags ``0 0 0``. A cylinder (``domain.shape =
    "cylinder"``): the box is x and y in [-R, R] around the axis x = y = 0, and a
    header comment gives R.

    The script (:func:`lammps_input`, ``script=True``) sets ``units si``, the boundary
    and the walls of the container (``fix wall/gran``; a cylinder's with ``region
    cylinder`` and ``fix wall/gran/region``; no lid), pypack's material in ``pair_style
    granular`` (``hertz/material``, the damping ratio as ``coeff_restitution``), gravity,
    drag (``fix viscous``), the time step and the skin, and runs ``duration`` (default
    ``dynamics.settle_time``); a header says where every value came from. ``law =
    "mindlin"`` (default) gives the contacts Mindlin's tangential spring, so a bed at rest
    stays at rest; ``"sliding"`` is the paper's continuous sliding, under which a bed
    creeps. LAMMPS runs it in the files' folder: ``lmp -in pack.in``.

    Parameters
    ----------
    pack : Pack, or the path of a pack netCDF file
    path : output data file (``.data``)
    velocities : bool, also write velocities and spins
    law : ``"mindlin"`` or ``"sliding"``
    script : bool, also write the input script (the data file's name with ``.in``)
    duration : float, s, the script's run (default ``dynamics.settle_time``)

    Returns
    -------
    Path of the data file

    Raises
    ------
    ParameterError
        For an unknown ``law``, or a ``material.damping`` no restitution coefficient
        gives (xi >= sqrt(5/6)).
    """
    pack = load(pack)
    text = lammps_input(pack, Path(path).name, law=law, duration=duration) if script else ""
    out = write_pack_data(pack, path, velocities=velocities)
    if script:
        write_text(beside(path, ".in"), text)
    return out


def write_pack_data(pack: Any, path: PathLike, *, velocities: bool = False,
                    atom_types: int = 1, dialect: str = "LAMMPS") -> Path:
    """The data file of a pack (:func:`write_lammps_data` on its arrays)."""
    dom = pack.scene.domain
    n = len(pack.radii)
    vel = spins = None
    if velocities:
        vel = np.asarray(pack.velocities, dtype=np.float64).reshape(n, dom.dimension)
        spins = pack.spins
    style = "atom_style granular" if dialect == "LIGGGHTS" else "atom_style sphere"
    return write_lammps_data(
        path, pack.positions, pack.radii, None if dom.cylinder else dom.lateral,
        density=pack.scene.particles.density, velocities=vel, spins=spins,
        height=float(dom.height), periodic=bool(dom.periodic),
        cylinder_radius=float(dom.radius) if dom.cylinder else None, atom_types=atom_types,
        title=f"{dialect} data file: {description(pack)} ({style}, units si)")
