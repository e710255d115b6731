"""pypack's contact law (docs/model.md §2) in the parameters other DEM codes take.

Normal damping. pypack damps a contact with d* = 2 xi sqrt(2 sqrt(r*) E* m*) delta^(1/4)
(Wellmann–Wriggers, eq. 10). LAMMPS (``damping coeff_restitution`` with
``hertz/material``), LIGGGHTS (``model hertz``) and Yade (``MindlinPhys`` with ``en``)
damp a Hertz contact with 2 sqrt(5/6) q sqrt(2 E* m* sqrt(r*)) delta^(1/4), where
q = -ln e / sqrt(pi^2 + ln^2 e) and e is the restitution coefficient they take. The
two are the same force when xi = sqrt(5/6) q, so

    e = exp(-pi q / sqrt(1 - q^2)),   q = xi / sqrt(5/6),

which needs xi < sqrt(5/6) = 0.9129 (e -> 0 there). This e is the restitution
coefficient of the law without the clamp F_n >= 0; with the clamp (pypack, LAMMPS's
``limit_damping``, LIGGGHTS's ``limitForce on``) a collision restitutes somewhat more
(docs/clients.md gives both).
"""

from __future__ import annotations

import math

from ..errors import ParameterError
from ..scene.physics import effective_modulus

#: Largest damping ratio xi with a restitution coefficient e > 0: sqrt(5/6).
MAX_DAMPING = math.sqrt(5.0 / 6.0)


def restitution_coefficient(xi: float) -> float:
    """The restitution coefficient e that LAMMPS, LIGGGHTS and Yade take for pypack's
    damping ratio xi (``material.damping``): the same normal damping force.

    Raises
    ------
    ParameterError
        If xi is not in [0, sqrt(5/6)) (no e > 0 gives that damping).
    """
    if not 0.0 <= xi < MAX_DAMPING:
        raise ParameterError(f"material.damping = {xi!r} has no restitution coefficient in "
                             f"the Hertz law of LAMMPS, LIGGGHTS and Yade: it must be in "
                             f"[0, {MAX_DAMPING:.4f}) (sqrt(5/6)) for an export")
    q = xi / MAX_DAMPING
    return math.exp(-math.pi * q / math.sqrt(1.0 - q * q))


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


def lammps_wall_young(e_star: float, poisson: float) -> float:
    """The E a LAMMPS ``fix wall/gran granular hertz/material E e nu`` takes so that its
    contact modulus, E / (2 (1 - nu^2)) (``mix_stiffnessE_wall``), is ``e_star``."""
    return 2.0 * (1.0 - poisson * poisson) * e_star
