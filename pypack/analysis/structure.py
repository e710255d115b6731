"""Structure of a pack in space: the radial distribution function g(r), the vertical
solid-fraction profile and the profile against the distance to the lateral walls.

Solid fractions count the exact part of each particle in a slab (circular segments in
2D, spherical caps in 3D; ``docs/model.md`` §4), or, against a cylinder's wall, in an
annular shell (:mod:`pypack.analysis.radial`). Along the periodic axes of a periodic box
distances are minimum images and there are no walls. Lengths in m.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..errors import ParameterError
from ._common import particles, periods, wrap
from .density import volume_below
from .neighbours import pairs_within
from .radial import outside

__all__ = ["RDF", "Profile", "density_profile", "rdf", "wall_profile"]


@dataclass(frozen=True)
class RDF:
    """Radial distribution function (see :func:`rdf`).

    Attributes
    ----------
    edges : (K + 1,) float64, m, bin edges
    r : (K,) float64, m, bin centres
    g : (K,) float64, g(r)
    number_density : float, number density rho = N / V of the centres in the box, by
        which g is normalised, 1/m^2 (2D) or 1/m^3 (3D)
    n_reference : int, reference particles (at least r_max from every box face but
        those of the periodic axes)
    n_particles : int, particles with centres in the box
    box : tuple of (lo, hi) per axis, m
    """

    edges: np.ndarray
    r: np.ndarray
    g: np.ndarray
    number_density: float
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
    phi_overall : float, solid fraction of the whole profiled region (the mean of phi
        weighted by the bin widths)
    coordinate : str, ``"height"`` or ``"wall distance"`` (to a box's side walls or a
        cylinder's curved wall)
    """

    edges: np.ndarray
    centres: np.ndarray
    phi: np.ndarray
    phi_overall: float
    coordinate: str


def _default_box(pos: np.ndarray, domain: Any) -> tuple[tuple[float, float], ...]:
    if domain is None:
        return tuple((float(a), float(b)) for a, b in zip(pos.min(0), pos.max(0), strict=True))
    if domain.cylinder:
        # the largest square (x, y) inside the circle, for the guard zone's plane faces
        half = float(domain.radius) / math.sqrt(2.0)
        return ((-half, half), (-half, half), (0.0, float(domain.height)))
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
    gas gives g = 1. In a periodic box the periodic axes need no guard zone when the
    box spans their whole period ``[0, L]`` (the default): distances are minimum images,
    every particle is a reference along them and V is the periodic cell's, ``L H`` or
    ``L B H``; r_max is then at most half a period. A cylinder's default box is the
    square inscribed in its circle, times ``[0, H_d]``.

    Parameters
    ----------
    pack : Pack, or positions (N, dim) float64, m
    radii : (N,) float64, m (with positions; unused but for the default r_max)
    r_max : float, m, largest distance; default: 6 mean radii (3 diameters, the first
        three shells), at most a quarter of the smallest box extent. The work grows as
        r_max^dim: a few seconds for 1e5 spheres at 3 diameters
    bins : int, number of bins over [0, r_max]
    box : sequence of (lo, hi) per axis, m; default: the domain below H_d,
        ``[0, L] x [0, H_d]`` (2D) or ``[0, L] x [0, B] x [0, H_d]`` (3D box),
        ``[-R/sqrt 2, R/sqrt 2]^2 x [0, H_d]`` (cylinder), or the bounding box of the
        centres for arrays without a scene; within ``[0, L]`` along a periodic axis
    scene : Scene or Domain, optional (a Pack's own by default)

    Returns
    -------
    RDF
    """
    pos, r, domain = particles(pack, radii, scene)
    dim = pos.shape[1]
    period = periods(domain, dim)
    pos = wrap(pos, period)
    bx = _default_box(pos, domain) if box is None else tuple(
        (float(a), float(b)) for a, b in box)
    if len(bx) != dim or any(not b > a for a, b in bx):
        raise ParameterError(f"box must give (lo, hi) with hi > lo for each of the {dim} axes")
    lo = np.array([a for a, _ in bx])
    hi = np.array([b for _, b in bx])
    seam = np.zeros(dim, dtype=bool)                   # periodic axes spanned whole
    if period is not None:
        on = period > 0.0
        if np.any(on & ((lo < 0.0) | (hi > period * (1.0 + 1e-12)))):
            raise ParameterError("along a periodic axis the box must lie within [0, L]")
        seam = on & (lo <= 0.0) & (hi >= period * (1.0 - 1e-12))
    inside = np.all((pos >= lo) & (pos <= hi), axis=1)
    p = pos[inside]
    extent = hi - lo
    if r_max is None:
        r_max = min(6.0 * float(r.mean()) if r.size and r.mean() > 0 else math.inf,
                    float(extent.min()) / 4.0)
    if not r_max > 0.0 or not isinstance(bins, int) or bins < 1:
        raise ParameterError(f"need r_max > 0 (m) and bins >= 1, got {r_max!r}, {bins!r}")
    r_max = float(r_max)
    ref = np.all(((p - lo >= r_max) & (hi - p >= r_max)) | seam, axis=1)
    n_ref = int(ref.sum())
    if n_ref == 0:
        raise ParameterError(f"no particle lies r_max = {r_max:g} m from every box face; "
                             "use a smaller r_max")
    pairs, dist, _ = pairs_within(p, r_max, period)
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
               number_density=rho, n_reference=n_ref, n_particles=int(p.shape[0]), box=bx)


def _slab_volumes(coord: np.ndarray, r: np.ndarray, edges: np.ndarray, dim: int,
                  below: Callable[[np.ndarray, np.ndarray, np.ndarray], np.ndarray]
                  | None = None) -> np.ndarray:
    """(K,) particle volume (area in 2D) between consecutive uniform edges along coord.

    ``below(coord, r, level)`` is the part of each particle whose coordinate is below
    level; by default exact circular segments / spherical caps (``docs/model.md`` §4).
    Each particle touches only the few bins its diameter spans, so the work is
    O(N * 2 r_max / width).
    """
    if below is None:
        def below(c: np.ndarray, rr: np.ndarray, level: np.ndarray) -> np.ndarray:
            return volume_below(c, rr, level, dim)

    nb = edges.size - 1
    out = np.zeros(nb)
    if coord.size == 0:
        return out
    w = (edges[-1] - edges[0]) / nb
    k0 = np.floor((coord - r - edges[0]) / w).astype(np.int64)
    span = int(math.ceil(2.0 * float(r.max()) / w)) + 2
    last = below(coord, r, edges[0] + k0 * w)
    for t in range(1, span + 1):
        j = k0 + t
        now = below(coord, r, edges[0] + j * w)
        b = j - 1
        ok = (b >= 0) & (b < nb)
        out += np.bincount(b[ok], weights=(now - last)[ok], minlength=nb)
        last = now
    return out


def _bins(lo: float, hi: float, width: float) -> np.ndarray:
    if not (hi > lo and width > 0.0):
        raise ParameterError(f"need a range hi > lo and width > 0, got ({lo}, {hi}), {width}")
    return np.linspace(lo, hi, max(1, int(round((hi - lo) / width))) + 1)


def density_profile(pack: Any, radii: Any = None, *, width: float | None = None,
                    z_range: tuple[float, float] | None = None, scene: Any = None) -> Profile:
    """Vertical solid-fraction profile phi(z): area (2D) or volume (3D) fraction in bins.

    Each bin's phi is the part of the particles between its bounding planes (exact
    segments / caps, ``docs/model.md`` §4) over the bin's share of the domain, ``A dz``
    with the floor's area A: L (2D), L B (3D box, periodic or not) or pi R^2
    (cylinder). The floor's layering shows as oscillations of period about one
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
    pos, r, domain = particles(pack, radii, scene)
    dim = pos.shape[1]
    z = pos[:, dim - 1]
    if domain is not None:
        area = float(domain.floor_area)
    else:
        area = float(np.prod(np.max(pos[:, :-1] + r[:, None], 0)
                             - np.min(pos[:, :-1] - r[:, None], 0)))
    lo, hi = (0.0, float(np.max(z + r))) if z_range is None else (
        float(z_range[0]), float(z_range[1]))
    edges = _bins(lo, hi, float(r.mean()) / 5.0 if width is None else float(width))
    vol = _slab_volumes(z, r, edges, dim)
    phi = vol / (area * np.diff(edges))
    return Profile(edges=edges, centres=0.5 * (edges[1:] + edges[:-1]), phi=phi,
                   phi_overall=float(vol.sum() / (area * (hi - lo))), coordinate="height")


def wall_profile(pack: Any, radii: Any = None, *, width: float | None = None,
                 max_distance: float | None = None,
                 z_range: tuple[float, float] | None = None, scene: Any = None) -> Profile:
    """Solid fraction against the distance to the lateral walls (the wall effect).

    In a box the distance s to a wall is measured normal to it: s = x and L - x for the
    walls x = 0, L (and s = y, B - y for y = 0, B in 3D). phi(s) is the part of the
    particles in the slabs ``s in [s_k, s_k+1)`` next to each wall (exact segments /
    caps) over those slabs' volume, ``ds H`` per wall in 2D, ``ds B H`` or ``ds L H``
    in 3D, so the 3D profile is the wall-area-weighted mean over the four walls (each
    slab runs over the whole face, corners included).

    In a cylinder the profile is radial: s = R - rho, rho the distance from the axis,
    and phi(s) is the part of the particles in each annular shell
    ``R - s_k+1 < rho <= R - s_k`` (:mod:`pypack.analysis.radial`, error below 1e-9 of
    a sphere's volume) over the shell's volume ``pi ((R - s_k)^2 - (R - s_k+1)^2) H``;
    the shells reach the axis (s = R) by default, and ``phi_overall`` is then the solid
    fraction of the whole cross-section. A periodic box has no side walls (a
    ParameterError).

    Only particles with centres in ``z_range`` count, and H is its height; partial
    particles at its ends are counted whole or not at all, which balances on average.

    Parameters
    ----------
    pack : Pack, or positions (N, dim) float64, m
    radii : (N,) float64, m (with positions)
    width : float, m, bin width; default a fifth of the mean radius
    max_distance : float, m; default and maximum half the smallest lateral extent of a
        box, the radius R of a cylinder
    z_range : (lo, hi), m, vertical range of the centres; default (0, H_d)
    scene : Scene or Domain (a Pack's own by default; required for arrays)

    Returns
    -------
    Profile
    """
    pos, r, domain = particles(pack, radii, scene)
    if domain is None:
        raise ParameterError("wall_profile needs the domain: give a Pack or scene=")
    if domain.periodic:
        raise ParameterError("a periodic box has no side walls: wall_profile needs a box "
                             "with walls or a cylinder")
    dim = pos.shape[1]
    lo, hi = (0.0, float(domain.height)) if z_range is None else (
        float(z_range[0]), float(z_range[1]))
    if not hi > lo:
        raise ParameterError(f"z_range must have hi > lo, got ({lo}, {hi})")
    s_max = float(domain.radius) if domain.cylinder else domain.narrowest / 2.0
    if max_distance is not None:
        s_max = min(s_max, float(max_distance))
    edges = _bins(0.0, s_max, float(r.mean()) / 5.0 if width is None else float(width))
    sel = (pos[:, dim - 1] >= lo) & (pos[:, dim - 1] < hi)
    p, rs = pos[sel], r[sel]
    if domain.cylinder:
        big_r = float(domain.radius)
        s = big_r - np.hypot(p[:, 0], p[:, 1])
        vol = _slab_volumes(s, rs, edges, dim,
                            lambda c, rr, level: outside(c, rr, level, big_r))
        shells = math.pi * ((big_r - edges[:-1]) ** 2 - (big_r - edges[1:]) ** 2) * (hi - lo)
        total = math.pi * (big_r**2 - (big_r - s_max) ** 2) * (hi - lo)
        return Profile(edges=edges, centres=0.5 * (edges[1:] + edges[:-1]), phi=vol / shells,
                       phi_overall=float(vol.sum() / total), coordinate="wall distance")
    lateral = [float(e) for e in domain.lateral]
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
                   phi_overall=float(vol.sum() / (face * s_max)), coordinate="wall distance")
