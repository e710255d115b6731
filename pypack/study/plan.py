"""Parameter studies: the full product of sweeps over scene keys, ``packs`` packs per
cell, run as independent tasks (in this process, local worker processes or a Dask
cluster), each finished pack written at once to its part file, combined into one netCDF
ensemble (its schema is in the README).

Study TOML (paths relative to the study file)::

    base = "example_5_1.toml"     # the scene every cell starts from
    packs = 10                    # packs per cell
    seed = 2016                   # master seed
    fast = false                  # true: every cell at its Scene.fast() settings,
                                  # except for the keys its sweeps set
    [sweep]
    "dynamics.rotations" = [true, false]             # dimension `rotations`
    [sweep.example]                                  # a named sweep: dimension `example`
    "5.1" = { base = "example_5_1.toml" }
    "5.3" = { base = "example_5_3.toml", "layers.stop" = "max" }

Pack ``k`` of the cell with sweep indices ``(i, j, ...)`` draws its random numbers from
``SeedSequence(seed, spawn_key=(i, j, ..., k))``: its result does not depend on the
order, the worker or the executor it ran on.

The modules of a study: :mod:`pypack.parts` (part files, fingerprints, checks, the
lock), :mod:`pypack.executors` (serial, local pool; interrupts and retries),
:mod:`pypack.dask_executor` (a Dask cluster),
:mod:`pypack.ensemble` (measures, the combined dataset).
"""

from __future__ import annotations

import contextlib
import itertools
import json
import os
import signal
import sys
import tomllib
import warnings
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
import psutil
import xarray as xr

from ..errors import ParameterError, PypackError, RunInterrupted
from ..files.durable import open_pypack_dataset, remove_stale_temps, write_dataset
from ..scene.container import Scene, apply_changes
from ..scene.fast import fast_scene
from .dask_executor import SchedulerLost, run_dask
from .ensemble import PACK_SCALARS, cell_pack, check_storable, combine, pack_measures, summary
from .executors import Outcome, Stop, Task, interrupts, run_pool, run_serial
from .parts import TMP_SUFFIX, StudyLock, check_part, fingerprint, parts_dir, write_part
from .resume import resume_command

__all__ = ["PACK_SCALARS", "Cell", "Study", "Sweep", "Task", "cell_pack", "combine",
           "open_study", "pack_measures", "parts_dir", "plan", "resume_command", "run_study",
           "summary"]

@dataclass(frozen=True)
class Sweep:
    """One dimension of a study: its name, coordinate labels and per-label changes;
    ``source`` is how the study file names it (``"material.friction"`` for a list,
    ``"sweep.variant"`` for a table of named entries)."""

    name: str
    labels: tuple[Any, ...]
    changes: tuple[dict[str, Any], ...]
    source: str = ""

    @property
    def keys(self) -> set[str]:
        """Every key some entry of the sweep sets (``base`` included)."""
        return {k for change in self.changes for k in change}


def _overlap(a: str, b: str) -> bool:
    """Whether the dotted keys ``a`` and ``b`` set the same value (one may hold the other,
    as ``forces.nearfield`` holds ``forces.nearfield.cutoff``)."""
    return a == b or a.startswith(b + ".") or b.startswith(a + ".")


def _refuse_overlaps(sweeps: list[Sweep]) -> None:
    """A cell's labels must say what it ran: no key is set by two sweeps, and at most one
    sweep switches the base scene (otherwise the later sweep would silently win)."""
    for a, b in itertools.combinations(sweeps, 2):
        for ka in sorted(a.keys):
            kb = next((k for k in sorted(b.keys) if _overlap(ka, k)), None)
            if kb is None:
                continue
            what = ("both switch the base scene (key 'base')" if ka == "base" else
                    f"both set {ka!r}" if ka == kb else f"set {ka!r} and {kb!r}")
            raise ParameterError(
                f"sweeps {a.source!r} and {b.source!r} {what}: the cells' labels would not "
                "say which value ran; set each key (and base) in one sweep only, e.g. one "
                "named sweep whose entries combine both")


@dataclass(frozen=True)
class Cell:
    """One point of the sweep product."""

    index: tuple[int, ...]
    labels: tuple[Any, ...]
    scene: Scene

    @property
    def key(self) -> str:
        return "c" + "-".join(str(i) for i in self.index) if self.index else "c"


def _same(value: Any) -> Any:
    """A key under which sweep values that make the same coordinate compare equal."""
    if isinstance(value, bool):
        return ("bool", value)
    if isinstance(value, int | float):
        return ("number", float(value))
    if isinstance(value, str):
        return ("str", value)
    if isinstance(value, list | tuple):         # a vector: [1, 0] is [1.0, 0.0]
        return ("list", tuple(_same(v) for v in value))
    return ("other", json.dumps(value, sort_keys=True, default=str))


def _refuse_duplicates(key: str, values: list[Any]) -> None:
    seen: set[Any] = set()
    for value in values:
        if _same(value) in seen:
            raise ParameterError(f"sweep {key!r} has the value {value!r} more than once; "
                                 "every value of a sweep must differ")
        seen.add(_same(value))


def _flatten(prefix: str, value: Any, out: dict[str, Any]) -> None:
    if isinstance(value, dict) and prefix != "forces.nearfield":
        for k, v in value.items():
            _flatten(f"{prefix}.{k}" if prefix else k, v, out)
    else:
        out[prefix] = value


@dataclass(frozen=True)
class Study:
    """A parameter study read from a study TOML."""

    root: Path
    base: str
    packs: int
    seed: int
    sweeps: tuple[Sweep, ...]
    text: str = ""
    source: str = ""       # the study file, when read from one (for messages)
    fast: bool = False     # every cell at its Scene.fast() settings

    @classmethod
    def from_toml(cls, path: str | os.PathLike[str]) -> Study:
        path = Path(path)
        text = path.read_text()
        study = cls.from_dict(tomllib.loads(text), path.parent, text)
        return replace(study, source=str(path))

    @classmethod
    def from_dict(cls, data: dict[str, Any], root: str | os.PathLike[str] = ".",
                  text: str = "") -> Study:
        allowed = {"base", "packs", "seed", "sweep", "fast"}
        unknown = sorted(set(data) - allowed)
        if unknown:
            raise ParameterError(f"unknown study key {unknown[0]!r}; allowed: "
                                 + ", ".join(sorted(allowed)))
        if not isinstance(data.get("base"), str):
            raise ParameterError("study key 'base' (the base scene TOML, a path) is required")
        packs = data.get("packs", 1)
        if isinstance(packs, bool) or not isinstance(packs, int) or packs < 1:
            raise ParameterError(f"study key 'packs' must be an integer >= 1, got {packs!r}")
        seed = data.get("seed", 0)
        if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
            raise ParameterError(f"study key 'seed' must be an integer >= 0, got {seed!r}")
        fast = data.get("fast", False)
        if not isinstance(fast, bool):
            raise ParameterError(f"study key 'fast' must be true or false, got {fast!r}")
        sweeps = []
        for key, value in data.get("sweep", {}).items():
            if isinstance(value, list):
                if not value:
                    raise ParameterError(f"sweep {key!r} has no values")
                _refuse_duplicates(key, value)
                sweeps.append(Sweep(key.split(".")[-1], tuple(value),
                                    tuple({key: v} for v in value), key))
            elif isinstance(value, dict):
                labels, changes = [], []
                for label, entry in value.items():
                    if not isinstance(entry, dict):
                        raise ParameterError(
                            f"sweep.{key}.{label} must be a table of scene keys, got {entry!r}")
                    flat: dict[str, Any] = {}
                    for k, v in entry.items():
                        _flatten(k, v, flat)
                    labels.append(label)
                    changes.append(flat)
                sweeps.append(Sweep(key, tuple(labels), tuple(changes), f"sweep.{key}"))
            else:
                raise ParameterError(f"sweep {key!r} must be a list of values or a table of "
                                     f"named entries, got {value!r}")
        names = [s.name for s in sweeps]
        if len(set(names)) != len(names) or "pack" in names or "particle" in names:
            raise ParameterError(f"sweep dimension names must be unique and not 'pack' or "
                                 f"'particle': {names}")
        _refuse_overlaps(sweeps)
        study = cls(Path(root), data["base"], packs, seed, tuple(sweeps), text, fast=fast)
        study.cells()            # validates every cell's scene now, not in a worker
        check_storable(study)    # and that its coordinates can be written
        return study

    def _scene_data(self, base: str) -> dict[str, Any]:
        path = self.root / base
        if not path.is_file():
            raise ParameterError(f"base scene {str(path)!r} does not exist")
        with open(path, "rb") as fh:
            return tomllib.load(fh)

    def cells(self) -> list[Cell]:
        """Every cell of the sweep product, with its validated scene."""
        out = []
        ranges = [range(len(s.labels)) for s in self.sweeps]
        for index in itertools.product(*ranges):
            changes: dict[str, Any] = {}
            for sweep, i in zip(self.sweeps, index, strict=True):
                changes.update(sweep.changes[i])
            data = self._scene_data(changes.pop("base", self.base))
            labels = tuple(s.labels[i] for s, i in zip(self.sweeps, index, strict=True))
            try:
                apply_changes(data, changes)
                scene = Scene.from_dict(data)
                if self.fast:                  # the sweep's own keys win over fast()'s
                    scene = fast_scene(scene, keep=changes)
            except ParameterError as exc:
                raise ParameterError(f"study cell ({self.where(labels)}): {exc}") from exc
            out.append(Cell(tuple(index), labels, scene))
        return out

    def where(self, labels: tuple[Any, ...]) -> str:
        """A cell's labels in words, e.g. ``friction=0.1, example='b'``."""
        return ", ".join(f"{s.name}={lab!r}" for s, lab in zip(self.sweeps, labels, strict=True))

    def pack_seed(self, cell: Cell, k: int) -> np.random.SeedSequence:
        return np.random.SeedSequence(self.seed, spawn_key=(*cell.index, k))

    @property
    def shape(self) -> tuple[int, ...]:
        return tuple(len(s.labels) for s in self.sweeps)


def plan(study: Study, out: str | os.PathLike[str], threads: int = 1) -> list[Task]:
    """The tasks of the study written to ``out``: one per pack, in cell order."""
    folder = parts_dir(out)
    tasks = []
    for cell in study.cells():
        toml = cell.scene.to_toml()
        where = study.where(cell.labels)
        for k in range(study.packs):
            part = folder / f"{cell.key}-p{k:04d}.nc"
            tasks.append(Task(cell.index, k, toml, study.seed, str(part), threads, where))
    return tasks


def _progress(total: int, initial: int) -> Any:
    if not sys.stderr.isatty():
        return None
    from tqdm import tqdm
    return tqdm(total=total, initial=initial, unit="pack", desc="study", file=sys.stderr)


def available_cores() -> int:
    """Cores this process may run on (its CPU affinity where the system has one)."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:
        return psutil.cpu_count() or 1


def _names(tasks: list[Task], limit: int = 6) -> str:
    shown = ", ".join(t.name for t in tasks[:limit])
    return shown + (f" and {len(tasks) - limit} more" if len(tasks) > limit else "")


def _triage(tasks: list[Task], folder: Path, log: Callable[[str], None]) -> list[Task]:
    """The tasks whose part is missing, stale or damaged; says how many and why."""
    groups: dict[str, list[Task]] = {}
    todo = []
    for t in tasks:
        verdict = check_part(t.part, fingerprint(t.scene_toml, t.seed, t.spawn_key))
        if verdict.state == "damaged":
            log(f"damaged part {t.part}: {verdict.reason}; it is run again")
        if verdict.state != "ok":
            key = f"stale {verdict.reason}" if verdict.state == "stale" else verdict.state
            groups.setdefault(key, []).append(t)
            todo.append(t)
    known = {Path(t.part).name for t in tasks}
    strays = [p.name for p in folder.glob("*.nc") if p.name not in known]
    why = "; ".join(f"{len(g)} {key} ({_names(g)})" for key, g in groups.items())
    log(f"resume: {len(tasks) - len(todo)} of {len(tasks)} packs are finished and current"
        + (f"; running {len(todo)} again: {why}" if todo else ""))
    if strays:
        log(f"{len(strays)} part files in {folder} belong to no pack of this study and are "
            f"left alone (e.g. {strays[0]})")
    return todo


def run_study(study: str | os.PathLike[str] | Study, out: str | os.PathLike[str],
              workers: int = 1, scheduler: Any = None, resume: bool = False,
              threads: int = 1, *, retries: int = 2,
              log: Callable[[str], None] | None = None,
              confirm: Callable[[list[Task]], None] | None = None) -> xr.Dataset:
    """Run a study and write its ensemble to ``out`` (netCDF).

    Parameters
    ----------
    study : path of a study TOML, or a Study
    out : path of the combined netCDF file; per-pack part files go to ``out.parts/``,
        and ``out.lock`` keeps a second study out while this one runs
    workers : local worker processes (one pack per task); more than the cores this
        process may use warns
    scheduler : a Dask scheduler address (or a ``dask.distributed.Client``) to run the
        same tasks on a Dask cluster instead of local processes
    resume : keep the finished packs whose part file is sound and made by the same task
        (scene, seed, pypack version); run the missing, stale and damaged ones
    threads : OpenMP threads per pack
    retries : times a pack whose local worker process died is run again before it
        counts as failed (on Dask the scheduler's ``allowed-failures`` decides)
    log : called with each message (resume, retries, interrupts, a stale lock taken
        over, a pack's warnings); default: printed to stderr
    confirm : called with the tasks that will run (on resume only the missing, stale
        and damaged ones), before any runs; it may raise to stop (e.g. a cost check)

    Returns
    -------
    xarray.Dataset, as :func:`open_study` reads it back.

    Raises
    ------
    RunInterrupted
        on Ctrl-C (SIGINT), SIGTERM or SIGHUP (its ``signum``): the first lets running
        packs end at their next stage boundary and keeps every finished pack, the second
        stops at once; during the combine and the final write a signal never interrupts
        netCDF I/O: the combine stops between two parts, a write is finished. The message
        says how to resume.
    PypackError
        when packs failed (the others are kept), a part is damaged at combine time, the
        Dask scheduler is lost, or another process holds ``out.lock``
        (ParameterError).
    """
    if not isinstance(study, Study):
        study = Study.from_toml(study)
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise ParameterError(f"workers must be an integer >= 1, got {workers!r}")
    if isinstance(retries, bool) or not isinstance(retries, int) or retries < 0:
        raise ParameterError(f"retries must be an integer >= 0, got {retries!r}")
    cores = available_cores()
    if scheduler is None and workers * threads > cores:
        warnings.warn(f"workers = {workers} (x threads = {threads}) is more than the {cores} "
                      "cores this process may use: the packs share cores and each runs "
                      "slower (the results do not change)", RuntimeWarning, stacklevel=2)
    tasks = plan(study, out, threads)
    command = resume_command(study.source, out, workers=workers, scheduler=scheduler,
                             threads=threads, fast=study.fast)
    # A second signal raises at once only while packs run in this process (see execute).
    run = _Run(study, tasks, parts_dir(out), command, log, Stop(raise_second=False))
    # The handlers are in place from the lock to the final read: a signal anywhere in
    # between stops the study at a safe point, and the lock is always released.
    with interrupts(run.stop), StudyLock(out, run.emit):
        try:
            todo = run.prepare(resume, out)
            if todo and confirm is not None:
                confirm(todo)
            run.execute(todo, workers, scheduler, retries)
            return run.finish(out)
        except KeyboardInterrupt:     # a second signal, where raising is safe
            name = "interrupt" if run.stop.signum == signal.SIGINT else \
                f"signal ({signal.Signals(run.stop.signum).name})"
            raise run.stopped(f"stopped at once by a second {name}") from None


@dataclass
class _Run:
    """One run of a study into its output: what is done, the stop request, messages."""

    study: Study
    tasks: list[Task]
    folder: Path
    command: str                   # the resume command
    log: Callable[[str], None] | None
    stop: Stop
    done: set[str] = field(default_factory=set)
    bar: Any = None

    def emit(self, message: str) -> None:
        if self.log is not None:
            self.log(message)
            return
        with contextlib.suppress(OSError):     # a closed terminal: the study goes on
            if self.bar is not None:
                self.bar.write(f"pypack: {message}", file=sys.stderr)
            else:
                print(f"pypack: {message}", file=sys.stderr, flush=True)

    def stopped(self, how: str) -> RunInterrupted:
        return RunInterrupted(
            f"{how}: {len(self.done)} of {len(self.tasks)} packs are finished and kept in "
            f"{self.folder}; resume with: {self.command}", self.stop.signum)

    def prepare(self, resume: bool, out: str | os.PathLike[str]) -> list[Task]:
        """The tasks to run: all, or on resume those whose part is not sound and current.
        Writes cut short by a kill (of the parts, and of ``out`` itself) are removed."""
        existing = [t for t in self.tasks if Path(t.part).exists()]
        if existing and not resume:
            raise ParameterError(
                f"{self.folder} already holds {len(existing)} finished packs; pass "
                "resume=True (--resume) to keep them and run only the missing ones, or "
                "remove the folder")
        remove_stale_temps(out)
        for pattern in ("*.part", f"*{TMP_SUFFIX}"):     # the parts: this study's only
            for stale in self.folder.glob(pattern):
                stale.unlink()
        todo = _triage(self.tasks, self.folder, self.emit) if existing else self.tasks
        self.done.update({t.name for t in self.tasks} - {t.name for t in todo})
        return todo

    def deliver(self, task: Task, ds: xr.Dataset) -> None:
        with self.stop.shielded():
            write_part(ds, task.part, fingerprint(task.scene_toml, task.seed, task.spawn_key))
            self.done.add(task.name)
        if self.bar is not None:
            with contextlib.suppress(OSError):     # a closed terminal: the study goes on
                self.bar.update(1)
                self.bar.set_postfix_str(f"last phi = {float(ds['phi'].values):.4f}")

    def execute(self, todo: list[Task], workers: int, scheduler: Any, retries: int) -> None:
        """Run ``todo``; a second signal stops at once (raises in the handler only where
        the packs run in this process: the pool and Dask loops raise at their next
        look, and part writes are shielded)."""
        if self.stop.requested:
            raise self.stopped(self.stop.how)
        self.folder.mkdir(parents=True, exist_ok=True)
        self.bar = _progress(len(self.tasks), len(self.done))
        self.stop.raise_second = scheduler is None and workers <= 1
        try:
            outcome = _execute(todo, workers, scheduler, retries, self.stop, self.deliver,
                               self.emit)
        except SchedulerLost as exc:
            raise PypackError(f"{exc}: {len(self.done)} of {len(self.tasks)} packs are "
                              f"finished and kept in {self.folder}; resume with: "
                              f"{self.command}") from None
        finally:
            self.stop.raise_second = False
            if self.bar is not None:
                with contextlib.suppress(OSError):
                    self.bar.close()
            self.bar = None
        if self.stop.requested:
            raise self.stopped(self.stop.how)
        if outcome.failures:
            raise PypackError(
                f"{len(outcome.failures)} of {len(todo)} packs failed ({len(self.done)} "
                f"finished packs are kept in {self.folder}; fix the cause and rerun with "
                f"--resume). First failure: {outcome.failures[0]}")

    def finish(self, out: str | os.PathLike[str]) -> xr.Dataset:
        """Combine, write and read back the ensemble. From here on no signal raises inside
        netCDF I/O (an exception there can leave the library's lock held: a hang): the
        combine looks between two parts, and the final write, once begun, is finished."""
        stop = self.stop
        try:
            ensemble = combine(self.study, self.tasks, should_stop=lambda: stop.requested)
        except RunInterrupted:
            raise self.stopped(f"{stop.how} while the finished packs were combined") from None
        if stop.requested:
            raise self.stopped(f"{stop.how} before the ensemble was written")
        write_dataset(ensemble, out)
        result = open_study(out)
        if stop.requested:
            self.emit(f"{stop.how} while the ensemble was written; it is complete: {out}")
        return result


def _execute(todo: list[Task], workers: int, scheduler: Any, retries: int, stop: Stop,
             deliver: Callable[[Task, xr.Dataset], None],
             log: Callable[[str], None]) -> Outcome:
    if not todo:
        return Outcome()
    if scheduler is not None:
        return run_dask(todo, scheduler, stop, deliver, log)
    if workers <= 1:
        return run_serial(todo, stop, deliver, log)
    return run_pool(todo, workers, retries, stop, deliver, log)


def open_study(path: str | os.PathLike[str]) -> xr.Dataset:
    """Read a study ensemble written by :func:`run_study` (loaded into memory, every
    checksum verified); a ParameterError naming the file if it is not one."""
    return open_pypack_dataset(path, "study")
