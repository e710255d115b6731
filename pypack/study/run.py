"""Running a study: which packs are still to do, the runner that makes them (serial,
local processes or Dask), their part files, and the combine into the ensemble."""

from __future__ import annotations

import contextlib
import os
import signal
import sys
import warnings
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import xarray as xr

from ..errors import ParameterError, PypackError, RunInterrupted
from ..files.cf import to_cf
from ..files.durable import remove_stale_temps, write_dataset
from ..files.schema import open_pypack_dataset
from ..native.threads import usable_cores as available_cores
from .dask_executor import SchedulerLost, run_dask
from .ensemble import combine
from .executors import Outcome, Stop, Task, interrupts, run_pool, run_serial
from .parts import TMP_SUFFIX, StudyLock, check_part, fingerprint, parts_dir, write_part
from .plan import Study, plan
from .resume import resume_command


def _progress(total: int, initial: int) -> Any:
    if not sys.stderr.isatty():
        return None
    from tqdm import tqdm
    return tqdm(total=total, initial=initial, unit="pack", desc="study", file=sys.stderr)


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
              confirm: Callable[[list[Task]], None] | None = None,
              progress: bool = True,
              on_pack: Callable[[Task, xr.Dataset], None] | None = None) -> xr.Dataset:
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
    progress : show a progress bar on stderr when it is a terminal
    on_pack : called with each task and its pack's dataset once its part file is written
        (e.g. to print a line per pack)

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
    run = _Run(study, tasks, parts_dir(out), command, log, Stop(raise_second=False),
               progress=progress, on_pack=on_pack)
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
    progress: bool = True
    on_pack: Callable[[Task, xr.Dataset], None] | None = None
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
        if self.on_pack is not None:
            self.on_pack(task, ds)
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
        self.bar = _progress(len(self.tasks), len(self.done)) if self.progress else None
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
        write_dataset(to_cf(ensemble), out)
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
