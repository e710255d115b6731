"""Settling stages in LAMMPS, on one or more MPI ranks (docs/model.md §7).

One LAMMPS run lives as long as a pack: each stage adds the particles of the new layer
(placed by pypack's RSA on rank 0) with their radii and masses, runs the stage's steps
with the scene's law (:func:`pypack.peer.law.setup_commands`), and gathers the bed back
so that rank 0 applies the stop rule. LAMMPS keeps its contacts' histories between
stages itself.

Ranks. Rank 0 leads: it sends every other rank one message per step of the protocol
(:class:`Leader`); the others follow (:func:`follow`) and never read or write a file.
An engine run (one pack) starts with ``OPEN`` (the scene's TOML) or ``ABORT`` (the
leader failed before the run started), then ``STAGE`` messages, then ``END``; the
command line ends its followers with ``EXIT``. A leader that fails ends the run in a ``finally``, so no
rank waits for ever.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import signal
import tempfile
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import ParameterError, PypackError, UnstableStepError
from ..scene.physics import masses, time_step
from .law import box_bounds, box_top, refuse_unsupported, setup_commands
from .runtime import EngineUnavailable, lammps_class, rank_of, size_of, world

OPEN, ABORT, STAGE, END, EXIT = "open", "abort", "stage", "end", "exit"

#: The signals that stop a run (the command line's, docs/studies.md).
STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)
#: A stage runs in chunks of about this wall time, s, so a stop signal ends it soon.
CHUNK_SECONDS = 0.5
#: Steps of a stage's first chunk, and the fewest of any chunk.
FIRST_CHUNK_STEPS, MIN_CHUNK_STEPS = 100, 10
#: Name prefix of rank 0's folder of layer files (then its pid).
FOLDER_PREFIX = "pypack-lammps-"

#: LAMMPS's own output: none (pypack reports the run).
_QUIET = ["-log", "none", "-screen", "none", "-nocite"]


@dataclass
class StageOutput:
    """The bed after one stage, ordered as the particles were added."""

    positions: np.ndarray        #: (N, dim) m
    velocities: np.ndarray       #: (N, dim) m/s
    spins: np.ndarray | None     #: (N, 3) rad/s in 3D, (N,) in 2D; None without rotations
    info: dict[str, Any]         #: steps, particle_steps, wall_time_s, kinetic_energy, ...


@dataclass
class LammpsStages:
    """A LAMMPS run of one scene that settles stage after stage (all ranks alike)."""

    scene: Any
    comm: Any = None
    lmp: Any = field(init=False, repr=False)
    count: int = field(init=False, default=0)
    #: The stop signal a rank's ``stop_requested`` gave in the last stage (0: none).
    stop_signal: int = field(init=False, default=0)

    def __post_init__(self) -> None:
        cls = lammps_class()
        self.lmp = cls(cmdargs=_QUIET) if self.comm is None else \
            cls(cmdargs=_QUIET, comm=self.comm)
        try:
            self.lmp.commands_list(setup_commands(self.scene))
        except BaseException:   # LAMMPS's errors are collective: every rank closes here
            self.lmp.close()
            raise
        self.dt = time_step(self.scene)

    def settle(self, data_path: str | None, count: int, duration: float,
               stop_requested: Callable[[], int] | None = None) -> StageOutput | None:
        """Add the ``count`` particles of the data file ``data_path`` (written by
        :func:`write_layer` on rank 0; None: none) at rest and settle the whole bed for
        ``duration``. Every rank calls this with the same arguments; rank 0 gets the
        bed, the other ranks None.

        The particles come in by ``read_data ... add append``, which LAMMPS's rank 0
        reads: the library's ``create_atoms`` writes past the local atoms into the ghost
        slots of the previous stage, and then overruns the atom map (a crash). The stage
        runs in chunks of about :data:`CHUNK_SECONDS`; after each, the ranks tell one
        another whether to go on (one allgather: rank 0's chunk and every rank's
        ``stop_requested()``, a signal number or 0), and stop early when any rank asks,
        so that a stop signal to any rank ends a long stage within a chunk, with every
        rank at the same point of the protocol; :attr:`stop_signal` is then the signal.
        """
        scene = self.scene
        dim = scene.domain.dimension
        self.add_layer(data_path, count)
        steps = max(1, round(duration / self.dt))
        done, chunk, first = 0, min(steps, FIRST_CHUNK_STEPS), True
        t0 = time.perf_counter()
        while True:
            self._run(f"run {chunk} {'' if first else 'pre no '}post no")
            done, first = done + chunk, False
            request = int(stop_requested()) if stop_requested is not None else 0
            if rank_of(self.comm) == 0:
                rate = done / max(time.perf_counter() - t0, 1e-9)
                chunk = min(steps - done, max(MIN_CHUNK_STEPS, round(rate * CHUNK_SECONDS)))
                mine: Any = (chunk, request)
            else:
                mine = request
            everyone = [mine] if size_of(self.comm) == 1 else self.comm.allgather(mine)
            chunk, requests = everyone[0][0], [everyone[0][1], *everyone[1:]]
            self.stop_signal = next((sig for sig in requests if sig), 0)
            if done >= steps or self.stop_signal:
                break
        wall = time.perf_counter() - t0
        steps = done
        bed = self._gather_bed()
        if bed is None:                 # a follower: rank 0 holds the bed
            return None
        x, v = bed["x"][:, :dim], bed["v"][:, :dim]
        omega, radii = bed["omega"], bed["radius"]
        spins = None
        if scene.dynamics.rotations:
            spins = omega[:, 2].copy() if dim == 2 else omega
        m = masses(radii, scene.particles.density)
        energy = 0.5 * float(np.sum(m * np.sum(v * v, axis=1)))
        if spins is not None:     # j = (2/5) m r^2 (docs/model.md §2)
            energy += 0.5 * float(np.sum(0.4 * m * radii**2 * np.sum(omega**2, axis=1)))
        info = {"steps": steps, "particle_steps": steps * self.count, "wall_time_s": wall,
                "rebuilds": -1, "kinetic_energy": np.array([energy]),
                "max_overlap": end_overlap(x, radii, scene), "dt": self.dt, "threads": 1}
        return StageOutput(x, v, spins, info)

    def add_layer(self, data_path: str | None, count: int) -> None:
        """Read the new layer's data file into LAMMPS (every rank; none for 0)."""
        if not count:
            return
        self._run(f"read_data {data_path} add append")
        if self.lmp.get_natoms() != self.count + count:
            raise ParameterError(
                f"LAMMPS kept {self.lmp.get_natoms() - self.count} of the layer's {count} "
                f"particles: one lies outside its box, whose top is {box_top(self.scene):g} m "
                "(domain.height + 4 layers.thickness)")
        self.count += count

    def _run(self, command: str) -> None:
        """A LAMMPS command; its loss of atoms (through the box's top) in words."""
        try:
            self.lmp.command(command)
        except Exception as exc:
            if "Lost atoms" not in str(exc):
                raise
            raise PypackError(
                f"LAMMPS lost particles through its box, whose top is "
                f"{box_top(self.scene):g} m (domain.height + 4 layers.thickness): they "
                "flew off; check dynamics.dt and material.damping") from exc

    def _gather_bed(self) -> dict[str, np.ndarray] | None:
        """Every rank's own atoms sent to rank 0 (one MPI gather; the other ranks get
        None), ordered by atom id, that is, as the particles were added. LAMMPS's own
        ``gather_atoms`` would give every rank the whole bed."""
        n = int(self.lmp.extract_global("nlocal"))

        def own(name: str, width: int, dtype: type) -> np.ndarray:
            data = self.lmp.numpy.extract_atom(name) if n else None
            if data is None:      # a rank whose part of the box holds no atom
                return np.zeros((0, width), dtype=dtype)
            return np.array(data[:n], dtype=dtype).reshape(n, width)

        local = {name: own(name, 3, np.float64) for name in ("x", "v", "omega")}
        local["radius"] = own("radius", 1, np.float64)
        local["id"] = own("id", 1, np.int64)[:, 0]
        parts = [local] if self.comm is None else self.comm.gather(local, root=0)
        if parts is None:
            return None
        ids = np.concatenate([p["id"] for p in parts])
        order = np.argsort(ids, kind="stable")
        if ids.size != self.count or not np.array_equal(ids[order],
                                                        np.arange(1, self.count + 1)):
            raise RuntimeError(f"LAMMPS holds {ids.size} atoms, not the {self.count} "
                               "added: atoms were lost")
        bed = {name: np.concatenate([p[name] for p in parts])[order]
               for name in ("x", "v", "omega", "radius")}
        bed["radius"] = bed["radius"][:, 0]
        if self.scene.domain.periodic:  # LAMMPS wraps only when it rebuilds its lists
            period = np.asarray(self.scene.domain.lateral, dtype=np.float64)
            inside = np.mod(bed["x"][:, :period.size], period)
            bed["x"][:, :period.size] = np.where(inside >= period, 0.0, inside)  # round-up
        return bed

    def close(self) -> None:
        """End the LAMMPS run (every rank)."""
        self.lmp.close()


@contextlib.contextmanager
def deferred_stop_signals() -> Iterator[list[int]]:
    """While the block runs, SIGINT, SIGTERM and SIGHUP are only recorded (in the list
    it yields); after it, the first one is raised again, so that its own handler acts
    then (in the main thread; elsewhere signals are not handled and nothing changes)."""
    seen: list[int] = []
    previous: dict[int, Any] = {}
    try:
        for sig in STOP_SIGNALS:
            handler = signal.getsignal(sig)
            if handler not in (signal.SIG_IGN, None):
                previous[sig] = signal.signal(sig, lambda signum, frame: seen.append(signum))
    except ValueError:              # not the main thread
        pass
    try:
        yield seen
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
        if seen:
            signal.raise_signal(seen[0])


def remove_stale_folders() -> None:
    """Remove the layer-file folders that engine runs killed before their clean-up left
    in the temporary folder (their pid, in the name, runs no more: it is gone, or a
    zombie its parent has not reaped yet)."""
    import psutil

    def runs(pid: int) -> bool:
        try:
            return psutil.Process(pid).status() != psutil.STATUS_ZOMBIE
        except psutil.Error:
            return False

    for folder in Path(tempfile.gettempdir()).glob(f"{FOLDER_PREFIX}*"):
        pid = folder.name[len(FOLDER_PREFIX):].split("-", 1)[0]
        if pid.isdigit() and not runs(int(pid)):
            shutil.rmtree(folder, ignore_errors=True)


def write_layer(path: str, positions: np.ndarray, radii: np.ndarray, scene: Any) -> None:
    """A LAMMPS data file (``atom_style sphere``) of a new layer: ``id type diameter
    density x y z``, ids from 1 (``read_data add append`` offsets them), every digit
    of the positions; density ``particles.density``, so LAMMPS's mass is the sphere's
    (2D too, docs/model.md §2)."""
    dim = scene.domain.dimension
    n = radii.size
    x = np.zeros((n, 3))
    x[:, :dim] = positions
    table = np.column_stack([np.arange(1, n + 1), np.ones(n), 2.0 * radii,
                             np.full(n, float(scene.particles.density)), x])
    lo_hi = box_bounds(scene)
    box = "".join(f"{lo_hi[2 * a]!r} {lo_hi[2 * a + 1]!r} {name}lo {name}hi\n"
                  for a, name in enumerate("xyz"))
    with open(path, "w", encoding="ascii") as out:
        out.write(f"pypack layer\n\n{n} atoms\n1 atom types\n\n{box}\n"
                  "Atoms # sphere\n\n")
        np.savetxt(out, table, fmt=["%d", "%d"] + ["%.17g"] * 5)


def end_overlap(positions: np.ndarray, radii: np.ndarray, scene: Any) -> float:
    """Largest overlap over the smaller radius at a stage's end, pairs and walls
    (``info.max_overlap``: the Fortran engine's is the largest during the stage)."""
    from ..native.neighbours import neighbour_pairs

    if radii.size == 0:
        return 0.0
    dom = scene.domain
    dim = dom.dimension
    vert = positions[:, dim - 1]
    worst = float(np.max((radii - vert) / radii))
    if dom.cylinder:
        rho = np.hypot(positions[:, 0], positions[:, 1])
        worst = max(worst, float(np.max((rho + radii - dom.radius) / radii)))
    elif not dom.periodic:
        for axis, length in enumerate(dom.lateral):
            x = positions[:, axis]
            worst = max(worst, float(np.max((radii - np.minimum(x, length - x)) / radii)))
    period = [float(v) for v in dom.lateral] + [0.0] if dom.periodic else None
    pairs = neighbour_pairs(positions, radii, period=period)
    if pairs.size:
        i, j = pairs[:, 0], pairs[:, 1]
        gap = positions[j] - positions[i]
        if period is not None:
            for axis, length in enumerate(dom.lateral):
                gap[:, axis] -= length * np.round(gap[:, axis] / length)
        delta = radii[i] + radii[j] - np.linalg.norm(gap, axis=1)
        worst = max(worst, float(np.max(delta / np.minimum(radii[i], radii[j]))))
    return max(worst, 0.0)


# ----------------------------------------------------------------------------- ranks

@dataclass
class Leader:
    """Rank 0's side of an engine run: it opens the LAMMPS run on every rank, sends each
    stage's new particles, and ends the run (:meth:`close`, always)."""

    scene: Any
    comm: Any = None
    stages: LammpsStages | None = field(init=False, default=None)
    folder: str | None = field(init=False, default=None)    #: rank 0's layer files
    layers: int = field(init=False, default=0)
    _closed: bool = field(init=False, default=False)

    @property
    def ranks(self) -> int:
        """The MPI ranks LAMMPS runs on."""
        return size_of(self.comm)

    def open(self) -> None:
        """Check the scene, then start the LAMMPS run on every rank."""
        refuse_unsupported(self.scene)
        remove_stale_folders()
        self.folder = tempfile.mkdtemp(prefix=f"{FOLDER_PREFIX}{os.getpid()}-")
        # a signal acts once every rank has built its LAMMPS (a collective start-up)
        with deferred_stop_signals():
            self._send((OPEN, self.scene.to_toml()))
            _ready_everywhere(self.comm, _start_problem()[1])
            self.stages = LammpsStages(self.scene, self.comm)

    def settle(self, new_positions: np.ndarray, new_radii: np.ndarray,
               duration: float) -> StageOutput:
        """Add the new particles and settle the bed on every rank. A stop signal during
        the stage ends it after the current chunk, then acts as it would have (the
        command line's KeyboardInterrupt) once every rank has left the stage.

        Raises
        ------
        UnstableStepError
            When an overlap at the stage's end passes ``dynamics.max_overlap``.
        """
        if self.stages is None or self.folder is None:
            raise RuntimeError("the LAMMPS engine is not open")
        path = None
        if new_radii.size:
            path = os.path.join(self.folder, f"layer{self.layers}.data")
            write_layer(path, new_positions, new_radii, self.scene)
            self.layers += 1
        message = (STAGE, path, int(new_radii.size), float(duration))
        with deferred_stop_signals() as seen:
            self._send(message)
            try:
                out = self.stages.settle(*message[1:], stop_requested=lambda: _first_signal(seen))
            finally:
                if path is not None:
                    os.remove(path)
        if self.stages.stop_signal:     # a follower's signal stops rank 0 as its own would
            signal.raise_signal(self.stages.stop_signal)
        if out is None:
            raise RuntimeError("rank 0 got no bed from LAMMPS")
        bound = float(self.scene.dynamics.max_overlap)
        if out.info["max_overlap"] > bound:
            raise UnstableStepError(
                f"an overlap reached {out.info['max_overlap']:.3g} of the smaller radius at "
                f"the end of a LAMMPS stage (bound dynamics.max_overlap = {bound:g}): use a "
                f"smaller dynamics.dt (now {self.stages.dt:.3g} s) or allow more overlap")
        return out

    def close(self) -> None:
        """End the engine run on every rank (``ABORT`` if it never opened); idempotent."""
        if self._closed:
            return
        self._closed = True
        try:
            self._send((END,) if self.stages is not None else (ABORT,))
        finally:
            try:
                if self.stages is not None:
                    self.stages.close()
            finally:
                if self.folder is not None:
                    shutil.rmtree(self.folder, ignore_errors=True)

    def _send(self, message: tuple[Any, ...]) -> None:
        if size_of(self.comm) > 1:
            self.comm.bcast(message, root=0)


def _start_problem(toml_text: str | None = None) -> tuple[Any, str | None]:
    """The scene of ``toml_text`` (None without one) and why this rank cannot start
    LAMMPS (the scene or the ``lammps`` module), in one line, or None."""
    from ..scene.container import Scene

    scene = None
    try:
        if toml_text is not None:
            scene = Scene.from_toml_text(toml_text)
        lammps_class()
    except PypackError as exc:
        return scene, str(exc).splitlines()[0]
    except Exception as exc:
        return scene, f"{type(exc).__name__}: {exc}".splitlines()[0]
    return scene, None


def _ready_everywhere(comm: Any, problem: str | None) -> None:
    """Every rank tells the others whether it can start LAMMPS (one MPI allgather), so
    that all start it or none does.

    Raises
    ------
    EngineUnavailable
        On every rank, naming the first rank that cannot start and why (in one process,
        why alone).
    """
    if size_of(comm) == 1:
        if problem:
            raise EngineUnavailable(problem)
        return
    for rank, text in enumerate(comm.allgather(problem)):
        if text:
            raise EngineUnavailable(f"LAMMPS cannot start on MPI rank {rank}: {text}")


def follow(comm: Any, runs: str = "one") -> int:
    """A follower rank (rank > 0): settle the stages rank 0 sends, pack after pack
    (``runs = "all"``, until ``EXIT``: the command line) or for one pack
    (``"one"``: a :func:`pypack.generate` call). Returns 0, or 1 if a stage failed here
    (rank 0 reports the error). A stop signal that reaches a follower ends the stage on
    every rank after its chunk and then acts on rank 0 as if rank 0 had got it (rank 0
    stops the run); on the follower it acts when this returns."""
    if rank_of(comm) == 0:
        raise RuntimeError("follow() runs on ranks other than 0")
    with deferred_stop_signals() as seen:
        return _follow(comm, runs, seen)


def _first_signal(seen: list[int]) -> int:
    """The first stop signal ``seen`` (:func:`deferred_stop_signals`), or 0."""
    return seen[0] if seen else 0


def _follow(comm: Any, runs: str, seen: list[int]) -> int:
    status = 0
    while True:
        message = comm.bcast(None, root=0)
        if message[0] == EXIT:
            return status
        if message[0] == OPEN:
            stages = None
            scene, problem = _start_problem(message[1])
            try:
                _ready_everywhere(comm, problem)
                stages = LammpsStages(scene, comm)
            except Exception:           # rank 0 meets the same error and reports it
                status = 1
            while True:
                message = comm.bcast(None, root=0)
                if message[0] != STAGE:
                    break
                if stages is not None and status == 0:
                    try:
                        stages.settle(*message[1:], stop_requested=lambda: _first_signal(seen))
                    except Exception:
                        status = 1
            if stages is not None:
                stages.close()
            if message[0] == EXIT:
                return status
        if runs == "one":
            return status


def exit_followers(comm: Any) -> None:
    """Tell the follower ranks of a command-line run to end (rank 0, once)."""
    if size_of(comm) > 1 and rank_of(comm) == 0:
        comm.bcast((EXIT,), root=0)


def on_ranks(command: Callable[[], int]) -> int:
    """Run a command-line command with the LAMMPS engine on every MPI rank: rank 0 runs
    ``command`` and ends the followers when it returns or fails; the other ranks settle
    its stages and ignore stop signals (rank 0 stops the run, then ends them). The
    run's status is rank 0's (mpiexec combines the ranks' statuses): the followers
    return 0, as an error on one is rank 0's too (LAMMPS's errors are collective, and
    rank 0 names a rank that cannot start)."""
    comm = world()
    if rank_of(comm) > 0:
        for sig in STOP_SIGNALS:
            signal.signal(sig, signal.SIG_IGN)
        follow(comm, "all")
        return 0
    try:
        return command()
    finally:
        exit_followers(comm)
