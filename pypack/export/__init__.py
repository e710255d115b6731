"""Exports of a pack for DEM codes and viewers.

All values in SI units, as in the pack (m, kg/m^3, m/s, rad/s). 2D packs (x horizontal,
y vertical) are written with z = 0.

``export(pack, fmt, path)`` dispatches on the format; :data:`SUFFIXES` gives each
format's file suffix (the main file; the DEM formats write a run script beside it):

- ``lammps``: data file + input script (``pack.data``, ``pack.in``), :func:`to_lammps`;
- ``liggghts``: data file + LIGGGHTS 3.8 script (``pack.data``, ``pack.liggghts``),
  :func:`to_liggghts`, 3D;
- ``yade``: ``x y z r`` text + Yade script (``pack.txt``, ``pack.yade.py``),
  :func:`to_yade`, 3D;
- ``mercury``: MercuryDPM ``.data`` particles, :func:`to_mercury`;
- ``dump``: a LAMMPS text dump for viewers (OVITO), :func:`to_dump`;
- ``vtk``: VTK XML PolyData (ParaView, OVITO), :func:`to_vtk`;
- ``csv``: :func:`to_csv`.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path
from typing import Any

from ..errors import ParameterError
from .common import check_suffix
from .contact import damping_ratio, restitution_coefficient
from .dump import to_dump
from .lammps import LAWS, lammps_input, to_lammps
from .lammps_data import write_lammps_data
from .liggghts import liggghts_input, to_liggghts
from .mercury import to_mercury
from .table import to_csv
from .vtk import to_vtk
from .yade import to_yade, yade_script

__all__ = ["FORMATS", "LAWS", "SUFFIXES", "damping_ratio", "export", "lammps_input",
           "liggghts_input", "restitution_coefficient", "to_csv", "to_dump", "to_lammps",
           "to_liggghts", "to_mercury", "to_vtk", "to_yade", "write_lammps_data",
           "yade_script"]

#: File suffix of each format's main file.
SUFFIXES = {"lammps": ".data", "liggghts": ".data", "yade": ".txt", "mercury": ".data",
            "dump": ".dump", "vtk": ".vtp", "csv": ".csv"}

#: Writers by format name.
FORMATS: dict[str, Callable[..., Path]] = {
    "lammps": to_lammps, "liggghts": to_liggghts, "yade": to_yade, "mercury": to_mercury,
    "dump": to_dump, "vtk": to_vtk, "csv": to_csv}


def export(pack: Any, fmt: str, path: str | os.PathLike[str] | None = None,
           **options: Any) -> Path:
    """Write the pack in format ``fmt`` (one of :data:`FORMATS`).

    Parameters
    ----------
    pack : Pack, or the path of a pack netCDF file
    fmt : str, one of :data:`FORMATS`
    path : output file; default: the netCDF path (or ``pack``) with the format's suffix
        (:data:`SUFFIXES`). Its suffix must be the format's.
    **options : passed to the writer (``velocities``, ``law`` and ``duration`` for
        LAMMPS, ``binary`` for VTK, ...)

    Returns
    -------
    Path of the written (main) file

    Raises
    ------
    ParameterError
        For an unknown format, or a path whose suffix is not the format's.
    """
    if fmt not in FORMATS:
        raise ParameterError(f"format must be one of {', '.join(FORMATS)}, got {fmt!r}")
    if path is None:
        base = Path(os.fspath(pack)) if isinstance(pack, str | os.PathLike) else Path("pack")
        path = base.with_suffix(SUFFIXES[fmt])
    check_suffix(path, fmt, SUFFIXES[fmt])
    return FORMATS[fmt](pack, path, **options)
