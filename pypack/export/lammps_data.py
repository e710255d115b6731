"""The LAMMPS data file (``atom_style sphere``; LIGGGHTS's ``granular`` reads it too)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import ParameterError
from .common import PathLike, rows, wrap, write_text


def write_lammps_data(path: PathLike, positions: Any, radii: Any,
                      lateral: Sequence[float] | None, *, density: Any,
                      velocities: Any = None, spins: Any = None, height: float = 0.0,
                      title: str = "", periodic: bool = False,
                      cylinder_radius: float | None = None, atom_types: int = 1
                      ) -> Path:
    """Write particles given as plain arrays as a LAMMPS data file (``atom_style sphere``).

    The one LAMMPS writer of pypack (:func:`to_lammps` writes a Pack with it). ``Atoms #
    sphere`` lines are ``id type diameter density x y z`` (one atom type; SI units, for
    ``units si``), so LAMMPS's mass is ``4/3 pi r^3 density``: pass the density of a
    given mass m as ``m / (4/3 pi r^3)``. The box is x in [0, L], y in [0, B] (3D) and
    the vertical from the floor 0 to the top of the highest particle, or ``height`` if
    higher; 2D particles (x horizontal, y vertical) get z = 0 in a thin z box
    ``[-r_max, r_max]``. With ``velocities``, the ``Velocities`` section follows
    (``id vx vy vz wx wy wz``, m/s and rad/s; in 2D the spin is wz).

    Containers: with ``periodic=True`` the lateral axes (x in 2D; x and y in 3D) are
    periodic with periods L (and B): the box is exactly [0, L) (and [0, B)) there, the
    positions are wrapped into it and every atom line ends with the image flags
    ``ix iy iz`` (the periods a position was shifted by to wrap it; 0 0 0 for positions
    already wrapped, as a periodic pack's are); load it with ``boundary p p f`` (3D) or
    ``boundary p f p`` (2D). With ``cylinder_radius`` R (3D, ``lateral=None``) the
    particles are in a vertical cylinder with its axis through x = y = 0: the box is x
    and y in [-R, R] (the centres lie within R - r of the axis, so the box holds the
    whole container) and a header comment gives R; the curved wall is not in the file
    (``region ... cylinder z 0 0 R ...`` with ``fix wall/gran/region``). The box and
    cylinder files have no image flags.

    Parameters
    ----------
    path : output file
    positions : (N, 2) or (N, 3) float64, m
    radii : (N,) float64, m
    lateral : (dim - 1,) floats, m, or None for a cylinder
        Floor extents (L,) in 2D, (L, B) in 3D (``Domain.lateral``); the periods with
        ``periodic``.
    density : float or (N,) float64, kg/m^3
    velocities : (N, dim) float64, m/s, optional
    spins : (N,) float64 in 2D, (N, 3) in 3D, rad/s, optional
        Written only with ``velocities``; zero if not given.
    height : float, m
        Lowest top of the box (e.g. the domain's H_d).
    title : str
        The file's first line; a generic description if empty.
    periodic : bool
        Periodic lateral axes (a box only).
    cylinder_radius : float, m, optional
        R of a cylindrical container (3D; give ``lateral=None``).
    atom_types : int
        Atom types the header declares (every particle is type 1; LIGGGHTS gives its
        walls type 2).

    Returns
    -------
    Path of the written file

    Raises
    ------
    ParameterError
        If the shapes do not agree (or ``spins`` is given without ``velocities``), or the
        container is inconsistent (a cylinder with ``lateral`` or ``periodic``, or not 3D).
    """
    pos = np.array(positions, dtype=np.float64)
    r = np.asarray(radii, dtype=np.float64).reshape(-1)
    n = r.size
    if cylinder_radius is not None:
        big_r = float(cylinder_radius)
        if lateral is not None or periodic:
            raise ParameterError("a cylinder (cylinder_radius) takes lateral=None and no "
                                 "periodic axes")
        if not big_r > 0.0:
            raise ParameterError(f"cylinder_radius must be > 0 m, got {big_r!r}")
        lat: list[float] = []
        dims = (3,)
    elif lateral is None:
        raise ParameterError("give lateral (L,) or (L, B), or cylinder_radius for a cylinder")
    else:
        lat = [float(v) for v in lateral]
        dims = (len(lat) + 1,)
    if pos.ndim != 2 or pos.shape[0] != n or pos.shape[1] not in dims or dims[0] not in (2, 3):
        what = ("a cylinder is 3D" if cylinder_radius is not None else
                f"{dims[0] - 1} lateral extents")
        raise ParameterError(f"positions must be (N, {dims[0]}) with N = {n} radii and "
                             f"{what}, got shape {pos.shape}")
    dim = pos.shape[1]
    rho = np.broadcast_to(np.asarray(density, dtype=np.float64), (n,)) if n else np.zeros(0)
    if spins is not None and velocities is None:
        raise ParameterError("spins are written only with velocities")
    image = np.zeros((n, 3), dtype=np.int64)
    if periodic:
        for a in range(dim - 1):
            pos[:, a], image[:, a] = wrap(pos[:, a], lat[a])
    xyz = pos if dim == 3 else np.column_stack([pos, np.zeros(n)])
    top = max(float(height), float(np.max(pos[:, -1] + r)) if n else 0.0)
    if cylinder_radius is not None:
        bounds = [(-big_r, big_r), (-big_r, big_r), (0.0, top)]
    elif dim == 2:
        rmax = float(r.max()) if n else (float(height) or 1.0)
        bounds = [(0.0, lat[0]), (0.0, top), (-rmax, rmax)]
    else:
        bounds = [(0.0, lat[0]), (0.0, lat[1]), (0.0, top)]
    ids = np.arange(1, n + 1)
    lines = [title or f"LAMMPS data file: {n} particles, {dim}D (atom_style sphere, units si)",
             ""]
    if cylinder_radius is not None:
        lines += [f"# cylinder: radius R = {big_r!r} m, axis x = y = 0 along z, floor z = 0; "
                  "boundary f f f, the wall is not in the file (region cylinder z 0 0 R ...)",
                  ""]
    elif periodic:
        axes = "x" if dim == 2 else "x y"
        lines += [f"# periodic {axes} (boundary {'p f p' if dim == 2 else 'p p f'}): "
                  f"positions wrapped into the box, image flags ix iy iz", ""]
    lines += [f"{n} atoms", f"{atom_types} atom types", ""]
    for (lo, hi), ax in zip(bounds, "xyz", strict=True):
        lines.append(f"{lo!r} {hi!r} {ax}lo {ax}hi")
    lines += ["", "Atoms # sphere", ""]
    text = "\n".join(lines) + "\n"
    columns = [ids, np.ones(n, dtype=np.int64), 2.0 * r, rho, *xyz.T]
    formats = ["%d", "%d"] + ["%.17g"] * 5
    if periodic:
        columns += list(image.T)
        formats += ["%d"] * 3
    text += rows(columns, formats)
    if velocities is not None:
        v = np.asarray(velocities, dtype=np.float64)
        if v.shape != (n, dim):
            raise ParameterError(f"velocities must be ({n}, {dim}), got shape {v.shape}")
        if dim == 2:
            v = np.column_stack([v, np.zeros(n)])
        w = np.zeros((n, 3))
        if spins is not None:
            s = np.asarray(spins, dtype=np.float64)
            want = (n,) if dim == 2 else (n, 3)
            if s.size != n * (1 if dim == 2 else 3):
                raise ParameterError(f"spins must be {want}, got shape {s.shape}")
            if dim == 2:
                w[:, 2] = s.reshape(n)
            else:
                w[:] = s.reshape(n, 3)
        text += "\nVelocities\n\n" + rows([ids, *v.T, *w.T], ["%d"] + ["%.17g"] * 6)
    return write_text(path, text)
