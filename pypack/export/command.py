"""The ``pypack export`` command: a pack file, or one pack of a study file, written in a
format of :data:`pypack.export.FORMATS` with the options the command line gives."""

from __future__ import annotations

import argparse
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import ParameterError


def study_pack(path: str, cells: list[str], index: int | None) -> Any:
    """Pack ``index`` of the study cell that the ``KEY=VALUE`` texts name, in a study file
    (:func:`pypack.cell_pack` reads the texts and names the study's cells if none fits)."""
    from ..study import cell_pack

    where: dict[str, Any] = {}
    for item in cells:
        key, sep, text = item.partition("=")
        if not sep or not key:
            raise ParameterError(f"--cell {item!r}: give KEY=VALUE, e.g. --cell rotations=true")
        where[key] = text
    pack = cell_pack(path, pack=index, **where)
    if not np.all(np.isfinite(pack.positions)):
        raise ParameterError(f"{path}: pack {index} of the cell {where} was not finished")
    return pack


def run_export(args: argparse.Namespace, wrote: Callable[[Path, str], None]) -> Path:
    """Run ``pypack export`` with its parsed arguments; ``wrote(path, what)`` reports the
    file written."""
    from ..files.durable import check_output
    from ..packing.records import Pack
    from . import SUFFIXES, export

    if args.cell or args.pack_index is not None:
        pack = study_pack(args.pack, args.cell or [], args.pack_index)
    else:
        try:
            pack = Pack.from_netcdf(args.pack)
        except ParameterError as exc:
            if "this is a pypack study file" not in str(exc):
                raise
            raise ParameterError(
                f"{args.pack}: this is a pypack study file; export one of its packs with "
                "--cell KEY=VALUE (one per sweep) and --pack I, or summarise it with "
                "`pypack report`") from None
    out = args.output or str(Path(args.pack).with_suffix(SUFFIXES[args.format]))
    options: dict[str, Any] = {}
    if args.format in ("lammps", "liggghts", "mercury"):
        options["velocities"] = not args.no_velocities and pack.velocities is not None
    if args.format == "lammps":
        options["law"] = args.law
    if args.duration is not None and args.format in ("lammps", "liggghts", "yade"):
        options["duration"] = args.duration
    check_output(out, inputs=[args.pack], size=400 * pack.radii.size + 8192)
    path = export(pack, args.format, out, **options)
    wrote(path, f"{args.format}, {pack.radii.size} particles")
    return path
