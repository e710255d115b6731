"""Neighbour rules of the bond-order parameters: k nearest, a cutoff, or the contacts.

Each rule gives directed edges ``(src, dst)`` sorted by ``src``: for every particle the
neighbours whose bond directions enter psi6 or q_lm (:mod:`pypack.analysis.order`).
Along periodic axes (``period``, one length per axis, 0 for an open axis) distances are
those of the minimum image; the bond vectors are then
:func:`pypack.analysis._common.minimum_image` of ``x_dst - x_src``.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from scipy.spatial import cKDTree

from ..errors import ParameterError
from ..native.neighbours import neighbour_pairs
from ._common import minimum_image, wrap
from .contacts import touching_pairs

__all__ = ["directed", "k_nearest", "neighbour_edges", "pairs_within"]


def pairs_within(positions: np.ndarray, r_max: float,
                 period: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Pairs i < j with centre distance < r_max, on the compiled core's cell grid.

    Parameters
    ----------
    positions : (N, dim) float64, m
    r_max : float, m; at most half of every period
    period : (dim,) float64, m, or None: periods, 0 for an open axis

    Returns
    -------
    pairs : (M, 2) int64, sorted by (i, j)
    dist : (M,) float64, m, centre distances (minimum image)
    vec : (M, dim) float64, m, ``x_j - x_i`` (minimum image)
    """
    pos = np.asarray(positions, dtype=np.float64)
    if pos.shape[0] < 2:
        return np.zeros((0, 2), np.int64), np.zeros(0), np.zeros((0, pos.shape[1]))
    if period is not None and np.any((period > 0.0) & (period < 2.0 * float(r_max))):
        raise ParameterError(f"r_max = {float(r_max):g} m exceeds half a period "
                             f"({period.tolist()} m)")
    pairs = neighbour_pairs(pos, np.zeros(pos.shape[0]), cutoff=float(r_max), period=period)
    vec = minimum_image(pos[pairs[:, 1]] - pos[pairs[:, 0]], period)
    dist = np.linalg.norm(vec, axis=1)
    keep = dist < r_max
    return pairs[keep], dist[keep], vec[keep]


def directed(pairs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Both directions of undirected pairs, sorted by source: (src, dst)."""
    src = np.concatenate([pairs[:, 0], pairs[:, 1]])
    dst = np.concatenate([pairs[:, 1], pairs[:, 0]])
    order = np.argsort(src, kind="stable")
    return src[order], dst[order]


def _ranked(tree: cKDTree, pos: np.ndarray, rows: np.ndarray,
            m: int) -> tuple[np.ndarray, np.ndarray]:
    """The m nearest points of each row (itself included), ordered by (distance, index)."""
    d, idx = tree.query(pos[rows], k=m)
    d, idx = d.reshape(rows.size, m), idx.reshape(rows.size, m)
    d = np.where(idx == rows[:, None], -1.0, d)           # the particle itself first
    order = np.lexsort((idx, d), axis=-1)
    return np.take_along_axis(d, order, -1), np.take_along_axis(idx, order, -1)


def k_nearest(positions: np.ndarray, k: int,
              period: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Directed edges (src, dst): for each particle its k nearest others, by centre.

    A k-d tree search (:class:`scipy.spatial.cKDTree`, on the torus of its ``boxsize``
    along periodic axes: each other particle counts once, by its nearest image),
    O(N log N). Ties are broken by
    index: of several particles at the k-th distance the lowest indices are taken
    (exactly equal distances; the search is repeated with more candidates for the
    particles that have such a tie at the cut). With N <= k every other particle is a
    neighbour.

    Parameters
    ----------
    positions : (N, dim) float64, m
    k : int, >= 1
    period : (dim,) float64, m, or None: periods, 0 for an open axis

    Returns
    -------
    src, dst : (N min(k, N - 1),) int64, sorted by src, then by distance and index
    """
    pos = np.asarray(positions, dtype=np.float64)
    n = pos.shape[0]
    kk = min(int(k), n - 1)
    if kk <= 0:
        return np.zeros(0, np.int64), np.zeros(0, np.int64)
    if period is None:
        tree = cKDTree(pos)
    else:
        pos = wrap(pos, period)
        tree = cKDTree(pos, boxsize=period)
    rows = np.arange(n)
    m = min(kk + 2, n)              # itself, k others and one more to see a tie at the cut
    d, idx = _ranked(tree, pos, rows, m)
    tied = np.flatnonzero(d[:, kk] == d[:, kk + 1]) if m > kk + 1 else rows[:0]
    while tied.size:
        # more candidates until the last is farther than the k-th: all ties are in
        m = min(2 * m, n)
        dt, it = _ranked(tree, pos, tied, m)
        d_cut = dt[:, kk]
        done = (dt[:, -1] > d_cut) | (m == n)
        d[tied[done], : kk + 1] = dt[done, : kk + 1]
        idx[tied[done], : kk + 1] = it[done, : kk + 1]
        tied = tied[~done]
    # column 0 is the particle itself: had it been left out, all m candidates would be
    # at distance 0 from it, a tie, searched again until it was in
    dst = idx[:, 1: kk + 1]
    return np.repeat(rows, kk).astype(np.int64), dst.reshape(-1).astype(np.int64)


def neighbour_edges(pos: np.ndarray, r: np.ndarray, neighbours: str, k: int,
                    r_max: float | None, tolerance: Any,
                    period: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray, str]:
    """Directed neighbour edges (src, dst) by the rule, and the rule's description.

    Parameters
    ----------
    pos : (N, dim) float64, m
    r : (N,) float64, m
    neighbours : ``"nearest"`` (the ``k`` nearest, :func:`k_nearest`), ``"cutoff"``
        (centre distance < ``r_max``) or ``"contacts"`` (:func:`touching_pairs` with
        ``tolerance``)
    k : int
    r_max : float or None, m
    tolerance : float, relative contact tolerance
    period : (dim,) float64, m, or None: periods, 0 for an open axis

    Returns
    -------
    src, dst : int64 arrays sorted by src
    rule : str, e.g. ``"6 nearest"``
    """
    if neighbours == "nearest":
        if not isinstance(k, int | np.integer) or k < 1:
            raise ParameterError(f"k must be an integer >= 1, got {k!r}")
        src, dst = k_nearest(pos, int(k), period)
        return src, dst, f"{int(k)} nearest"
    if neighbours == "cutoff":
        if r_max is None or not r_max > 0.0:
            raise ParameterError("neighbours='cutoff' needs r_max > 0 (m)")
        src, dst = directed(pairs_within(pos, float(r_max), period)[0])
        return src, dst, f"centre distance < {float(r_max):g} m"
    if neighbours == "contacts":
        src, dst = directed(touching_pairs(pos, r, tolerance, period=period))
        return src, dst, f"contacts (tolerance {tolerance:g})"
    raise ParameterError(f"neighbours must be 'nearest', 'cutoff' or 'contacts', "
                         f"got {neighbours!r}")
