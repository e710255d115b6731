"""A Dask scheduler that goes away mid-study, the way it happens: its process SIGKILLed
(or SIGTERMed) while `pypack study --scheduler` waits for its packs. The study ends at
once with one line that names the scheduler, says how many packs are kept and how to
resume; exit 2, no traceback, the lock released. A local --resume then completes to the
dataset of an uninterrupted run. Also: a scheduler gone before the first submit, and a
task cancelled while the scheduler lives (submitted again, as before)."""

from __future__ import annotations

import json
import os
import shlex
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path

import pytest
from test_study_faults import (
    N_LONG,
    TIMEOUT,
    cli,
    n_parts,
    same_packs,
    wait_for,
)

from pypack.study import Study, run_study
from pypack.study.dask_executor import SchedulerLost, run_dask
from pypack.study.executors import Stop
from pypack.study.parts import check_part, fingerprint
from pypack.study.plan import plan

pytestmark = pytest.mark.filterwarnings("ignore::pypack.UnsettledPackWarning")

#: Bound (s) from the scheduler's death to the end of `pypack study`: well under the 30 s
#: a Dask client spends trying to reconnect before it gives up on its own.
NOTICED = 20


@dataclass
class Cluster:
    address: str
    scheduler: subprocess.Popen
    worker: subprocess.Popen


def start_cluster(folder: Path) -> tuple[Cluster, Callable[[], None]]:
    """`dask scheduler` and one `dask worker` (1 process, 1 thread) on 127.0.0.1, each in
    a session of its own, and the function that kills both with all they started."""
    dask = str(Path(sys.executable).with_name("dask"))
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "worker").mkdir(exist_ok=True)
    info = folder / "scheduler.json"
    procs: list[subprocess.Popen] = []
    logs = []

    def stop() -> None:
        for proc in reversed(procs):
            try:
                os.killpg(proc.pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
            proc.wait(timeout=15)
        for fh in logs:
            fh.close()

    def launch(name: str, cmd: list[str], cwd: Path) -> subprocess.Popen:
        logs.append(open(folder / f"{name}.log", "w"))        # noqa: SIM115
        procs.append(subprocess.Popen(cmd, cwd=cwd, stdout=logs[-1], stderr=logs[-1],
                                      start_new_session=True))
        return procs[-1]

    try:
        scheduler = launch("scheduler", [dask, "scheduler", "--host", "127.0.0.1", "--port",
                                         "0", "--no-dashboard", "--scheduler-file",
                                         str(info)], folder)
        wait_for(lambda: info.exists() and info.stat().st_size > 0, 60)
        address = json.loads(info.read_text())["address"]
        worker = launch("worker", [dask, "worker", address, "--nworkers", "1", "--nthreads",
                                   "1", "--host", "127.0.0.1", "--no-dashboard",
                                   "--death-timeout", "60"], folder / "worker")
        from distributed import Client
        with Client(address, timeout="60s") as client:
            client.wait_for_workers(1, timeout=60)
    except BaseException:
        stop()
        raise
    return Cluster(address, scheduler, worker), stop


@pytest.fixture
def cluster(tmp_path) -> Iterator[Cluster]:
    """A cluster of its own for each test: the tests kill its scheduler."""
    pytest.importorskip("distributed")
    started, stop = start_cluster(tmp_path / "dask")
    try:
        yield started
    finally:
        stop()


# SIGTERM looks the same to the client (its connection breaks at once, as measured).
@pytest.mark.parametrize("sig", [signal.SIGKILL], ids=["SIGKILL"])
def test_lost_scheduler_ends_the_study_in_one_line(tmp_path, spawn, cluster,
                                                   long_study, sig):
    study, _ = long_study
    out = tmp_path / "out.nc"
    proc = spawn(cli("study", str(study), "-o", str(out), "--scheduler", cluster.address),
                 stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    wait_for(lambda: n_parts(out) >= 1, proc=proc)
    cluster.scheduler.send_signal(sig)
    killed = time.monotonic()
    _, err = proc.communicate(timeout=TIMEOUT)
    took = time.monotonic() - killed
    cluster.scheduler.wait(timeout=TIMEOUT)
    lines = [ln for ln in err.strip().splitlines() if ln.strip()]
    done = n_parts(out)
    assert proc.returncode == 2, err
    assert "Traceback" not in err, err
    assert lines, err
    last = lines[-1]
    assert last.startswith(f"pypack: error: lost the Dask scheduler at {cluster.address}:"), err
    assert f": {done} of {N_LONG} packs are finished and kept in {out}.parts;" in last, err
    assert 1 <= done < N_LONG and not out.exists()
    # The command the study was run with, or the same run locally: both resume it.
    command = shlex.split(last.split("resume with: ", 1)[1])
    assert command in (
        ["pypack", "study", str(study), "-o", str(out), "--resume"],
        ["pypack", "study", str(study), "-o", str(out), "--scheduler", cluster.address,
         "--resume"]), last
    assert not (tmp_path / "out.nc.lock").exists()
    assert took < NOTICED, f"the study ended {took:.1f} s after the scheduler"
    # Every part kept is sound and current, so a resume (local or on a cluster) runs
    # exactly the rest (resumes after a stop: tests/test_signals.py, test_study_faults.py).
    states = [check_part(t.part, fingerprint(t.scene_toml, t.seed, t.spawn_key)).state
              for t in plan(Study.from_toml(study), out)]
    assert sorted(states) == ["missing"] * (N_LONG - done) + ["ok"] * done


def test_scheduler_gone_before_the_first_submit(tmp_path, cluster, long_study):
    """The client connected, then its scheduler died: the submits are only buffered (the
    client tries to reconnect for 30 s), and run_dask says at once that the scheduler
    is lost instead of waiting for them."""
    from distributed import Client

    study, _ = long_study
    tasks = plan(Study.from_toml(study), tmp_path / "out.nc")
    client = Client(cluster.address, timeout="30s")
    try:
        cluster.scheduler.kill()
        cluster.scheduler.wait(timeout=TIMEOUT)
        wait_for(lambda: client.status != "running", 10)
        delivered: list[str] = []
        start = time.monotonic()
        with pytest.raises(SchedulerLost, match=f"^lost the Dask scheduler at "
                                                f"{cluster.address}$") as lost:
            run_dask(tasks, client, Stop(raise_second=False),
                     lambda task, ds: delivered.append(task.name), lambda m: None)
        assert time.monotonic() - start < 5
        assert lost.value.address == cluster.address and not delivered
    finally:
        closer = threading.Thread(target=client.close, kwargs={"timeout": 10}, daemon=True)
        closer.start()
        closer.join(timeout=30)


def test_task_cancelled_by_a_live_scheduler_is_submitted_again(tmp_path, cluster,
                                                               long_study):
    """A task the scheduler cancels while it lives (here by a second client, through the
    scheduler) is submitted again, and the study completes to the same dataset."""
    from distributed import Client

    study, reference = long_study
    out = tmp_path / "out.nc"
    cancelled: list[str] = []

    def cancel_one(dask_scheduler, client_id: str) -> list[str]:
        keys = [k for k, ts in dask_scheduler.tasks.items()
                if str(k).startswith("pypack-") and ts.state in ("processing", "queued",
                                                                 "waiting", "no-worker")]
        dask_scheduler.stimulus_cancel(keys[:1], client_id, force=True,
                                       reason="cancelled-by-test", msg=None)
        return keys[:1]

    with Client(cluster.address, timeout="30s") as client, \
            Client(cluster.address, timeout="30s") as other:

        def run() -> None:
            deadline = time.monotonic() + TIMEOUT
            while not cancelled and time.monotonic() < deadline:
                if n_parts(out) >= 1:
                    cancelled.extend(other.run_on_scheduler(cancel_one, client_id=client.id))
                time.sleep(0.05)

        thread = threading.Thread(target=run, daemon=True)
        thread.start()
        messages: list[str] = []
        same_packs(run_study(study, out, scheduler=client, log=messages.append), reference)
        thread.join(timeout=TIMEOUT)
    assert len(cancelled) == 1
    name = cancelled[0].split("-", 1)[1].rsplit("-", 1)[0]
    assert any(f"pack {name}: its Dask task ended cancelled; submitting it again (1 of 2)"
               in m for m in messages), messages
