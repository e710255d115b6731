"""Every signal a terminal or a batch system sends, as it sends it: SIGTERM and SIGHUP
to a running `pypack study` (one process, a local pool) and `pypack pack`, Ctrl-C while
the finished packs are combined, and Ctrl-C or SIGTERM during start-up. Each ends with
one line, exit 128 + the signal's number, the lock released and every finished pack
kept; a study then resumes to the dataset of an uninterrupted run."""

from __future__ import annotations

import contextlib
import fcntl
import os
import pty
import random
import select
import shlex
import signal
import subprocess
import sys
import termios
import time
from pathlib import Path

import psutil
import pytest
from faults import SCENE
from test_study_faults import (
    N_LONG,
    TIMEOUT,
    cli,
    n_parts,
    wait_for,
    write_study,
)

from pypack.study import Study, open_study, run_study
from pypack.study.parts import check_part, fingerprint
from pypack.study.plan import plan

pytestmark = pytest.mark.filterwarnings("ignore::pypack.UnsettledPackWarning")


def default_signals() -> None:
    """``preexec_fn`` of a child that must see the signals as a terminal or a batch system
    delivers them: SIGINT, SIGTERM and SIGHUP at their default disposition, even when the
    test run itself ignores some (a background job, nohup), which the child would
    otherwise inherit."""
    for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP):
        signal.signal(sig, signal.SIG_DFL)


def lines_of(err: str) -> list[str]:
    return [ln for ln in err.strip().splitlines() if ln.strip()]


def test_a_closed_terminal_stops_a_study_cleanly(tmp_path, long_study):
    """`pypack study` on a terminal that closes (the kernel sends SIGHUP to its
    foreground process group; what the study prints then goes nowhere): exit 129, the
    finished packs kept, the lock removed, no process left."""
    study, _ = long_study
    out = tmp_path / "out.nc"
    master, slave = pty.openpty()

    def on_the_terminal() -> None:            # the pty becomes the controlling terminal
        default_signals()
        os.setsid()
        fcntl.ioctl(slave, termios.TIOCSCTTY, 0)

    proc = subprocess.Popen(cli("study", str(study), "-o", str(out)), stdin=slave,
                            stdout=slave, stderr=slave, preexec_fn=on_the_terminal)
    os.close(slave)
    try:
        deadline = time.monotonic() + TIMEOUT
        while n_parts(out) < 1 and proc.poll() is None and time.monotonic() < deadline:
            if select.select([master], [], [], 0.05)[0]:   # what it prints to its terminal
                with contextlib.suppress(OSError):
                    os.read(master, 65536)
        assert n_parts(out) >= 1 and proc.poll() is None
        os.close(master)                      # the terminal goes away
        proc.wait(timeout=TIMEOUT)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait(timeout=30)
    assert proc.returncode == 128 + signal.SIGHUP
    done = n_parts(out)
    assert 1 <= done < N_LONG and not out.exists()
    assert not out.with_name(out.name + ".lock").exists()
    assert_kept(study, out, done)


def assert_kept(study: Path, out: Path, done: int) -> None:
    """Every part kept is sound and current, the others missing: a resume runs exactly
    those (resumes after a stop: tests/test_study_faults.py)."""
    states = [check_part(t.part, fingerprint(t.scene_toml, t.seed, t.spawn_key)).state
              for t in plan(Study.from_toml(study), out)]
    assert sorted(states) == ["missing"] * (N_LONG - done) + ["ok"] * done


# SIGHUP from a terminal that closes is the test above.
@pytest.mark.parametrize("sig, workers", [(signal.SIGTERM, 2)])
def test_term_stops_a_study_as_ctrl_c_does(tmp_path, spawn, long_study,
                                           sig, workers):
    """What Slurm, systemd and `timeout` send (TERM, HUP by hand works alike): running
    packs end at their next stage boundary, finished ones are kept, the lock is removed,
    one line gives the full resume command; exit 128 + the signal. Workers of the pool
    get the signal too (the whole process group, as a terminal sends it) and leave it to
    the parent."""
    study, _ = long_study
    out = tmp_path / "o ut.nc"
    args = ["study", str(study), "-o", str(out)] + (["--workers", "2"] if workers > 1 else [])
    proc = spawn(cli(*args), stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
                 preexec_fn=default_signals)
    wait_for(lambda: n_parts(out) >= 1, proc=proc)
    children = psutil.Process(proc.pid).children(recursive=True)
    os.killpg(proc.pid, sig)
    _, err = proc.communicate(timeout=TIMEOUT)
    _, alive = psutil.wait_procs(children, timeout=10)
    assert not alive
    assert proc.returncode == 128 + sig, err
    assert "Traceback" not in err
    last = lines_of(err)[-1]
    done = n_parts(out)
    assert last.startswith(f"pypack: interrupted by {sig.name}: {done} of {N_LONG} packs "
                           "are finished and kept in "), err
    command = shlex.split(last.split("resume with: ", 1)[1])
    assert command == ["pypack", "study", str(study), "-o", str(out),
                       *(["--workers", "2"] if workers > 1 else []), "--resume"]
    assert 1 <= done < N_LONG and not out.exists()
    assert not out.with_name(out.name + ".lock").exists()
    assert_kept(study, out, done)     # a resume then runs exactly the rest (as after Ctrl-C)


def test_term_stops_a_pack_and_writes_nothing(tmp_path, spawn):
    (tmp_path / "slow.toml").write_text(SCENE.replace("settle_time = 0.5",
                                                      "settle_time = 20.0"))
    proc = spawn([sys.executable, "-m", "pypack", "pack", "slow.toml", "-o", "slow.nc"],
                 cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                 preexec_fn=default_signals)
    assert "estimate" in proc.stdout.readline()
    time.sleep(0.5)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=TIMEOUT)
    assert proc.returncode == 143, err
    assert lines_of(err) == ["pypack: interrupted by SIGTERM; nothing was written"]
    assert not list(tmp_path.glob("slow.nc*"))


def interrupt_combine(folder: Path, study: Path, out: Path, delay: float) -> tuple[int, str]:
    """Run `pypack study --resume` on a study whose packs are all finished (so it only
    combines and writes) and send SIGINT ``delay`` s after it says so."""
    out.unlink(missing_ok=True)
    proc = subprocess.Popen(cli("study", str(study), "-o", str(out), "--resume"),
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
                            preexec_fn=default_signals, cwd=folder)
    try:
        assert proc.stderr is not None
        head = proc.stderr.readline()
        assert head.startswith("pypack: resume:"), head
        time.sleep(delay)
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=60)      # a hang fails here
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait(timeout=30)
    return proc.returncode, head + err


def check_combine_interrupt(code: int, err: str, out: Path, packs: int) -> None:
    """Exit 0 (the signal came during the final write, which is finished, or once the
    command had finished) or 130 with one line; either way the parts are kept, the lock
    is gone, and an ensemble file, if there is one, is whole."""
    assert "Traceback" not in err, err
    assert not out.with_name(out.name + ".lock").exists()
    assert n_parts(out) == packs
    if code != 0:
        assert code == 130, err
        last = lines_of(err)[-1]
        assert last.startswith("pypack: interrupted"), err
        assert "resume with: " in last, err
    if code == 0 or out.exists():
        assert open_study(out).phi.size == packs


@pytest.fixture(scope="module")
def finished_study(tmp_path_factory) -> tuple[Path, Path, int]:
    """A study of 24 small packs, all finished: its resume only combines and writes."""
    folder = tmp_path_factory.mktemp("combine")
    study = write_study(folder, packs=6, height=0.03, settle=0.05)
    out = folder / "out.nc"
    run_study(study, out, log=lambda m: None)
    return folder, study, 24


def test_ctrl_c_during_the_combine_never_hangs(finished_study):
    """A timed interrupt in the combine (the loop of 50 spread over the combine and the
    write is the slow test below)."""
    folder, study, packs = finished_study
    for delay in (0.05,):
        code, err = interrupt_combine(folder, study, folder / "out.nc", delay)
        check_combine_interrupt(code, err, folder / "out.nc", packs)


@pytest.mark.slow
def test_fifty_timed_interrupts_of_the_combine(finished_study):
    folder, study, packs = finished_study
    rng = random.Random(16)
    tally: dict[str, int] = {}
    for _ in range(50):
        code, err = interrupt_combine(folder, study, folder / "out.nc", rng.uniform(0, 0.6))
        check_combine_interrupt(code, err, folder / "out.nc", packs)
        last = lines_of(err)[-1]
        where = ("finished" if code == 0 else "combine" if "combined" in last else
                 "before the write" if "before the ensemble" in last else "other")
        tally[where] = tally.get(where, 0) + 1
    print(f"\n50 timed interrupts, 0 hangs; ended: {tally}")


def wait_for_sigterm_handler(proc: subprocess.Popen, timeout: float = 30.0) -> None:
    """Wait until ``proc`` catches SIGTERM (the SigCgt mask of /proc/<pid>/status): the
    ``pypack`` command's handlers are then in place."""
    bit = 1 << (signal.SIGTERM - 1)
    end = time.monotonic() + timeout
    while time.monotonic() < end and proc.poll() is None:
        with open(f"/proc/{proc.pid}/status") as status:
            caught = next(line for line in status if line.startswith("SigCgt:"))
        if int(caught.split()[1], 16) & bit:
            return
        time.sleep(0.001)
    raise AssertionError("the command did not install its SIGTERM handler in time")


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_a_signal_during_start_up_prints_one_line(tmp_path, sig):
    """Ctrl-C or SIGTERM while the command starts and plans (importing, reading the
    study): one line, exit 128 + the signal, no traceback. The signals are sent once the
    command's handlers are in place (its SIGTERM handler shows in /proc): before that
    the interpreter has not reached pypack's code, and a signal is Python's own (a
    loaded machine can take longer than any fixed delay to get there). A signal that a
    loaded machine delays past the start-up reaches the running study instead, which
    has its own test; the earliest signal (at once) must land in the start-up."""
    # a pack that outlasts the latest signal (1.05 s), so that no finished pack speaks first
    study = write_study(tmp_path, packs=1, height=0.03, settle=2.0)
    rng = random.Random(int(sig))
    in_start_up = 0
    for i, delay in enumerate([0.0, rng.uniform(0.0, 1.05)]):
        out = tmp_path / f"s{i}.nc"
        proc = subprocess.Popen(cli("study", str(study), "-o", str(out)),
                                stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
                                preexec_fn=default_signals)
        wait_for_sigterm_handler(proc)
        time.sleep(delay)
        proc.send_signal(sig)
        _, err = proc.communicate(timeout=TIMEOUT)
        if proc.returncode == 0:              # it finished first
            continue
        assert proc.returncode == 128 + sig, err
        assert "Traceback" not in err, err
        if "stage boundary" in err:           # the running study's handler took it
            continue
        in_start_up += 1
        assert len(lines_of(err)) == 1, err
        assert lines_of(err)[0].startswith("pypack: interrupted"), err
        assert not out.with_name(out.name + ".lock").exists()
    assert in_start_up >= 1


def test_an_import_broken_by_the_interrupt_is_reported_as_the_interrupt(tmp_path, monkeypatch,
                                                                        capsys):
    """A signal that stops an import half-way can make the imported module's own clean-up
    fail (SciPy's ndimage then raises NameError during the KeyboardInterrupt): the
    command still says it was interrupted, in one line, with 130; an error that no
    interrupt caused stays an error."""
    import pypack.cli as cli_module

    def interrupted_import(args):
        try:
            raise KeyboardInterrupt
        finally:
            del _never_bound  # noqa: F821 - as scipy.ndimage's __init__ does

    study = write_study(tmp_path, packs=1, height=0.03, settle=0.05)
    monkeypatch.setattr(cli_module, "_cmd_study", interrupted_import)
    code = cli_module.main(["study", str(study), "-o", str(tmp_path / "s.nc")])
    err = capsys.readouterr().err
    assert code == 130 and len(lines_of(err)) == 1, err
    assert lines_of(err)[0].startswith("pypack: interrupted") and "NameError" not in err

    def plain_bug(args):
        raise NameError("a bug")

    monkeypatch.setattr(cli_module, "_cmd_study", plain_bug)
    with pytest.raises(NameError, match="a bug"):
        cli_module.main(["study", str(study), "-o", str(tmp_path / "s.nc")])


def test_only_what_an_interrupt_caused_counts_as_one():
    """The chain rule of the command line: an exception whose context is a
    KeyboardInterrupt is the interrupt, unless its context was suppressed (raise ... from
    None) or it is an I/O failure (which says more than the signal)."""
    from pypack.cli import _after_interrupt

    def raised(inner: BaseException, outer: BaseException, suppress: bool = False):
        try:
            try:
                raise inner
            except BaseException:
                if suppress:
                    raise outer from None
                raise outer  # noqa: B904 - the implicit context is what is tested
        except BaseException as exc:      # noqa: BLE001 - the chain is what is tested
            return exc

    assert _after_interrupt(raised(KeyboardInterrupt(), NameError("x")))
    assert not _after_interrupt(raised(KeyboardInterrupt(), NameError("x"), suppress=True))
    assert not _after_interrupt(raised(KeyboardInterrupt(), OSError(28, "No space left")))
    assert not _after_interrupt(raised(ValueError(), NameError("x")))
