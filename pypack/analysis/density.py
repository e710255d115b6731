"""Bulk shapes: volumes, partial volumes at the cut height H_d (eq. 22), bed heights."""

from __future__ import annotations

import math

import numpy as np

from ..scene.container import Scene
from ..scene.sizes import particle_volume


def bulk_volume(scene: Scene, height: float | None = None) -> float:
    """V = L H (2D, m^2), B L H (3D box) or π R² H (cylinder, m^3), H = H_d unless given."""
    h = scene.domain.height if height is None else height
    return scene.domain.floor_area * h


def volume_below(vertical: np.ndarray, radii: np.ndarray, cut: float, dim: int) -> np.ndarray:
    """Part of each particle below the plane at height cut (docs/model.md §4).

    Whole particles below count whole, those above nothing; a straddling one counts its
    circular segment (2D, m^2) or spherical cap (3D, m^3) below the cut.
    """
    z = np.asarray(vertical, dtype=np.float64)
    r = np.asarray(radii, dtype=np.float64)
    h = np.clip(cut - (z - r), 0.0, 2.0 * r)          # height of the part below the cut
    if dim == 3:
        return math.pi * h**2 * (3.0 * r - h) / 3.0
    c = np.clip((r - h) / r, -1.0, 1.0)
    return r**2 * np.arccos(c) - (r - h) * np.sqrt(np.maximum(2.0 * r * h - h**2, 0.0))


def packing_density(positions: np.ndarray, radii: np.ndarray, scene: Scene,
                    cut: float | None = None) -> float:
    """phi = V_P / V of the paper's eq. 22, counting only the parts below H_d (or cut)."""
    dim = scene.domain.dimension
    h = scene.domain.height if cut is None else cut
    vp = volume_below(np.asarray(positions)[:, dim - 1], radii, h, dim).sum()
    return float(vp / bulk_volume(scene, h))


def max_height(positions: np.ndarray, radii: np.ndarray) -> float:
    """max(z_i + r_i), m: the top of the highest particle (0 for an empty domain)."""
    if len(radii) == 0:
        return 0.0
    return float(np.max(np.asarray(positions)[:, -1] + radii))


def surface_height(positions: np.ndarray, radii: np.ndarray, scene: Scene) -> float:
    """Free-surface height, m (docs/model.md §1, rule "surface").

    The floor is cut into columns about one mean diameter wide; the height is the mean
    over columns of the highest particle top in each column (a column with no particle
    counts as 0), so one particle poking above the rest moves it little. A cylinder's
    disc is tiled by the square columns of its bounding square whose centres lie in it.
    """
    pos = np.asarray(positions)
    r = np.asarray(radii)
    if r.size == 0:
        return 0.0
    d = scene.domain
    width = 2.0 * float(np.mean(r))
    if d.cylinder:
        lo, extents = -float(d.radius), (2.0 * float(d.radius),) * 2
    else:
        lo, extents = 0.0, d.lateral
    counts = [max(1, int(round(extent / width))) for extent in extents]
    index = np.zeros(r.size, dtype=np.int64)
    for axis, (extent, nc) in enumerate(zip(extents, counts, strict=True)):
        coord = pos[:, axis] - lo
        if d.periodic:
            coord = np.mod(coord, extent)
        k = np.clip((coord / extent * nc).astype(np.int64), 0, nc - 1)
        index = index * nc + k
    tops = np.zeros(int(np.prod(counts)))
    np.maximum.at(tops, index, pos[:, d.dimension - 1] + r)
    if d.cylinder:
        centres = [lo + (np.arange(nc) + 0.5) * extent / nc
                   for extent, nc in zip(extents, counts, strict=True)]
        cx, cy = np.meshgrid(*centres, indexing="ij")
        inside = (cx**2 + cy**2 <= float(d.radius) ** 2).reshape(-1)
        return float(tops[inside].mean()) if inside.any() else float(tops.max())
    return float(tops.mean())


def total_particle_volume(radii: np.ndarray, dim: int) -> float:
    """Sum of the particles' areas (2D, m^2) or volumes (3D, m^3)."""
    return float(particle_volume(radii, dim).sum())
