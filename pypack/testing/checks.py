"""Brute-force checks of a state or a pack, independent of the compiled core.

Everything here is plain NumPy over all pairs (O(N^2), in blocks to bound the memory),
so it checks the core's linked cells and contact laws rather than reusing them: the
total energy with the Hertz elastic term, the pairs within a reach, the largest pair
overlap, and the correct-pack test of the stability studies. The model is that of
docs/model.md §2 (forces and walls). Check functions return their findings (a number,
an array, a list of problems); they raise only for wrong arguments.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..scene.container import Scene
from ..scene.physics import effective_modulus, masses

__all__ = [
    "DISC_PHI", "OVERLAP_TOLERANCE", "SETTLED_TOLERANCE", "WALL_TOLERANCE", "PackCheck",
    "brute_force_pairs", "check_pack", "elastic_energy", "kinetic_energy",
    "max_pair_overlap", "pack_problems", "pair_overlaps", "scene_periods", "total_energy",
    "wall_gaps",
]

#: Allowed overlap of a particle with a wall or the floor, fraction of its radius.
WALL_TOLERANCE = 0.05
#: Allowed pair overlap delta / min(r_i, r_j) in a correct pack.
OVERLAP_TOLERANCE = 0.05
#: A pack is at rest when its kinetic energy per particle is below this fraction of
#: m g d, the work of lifting a mean particle by one diameter.
SETTLED_TOLERANCE = 0.01
#: Packing density of a jammed 2D bed (exclusive bounds).
DISC_PHI = (0.70, 0.92)

_BLOCK = 256


def _arrays(positions: Any, radii: Any) -> tuple[np.ndarray, np.ndarray]:
    x = np.asarray(positions, dtype=np.float64)
    r = np.asarray(radii, dtype=np.float64).reshape(-1)
    if x.ndim != 2 or x.shape[0] != r.size:
        raise ValueError(f"positions must be (N, dim) with N = len(radii) = {r.size}, "
                         f"got shape {x.shape}")
    return x, r


def _period_array(periods: Any, dim: int) -> np.ndarray | None:
    """(dim,) periods with 0 for a non-periodic axis, or None when no axis is periodic."""
    if periods is None:
        return None
    p = np.zeros(dim)
    given = np.asarray(periods, dtype=np.float64).reshape(-1)
    p[: given.size] = given
    return p if np.any(p > 0.0) else None


def scene_periods(scene: Scene) -> tuple[float, ...] | None:
    """The periods of a scene's periodic lateral axes (L, and B in 3D), or None."""
    domain = scene.domain
    return tuple(domain.lateral) if getattr(domain, "periodic", False) else None


def _close(x: np.ndarray, r: np.ndarray, cutoff: float = 0.0, skin: float = 0.0,
           periods: Any = None) -> Iterator[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """Blocks (i, j, d2) of all pairs i < j with |x_j - x_i| < max(r_i + r_j, cutoff) + skin
    (squared distances compared; the minimum image along periodic axes), by brute force."""
    n = r.size
    period = _period_array(periods, x.shape[1])
    for i0 in range(0, n, _BLOCK):
        i1 = min(i0 + _BLOCK, n)
        dx = x[i0:i1, None, :] - x[None, :, :]
        if period is not None:
            wrap = period > 0.0
            dx[..., wrap] -= period[wrap] * np.round(dx[..., wrap] / period[wrap])
        d2 = np.sum(dx**2, axis=-1)
        reach = np.maximum(r[i0:i1, None] + r[None, :], cutoff) + skin
        hit = (d2 < reach * reach) & (np.arange(i0, i1)[:, None] < np.arange(n)[None, :])
        i, j = np.nonzero(hit)
        yield i + i0, j, d2[i, j]


def brute_force_pairs(positions: Any, radii: Any, cutoff: float = 0.0, skin: float = 0.0,
                      periods: Any = None) -> np.ndarray:
    """All pairs closer than ``max(r_i + r_j, cutoff) + skin``, by an O(N^2) search.

    The reference for :func:`pypack.neighbour_pairs` (same rule, no cells).

    Parameters
    ----------
    positions : (N, dim) float64, m
    radii : (N,) float64, m
    cutoff, skin : float, m
    periods : sequence of float, m, optional
        Periods of the lateral axes in order (0 for a non-periodic one): distances are
        then minimum images (see :func:`scene_periods`).

    Returns
    -------
    (M, 2) int64, pairs (i, j) with i < j, sorted
    """
    x, r = _arrays(positions, radii)
    parts = [np.column_stack([i, j]) for i, j, _ in _close(x, r, cutoff, skin, periods)]
    pairs = np.concatenate(parts) if parts else np.zeros((0, 2), np.int64)
    return pairs.astype(np.int64).reshape(-1, 2)


def pair_overlaps(positions: Any, radii: Any,
                  periods: Any = None) -> tuple[np.ndarray, np.ndarray]:
    """Overlapping pairs and their overlaps delta = r_i + r_j - |x_j - x_i| > 0 (minimum
    images along periodic axes: ``periods`` as in :func:`brute_force_pairs`).

    Returns
    -------
    pairs : (M, 2) int64, i < j, sorted
    delta : (M,) float64, m
    """
    x, r = _arrays(positions, radii)
    pairs, deltas = [], []
    for i, j, d2 in _close(x, r, periods=periods):
        pairs.append(np.column_stack([i, j]))
        deltas.append(r[i] + r[j] - np.sqrt(d2))
    if not pairs:
        return np.zeros((0, 2), np.int64), np.zeros(0)
    return np.concatenate(pairs).astype(np.int64), np.concatenate(deltas)


def max_pair_overlap(positions: Any, radii: Any, periods: Any = None) -> float:
    """Largest pair overlap delta / min(r_i, r_j); 0 when no pair overlaps (``periods``
    as in :func:`brute_force_pairs`)."""
    _, r = _arrays(positions, radii)
    pairs, delta = pair_overlaps(positions, r, periods)
    if not len(delta):
        return 0.0
    return float(np.max(delta / np.minimum(r[pairs[:, 0]], r[pairs[:, 1]])))


def wall_gaps(positions: Any, radii: Any, scene: Scene) -> np.ndarray:
    """(N, n_walls) surface gaps to the walls, m (negative: overlap).

    Columns, then the floor last (there is no lid): in a box x = 0, x = L (and y = 0,
    y = B in 3D); none in a periodic box; in a cylinder the curved wall,
    R - sqrt(x^2 + y^2) - r.
    """
    x, r = _arrays(positions, radii)
    domain, cols = scene.domain, []
    if getattr(domain, "cylinder", False):
        cols.append(float(domain.radius) - np.hypot(x[:, 0], x[:, 1]) - r)
    elif scene_periods(scene) is None:
        for axis, extent in enumerate(domain.lateral):
            cols += [x[:, axis] - r, extent - x[:, axis] - r]
    cols.append(x[:, -1] - r)
    return np.stack(cols, axis=1)


def _moduli(scene: Scene) -> tuple[float, float]:
    """E* of a particle pair and of a particle and a wall, Pa."""
    m = scene.material
    pair = effective_modulus(m.young, m.poisson, m.young, m.poisson)
    wall = effective_modulus(m.young, m.poisson, m.wall_young or m.young,
                             m.poisson if m.wall_poisson is None else m.wall_poisson)
    return pair, wall


def elastic_energy(positions: Any, radii: Any, scene: Scene) -> float:
    """Hertz elastic energy (8/15) E* sqrt(r*) delta^(5/2), J, summed over all
    overlapping pairs (r* = r_i r_j / (r_i + r_j), the pair E*) and wall or floor
    contacts (r* = r, the wall E*)."""
    x, r = _arrays(positions, radii)
    e_pair, e_wall = _moduli(scene)
    pairs, delta = pair_overlaps(x, r, scene_periods(scene))
    ri, rj = r[pairs[:, 0]], r[pairs[:, 1]]
    energy = float(np.sum(8.0 / 15.0 * e_pair * np.sqrt(ri * rj / (ri + rj)) * delta**2.5))
    delta_w = np.clip(-wall_gaps(x, r, scene), 0.0, None)
    return energy + float(np.sum(8.0 / 15.0 * e_wall * np.sqrt(r[:, None]) * delta_w**2.5))


def kinetic_energy(velocities: Any, radii: Any, scene: Scene, spins: Any = None) -> float:
    """Translational plus rotational kinetic energy, J: (1/2) m |v|^2 + (1/5) m r^2 |w|^2
    (spheres, j = (2/5) m r^2, also in 2D). ``spins`` is (N,) in 2D, (N, 3) in 3D."""
    r = np.asarray(radii, dtype=np.float64).reshape(-1)
    mass = masses(r, scene.particles.density)
    v = np.asarray(velocities, dtype=np.float64).reshape(r.size, -1)
    energy = 0.5 * float(np.sum(mass * np.sum(v**2, axis=1)))
    if spins is not None:
        w = np.asarray(spins, dtype=np.float64).reshape(r.size, -1)
        energy += 0.2 * float(np.sum(mass * r**2 * np.sum(w**2, axis=1)))
    return energy


def total_energy(positions: Any, velocities: Any, radii: Any, scene: Scene,
                 spins: Any = None) -> float:
    """Kinetic (translational and rotational) plus gravitational (m g height, the last
    coordinate) plus Hertz elastic energy of pairs and walls, J. Drag and near-field
    forces have no potential here."""
    x, r = _arrays(positions, radii)
    potential = float(np.sum(masses(r, scene.particles.density) * scene.forces.gravity
                             * x[:, -1]))
    return (kinetic_energy(velocities, r, scene, spins) + potential
            + elastic_energy(x, r, scene))


@dataclass(frozen=True)
class PackCheck:
    """Result of :func:`check_pack`.

    Attributes
    ----------
    finite : bool, every position, velocity and spin finite
    inside : bool, no particle through a wall or the floor (by ``WALL_TOLERANCE`` r)
    max_overlap : float, largest pair overlap delta / min(r_i, r_j) (brute force; inf
        for a non-finite state)
    settled : float, kinetic energy per particle over m g d (mean mass and diameter; g
        = 2 m/s^2 when the scene has none)
    problems : tuple of str, the failed checks (empty for a correct pack)
    """

    finite: bool
    inside: bool
    max_overlap: float
    settled: float
    problems: tuple[str, ...]

    @property
    def ok(self) -> bool:
        return not self.problems


def check_pack(pack: Any, *, loose_ok: bool = False, at_rest: bool = True,
               phi_range: tuple[float, float] | None = None) -> PackCheck:
    """Check a pack from its positions alone, independently of the core.

    A correct pack has: a finite state; no particle through a wall or the floor by more
    than ``WALL_TOLERANCE`` of its radius; every pair overlap (brute force) below
    ``OVERLAP_TOLERANCE`` of the smaller radius; the bed at rest (``at_rest``: kinetic
    energy per particle below ``SETTLED_TOLERANCE`` m g d); its height at least H_d; and
    (unless ``loose_ok``) phi inside ``phi_range`` -- by default ``DISC_PHI`` for 2D
    packs and no bound for 3D ones.

    Parameters
    ----------
    pack : Pack
    loose_ok : bool, skip the density check (no force compacts the bed)
    at_rest : bool, require the bed at rest
    phi_range : (float, float), optional, exclusive bounds on phi

    Returns
    -------
    PackCheck
    """
    s = pack.scene
    x, r = _arrays(pack.positions, pack.radii)
    v = np.asarray(pack.velocities, dtype=np.float64)
    finite = bool(np.all(np.isfinite(x)) and np.all(np.isfinite(v))
                  and (pack.spins is None or np.all(np.isfinite(pack.spins))))
    problems = []
    if finite:
        inside = bool(np.all(wall_gaps(x, r, s) >= -WALL_TOLERANCE * r[:, None]))
        overlap = max_pair_overlap(x, r, scene_periods(s))
    else:
        inside, overlap = True, math.inf
        problems.append("non-finite state")
    if not inside:
        problems.append("particle through a wall")
    if overlap >= OVERLAP_TOLERANCE:
        problems.append(f"overlap {overlap:.2g} r")
    mass = masses(r, s.particles.density)
    g = s.forces.gravity if s.forces.gravity > 0.0 else 2.0
    scale = float(np.mean(mass)) * g * 2.0 * float(np.mean(r))
    settled = kinetic_energy(v, r, s, pack.spins) / len(r) / scale
    if at_rest and not settled < SETTLED_TOLERANCE:
        problems.append(f"not settled (KE/(N m g d) = {settled:.2g})")
    if not pack.info["height"] >= s.domain.height:
        problems.append("H_d not reached")
    bounds = phi_range or (DISC_PHI if s.domain.dimension == 2 else None)
    if not loose_ok and bounds is not None and not bounds[0] < pack.phi < bounds[1]:
        word = "loose" if pack.phi <= bounds[0] else "too dense"
        problems.append(f"{word} (phi = {pack.phi:.3f})")
    return PackCheck(finite=finite, inside=inside, max_overlap=overlap,
                     settled=float(settled), problems=tuple(problems))


def pack_problems(pack: Any, *, loose_ok: bool = False, at_rest: bool = True,
                  phi_range: tuple[float, float] | None = None) -> list[str]:
    """The failed checks of :func:`check_pack` (an empty list for a correct pack)."""
    return list(check_pack(pack, loose_ok=loose_ok, at_rest=at_rest,
                           phi_range=phi_range).problems)
