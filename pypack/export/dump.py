"""A LAMMPS text dump of a pack: the viewers' format (OVITO detects it and reads which
box faces are walls)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from .common import PathLike, particles, rows, write_text


def to_dump(pack: Any, path: PathLike) -> Path:
    """Write a pack as one frame of a LAMMPS text dump (``.dump``).

    ``ITEM: TIMESTEP`` 0, ``ITEM: NUMBER OF ATOMS``, ``ITEM: BOX BOUNDS`` with the
    boundary of each axis (``ff ff ff`` for a walled box or a cylinder, ``pp pp ff`` for
    a periodic box; 2D: ``ff ff ff`` or ``pp ff ff`` with z = 0 in [-r_max, r_max], so
    that no particle meets its own image across z), then ``ITEM: ATOMS id
    type x y z radius`` (+ ``vx vy vz`` when the pack has velocities, + ``layer``, the
    0-based RSA layer, when it has one). OVITO reads the radius column as the particle
    radius and the ``ff`` faces as non-periodic, so no pair is counted across opposite
    walls. The box: [0, L] x [0, B] (or [-R, R]^2 for a cylinder) and the floor 0 to the
    top of the highest particle or H_d.

    Parameters
    ----------
    pack : Pack, or the path of a pack netCDF file
    path : output file (``.dump``)

    Returns
    -------
    Path of the written file
    """
    pack, pos, r = particles(pack)
    dom = pack.scene.domain
    dim = dom.dimension
    n = r.size
    top = max(float(dom.height), float(np.max(pos[:, dim - 1] + r)) if n else 0.0)
    rmax = float(r.max()) if n else 1.0
    lateral = "pp" if dom.periodic else "ff"
    if dom.cylinder:
        bounds = [(-float(dom.radius), float(dom.radius))] * 2 + [(0.0, top)]
        flags = ["ff", "ff", "ff"]
    elif dim == 3:
        bounds = [(0.0, float(dom.lateral[0])), (0.0, float(dom.lateral[1])), (0.0, top)]
        flags = [lateral, lateral, "ff"]
    else:
        bounds = [(0.0, float(dom.lateral[0])), (0.0, top), (-rmax, rmax)]
        flags = [lateral, "ff", "ff"]
    names = ["id", "type", "x", "y", "z", "radius"]
    columns = [np.arange(1, n + 1), np.ones(n, dtype=np.int64), *pos.T, r]
    formats = ["%d", "%d"] + ["%.17g"] * 4
    if getattr(pack, "velocities", None) is not None:
        vel = np.zeros((n, 3))
        vel[:, :dim] = np.asarray(pack.velocities, dtype=np.float64).reshape(n, dim)
        names += ["vx", "vy", "vz"]
        columns += list(vel.T)
        formats += ["%.17g"] * 3
    if getattr(pack, "layer", None) is not None:
        names.append("layer")
        columns.append(np.asarray(pack.layer, dtype=np.int64))
        formats.append("%d")
    head = ["ITEM: TIMESTEP", "0", "ITEM: NUMBER OF ATOMS", str(n),
            "ITEM: BOX BOUNDS " + " ".join(flags),
            *(f"{lo!r} {hi!r}" for lo, hi in bounds), "ITEM: ATOMS " + " ".join(names)]
    return write_text(path, "\n".join(head) + "\n" + rows(columns, formats))
