"""The Dask executor of study tasks: the same tasks as the local executors
(:mod:`pypack.study.executors`), run on a Dask distributed cluster whose workers return each
pack to this client, which writes it. A worker that dies is the scheduler's to retry; a
scheduler that goes away ends the run with :class:`SchedulerLost` at once.
"""

from __future__ import annotations

import json
import logging
import time
import uuid
from collections.abc import Callable, Iterator
from concurrent.futures import CancelledError
from contextlib import contextmanager, nullcontext
from typing import Any

import xarray as xr

from .._version import __version__
from ..errors import PypackError
from .executors import (
    POLL,
    Deliver,
    Log,
    Outcome,
    Stop,
    Task,
    attempt,
    stopping_message,
    take_outcome,
)

#: Times a Dask task that ends lost or cancelled (not finished, not failed) is submitted
#: again before it counts as failed.
DASK_RESUBMITS = 2
#: How long a Dask client tries to reach its scheduler.
CONNECT_TIMEOUT = "30s"
#: How long (s) a failed call to the cluster waits for the client to notice that its
#: scheduler is gone (the client does within milliseconds of the connection breaking).
LOST_GRACE = 5.0
#: Bound (s) on closing the Dask client the study opened.
CLOSE_TIMEOUT = 10
#: The reason a Dask client gives the futures it cancels when it loses its scheduler.
CONNECTION_LOST = "scheduler-connection-lost"


class SchedulerLost(PypackError):
    """The Dask scheduler of a study went away: killed, stopped or unreachable
    (``address``, also in the message). Its client cancels every task it had; the packs
    already delivered are kept."""

    def __init__(self, address: str) -> None:
        super().__init__(f"lost the Dask scheduler at {address}")
        self.address = address

    def __reduce__(self) -> tuple[Any, ...]:
        return type(self), (self.address,)


def _pack_version(ds: xr.Dataset) -> str:
    """The pypack version that generated the pack dataset ``ds``."""
    try:
        return str(json.loads(ds.attrs["info_json"]).get("version", "?"))
    except (KeyError, TypeError, ValueError):
        return "?"


def dask_task(task: Task, stop_event: str) -> tuple[str, Any, list[str]]:
    """The task as a Dask worker runs it: its outcome (see :func:`attempt`) goes back to
    the client; ``stop_event`` names a ``distributed.Event`` set on the first Ctrl-C."""
    from distributed import Event

    event = Event(stop_event)
    last = [0.0, False]

    def should_stop() -> bool:            # ask the scheduler at most every POLL seconds
        now = time.monotonic()
        if now - last[0] >= POLL:
            try:
                last[1] = bool(event.is_set())
            except Exception:             # no answer: keep going
                last[1] = False
            last[0] = now
        return bool(last[1])

    if should_stop():
        return "interrupted", None, []
    return attempt(task, should_stop)


def _scheduler_address(client: Any, scheduler: Any) -> str:
    """The address of the client's scheduler, as distributed spells it (tcp://host:port)."""
    try:
        return str(client.scheduler.address)
    except AttributeError:
        return str(scheduler)


def _local_writes() -> Any:
    """A block whose netCDF writes lock in this process only. While a Dask client is the
    default scheduler (as a study's is: distributed.wait needs it), xarray writes every
    file under a ``distributed.Lock`` held on the scheduler: a part written as the
    scheduler goes away would wait for it CONNECT_TIMEOUT, then fail."""
    import dask

    return dask.config.set(scheduler="sync")


def _distributed_loggers() -> list[logging.Logger]:
    """The loggers of distributed and of its modules imported so far."""
    return [logging.getLogger("distributed")] + [
        lg for name, lg in list(logging.Logger.manager.loggerDict.items())
        if name.startswith("distributed.") and isinstance(lg, logging.Logger)]


class _NoInfoTracebacks(logging.Filter):
    """Drops the records below WARNING that carry a traceback: how distributed logs a
    comm that broke (e.g. "Batched Comm Closed" at INFO), which run_dask reports."""

    def filter(self, record: logging.LogRecord) -> bool:
        return record.levelno >= logging.WARNING or not record.exc_info


def _hush_broken_comms() -> Callable[[], None]:
    """Filter every distributed logger with _NoInfoTracebacks; returns the undo."""
    loggers, hush = _distributed_loggers(), _NoInfoTracebacks()
    for lg in loggers:
        lg.addFilter(hush)

    def undo() -> None:
        for lg in loggers:
            lg.removeFilter(hush)

    return undo


@contextmanager
def _silenced() -> Iterator[None]:
    """Silence distributed's loggers for the block: closing a client whose scheduler is
    gone cancels its reconnection, which distributed logs as an error with a
    traceback."""
    loggers = _distributed_loggers()
    before = [lg.disabled for lg in loggers]
    for lg in loggers:
        lg.disabled = True
    try:
        yield
    finally:
        for lg, was in zip(loggers, before, strict=True):
            lg.disabled = was


def run_dask(tasks: list[Task], scheduler: Any, stop: Stop, deliver: Deliver,
             log: Log) -> Outcome:
    """Run the tasks on the Dask cluster ``scheduler`` (an address or a Client). A task
    whose worker dies is run again by the scheduler (``distributed.scheduler.allowed-
    failures`` times, default 3), then fails with KilledWorker and is counted failed; a
    task cancelled or lost while the scheduler lives is submitted again. A scheduler
    that goes away raises :class:`SchedulerLost` as soon as the client sees its
    connection break (at once when the scheduler's process ends; after the TCP timeout,
    ``distributed.comm.timeouts.tcp``, when its machine or network does)."""
    from distributed import Client, Event, KilledWorker
    from distributed import wait as dask_wait
    from distributed.client import ClosedClientError

    own = not isinstance(scheduler, Client)
    try:
        client = Client(scheduler, timeout=CONNECT_TIMEOUT) if own else scheduler
    except (OSError, TimeoutError, ValueError) as exc:
        raise PypackError(f"cannot reach the Dask scheduler at {scheduler!r} within "
                          f"{CONNECT_TIMEOUT}: {exc}") from None
    address = _scheduler_address(client, scheduler)
    out = Outcome()
    name = f"pypack-stop-{uuid.uuid4().hex}"
    futures: dict[Any, Task] = {}
    resubmits: dict[str, int] = {}
    lost = False

    def gone(grace: float = 0.0) -> bool:
        """Whether the client has lost its scheduler, given up to ``grace`` s to notice.
        A client leaves "running" the moment its stream to the scheduler breaks: it then
        cancels every future (reason CONNECTION_LOST) and tries to reconnect for
        CONNECT_TIMEOUT, buffering whatever is submitted meanwhile (it never runs)."""
        deadline = time.monotonic() + grace
        while client.status == "running":
            if time.monotonic() >= deadline:
                return False
            time.sleep(0.02)
        return True

    @contextmanager
    def talking() -> Iterator[None]:
        """Around a call to the cluster: the errors of a broken connection to the
        scheduler (a comm error, a future the client cancelled on seeing it break, a
        closed client) raise SchedulerLost once the client has seen it break."""
        try:
            yield
        except CancelledError as exc:  # the client cancels before it could reconnect
            if getattr(exc, "reason", None) == CONNECTION_LOST or gone():
                raise SchedulerLost(address) from None
            raise
        except (OSError, ClosedClientError):    # may come before the client notices
            if gone(LOST_GRACE):
                raise SchedulerLost(address) from None
            raise

    def submit(task: Task) -> None:
        with talking():
            fut = client.submit(dask_task, task, name, pure=False,
                                key=f"pypack-{task.name}-{uuid.uuid4().hex}")
        futures[fut] = task
        pending.add(fut)

    pending: set[Any] = set()
    unhush = _hush_broken_comms()
    try:
        event = Event(name, client=client)
        for t in tasks:
            submit(t)
        while pending:
            if stop.presses > 1:
                raise KeyboardInterrupt
            if gone():               # also before the first result: submits are buffered
                raise SchedulerLost(address)
            if stop.requested and not stop.told:
                stop.told = True
                log(stopping_message(None))
                with talking():
                    event.set()
            reasons: dict[Any, str] = {}
            try:
                done, pending = dask_wait(pending, timeout=POLL, return_when="FIRST_COMPLETED")
            except TimeoutError:
                continue
            except CancelledError as exc:
                # distributed raises this when a future it would return is cancelled
                # (since mid-2024 a FuturesCancelledError that gives each one's reason):
                # by the client on losing the scheduler, or by the cluster while it lives.
                reasons = {e.key: e.reason for g in getattr(exc, "error_groups", ())
                           for e in g.errors}
                if CONNECTION_LOST in reasons.values() or gone():
                    raise SchedulerLost(address) from None
                done = {f for f in pending if f.status != "pending"}
                pending = pending - done
            for fut in done:
                if stop.presses > 1:
                    raise KeyboardInterrupt
                task = futures[fut]
                if fut.status == "error":
                    with talking():
                        exc = fut.exception()
                    if isinstance(exc, KilledWorker):
                        out.failures.append(f"{task.name}: its worker died too often "
                                            f"({exc})")
                        continue
                    raise PypackError(f"pack {task.name} failed on its Dask worker: "
                                      f"{type(exc).__name__}: {exc} (is pypack "
                                      f"{__version__} installed there?)") from exc
                result = None
                if fut.status == "finished":
                    try:
                        with talking():
                            result = fut.result()
                    except CancelledError:       # by the cluster, the scheduler alive
                        pass
                if result is None:
                    # Lost or cancelled by the cluster (e.g. its worker was killed while
                    # the result moved): submit it again, then count it failed; never drop
                    # it silently (the study would end with the pack missing). Not when
                    # the client cancelled it on losing the scheduler: nothing runs then.
                    if gone() or reasons.get(fut.key) == CONNECTION_LOST:
                        raise SchedulerLost(address)
                    again = resubmits[task.name] = resubmits.get(task.name, 0) + 1
                    if again <= DASK_RESUBMITS:
                        log(f"pack {task.name}: its Dask task ended {fut.status}; "
                            f"submitting it again ({again} of {DASK_RESUBMITS})")
                        submit(task)
                    else:
                        out.failures.append(f"{task.name}: its Dask task ended "
                                            f"{fut.status} {again} times")
                    continue
                kind, payload, notes = result
                if kind == "done" and (v := _pack_version(payload)) != __version__:
                    out.failures.append(f"{task.name}: its Dask worker runs pypack {v}, this "
                                        f"client {__version__}; install the same version on "
                                        "every machine")
                else:
                    with _local_writes():
                        take_outcome(out, deliver, task, kind, payload, "on its Dask worker", notes,
                              log)
                with talking():
                    fut.release()
    except SchedulerLost:
        lost = True                  # its futures are cancelled already: nothing to cancel
        raise
    except BaseException:
        try:
            client.cancel(list(futures), force=True)
        except Exception:            # a client that lost its scheduler: the error stands
            pass
        raise
    finally:
        try:
            if own:
                lost = lost or gone()
                with _silenced() if lost else nullcontext():
                    try:
                        client.close(timeout=CLOSE_TIMEOUT)
                    except Exception:
                        if not lost:
                            raise
        finally:
            unhush()
    return out


