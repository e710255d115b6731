"""What a run will cost, from the scene alone, and the guard that refuses or asks first.

:func:`estimate` predicts, before any particle is placed, how many particles and layers
a scene's pack will have, how many particle-steps its settling stages take, the peak
memory and the wall time on this build; :func:`check_cost` refuses a run that cannot fit
(memory, the compiled core's 32-bit counters) and asks for confirmation above an hour.
:func:`pypack.generate` calls both first, unless its caller has (the command line does).
The speed is a number the caller brings, measured by :mod:`pypack.bench.speed` (the
library runs no benchmark); without one, the stored measurement, else a nominal speed:
the time is then a best guess with its range over the machines pypack runs on
(NOMINAL_SPEED, SPEED_SPREAD), and the guard judges it by the range's slow end.

The counts are upper estimates. The bed is taken to reach the densest packing of the
paper's reference bounds (docs/model.md §5: 0.9069 for discs in 2D, 0.7405 for spheres in
3D, rounded to 0.91 and 0.74) over the bulk volume L H_d (L B H_d in 3D); the paper's
packs reach 0.82-0.87 (2D) and 0.54-0.57 (3D). Each layer holds the particles whose mean
volume fills the fraction phi0 of its slab (docs/model.md §1), the layer count is what
reaches the bound, and the particle-steps are the sum over the layers of (particles a stage
integrates) x (steps per stage): every particle so far, or with an active zone those of
the layers within its depth. Stages that end early are not foreseen.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import psutil

from ..errors import ConfirmationRequired, ParameterError
from ..native.convert import _integer
from ..scene.container import Scene
from ..scene.physics import time_step
from ..scene.sections import Particles
from .speed_cache import cached_speed

#: Packing density bound per dimension, the paper's reference bounds rounded up
#: (docs/model.md §5: 2D hexagonal 0.9069, 3D fcc/hcp 0.7405).
DENSITY_BOUND = {2: 0.91, 3: 0.74}

#: Peak memory of :func:`pypack.generate` per particle, bytes, one thread, rotations on.
#: Measured as the peak RSS (ru_maxrss) of a process minus its RSS after importing pypack
#: and one small pack, on the paper's examples with fast settings: 5.3 on its 1 m floor
#: (9 711 spheres, +4.1 MB) and on 2.5 m x 2.5 m (60 619 spheres, +28.8 MB), a slope of
#: 484 B per sphere (326 B of it numpy arrays, by tracemalloc, the rest the core's); 5.1
#: on L = 40 m (61 116 discs, +20.5 MB), 335 B per disc (276 B numpy). The values below
#: are these rounded up by about a fifth (deeper beds have a few more contacts; pages
#: the core allocates but never touches, e.g. most of its neighbour list, are not
#: counted). They hold the state (positions, velocities, spins, radii, layer index),
#: the copies on each side of the f2py boundary in cell order and back, the core's work
#: arrays (forces, moments, masses, inverse masses and radii, reference positions, cell
#: grid), its neighbour list and per-pair coefficients, the arrays that grow by one layer
#: at a time, and the contact count of the finished pack.
MEMORY_PER_PARTICLE = {2: 400, 3: 600}
#: Memory of a run beyond the per-particle part, bytes (the fit's intercept is near 0).
MEMORY_FIXED = 4 * 2**20
#: Memory of a worker process that has imported pypack, bytes (RSS after the import and
#: one small pack: 128 MB): added for every worker beyond the first.
PROCESS_MEMORY = 128 * 2**20

#: Entries per particle the core's neighbour list is allocated with (fortran/pypack_cells.f90).
LIST_ENTRIES_PER_PARTICLE = 8
#: Largest count of the compiled core's default (32-bit) integers.
INT32_MAX = 2**31 - 1

#: Runs estimated above this wall time (packs and workers counted) need confirmation, s.
CONFIRM_SECONDS = 3600.0
#: Speed assumed when none was measured, particle-steps per second per dimension, one
#: thread: on this project's 2-vCPU AMD EPYC host at 2.0 GHz, the bench bed of
#: pypack.bench.speed ran at 7.8 M/s (2D) and 5.8 M/s (3D), and whole packs at an
#: effective 9.2-11.6 M/s (2D: examples 5.1 and 5.2 fast on L = 4 m, small beds) and
#: 8.6-9.3 M/s (3D: example 5.3 fast on 0.4 m x 0.4 m, small beds), counting the
#: estimate's particle-steps (which lean high) over the wall time; rounded down to the
#: bench bed's, whose larger 3D beds are slower per particle.
NOMINAL_SPEED = {2: 8.0e6, 3: 5.0e6}
#: The range of speeds, as factors of NOMINAL_SPEED, of the machines pypack runs on: the
#: bench bed ran 2.6x (2D) and 1.8x (3D) faster on the project's earlier Intel Xeon host
#: at 2.6 GHz than on the current one (docs/performance.md), so a fast desktop core is
#: taken as 3x; a laptop core under load or an older CPU as 4x slower.
SPEED_SPREAD = (0.25, 3.0)
#: The slowest speed assumed without a measurement, particle-steps per second: work below
#: CONFIRM_SECONDS x this is within an hour on any machine of the spread, and is not
#: measured (pypack.bench.speed.needs_speed).
FLOOR_SPEED = min(NOMINAL_SPEED.values()) * SPEED_SPREAD[0]


@dataclass(frozen=True)
class Estimate:
    """What a pack of a scene will cost: an upper estimate, from the scene alone.

    Attributes
    ----------
    n_particles : int
        Particles at the packing density bound, a whole number of layers.
    n_layers : int
        Layers (settling stages) to reach the bound.
    particles_per_layer : float
        Particles of one layer: phi0 times the slab volume over the mean particle volume.
    steps_per_stage : int
        round(settle_time / dt), the steps of one settling stage (fewer with ke_stop).
    particle_steps : int
        Sum over the stages of (particles in the bed) x (steps per stage).
    memory_bytes : int
        Peak memory of the run, bytes.
    list_entries : int
        Neighbour-list entries the core allocates for the finished bed.
    time_s : float
        Wall time, s: particle_steps / speed.
    speed : float
        Particle-steps per second used for ``time_s``.
    speed_measured : bool
        Whether ``speed`` was measured on this build (else the nominal NOMINAL_SPEED).
    dimension : int
    threads : int
    density_bound : float
        The packing density the counts assume.
    dt : float
        The time step of the run, s (:func:`pypack.scene.physics.time_step`).
    time_range : (float, float)
        Wall time, s, on the fastest and the slowest machine of SPEED_SPREAD when the
        speed was not measured; ``(time_s, time_s)`` when it was.
    """

    n_particles: int
    n_layers: int
    particles_per_layer: float
    steps_per_stage: int
    particle_steps: int
    memory_bytes: int
    list_entries: int
    time_s: float
    speed: float
    speed_measured: bool
    dimension: int
    threads: int
    density_bound: float
    dt: float
    time_range: tuple[float, float] | None = None

    @property
    def time_high_s(self) -> float:
        """The slow end of the wall time, s: what the guard judges (``time_s`` when the
        speed was measured)."""
        return self.time_s if self.time_range is None else max(self.time_s,
                                                               self.time_range[1])

    def __str__(self) -> str:
        # Unmeasured, the time is a best guess: said with its range.
        when = (f"~{format_seconds(self.time_s)}" if self.speed_measured else
                f"~{format_seconds(self.time_s)} ({time_range_text(self.time_range)}, "
                "speed not measured)")
        return (f"estimate: ~{self.n_particles:,} particles, {self.n_layers} layers, "
                f"{self.steps_per_stage:,} steps per layer, "
                f"{format_count(self.particle_steps)} particle-steps, {when}, "
                f"peak ~{format_bytes(self.memory_bytes)}")


def format_count(n: float) -> str:
    """A large count in short scientific notation, e.g. 5.5e8 (plain below 10 000)."""
    if n < 1e4:
        return f"{n:.0f}"
    mantissa, exponent = f"{n:.1e}".split("e")
    return f"{mantissa}e{int(exponent)}"


def format_seconds(seconds: float) -> str:
    """A duration with its unit, e.g. "45 s", "12 min", "3.1 h", "40 days"."""
    if not math.isfinite(seconds):
        return "forever"
    if seconds < 120.0:
        return f"{seconds:.2g} s" if seconds < 10.0 else f"{seconds:.0f} s"
    if seconds < 7200.0:
        return f"{seconds / 60.0:.0f} min"
    if seconds < 172800.0:
        return f"{seconds / 3600.0:.1f} h"
    days = seconds / 86400.0
    return f"{days:.0f} days" if days < 1e5 else f"{days:.1e} days"


def time_range_text(span: tuple[float, float] | None) -> str:
    """A range of durations, e.g. "5 s - 2 min" (empty for None)."""
    if span is None:
        return ""
    return f"{format_seconds(span[0])} - {format_seconds(span[1])}"


def format_bytes(n: float) -> str:
    """A byte count with its unit (powers of 1024), e.g. "12 MB", "3.1 GB"."""
    for unit in ("B", "kB", "MB", "GB", "TB", "PB"):
        if n < 1024.0 or unit == "PB":
            return f"{n:.0f} {unit}" if n >= 10.0 or unit == "B" else f"{n:.1f} {unit}"
        n /= 1024.0
    raise AssertionError("unreachable")


def radius_moment(p: Particles, k: int) -> float:
    """E[r^k] of the size law by number, m^k: r^k for one radius, the raw moment of the
    truncated Gaussian (the standard recursion of truncated-normal moments), and for the
    other laws the moment of their number CDF (:class:`pypack.scene.sizes.SizeLaw`)."""
    if p.distribution == "congruent":
        return p.radius**k
    if p.distribution != "gaussian":
        return p.law.moment(k)
    mu, sd, lo, hi = p.mean, p.std, p.min, p.max
    if sd == 0.0 or lo == hi:
        return (lo if lo == hi else mu) ** k
    pdf = lambda t: math.exp(-0.5 * t * t) / math.sqrt(2.0 * math.pi)  # noqa: E731
    cdf = lambda t: 0.5 * (1.0 + math.erf(t / math.sqrt(2.0)))  # noqa: E731
    a, b = (lo - mu) / sd, (hi - mu) / sd
    z = cdf(b) - cdf(a)
    moments = [1.0]
    for j in range(1, k + 1):
        prev2 = moments[j - 2] if j >= 2 else 0.0
        moments.append((j - 1) * sd**2 * prev2 + mu * moments[j - 1]
                       - sd * (hi ** (j - 1) * pdf(b) - lo ** (j - 1) * pdf(a)) / z)
    return moments[k]


def mean_particle_volume(p: Particles, dimension: int) -> float:
    """Mean disc area pi E[r^2] (2D, m^2) or sphere volume (4/3) pi E[r^3] (3D, m^3)."""
    if dimension == 2:
        return math.pi * radius_moment(p, 2)
    return 4.0 / 3.0 * math.pi * radius_moment(p, 3)


def list_entries_per_particle(scene: Scene, phi: float, *, nearfield: bool = True) -> float:
    """Neighbour-list pairs per particle in a bed of density phi: half the centres within
    the list's reach R = max(2 r, cut-off) + skin (docs/model.md §3), phi (R / r)^dim,
    taken at the mean radius r (without the near-field cut-off if ``nearfield`` is
    false)."""
    p, nf = scene.particles, scene.forces.nearfield
    r = radius_moment(p, 1)
    cutoff = nf.cutoff if nearfield and nf.active else 0.0
    reach = max(2.0 * r, cutoff) + scene.dynamics.skin * p.r_max
    ratio = reach / r          # beyond 1e100 more pairs than any run holds (and a float)
    return 0.5 * phi * ratio ** scene.domain.dimension if ratio < 1e100 else math.inf


def _memory(scene: Scene, n: int, entries: int, threads: int) -> int:
    """Peak memory of a run of n particles, bytes (see MEMORY_PER_PARTICLE)."""
    dim = scene.domain.dimension
    total = MEMORY_FIXED + MEMORY_PER_PARTICLE[dim] * n
    # A near-field cut-off can make the list longer than the allocation the constant was
    # measured with; the core doubles it until it fits, and stores 16 B per pair.
    capacity = LIST_ENTRIES_PER_PARTICLE * n
    while capacity < entries:
        capacity *= 2
    contact_pairs = list_entries_per_particle(scene, DENSITY_BOUND[dim], nearfield=False) * n
    total += 4 * (capacity - LIST_ENTRIES_PER_PARTICLE * n) + 16 * max(0.0, entries - contact_pairs)
    if threads > 1:   # per-thread force and moment buffers of the parallel pair loop
        ns = 1 if dim == 2 else 3
        total += 8 * (dim + ns) * threads * n
    return int(total)


#: Counts are reported up to this: far beyond what check_cost lets run, and small enough
#: for a float to hold and divide (a count of a scene in range can be inf or 1e600).
COUNT_CAP = 2**100


def _count(x: float) -> int:
    """ceil(x), at most COUNT_CAP (also for inf and NaN)."""
    return math.ceil(x) if x < COUNT_CAP else COUNT_CAP


def _work(scene: Scene, dt: float) -> tuple[int, int, float, int, int]:
    """(particles, layers, particles per layer, steps per stage, particle-steps)."""
    d, lay = scene.domain, scene.layers
    dim = d.dimension
    area = d.floor_area
    volume = mean_particle_volume(scene.particles, dim)
    per_layer = lay.density * area * lay.thickness / volume
    n_layers = max(1, _count(DENSITY_BOUND[dim] * d.height / (lay.density * lay.thickness)
                             - 1e-9))
    n = min(COUNT_CAP, n_layers * _count(per_layer))
    steps = int(round(scene.dynamics.settle_time / dt))
    # sum over k = 1 ... n_layers of min(k, zone), in closed form
    zone = _zone_layers(scene)
    m = min(n_layers, zone)
    moving_layers = m * (m + 1) // 2 + (n_layers - m) * zone
    particle_steps = steps * _count(per_layer * moving_layers)
    # The last layer's longer stage (dynamics.final_settle_time), once, over the zone.
    extra = max(0.0, scene.dynamics.final_settle_time - scene.dynamics.settle_time)
    particle_steps += int(round(extra / dt)) * _count(per_layer * m)
    return n, n_layers, per_layer, steps, min(COUNT_CAP, particle_steps)


def _zone_layers(scene: Scene) -> int:
    """Layers a stage integrates: all of them, or with ``dynamics.active_depth`` the new one
    and those whose settled thickness (phi0 h0 / the density bound: the thinnest a layer
    can become) fits within the depth, plus one the depth cuts through."""
    depth = scene.dynamics.active_depth
    if isinstance(depth, str):
        return 2**62
    settled = (scene.layers.density * scene.layers.thickness
               / DENSITY_BOUND[scene.domain.dimension])
    return 2 + math.ceil(depth * 2.0 * scene.particles.r_max / settled)


def _positive(value: Any) -> bool:
    """A finite real number > 0 (NumPy's too; not a bool)."""
    return (isinstance(value, numbers.Real) and not isinstance(value, bool)
            and math.isfinite(value) and value > 0.0)


def estimate(scene: Scene, threads: int = 1, *, speed: float | None = None,
             dt: float | None = None) -> Estimate:
    """The cost of one pack of ``scene``, estimated from the scene alone (nothing is run).

    Parameters
    ----------
    scene : Scene
    threads : int
        OpenMP threads of the run.
    speed : float, optional
        This build's particle-steps per second with ``threads`` threads, as measured by
        :func:`pypack.bench.speed.measured_speed`. Default: the speed stored by an earlier
        measurement (:mod:`pypack.packing.speed_cache`), else NOMINAL_SPEED (the time is
        then a best guess, with ``time_range`` over SPEED_SPREAD).
    dt : float, optional
        The run's time step, when the caller has it; default
        :func:`pypack.scene.physics.time_step` of the scene.

    Returns
    -------
    Estimate
    """
    threads = _integer(threads, "threads", 1)
    if speed is not None and not _positive(speed):
        raise ParameterError(f"speed must be a finite number > 0 (particle-steps per "
                             f"second), got {speed!r}")
    if dt is not None and not _positive(dt):
        raise ParameterError(f"dt must be a finite number > 0 s, got {dt!r}")
    dim = scene.domain.dimension
    if dt is None:
        dt = time_step(scene)
    n, n_layers, per_layer, steps, particle_steps = _work(scene, dt)
    entries = _count(list_entries_per_particle(scene, DENSITY_BOUND[dim]) * n)
    if speed is None:
        speed = cached_speed(dim, threads)
    measured = speed is not None
    if speed is None:
        speed = NOMINAL_SPEED[dim]
    time_s = particle_steps / speed
    span = None if measured else (time_s / SPEED_SPREAD[1], time_s / SPEED_SPREAD[0])
    return Estimate(
        n_particles=n, n_layers=n_layers, particles_per_layer=per_layer,
        steps_per_stage=steps, particle_steps=particle_steps,
        memory_bytes=_memory(scene, n, entries, threads), list_entries=entries,
        time_s=time_s, speed=speed, speed_measured=measured, dimension=dim,
        threads=threads, density_bound=DENSITY_BOUND[dim], dt=dt, time_range=span)


# --------------------------------------------------------------------------------------
# The guard
# --------------------------------------------------------------------------------------

def _tasks(estimates: Estimate | Sequence[Estimate]) -> list[Estimate]:
    ests = [estimates] if isinstance(estimates, Estimate) else list(estimates)
    if not ests or not all(isinstance(e, Estimate) for e in ests):
        raise ParameterError("check_cost needs an Estimate or a non-empty sequence of them")
    return ests


def run_cost(estimates: Estimate | Sequence[Estimate], *, packs: int = 1,
             workers: int = 1) -> tuple[float, int, int]:
    """(wall time s, peak memory bytes, packs in all) of ``packs`` packs of each estimate
    run on ``workers`` processes at once: the time of all packs over min(workers, packs in
    all), the memory of the largest pack times the packs that run at once (plus a
    process per extra worker)."""
    ests = _tasks(estimates)
    if not isinstance(packs, int) or packs < 1:
        raise ParameterError(f"packs must be an integer >= 1, got {packs!r}")
    if not isinstance(workers, int) or workers < 1:
        raise ParameterError(f"workers must be an integer >= 1, got {workers!r}")
    total = packs * len(ests)
    parallel = min(workers, total)
    seconds = packs * sum(e.time_s for e in ests) / parallel
    memory = parallel * max(e.memory_bytes for e in ests) + (parallel - 1) * PROCESS_MEMORY
    return seconds, memory, total


def _slow_end(ests: list[Estimate], packs: int, workers: int) -> float:
    """The wall time of the run at the slow end of each estimate's range, s."""
    parallel = min(workers, packs * len(ests))
    return packs * sum(e.time_high_s for e in ests) / parallel


def describe_cost(estimates: Estimate | Sequence[Estimate], *, packs: int = 1,
                  workers: int = 1) -> str:
    """One line for a run of several packs, e.g. "40 packs on 4 workers: ~2.5 h, peak
    ~1.2 GB"; the estimate itself for a single pack."""
    ests = _tasks(estimates)
    seconds, memory, total = run_cost(ests, packs=packs, workers=workers)
    if total == 1:
        return str(ests[0])
    parallel = min(workers, total)
    on = f" on {parallel} workers" if parallel > 1 else ""
    span = ""
    if not all(e.speed_measured for e in ests):
        low = packs * sum(e.time_s if e.time_range is None else e.time_range[0]
                          for e in ests) / parallel
        span = (f" ({time_range_text((low, _slow_end(ests, packs, workers)))}, speed not "
                "measured)")
    return (f"{total} packs{on}: ~{format_seconds(seconds)}{span}, "
            f"peak ~{format_bytes(memory)}")


def check_cost(estimates: Estimate | Sequence[Estimate], *, packs: int = 1, workers: int = 1,
               yes: bool = False) -> None:
    """Refuse a run that cannot fit, and ask before a long one.

    Parameters
    ----------
    estimates : Estimate or sequence of Estimate
        One pack's estimate, or one per cell of a study.
    packs : int
        Packs of each estimate.
    workers : int
        Packs that run at once (worker processes).
    yes : bool
        Run even when the estimated wall time is above CONFIRM_SECONDS (1 h): with an
        unmeasured speed, when the slow end of its range is.

    Raises
    ------
    ParameterError
        When the memory of the packs that run at once exceeds the machine's available
        memory (psutil), or a pack does not fit the compiled core's 32-bit counters
        (steps per stage, particles and neighbour-list entries up to 2^31 - 1). The
        message holds the estimate.
    ConfirmationRequired
        When the estimated wall time exceeds CONFIRM_SECONDS and ``yes`` is false.
    """
    ests = _tasks(estimates)
    seconds, memory, total = run_cost(ests, packs=packs, workers=workers)
    what = describe_cost(ests, packs=packs, workers=workers)
    problems = []
    available = int(psutil.virtual_memory().available)
    if memory > available:
        at_once = min(workers, total)
        problems.append(
            f"it needs ~{format_bytes(memory)} of memory"
            + (f" ({at_once} packs at once)" if at_once > 1 else "")
            + f" but {format_bytes(available)} is available: use a smaller domain "
              "(domain.length, domain.width, domain.height) or larger particles"
            + (", or fewer workers" if at_once > 1 else ""))
    worst = max(ests, key=lambda e: e.steps_per_stage)
    if worst.steps_per_stage > INT32_MAX:
        problems.append(
            f"{worst.steps_per_stage:.3g} steps per settling stage (dynamics.settle_time / "
            f"dt) exceed {INT32_MAX:,}, the compiled core's 32-bit step count: shorten "
            "dynamics.settle_time or use a larger dynamics.dt")
    worst = max(ests, key=lambda e: e.n_particles)
    limit = INT32_MAX // LIST_ENTRIES_PER_PARTICLE
    if worst.n_particles > limit or worst.list_entries > INT32_MAX:
        problems.append(
            f"~{worst.n_particles:.3g} particles ({worst.list_entries:.3g} neighbour-list "
            f"entries) exceed the compiled core's 32-bit counts (at most {limit:,} "
            f"particles, its neighbour list holding {LIST_ENTRIES_PER_PARTICLE} entries "
            f"per particle, and {INT32_MAX:,} entries): use a smaller domain or larger "
            "particles")
    if problems:
        raise ParameterError(f"cannot run this: {what}; " + "; ".join(problems))
    if _slow_end(ests, packs, workers) > CONFIRM_SECONDS and not yes:
        measured = all(e.speed_measured for e in ests)
        above = "above" if measured else "which may be above"
        raise ConfirmationRequired(
            f"this run is long: {what}, {above} the {format_seconds(CONFIRM_SECONDS)} that "
            "needs confirmation; pass yes=True (--yes on the command line) to run it, or "
            "make it cheaper (Scene.fast(), a smaller domain, fewer packs, more workers)"
            + ("" if measured else
               "; the speed was not measured: pass this build's measured speed, "
               "speed=pypack.bench.speed.measured_speed(dimension, threads)"))
