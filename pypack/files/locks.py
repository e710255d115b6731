"""The lock that keeps a second pypack process out of an output file while one writes it.

``OUT.lock`` (:func:`lock_path`) is held with an exclusive ``flock`` by the process that
writes ``OUT`` (``pypack pack -o OUT``, ``pypack study -o OUT``) for the whole run, and
records, as JSON, who holds it: the command, pid, host, process creation time and start
time. A second process asking for the lock is refused with a message that names the
holder. The kernel drops a ``flock`` when its holder dies, so a lock file left by a
killed process does not block: its record is checked (the pid still runs and is the same
process) and the lock is taken over, with a message to the log. A record from another
host cannot be checked and is kept: the message says to remove the file if that process
is no longer running.

The lock guards against two pypack runs writing the same output; it does not make writes
safe (every write is atomic anyway, see :func:`pypack.files.durable.write_dataset`), it keeps one
run's result from silently replacing the other's.
"""

from __future__ import annotations

import datetime as _dt
import fcntl
import json
import os
import socket
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any, Self

import psutil

from ..errors import ParameterError, PypackError

#: The command a holder record without one was written by (older locks were a study's).
DEFAULT_COMMAND = "pypack study"


def lock_path(out: str | os.PathLike[str]) -> Path:
    """The lock file of the output ``out``: ``out.lock`` beside it."""
    out = Path(out)
    return out.with_name(out.name + ".lock")


def holder_alive(holder: dict[str, Any]) -> bool:
    """Whether the process recorded in a lock of this host still runs and is the one that
    took it (same pid and creation time, so a reused pid does not count). A zombie (a
    killed writer its parent has not reaped yet, as when ``mpiexec`` dies with its
    ranks) runs no more."""
    try:
        proc = psutil.Process(int(holder["pid"]))
        same = abs(proc.create_time() - float(holder.get("create_time", 0.0))) < 1.0
        return same and proc.status() != psutil.STATUS_ZOMBIE
    except (psutil.Error, KeyError, TypeError, ValueError):
        return False


def describe_holder(holder: dict[str, Any]) -> tuple[str, str]:
    """What holds a lock, in words: ``("study", "pid 12 on host h, started T")`` for a
    study, ``("pypack process", "pypack pack, pid 12 on host h, started T")`` for any
    other command."""
    where = (f"pid {holder.get('pid', '?')} on host {holder.get('host', '?')}, started "
             f"{holder.get('started', '?')}")
    command = str(holder.get("command") or DEFAULT_COMMAND)
    if command == "pypack study":
        return "study", where
    return "pypack process", f"{command}, {where}"


def read_holder(fd: int) -> dict[str, Any]:
    """The holder record in the open lock file ``fd``: ``{}`` if the file is empty,
    ``{"unreadable": True}`` if it is not a JSON object."""
    raw = os.pread(fd, 4096, 0)
    if not raw.strip():
        return {}
    try:
        data = json.loads(raw)
    except ValueError:
        return {"unreadable": True}
    return data if isinstance(data, dict) else {"unreadable": True}


def _held_record(fd: int, wait: float = 0.5) -> dict[str, Any]:
    """The record of a lock another process holds; it writes the record just after taking
    the lock, so an empty one is read again for up to ``wait`` seconds."""
    deadline = time.monotonic() + wait
    holder = read_holder(fd)
    while (not holder or holder.get("unreadable")) and time.monotonic() < deadline:
        time.sleep(0.02)
        holder = read_holder(fd)
    return holder


class OutputLock:
    """``OUT.lock``, held while this process writes the output ``OUT``.

    Use it as a context manager: entering takes the lock (or raises), leaving releases it
    and removes the lock file, also when the block raises.

    Parameters
    ----------
    out : the output file the lock guards
    log : called with a one-line message when a stale lock is taken over
    command : the command holding the lock, recorded in the lock file and named to a
        process that is refused (e.g. ``"pypack pack"``)

    Raises
    ------
    ParameterError
        On entering, when another live process holds the lock, naming the output and the
        holder's command, pid, host and start time (and, for a holder on another host,
        the lock file to remove if it is no longer running).
    """

    def __init__(self, out: str | os.PathLike[str], log: Callable[[str], None],
                 command: str = DEFAULT_COMMAND) -> None:
        self.out = Path(out)
        self.path = lock_path(out)
        self.log = log
        self.command = command
        self.fd: int | None = None

    @property
    def held(self) -> bool:
        """Whether this object holds the lock now."""
        return self.fd is not None

    def _refuse(self, holder: dict[str, Any], why: str = "") -> ParameterError:
        noun, details = describe_holder(holder)
        return ParameterError(f"{self.out} is being written by another {noun} ({details}){why}; "
                              "wait for it to finish, or use another output")

    def _record(self) -> dict[str, Any]:
        return {"command": self.command, "pid": os.getpid(), "host": socket.gethostname(),
                "create_time": psutil.Process().create_time(),
                "started": _dt.datetime.now(_dt.UTC).strftime("%Y-%m-%dT%H:%M:%SZ")}

    def acquire(self) -> None:
        """Take the lock (see the class); a no-op if this object holds it already."""
        if self.fd is not None:
            return
        self.path.parent.mkdir(parents=True, exist_ok=True)
        me = self._record()
        for _ in range(10):
            fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
            try:
                try:
                    fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
                except BlockingIOError:
                    raise self._refuse(_held_record(fd)) from None
                try:
                    same = os.fstat(fd).st_ino == os.stat(self.path).st_ino
                except FileNotFoundError:
                    same = False
                if not same:          # released and removed by its holder meanwhile: again
                    os.close(fd)
                    continue
                self._take_over(read_holder(fd), me["host"])
                os.ftruncate(fd, 0)
                os.pwrite(fd, json.dumps(me).encode(), 0)
                os.fsync(fd)
            except BaseException:
                os.close(fd)
                raise
            self.fd = fd
            return
        raise PypackError(f"could not take the lock {self.path}: it kept being replaced")

    def _take_over(self, holder: dict[str, Any], host: str) -> None:
        """Check the record of a lock file nobody holds with flock: refuse if its process
        may still run, else log the takeover."""
        if holder.get("unreadable"):
            self.log(f"took over the lock {self.path}, which held no readable holder")
        elif holder:
            if holder.get("host") != host:
                raise self._refuse(holder, f"; if it is no longer running, remove {self.path}")
            if holder_alive(holder):
                raise self._refuse(holder)
            noun, details = describe_holder(holder)
            self.log(f"took over the lock {self.path} of a {noun} that is no longer running "
                     f"({details})")

    def release(self) -> None:
        """Remove the lock file (if it is still ours) and drop the lock; a no-op if this
        object does not hold it."""
        if self.fd is None:
            return
        try:
            if os.fstat(self.fd).st_ino == os.stat(self.path).st_ino:
                os.unlink(self.path)
        except FileNotFoundError:
            pass
        finally:
            os.close(self.fd)
            self.fd = None

    def __enter__(self) -> Self:
        self.acquire()
        return self

    def __exit__(self, *exc: object) -> None:
        self.release()
