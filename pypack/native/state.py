"""The result of one settling stage, :func:`pypack.simulate`, and the contact histories
that a stage takes and gives back."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..errors import ParameterError


@dataclass(frozen=True)
class ContactHistory:
    """The histories of a bed's contacts under a history law (``material.tangential =
    "mindlin"`` or ``material.rolling = "sds"``, docs/model.md §2).

    Attributes
    ----------
    pairs : (M, 2) int64
        ``(i, j)``: particle ``i`` (a row of the bed's arrays) and its partner, a particle
        ``j >= 0`` or a wall ``j = -kind``: 1 the floor, 2 and 3 the low and high plane of
        the first lateral axis (x), 4 and 5 those of y (3D), 2 the cylinder.
    values : (M, 2 dim) float64, m
        The tangential spring's displacement of ``i``'s contact point relative to the
        partner's (``dim`` components; negated for the pair ``(j, i)``), then the rolling
        displacement (``dim`` components, zero without rolling resistance).
    """

    pairs: np.ndarray
    values: np.ndarray

    @classmethod
    def empty(cls, dim: int) -> ContactHistory:
        """No contact holds a history."""
        return cls(np.zeros((0, 2), dtype=np.int64), np.zeros((0, 2 * dim)))

    @classmethod
    def checked(cls, pairs: Any, values: Any, n: int, dim: int) -> ContactHistory:
        """A history of a bed of ``n`` particles in ``dim`` dimensions, its arrays checked.

        Raises
        ------
        ParameterError
            If the shapes or the indices are out of range.
        """
        p = np.asarray(pairs)
        q = np.asarray(values, dtype=np.float64)
        if p.ndim != 2 or p.shape[1] != 2 or not np.issubdtype(p.dtype, np.integer) \
                and p.size:
            raise ParameterError(f"history.pairs must be an (M, 2) integer array, got "
                                 f"{p.dtype} {p.shape}")
        if q.shape != (p.shape[0], 2 * dim):
            raise ParameterError(f"history.values must have shape ({p.shape[0]}, {2 * dim}),"
                                 f" got {q.shape}")
        p = p.astype(np.int64, copy=False)
        if p.size:
            i, j = p[:, 0], p[:, 1]
            kinds = 2 * dim - 1
            bad = (i < 0) | (i >= n) | (j >= n) | (j == i) | (j < -kinds)
            if bad.any():
                k = int(np.flatnonzero(bad)[0])
                raise ParameterError(
                    f"history.pairs[{k}] = {tuple(int(a) for a in p[k])}: i must be in "
                    f"[0, {n - 1}] and j a particle in [0, {n - 1}] other than i, or a wall "
                    f"in [-{kinds}, -1]")
            if not np.isfinite(q).all():
                raise ParameterError("history.values must be finite")
        return cls(p, q)

    def __len__(self) -> int:
        return int(self.pairs.shape[0])

    def select(self, mask: np.ndarray) -> ContactHistory:
        """The entries where ``mask`` is true."""
        return ContactHistory(self.pairs[mask], self.values[mask])

    def renumbered(self, new_index: np.ndarray) -> ContactHistory:
        """The same contacts with particle ``k`` renamed ``new_index[k]`` (walls stay)."""
        p = self.pairs.copy()
        p[:, 0] = new_index[p[:, 0]]
        particle = p[:, 1] >= 0
        p[particle, 1] = new_index[p[particle, 1]]
        return ContactHistory(p, self.values)

    @staticmethod
    def concatenate(parts: list[ContactHistory], dim: int) -> ContactHistory:
        """The entries of all ``parts``, in order."""
        if not parts:
            return ContactHistory.empty(dim)
        return ContactHistory(np.concatenate([h.pairs for h in parts]),
                              np.concatenate([h.values for h in parts]))


@dataclass
class State:
    """State after a settling stage.

    Attributes
    ----------
    positions : (N, dim) float64, m
    velocities : (N, dim) float64, m/s
    spins : (N,) float64 in 2D, (N, 3) in 3D, rad/s; None with rotations off
    info : dict
        ``steps`` done, ``wall_time_s``, ``max_overlap`` (largest delta / min(r_i, r_j)),
        ``kinetic_energy`` (J) at ``kinetic_energy_steps``, ``rebuilds`` of the
        neighbour list, ``particle_steps``, ``dt`` (s), ``threads``.
    history : ContactHistory or None
        The contacts' histories at the end, under a history law (else None).
    """

    positions: np.ndarray
    velocities: np.ndarray
    spins: np.ndarray | None
    info: dict[str, Any] = field(default_factory=dict)
    history: ContactHistory | None = None
