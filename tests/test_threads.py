"""How the core's threads run: the count ("auto": the cores free now) and the OpenMP wait
policy (passive unless the user chose one), with real processes: a CPU-bound one pinned
to a core, and fresh interpreters whose OpenMP runtime reports its settings."""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from conftest import small_scene

import pypack
from pypack.errors import ParameterError
from pypack.native.threads import free_cores, resolve_threads, usable_cores


def test_a_thread_count_is_an_integer_or_auto() -> None:
    assert resolve_threads(2) == 2 and resolve_threads(np.int64(1)) == 1
    assert 1 <= resolve_threads("auto") <= usable_cores()
    for bad in (0, -1, True, 1.5, "Auto", "2", None):
        with pytest.raises(ParameterError, match=r'^threads must be an integer >= 1 or "auto"'):
            resolve_threads(bad)


@pytest.mark.skipif(usable_cores() < 2, reason="needs two cores")
def test_auto_leaves_out_a_core_a_busy_process_holds(spawn) -> None:
    core = sorted(os.sched_getaffinity(0))[0]
    busy = spawn([sys.executable, "-c", "while True: pass"],
                 preexec_fn=lambda: os.sched_setaffinity(0, {core}))
    time.sleep(0.3)
    assert busy.poll() is None
    assert 1 <= free_cores() <= usable_cores() - 1


def test_generate_auto_records_the_threads_it_took() -> None:
    pack = pypack.generate(small_scene(2), 0, threads="auto")
    assert 1 <= pack.info.threads <= usable_cores()
    same = pypack.generate(small_scene(2), 0, threads=pack.info.threads)
    np.testing.assert_array_equal(pack.positions, same.positions)     # same seed and count


def _omp_settings(env: dict[str, str]) -> str:
    clean = {k: v for k, v in os.environ.items()
             if k not in ("OMP_WAIT_POLICY", "GOMP_SPINCOUNT")}
    out = subprocess.run([sys.executable, "-c", "import pypack; pypack.simulate"],
                         env=clean | {"OMP_DISPLAY_ENV": "verbose"} | env, capture_output=True,
                         text=True, timeout=60, check=True)
    return out.stderr


def test_threads_wait_passively_unless_the_user_chose_a_policy() -> None:
    """libgomp's own default spins 300 000 times at a barrier before it sleeps; passive
    is a spin count of 0. The runtime reports what it took (OMP_DISPLAY_ENV=verbose)."""
    shown = _omp_settings({})
    if "OMP_WAIT_POLICY" not in shown:
        pytest.skip("built without OpenMP")
    assert "OMP_WAIT_POLICY = 'PASSIVE'" in shown and "GOMP_SPINCOUNT = '0'" in shown
    active = _omp_settings({"OMP_WAIT_POLICY": "active"})
    assert "OMP_WAIT_POLICY = 'ACTIVE'" in active and "GOMP_SPINCOUNT = '0'" not in active
    assert "GOMP_SPINCOUNT = '1000'" in _omp_settings({"GOMP_SPINCOUNT": "1000"})


def test_the_command_line_takes_auto_and_names_a_bad_count(tmp_path: Path) -> None:
    scene = tmp_path / "scene.toml"
    scene.write_text(small_scene(2).to_toml(), encoding="utf-8")
    pypack_cmd = [sys.executable, "-m", "pypack", "pack", str(scene)]
    out = subprocess.run(pypack_cmd + ["--threads", "auto"], capture_output=True, text=True,
                         timeout=120)
    assert out.returncode == 0, out.stderr
    assert "threads: auto -> " in out.stdout
    for bad in ("0", "two"):
        err = subprocess.run(pypack_cmd + ["--threads", bad], capture_output=True, text=True,
                             timeout=60)
        assert err.returncode == 2
        assert f'must be an integer >= 1 or "auto", got {bad!r}' in err.stderr
