"""Checks and conversions of the arrays and scalars the compiled core takes."""

from __future__ import annotations

import numbers
from typing import Any

import numpy as np

from ..errors import ParameterError

#: The compiled core counts steps and particles in 32-bit integers.
INT32_MAX = 2**31 - 1


def real_array(a: Any, name: str) -> np.ndarray:
    """A fresh C-ordered float64 copy of ``a``; complex, non-numeric or non-finite input
    is refused with a ParameterError naming the array."""
    raw = np.asarray(a)
    if np.iscomplexobj(raw):
        raise ParameterError(f"{name} must be real numbers, got a complex array")
    if raw.dtype == object or raw.dtype.kind not in "biuf":
        raise ParameterError(f"{name} must be an array of real numbers, got dtype {raw.dtype}")
    arr = np.array(raw, dtype=np.float64, order="C", copy=True)
    if not np.all(np.isfinite(arr)):
        raise ParameterError(f"{name} must be finite")
    return arr


def _as_columns(a: Any, n: int, dim: int, name: str) -> np.ndarray:
    """A private (dim, N) Fortran-ordered float64 copy of an (N, dim) array."""
    arr = real_array(a, name)
    if arr.shape != (n, dim):
        raise ParameterError(f"{name} must have shape (N, {dim}) = ({n}, {dim}), got {arr.shape}")
    return arr.T   # (dim, N), Fortran-contiguous view of the fresh copy: f2py copies nothing


def _spin_columns(spins: Any, n: int, dim: int) -> np.ndarray:
    ns = 1 if dim == 2 else 3
    if spins is None:
        return np.zeros((ns, n), dtype=np.float64, order="F")
    arr = real_array(spins, "spins")
    want = (n,) if dim == 2 else (n, 3)
    if arr.shape != want and not (dim == 2 and arr.shape == (n, 1)):
        raise ParameterError(f"spins must have shape {want} in {dim}D (one spin per particle"
                             f"{'' if dim == 2 else ', 3 components'}), got {arr.shape}")
    return np.ascontiguousarray(arr.reshape(n, ns)).T


def _integer(value: Any, name: str, lo: int) -> int:
    """``value`` as a Python int >= lo (NumPy integers accepted, booleans refused)."""
    if isinstance(value, bool) or not isinstance(value, numbers.Integral) or value < lo:
        raise ParameterError(f"{name} must be an integer >= {lo}, got {value!r}")
    return int(value)


def _finite_real(value: Any, name: str, lo: float) -> float:
    """``value`` as a Python float >= lo (NumPy scalars accepted; bool, complex refused)."""
    if (isinstance(value, bool) or not isinstance(value, numbers.Real)
            or not np.isfinite(value) or value < lo):
        raise ParameterError(f"{name} must be a finite number >= {lo:g}, got {value!r}")
    return float(value)


def cell_order(positions: np.ndarray, cell: float) -> np.ndarray:
    """A permutation that sorts particles by cell of edge ``cell`` (last axis slowest).

    The compiled core walks neighbour rows in particle order; in cell order a row's
    partners sit close in memory. Packs come out of RSA in random order within a layer,
    which costs about twice the time per step at 1e5 particles.
    """
    keys = np.floor((positions - positions.min(axis=0)) / cell).astype(np.int64)
    return np.lexsort(keys.T)      # lexsort: the last key (the vertical) is the primary
