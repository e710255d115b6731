"""Shared scene builders and the process fixture of the tests."""

from __future__ import annotations

import contextlib
import os
import signal
import subprocess
from collections.abc import Callable, Iterator
from typing import Any

import pytest

import pypack


def small_scene(dimension: int = 2, **changes: Any) -> pypack.Scene:
    """A scene of a few hundred particles that generates in about a second."""
    if dimension == 2:
        base = {"domain": {"dimension": 2, "length": 0.3, "height": 0.12},
                "particles": {"radius": 0.01}, "layers": {"thickness": 0.06}}
    else:
        base = {"domain": {"dimension": 3, "length": 0.25, "width": 0.25, "height": 0.12},
                "particles": {"radius": 0.02}, "layers": {"thickness": 0.12, "density": 0.25}}
    base["dynamics"] = {"settle_time": 0.5}
    scene = pypack.Scene.from_dict(base)
    return scene.replace(**changes) if changes else scene


@pytest.fixture
def scene2d() -> pypack.Scene:
    return small_scene(2)


@pytest.fixture
def scene3d() -> pypack.Scene:
    return small_scene(3)


@pytest.fixture
def spawn() -> Iterator[Callable[..., subprocess.Popen]]:
    """Start processes (``subprocess.Popen`` arguments), each in a session of its own; on
    teardown kill each process group that is still running, reap it and close its
    pipes."""
    procs: list[subprocess.Popen] = []

    def start(cmd: list[str], **kw: Any) -> subprocess.Popen:
        proc = subprocess.Popen(cmd, start_new_session=True, **kw)
        procs.append(proc)
        return proc

    try:
        yield start
    finally:
        for proc in procs:
            if proc.poll() is None:
                with contextlib.suppress(ProcessLookupError):
                    os.killpg(proc.pid, signal.SIGKILL)
            proc.wait(timeout=60)
            for pipe in (proc.stdin, proc.stdout, proc.stderr):
                if pipe is not None:
                    with contextlib.suppress(OSError):
                        pipe.close()


@pytest.fixture(scope="session")
def long_study(tmp_path_factory: pytest.TempPathFactory) -> tuple[Any, Any]:
    """The study file of test_study_faults.N_LONG packs of about half a second each (four
    layers, stages of 0.03 to 0.2 s) and its uninterrupted result, made once for every
    test that stops, kills or resumes a study."""
    from test_study_faults import N_LONG, write_study

    from pypack.study import run_study

    folder = tmp_path_factory.mktemp("long")
    path = write_study(folder, packs=N_LONG // 4, height=0.1, settle=1.0)
    return path, run_study(path, folder / "reference.nc", log=lambda m: None)
