"""Shared pieces of :mod:`pypack.analysis`: the contact tolerance, input handling, the
walls of each container and the periodic axes (minimum images)."""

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


def periods(domain: Any, dim: int, period: Any = None) -> np.ndarray | None:
    """(dim,) periods of the axes, 0 for an open axis, or None when none is periodic.

    An explicit ``period`` (one length >= 0 per axis) wins; otherwise a periodic box's
    lateral axes have the periods L (and B in 3D) and the vertical axis is open.
    """
    if period is not None:
        p = np.asarray(period, dtype=np.float64).reshape(-1)
        if p.size != dim or not np.all(np.isfinite(p)) or np.any(p < 0.0):
            raise ParameterError(f"period must be {dim} finite lengths >= 0 m (0: an open "
                                 f"axis), got {period!r}")
        return p if np.any(p > 0.0) else None
    if domain is None or getattr(domain, "cylinder", False) or not getattr(
            domain, "periodic", False):
        return None
    p = np.zeros(dim)
    p[: dim - 1] = domain.lateral
    return p


def minimum_image(vec: np.ndarray, period: np.ndarray | None) -> np.ndarray:
    """Separation vectors folded to their minimum images along the periodic axes."""
    if period is None:
        return vec
    on = period > 0.0
    p = np.where(on, period, 1.0)
    return np.where(on, vec - p * np.round(vec / p), vec)


def wrap(pos: np.ndarray, period: np.ndarray | None) -> np.ndarray:
    """Positions taken into [0, period) along the periodic axes (a copy)."""
    if period is None:
        return pos.copy()
    on = period > 0.0
    p = np.where(on, period, 1.0)
    out = np.where(on, np.mod(pos, p), pos)
    return np.where(on & (out >= p), 0.0, out)          # mod may round up to the period


def wall_names(domain: Any) -> tuple[str, ...]:
    """Names of the walls in the column order of the wall contacts.

    A box: ``("x=0", "x=L", "floor")`` (2D) or ``("x=0", "x=L", "y=0", "y=B", "floor")``
    (3D); a periodic box: ``("floor",)``; a cylinder: ``("r=R", "floor")``.
    """
    if getattr(domain, "cylinder", False):
        return ("r=R", "floor")
    if getattr(domain, "periodic", False):
        return ("floor",)
    return ("x=0", "x=L", "floor") if int(domain.dimension) == 2 else (
        "x=0", "x=L", "y=0", "y=B", "floor")


def wall_flags(pos: np.ndarray, r: np.ndarray, domain: Any, tolerance: float) -> np.ndarray:
    """(N, n_walls) bool, columns as :func:`wall_names`: gap to each wall <= tolerance r.

    The gap is ``x - r`` and ``L - x - r`` to the walls x = 0, L (and likewise in y), ``z
    - r`` to the floor and ``R - (rho + r)`` to a cylinder's wall, rho the distance of the
    centre from the axis; a periodic box has the floor only.
    """
    reach = r * (1.0 + tolerance)
    cols = []
    if getattr(domain, "cylinder", False):
        cols.append(np.hypot(pos[:, 0], pos[:, 1]) >= float(domain.radius) - reach)
    elif not getattr(domain, "periodic", False):
        for axis, extent in enumerate(domain.lateral):
            cols += [pos[:, axis] <= reach, pos[:, axis] >= float(extent) - reach]
    cols.append(pos[:, -1] <= reach)
    return np.stack(cols, axis=1)


def wall_normals(pos: np.ndarray, flags: np.ndarray, domain: Any) -> np.ndarray:
    """(K, dim) outward unit normals (from the particle towards the wall) of the wall
    contacts ``np.nonzero(flags)``, in that order; a cylinder's are radial."""
    rows, cols = np.nonzero(flags)
    dim = pos.shape[1]
    names = wall_names(domain)
    table = np.zeros((len(names), dim))
    table[-1, dim - 1] = -1.0                                   # the floor
    if names[0] == "x=0":
        table[0, 0], table[1, 0] = -1.0, 1.0
        if dim == 3:
            table[2, 1], table[3, 1] = -1.0, 1.0
    out = table[cols]
    if names[0] == "r=R":
        radial = cols == 0
        xy = pos[rows[radial], :2]
        rho = np.hypot(xy[:, 0], xy[:, 1])
        with np.errstate(invalid="ignore", divide="ignore"):
            out[radial, :2] = np.where(rho[:, None] > 0.0, xy / rho[:, None], [1.0, 0.0])
    return out
