"""Neighbour pairs from the compiled core's linked-cell grid."""

from __future__ import annotations

from typing import Any

import numpy as np

from .. import _core
from ..errors import ParameterError
from .convert import _as_columns, real_array
from .status import Status


def neighbour_pairs(positions: Any, radii: Any, cutoff: float = 0.0,
                    skin: float = 0.0, period: Any = None) -> np.ndarray:
    """Pairs (i, j), i < j, 0-based, with |x_j - x_i| < max(r_i + r_j, cutoff) + skin.

    Found on the compiled core's linked-cell grid; (M, 2) int array sorted by (i, j).
    ``period`` (one length per axis, 0 for an open axis) makes axes periodic: positions
    are taken modulo the period and distances are minimum images; a period must be at
    least twice max(2 r_max, cutoff) + skin.
    """
    r = real_array(radii, "radii").reshape(-1)
    pos = real_array(positions, "positions")
    if pos.ndim != 2 or pos.shape[1] not in (2, 3):
        raise ParameterError(f"positions must have shape (N, 2) or (N, 3), got {pos.shape}")
    dim = pos.shape[1]
    periods = np.zeros(3)
    if period is not None:
        given = real_array(period, "period").reshape(-1)
        if given.size != dim or np.any(given < 0.0):
            raise ParameterError(f"period must be {dim} lengths >= 0 m (0: open), got {given}")
        periods[:dim] = given
        pos = np.where(given > 0.0, np.mod(pos, np.where(given > 0.0, given, 1.0)), pos)
    x = _as_columns(pos, r.size, dim, "positions")
    # A dense bed has up to 6 (3D) or 3 (2D) touching pairs per particle; a wider skin or
    # cut-off asks the core again with the count it found.
    capacity = max(16, (6 if dim == 3 else 3) * r.size)
    eps = max(skin, 1e-300)
    while True:
        pairs, npairs, status = _core.neighbour_pairs(x=x, r=r, cutoff=cutoff, skin=eps,
                                                      period=periods, capacity=capacity)
        if status == Status.OK:
            break
        if status != Status.CAPACITY:
            raise ParameterError(
                "neighbour_pairs: radii must be > 0 m, positions 2D or 3D, and each period "
                "at least twice max(2 r_max, cutoff) + skin")
        capacity = int(npairs)
    out = pairs[:, :npairs].T.astype(np.int64)          # sorted by (i, j) in the core
    out -= 1
    return out
