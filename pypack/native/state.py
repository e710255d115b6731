"""The result of one settling stage, :func:`pypack.simulate`."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np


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
    """

    positions: np.ndarray
    velocities: np.ndarray
    spins: np.ndarray | None
    info: dict[str, Any] = field(default_factory=dict)
