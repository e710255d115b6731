"""Executors of study tasks: in this process or a pool of local worker processes (a Dask
cluster: :mod:`pypack.study.dask_executor`, on the same tasks, outcomes and stop request).

Every executor runs :func:`make_pack` for each task and hands the finished pack's dataset
to the caller's ``deliver`` (which writes the part file): workers never write files and
need no shared disk. A task whose worker dies is run again, up to a limit, then counted
as failed while the rest of the study goes on. On the first Ctrl-C, SIGTERM or SIGHUP (see
:class:`Stop`) no new pack starts and the running ones end at their next stage boundary;
the second raises :class:`KeyboardInterrupt` at once. Warnings a pack raises in its worker
come back with its outcome and are logged as one line naming the pack and its cell.
"""

from __future__ import annotations

import ctypes
import json
import os
import signal
import sys
import threading
import time
import traceback
import warnings
from collections import deque
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from multiprocessing import get_context
from multiprocessing.connection import Connection, wait
from typing import Any

import numpy as np
import xarray as xr

from ..analysis.measures import pack_measures
from ..errors import PypackError, RunInterrupted
from ..packing.generate import generate
from ..scene.container import Scene

Deliver = Callable[["Task", xr.Dataset], None]
Log = Callable[[str], None]
#: How often (s) the parent looks at the stop request and a worker at its parent.
POLL = 0.2
#: The signals that stop a run as one Ctrl-C does: what a terminal (INT, HUP), a batch
#: system, systemd or `timeout` (TERM) sends.
STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)


@dataclass(frozen=True)
class Task:
    """One pack to generate: picklable, self-contained. ``part`` is the file the client
    writes the result to; a worker does not use it."""

    cell_index: tuple[int, ...]
    pack: int
    scene_toml: str
    seed: int
    part: str
    threads: int
    where: str = ""          # the cell's labels in words, for messages

    @property
    def spawn_key(self) -> tuple[int, ...]:
        return (*self.cell_index, self.pack)

    @property
    def name(self) -> str:
        return os.path.basename(self.part).removesuffix(".nc")


@dataclass
class Stop:
    """The stop request of a run: set by :func:`interrupts` on the first stop signal
    (SIGINT, SIGTERM or SIGHUP), whose number ``signum`` keeps. With ``raise_second`` the
    second raises KeyboardInterrupt in the signal handler (a pack running in this
    process); without, the executor raises it at its next look (the local pool, which
    must not be interrupted while it spawns a worker, Dask, whose client must not be
    interrupted inside its own calls, and the combine, which reads and writes netCDF)."""

    raise_second: bool = True
    requested: bool = False
    told: bool = False      # the executor has passed the request on
    presses: int = 0
    signum: int = signal.SIGINT

    @contextmanager
    def shielded(self) -> Iterator[Stop]:
        """No signal raises inside the block (netCDF I/O: an exception raised there can
        leave the library's lock held, a hang); a second signal that came meanwhile
        raises KeyboardInterrupt at its end, where it would have raised."""
        before, self.raise_second = self.raise_second, False
        try:
            yield self
        finally:
            self.raise_second = before
        if before and self.presses > 1:
            raise KeyboardInterrupt

    @property
    def how(self) -> str:
        """"interrupted" (Ctrl-C) or "interrupted by SIGTERM" / "by SIGHUP"."""
        if self.signum == signal.SIGINT:
            return "interrupted"
        return f"interrupted by {signal.Signals(self.signum).name}"


@dataclass
class Outcome:
    """What an executor did: failures as "pack: message" lines."""

    failures: list[str] = field(default_factory=list)


def make_pack(task: Task, should_stop: Callable[[], bool] | None = None) -> xr.Dataset:
    """Generate the pack of ``task`` and return its dataset with the structure measures
    (``measures_json``), ``cell_index`` and ``pack`` attributes."""
    scene = Scene.from_toml_text(task.scene_toml)
    seed = np.random.SeedSequence(task.seed, spawn_key=task.spawn_key)
    # The study as a whole is the caller's to confirm (pypack study --yes), not each pack.
    pack = generate(scene, seed=seed, threads=task.threads, should_stop=should_stop, yes=True)
    ds = pack.to_dataset()
    ds.attrs["measures_json"] = json.dumps(pack_measures(pack))
    ds.attrs["cell_index"] = json.dumps(list(task.cell_index))
    ds.attrs["pack"] = task.pack
    return ds


def attempt(task: Task, should_stop: Callable[[], bool]) -> tuple[str, Any, list[str]]:
    """(kind, payload, warnings): ("done", dataset), ("interrupted", None), ("failed",
    message) or ("error", text), with the messages of the warnings the pack raised."""
    with warnings.catch_warnings(record=True) as caught:     # the caller's filters apply
        try:
            kind, payload = "done", make_pack(task, should_stop)
        except RunInterrupted:
            kind, payload = "interrupted", None
        except PypackError as exc:
            kind, payload = "failed", str(exc)
        except Exception as exc:      # a bug: sent back with its traceback
            kind, payload = "error", "".join(traceback.format_exception(exc))
    notes = list(dict.fromkeys(str(w.message) for w in caught))
    return kind, payload, notes


@contextmanager
def interrupts(stop: Stop) -> Iterator[Stop]:
    """Handle SIGINT, SIGTERM and SIGHUP while the block runs (main thread only): the
    first sets ``stop.requested`` (and ``stop.signum``), the second raises
    KeyboardInterrupt where ``stop.raise_second`` allows it. An ignored signal (e.g.
    SIGHUP under nohup) stays ignored."""

    def handler(signum: int, frame: Any) -> None:
        if not stop.requested:
            stop.signum = signum
        stop.presses += 1
        stop.requested = True
        if stop.presses > 1 and stop.raise_second:
            raise KeyboardInterrupt

    previous: dict[int, Any] = {}
    try:
        for sig in STOP_SIGNALS:
            if sig == signal.SIGINT or signal.getsignal(sig) is not signal.SIG_IGN:
                previous[sig] = signal.signal(sig, handler)
    except ValueError:            # not the main thread: no signals here
        yield stop
        return
    try:
        yield stop
    finally:
        for sig, old in previous.items():
            signal.signal(sig, old)


def stopping_message(running: int | None) -> str:
    what = ("no pack is running" if running == 0 else
            f"{'the' if running is None else running} running pack"
            f"{'' if running == 1 else 's'} stop{'s' if running == 1 else ''} at the next "
            "stage boundary")
    return f"interrupt: no new pack starts; {what} (Ctrl-C again to stop at once)"


# --- in this process -----------------------------------------------------------------

def run_serial(tasks: list[Task], stop: Stop, deliver: Deliver, log: Log) -> Outcome:
    """Run the tasks one after the other in this process."""
    out = Outcome()
    for task in tasks:
        if stop.requested:
            break
        kind, payload, notes = attempt(task, lambda: stop.requested)
        take_outcome(out, deliver, task, kind, payload, "in this process", notes, log)
    if stop.requested:
        log("interrupt: the running pack stopped at its stage boundary; no new pack starts")
    return out


# --- local worker processes ----------------------------------------------------------

def _die_with_parent(parent: int) -> None:
    """End this worker when its parent goes: PR_SET_PDEATHSIG on Linux, and everywhere a
    thread that watches the parent pid."""
    if sys.platform.startswith("linux"):
        try:
            ctypes.CDLL(None, use_errno=True).prctl(1, signal.SIGKILL)   # PR_SET_PDEATHSIG
        except (OSError, AttributeError):
            pass
    if os.getppid() != parent:
        os._exit(1)

    def watch() -> None:
        while os.getppid() == parent:
            time.sleep(POLL)
        os._exit(1)

    threading.Thread(target=watch, name="pypack-parent-watch", daemon=True).start()


def worker_main(conn: Connection, parent: int) -> None:
    """Loop of a local worker process: receive a task, send back its outcome. A message
    that arrives while a pack runs asks it to stop at its next stage boundary; ``None``
    (or a closed pipe) ends the worker. The stop signals are ignored: the parent, which
    a terminal or a batch system signals too, decides; the worker dies with it."""
    for sig in STOP_SIGNALS:
        signal.signal(sig, signal.SIG_IGN)
    signal.pthread_sigmask(signal.SIG_UNBLOCK, STOP_SIGNALS)   # blocked by the parent
    _die_with_parent(parent)
    conn.send(("ready", os.getpid()))
    while True:
        try:
            msg = conn.recv()
        except (EOFError, OSError):
            return
        if msg is None:
            return
        if isinstance(msg, Task):
            conn.send(attempt(msg, conn.poll))


@dataclass
class _Worker:
    proc: Any
    conn: Connection
    task: Task | None = None
    ready: bool = False           # it has started (imported pypack) and said so


#: Workers in a row that die before they are ready end the study: they cannot start.
START_FAILURES = 3


def _start_worker(ctx: Any) -> _Worker:
    parent_end, child_end = ctx.Pipe()
    proc = ctx.Process(target=worker_main, args=(child_end, os.getpid()), daemon=True,
                       name="pypack-worker")
    # The stop signals are blocked while the child starts: the child inherits the mask
    # (it unblocks them once it ignores them), so a signal to the whole process group
    # cannot kill a worker that is starting, and this process receives its own copy as
    # soon as the child is started.
    blocked = signal.pthread_sigmask(signal.SIG_BLOCK, STOP_SIGNALS)
    try:
        proc.start()
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, blocked)
    child_end.close()
    return _Worker(proc, parent_end)


def _stop_workers(workers: list[_Worker], at_once: bool) -> None:
    for w in workers:
        if at_once:
            w.proc.kill()
        elif not w.conn.closed:
            try:
                w.conn.send(None)
            except OSError:
                pass
    deadline = time.monotonic() + 5.0
    for w in workers:
        w.proc.join(max(0.0, deadline - time.monotonic()))
        if w.proc.is_alive():
            w.proc.kill()
            w.proc.join(5.0)
        w.conn.close()


def _how(code: int | None) -> str:
    return f"killed by {signal.Signals(-code).name}" if code and code < 0 else \
        f"exit status {code}"


def run_pool(tasks: list[Task], workers: int, retries: int, stop: Stop, deliver: Deliver,
             log: Log) -> Outcome:
    """Run the tasks in ``workers`` local processes ("spawn"), one task per worker at a
    time. A worker that dies in a pack is replaced and the pack run again up to
    ``retries`` times; workers that die before they start end the study."""
    out = Outcome()
    queue = deque(tasks)
    deaths: dict[str, int] = {}
    start_failures = 0
    ctx = get_context("spawn")
    pool = [_start_worker(ctx) for _ in range(min(workers, len(queue)))]
    at_once = True

    def handle(w: _Worker, kind: str, payload: Any, notes: list[str] | None = None) -> None:
        nonlocal start_failures
        if kind == "ready":
            w.ready, start_failures = True, 0
            return
        task, w.task = w.task, None
        if task is None:
            return
        take_outcome(out, deliver, task, kind, payload, "in its worker", notes or [], log)

    def died(w: _Worker) -> None:
        nonlocal start_failures
        w.conn.close()
        task, w.task = w.task, None
        how = _how(w.proc.exitcode)
        if not w.ready:                       # never started: its task never ran
            start_failures += 1
            if start_failures >= START_FAILURES:
                raise PypackError(
                    f"{start_failures} worker processes in a row ended ({how}) before they "
                    "could start; their error is printed above. A script that runs a study "
                    "with workers > 1 needs the `if __name__ == \"__main__\":` guard")
            if task is not None and not stop.requested:
                queue.appendleft(task)
            return
        if task is None:
            return
        n = deaths[task.name] = deaths.get(task.name, 0) + 1
        if n <= retries and not stop.requested:
            log(f"worker of pack {task.name} died ({how}); running it again "
                f"(retry {n} of {retries})")
            queue.appendleft(task)
        else:
            out.failures.append(f"{task.name}: its worker process died ({how}) "
                                f"{n} time{'s' if n > 1 else ''}")

    try:
        while True:
            # A second Ctrl-C ends the study here, between steps of this loop, not inside
            # whatever the signal lands in: raised while a worker is being spawned, it
            # would leave a child that waits for its start data and a parent that waits
            # for the child at exit.
            if stop.presses > 1:
                raise KeyboardInterrupt
            if stop.requested and not stop.told:
                stop.told = True
                queue.clear()
                busy = [w for w in pool if w.task is not None]
                log(stopping_message(len(busy)))
                for w in busy:
                    try:
                        w.conn.send("stop")
                    except OSError:                  # died: found out below
                        pass
            for i, w in enumerate(pool):
                if queue and w.conn.closed:          # its process died: start another
                    pool[i] = w = _start_worker(ctx)
                if w.task is None and queue and not w.conn.closed:
                    try:
                        w.conn.send(queue[0])
                        w.task = queue.popleft()
                    except OSError:                  # died idle: found out below
                        pass
            live = [w for w in pool if not w.conn.closed]
            if not any(w.task is not None for w in pool) and not queue:
                break
            wait([w.conn for w in live] + [w.proc.sentinel for w in live], timeout=POLL)
            for w in live:
                ended = False
                while True:
                    try:
                        if not w.conn.poll():
                            break
                        msg = w.conn.recv()
                    except (EOFError, OSError):      # the worker closed its end: it ended
                        ended = True
                        break
                    handle(w, *msg)
                if ended or not w.proc.is_alive():
                    w.proc.join(5.0)
                    died(w)
        at_once = False
    finally:
        _stop_workers(pool, at_once)
    return out


def take_outcome(out: Any, deliver: Any, task: Task, kind: str, payload: Any, where: str,
          notes: list[str], log: Log) -> None:
    """Take one task's outcome: its warnings are logged, one line each naming the pack
    and its cell; a finished pack is delivered, a failed one counted, and an unexpected
    error in the worker stops the study with its traceback."""
    for note in notes:
        cell = f" ({task.where})" if task.where else ""
        log(f"warning: pack {task.name}{cell}: {' '.join(note.split())}")
    if kind == "done":
        deliver(task, payload)
    elif kind == "failed":
        out.failures.append(f"{task.name}: {payload}")
    elif kind == "error":
        raise PypackError(f"pack {task.name} raised an unexpected error {where}:\n{payload}")
