"""A pack as CSV."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from .common import PathLike, description, extent, load, rows, write_text


def to_csv(pack: Any, path: PathLike) -> Path:
    """Write the particles as CSV: ``id,x_m,y_m[,z_m],radius_m,layer``.

    Two ``#`` comment lines (the pack and the units) precede the header row; ids are
    1-based, coordinates and radii in m (2D: x horizontal, y vertical), layer 0-based.
    Read it with ``pandas.read_csv(path, comment="#")`` or
    ``numpy.loadtxt(path, delimiter=",", skiprows=3)``.

    Parameters
    ----------
    pack : Pack, or the path of a pack netCDF file
    path : output file

    Returns
    -------
    Path of the written file
    """
    pack = load(pack)
    dom = pack.scene.domain
    dim = dom.dimension
    pos = np.asarray(pack.positions, dtype=np.float64)
    r = np.asarray(pack.radii, dtype=np.float64)
    n = r.size
    layer = np.asarray(pack.layer if getattr(pack, "layer", None) is not None
                       else np.zeros(n), dtype=np.int64)
    axes = "xyz"[:dim]
    header = (f"# {description(pack)}; {extent(dom)}\n"
              f"# units: {', '.join(axes)} and radius in m (suffix _m); id 1-based; "
              "layer 0-based (RSA layer of the particle)\n"
              f"id,{','.join(a + '_m' for a in axes)},radius_m,layer\n")
    body = rows([np.arange(1, n + 1), *pos.T, r, layer],
                 ["%d"] + ["%.17g"] * (dim + 1) + ["%d"], sep=",")
    return write_text(path, header + body)
