"""Closed-form contact quantities of SPEC sections 2-3, used for time steps and messages."""

from __future__ import annotations

import math

import numpy as np

from .errors import ParameterError
from .scene import Scene

#: Safety factor of the paper: dt <= t_c / 5 (SPEC section 3).
STEPS_PER_COLLISION = 5.0


def masses(radii: np.ndarray, density: float) -> np.ndarray:
    """Sphere masses m = rho (4/3) pi r^3, kg (also in 2D: SPEC section 2)."""
    return density * (4.0 / 3.0) * math.pi * np.asarray(radii, dtype=np.float64) ** 3


def effective_modulus(e_i: float, nu_i: float, e_j: float, nu_j: float) -> float:
    """E* = E_i E_j / (E_j (1 - nu_i^2) + E_i (1 - nu_j^2)), Pa."""
    return e_i * e_j / (e_j * (1.0 - nu_i**2) + e_i * (1.0 - nu_j**2))


def collision_time(mstar: float, rstar: float, estar: float, vrel: float) -> float:
    """Hertz collision time, SPEC eq. 23: 2.87 [(m*)^2 / (r* E*^2 v_rel)]^(1/5), s."""
    return 2.87 * (mstar**2 / (rstar * estar**2 * vrel)) ** 0.2


def impact_speed(scene: Scene) -> float:
    """Impact speed estimated from the fall through one layer, sqrt(2 g h0), m/s."""
    return math.sqrt(2.0 * scene.forces.gravity * scene.layers.thickness)


def scene_collision_time(scene: Scene, vrel: float | None = None) -> float:
    """Shortest Hertz collision time of the scene (smallest particles, pair or wall), s."""
    m = scene.material
    v = impact_speed(scene) if vrel is None else vrel
    if v <= 0.0:
        raise ParameterError(
            'dynamics.dt = "auto" needs an impact speed: forces.gravity and layers.thickness '
            "must be > 0")
    r = scene.particles.r_min
    mass = float(masses(np.array([r]), scene.particles.density)[0])
    e_pair = effective_modulus(m.young, m.poisson, m.young, m.poisson)
    e_wall = effective_modulus(m.young, m.poisson, m.wall_young or m.young,
                               m.poisson if m.wall_poisson is None else m.wall_poisson)
    pair = collision_time(mass / 2.0, r / 2.0, e_pair, v)
    wall = collision_time(mass, r, e_wall, v)
    return min(pair, wall)


def hertz_step(scene: Scene, vrel: float | None = None) -> float:
    """The Hertz step t_c / 5 of SPEC eq. 23, s."""
    return scene_collision_time(scene, vrel) / STEPS_PER_COLLISION


def time_step(scene: Scene) -> float:
    """The scene's dt, s: the given number, or the Hertz step for ``dt = "auto"``."""
    dt = scene.dynamics.dt
    return hertz_step(scene) if dt == "auto" else float(dt)
