"""Algorithm 1 of the paper (docs/model.md §1): RSA layers settled by gravity until the
bed reaches the desired height; the :class:`Pack` result, and a :class:`StageState` for
an ``on_stage`` hook after every settling stage."""

from __future__ import annotations

import math
import sys
import time
import warnings
from collections.abc import Callable
from typing import Any

import numpy as np

from .._version import __version__
from ..analysis.contacts import contacts_per_particle
from ..analysis.density import max_height, packing_density, surface_height
from ..errors import ParameterError, PypackError, RunInterrupted, UnsettledPackWarning
from ..native.rsa import rng_state
from ..native.settle import simulate
from ..native.state import ContactHistory
from ..native.threads import resolve_threads
from ..scene.container import Scene
from ..scene.physics import check_run, masses, time_step
from .active_zone import stage_split
from .estimate import Estimate, check_cost, estimate
from .layers import LayerPlacer
from .records import Pack, PackInfo, StageState, read_only


def bed_height(positions: np.ndarray, radii: np.ndarray, scene: Scene) -> float:
    """Bed height for the stop test, m, by the scene's rule ``layers.stop`` (docs/model.md §1)."""
    if scene.layers.stop == "max":
        return max_height(positions, radii)
    return surface_height(positions, radii, scene)


#: A pack counts as settled when its kinetic energy at the end of the last stage is below
#: this fraction of N m g d (the energy of lifting every particle by one diameter) ...
SETTLED_ENERGY = 0.02
#: ... and its particles touch on average at least this many others or a wall.
SETTLED_CONTACTS = 1.0


def energy_scale(radii: np.ndarray, scene: Scene) -> float:
    """N m g d, J: the energy of lifting every particle by one diameter, with m the mean
    mass and d the mean diameter; the scale of the settled test (0 for no particle)."""
    n = radii.size
    if n == 0:
        return 0.0
    return float(np.mean(masses(radii, scene.particles.density))) * scene.forces.gravity \
        * 2.0 * float(np.mean(radii)) * n


def settling_state(positions: np.ndarray, radii: np.ndarray, energy: float,
                   scene: Scene) -> tuple[float, float]:
    """(KE / (N m g d), contacts per particle) at the end of a run; contacts include walls."""
    if radii.size == 0:
        return 0.0, 0.0
    scale = energy_scale(radii, scene)
    ratio = energy / scale if scale > 0.0 else 0.0
    return ratio, contacts_per_particle(positions, radii, scene.domain)


def _settle_stage(positions: np.ndarray, velocities: np.ndarray, spins: np.ndarray | None,
                  radii: np.ndarray, top: float, scene: Scene, threads: int,
                  duration: float, dt: float, history: ContactHistory | None = None
                  ) -> tuple[dict[str, Any], ContactHistory | None]:
    """One settling stage of the bed, in place, over the active zone (docs/model.md §3);
    particles outside the moving part of the zone are left at rest. Returns the stage's
    info and, under a history law, the bed's contact histories after it (those of
    contacts outside the stage are kept as they were)."""
    split = stage_split(positions, radii, top, scene)
    outside = None
    if split is None:
        index = slice(None)
        held = None
    else:
        index, held = split
        if history is not None:
            local = np.full(radii.size, -1, dtype=np.int64)
            local[index] = np.arange(index.size)
            partner = history.pairs[:, 1]
            inside = (local[history.pairs[:, 0]] >= 0) & \
                np.where(partner >= 0, local[np.maximum(partner, 0)] >= 0, True)
            outside = history.select(~inside)
            history = history.select(inside).renumbered(local)
    out = simulate(positions[index], velocities[index], radii[index], scene,
                   duration, spins=None if spins is None else spins[index],
                   threads=threads, held=held, dt=dt, history=history)
    history = out.history
    if outside is not None and history is not None:
        history = ContactHistory.concatenate([history.renumbered(index), outside],
                                             positions.shape[1])
    if split is not None:
        velocities[:] = 0.0
        if spins is not None:
            spins[:] = 0.0
    positions[index] = out.positions
    velocities[index] = out.velocities
    if spins is not None:
        spins[index] = out.spins
    return out.info, history


def _lammps_stage(leader: Any, positions: np.ndarray, velocities: np.ndarray,
                  spins: np.ndarray | None, new_x: np.ndarray, new_r: np.ndarray,
                  duration: float) -> dict[str, Any]:
    """One settling stage of the whole bed in LAMMPS (``engine = "lammps"``), in place:
    ``new_x``, ``new_r`` are the particles added since the last stage."""
    out = leader.settle(new_x, new_r, duration)
    positions[:] = out.positions
    velocities[:] = out.velocities
    if spins is not None:
        spins[:] = out.spins
    return out.info


#: The settling engines of :func:`generate`.
ENGINES = ("fortran", "lammps")


def default_max_layers(scene: Scene) -> int:
    """The default bound on the layers of a pack: four times the number a layer of
    density ``layers.density`` that never compacts would need to reach ``domain.height``,
    plus 10."""
    return 4 * math.ceil(scene.domain.height
                         / (scene.layers.thickness * scene.layers.density)) + 10


def _progress_bar(enabled: bool, scene: Scene) -> Any:
    if not enabled or not sys.stderr.isatty():
        return None
    from tqdm import tqdm
    return tqdm(total=round(scene.domain.height, 6), unit="m", desc="pack height",
                bar_format="{desc}: {bar} {n:.3f}/{total:.3f} m {postfix}", file=sys.stderr)


def check_seed(seed: Any) -> None:
    """Raise ParameterError unless ``seed`` is an integer >= 0 (a Python or NumPy integer,
    not a bool) or a :class:`numpy.random.SeedSequence`."""
    if isinstance(seed, np.random.SeedSequence):
        return
    if (isinstance(seed, int | np.integer) and not isinstance(seed, bool | np.bool_)
            and seed >= 0):
        return
    raise ParameterError(
        f"seed must be an integer >= 0 or a numpy.random.SeedSequence, got {seed!r}")


def generate(scene: Scene, seed: int | np.random.SeedSequence = 0, progress: bool = False,
             *, threads: int | str = 1, max_layers: int | None = None,
             should_stop: Callable[[], bool] | None = None, yes: bool = False,
             speed: float | None = None, cost: Estimate | None = None,
             on_stage: Callable[[StageState], None] | None = None,
             engine: str = "fortran") -> Pack:
    """Generate one pack by Algorithm 1 (docs/model.md §1).

    Layers are added by RSA in the slab [top, top + h0], where top = max(z + r), and the
    whole bed is settled by gravity for ``dynamics.settle_time``, until the bed height by
    ``layers.stop`` reaches ``domain.height``; the layer that completes the bed settles
    for ``dynamics.final_settle_time`` where that is longer.

    Parameters
    ----------
    scene : Scene
    seed : int or numpy.random.SeedSequence
        An integer >= 0 (a Python or NumPy integer, not a bool) or a SeedSequence
        (:func:`check_seed`); the same seed gives the same pack on the same build.
    progress : bool
        Show a progress bar (layers, height, simulated time) when stderr is a terminal.
    threads : int or "auto"
        OpenMP threads of the settling stages; ``"auto"``: the cores free when the run
        starts (:func:`pypack.native.threads.free_cores`), recorded in ``info.threads``.
        The same seed and thread count give the same pack.
    max_layers : int, optional
        Safety bound on the number of layers (default :func:`default_max_layers`: four
        times the number a layer of density phi0 that never compacts would need, plus
        10).
    should_stop : callable, optional
        Asked after every settling stage (after ``on_stage``); when it returns True the
        run ends with :class:`~pypack.errors.RunInterrupted` (nothing of the unfinished
        pack is kept).
    yes : bool
        Run even when the estimated wall time is above an hour.
    speed : float, optional
        This build's particle-steps per second for the cost estimate
        (:func:`pypack.bench.speed.measured_speed`); default: the stored measurement, else a
        nominal speed with its range (:func:`pypack.packing.estimate.estimate`). Nothing is
        measured here.
    cost : Estimate, optional
        This run's estimate, already checked by the caller with
        :func:`~pypack.packing.estimate.check_cost` (the command line does): it is not
        estimated or checked again.
    on_stage : callable, optional
        Called after every settling stage, the last one included, with the bed's
        :class:`~pypack.packing.records.StageState` (its arrays are read-only views, not
        copies). It observes and changes nothing: the pack is the same with it or
        without it, and the time spent in it is left out of ``info.wall_time_s`` and
        ``layers["wall_time"]``. An exception it raises ends the run and propagates
        as it is (nothing of the unfinished pack is kept).
    engine : {"fortran", "lammps"}
        What settles the stages: the compiled core (default), or LAMMPS (the optional
        ``lammps`` module, ``pip install "pypack[lammps]"``) with the scene's law in its
        GRANULAR package (docs/model.md §7); the RSA, the stop rule and the
        pack are pypack's either way, and ``info.engine`` records which. Under
        ``mpiexec -n N`` every rank calls ``generate`` with this engine: rank 0 places
        the layers and returns the pack, the other ranks only settle and return None.
        ``threads`` must be 1 (LAMMPS runs one thread per rank), no cost is estimated
        or checked, and a scene key LAMMPS cannot run (near-field forces, an active
        zone, early stage ends, forward Euler) is a ParameterError.

    Returns
    -------
    Pack
        With ``info`` a :class:`~pypack.packing.records.PackInfo`; None on the ranks
        other than 0 of an ``engine = "lammps"`` run under ``mpiexec``.

    Raises
    ------
    ParameterError
        Before anything runs, when the scene's own weight presses the contacts beyond
        ``dynamics.max_overlap`` (:func:`pypack.scene.physics.check_load`), or the run
        does not fit in memory or in the compiled core's counters
        (:func:`pypack.packing.estimate.check_cost`).
    UnstableStepError
        Before anything runs, when dt is beyond the integrator's stable fraction of the
        Hertz collision time or beyond the drag limit 2 m_min / c_fluid
        (:func:`pypack.scene.physics.check_step`); or during the run.
    ConfirmationRequired
        When the estimated wall time is above an hour and ``yes`` is false.
    """
    check_seed(seed)
    if engine not in ENGINES:
        raise ParameterError(f"engine must be one of {', '.join(ENGINES)}, got {engine!r}")
    threads = resolve_threads(threads)
    leader = None
    if engine == "lammps":
        from ..peer.runtime import rank_of, world
        from ..peer.stages import Leader, follow

        comm = world()
        if rank_of(comm) > 0:
            follow(comm, "one")
            return None        # type: ignore[return-value]
        leader = Leader(scene, comm)
        try:
            if threads != 1:
                raise ParameterError(f'threads = {threads} with engine = "lammps": LAMMPS '
                                     "runs one thread per MPI rank; use threads = 1 and "
                                     "mpiexec -n N for N ranks")
            check_run(scene, time_step(scene))   # before every rank builds LAMMPS
            leader.open()
        except BaseException:
            leader.close()
            raise
    try:
        return _generate(scene, seed, progress, threads, max_layers, should_stop, yes,
                         speed, cost, on_stage, leader)
    finally:
        if leader is not None:
            leader.close()


def _generate(scene: Scene, seed: int | np.random.SeedSequence, progress: bool,
              threads: int, max_layers: int | None,
              should_stop: Callable[[], bool] | None, yes: bool, speed: float | None,
              cost: Estimate | None, on_stage: Callable[[StageState], None] | None,
              leader: Any) -> Pack:
    """:func:`generate` once its engine is ready (``leader``: the LAMMPS engine run's
    rank 0, or None for the compiled core)."""
    dim = scene.domain.dimension
    h0, hd = scene.layers.thickness, scene.domain.height
    if max_layers is None:
        max_layers = default_max_layers(scene)
    state = rng_state(seed)
    placer = LayerPlacer(scene, seed if isinstance(seed, np.random.SeedSequence)
                         else np.random.SeedSequence(seed))
    dt = time_step(scene)                       # the run's one step, passed to each stage
    if cost is not None and not (isinstance(cost, Estimate) and cost.threads == threads
                                 and cost.dimension == dim and cost.dt == dt):
        raise ParameterError(
            f"cost must be the Estimate of this run (this scene, threads = {threads}: "
            f"dimension {dim}, dt = {dt:.6g} s), got {cost!r}")
    check_run(scene, dt)
    extra = max(0.0, scene.dynamics.final_settle_time - scene.dynamics.settle_time)
    if cost is None and leader is None:
        check_cost(estimate(scene, threads, speed=speed, dt=dt), yes=yes)
    positions = np.zeros((0, dim))
    velocities = np.zeros((0, dim))
    radii = np.zeros(0)
    layer = np.zeros(0, dtype=np.int64)
    spins = None
    if scene.dynamics.rotations:
        spins = np.zeros(0) if dim == 2 else np.zeros((0, 3))
    # Contact histories (material.tangential = "mindlin", material.rolling = "sds") are
    # carried from stage to stage and layer to layer (docs/model.md §2).
    history = ContactHistory.empty(dim) if scene.material.history else None
    log: dict[str, list[float]] = {k: [] for k in
                                   ("added", "height", "height_max", "kinetic_energy",
                                    "wall_time", "steps", "tries")}
    steps = particle_steps = 0
    overlap = 0.0
    energy = 0.0
    top = height = 0.0
    hook_time = 0.0             # spent in on_stage, left out of the wall times
    t_start = time.perf_counter()
    bar = _progress_bar(progress, scene)
    try:
        while height < hd:
            k = len(log["added"])
            if k >= max_layers:
                raise PypackError(
                    f"the pack did not reach domain.height = {hd:g} m in {max_layers} layers "
                    f"(bed height {height:.4g} m); check layers.thickness and layers.density")
            t_layer = time.perf_counter()
            new_x, new_r, tries = placer.place(positions, radii, top, top + h0, state)
            positions = np.vstack([positions, new_x])
            velocities = np.vstack([velocities, np.zeros_like(new_x)])   # new ones at rest
            radii = np.concatenate([radii, new_r])
            layer = np.concatenate([layer, np.full(new_r.size, k, dtype=np.int64)])
            if spins is not None:
                spins = np.concatenate([spins, np.zeros((new_r.size,) + spins.shape[1:])])
            t_settle = time.perf_counter()
            if leader is None:
                info, history = _settle_stage(positions, velocities, spins, radii, top,
                                              scene, threads, scene.dynamics.settle_time,
                                              dt, history)
            else:
                info = _lammps_stage(leader, positions, velocities, spins, new_x, new_r,
                                     scene.dynamics.settle_time)
            settle_wall = time.perf_counter() - t_settle
            duration = scene.dynamics.settle_time
            height = bed_height(positions, radii, scene)
            if height >= hd and extra > 0.0:
                # The layer that completes the bed settles for final_settle_time in all
                # (docs/model.md §3); a bed that sinks below H_d meanwhile goes on.
                t_settle = time.perf_counter()
                if leader is None:
                    more, history = _settle_stage(positions, velocities, spins, radii, top,
                                                  scene, threads, extra, dt, history)
                else:
                    more = _lammps_stage(leader, positions, velocities, spins,
                                         new_x[:0], new_r[:0], extra)
                settle_wall += time.perf_counter() - t_settle
                # rebuilds = -1: not counted (the LAMMPS engine, docs/model.md §7)
                counted = min(info["rebuilds"], more["rebuilds"]) >= 0
                info = {**more, **{key: info[key] + more[key] for key in
                                   ("steps", "particle_steps", "wall_time_s")},
                        "rebuilds": info["rebuilds"] + more["rebuilds"] if counted else -1,
                        "max_overlap": max(info["max_overlap"], more["max_overlap"])}
                duration += extra
                height = bed_height(positions, radii, scene)
            steps += info["steps"]
            particle_steps += info["particle_steps"]
            overlap = max(overlap, info["max_overlap"])
            energy = float(info["kinetic_energy"][-1]) if info["kinetic_energy"].size else 0.0
            top_before, top = top, max_height(positions, radii)
            layer_wall = time.perf_counter() - t_layer
            for key, value in (("added", new_r.size), ("height", height), ("height_max", top),
                               ("kinetic_energy", energy), ("wall_time", layer_wall),
                               ("steps", info["steps"]), ("tries", tries)):
                log[key].append(value)
            if on_stage is not None:
                t_hook = time.perf_counter()
                on_stage(StageState(
                    stage=k, added=int(new_r.size), tries=int(tries), top_before=top_before,
                    height=height, height_max=top, kinetic_energy=energy,
                    steps=int(info["steps"]), particle_steps=int(info["particle_steps"]),
                    max_overlap=float(info["max_overlap"]), duration=duration,
                    wall_time=layer_wall, settle_wall_time=settle_wall,
                    core_wall_time=float(info["wall_time_s"]), rebuilds=int(info["rebuilds"]),
                    final=height >= hd,
                    positions=read_only(positions), velocities=read_only(velocities),
                    spins=read_only(spins), radii=read_only(radii), layer=read_only(layer),
                    placed=read_only(new_x)))
                hook_time += time.perf_counter() - t_hook
            if should_stop is not None and height < hd and should_stop():
                raise RunInterrupted(
                    f"stopped on request after layer {k + 1} (bed height {height:.4g} m of "
                    f"{hd:g} m); the pack is not finished")
            if bar is not None:
                bar.n = round(min(height, hd), 6)
                bar.set_postfix_str(f"layer {k + 1}, N={radii.size}, "
                                    f"t={(k + 1) * scene.dynamics.settle_time:g} s simulated")
    finally:
        if bar is not None:
            bar.close()
    wall = time.perf_counter() - t_start - hook_time
    phi = packing_density(positions, radii, scene)
    ke_ratio, contacts = settling_state(positions, radii, energy, scene)
    settled = ke_ratio < SETTLED_ENERGY and contacts >= SETTLED_CONTACTS
    if not settled:
        warnings.warn(
            f"the pack is not settled at the end of the last stage: kinetic energy "
            f"{ke_ratio:.3g} N m g d (settled: < {SETTLED_ENERGY}), {contacts:.2f} contacts "
            f"per particle (settled: >= {SETTLED_CONTACTS}); check dynamics.settle_time, "
            "the damping, the drag and the near-field force", UnsettledPackWarning,
            stacklevel=3)     # the caller of generate()
    seed_int = int(seed.entropy) if isinstance(seed, np.random.SeedSequence) else int(seed)
    spawn_key = list(seed.spawn_key) if isinstance(seed, np.random.SeedSequence) else []
    info_out = PackInfo(
        n_particles=int(radii.size), n_layers=len(log["added"]), height=height,
        height_max=top, wall_time_s=wall, steps=steps, particle_steps=particle_steps,
        max_overlap=overlap, kinetic_energy=energy, dt=dt, seed=seed_int,
        spawn_key=tuple(spawn_key), version=__version__, stop=scene.layers.stop,
        threads=threads, settled=settled, ke_ratio=ke_ratio,
        contacts_per_particle=contacts, placement=scene.layers.placement,
        radii_not_placed=int(placer.carried.size),
        engine="fortran" if leader is None else "lammps",
        ranks=1 if leader is None else leader.ranks)
    layers = {k: np.asarray(v, dtype=np.float64 if k in ("height", "height_max",
                                                           "kinetic_energy", "wall_time")
                            else np.int64) for k, v in log.items()}
    return Pack(scene, positions, radii, velocities, spins, layer, phi, info_out, layers)
