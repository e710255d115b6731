"""A pack for MercuryDPM: its ``.data`` restart layout of particles."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from .common import PathLike, particles, rows, write_text


def to_mercury(pack: Any, path: PathLike, *, velocities: bool = True) -> Path:
    """Write a pack in MercuryDPM's ``.data`` layout (3D form).

    The first line is ``N t xmin ymin zmin xmax ymax zmax`` (t = 0; the box of the
    container: [0, L] x [0, B] or [-R, R]^2 for a cylinder, and the floor 0 to the top
    of the highest particle or H_d); then one line per particle,
    ``x y z vx vy vz r alpha beta gamma wx wy wz info``: position (m), velocity (m/s),
    radius (m), orientation angles (0), spin (rad/s) and ``info`` = 0. A 2D pack is
    written in the same 3D form with z = 0, vz = 0 and its spin as wz; the z range is
    [-r_max, r_max]. MercuryDPM's walls and material are not in the file: set them in
    the driver (``InfiniteWall`` at the box faces, no lid).

    Parameters
    ----------
    pack : Pack, or the path of a pack netCDF file
    path : output file (``.data``)
    velocities : bool, write the pack's velocities and spins (else zeros)

    Returns
    -------
    Path of the written file
    """
    pack, pos, r = particles(pack)
    dom = pack.scene.domain
    dim = dom.dimension
    n = r.size
    vel, spin = np.zeros((n, 3)), np.zeros((n, 3))
    if velocities and pack.velocities is not None:
        vel[:, :dim] = np.asarray(pack.velocities, dtype=np.float64).reshape(n, dim)
    if velocities and pack.spins is not None:
        s = np.asarray(pack.spins, dtype=np.float64)
        if dim == 2:
            spin[:, 2] = s.reshape(n)
        else:
            spin[:] = s.reshape(n, 3)
    top = max(float(dom.height), float(np.max(pos[:, dim - 1] + r)) if n else 0.0)
    rmax = float(r.max()) if n else 0.0
    if dom.cylinder:
        lo, hi = [-float(dom.radius)] * 2 + [0.0], [float(dom.radius)] * 2 + [top]
    elif dim == 3:
        lo, hi = [0.0, 0.0, 0.0], [float(dom.lateral[0]), float(dom.lateral[1]), top]
    else:
        lo, hi = [0.0, 0.0, -rmax], [float(dom.lateral[0]), top, rmax]
    head = " ".join([str(n), "0", *(repr(v) for v in lo + hi)]) + "\n"
    zeros = np.zeros(n)
    body = rows([*pos.T, *vel.T, r, zeros, zeros, zeros, *spin.T, zeros.astype(np.int64)],
                ["%.17g"] * 13 + ["%d"])
    return write_text(path, head + body)
