"""Shared pieces of :mod:`pypack.analysis`: the contact tolerance and input handling."""

from __future__ import annotations

import math
from typing import Any, Literal

import numpy as np

from ..errors import ParameterError

#: Default contact tolerance, relative: i and j touch when
#: ``|x_j - x_i| - (r_i + r_j) <= CONTACT_TOLERANCE * min(r_i, r_j)``.
#: A settled pack (paper example 5.1) has overlaps delta/r of about 5e-4 (median) and
#: at most ~2e-3; gaps below the overlap scale are contacts that open and close with the
#: residual elastic oscillation. Between 3e-4 and 3e-3 the mean coordination of that
#: example changes by about 1 %, beyond 1e-2 it grows steadily as near-misses join.
CONTACT_TOLERANCE = 1.0e-3

#: Neighbour rules of the bond-order parameters (see :mod:`pypack.analysis.neighbours`).
NeighbourRule = Literal["nearest", "cutoff", "contacts"]


def as_arrays(positions: Any, radii: Any) -> tuple[np.ndarray, np.ndarray]:
    """Checked positions (N, dim) float64 and radii (N,) float64 (a scalar broadcasts)."""
    pos = np.asarray(positions, dtype=np.float64)
    if pos.ndim != 2 or pos.shape[1] not in (2, 3):
        raise ParameterError(f"positions must have shape (N, 2) or (N, 3), got {pos.shape}")
    r = np.array(np.broadcast_to(np.asarray(radii, dtype=np.float64), (pos.shape[0],)))
    if not (np.all(np.isfinite(pos)) and np.all(np.isfinite(r)) and np.all(r >= 0.0)):
        raise ParameterError("positions must be finite and radii finite and >= 0")
    return pos, r


def particles(pack: Any, radii: Any, scene: Any) -> tuple[np.ndarray, np.ndarray, Any]:
    """(positions (N, dim), radii (N,), domain or None) from a Pack or arrays.

    Parameters
    ----------
    pack : Pack, or positions (N, dim) float64, m
    radii : (N,) float64, m, with positions; None for a Pack
    scene : Scene or Domain or None; a Pack's own scene when None

    Returns
    -------
    tuple of positions, radii and the domain (None when there is no scene)
    """
    if radii is None:
        if not (hasattr(pack, "positions") and hasattr(pack, "radii")):
            raise ParameterError("give a Pack, or positions (N, dim) and radii (N,) arrays")
        pos, r = pack.positions, pack.radii
        if scene is None:
            scene = getattr(pack, "scene", None)
    else:
        pos, r = pack, radii
    pos, r = as_arrays(pos, r)
    domain = as_domain(scene)
    if domain is not None and int(domain.dimension) != pos.shape[1]:
        raise ParameterError(f"the scene is {domain.dimension}D but positions are "
                             f"{pos.shape[1]}D")
    return pos, r, domain


def as_domain(scene: Any) -> Any:
    """The domain of a Scene, or a Domain (or None) unchanged."""
    return getattr(scene, "domain", scene)


def check_tolerance(tolerance: Any) -> float:
    """The contact tolerance as a float, or a ParameterError."""
    if not (isinstance(tolerance, int | float) and math.isfinite(tolerance)):
        raise ParameterError(f"tolerance must be a finite number, got {tolerance!r}")
    return float(tolerance)


def wall_names(dim: int) -> tuple[str, ...]:
    """Names of the walls in the column order of the wall contacts."""
    return ("x=0", "x=L", "floor") if dim == 2 else ("x=0", "x=L", "y=0", "y=B", "floor")


def wall_normals(dim: int) -> np.ndarray:
    """(n_walls, dim) outward unit normals (from the particle towards each wall)."""
    names = wall_names(dim)
    normals = np.zeros((len(names), dim))
    normals[0, 0], normals[1, 0], normals[-1, dim - 1] = -1.0, 1.0, -1.0
    if dim == 3:
        normals[2, 1], normals[3, 1] = -1.0, 1.0
    return normals
