"""Shared by the export tests: settled packs of every container, the real clients'
command lines, and readers of their output written from the clients' documented formats."""

from __future__ import annotations

import importlib.util
import os
import shutil
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np

import pypack

#: Small settled packs (about a hundred to two hundred spheres, dt auto), each settled
#: for 3 s in its last stage so that it is at rest when exported.
SCENES = {
    "box": {"domain": {"dimension": 3, "length": 0.25, "width": 0.25, "height": 0.12},
            "particles": {"radius": 0.02}, "layers": {"thickness": 0.12, "density": 0.25}},
    "cylinder": {"domain": {"dimension": 3, "shape": "cylinder", "radius": 0.08,
                            "height": 0.06},
                 "particles": {"radius": 0.01}, "layers": {"thickness": 0.06, "density": 0.25}},
    "periodic": {"domain": {"dimension": 3, "length": 0.12, "width": 0.12, "height": 0.05,
                            "periodic": True},
                 "particles": {"radius": 0.01}, "layers": {"thickness": 0.05, "density": 0.25}},
    "box2d": {"domain": {"dimension": 2, "length": 0.3, "height": 0.12},
              "particles": {"radius": 0.01}, "layers": {"thickness": 0.06}},
}


def settled_pack(name: str, **changes: object) -> pypack.Pack:
    data = {**SCENES[name], "dynamics": {"settle_time": 0.3, "dt": "auto",
                                         "final_settle_time": 3.0}}
    scene = pypack.Scene.from_dict(data)
    if changes:
        scene = scene.replace(**changes)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", pypack.UnsettledPackWarning)
        return pypack.generate(scene, seed=1)


def lammps_env() -> dict[str, str] | None:
    """The environment to run the pip wheel's ``lmp`` in (its MPI library beside the
    venv), or None if it is not installed."""
    if importlib.util.find_spec("lammps") is None or lammps_exe() is None:
        return None
    libs = [str(Path(sys.prefix) / "lib"), os.environ.get("LD_LIBRARY_PATH", "")]
    return dict(os.environ, OMP_NUM_THREADS="1", LD_LIBRARY_PATH=os.pathsep.join(libs))


def lammps_exe() -> str | None:
    lmp = Path(sys.executable).parent / "lmp"
    return str(lmp) if lmp.exists() else shutil.which("lmp")


def run(cmd: list[str], cwd: Path, env: dict[str, str] | None = None,
        timeout: float = 300.0) -> str:
    """Run a client in ``cwd``; its output (it must succeed, with no ERROR)."""
    proc = subprocess.run(cmd, cwd=cwd, env=env, capture_output=True,
                          text=True, timeout=timeout)
    out = proc.stdout + proc.stderr
    assert proc.returncode == 0, out[-3000:]
    assert "ERROR" not in proc.stdout, out[-3000:]
    return out


def read_dump(path: Path) -> tuple[dict[str, np.ndarray], list[str], np.ndarray]:
    """A LAMMPS text dump (one frame) by its documented layout: the columns by name,
    sorted by id; the boundary flags; the box bounds."""
    lines = path.read_text().splitlines()
    assert lines[0] == "ITEM: TIMESTEP" and lines[2] == "ITEM: NUMBER OF ATOMS"
    n = int(lines[3])
    assert lines[4].startswith("ITEM: BOX BOUNDS")
    flags = lines[4].split()[3:]
    box = np.array([[float(w) for w in lines[5 + a].split()[:2]] for a in range(3)])
    names = lines[8].split()[2:]
    table = np.array([[float(w) for w in line.split()] for line in lines[9:9 + n]]
                     ).reshape(n, len(names))
    table = table[np.argsort(table[:, names.index("id")])]
    return {k: table[:, i] for i, k in enumerate(names)}, flags, box


def displacement(pack: pypack.Pack, after: np.ndarray) -> np.ndarray:
    """|after - before| of every particle, periodic axes by the minimum image."""
    before = pack.positions
    if before.shape[1] == 2:
        before = np.column_stack([before, np.zeros(len(before))])
    d = after - before
    if pack.scene.domain.periodic:
        for axis, period in enumerate(pack.scene.domain.lateral):
            d[:, axis] -= period * np.round(d[:, axis] / period)
    return np.linalg.norm(d, axis=1)
