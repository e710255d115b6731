"""Settled dense beds of the paper's scenes, built in memory without RSA.

A bed is a starting state for timing the core or for tests that need many lasting
contacts; it is not a pack of the paper's Algorithm 1 (``docs/model.md`` §1). A jittered
lattice of particles about half a diameter apart (:func:`lattice_gas`) falls under ten
times the scene's gravity with strong contact damping, then comes to rest under the
scene's gravity with extra drag (:func:`settle_bed`). :func:`build_bed` does both for the
scene of example 5.3 (3D, spheres r = 0.02 m) or 5.1 (2D, discs r = 0.01 m) of the paper,
read by :func:`pypack.scene.paper.example_scene`: on the examples' 1 m floor, 8 000 spheres
(about 0.45 m deep, 4.6 to 5.2 contacts per sphere, a few surface spheres still rolling)
or 1 320 discs. The same seed, thread count and build give the same bed.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import psutil

from ..native.settle import simulate
from ..scene.container import Scene
from ..scene.paper import example_scene
from ..scene.physics import scene_collision_time, time_step

__all__ = ["AREAL_COUNT_3D", "LATTICE_SPACING", "LINEAR_COUNT_2D", "Bed", "available_cores",
           "bed_scene", "build_bed", "idle_cores", "lattice_gas", "settle_bed"]

#: Particles per m^2 of floor of the 3D bed (8 000 spheres on 1 m x 1 m).
AREAL_COUNT_3D = 8000.0
#: Particles per m of floor of the 2D bed (1 320 discs on L = 1 m).
LINEAR_COUNT_2D = 1320.0
#: Lattice spacing of the initial gas, in radii (half a diameter of gap).
LATTICE_SPACING = 2.5


@dataclass(frozen=True)
class Bed:
    """A settled bed, ready to be timed.

    Attributes
    ----------
    label : str
        Short description, e.g. ``"3D 8000 spheres"``.
    scene : Scene
        The scene of the bed (the paper's data, lateral size of the bed).
    positions : (N, dim) float64, m
    velocities : (N, dim) float64, m/s
    spins : (N,) float64 in 2D, (N, 3) in 3D, rad/s
    radii : (N,) float64, m
    """

    label: str
    scene: Scene
    positions: np.ndarray
    velocities: np.ndarray
    spins: np.ndarray
    radii: np.ndarray

    @property
    def n(self) -> int:
        """Number of particles."""
        return int(self.radii.size)

    @property
    def dim(self) -> int:
        """Space dimension, 2 or 3."""
        return int(self.positions.shape[1])


def available_cores() -> int:
    """Cores this process may run on (its CPU affinity where the system has one)."""
    try:
        return len(psutil.Process().cpu_affinity())
    except (AttributeError, NotImplementedError, psutil.Error):   # e.g. macOS
        return psutil.cpu_count() or 1


def idle_cores(window: float = 0.2) -> int:
    """Cores idle right now (at least 1): the machine's idle CPU share over ``window`` s.

    The set-up runs use these: an OpenMP team larger than the idle cores waits at every
    step's barrier for a descheduled thread and runs several times slower than one thread.

    Parameters
    ----------
    window : float, s
        How long to watch the CPUs.

    Returns
    -------
    int
        Between 1 and :func:`available_cores`.
    """
    cores = available_cores()
    busy = psutil.cpu_percent(interval=window) / 100.0
    return max(1, min(cores, round((1.0 - busy) * (psutil.cpu_count() or cores))))


def bed_scene(dim: int, lateral: float | None = None) -> Scene:
    """The paper's scene of a bed: example 5.3 in 3D, 5.1 in 2D.

    Parameters
    ----------
    dim : int
        2 or 3.
    lateral : float, m, optional
        Side of the (square, in 3D) floor; the example's 1 m by default.

    Returns
    -------
    Scene
        :func:`pypack.scene.paper.example_scene` of the example, with the floor resized.
    """
    if dim not in (2, 3):
        raise ValueError(f"dim must be 2 or 3, got {dim!r}")
    scene = example_scene("5.3" if dim == 3 else "5.1")
    if lateral is None:
        return scene
    changes: dict[str, Any] = {"domain.length": float(lateral)}
    if dim == 3:
        changes["domain.width"] = float(lateral)
    return scene.replace(**changes)


def lattice_gas(lateral: Sequence[float], n: int, radius: float,
                rng: np.random.Generator, spacing: float = LATTICE_SPACING) -> np.ndarray:
    """n non-overlapping centres on a jittered lattice, filled from the floor up.

    Parameters
    ----------
    lateral : (dim - 1,) sequence of float, m
        Floor extents (L,) in 2D, (L, B) in 3D; walls at 0 and at each extent.
    n : int
        Number of particles.
    radius : float, m
    rng : numpy.random.Generator
        Draws the jitter and which sites of the top layer are filled.
    spacing : float
        Lattice spacing in radii (> 2); the lateral spacing is stretched to fit the walls.

    Returns
    -------
    (n, dim) float64, m
        Every particle lies inside the walls, above the floor, and touches no other.
    """
    lat = np.asarray(lateral, dtype=np.float64)
    dim = lat.size + 1
    counts = np.maximum(1, np.floor((lat - 2.0 * radius) / (spacing * radius)).astype(int) + 1)
    steps = np.where(counts > 1, (lat - 2.0 * radius) / np.maximum(counts - 1, 1), np.inf)
    gap = min(float(steps.min()), spacing * radius) - 2.0 * radius
    jitter = 0.49 * gap              # |x_i - x_j| >= spacing - 2 jitter > 2 r
    per_layer = int(np.prod(counts))
    layers = -(-n // per_layer)
    axes = [radius + np.arange(c) * (s if np.isfinite(s) else 0.0)
            for c, s in zip(counts, steps, strict=True)]
    axes.append(radius + jitter + np.arange(layers) * spacing * radius)
    grid = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, dim)
    grid = grid[np.argsort(grid[:, -1], kind="stable")]
    full = (layers - 1) * per_layer
    top = full + rng.choice(per_layer, size=n - full, replace=False)
    pos = np.concatenate([grid[:full], grid[np.sort(top)]])
    pos += rng.uniform(-jitter, jitter, size=pos.shape)
    pos[:, :-1] = np.clip(pos[:, :-1], radius, lat - radius)
    pos[:, -1] = np.maximum(pos[:, -1], radius)
    return pos


def _zero_spins(n: int, dim: int) -> np.ndarray:
    return np.zeros(n) if dim == 2 else np.zeros((n, 3))


def settle_bed(positions: np.ndarray, radii: np.ndarray, scene: Scene, *,
               fall_time: float = 0.4, rest_time: float = 0.4, dt_factor: float = 2.0,
               threads: int | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Let particles fall into a dense bed and come to rest (not the paper's Algorithm 1).

    Two stages of :func:`pypack.simulate`, both with rotations on and damping ratio
    max(xi, 0.5): ``fall_time`` under ten times the scene's gravity, then ``rest_time``
    under the scene's gravity with ten times its drag (at least 0.05 N s/m), in which
    the surface spheres roll into pockets and stop. The set-up step is up to
    ``dt_factor`` times the scene's, but at most a quarter of the Hertz collision time
    (eq. 23 of the paper, ``docs/model.md`` §3) at the free-fall speed from the top of
    the start, and never below the scene's own step: about 2e-4 s for the 3D bed of
    example 5.3, 1e-4 s (the scene's) for the 2D bed of example 5.1.

    Parameters
    ----------
    positions : (N, dim) float64, m
        Non-overlapping start (e.g. :func:`lattice_gas`), at rest.
    radii : (N,) float64, m
    scene : Scene
        Material, forces and domain of the bed.
    fall_time, rest_time : float, s
    dt_factor : float
        Set-up time step in units of the scene's.
    threads : int, optional
        OpenMP threads of the set-up runs (:func:`idle_cores` by default).

    Returns
    -------
    positions, velocities, spins
        (N, dim), (N, dim) and (N,) in 2D or (N, 3) in 3D, the state at the end.
    """
    threads = idle_cores() if threads is None else threads
    dim = positions.shape[1]
    g_fall = 10.0 * scene.forces.gravity
    v_fall = math.sqrt(2.0 * g_fall * float(np.max(positions[:, -1])))
    dt = time_step(scene)
    dt = max(dt, min(dt_factor * dt, 0.25 * scene_collision_time(scene, v_fall)))
    fall = scene.replace(**{"material.damping": max(scene.material.damping, 0.5),
                            "dynamics.rotations": True, "dynamics.dt": dt,
                            "forces.gravity": g_fall})
    rest = fall.replace(**{"forces.gravity": scene.forces.gravity,
                           "forces.drag": max(10.0 * scene.forces.drag, 0.05)})
    x = positions
    v = np.zeros_like(x)
    w = _zero_spins(len(x), dim)
    for stage, duration in ((fall, fall_time), (rest, rest_time)):
        state = simulate(x, v, radii, stage, duration, spins=w, threads=threads)
        x, v, w = state.positions, state.velocities, state.spins
    return x, v, w


def build_bed(dim: int = 3, lateral: float = 1.0, n: int | None = None, seed: int = 2016,
              threads: int | None = None) -> Bed:
    """A settled dense bed of the paper's example 5.3 (3D) or 5.1 (2D).

    Parameters
    ----------
    dim : int
        3 (spheres r = 0.02 m) or 2 (discs r = 0.01 m).
    lateral : float, m
        Side of the floor (1 m in the examples).
    n : int, optional
        Particles; by default the examples' areal density, :data:`AREAL_COUNT_3D` per m^2
        in 3D (about 0.45 m deep) and :data:`LINEAR_COUNT_2D` per m in 2D (about 0.48 m
        deep).
    seed : int
        Seed of the lattice jitter: the same seed gives the same bed on the same build
        and thread count.
    threads : int, optional
        OpenMP threads of the set-up (:func:`idle_cores` by default).

    Returns
    -------
    Bed
    """
    scene = bed_scene(dim, lateral)
    radius = scene.particles.radius
    if n is None:
        n = round(AREAL_COUNT_3D * lateral**2 if dim == 3 else LINEAR_COUNT_2D * lateral)
    rng = np.random.default_rng(seed)
    start = lattice_gas(scene.domain.lateral, n, radius, rng)
    radii = np.full(n, radius)
    x, v, w = settle_bed(start, radii, scene, threads=threads)
    kind = "spheres" if dim == 3 else "discs"
    return Bed(f"{dim}D {n} {kind}", scene, x, v, w, radii)
