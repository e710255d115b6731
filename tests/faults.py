"""Real faults for the tests: a tiny tmpfs that fills up, a read-only bind mount, the
``pypack`` command run as a subprocess, and the small files the tests feed it."""

from __future__ import annotations

import contextlib
import os
import signal
import subprocess
import sys
from collections.abc import Iterator, Sequence
from pathlib import Path

import pytest

#: A scene of about a hundred discs that generates in a fraction of a second.
SCENE = """\
[domain]
dimension = 2
length = 0.3
height = 0.12

[particles]
radius = 0.01

[layers]
thickness = 0.06

[dynamics]
settle_time = 0.5
"""

#: A study of two cells of one pack each, on SCENE saved as scene.toml.
STUDY = """\
base = "scene.toml"
packs = 1
seed = 3

[sweep]
"dynamics.rotations" = [true, false]
"""

PYPACK = [sys.executable, "-m", "pypack"]


def terminal_sigint() -> None:
    """``preexec_fn`` of a child that must see Ctrl-C as a terminal delivers it: SIGINT at
    its default disposition, even when the test run itself was started with SIGINT
    ignored (a background job, nohup), which the child would otherwise inherit."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def pypack(*args: str | os.PathLike[str], cwd: str | os.PathLike[str] | None = None,
           timeout: float = 120.0, env: dict[str, str] | None = None
           ) -> subprocess.CompletedProcess[str]:
    """Run ``python -m pypack ARGS`` and return the finished process (text output)."""
    return subprocess.run([*PYPACK, *map(str, args)], cwd=cwd, capture_output=True, text=True,
                          timeout=timeout, env=env)


def one_error(proc: subprocess.CompletedProcess[str]) -> str:
    """The ``pypack: error:`` line of a run that failed with exit status 2 and no
    traceback (asserted)."""
    assert proc.returncode == 2, (proc.returncode, proc.stdout, proc.stderr)
    assert "Traceback" not in proc.stderr, proc.stderr
    lines = [ln for ln in proc.stderr.splitlines() if ln.startswith("pypack: error: ")]
    assert len(lines) == 1, proc.stderr
    return lines[0]


def _mount(args: Sequence[str]) -> bool:
    try:
        done = subprocess.run(["mount", *args], capture_output=True, timeout=30)
    except (OSError, subprocess.SubprocessError):
        return False
    return done.returncode == 0


def _umount(path: Path) -> None:
    subprocess.run(["umount", "-l", str(path)], capture_output=True, timeout=30, check=False)


@contextlib.contextmanager
def tmpfs(path: Path, size: str = "64k") -> Iterator[Path]:
    """A tmpfs of ``size`` mounted at ``path`` (made if missing); skips the test if it
    cannot be mounted (not root, no mount permission)."""
    path.mkdir(parents=True, exist_ok=True)
    if not _mount(["-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(path)]):
        pytest.skip("cannot mount a tmpfs here")
    try:
        yield path
    finally:
        _umount(path)


@contextlib.contextmanager
def read_only(source: Path, path: Path) -> Iterator[Path]:
    """``source`` bind-mounted read-only at ``path``: writing there fails even as root
    (EROFS); skips the test if it cannot be mounted."""
    path.mkdir(parents=True, exist_ok=True)
    if not _mount(["--bind", "-o", "ro", str(source), str(path)]):
        pytest.skip("cannot bind-mount read-only here")
    try:
        # Older kernels ignore ro on the first bind; remount makes it read-only.
        probe = path / ".probe"
        try:
            probe.write_text("x")
        except OSError:
            pass
        else:
            probe.unlink()
            _mount(["-o", "remount,bind,ro", str(path)])
            try:
                probe.write_text("x")
            except OSError:
                pass
            else:
                probe.unlink()
                pytest.skip("the bind mount is not read-only")
        yield path
    finally:
        _umount(path)
