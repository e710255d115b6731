"""Contacts, coordination numbers and rattlers; the one place contacts are counted.

:func:`touching_pairs` and :func:`wall_touches` are the primitives: every contact count
in pypack (the settled-pack check of :func:`pypack.generate`, the benchmark, the
analysis here and the fabric) comes from them. Walls as in ``docs/model.md`` §2: the
floor at 0 and, in a box, the lateral walls at 0 and L (and 0 and B in 3D); a cylinder
has its curved wall at the distance R from the vertical axis x = y = 0, and a periodic
box no side walls -- pairs there are found across the seams, by the minimum image. 2D
packs have y, 3D packs z vertical. Lengths in m.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..native.neighbours import neighbour_pairs
from ._common import (
    CONTACT_TOLERANCE,
    as_arrays,
    as_domain,
    check_tolerance,
    minimum_image,
    particles,
    periods,
    wall_flags,
    wall_names,
)

#: Candidate pairs whose gaps are computed at once (a few MB of temporaries).
GAP_CHUNK = 1 << 16

__all__ = ["Contacts", "Coordination", "contacts", "contacts_per_particle", "coordination",
           "touching_pairs", "wall_touches"]


@dataclass(frozen=True)
class Contacts:
    """Contacts of a pack (see :func:`contacts`).

    Attributes
    ----------
    pairs : (M, 2) int64, particle indices (i, j), i < j, 0-based, sorted
    gaps : (M,) float64, m, ``|x_j - x_i| - (r_i + r_j)`` (negative: overlap)
    normals : (M, dim) float64, unit vectors from i to j (to j's nearest image across
        a periodic seam)
    per_particle : (N,) int, particle-particle contacts of each particle
    wall_flags : (N, n_walls) bool, contact with each wall, columns as ``wall_names``
        (no columns when no domain was given)
    wall_names : tuple of str, ``("x=0", "x=L", "floor")`` (2D box),
        ``("x=0", "x=L", "y=0", "y=B", "floor")`` (3D box), ``("floor",)`` (periodic
        box) or ``("r=R", "floor")`` (cylinder); empty without a domain
    walls : (N,) int, wall contacts of each particle
    mean : float, 2 M / N, the mean of ``per_particle``
    tolerance : float, relative contact tolerance used
    """

    pairs: np.ndarray
    gaps: np.ndarray
    normals: np.ndarray
    per_particle: np.ndarray
    wall_flags: np.ndarray
    wall_names: tuple[str, ...]
    walls: np.ndarray
    mean: float
    tolerance: float


@dataclass(frozen=True)
class Coordination:
    """Coordination numbers and rattlers (see :func:`coordination`).

    Attributes
    ----------
    per_particle : (N,) int, particle-particle contacts of each particle
    walls : (N,) int, wall contacts of each particle
    rattlers : (N,) bool, True for rattlers
    mean : float, mean of ``per_particle`` over all particles, 2 M / N
    mean_no_rattlers : float, mean over the non-rattlers of their contacts with other
        non-rattlers, 2 M' / (N - N_r): the coordination number of the force-bearing
        network
    mean_with_walls : float, mean of ``per_particle + walls``, (2 M + wall contacts) / N
    n_rattlers : int
    rattler_fraction : float, N_r / N
    distribution : (k_max + 1,) int, number of particles with k = 0, 1, ... contacts
    tolerance : float, relative contact tolerance used
    """

    per_particle: np.ndarray
    walls: np.ndarray
    rattlers: np.ndarray
    mean: float
    mean_no_rattlers: float
    mean_with_walls: float
    n_rattlers: int
    rattler_fraction: float
    distribution: np.ndarray
    tolerance: float


# ---------------------------------------------------------------------------------------
# The primitives
# ---------------------------------------------------------------------------------------

def touching_pairs(positions: Any, radii: Any, tolerance: float = 0.0,
                   period: Any = None) -> np.ndarray:
    """Particle pairs in contact: gap ``|x_j - x_i| - (r_i + r_j) <= tolerance min(r_i, r_j)``.

    Candidates come from the compiled core's linked-cell grid
    (:func:`pypack.neighbour_pairs`, O(N)), with a skin just wide enough for the
    tolerance; the gap test is then exact. With the default ``tolerance = 0`` a pair
    touches when it overlaps or just meets. Along a periodic axis (``period``) the
    distance is that of the minimum image, so pairs touch across the seam.

    Parameters
    ----------
    positions : (N, 2) or (N, 3) float64, m
    radii : (N,) float64, m, or a scalar for equal particles
    tolerance : float, dimensionless, relative to the smaller radius of each pair
        (negative: only pairs overlapping by more than ``-tolerance min(r_i, r_j)``)
    period : sequence of dim floats, m, optional: the period of each axis, 0 for an
        open one (``[L, 0]`` or ``[L, B, 0]`` for a periodic box); each at least
        twice the largest diameter plus the tolerance

    Returns
    -------
    (M, 2) int64 array of (i, j), i < j, 0-based, sorted by (i, j)
    """
    pos, r = as_arrays(positions, radii)
    tol = check_tolerance(tolerance)
    per = periods(None, pos.shape[1], period)
    if r.size < 2:
        return np.zeros((0, 2), np.int64)
    r_max = float(r.max())
    skin = max(tol, 0.0) * r_max * (1.0 + 1e-9) + 1e-12 * r_max
    pairs = neighbour_pairs(pos, r, skin=skin, period=per)
    touching = np.empty(len(pairs), dtype=bool)
    # In chunks, so that the candidates' coordinates are never all copied at once.
    for start in range(0, len(pairs), GAP_CHUNK):
        i, j = pairs[start:start + GAP_CHUNK, 0], pairs[start:start + GAP_CHUNK, 1]
        gaps = np.linalg.norm(minimum_image(pos[j] - pos[i], per), axis=1) - (r[i] + r[j])
        touching[start:start + GAP_CHUNK] = gaps <= tol * np.minimum(r[i], r[j])
    return pairs[touching]


def wall_touches(positions: Any, radii: Any, domain: Any) -> int:
    """Number of particle-wall contacts: particles meeting or overlapping a wall.

    Particle i touches a wall when its gap to it, ``distance - r_i``, is <= 0: the floor
    at 0 and, in a box, the lateral walls at 0 and at the domain's lateral extents (L,
    and B in 3D); a cylinder's curved wall when ``R - (rho_i + r_i) <= 0``, rho_i the
    centre's distance from the axis. A periodic box has the floor only. A particle in a
    corner counts once per wall it touches.

    Parameters
    ----------
    positions : (N, 2) or (N, 3) float64, m
    radii : (N,) float64, m, or a scalar
    domain : Domain or Scene

    Returns
    -------
    int
    """
    pos, r = as_arrays(positions, radii)
    return int(np.count_nonzero(wall_flags(pos, r, as_domain(domain), 0.0)))


def contacts_per_particle(positions: Any, radii: Any, domain: Any = None) -> float:
    """Contacts per particle, ``(2 M + wall touches) / N``, gaps <= 0.

    M is the number of :func:`touching_pairs` (tolerance 0, across the seams of a
    periodic domain); the wall touches (:func:`wall_touches`) count only when a
    ``domain`` (or Scene) is given.

    Parameters
    ----------
    positions : (N, 2) or (N, 3) float64, m
    radii : (N,) float64, m, or a scalar
    domain : Domain or Scene, optional

    Returns
    -------
    float, 0 for an empty pack
    """
    pos, r = as_arrays(positions, radii)
    if r.size == 0:
        return 0.0
    domain = as_domain(domain)
    count = 2 * len(touching_pairs(pos, r, period=periods(domain, pos.shape[1])))
    if domain is not None:
        count += wall_touches(pos, r, domain)
    return count / r.size


# ---------------------------------------------------------------------------------------
# Contacts and coordination of a pack
# ---------------------------------------------------------------------------------------

def contacts(pack: Any, radii: Any = None, *, tolerance: float = CONTACT_TOLERANCE,
             scene: Any = None) -> Contacts:
    """Particle-particle and wall contacts.

    Particles i and j touch when their gap ``|x_j - x_i| - (r_i + r_j)`` is at most
    ``tolerance * min(r_i, r_j)`` (:func:`touching_pairs`); a particle touches a wall
    (or the floor) when ``distance - r_i <= tolerance * r_i`` (a cylinder's wall when
    ``R - (rho_i + r_i) <= tolerance * r_i``). In a periodic box pairs touch across the
    seams (minimum image) and only the floor is a wall. The default tolerance,
    1e-3, is about twice the median overlap of a settled pack (delta / r ~ 5e-4, see
    :data:`pypack.analysis.CONTACT_TOLERANCE`); set it of the order of
    ``pack.info["max_overlap"]`` for stiffer or softer material.

    Parameters
    ----------
    pack : Pack, or positions (N, dim) float64, m
    radii : (N,) float64, m (with positions; omit for a Pack)
    tolerance : float, relative to the smaller radius, dimensionless
    scene : Scene or Domain, optional, for the walls and periodic axes (a Pack's own
        by default)

    Returns
    -------
    Contacts
    """
    pos, r, domain = particles(pack, radii, scene)
    tol = check_tolerance(tolerance)
    n, dim = pos.shape
    period = periods(domain, dim)
    pairs = touching_pairs(pos, r, tol, period=period)
    vec = minimum_image(pos[pairs[:, 1]] - pos[pairs[:, 0]], period)
    dist = np.linalg.norm(vec, axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        normals = np.where(dist[:, None] > 0.0, vec / dist[:, None], 0.0)
    per = np.bincount(pairs[:, 0], minlength=n) + np.bincount(pairs[:, 1], minlength=n)
    if domain is not None:
        flags = wall_flags(pos, r, domain, tol)
        names = wall_names(domain)
    else:
        flags, names = np.zeros((n, 0), dtype=bool), ()
    return Contacts(pairs=pairs, gaps=dist - (r[pairs[:, 0]] + r[pairs[:, 1]]),
                    normals=normals, per_particle=per, wall_flags=flags, wall_names=names,
                    walls=flags.sum(axis=1),
                    mean=float(2.0 * len(pairs) / n) if n else math.nan, tolerance=tol)


def coordination(pack: Any, radii: Any = None, *, tolerance: float = CONTACT_TOLERANCE,
                 walls: bool = True, recursive: bool = False,
                 scene: Any = None) -> Coordination:
    """Coordination numbers, their distribution and the rattlers.

    Contacts as in :func:`contacts`. A rattler is a particle with fewer than dim + 1
    contacts (3 for discs, 4 for spheres); wall and floor contacts count
    (``walls=True``: a wall constrains a particle as a neighbour does). The rattlers'
    contacts carry no load, so ``mean_no_rattlers`` counts only contacts between
    non-rattlers, averaged over the non-rattlers -- the coordination number of the
    force-bearing network that the jamming literature quotes (rattlers excluded:
    O'Hern et al. 2003, Phys. Rev. E 68, 011306; Silbert et al. 2002, Phys. Rev. E 65,
    031304); ``mean`` keeps all particles and all contacts.

    By default the test is one pass over the contact counts. ``recursive=True``
    repeats it after removing the rattlers (their neighbours lose those contacts and
    may become rattlers too), as O'Hern et al. do for frictionless packs. In packs
    settled under gravity with friction, where a disc resting in a pocket is stable on
    two contacts, the recursion cascades: for the paper's 2D example with rotations
    off it flags 52 % of the discs against 7 % in one pass, and it can empty a small
    3D pack; hence the default.

    Parameters
    ----------
    pack : Pack, or positions (N, dim) float64, m
    radii : (N,) float64, m (with positions)
    tolerance : float, relative contact tolerance (see :func:`contacts`)
    walls : bool, count wall and floor contacts in the rattler test
    recursive : bool, remove rattlers recursively
    scene : Scene or Domain, optional, for the walls and periodic axes (a Pack's own
        by default)

    Returns
    -------
    Coordination
    """
    c = contacts(pack, radii, tolerance=tolerance, scene=scene)
    n = c.per_particle.size
    dim = c.normals.shape[1]
    wall_count = c.walls if walls else np.zeros(n, dtype=np.int64)
    alive = np.ones(n, dtype=bool)
    i, j = c.pairs[:, 0], c.pairs[:, 1]
    while True:
        both = alive[i] & alive[j]
        count = (np.bincount(i[both], minlength=n) + np.bincount(j[both], minlength=n)
                 + wall_count)
        new = alive & (count < dim + 1)
        alive &= ~new
        if not (recursive and new.any()):
            break
    n_alive = int(alive.sum())
    m_alive = int((alive[i] & alive[j]).sum())
    return Coordination(
        per_particle=c.per_particle, walls=c.walls, rattlers=~alive, mean=c.mean,
        mean_no_rattlers=2.0 * m_alive / n_alive if n_alive else math.nan,
        mean_with_walls=float((2 * len(i) + c.walls.sum()) / n) if n else math.nan,
        n_rattlers=n - n_alive, rattler_fraction=(n - n_alive) / n if n else math.nan,
        distribution=np.bincount(c.per_particle), tolerance=c.tolerance)
