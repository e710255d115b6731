"""Bond-orientational order: the hexatic psi6 of 2D packs and Steinhardt's Q_l of 3D packs.

Neighbours are, by default, the ``k`` nearest particles (6 for psi6, 12 for Q_l), the
usual definition for the perfect-lattice reference values; ``neighbours="cutoff"``
(centre distance below ``r_max``) and ``neighbours="contacts"`` are the alternatives
(:mod:`pypack.analysis.neighbours`). In a periodic domain (a Pack's or the ``scene``'s,
or an explicit ``period``) neighbours are found across the seams and the bond vectors
are minimum images.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..errors import ParameterError
from ._common import CONTACT_TOLERANCE, NeighbourRule, minimum_image, particles, periods
from .neighbours import neighbour_edges

__all__ = ["Hexatic", "Steinhardt", "hexatic", "steinhardt"]


@dataclass(frozen=True)
class Hexatic:
    """Hexatic bond order psi6 of a 2D pack (see :func:`hexatic`).

    Attributes
    ----------
    psi6 : (N,) complex128, psi6(i) (NaN for particles without neighbours)
    per_particle : (N,) float64, |psi6(i)| in [0, 1] (NaN without neighbours)
    mean : float, mean of |psi6(i)| (local order; grain orientations do not matter)
    global_order : float, |mean of psi6(i)| (global orientational order; 1 only for a
        single crystal, small for a polycrystal or an amorphous pack)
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
    global_order: float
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
    global_order : float, global Q_l: the q_lm averaged over particles, then made
        rotationally invariant (Steinhardt et al. 1983; freud's ``Steinhardt.order``); for
        a perfect crystal it equals the per-particle value, for a random pack it tends to 0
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
    global_order: float
    solid_bonds: np.ndarray
    crystalline: np.ndarray
    crystalline_fraction: float
    n_neighbours: np.ndarray
    neighbours: str


def hexatic(pack: Any, radii: Any = None, *, neighbours: NeighbourRule = "nearest",
            k: int = 6, r_max: float | None = None, tolerance: float = CONTACT_TOLERANCE,
            threshold: float = 0.7, scene: Any = None, period: Any = None) -> Hexatic:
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
    scene : Scene or Domain, optional, for its periodic axis (a Pack's own by default)
    period : (2,) floats, m, optional: the period of each axis, 0 for an open one;
        overrides the scene's (e.g. ``[L, H]`` for a patch periodic in x and y)

    Returns
    -------
    Hexatic
    """
    pos, r, domain = particles(pack, radii, scene)
    if pos.shape[1] != 2:
        raise ParameterError("hexatic (psi6) is for 2D packs; use steinhardt in 3D")
    n = pos.shape[0]
    per = periods(domain, 2, period)
    src, dst, rule = neighbour_edges(pos, r, neighbours, k, r_max, tolerance, per)
    vec = minimum_image(pos[dst] - pos[src], per)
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
        global_order=float(abs(psi[has].mean())) if has.any() else math.nan,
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
               bond_threshold: float = 0.7, min_solid_bonds: int = 7, scene: Any = None,
               period: Any = None) -> Steinhardt:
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
    scene : Scene or Domain, optional, for its periodic axes (a Pack's own by default)
    period : (3,) floats, m, optional: the period of each axis, 0 for an open one;
        overrides the scene's

    Returns
    -------
    Steinhardt
    """
    pos, r, domain = particles(pack, radii, scene)
    if pos.shape[1] != 3:
        raise ParameterError("steinhardt is for 3D packs; use hexatic (psi6) in 2D")
    if not isinstance(l, int | np.integer) or l < 0:
        raise ParameterError(f"l must be an integer >= 0, got {l!r}")
    l = int(l)  # noqa: E741
    n = pos.shape[0]
    per = periods(domain, 3, period)
    src, dst, rule = neighbour_edges(pos, r, neighbours, k, r_max, tolerance, per)
    nn = np.bincount(src, minlength=n)
    has = nn > 0
    ylm = _harmonics(minimum_image(pos[dst] - pos[src], per), l)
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
        global_order=float(_ql(qlm[has].mean(axis=0), l)) if has.any() else math.nan,
        solid_bonds=bonds, crystalline=cryst,
        crystalline_fraction=float(cryst.sum() / has.sum()) if has.any() else math.nan,
        n_neighbours=nn, neighbours=rule)
