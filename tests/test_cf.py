"""CF-1.10 files: checked by IOOS compliance-checker and by netCDF4 itself; the view
open_study gives (ds.sel by the swept values) for new files and for files written before
the CF forms; packs out of studies (pypack.cell_pack), final velocities in studies."""

from __future__ import annotations

import shutil
from pathlib import Path

import netCDF4
import numpy as np
import pytest
import xarray as xr
from conftest import small_scene

import pypack
from pypack.errors import ParameterError
from pypack.study import Study, run_study
from pypack.study.plan import plan

DATA = Path(__file__).parent / "data"

BASE2 = """[domain]
dimension = 2
length = 0.2
height = 0.06
[particles]
radius = 0.01
[layers]
thickness = 0.06
density = 0.3
[dynamics]
settle_time = 0.2
"""
BASE3 = """[domain]
dimension = 3
length = 0.15
width = 0.15
height = 0.06
[particles]
radius = 0.015
[layers]
thickness = 0.09
density = 0.2
[dynamics]
settle_time = 0.2
"""


def write(folder: Path, body: str, base: str = BASE2) -> Path:
    (folder / "base.toml").write_text(base)
    path = folder / "study.toml"
    path.write_text('base = "base.toml"\nseed = 4\n' + body)
    return path


NAMED = ('packs = 2\n[sweep]\n"dynamics.rotations" = [true, false]\n'
         '"material.friction" = [0.4, 0.1, 0.2]\n[sweep.box]\nnarrow = {}\n'
         'wide = { "domain.length" = 0.25 }\n')


@pytest.fixture(scope="module")
def named(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A 2D study with a named sweep, a boolean sweep and numbers out of order, with
    velocities kept."""
    folder = tmp_path_factory.mktemp("named")
    path = write(folder, "keep_velocities = true\n" + NAMED)
    run_study(path, folder / "named.nc", log=lambda m: None)
    return folder / "named.nc"


def compliance(path: Path) -> tuple[list[str], list[str]]:
    """(failed checks with their messages, checks that raised) of IOOS compliance-checker
    (cf:1.10) on ``path``."""
    runner = pytest.importorskip("compliance_checker.runner",
                                 reason="compliance-checker is not installed")
    suite = runner.CheckSuite()
    suite.load_all_available_checkers()
    ds = suite.load_dataset(str(path))
    try:
        results, raised = suite.run_all(ds, ["cf:1.10"], skip_checks=[])["cf:1.10"]
    finally:
        ds.close()          # an HDF5 file left open here breaks a later open of it
    failed = []
    for r in results:
        scored, possible = (r.value, True) if isinstance(r.value, bool) else r.value
        if scored != possible:
            failed.append(f"{r.name}: {r.msgs}")
    return failed, list(raised)


def test_compliance_checker_finds_no_error(named: Path, tmp_path: Path) -> None:
    """A pack file, a study with a named sweep (and booleans, numbers out of order) and
    a 2D-only study: 0 failed checks and no check that crashes. The old study file makes
    the checker crash (a string coordinate variable): the check does see it."""
    pack = tmp_path / "pack.nc"
    pypack.generate(small_scene(3), 0).to_netcdf(pack)
    plain = write(tmp_path, '[sweep]\n"material.friction" = [0.1, 0.2]\n')
    run_study(plain, tmp_path / "plain.nc", log=lambda m: None)
    for path in (pack, named, tmp_path / "plain.nc"):
        assert compliance(path) == ([], []), path
    shutil.copy(DATA / "study_v0_1_0.nc", tmp_path / "old.nc")
    assert compliance(tmp_path / "old.nc")[1] == [
        "check_coordinate_variables_strict_monotonicity"]


def test_the_file_is_in_cf_forms(named: Path) -> None:
    """Read with netCDF4 (no xarray decoding): numeric monotonic coordinate variables
    without _FillValue, the entry names as an auxiliary coordinate named by each
    variable's `coordinates`, booleans as flags, the padding of layer_index declared,
    no private dtype attribute, no z in a 2D study."""
    with netCDF4.Dataset(named) as nc:
        for name in nc.dimensions:
            if name not in nc.variables:
                continue
            var = nc.variables[name]
            assert var.dtype.kind in "iuf" and "_FillValue" not in var.ncattrs(), name
            step = np.diff(var[:].astype(float))
            assert np.all(step > 0) or np.all(step < 0), name
        assert list(nc["box"][:]) == [0, 1]
        assert list(nc["box_label"][:]) == ["narrow", "wide"]
        assert list(nc["friction_label"][:]) == [0.4, 0.1, 0.2]   # out of order: labels
        assert "box_label" in nc["phi"].coordinates.split()
        rot = nc["rotations"]
        assert list(rot[:]) == [1, 0] and list(rot.flag_values) == [0, 1]
        assert rot.flag_meanings == "false true" and "dtype" not in rot.ncattrs()
        assert nc["layer_index"].getncattr("_FillValue") == -1
        assert -1 in nc["layer_index"][:].data        # the smaller box pads
        assert "z" not in nc.variables and "vz" not in nc.variables
        for name, var in nc.variables.items():
            assert "dtype" not in var.ncattrs(), name
            if isinstance(var.dtype, np.dtype) and var.dtype.kind == "f" and var.ndim:
                values = var[:].filled(np.nan) if np.ma.isMaskedArray(var[:]) else var[:]
                assert not np.all(np.isnan(values)), name


def test_open_study_selects_by_the_swept_values(named: Path) -> None:
    ds = pypack.open_study(named)
    assert ds.rotations.dtype == bool and ds.box.values.tolist() == ["narrow", "wide"]
    assert ds.friction.values.tolist() == [0.4, 0.1, 0.2]
    assert "box_label" not in ds.variables
    cell = ds.sel(rotations=True, box="wide", friction=0.1)
    assert cell.phi.shape == (2,) and cell.layer_index.dtype == np.int32
    n = int(cell.n_particles[0])
    assert (cell.layer_index[0, n:] == -1).all() and (cell.layer_index[0, :n] >= 0).all()
    assert np.isnan(cell.x[0, n:]).all()


def test_an_old_file_opens_as_before() -> None:
    """The file written by pypack 0.1.0 before the CF forms (a string coordinate, int8
    booleans with a dtype attribute, z all NaN) reads with the same selections."""
    ds = pypack.open_study(DATA / "study_v0_1_0.nc")
    assert ds.rotations.dtype == bool and ds.box.values.tolist() == ["narrow", "wide"]
    cell = ds.sel(rotations=True, box="wide")
    assert cell.layer_index.dtype == np.int32
    p = pypack.cell_pack(DATA / "study_v0_1_0.nc", rotations=False, box="narrow")
    assert p.positions.shape == (ds.n_particles.sel(rotations=False, box="narrow").values.item(), 2)
    assert (p.radii > 0).all() and p.spins is None
    old = pypack.Pack.from_netcdf(DATA / "pack_v0_1_0.nc")
    assert old.radii.size > 10 and 0.5 < old.phi < 0.91


@pytest.mark.parametrize("dimension", [2, 3])
def test_cell_pack_gives_the_stored_pack_with_velocities(tmp_path: Path, dimension: int
                                                         ) -> None:
    """The pack out of a study equals the part file of its task (positions, radii,
    velocities, spins: independent of the combine), for 2D and 3D, rotations on and
    off, and written as a pack file it reads back."""
    path = write(tmp_path, 'keep_velocities = true\npacks = 2\n[sweep]\n'
                 '"dynamics.rotations" = [true, false]\n',
                 base=BASE2 if dimension == 2 else BASE3)
    out = tmp_path / "s.nc"
    run_study(path, out, log=lambda m: None)
    tasks = {(t.cell_index, t.pack): t for t in plan(Study.from_toml(path), out)}
    for i, rot in enumerate((True, False)):
        p = pypack.cell_pack(out, pack=1, rotations=rot)
        part = pypack.Pack.from_netcdf(tasks[((i,), 1)].part)
        assert p.scene.domain.dimension == dimension
        np.testing.assert_array_equal(p.positions, part.positions)
        np.testing.assert_array_equal(p.velocities, part.velocities)
        np.testing.assert_array_equal(p.radii, part.radii)
        assert np.abs(p.velocities).max() > 0.0
        if rot:
            np.testing.assert_array_equal(p.spins, part.spins)
        else:
            assert p.spins is None
        assert p.phi == part.phi and p.info.n_particles == part.radii.size
        p.to_netcdf(tmp_path / f"p{i}.nc")
        np.testing.assert_array_equal(pypack.Pack.from_netcdf(tmp_path / f"p{i}.nc").positions,
                                      part.positions)


def test_without_keep_velocities_none_are_stored(tmp_path: Path) -> None:
    path = write(tmp_path, '[sweep]\n"dynamics.rotations" = [true, false]\n')
    ds = run_study(path, tmp_path / "s.nc", log=lambda m: None)
    assert not {"vx", "vy", "spin"} & set(ds.variables)
    p = pypack.cell_pack(ds, rotations=True)
    assert (p.velocities == 0).all() and p.spins is None


def test_a_wrong_cell_is_one_line_naming_the_coordinates(named: Path) -> None:
    ds = pypack.open_study(named)
    known = ("rotations (True, False), friction (0.4, 0.1, 0.2), box ('narrow', 'wide'), "
             "pack (0 to 1)")
    cases = [({"pack": 0, "rotations": True, "friction": 0.1, "color": "red"},
              "the study has no coordinate 'color'"),
             ({"pack": 0, "rotations": True, "friction": 0.3, "box": "wide"},
              "friction=0.3 is not a value of the study's coordinate friction"),
             ({"pack": 0, "rotations": True, "friction": 0.1}, "which box?"),
             ({"rotations": True, "friction": 0.1, "box": "wide"}, "which pack?"),
             ({"pack": 2, "rotations": True, "friction": 0.1, "box": "wide"},
              "pack must be an integer from 0 to 1")]
    for where, start in cases:
        with pytest.raises(ParameterError) as err:
            pypack.cell_pack(ds, **where)
        text = str(err.value)
        assert text.startswith(start) and known in text and "\n" not in text, text
    # as the command line gives them: text
    p = pypack.cell_pack(str(named), pack="1", rotations="true", friction="0.1", box="wide")
    q = pypack.study.cell_pack(ds.sel(pack=slice(None)), pack=1, rotations=True,
                               friction=0.1, box="wide")
    np.testing.assert_array_equal(p.positions, q.positions)


def test_resume_with_velocities_equals_an_uninterrupted_run(tmp_path: Path) -> None:
    """Parts lost (removed) and damaged are run again; the combined file, velocities
    and spins included, equals that of an uninterrupted run."""
    path = write(tmp_path, 'keep_velocities = true\npacks = 2\n[sweep]\n'
                           '"dynamics.rotations" = [true, false]\n[sweep.box]\nnarrow = {}\n'
                           'wide = { "domain.length" = 0.25 }\n')
    ref = run_study(path, tmp_path / "ref.nc", log=lambda m: None)
    out = tmp_path / "out.nc"
    run_study(path, out, log=lambda m: None)
    tasks = plan(Study.from_toml(path), out)
    Path(tasks[0].part).unlink()
    Path(tasks[3].part).write_bytes(b"\0" * 100)
    out.unlink()
    again = run_study(path, out, resume=True, log=lambda m: None)
    timing = ["wall_time", "layer_wall_time"]
    xr.testing.assert_identical(ref.drop_vars(timing).drop_attrs(),
                                again.drop_vars(timing).drop_attrs())
    assert "spin" in again and "vx" in again


def test_keep_velocities_must_be_a_boolean(tmp_path: Path) -> None:
    with pytest.raises(ParameterError, match="study key 'keep_velocities' must be true or "
                                             "false, got 'yes'"):
        Study.from_toml(write(tmp_path, 'keep_velocities = "yes"\n'))


def test_a_sweep_named_like_anothers_label_is_refused(tmp_path: Path) -> None:
    with pytest.raises(ParameterError, match="'_label'"):
        Study.from_toml(write(tmp_path, '[sweep.box]\na = {}\nb = {}\n'
                                        '[sweep.box_label]\nc = {}\nd = {}\n'))

