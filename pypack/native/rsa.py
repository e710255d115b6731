"""Random sequential addition in the compiled core (docs/model.md §1): the RNG state, the
container and the obstacles as the core takes them, one layer or a list of radii."""

from __future__ import annotations

import numpy as np

from .. import _core
from ..errors import RSASaturationError
from ..scene.container import Scene
from ..scene.sizes import law_arguments, particle_volume
from .convert import _as_columns
from .status import Status, raise_for_status

#: MRG32k3a moduli: the six RNG state words live in [0, m1) x3 and [0, m2) x3.
_M1, _M2 = 4294967087, 4294944443


def rng_state(seed: int | np.random.SeedSequence) -> np.ndarray:
    """The core's six MRG32k3a state words from a seed or a spawned SeedSequence."""
    ss = seed if isinstance(seed, np.random.SeedSequence) else np.random.SeedSequence(seed)
    words = ss.generate_state(6, dtype=np.uint32).astype(np.int64)
    words[:3] %= _M1
    words[3:] %= _M2
    if not words[:3].any():
        words[0] = 1
    if not words[3:].any():
        words[3] = 1
    return words.astype(np.float64)


def container(scene: Scene) -> tuple[np.ndarray, np.ndarray, float]:
    """The container as the core takes it: (box (3,), period (3,), cylinder radius).

    A box gives its lateral extents, and as periods too when ``domain.periodic``; a
    cylinder gives its radius (box and periods zero).
    """
    d = scene.domain
    box, period = np.zeros(3), np.zeros(3)
    if d.cylinder:
        return box, period, float(d.radius)
    box[: d.dimension - 1] = d.lateral
    if d.periodic:
        period[: d.dimension - 1] = d.lateral
    return box, period, 0.0


def _obstacles(positions: np.ndarray, radii: np.ndarray, scene: Scene,
               z_lo: float) -> tuple[np.ndarray, np.ndarray]:
    """The particles already placed, as the core's RSA takes them: (dim, M) and (M,)."""
    dim = scene.domain.dimension
    r_old = np.ascontiguousarray(radii, dtype=np.float64).reshape(-1)
    x_old = np.asarray(positions, dtype=np.float64).reshape(-1, dim)
    if r_old.size == 0:
        # f2py rejects zero-length arrays here; one far-below particle is never an obstacle
        # (the core only considers particles reaching above z_lo).
        r_old = np.array([scene.particles.r_min])
        x_old = np.zeros((1, dim))
        if not scene.domain.cylinder:
            x_old[0, :-1] = 0.5 * scene.particles.r_min
        x_old[0, -1] = z_lo - 1.0e6
    return _as_columns(x_old, r_old.size, dim, "positions"), r_old


def layer_target(scene: Scene, z_lo: float, z_hi: float) -> float:
    """Particle volume (disc area in 2D) a layer in [z_lo, z_hi] is filled to, m^3 (m^2):
    ``layers.density`` times the slab's volume."""
    return scene.layers.density * scene.domain.floor_area * (z_hi - z_lo)


def rsa_place(positions: np.ndarray, radii: np.ndarray, scene: Scene, z_lo: float,
              z_hi: float, new_radii: np.ndarray, state: np.ndarray
              ) -> tuple[np.ndarray, np.ndarray, int]:
    """Place ``new_radii`` in their order by RSA in the slab [z_lo, z_hi] (docs/model.md §1).

    Each radius gets ``layers.max_tries`` tries; those that find no place are reported
    and not placed. ``state`` (see :func:`rng_state`) is advanced in place.

    Returns
    -------
    (positions (K, dim) of the placed ones, m; placed (M,) bool; tries)
    """
    x_old, r_old = _obstacles(positions, radii, scene, z_lo)
    box, period, cylinder_radius = container(scene)
    new = np.ascontiguousarray(new_radii, dtype=np.float64)
    x_new, placed, n_new, tries, status = _core.rsa_place(
        x_old=x_old, r_old=r_old, box=box, period=period, cylinder_radius=cylinder_radius,
        z_lo=z_lo, z_hi=z_hi, radii=new, state=state, max_tries=scene.layers.max_tries)
    raise_for_status(int(status), scene, 0.0, 0, 0.0)
    ok = placed.astype(bool)
    return np.ascontiguousarray(x_new[:, ok].T), ok, int(tries)


def saturation_message(scene: Scene, z_lo: float, z_hi: float, placed: int) -> str:
    """Why a layer could not be filled, and what to change."""
    sat = "0.547 (2D discs)" if scene.domain.dimension == 2 else "0.38 (3D spheres)"
    return (f"layers.density = {scene.layers.density:g} is not reachable by random sequential "
            f"addition: {scene.layers.max_tries} consecutive tries found no free place after "
            f"{placed} particles; RSA saturates near {sat} in bulk, lower in a slab only "
            f"{(z_hi - z_lo) / (2 * scene.particles.r_max):.1f} largest diameters thick "
            "(layers.thickness) and near walls; use a lower layers.density or a thicker layer")


def rsa_layer(positions: np.ndarray, radii: np.ndarray, scene: Scene, z_lo: float,
              z_hi: float, state: np.ndarray) -> tuple[np.ndarray, np.ndarray, int]:
    """Random sequential addition of one layer in the slab [z_lo, z_hi] (docs/model.md §1).

    Particles are added until their volume (disc area in 2D) reaches
    ``layers.density`` times the slab's; old ``positions``/``radii`` are obstacles.
    ``state`` (6 RNG words, see :func:`rng_state`) is advanced in place.

    Returns
    -------
    (positions (M, dim) m, radii (M,) m, tries)
    """
    dim = scene.domain.dimension
    x_old, r_old = _obstacles(positions, radii, scene, z_lo)
    target = layer_target(scene, z_lo, z_hi)
    p = scene.particles
    capacity = int(target / float(particle_volume(p.r_min, dim))) + 16
    box, period, cylinder_radius = container(scene)
    law, radius, mean, std, lo, hi = law_arguments(p)
    start = state.copy()
    while True:
        x_new, r_new, n_new, tries, status = _core.rsa_layer(
            x_old=x_old, r_old=r_old, box=box, period=period, cylinder_radius=cylinder_radius,
            z_lo=z_lo, z_hi=z_hi, target=target, law=law,
            radius=radius, mean=mean, std=std, r_lo=lo, r_hi=hi,
            keep_radius=int(scene.layers.keep_radius), state=state,
            max_tries=scene.layers.max_tries, capacity=capacity)
        if status != Status.CAPACITY:
            break
        state[:] = start                 # the same draws again, with room for them all
        capacity *= 2
    if status == Status.RSA_SATURATED:
        raise RSASaturationError(saturation_message(scene, z_lo, z_hi, int(n_new)))
    raise_for_status(int(status), scene, 0.0, 0, 0.0)
    return np.ascontiguousarray(x_new[:, :n_new].T), r_new[:n_new].copy(), int(tries)
