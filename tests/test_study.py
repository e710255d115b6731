"""Studies: sweeps and their dataset, seeds independent of order and executor, durable
part files, resume after SIGKILL, the Dask path on an in-process cluster."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import xarray as xr

import pypack
from pypack import ParameterError
from pypack.study import Study, open_study, run_study

BASE = """
[domain]
dimension = 2
length = 0.3
height = 0.05

[particles]
radius = 0.01

[layers]
thickness = 0.08

[dynamics]
settle_time = 0.15
"""

STUDY = """
base = "base.toml"
packs = 3
seed = 11

[sweep]
"dynamics.rotations" = [true, false]

[sweep.radii]
congruent = { "particles.distribution" = "congruent" }
[sweep.radii.gaussian]
"particles.distribution" = "gaussian"
"particles.mean" = 0.01
"particles.std" = 0.001
"particles.min" = 0.008
"particles.max" = 0.012
"""

#: Per-pack variables that measure the run, not the pack: they differ between runs.
TIMING = ("wall_time", "layer_wall_time")


def write_study(folder: Path, packs: int = 3) -> Path:
    (folder / "base.toml").write_text(BASE)
    path = folder / "study.toml"
    path.write_text(STUDY.replace("packs = 3", f"packs = {packs}"))
    return path


def same_packs(a: xr.Dataset, b: xr.Dataset) -> None:
    xr.testing.assert_identical(a.drop_vars(TIMING).drop_attrs(),
                                b.drop_vars(TIMING).drop_attrs())


def test_study_dataset_schema(tmp_path):
    ds = run_study(write_study(tmp_path), tmp_path / "out.nc")
    assert dict(ds.phi.sizes) == {"rotations": 2, "radii": 2, "pack": 3}
    assert ds.rotations.dtype == bool and list(ds.radii.values) == ["congruent", "gaussian"]
    on = ds.sel(rotations=True, radii="gaussian")
    assert on.phi.shape == (3,)
    mean, std = ds.phi.mean("pack"), ds.phi.std("pack", ddof=1)
    assert mean.shape == (2, 2) and np.all(std > 0)
    for name, var in ds.variables.items():
        assert "units" in var.attrs and "long_name" in var.attrs, name
    for key in ("title", "source", "history", "references", "Conventions", "master_seed",
                "study_toml"):
        assert key in ds.attrs
    # particles padded to the largest pack, with n_particles as the count
    n = ds.n_particles.values
    assert ds.sizes["particle"] == n.max()
    counts = np.isfinite(ds.radius.values).sum(-1)
    np.testing.assert_array_equal(counts, n)
    # each cell carries its full scene, and the packs use it
    scene = pypack.Scene.from_toml_text(str(on.scene_toml.values))
    assert scene.particles.distribution == "gaussian" and scene.dynamics.rotations
    r = on.radius.values[np.isfinite(on.radius.values)]
    assert r.min() >= 0.008 and r.max() <= 0.012


def test_pack_seeds_do_not_depend_on_order_or_workers(tmp_path):
    """The same study run serially and in two processes gives the same packs, and a
    cell's pack equals generate() with its spawned seed, run on its own."""
    a = run_study(write_study(tmp_path), tmp_path / "serial.nc", workers=1)
    b = run_study(write_study(tmp_path), tmp_path / "parallel.nc", workers=2)
    same_packs(a, b)
    study = Study.from_toml(tmp_path / "study.toml")
    cell = study.cells()[3]                        # rotations off, gaussian
    pack = pypack.generate(cell.scene, seed=study.pack_seed(cell, 2))
    assert pack.phi == float(a.phi.sel(rotations=False, radii="gaussian", pack=2))


def test_dask_executor_matches_local(tmp_path):
    distributed = pytest.importorskip("dask.distributed")
    local = run_study(write_study(tmp_path, packs=2), tmp_path / "local.nc")
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=False,
                                  dashboard_address=None) as cluster:
        with distributed.Client(cluster) as client:
            remote = run_study(tmp_path / "study.toml", tmp_path / "dask.nc", scheduler=client)
    same_packs(local, remote)


def test_resume_after_sigkill_equals_uninterrupted_run(tmp_path):
    study = write_study(tmp_path, packs=4)
    reference = run_study(study, tmp_path / "reference.nc")
    out = tmp_path / "killed.nc"
    parts = tmp_path / "killed.nc.parts"
    proc = subprocess.Popen([sys.executable, "-m", "pypack.cli", "study", str(study), "-o",
                             str(out), "--workers", "1"], stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and len(list(parts.glob("*.nc"))) < 3:
        time.sleep(0.02)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    done = sorted(parts.glob("*.nc"))
    assert 3 <= len(done) < 16 and not out.exists()    # killed mid-study
    stamps = {p: p.stat().st_mtime_ns for p in done}
    with pytest.raises(ParameterError, match="--resume"):
        run_study(study, out)                            # finished packs are never overwritten
    resumed = run_study(study, out, resume=True)
    assert all(p.stat().st_mtime_ns == t for p, t in stamps.items())   # kept, not rerun
    same_packs(resumed, reference)
    same_packs(open_study(out), reference)


def test_study_validation(tmp_path):
    (tmp_path / "base.toml").write_text(BASE)
    with pytest.raises(ParameterError, match="unknown study key 'pack'"):
        Study.from_dict({"base": "base.toml", "pack": 2}, tmp_path)
    with pytest.raises(ParameterError, match="'packs' must be an integer >= 1"):
        Study.from_dict({"base": "base.toml", "packs": 0}, tmp_path)
    with pytest.raises(ParameterError, match=r"rotations=1.*dynamics\.rotations must be true"):
        Study.from_dict({"base": "base.toml", "sweep": {"dynamics.rotations": [1]}}, tmp_path)
    with pytest.raises(ParameterError, match="does not exist"):
        Study.from_dict({"base": "missing.toml"}, tmp_path)


def test_failed_pack_keeps_the_others(tmp_path):
    """A cell that cannot be generated fails its packs, the other cells still finish and
    stay on disk, and the error names the cause and --resume."""
    (tmp_path / "base.toml").write_text(BASE)
    (tmp_path / "study.toml").write_text(
        'base = "base.toml"\npacks = 2\n[sweep]\n"layers.density" = [0.4, 0.7]\n')
    with pytest.raises(pypack.PypackError, match=r"2 of 4 packs failed \(2 finished packs are "
                                                 r"kept.*--resume.*not reachable"):
        run_study(tmp_path / "study.toml", tmp_path / "out.nc")
    assert len(list((tmp_path / "out.nc.parts").glob("*.nc"))) == 2
    assert not (tmp_path / "out.nc").exists()


def test_fast_study_runs_every_cell_at_its_fast_settings(tmp_path):
    """``fast = true`` (``pypack study --fast``) gives each cell its own Scene.fast(); the
    seeds stay those of the study, so fast and exact packs pair up by cell and index."""
    (tmp_path / "base.toml").write_text(BASE)
    data = {"base": "base.toml", "packs": 3, "seed": 11, "fast": True,
            "sweep": {"dynamics.rotations": [True, False]}}
    fast = Study.from_dict(data, tmp_path)
    exact = Study.from_dict({**data, "fast": False}, tmp_path)
    for cell, plain in zip(fast.cells(), exact.cells(), strict=True):
        assert cell.scene == plain.scene.fast() != plain.scene
        assert fast.pack_seed(cell, 2).spawn_key == exact.pack_seed(plain, 2).spawn_key
    with pytest.raises(ParameterError, match="'fast' must be true or false"):
        Study.from_dict({**data, "fast": 1}, tmp_path)


def test_a_fast_study_keeps_the_keys_its_sweep_sets(tmp_path):
    (tmp_path / "base.toml").write_text(BASE)
    data = {"base": "base.toml", "fast": True,
            "sweep": {"dynamics.settle_time": [0.05, 0.1]}}
    cells = Study.from_dict(data, tmp_path).cells()
    assert [c.scene.dynamics.settle_time for c in cells] == [0.05, 0.1]
    base = pypack.Scene.from_toml(tmp_path / "base.toml")
    assert cells[0].scene.dynamics.dt == base.fast().dynamics.dt
