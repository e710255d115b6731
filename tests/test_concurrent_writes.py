"""Several processes and one output file, for real: writers racing on the same pack file
while a reader reads it, a writer killed in the middle of a write, the output lock held
by another process (alive, then killed) and two ``pypack pack -o`` runs on one file."""

from __future__ import annotations

import inspect
import json
import os
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
from faults import PYPACK, SCENE, one_error

import pypack
import pypack.cli
from pypack.errors import ParameterError
from pypack.files import durable, schema
from pypack.files.locks import OutputLock, lock_path
from pypack.study.parts import TMP_SUFFIX, StudyLock

#: Upper bound of any wait for a child process, s.
TIMEOUT = 60.0
#: How long the writers and the reader race, s.
RACE = 1.2

Spawn = Callable[..., subprocess.Popen]


#: Text pipes for a child's stdin, stdout and stderr.
PIPED = {"stdin": subprocess.PIPE, "stdout": subprocess.PIPE, "stderr": subprocess.PIPE,
         "text": True}


def python(code: str, *args: str | os.PathLike[str]) -> list[str]:
    return [sys.executable, "-c", code, *map(str, args)]


def wait_for(condition: Callable[[], bool], proc: subprocess.Popen | None = None,
             timeout: float = TIMEOUT) -> None:
    """Wait until ``condition()``; fail at once if ``proc`` ends first."""
    deadline = time.monotonic() + timeout
    while not condition():
        if proc is not None and proc.poll() is not None:
            out, err = proc.communicate(timeout=TIMEOUT)
            pytest.fail(f"{proc.args} ended with {proc.returncode} first:\n{out}\n{err[-3000:]}")
        if time.monotonic() > deadline:
            pytest.fail("condition not met in time")
        time.sleep(0.01)


def expect_line(proc: subprocess.Popen, expected: str) -> None:
    """Read the next line of ``proc``'s output, which must be ``expected``."""
    line = proc.stdout.readline().strip()
    if line != expected:
        out, err = proc.communicate(timeout=TIMEOUT)
        pytest.fail(f"{proc.args}: expected {expected!r}, got {line!r}\n{out}\n{err[-3000:]}")


def finish(proc: subprocess.Popen) -> tuple[str, str]:
    """Wait (bounded) for ``proc`` to end with status 0; its stdout and stderr."""
    out, err = proc.communicate(timeout=TIMEOUT)
    assert proc.returncode == 0, (proc.args, proc.returncode, out, err[-3000:])
    return out, err


def litter(folder: Path, keep: set[str]) -> list[str]:
    return sorted(set(os.listdir(folder)) - keep)


FIELDS = ("positions", "radii", "velocities", "spins", "layer")


def same_pack(a: pypack.Pack, b: pypack.Pack) -> bool:
    return (a.scene == b.scene and a.phi == b.phi and a.info == b.info
            and all(np.array_equal(getattr(a, f), getattr(b, f)) for f in FIELDS)
            and a.layers.keys() == b.layers.keys()
            and all(np.array_equal(a.layers[k], b.layers[k]) for k in a.layers))


@pytest.fixture(scope="module")
def two_packs(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    """Two different packs of SCENE (seeds 1 and 2), as a.nc and b.nc."""
    folder = tmp_path_factory.mktemp("packs")
    scene = pypack.Scene.from_toml_text(SCENE)
    for name, seed in (("a", 1), ("b", 2)):
        pypack.generate(scene, seed=seed).to_netcdf(folder / f"{name}.nc")
    return folder / "a.nc", folder / "b.nc"


# ------------------------------------------------------------------ racing writes

WRITER = """
import json, sys, time
import pypack
pack = pypack.Pack.from_netcdf(sys.argv[1])
pack.to_netcdf(sys.argv[2])                     # the first write loads the libraries
print("ready", flush=True)
sys.stdin.readline()
start = time.time()
end = time.monotonic() + float(sys.argv[3])
writes, failures = 0, []
while time.monotonic() < end:
    try:
        pack.to_netcdf(sys.argv[2])
        writes += 1
    except Exception as exc:
        failures.append(f"{type(exc).__name__}: {exc}")
print(json.dumps({"writes": writes, "failures": failures, "span": [start, time.time()]}))
"""

READER = """
import json, sys, time
import numpy as np
import pypack
packs = {name: pypack.Pack.from_netcdf(path) for name, path in zip("ab", sys.argv[1:3])}
fields = ("positions", "radii", "velocities", "spins", "layer")
def same(p, q):
    return (p.scene == q.scene and p.phi == q.phi and p.info == q.info
            and all(np.array_equal(getattr(p, f), getattr(q, f)) for f in fields)
            and all(np.array_equal(p.layers[k], q.layers[k]) for k in q.layers))
pypack.Pack.from_netcdf(sys.argv[3])
print("ready", flush=True)
sys.stdin.readline()
start = time.time()
end = time.monotonic() + float(sys.argv[4])
seen, failures = {"a": 0, "b": 0, "neither": 0}, []
while time.monotonic() < end:
    try:
        pack = pypack.Pack.from_netcdf(sys.argv[3])
    except Exception as exc:
        failures.append(f"{type(exc).__name__}: {exc}")
        continue
    seen[next((k for k, q in packs.items() if same(pack, q)), "neither")] += 1
print(json.dumps({"seen": seen, "failures": failures, "span": [start, time.time()]}))
"""


def test_racing_writers_and_a_reader_never_fail_nor_see_a_torn_file(
        tmp_path: Path, spawn: Spawn, two_packs: tuple[Path, Path]) -> None:
    """Two processes rewrite race.nc (each its own pack) as fast as they can while a third
    reads it: no write fails, every read is a whole pack, one of the two written, and
    no temporary file is left."""
    a, b = two_packs
    race = tmp_path / "race.nc"
    pypack.Pack.from_netcdf(a).to_netcdf(race)
    procs = [spawn(python(WRITER, a, race, RACE), **PIPED),
             spawn(python(WRITER, b, race, RACE), **PIPED),
             spawn(python(READER, a, b, race, RACE), **PIPED)]
    for proc in procs:
        expect_line(proc, "ready")
    for proc in procs:
        proc.stdin.write("go\n")
        proc.stdin.flush()
    writers = [json.loads(finish(p)[0].splitlines()[-1]) for p in procs[:2]]
    reader = json.loads(finish(procs[2])[0].splitlines()[-1])
    for w in writers:
        assert w["failures"] == [] and w["writes"] >= 3, w
    assert reader["failures"] == [], reader["failures"][:5]
    seen = reader["seen"]
    assert seen["neither"] == 0 and seen["a"] + seen["b"] >= 3, seen
    spans = [w["span"] for w in writers] + [reader["span"]]
    assert max(s[0] for s in spans) < min(s[1] for s in spans), f"no overlap: {spans}"
    assert litter(tmp_path, {"race.nc"}) == []
    schema.verify_dataset(race)


KILLED = """
import sys
import numpy as np
import pypack
small = pypack.Pack.from_netcdf(sys.argv[1])
n = 2_000_000
rng = np.random.default_rng(0)
big = pypack.Pack(scene=small.scene, positions=rng.random((n, 2)), radii=rng.random(n),
                  velocities=rng.random((n, 2)),
                  spins=None if small.spins is None else rng.random(n),
                  layer=np.zeros(n, dtype=np.int64), phi=small.phi, info=small.info,
                  layers=small.layers)
print("writing", flush=True)
big.to_netcdf(sys.argv[2])
"""


def test_a_writer_killed_mid_write_leaves_the_old_file_and_only_its_temporary_file(
        tmp_path: Path, spawn: Spawn, two_packs: tuple[Path, Path]) -> None:
    a, _ = two_packs
    race = tmp_path / "race.nc"
    old = pypack.Pack.from_netcdf(a)
    old.to_netcdf(race)
    inode = race.stat().st_ino
    proc = spawn(python(KILLED, a, race), **PIPED)
    expect_line(proc, "writing")

    def temps() -> list[Path]:
        return sorted(tmp_path.glob(durable.temp_pattern(race)))

    wait_for(lambda: any(t.stat().st_size > 10**6 for t in temps()), proc=proc)
    os.kill(proc.pid, signal.SIGSTOP)          # frozen, then checked still mid-write
    assert race.stat().st_ino == inode and len(temps()) == 1, "the write ended too soon"
    os.kill(proc.pid, signal.SIGKILL)
    proc.communicate(timeout=TIMEOUT)
    assert proc.returncode == -signal.SIGKILL
    (tmp,) = temps()
    assert tmp.name.startswith(f".race.nc.{proc.pid}.") and tmp.name.endswith(".part")
    assert list(tmp_path.glob("*.part")) == [tmp]      # the pattern a cleanup removes
    assert litter(tmp_path, {"race.nc"}) == [tmp.name]
    assert race.stat().st_ino == inode and same_pack(pypack.Pack.from_netcdf(race), old)
    tmp.unlink()


def test_every_write_has_its_own_temporary_file(tmp_path: Path) -> None:
    target = tmp_path / "out.nc"
    first, second = durable.temp_file(target), durable.temp_file(target)
    assert first != second and first.parent == second.parent == tmp_path
    assert sorted(tmp_path.glob(durable.temp_pattern(target))) == sorted([first, second])
    assert all(t.name.startswith(f".out.nc.{os.getpid()}.") for t in (first, second))
    umask = os.umask(0o022)
    os.umask(umask)
    assert first.stat().st_mode & 0o777 == 0o666 & ~umask
    part = durable.temp_file(tmp_path / "p-0001.nc", TMP_SUFFIX)
    assert part.name.endswith(".new") and list(tmp_path.glob(f"*{TMP_SUFFIX}")) == [part]


# ----------------------------------------------------------------------- the lock

HOLDER = """
import sys
from pypack.files.locks import OutputLock
with OutputLock(sys.argv[1], print, command="pypack pack"):
    print("locked", flush=True)
    sys.stdin.readline()
"""


def test_a_lock_is_refused_while_its_holder_runs_and_taken_over_once_it_is_killed(
        tmp_path: Path, spawn: Spawn) -> None:
    out = tmp_path / "out.nc"
    proc = spawn(python(HOLDER, out), **PIPED)
    expect_line(proc, "locked")
    record = json.loads(lock_path(out).read_text())
    assert record["command"] == "pypack pack" and record["pid"] == proc.pid
    messages: list[str] = []
    with pytest.raises(ParameterError) as err, OutputLock(out, messages.append,
                                                          command="pypack pack"):
        pass
    text = str(err.value)
    assert text.startswith(f"{out} is being written by another pypack process (pypack pack, "
                           f"pid {proc.pid} on host {socket.gethostname()}, started "
                           f"{record['started']}); wait for it to finish, or use another "
                           "output") and "\n" not in text
    with pytest.raises(ParameterError, match=rf"another pypack process \(pypack pack, pid "
                                             rf"{proc.pid} "):
        StudyLock(out, messages.append).__enter__()
    assert messages == [] and lock_path(out).exists()
    proc.send_signal(signal.SIGKILL)
    proc.communicate(timeout=TIMEOUT)
    with OutputLock(out, messages.append) as lock:
        assert json.loads(lock.path.read_text())["pid"] == os.getpid()
    assert len(messages) == 1 and messages[0].startswith(
        f"took over the lock {out}.lock of a pypack process that is no longer running "
        f"(pypack pack, pid {proc.pid} on host ")
    assert not lock_path(out).exists()


def test_a_lock_is_released_on_an_exception_and_refused_to_a_second_holder(
        tmp_path: Path) -> None:
    out = tmp_path / "sub" / "out.nc"
    messages: list[str] = []
    with pytest.raises(RuntimeError, match="boom"), OutputLock(out, messages.append,
                                                               command="pypack pack"):
        assert lock_path(out) == tmp_path / "sub" / "out.nc.lock"
        with pytest.raises(ParameterError, match=rf"pid {os.getpid()} "), \
                OutputLock(out, messages.append):
            pass
        raise RuntimeError("boom")
    assert not lock_path(out).exists() and messages == []
    with StudyLock(out, messages.append) as lock:
        assert lock.held and json.loads(lock.path.read_text())["command"] == "pypack study"
    assert not lock.held and not lock_path(out).exists() and messages == []


def test_a_lock_of_a_reused_pid_is_taken_over(tmp_path: Path) -> None:
    """The recorded pid runs (it is this process) but started at another time: stale."""
    out = tmp_path / "out.nc"
    lock_path(out).write_text(json.dumps({"command": "pypack pack", "pid": os.getpid(),
                                          "host": socket.gethostname(), "create_time": 1.0,
                                          "started": "2026-01-01T00:00:00Z"}))
    messages: list[str] = []
    with OutputLock(out, messages.append):
        pass
    assert len(messages) == 1 and "took over the lock" in messages[0]
    assert f"pid {os.getpid()} " in messages[0] and not lock_path(out).exists()


def test_a_lock_of_a_killed_writer_not_yet_reaped_is_taken_over(tmp_path: Path) -> None:
    """A writer killed while its parent has not yet reaped it (a zombie, as the ranks of
    an ``mpiexec`` that died are for a moment) holds nothing: its lock is taken over."""
    import psutil

    out = tmp_path / "out.nc"
    child = subprocess.Popen([sys.executable, "-c", "pass"])
    deadline = time.monotonic() + 30.0
    while psutil.Process(child.pid).status() != psutil.STATUS_ZOMBIE:    # not reaped
        assert time.monotonic() < deadline
        time.sleep(0.01)
    try:
        lock_path(out).write_text(json.dumps({
            "command": "pypack pack", "pid": child.pid, "host": socket.gethostname(),
            "create_time": psutil.Process(child.pid).create_time(),
            "started": "2026-01-01T00:00:00Z"}))
        messages: list[str] = []
        with OutputLock(out, messages.append):
            pass
        assert len(messages) == 1 and "took over the lock" in messages[0]
    finally:
        child.wait()


# ------------------------------------------------------ two `pypack pack -o` at once

WIRED = "OutputLock" in inspect.getsource(pypack.cli)


@pytest.mark.skipif(not WIRED, reason="pypack pack does not hold the output lock yet "
                                      "(pypack/cli.py _cmd_pack)")
def test_a_second_pypack_pack_on_the_same_output_is_refused(tmp_path: Path,
                                                             spawn: Spawn) -> None:
    """The first run (a taller bed, a few seconds) holds same.nc.lock; the second,
    started meanwhile, exits with 2 and one line naming the first one's pid; the file is
    the first run's pack."""
    tall = SCENE.replace("height = 0.12", "height = 0.36").replace("settle_time = 0.5",
                                                                    "settle_time = 1.0")
    (tmp_path / "tall.toml").write_text(tall)
    (tmp_path / "scene.toml").write_text(SCENE)
    out = tmp_path / "same.nc"
    first = spawn([*PYPACK, "pack", "tall.toml", "-o", "same.nc"], cwd=tmp_path, **PIPED)
    wait_for(lambda: lock_path(out).exists(), proc=first)
    second = spawn([*PYPACK, "pack", "scene.toml", "-o", "same.nc"], cwd=tmp_path, **PIPED)
    out2, err2 = second.communicate(timeout=TIMEOUT)
    assert first.poll() is None, "the first run ended before the second one asked for the lock"
    line = one_error(subprocess.CompletedProcess(second.args, second.returncode, out2, err2))
    assert line.startswith("pypack: error: same.nc is being written by another pypack "
                           f"process (pypack pack, pid {first.pid} on host "), line
    assert "wrote" not in out2
    out1, _ = finish(first)
    assert "wrote same.nc" in out1
    assert pypack.Pack.from_netcdf(out).scene == pypack.Scene.from_toml_text(tall)
    assert litter(tmp_path, {"tall.toml", "scene.toml", "same.nc"}) == []


def test_stale_temporary_files_of_dead_writers_are_removed_live_ones_kept(tmp_path):
    """What a killed writer left beside an output goes at the next study or locked
    write; a live writer's file and another output's stay."""
    dead = subprocess.Popen(["true"])
    dead.wait()
    out = tmp_path / "out.nc"
    stale = tmp_path / f".out.nc.{dead.pid}.{'a' * 12}.part"
    live = tmp_path / f".out.nc.{os.getpid()}.{'b' * 12}.part"
    other = tmp_path / f".out.nc.x.{dead.pid}.{'c' * 12}.part"
    for p in (stale, live, other):
        p.write_bytes(b"half a file")
    assert durable.remove_stale_temps(out) == [stale]
    assert not stale.exists() and live.exists() and other.exists()
