"""pypack's contact law (docs/model.md §2) in the parameters other DEM codes take: the
restitution coefficient of the damping ratio and back, and the wall moduli. The mapping
and why it holds: :mod:`pypack.peer.law`, which the LAMMPS engine shares."""

from __future__ import annotations

import math

from ..errors import ParameterError
from ..peer.law import MAX_DAMPING, lammps_wall_young, restitution_coefficient
from ..scene.physics import effective_modulus

__all__ = ["MAX_DAMPING", "damping_ratio", "lammps_wall_young", "restitution_coefficient",
           "wall_modulus"]


def damping_ratio(e: float) -> float:
    """The inverse of :func:`restitution_coefficient`: xi of a restitution coefficient
    e in (0, 1]."""
    if not 0.0 < e <= 1.0:
        raise ParameterError(f"the restitution coefficient must be in (0, 1], got {e!r}")
    ln = math.log(e)
    return MAX_DAMPING * -ln / math.sqrt(math.pi**2 + ln * ln)


def wall_modulus(young: float, poisson: float, wall_young: float | None,
                 wall_poisson: float | None) -> float:
    """E* between a particle and a wall (eq. 8), Pa: the wall values default to the
    particles' own."""
    return effective_modulus(young, poisson, young if wall_young is None else wall_young,
                             poisson if wall_poisson is None else wall_poisson)
