"""Studies under faults, the way they happen: parts that are stale, cut short, emptied,
overwritten with random bytes or altered; a second study on the same output; a killed
worker (local pool and Dask); SIGINT once and twice and SIGKILL of a running `pypack
study`; a real `dask scheduler` and `dask worker` started as subprocesses."""

from __future__ import annotations

import json
import math
import os
import re
import shlex
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path

import netCDF4
import numpy as np
import psutil
import pytest
import xarray as xr

import pypack
from pypack import ParameterError, PypackError
from pypack.study import Study, available_cores, run_study
from pypack.study.ensemble import combine
from pypack.study.parts import DamagedPartError, check_part, fingerprint
from pypack.study.plan import plan

pytestmark = pytest.mark.filterwarnings("ignore::pypack.UnsettledPackWarning")

BASE = """
[domain]
dimension = 2
length = 0.3
height = {height}

[particles]
radius = 0.01

[layers]
thickness = 0.06

[dynamics]
settle_time = {settle}
"""

#: Per-pack variables that measure the run, not the pack: they differ between runs.
TIMING = ("wall_time", "layer_wall_time")
#: Bound on any wait for a subprocess (s).
TIMEOUT = 120
#: After a part appears, the time (s) until every worker is inside its next pack.
BUSY = 0.2


def write_study(folder: Path, *, packs: int = 2, seed: int = 5, friction: str = "0.1, 0.3",
                height: float = 0.05, settle: float = 0.1, other_settle: float | None = None
                ) -> Path:
    """A small 2D study: friction x example (the base scene, or other.toml)."""
    (folder / "base.toml").write_text(BASE.format(height=height, settle=settle))
    (folder / "other.toml").write_text(
        BASE.format(height=height, settle=settle if other_settle is None else other_settle))
    path = folder / "study.toml"
    path.write_text(f'base = "base.toml"\npacks = {packs}\nseed = {seed}\n[sweep]\n'
                    f'"material.friction" = [{friction}]\n[sweep.example]\n'
                    'a = {}\nb = { base = "other.toml" }\n')
    return path


def same_packs(a: xr.Dataset, b: xr.Dataset) -> None:
    xr.testing.assert_identical(a.drop_vars(TIMING).drop_attrs(),
                                b.drop_vars(TIMING).drop_attrs())


def stamps(folder: Path) -> dict[str, int]:
    return {p.name: p.stat().st_mtime_ns for p in folder.glob("*.nc")}


def rerun(before: dict[str, int], after: dict[str, int]) -> set[str]:
    """Part names that were written again (or newly)."""
    return {n.removesuffix(".nc") for n, t in after.items() if before.get(n) != t}


# --- what a part knows -------------------------------------------------------------

@pytest.mark.parametrize("change", ["sweep", "base", "seed", "version"])
def test_resume_reruns_exactly_the_stale_packs(tmp_path, monkeypatch, change):
    """A changed sweep value, base scene, master seed or pypack version makes --resume
    run again exactly the packs whose task changed, and say so."""
    out = tmp_path / "out.nc"
    run_study(write_study(tmp_path, packs=1), out, log=lambda m: None)
    before = stamps(tmp_path / "out.nc.parts")
    changed = {"sweep": dict(friction="0.1, 0.2"), "base": dict(other_settle=0.12),
               "seed": dict(seed=6), "version": {}}[change]
    study = write_study(tmp_path, packs=1, **changed)
    if change == "version":
        monkeypatch.setattr(pypack._version, "__version__", "0.0.0-other")
    messages: list[str] = []
    resumed = run_study(study, out, resume=True, log=messages.append)
    expected = {"sweep": {"c1-0-p0000", "c1-1-p0000"}, "base": {"c0-1-p0000", "c1-1-p0000"}
                }.get(change, {n.removesuffix(".nc") for n in before})
    assert rerun(before, stamps(tmp_path / "out.nc.parts")) == expected
    reason = {"sweep": "scene", "base": "scene"}.get(change, change)
    summary = next(m for m in messages if m.startswith("resume:"))
    assert f"running {len(expected)} again: {len(expected)} stale {reason}" in summary
    fresh = run_study(study, tmp_path / "fresh.nc", log=lambda m: None)
    same_packs(resumed, fresh)


def damage(path: Path, how: str, pack_file: Path) -> None:
    """Damage the part ``path`` the way ``how`` names."""
    data = path.read_bytes()
    if how == "truncated":
        path.write_bytes(data[: len(data) // 2])
    elif how == "empty":
        path.write_bytes(b"")
    elif how == "random bytes":
        path.write_bytes(np.random.default_rng(1).bytes(len(data)))
    elif how == "altered value":                      # through the library: checksums kept
        with netCDF4.Dataset(path, "a") as nc:
            nc["x"][0] = nc["x"][0] + 1e-3
    elif how == "flipped byte":                       # in the stored data chunk
        with netCDF4.Dataset(path) as nc:
            raw = np.asarray(nc["x"][:]).astype("<f8").tobytes()
        at = data.find(raw)
        assert at > 0, "data chunk not found"
        blob = bytearray(data)
        blob[at + 3] ^= 0xFF
        path.write_bytes(bytes(blob))
    elif how == "pack file":                          # a `pypack pack -o` file put there
        path.write_bytes(pack_file.read_bytes())


DAMAGES = ("truncated", "empty", "random bytes", "altered value", "flipped byte", "pack file")


def test_damaged_parts_are_named_rerun_and_never_combined(tmp_path):
    study_path = write_study(tmp_path, packs=2)
    out = tmp_path / "out.nc"
    reference = run_study(study_path, out, log=lambda m: None)
    parts = sorted((tmp_path / "out.nc.parts").glob("*.nc"))
    pack_file = tmp_path / "pack.nc"
    pypack.generate(pypack.Scene.from_toml(tmp_path / "base.toml"), seed=1).to_netcdf(pack_file)
    hit = dict(zip(DAMAGES, parts, strict=False))
    for how, path in hit.items():
        damage(path, how, pack_file)
    (parts[-1].parent / (parts[-1].name + ".new")).write_bytes(b"half a part")
    study = Study.from_toml(study_path)
    tasks = plan(study, out)
    with pytest.raises(DamagedPartError, match="cannot be combined"):
        combine(study, tasks)
    for how, path in hit.items():
        t = next(t for t in tasks if t.part == str(path))
        verdict = check_part(path, fingerprint(t.scene_toml, t.seed, t.spawn_key))
        assert verdict.state == "damaged", (how, verdict)
    before = stamps(tmp_path / "out.nc.parts")
    messages: list[str] = []
    resumed = run_study(study_path, out, resume=True, log=messages.append)
    assert rerun(before, stamps(tmp_path / "out.nc.parts")) == {p.stem for p in hit.values()}
    named = [m for m in messages if m.startswith("damaged part")]
    assert len(named) == len(DAMAGES) and all(str(p) in " ".join(named) for p in hit.values())
    assert any("digest" in m for m in named) and any("unreadable" in m for m in named)
    assert any("empty file" in m for m in named) and any("fingerprint" in m for m in named)
    assert not list((tmp_path / "out.nc.parts").glob("*.new"))
    same_packs(resumed, reference)


def test_duplicate_sweep_value_is_refused(tmp_path):
    (tmp_path / "base.toml").write_text(BASE.format(height=0.05, settle=0.1))
    with pytest.raises(ParameterError, match=r"sweep 'material.friction' has the value 0.2 "
                                             r"more than once"):
        Study.from_dict({"base": "base.toml",
                         "sweep": {"material.friction": [0.1, 0.2, 0.2]}}, tmp_path)
    with pytest.raises(ParameterError, match=r"'layers.density' has the value 0.4"):
        Study.from_dict({"base": "base.toml", "sweep": {"layers.density": [0.4, 0.4]}},
                        tmp_path)


def test_more_workers_than_cores_warns(tmp_path):
    """The warning comes before anything runs (here the output is locked, so nothing
    does)."""
    (tmp_path / "base.toml").write_text(BASE.format(height=0.03, settle=0.05))
    (tmp_path / "study.toml").write_text('base = "base.toml"\n')
    (tmp_path / "out.nc.lock").write_text(json.dumps({"pid": 1, "host": "elsewhere"}))
    with pytest.warns(RuntimeWarning, match=f"more than the {available_cores()} cores"), \
            pytest.raises(ParameterError, match="another study"):
        run_study(tmp_path / "study.toml", tmp_path / "out.nc", workers=available_cores() + 1,
                  log=lambda m: None)


# --- processes -------------------------------------------------------------------------

def wait_for(condition: Callable[[], bool], timeout: float = TIMEOUT,
             proc: subprocess.Popen | None = None) -> None:
    """Wait until ``condition()``; fail at once if ``proc`` ends first."""
    deadline = time.monotonic() + timeout
    while not condition():
        if proc is not None and proc.poll() is not None:
            err = proc.stderr.read() if proc.stderr else ""
            pytest.fail(f"{proc.args} ended with {proc.returncode} first:\n{err[-3000:]}")
        if time.monotonic() > deadline:
            raise TimeoutError("condition not met in time")
        time.sleep(0.02)


def n_parts(out: Path) -> int:
    return len(list(out.with_name(out.name + ".parts").glob("*.nc")))


def cli(*args: str) -> list[str]:
    return [sys.executable, "-m", "pypack.cli", *args]


#: Packs of the long study.
N_LONG = 8


# The fixture `long_study` (a study of N_LONG packs and its result) is in conftest.py.


def test_second_study_on_the_same_output_is_refused(tmp_path, spawn, long_study):
    study, reference = long_study
    out = tmp_path / "out.nc"
    proc = spawn(cli("study", str(study), "-o", str(out)), stdout=subprocess.DEVNULL,
                 stderr=subprocess.PIPE, text=True)
    wait_for(lambda: n_parts(out) >= 1, proc=proc)
    with pytest.raises(ParameterError, match=rf"being written by another study \(pid "
                                             rf"{proc.pid} on host"):
        run_study(study, out, resume=True, log=lambda m: None)
    proc.send_signal(signal.SIGKILL)
    proc.wait(timeout=TIMEOUT)
    messages: list[str] = []
    same_packs(run_study(study, out, resume=True, log=messages.append), reference)
    assert any(f"took over the lock {out}.lock" in m and f"pid {proc.pid}" in m
               for m in messages)
    assert not (tmp_path / "out.nc.lock").exists()


def test_lock_of_another_host_is_kept_and_an_unreadable_one_taken(tmp_path):
    study = write_study(tmp_path, packs=1)
    lock = tmp_path / "out.nc.lock"
    lock.write_text(json.dumps({"pid": 1, "host": "elsewhere", "create_time": 0.0,
                                "started": "2026-01-01T00:00:00Z"}))
    with pytest.raises(ParameterError, match=r"another study \(pid 1 on host elsewhere.*"
                                             r"if it is no longer running, remove"):
        run_study(study, tmp_path / "out.nc", log=lambda m: None)
    assert lock.exists()
    lock.write_text("{not json")
    messages: list[str] = []
    run_study(study, tmp_path / "out.nc", log=messages.append)
    assert any("took over the lock" in m for m in messages) and not lock.exists()


def read_lines(stream) -> tuple[threading.Thread, list[str]]:
    """A thread that collects the lines of ``stream`` as they come."""
    lines: list[str] = []

    def run() -> None:
        for line in stream:
            lines.append(line.rstrip("\n"))

    thread = threading.Thread(target=run, daemon=True)
    thread.start()
    return thread, lines


@pytest.mark.parametrize("how", ["SIGINT once", "SIGINT twice", "SIGKILL"])
def test_interrupted_cli_study_resumes_to_the_same_dataset(tmp_path, spawn, long_study, how):
    """Ctrl-C (SIGINT to the process group, as a terminal sends it) once: running packs end
    at a stage boundary, finished ones are kept, exit 130 with the resume command; twice:
    at once; SIGKILL of the main process: no worker outlives it. --resume then completes
    to the dataset of an uninterrupted run."""
    study, reference = long_study
    out = tmp_path / "out.nc"
    proc = spawn(cli("study", str(study), "-o", str(out), "--workers", "2"),
                 stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    wait_for(lambda: n_parts(out) >= 1, proc=proc)
    reader, lines = read_lines(proc.stderr)
    time.sleep(BUSY)
    workers = psutil.Process(proc.pid).children(recursive=True)
    pool = [w for w in workers if "--multiprocessing-fork" in w.cmdline()]
    assert len(pool) == 2
    wait_for(lambda: busy(pool) is not None, proc=proc)     # a pack is running
    if how == "SIGKILL":
        proc.send_signal(signal.SIGKILL)
    else:
        os.killpg(proc.pid, signal.SIGINT)
        if how == "SIGINT twice":                 # once the first is seen, while packs run
            wait_for(lambda: any("at the next stage boundary" in line
                                 or "no pack is running" in line for line in lines), proc=proc)
            if any("no pack is running" in line for line in lines):
                how = "SIGINT once"               # both workers were between packs: done
            else:
                os.killpg(proc.pid, signal.SIGINT)
    proc.wait(timeout=TIMEOUT)
    reader.join(timeout=TIMEOUT)
    _, alive = psutil.wait_procs(workers, timeout=10)
    assert not alive, f"processes outlived the study: {alive}"
    done = n_parts(out)
    assert 1 <= done < N_LONG and not out.exists()
    if how == "SIGKILL":
        assert proc.returncode == -signal.SIGKILL
    else:
        err = "\n".join(lines)
        assert proc.returncode == 130, err
        if how == "SIGINT twice" and lines[-1].startswith("pypack: interrupted:"):
            # The running pack reached its stage boundary (a stage takes 0.03-0.2 s) and
            # the study had stopped before the second Ctrl-C came: the first one's
            # ending, which is all there was left to stop (seen under load).
            how = "SIGINT once (the second too late)"
        assert lines[-1].startswith("pypack: " + ("stopped at once" if how == "SIGINT twice"
                                                  else "interrupted")), err
        assert f"{done} of {N_LONG} packs are finished" in lines[-1]
        assert not (tmp_path / "out.nc.lock").exists()
    if how == "SIGINT once":
        # Which one depends on whether a worker was between two packs at that instant.
        assert "at the next stage boundary" in err or "no pack is running" in err, err
        command = shlex.split(lines[-1].split("resume with: ", 1)[1])
        assert command == ["pypack", "study", str(study), "-o", str(out), "--workers", "2",
                           "--resume"]
    messages: list[str] = []
    same_packs(run_study(study, out, resume=True, log=messages.append), reference)
    assert any(f"resume: {done} of {N_LONG} packs are finished and current" in m
               for m in messages), messages


def busy(procs: list[psutil.Process]) -> psutil.Process | None:
    """The process of ``procs`` that used the most CPU in the next 0.1 s (one that is
    inside a pack; an idle worker waits for its next task), if any did."""
    def cpu(p: psutil.Process) -> float:
        try:
            t = p.cpu_times()
            return t.user + t.system
        except psutil.Error:
            return math.nan

    first = {p: cpu(p) for p in procs}
    time.sleep(0.1)
    used = {p: cpu(p) - t for p, t in first.items()}
    used = {p: u for p, u in used.items() if not math.isnan(u)}
    best = max(used, key=used.__getitem__, default=None)
    return best if best is not None and used[best] > 0.005 else None


def killer(target: Callable[[], list[psutil.Process]], ready: Callable[[], bool]
           ) -> tuple[threading.Thread, list[int]]:
    """A thread that SIGKILLs one busy process of ``target()`` once ``ready()``."""
    killed: list[int] = []

    def run() -> None:
        deadline = time.monotonic() + TIMEOUT
        while not killed and time.monotonic() < deadline:
            if ready() and (proc := busy(target())) is not None:
                try:
                    proc.send_signal(signal.SIGKILL)
                    killed.append(proc.pid)
                except psutil.NoSuchProcess:
                    pass
            time.sleep(0.02)

    thread = threading.Thread(target=run, daemon=True)
    thread.start()
    return thread, killed


def pool_workers() -> list[psutil.Process]:
    return [p for p in psutil.Process().children()
            if "--multiprocessing-fork" in " ".join(p.cmdline())]


#: Attempts at a SIGKILL that lands inside a pack (see test_killed_local_worker).
KILL_ATTEMPTS = 4


@pytest.mark.parametrize("retries", [2, 0])
def test_killed_local_worker(tmp_path, long_study, retries):
    """SIGKILL of a pool worker mid-pack: the pack runs again on a new worker (retries =
    2), or (retries = 0) counts as failed while the rest of the study finishes (and is
    kept for --resume).

    The kill goes to a worker that was using the CPU, but it can still land in the
    instant between sending one pack and receiving the next: then no pack was running,
    the study must finish whole with every pack equal to the reference, and the test
    tries again on a new output."""
    study, reference = long_study
    for attempt in range(KILL_ATTEMPTS):
        out = tmp_path / f"out{attempt}.nc"
        thread, killed = killer(pool_workers, lambda out=out: n_parts(out) >= 1)
        messages: list[str] = []
        try:
            result = run_study(study, out, workers=2, retries=retries, log=messages.append)
        except PypackError as error:
            assert retries == 0, error
            assert re.search(rf"1 of {N_LONG} packs failed \({N_LONG - 1} finished packs "
                             r"are kept.*worker process died \(killed by SIGKILL\) 1 time",
                             str(error), re.S), error
            assert n_parts(out) == N_LONG - 1
            break
        finally:
            thread.join(timeout=TIMEOUT)
            assert len(killed) == 1
        same_packs(result, reference)
        if any("died (killed by SIGKILL); running it again (retry 1 of 2)" in m
               for m in messages):
            assert retries == 2
            break
        # The kill landed between two packs: nothing ran again and nothing was lost.
        assert not any("died" in m for m in messages), messages
    else:
        pytest.fail(f"none of {KILL_ATTEMPTS} kills landed inside a pack")


# --- a Dask cluster of real processes --------------------------------------------------

@dataclass
class Cluster:
    address: str
    worker: subprocess.Popen
    workdir: Path


@pytest.fixture(scope="module")
def dask_cluster(tmp_path_factory) -> Iterator[Cluster]:
    """`dask scheduler` and one `dask worker` (1 process, 1 thread) on 127.0.0.1, the
    worker in a folder of its own; both stopped, with everything they started, at the
    end."""
    distributed = pytest.importorskip("distributed")
    dask = str(Path(sys.executable).with_name("dask"))
    folder = tmp_path_factory.mktemp("dask")
    workdir = folder / "worker"
    workdir.mkdir()
    procs: list[subprocess.Popen] = []
    logs = []
    try:
        for name, cmd, cwd in (
                ("scheduler", [dask, "scheduler", "--host", "127.0.0.1", "--port", "0",
                               "--no-dashboard", "--scheduler-file",
                               str(folder / "scheduler.json")], folder),
                ("worker", None, workdir)):
            if cmd is None:
                wait_for(lambda: (folder / "scheduler.json").exists(), 60)
                address = json.loads((folder / "scheduler.json").read_text())["address"]
                cmd = [dask, "worker", address, "--nworkers", "1", "--nthreads", "1",
                       "--host", "127.0.0.1", "--no-dashboard", "--death-timeout", "60"]
            logs.append(open(folder / f"{name}.log", "w"))        # noqa: SIM115
            procs.append(subprocess.Popen(cmd, cwd=cwd, stdout=logs[-1], stderr=logs[-1],
                                          start_new_session=True))
        with distributed.Client(address, timeout="60s") as client:
            client.wait_for_workers(1, timeout=60)
        yield Cluster(address, procs[1], workdir)
    finally:
        for proc in reversed(procs):
            proc.terminate()
            try:
                proc.wait(timeout=15)
            except subprocess.TimeoutExpired:
                pass
            try:
                os.killpg(proc.pid, signal.SIGKILL)       # and anything it started
            except ProcessLookupError:
                pass
            proc.wait(timeout=15)
        for fh in logs:
            fh.close()


def test_dask_processes_match_local_and_leave_no_files(tmp_path, dask_cluster, long_study):
    """Results come back to the client, which writes the parts: the worker, in a folder
    of its own, writes nothing there; the dataset equals a local run."""
    study, reference = long_study
    before = set(dask_cluster.workdir.rglob("*"))
    ds = run_study(study, tmp_path / "dask.nc", scheduler=dask_cluster.address,
                   log=lambda m: None)
    same_packs(ds, reference)
    assert n_parts(tmp_path / "dask.nc") == N_LONG
    assert set(dask_cluster.workdir.rglob("*")) == before
    assert not list(dask_cluster.workdir.rglob("*.nc*"))


def test_sigint_during_a_dask_study(tmp_path, spawn, dask_cluster, long_study):
    """Ctrl-C during `pypack study --scheduler`: running packs stop at a stage boundary
    (told through a distributed Event), finished ones are written, exit 130 with the
    resume command; --resume on the cluster completes to the same dataset."""
    study, reference = long_study
    out = tmp_path / "out.nc"
    proc = spawn(cli("study", str(study), "-o", str(out), "--scheduler",
                     dask_cluster.address), stdout=subprocess.DEVNULL,
                 stderr=subprocess.PIPE, text=True)
    wait_for(lambda: n_parts(out) >= 1, proc=proc)
    os.killpg(proc.pid, signal.SIGINT)
    _, err = proc.communicate(timeout=TIMEOUT)
    last = err.strip().splitlines()[-1]
    assert proc.returncode == 130, err
    assert last.startswith("pypack: interrupted:") and "at the next stage boundary" in err
    assert shlex.split(last.split("resume with: ", 1)[1]) == [
        "pypack", "study", str(study), "-o", str(out), "--scheduler", dask_cluster.address,
        "--resume"]
    done = n_parts(out)
    assert 1 <= done < N_LONG and f"{done} of {N_LONG} packs are finished" in last
    messages: list[str] = []
    same_packs(run_study(study, out, scheduler=dask_cluster.address, resume=True,
                         log=messages.append), reference)
    assert any(f"resume: {done} of {N_LONG}" in m for m in messages), messages


def test_killed_dask_worker_is_retried(tmp_path, dask_cluster, long_study):
    """SIGKILL of the worker process mid-study: its nanny starts another, the scheduler
    runs the lost pack again, and the study finishes with the same dataset."""
    study, reference = long_study
    out = tmp_path / "out.nc"
    nanny = psutil.Process(dask_cluster.worker.pid)

    def dask_workers() -> list[psutil.Process]:
        return [p for p in nanny.children(recursive=True)
                if "--multiprocessing-fork" in " ".join(p.cmdline())]

    assert dask_workers()
    thread, killed = killer(dask_workers, lambda: n_parts(out) >= 2)
    same_packs(run_study(study, out, scheduler=dask_cluster.address, log=lambda m: None),
               reference)
    thread.join(timeout=TIMEOUT)
    assert len(killed) == 1 and killed[0] not in [p.pid for p in dask_workers()]
