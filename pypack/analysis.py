"""Pack analysis: contacts and coordination, bond-orientational order (psi6, Steinhardt
Q_l), the radial distribution function, density profiles and the contact fabric.

Every function takes a :class:`pypack.Pack` or ``(positions, radii)`` arrays (and, for
arrays, an optional ``scene`` -- a :class:`pypack.Scene` or its ``domain`` -- where the
walls matter) and returns a small frozen result object: the global value as ``.mean``
and, where the measure is per particle, a ``.per_particle`` array. All neighbour
searches run on the compiled linked-cell grid (:func:`pypack.neighbour_pairs`), the rest
is vectorised NumPy over the pair list: O(N) time and memory.

Conventions: 2D packs have x horizontal and y vertical, 3D packs z vertical; walls at
x = 0, L (and y = 0, B in 3D) and the floor at 0 (SPEC section 1). Lengths in m.

Neighbours
----------
Unless a function documents another choice, two particles are neighbours when they are
in contact (:func:`contacts`). The bond-order parameters use the ``k`` nearest
neighbours by default (6 for psi6, 12 for Q_l), the usual definition for perfect-lattice
reference values; ``neighbours="cutoff"`` (centre distance below ``r_max``) and
``neighbours="contacts"`` are the alternatives.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

from .core import neighbour_pairs
from .domain import volume_below
from .errors import ParameterError

__all__ = [
    "CONTACT_TOLERANCE", "Contacts", "Coordination", "Fabric", "Hexatic", "Profile", "RDF",
    "Steinhardt", "contacts", "coordination", "density_profile", "fabric", "hexatic",
    "pack_measures", "rdf", "steinhardt", "wall_profile",
]

#: Default contact tolerance, relative: i and j touch when
#: ``|x_j - x_i| - (r_i + r_j) <= CONTACT_TOLERANCE * min(r_i, r_j)``.
#: A settled pack (paper example 5.1) has overlaps delta/r of about 5e-4 (median) and
#: at most ~2e-3; gaps below the overlap scale are contacts that open and close with the
#: residual elastic oscillation. Between 3e-4 and 3e-3 the mean coordination of that
#: example changes by about 1 %, beyond 1e-2 it grows steadily as near-misses join.
CONTACT_TOLERANCE = 1.0e-3

NeighbourRule = Literal["nearest", "cutoff", "contacts"]


# ---------------------------------------------------------------------------------------
# Result objects
# ---------------------------------------------------------------------------------------

@dataclass(frozen=True)
class Contacts:
    """Contacts of a pack (see :func:`contacts`).

    Attributes
    ----------
    pairs : (M, 2) int, particle indices (i, j), i < j, 0-based, sorted
    gaps : (M,) float64, m, ``|x_j - x_i| - (r_i + r_j)`` (negative: overlap)
    normals : (M, dim) float64, unit vectors from i to j
    per_particle : (N,) int, particle-particle contacts of each particle
    wall_flags : (N, n_walls) bool, contact with each wall, columns as ``wall_names``
        (no columns when no domain was given)
    wall_names : tuple of str, ``("x=0", "x=L", "floor")`` (2D) or
        ``("x=0", "x=L", "y=0", "y=B", "floor")`` (3D)
    walls : (N,) int, wall contacts of each particle
    mean : float, 2 M / N, particle-particle contacts per particle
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
    mean : float, mean particle-particle contacts over all particles, 2 M / N
    mean_no_rattlers : float, mean contacts among non-rattlers over non-rattlers,
        2 M' / (N - N_r): the coordination number of the force-bearing network
    mean_with_walls : float, (2 M + wall contacts) / N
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


@dataclass(frozen=True)
class Hexatic:
    """Hexatic bond order psi6 of a 2D pack (see :func:`hexatic`).

    Attributes
    ----------
    psi6 : (N,) complex128, psi6(i) (NaN for particles without neighbours)
    per_particle : (N,) float64, |psi6(i)| in [0, 1] (NaN without neighbours)
    mean : float, mean of |psi6(i)| (local order; grain orientations do not matter)
    order : float, |mean of psi6(i)| (global orientational order; 1 only for a single
        crystal, small for a polycrystal or an amorphous pack)
    crystalline : (N,) bool, |psi6(i)| >= threshold
    crystalline_fraction : float, share of crystalline particles among those with
        neighbours
    n_neighbours : (N,) int, neighbours used per particle
    neighbours : str, neighbour rule used (e.g. ``"6 nearest"``)
    threshold : float
    """

    psi6: np.ndarray
    per_particle: np.ndarray
    mean: float
    order: float
    crystalline: np.ndarray
    crystalline_fraction: float
    n_neighbours: np.ndarray
    neighbours: str
    threshold: float


@dataclass(frozen=True)
class Steinhardt:
    """Steinhardt bond order Q_l of a 3D pack (see :func:`steinhardt`).

    Attributes
    ----------
    l : int, degree
    qlm : (N, l + 1) complex128, q_lm(i) for m = 0..l (q_l,-m = (-1)^m conj(q_lm))
    per_particle : (N,) float64, q_l(i) (NaN without neighbours)
    mean : float, mean of q_l(i) over particles with neighbours (local order)
    order : float, global Q_l: the q_lm averaged over particles, then made rotationally
        invariant (Steinhardt et al. 1983; freud's ``Steinhardt.order``); for a perfect
        crystal it equals the per-particle value, for a random pack it tends to 0
    solid_bonds : (N,) int, neighbours j with normalised q_l(i).q_l(j) > bond_threshold
    crystalline : (N,) bool, solid_bonds >= min_solid_bonds (ten Wolde et al. 1996)
    crystalline_fraction : float, share of crystalline particles among those with
        neighbours
    n_neighbours : (N,) int, neighbours used per particle
    neighbours : str, neighbour rule used (e.g. ``"12 nearest"``)
    """

    l: int  # noqa: E741 (the standard name of the degree)
    qlm: np.ndarray
    per_particle: np.ndarray
    mean: float
    order: float
    solid_bonds: np.ndarray
    crystalline: np.ndarray
    crystalline_fraction: float
    n_neighbours: np.ndarray
    neighbours: str


@dataclass(frozen=True)
class RDF:
    """Radial distribution function (see :func:`rdf`).

    Attributes
    ----------
    edges : (K + 1,) float64, m, bin edges
    r : (K,) float64, m, bin centres
    g : (K,) float64, g(r)
    mean : float, number density rho by which g is normalised, 1/m^2 (2D) or 1/m^3 (3D)
    n_reference : int, reference particles (at least r_max from every box face)
    n_particles : int, particles with centres in the box
    box : tuple of (lo, hi) per axis, m
    """

    edges: np.ndarray
    r: np.ndarray
    g: np.ndarray
    mean: float
    n_reference: int
    n_particles: int
    box: tuple[tuple[float, float], ...]


@dataclass(frozen=True)
class Profile:
    """A solid-fraction profile (see :func:`density_profile`, :func:`wall_profile`).

    Attributes
    ----------
    edges : (K + 1,) float64, m, bin edges of the coordinate
    centres : (K,) float64, m
    phi : (K,) float64, solid (area in 2D, volume in 3D) fraction in each bin
    mean : float, solid fraction of the whole profiled region
    coordinate : str, ``"height"`` or ``"wall distance"``
    """

    edges: np.ndarray
    centres: np.ndarray
    phi: np.ndarray
    mean: float
    coordinate: str


@dataclass(frozen=True)
class Fabric:
    """Contact-normal fabric tensor (see :func:`fabric`).

    Attributes
    ----------
    tensor : (dim, dim) float64, F = <n n> over contacts (trace 1)
    mean : (dim, dim) float64, the same tensor (the global value)
    deviator : (dim, dim) float64, D = F - I / dim
    eigenvalues : (dim,) float64, of F, ascending
    anisotropy : float, a: 2 (l_max - l_min) in 2D (Rothenburg & Bathurst 1989,
        E(theta) = [1 + a cos 2(theta - theta_a)] / 2 pi); sqrt(3/2 a_ij a_ij) with
        a_ij = 15/2 D_ij in 3D (a for an axisymmetric E(n) = [1 + a_ij n_i n_j] / 4 pi)
    n_contacts : int
    """

    tensor: np.ndarray
    mean: np.ndarray
    deviator: np.ndarray
    eigenvalues: np.ndarray
    anisotropy: float
    n_contacts: int


# ---------------------------------------------------------------------------------------
# Input handling and neighbour lists
# ---------------------------------------------------------------------------------------

def _particles(pack: Any, radii: Any, scene: Any) -> tuple[np.ndarray, np.ndarray, Any]:
    """(positions (N, dim), radii (N,), domain or None) from a Pack or arrays."""
    if radii is None:
        if not (hasattr(pack, "positions") and hasattr(pack, "radii")):
            raise ParameterError("give a Pack, or positions (N, dim) and radii (N,) arrays")
        pos, r = pack.positions, pack.radii
        if scene is None:
            scene = getattr(pack, "scene", None)
    else:
        pos, r = pack, radii
    pos = np.asarray(pos, dtype=np.float64)
    if pos.ndim != 2 or pos.shape[1] not in (2, 3):
        raise ParameterError(f"positions must have shape (N, 2) or (N, 3), got {pos.shape}")
    r = np.array(np.broadcast_to(np.asarray(r, dtype=np.float64), (pos.shape[0],)))
    if not (np.all(np.isfinite(pos)) and np.all(np.isfinite(r)) and np.all(r >= 0.0)):
        raise ParameterError("positions must be finite and radii finite and >= 0")
    domain = getattr(scene, "domain", scene)
    if domain is not None and int(domain.dimension) != pos.shape[1]:
        raise ParameterError(f"the scene is {domain.dimension}D but positions are "
                             f"{pos.shape[1]}D")
    return pos, r, domain


def _wall_setup(walls: bool, dim: int) -> tuple[tuple[str, ...], np.ndarray]:
    """Wall names and outward unit normals (from the particle towards the wall)."""
    if not walls:
        return (), np.zeros((0, dim))
    names = ("x=0", "x=L", "floor") if dim == 2 else ("x=0", "x=L", "y=0", "y=B", "floor")
    normals = np.zeros((len(names), dim))
    normals[0, 0], normals[1, 0], normals[-1, dim - 1] = -1.0, 1.0, -1.0
    if dim == 3:
        normals[2, 1], normals[3, 1] = -1.0, 1.0
    return names, normals


def _wall_gaps(pos: np.ndarray, r: np.ndarray, domain: Any) -> np.ndarray:
    """(N, n_walls) gaps to each wall, m, columns as in :func:`_wall_setup`."""
    dim = pos.shape[1]
    cols = [pos[:, 0] - r, domain.length - pos[:, 0] - r]
    if dim == 3:
        cols += [pos[:, 1] - r, float(domain.width) - pos[:, 1] - r]
    cols.append(pos[:, dim - 1] - r)
    return np.stack(cols, axis=1)


def _contact_pairs(pos: np.ndarray, r: np.ndarray,
                   tolerance: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Contact pairs, their gaps (m), centre distances (m) and i -> j vectors."""
    if not (isinstance(tolerance, int | float) and math.isfinite(tolerance)):
        raise ParameterError(f"tolerance must be a finite number, got {tolerance!r}")
    if r.size < 2:
        return (np.zeros((0, 2), np.int64), np.zeros(0), np.zeros(0),
                np.zeros((0, pos.shape[1])))
    skin = max(tolerance, 0.0) * float(r.max()) * (1.0 + 1e-9) + 1e-12 * float(r.max())
    pairs = neighbour_pairs(pos, r, skin=skin)
    vec = pos[pairs[:, 1]] - pos[pairs[:, 0]]
    dist = np.sqrt(np.einsum("ij,ij->i", vec, vec))
    ri, rj = r[pairs[:, 0]], r[pairs[:, 1]]
    gaps = dist - (ri + rj)
    keep = gaps <= tolerance * np.minimum(ri, rj)
    return pairs[keep], gaps[keep], dist[keep], vec[keep]


def _pairs_within(pos: np.ndarray, r_max: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Pairs i < j with centre distance < r_max, their distances and i -> j vectors."""
    if pos.shape[0] < 2:
        return np.zeros((0, 2), np.int64), np.zeros(0), np.zeros((0, pos.shape[1]))
    pairs = neighbour_pairs(pos, np.zeros(pos.shape[0]), cutoff=float(r_max))
    vec = pos[pairs[:, 1]] - pos[pairs[:, 0]]
    dist = np.sqrt(np.einsum("ij,ij->i", vec, vec))
    keep = dist < r_max
    return pairs[keep], dist[keep], vec[keep]


def _directed(pairs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Both directions of undirected pairs, sorted by source: (src, dst)."""
    src = np.concatenate([pairs[:, 0], pairs[:, 1]])
    dst = np.concatenate([pairs[:, 1], pairs[:, 0]])
    order = np.argsort(src, kind="stable")
    return src[order], dst[order]


def _nearest(pos: np.ndarray, k: int) -> tuple[np.ndarray, np.ndarray]:
    """Directed edges (src, dst): for each particle its k nearest others (by centre).

    Candidates come from the cell grid within a cutoff estimated from the number
    density; particles with fewer than k candidates (near walls, the free surface or
    the edge of a patch) are searched again with a growing cutoff, only they carrying a
    search radius (the others get radius 0), so the grid work stays O(N).
    Ties at the k-th distance are broken by the order of the candidate list
    (deterministic for given positions).
    """
    n, dim = pos.shape
    kk = min(int(k), n - 1)
    if kk <= 0:
        return np.zeros(0, np.int64), np.zeros(0, np.int64)
    span = np.ptp(pos, axis=0)
    span = span[span > 0.0]
    if span.size == 0:
        raise ParameterError("all particles sit at the same position")
    # radius of a ball holding about 1.5 (k + 1) particles at the bounding-box density
    unit_ball = math.pi ** (span.size / 2) / math.gamma(span.size / 2 + 1)
    cut = float((1.5 * (kk + 1) * np.prod(span) / (n * unit_ball)) ** (1.0 / span.size))
    cut = min(cut, float(np.max(span)) * 1.001 + 1e-300)
    srcs: list[np.ndarray] = []
    dsts: list[np.ndarray] = []
    pairs, dist, _ = _pairs_within(pos, cut)
    todo = np.arange(n)
    for _ in range(200):
        src = np.concatenate([pairs[:, 0], pairs[:, 1]])
        dst = np.concatenate([pairs[:, 1], pairs[:, 0]])
        d = np.concatenate([dist, dist])
        wanted = np.zeros(n, dtype=bool)
        wanted[todo] = True
        keep = wanted[src] & (d < cut)
        src, dst, d = src[keep], dst[keep], d[keep]
        count = np.bincount(src, minlength=n)
        done = wanted & (count >= kk)
        sel = done[src]
        src, dst, d = src[sel], dst[sel], d[sel]
        order = np.lexsort((d, src))
        src, dst = src[order], dst[order]
        first = np.searchsorted(src, src, side="left")
        rank = np.arange(src.size) - first
        srcs.append(src[rank < kk])
        dsts.append(dst[rank < kk])
        todo = np.flatnonzero(wanted & ~done)
        if todo.size == 0:
            break
        cut *= 1.5
        search = np.zeros(n)
        search[todo] = cut
        pairs = neighbour_pairs(pos, search)
        vec = pos[pairs[:, 1]] - pos[pairs[:, 0]]
        dist = np.sqrt(np.einsum("ij,ij->i", vec, vec))
    else:  # pragma: no cover - the cutoff outgrows the bounding box long before
        raise ParameterError("nearest-neighbour search did not converge")
    src = np.concatenate(srcs)
    dst = np.concatenate(dsts)
    order = np.argsort(src, kind="stable")
    return src[order], dst[order]


def _neighbour_edges(pos: np.ndarray, r: np.ndarray, neighbours: str, k: int,
                     r_max: float | None, tolerance: float) -> tuple[np.ndarray, np.ndarray, str]:
    """Directed neighbour edges (src, dst) by the rule, and the rule's description."""
    if neighbours == "nearest":
        if not isinstance(k, int | np.integer) or k < 1:
            raise ParameterError(f"k must be an integer >= 1, got {k!r}")
        src, dst = _nearest(pos, int(k))
        return src, dst, f"{int(k)} nearest"
    if neighbours == "cutoff":
        if r_max is None or not r_max > 0.0:
            raise ParameterError("neighbours='cutoff' needs r_max > 0 (m)")
        pairs, _, _ = _pairs_within(pos, float(r_max))
        src, dst = _directed(pairs)
        return src, dst, f"centre distance < {float(r_max):g} m"
    if neighbours == "contacts":
        pairs = _contact_pairs(pos, r, tolerance)[0]
        src, dst = _directed(pairs)
        return src, dst, f"contacts (tolerance {tolerance:g})"
    raise ParameterError(f"neighbours must be 'nearest', 'cutoff' or 'contacts', "
                         f"got {neighbours!r}")


# ---------------------------------------------------------------------------------------
# Contacts and coordination
# ---------------------------------------------------------------------------------------

def contacts(pack: Any, radii: Any = None, *, tolerance: float = CONTACT_TOLERANCE,
             scene: Any = None) -> Contacts:
    """Particle-particle and wall contacts.

    Particles i and j touch when their gap ``|x_j - x_i| - (r_i + r_j)`` is at most
    ``tolerance * min(r_i, r_j)``; a particle touches a wall (or the floor) when
    ``distance - r_i <= tolerance * r_i``. The default tolerance, 1e-3, is about twice
    the median overlap of a settled pack (delta / r ~ 5e-4, see
    :data:`CONTACT_TOLERANCE`); set it of the order of ``pack.info["max_overlap"]`` for
    stiffer or softer material.

    Parameters
    ----------
    pack : Pack, or positions (N, dim) float64, m
    radii : (N,) float64, m (with positions; omit for a Pack)
    tolerance : float, relative to the smaller radius, dimensionless
    scene : Scene or Domain, optional, for the wall contacts (a Pack's own by default)

    Returns
    -------
    Contacts
    """
    pos, r, domain = _particles(pack, radii, scene)
    n, dim = pos.shape
    pairs, gaps, dist, vec = _contact_pairs(pos, r, tolerance)
    with np.errstate(invalid="ignore", divide="ignore"):
        normals = np.where(dist[:, None] > 0.0, vec / dist[:, None], 0.0)
    per = (np.bincount(pairs[:, 0], minlength=n) + np.bincount(pairs[:, 1], minlength=n))
    names, _ = _wall_setup(domain is not None, dim)
    if domain is not None:
        flags = _wall_gaps(pos, r, domain) <= tolerance * r[:, None]
    else:
        flags = np.zeros((n, 0), dtype=bool)
    return Contacts(pairs=pairs, gaps=gaps, normals=normals, per_particle=per,
                    wall_flags=flags, wall_names=names, walls=flags.sum(axis=1),
                    mean=float(2.0 * len(pairs) / n) if n else math.nan,
                    tolerance=float(tolerance))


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
    scene : Scene or Domain, optional, for the walls (a Pack's own by default)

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


# ---------------------------------------------------------------------------------------
# Bond-orientational order
# ---------------------------------------------------------------------------------------

def hexatic(pack: Any, radii: Any = None, *, neighbours: NeighbourRule = "nearest",
            k: int = 6, r_max: float | None = None, tolerance: float = CONTACT_TOLERANCE,
            threshold: float = 0.7) -> Hexatic:
    """Hexatic bond order psi6 of a 2D pack, per particle and global.

    ``psi6(i) = (1 / n_i) sum_j exp(6 i theta_ij)``, theta_ij the angle of
    ``x_j - x_i`` to the x axis, over the neighbours j of i. Neighbours are, by default,
    the ``k = 6`` nearest particles (by centre distance), the usual definition (Nelson &
    Halperin; freud's ``Hexatic`` with ``num_neighbors=6``): a perfect triangular
    lattice gives psi6 = 1 everywhere. ``neighbours="cutoff"`` takes all particles with
    centre distance < ``r_max`` (m), ``neighbours="contacts"`` the contacts (then a
    disc with two opposite contacts also scores 1). A particle is crystalline when
    ``|psi6(i)| >= threshold`` (0.7 by default).

    Parameters
    ----------
    pack : Pack, or positions (N, 2) float64, m
    radii : (N,) float64, m (with positions)
    neighbours : ``"nearest"``, ``"cutoff"`` or ``"contacts"``
    k : int, number of nearest neighbours
    r_max : float, m, cutoff distance for ``neighbours="cutoff"``
    tolerance : float, relative contact tolerance for ``neighbours="contacts"``
    threshold : float, |psi6| from which a particle counts as crystalline

    Returns
    -------
    Hexatic
    """
    pos, r, _ = _particles(pack, radii, None)
    if pos.shape[1] != 2:
        raise ParameterError("hexatic (psi6) is for 2D packs; use steinhardt in 3D")
    n = pos.shape[0]
    src, dst, rule = _neighbour_edges(pos, r, neighbours, k, r_max, tolerance)
    vec = pos[dst] - pos[src]
    u = (vec[:, 0] + 1j * vec[:, 1]) / np.hypot(vec[:, 0], vec[:, 1])
    e6 = u**6
    nn = np.bincount(src, minlength=n)
    with np.errstate(invalid="ignore", divide="ignore"):
        psi = (np.bincount(src, weights=e6.real, minlength=n)
               + 1j * np.bincount(src, weights=e6.imag, minlength=n)) / nn
    psi[nn == 0] = complex(math.nan, math.nan)
    mag = np.abs(psi)
    has = nn > 0
    cryst = has & (np.nan_to_num(mag) >= threshold)
    return Hexatic(
        psi6=psi, per_particle=mag,
        mean=float(mag[has].mean()) if has.any() else math.nan,
        order=float(abs(psi[has].mean())) if has.any() else math.nan,
        crystalline=cryst,
        crystalline_fraction=float(cryst.sum() / has.sum()) if has.any() else math.nan,
        n_neighbours=nn, neighbours=rule, threshold=float(threshold))


def _harmonics(vec: np.ndarray, l: int) -> np.ndarray:  # noqa: E741
    """(E, l + 1) spherical harmonics Y_lm of the directions vec, m = 0..l.

    Orthonormal, with the Condon-Shortley phase (as scipy's ``sph_harm_y``), from the
    stable recurrence of the normalised associated Legendre functions written in
    ``cos theta = z / r`` and ``sin theta e^{i phi} = (x + i y) / r`` (no angles).
    """
    rr = np.sqrt(np.einsum("ij,ij->i", vec, vec))
    x = vec[:, 2] / rr
    u = (vec[:, 0] + 1j * vec[:, 1]) / rr
    out = np.empty((vec.shape[0], l + 1), dtype=np.complex128)
    pmm = np.full(vec.shape[0], math.sqrt(1.0 / (4.0 * math.pi)))  # P~_mm / sin^m theta
    upow = np.ones(vec.shape[0], dtype=np.complex128)
    for m in range(l + 1):
        if m > 0:
            pmm = -math.sqrt((2 * m + 1) / (2 * m)) * pmm
            upow = upow * u
        if m == l:
            out[:, m] = pmm * upow
            continue
        p_prev, p = pmm, math.sqrt(2 * m + 3) * x * pmm      # degrees m and m + 1
        for ll in range(m + 2, l + 1):
            a = math.sqrt((4 * ll * ll - 1) / (ll * ll - m * m))
            b = math.sqrt(((ll - 1) ** 2 - m * m) / (4 * (ll - 1) ** 2 - 1))
            p_prev, p = p, a * (x * p - b * p_prev)
        out[:, m] = p * upow
    return out


def _ql(qlm: np.ndarray, l: int) -> np.ndarray:  # noqa: E741
    """Rotational invariant q_l from q_lm, m = 0..l (the m < 0 terms by symmetry)."""
    s = np.abs(qlm[..., 0]) ** 2 + 2.0 * np.sum(np.abs(qlm[..., 1:]) ** 2, axis=-1)
    return np.sqrt(4.0 * math.pi / (2 * l + 1) * s)


def steinhardt(pack: Any, radii: Any = None, l: int = 6, *,  # noqa: E741
               neighbours: NeighbourRule = "nearest", k: int = 12,
               r_max: float | None = None, tolerance: float = CONTACT_TOLERANCE,
               bond_threshold: float = 0.7, min_solid_bonds: int = 7) -> Steinhardt:
    """Steinhardt bond order Q_l of a 3D pack, per particle and global.

    ``q_lm(i) = (1 / n_i) sum_j Y_lm(x_j - x_i)`` over the neighbours j of i and
    ``q_l(i) = sqrt(4 pi / (2 l + 1) sum_m |q_lm(i)|^2)`` (Steinhardt, Nelson & Ronchetti
    1983; freud's ``Steinhardt``). Neighbours are, by default, the ``k = 12`` nearest
    particles: perfect lattices give Q6 = 0.575 (fcc) and 0.485 (hcp), Q4 = 0.191 and
    0.097. For bcc use ``k=14`` (first and second shells: Q6 = 0.511, Q4 = 0.036) or
    ``k=8`` (first shell: Q6 = 0.629, Q4 = 0.509). ``neighbours="cutoff"`` takes all
    particles with centre distance < ``r_max`` (m; e.g. 1.2 to 1.4 diameters, the first
    minimum of g(r)), ``neighbours="contacts"`` the contacts.

    Crystalline particles by ten Wolde, Ruiz-Montero & Frenkel (1996): a bond i-j is
    solid when ``Re sum_m q_lm(i) q_lm(j)* / (|q_l(i)| |q_l(j)|) > bond_threshold``
    (0.7), a particle is crystalline with at least ``min_solid_bonds`` (7) solid bonds;
    meant for l = 6.

    Parameters
    ----------
    pack : Pack, or positions (N, 3) float64, m
    radii : (N,) float64, m (with positions)
    l : int, degree (4 and 6 are usual)
    neighbours : ``"nearest"``, ``"cutoff"`` or ``"contacts"``
    k : int, number of nearest neighbours
    r_max : float, m, cutoff distance for ``neighbours="cutoff"``
    tolerance : float, relative contact tolerance for ``neighbours="contacts"``
    bond_threshold : float, normalised q_l(i).q_l(j) above which a bond is solid
    min_solid_bonds : int, solid bonds from which a particle is crystalline

    Returns
    -------
    Steinhardt
    """
    pos, r, _ = _particles(pack, radii, None)
    if pos.shape[1] != 3:
        raise ParameterError("steinhardt is for 3D packs; use hexatic (psi6) in 2D")
    if not isinstance(l, int | np.integer) or l < 0:
        raise ParameterError(f"l must be an integer >= 0, got {l!r}")
    l = int(l)  # noqa: E741
    n = pos.shape[0]
    src, dst, rule = _neighbour_edges(pos, r, neighbours, k, r_max, tolerance)
    nn = np.bincount(src, minlength=n)
    has = nn > 0
    ylm = _harmonics(pos[dst] - pos[src], l)
    qlm = np.empty((n, l + 1), dtype=np.complex128)
    with np.errstate(invalid="ignore", divide="ignore"):
        for m in range(l + 1):
            qlm[:, m] = (np.bincount(src, weights=ylm[:, m].real, minlength=n)
                         + 1j * np.bincount(src, weights=ylm[:, m].imag, minlength=n)) / nn
    qlm[~has] = complex(math.nan, math.nan)
    ql = _ql(qlm, l)
    # ten Wolde solid bonds: sum over m = -l..l of q_lm(i) q_lm(j)*, real by symmetry
    dot = (qlm[src, 0] * np.conj(qlm[dst, 0])).real
    for m in range(1, l + 1):
        dot += 2.0 * (qlm[src, m] * np.conj(qlm[dst, m])).real
    norm = np.sqrt(np.abs(qlm[:, 0]) ** 2 + 2.0 * np.sum(np.abs(qlm[:, 1:]) ** 2, axis=1))
    with np.errstate(invalid="ignore", divide="ignore"):
        solid = dot / (norm[src] * norm[dst]) > bond_threshold
    bonds = np.bincount(src[solid], minlength=n)
    cryst = has & (bonds >= min_solid_bonds)
    return Steinhardt(
        l=l, qlm=qlm, per_particle=ql,
        mean=float(ql[has].mean()) if has.any() else math.nan,
        order=float(_ql(qlm[has].mean(axis=0), l)) if has.any() else math.nan,
        solid_bonds=bonds, crystalline=cryst,
        crystalline_fraction=float(cryst.sum() / has.sum()) if has.any() else math.nan,
        n_neighbours=nn, neighbours=rule)


# ---------------------------------------------------------------------------------------
# Radial distribution function and profiles
# ---------------------------------------------------------------------------------------

def _default_box(pos: np.ndarray, domain: Any) -> tuple[tuple[float, float], ...]:
    if domain is None:
        return tuple((float(a), float(b)) for a, b in zip(pos.min(0), pos.max(0), strict=True))
    return tuple((0.0, float(e)) for e in domain.lateral) + ((0.0, float(domain.height)),)


def rdf(pack: Any, radii: Any = None, *, r_max: float | None = None, bins: int = 100,
        box: Any = None, scene: Any = None) -> RDF:
    """Radial distribution function g(r) of particle centres.

    ``g(r) = H(r) / (N_ref rho dV(r))``: H counts the pairs at distance r seen from the
    reference particles, rho = N / V is the number density of the centres in the
    ``box``, dV the shell area (2D) or volume (3D). Boundary correction by guard zone
    ("minus sampling"): only particles whose centre lies at least ``r_max`` from every
    face of the box are references, so each reference's shell lies whole inside the box
    and g needs no edge weights; all particles in the box count as partners. An ideal
    gas gives g = 1.

    Parameters
    ----------
    pack : Pack, or positions (N, dim) float64, m
    radii : (N,) float64, m (with positions; unused but for the default r_max)
    r_max : float, m, largest distance; default: 6 mean radii (3 diameters, the first
        three shells), at most a quarter of the smallest box extent. The work grows as
        r_max^dim: a few seconds for 1e5 spheres at 3 diameters
    bins : int, number of bins over [0, r_max]
    box : sequence of (lo, hi) per axis, m; default: the domain below H_d,
        ``[0, L] x [0, H_d]`` (2D) or ``[0, L] x [0, B] x [0, H_d]`` (3D), or the
        bounding box of the centres for arrays without a scene
    scene : Scene or Domain, optional (a Pack's own by default)

    Returns
    -------
    RDF
    """
    pos, r, domain = _particles(pack, radii, scene)
    dim = pos.shape[1]
    bx = _default_box(pos, domain) if box is None else tuple(
        (float(a), float(b)) for a, b in box)
    if len(bx) != dim or any(not b > a for a, b in bx):
        raise ParameterError(f"box must give (lo, hi) with hi > lo for each of the {dim} axes")
    lo = np.array([a for a, _ in bx])
    hi = np.array([b for _, b in bx])
    inside = np.all((pos >= lo) & (pos <= hi), axis=1)
    p = pos[inside]
    extent = hi - lo
    if r_max is None:
        r_max = min(6.0 * float(r.mean()) if r.size and r.mean() > 0 else math.inf,
                    float(extent.min()) / 4.0)
    if not r_max > 0.0 or not isinstance(bins, int) or bins < 1:
        raise ParameterError(f"need r_max > 0 (m) and bins >= 1, got {r_max!r}, {bins!r}")
    r_max = float(r_max)
    ref = np.all((p - lo >= r_max) & (hi - p >= r_max), axis=1)
    n_ref = int(ref.sum())
    if n_ref == 0:
        raise ParameterError(f"no particle lies r_max = {r_max:g} m from every box face; "
                             "use a smaller r_max")
    pairs, dist, _ = _pairs_within(p, r_max)
    edges = np.linspace(0.0, r_max, bins + 1)
    # each pair counts once for each of its ends that is a reference
    w = ref[pairs[:, 0]].astype(np.float64) + ref[pairs[:, 1]]
    b = np.minimum((dist * (bins / r_max)).astype(np.int64), bins - 1)
    hist = np.bincount(b, weights=w, minlength=bins)
    volume = float(np.prod(extent))
    rho = p.shape[0] / volume
    if dim == 2:
        shell = math.pi * (edges[1:] ** 2 - edges[:-1] ** 2)
    else:
        shell = 4.0 / 3.0 * math.pi * (edges[1:] ** 3 - edges[:-1] ** 3)
    return RDF(edges=edges, r=0.5 * (edges[1:] + edges[:-1]), g=hist / (n_ref * rho * shell),
               mean=rho, n_reference=n_ref, n_particles=int(p.shape[0]), box=bx)


def _slab_volumes(coord: np.ndarray, r: np.ndarray, edges: np.ndarray, dim: int) -> np.ndarray:
    """(K,) particle volume (area in 2D) between consecutive uniform edges along coord.

    Exact circular segments / spherical caps (SPEC 4); each particle touches only the
    few bins its diameter spans, so the work is O(N * 2 r_max / width).
    """
    nb = edges.size - 1
    out = np.zeros(nb)
    if coord.size == 0:
        return out
    w = (edges[-1] - edges[0]) / nb
    k0 = np.floor((coord - r - edges[0]) / w).astype(np.int64)
    span = int(math.ceil(2.0 * float(r.max()) / w)) + 2
    below = volume_below(coord, r, edges[0] + k0 * w, dim)
    for t in range(1, span + 1):
        j = k0 + t
        now = volume_below(coord, r, edges[0] + j * w, dim)
        b = j - 1
        ok = (b >= 0) & (b < nb)
        out += np.bincount(b[ok], weights=(now - below)[ok], minlength=nb)
        below = now
    return out


def _bins(lo: float, hi: float, width: float) -> np.ndarray:
    if not (hi > lo and width > 0.0):
        raise ParameterError(f"need a range hi > lo and width > 0, got ({lo}, {hi}), {width}")
    return np.linspace(lo, hi, max(1, int(round((hi - lo) / width))) + 1)


def density_profile(pack: Any, radii: Any = None, *, width: float | None = None,
                    z_range: tuple[float, float] | None = None, scene: Any = None) -> Profile:
    """Vertical solid-fraction profile phi(z): area (2D) or volume (3D) fraction in bins.

    Each bin's phi is the part of the particles between its bounding planes (exact
    segments / caps, SPEC 4) over the bin's share of the domain, ``L dz`` (2D) or
    ``L B dz`` (3D). The floor's layering shows as oscillations of period about one
    diameter; the free surface as the decay at the top.

    Parameters
    ----------
    pack : Pack, or positions (N, dim) float64, m
    radii : (N,) float64, m (with positions)
    width : float, m, bin width; default a fifth of the mean radius
    z_range : (lo, hi), m; default (0, max(z + r))
    scene : Scene or Domain, optional, for the lateral extent (a Pack's own by default;
        without one the lateral extent is that of the particles, ``max(x + r) -
        min(x - r)`` per axis)

    Returns
    -------
    Profile
    """
    pos, r, domain = _particles(pack, radii, scene)
    dim = pos.shape[1]
    z = pos[:, dim - 1]
    if domain is not None:
        area = float(np.prod(domain.lateral))
    else:
        area = float(np.prod(np.max(pos[:, :-1] + r[:, None], 0)
                             - np.min(pos[:, :-1] - r[:, None], 0)))
    lo, hi = (0.0, float(np.max(z + r))) if z_range is None else (
        float(z_range[0]), float(z_range[1]))
    edges = _bins(lo, hi, float(r.mean()) / 5.0 if width is None else float(width))
    vol = _slab_volumes(z, r, edges, dim)
    phi = vol / (area * np.diff(edges))
    return Profile(edges=edges, centres=0.5 * (edges[1:] + edges[:-1]), phi=phi,
                   mean=float(vol.sum() / (area * (hi - lo))), coordinate="height")


def wall_profile(pack: Any, radii: Any = None, *, width: float | None = None,
                 max_distance: float | None = None,
                 z_range: tuple[float, float] | None = None, scene: Any = None) -> Profile:
    """Solid fraction against the distance to the lateral walls (the wall effect).

    The distance s to a wall is measured normal to it: s = x and L - x for the walls
    x = 0, L (and s = y, B - y for y = 0, B in 3D). phi(s) is the part of the particles
    in the slabs ``s in [s_k, s_k+1)`` next to each wall (exact segments / caps) over
    those slabs' volume, ``ds H`` per wall in 2D, ``ds B H`` or ``ds L H`` in 3D, so the
    3D profile is the wall-area-weighted mean over the four walls (each slab runs over
    the whole face, corners included). Only particles with centres in ``z_range``
    count, and H is its height; partial particles at its ends are counted whole or not
    at all, which balances on average.

    Parameters
    ----------
    pack : Pack, or positions (N, dim) float64, m
    radii : (N,) float64, m (with positions)
    width : float, m, bin width; default a fifth of the mean radius
    max_distance : float, m; default and maximum half the smallest lateral extent
    z_range : (lo, hi), m, vertical range of the centres; default (0, H_d)
    scene : Scene or Domain (a Pack's own by default; required for arrays)

    Returns
    -------
    Profile
    """
    pos, r, domain = _particles(pack, radii, scene)
    if domain is None:
        raise ParameterError("wall_profile needs the domain: give a Pack or scene=")
    dim = pos.shape[1]
    lateral = [float(e) for e in domain.lateral]
    lo, hi = (0.0, float(domain.height)) if z_range is None else (
        float(z_range[0]), float(z_range[1]))
    if not hi > lo:
        raise ParameterError(f"z_range must have hi > lo, got ({lo}, {hi})")
    s_max = min(lateral) / 2.0
    if max_distance is not None:
        s_max = min(s_max, float(max_distance))
    edges = _bins(0.0, s_max, float(r.mean()) / 5.0 if width is None else float(width))
    sel = (pos[:, dim - 1] >= lo) & (pos[:, dim - 1] < hi)
    p, rs = pos[sel], r[sel]
    vol = np.zeros(edges.size - 1)
    face = 0.0
    for axis, extent in enumerate(lateral):
        # the face's measure normal to this axis: H (2D) or H times the other extent (3D)
        other = float(np.prod([e for a, e in enumerate(lateral) if a != axis]))
        for coord in (p[:, axis], extent - p[:, axis]):
            vol += _slab_volumes(coord, rs, edges, dim)
            face += other * (hi - lo)
    phi = vol / (face * np.diff(edges))
    return Profile(edges=edges, centres=0.5 * (edges[1:] + edges[:-1]), phi=phi,
                   mean=float(vol.sum() / (face * s_max)), coordinate="wall distance")


# ---------------------------------------------------------------------------------------
# Fabric
# ---------------------------------------------------------------------------------------

def fabric(pack: Any, radii: Any = None, *, tolerance: float = CONTACT_TOLERANCE,
           walls: bool = False, scene: Any = None) -> Fabric:
    """Fabric tensor of the contact normals, ``F = (1 / M) sum_c n_c n_c``.

    Over the particle-particle contacts of :func:`contacts` (unit normals n from one
    centre to the other; the sign does not matter), and with ``walls=True`` also the
    wall and floor contacts (normal to the wall). F has trace 1; an isotropic fabric
    has F = I / dim. The scalar ``anisotropy`` is defined in :class:`Fabric`.

    Parameters
    ----------
    pack : Pack, or positions (N, dim) float64, m
    radii : (N,) float64, m (with positions)
    tolerance : float, relative contact tolerance (see :func:`contacts`)
    walls : bool, include the wall contacts
    scene : Scene or Domain, optional (a Pack's own by default)

    Returns
    -------
    Fabric
    """
    c = contacts(pack, radii, tolerance=tolerance, scene=scene)
    dim = c.normals.shape[1]
    normals = c.normals
    if walls and c.wall_flags.shape[1]:
        _, wn = _wall_setup(True, dim)
        normals = np.concatenate([normals, wn[np.nonzero(c.wall_flags)[1]]])
    m = normals.shape[0]
    if m == 0:
        tensor = np.full((dim, dim), math.nan)
        return Fabric(tensor=tensor, mean=tensor, deviator=tensor,
                      eigenvalues=np.full(dim, math.nan), anisotropy=math.nan, n_contacts=0)
    tensor = normals.T @ normals / m
    dev = tensor - np.eye(dim) / dim
    eig = np.linalg.eigvalsh(tensor)
    if dim == 2:
        aniso = 2.0 * float(eig[-1] - eig[0])
    else:
        a = 7.5 * dev
        aniso = float(math.sqrt(1.5 * np.sum(a * a)))
    return Fabric(tensor=tensor, mean=tensor, deviator=dev, eigenvalues=eig,
                  anisotropy=aniso, n_contacts=int(m))


# ---------------------------------------------------------------------------------------
# Per-pack scalars for the study dataset
# ---------------------------------------------------------------------------------------

def pack_measures(pack: Any, *, tolerance: float = CONTACT_TOLERANCE
                  ) -> dict[str, tuple[float, str, str]]:
    """The per-pack scalar measures: name -> (value, units, long_name).

    ``coordination``, ``coordination_no_rattlers``, ``rattler_fraction``,
    ``fabric_anisotropy``; in 2D ``psi6`` (mean |psi6(i)|, 6 nearest neighbours) and
    ``psi6_global`` (|<psi6>|); in 3D ``q6`` (mean q6(i), 12 nearest neighbours) and
    ``q6_global`` (Steinhardt's global Q6); ``crystalline_fraction`` (|psi6| >= 0.7 in
    2D; ten Wolde's >= 7 solid bonds in 3D). Units follow CF: ``"1"`` is dimensionless.
    """
    dim = int(np.asarray(pack.positions).shape[1])
    c = coordination(pack, tolerance=tolerance)
    f = fabric(pack, tolerance=tolerance)
    tol = f"contacts: gap <= {tolerance:g} min(r_i, r_j)"
    out: dict[str, tuple[float, str, str]] = {
        "coordination": (c.mean, "1", f"mean coordination number, all particles ({tol})"),
        "coordination_no_rattlers": (
            c.mean_no_rattlers, "1",
            "mean coordination number without rattlers (fewer than dim + 1 contacts, "
            "walls counted)"),
        "rattler_fraction": (c.rattler_fraction, "1", "fraction of rattlers"),
        "fabric_anisotropy": (f.anisotropy, "1", "contact-normal fabric anisotropy a"),
    }
    if dim == 2:
        h = hexatic(pack)
        out["psi6"] = (h.mean, "1", "mean local hexatic order |psi6|, 6 nearest neighbours")
        out["psi6_global"] = (h.order, "1", "global hexatic order |<psi6>|, 6 nearest "
                              "neighbours")
        out["crystalline_fraction"] = (h.crystalline_fraction, "1",
                                       "fraction of particles with |psi6| >= 0.7")
    else:
        s = steinhardt(pack, l=6)
        out["q6"] = (s.mean, "1", "mean local Steinhardt order q6, 12 nearest neighbours")
        out["q6_global"] = (s.order, "1", "global Steinhardt order Q6, 12 nearest neighbours")
        out["crystalline_fraction"] = (
            s.crystalline_fraction, "1",
            "fraction of crystalline particles (ten Wolde: >= 7 solid q6 bonds of 12)")
    return {k: (float(v), u, n) for k, (v, u, n) in out.items()}
