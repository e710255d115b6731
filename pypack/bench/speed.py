"""This build's speed, measured on a small settled bed and stored for the cost estimate.

The command line asks for it before a run whose work could take long
(:func:`needs_speed`); the library takes the number (``speed=`` of
:func:`pypack.packing.estimate.estimate` and :func:`pypack.generate`) or reads the stored
one (:mod:`pypack.packing.speed_cache`), and never measures.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

import numpy as np

from ..native.settle import simulate
from ..packing.estimate import CONFIRM_SECONDS, FLOOR_SPEED, Estimate
from ..packing.speed_cache import cached_speed, store_speed
from ..scene.physics import time_step
from .beds import bed_scene, lattice_gas, settle_bed

#: Steps timed on the speed bed, per dimension (after one untimed warm-up run).
SPEED_STEPS = {2: 2000, 3: 800}


def measure_speed(dimension: int, threads: int = 1) -> float:
    """Particle-steps per second of :func:`pypack.simulate` on a small settled bed of the
    paper's data (example 5.3 in 3D: about 500 spheres on a 0.25 m floor; example 5.1 in
    2D: about 660 discs on 0.5 m), rotations, friction and drag on; the best of three
    timed runs. Takes about 1-2 s (building the bed included).

    Parameters
    ----------
    dimension : int
        2 or 3.
    threads : int
        OpenMP threads of the timed runs.

    Returns
    -------
    float
    """
    lateral = 0.25 if dimension == 3 else 0.5
    scene = bed_scene(dimension, lateral)
    radius = scene.particles.radius
    n = 500 if dimension == 3 else 660
    start = lattice_gas(scene.domain.lateral, n, radius, np.random.default_rng(2016))
    radii = np.full(n, radius)
    x, v, w = settle_bed(start, radii, scene, fall_time=0.3, rest_time=0.1, threads=1)
    duration = SPEED_STEPS[dimension] * time_step(scene)
    best = 0.0
    for k in range(4):
        t0 = time.perf_counter()
        out = simulate(x, v, radii, scene, duration, spins=w, threads=threads)
        wall = time.perf_counter() - t0
        if k > 0:                           # the first run is a warm-up
            best = max(best, out.info["particle_steps"] / max(wall, 1e-9))
    return best


def measured_speed(dimension: int, threads: int = 1) -> float:
    """This build's speed, particle-steps per second: the stored value, or a new
    measurement (:func:`measure_speed`), stored."""
    cached = cached_speed(dimension, threads)
    if cached is not None:
        return cached
    speed = measure_speed(dimension, threads)
    store_speed(dimension, threads, speed)
    return speed


def needs_speed(estimates: list[Estimate]) -> bool:
    """Whether the time of these packs matters enough to measure the speed: their work
    is above CONFIRM_SECONDS x FLOOR_SPEED particle-steps (below, the run is within an
    hour however slow the machine) and not every estimate has a measured speed."""
    work = sum(e.particle_steps for e in estimates)
    return work > CONFIRM_SECONDS * FLOOR_SPEED and not all(e.speed_measured for e in estimates)


def confirm_study_cost(scenes: dict[Any, Any], todo: list[Any], *, threads: int,
                       workers: int, yes: bool, say: Callable[[str], None]) -> None:
    """Print (through ``say``) the cost of a study's packs that will run (on resume only
    those) and refuse or ask as :func:`pypack.packing.estimate.check_cost` does; the
    command line's check before ``pypack study``."""
    from ..packing.estimate import check_cost, describe_cost, estimate

    counts: dict[Any, int] = {}
    for task in todo:
        counts[task.cell_index] = counts.get(task.cell_index, 0) + 1

    def per_pack(speeds: dict[int, float] | None) -> list[Any]:
        ests = {i: estimate(scenes[i], threads, speed=speeds and
                            speeds[scenes[i].domain.dimension]) for i in counts}
        return [ests[i] for i, n in counts.items() for _ in range(n)]

    # The speed is measured (once per dimension and build, then stored) when the whole
    # study's work could take long, even where each pack alone is small.
    ests = per_pack(None)
    if needs_speed(ests):
        ests = per_pack({d: measured_speed(d, threads) for d in
                         {scenes[i].domain.dimension for i in counts}})
    line = describe_cost(ests, workers=workers)
    say(line if line.startswith("estimate") else f"estimate: {line}")
    check_cost(ests, workers=workers, yes=yes)
