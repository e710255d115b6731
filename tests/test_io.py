"""Wrong files, damaged files and outputs that cannot be written, with real files: TOML
syntax errors, BOM and UTF-16 text, netCDF files pypack did not write, truncated and
altered files, a full tmpfs, a read-only bind mount, a path under a regular file."""

from __future__ import annotations

import os
import warnings
from pathlib import Path

import netCDF4
import numpy as np
import pytest
import xarray as xr
from faults import SCENE, read_only, tmpfs

import pypack
from pypack.files import durable, schema
from pypack.formats import describe
from pypack.scene.container import load_toml, read_toml


@pytest.fixture(scope="module")
def pack_file(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("pack") / "pack.nc"
    pypack.generate(pypack.Scene.from_toml_text(SCENE), seed=1).to_netcdf(path)
    return path


@pytest.fixture(scope="module")
def study_file(tmp_path_factory: pytest.TempPathFactory) -> Path:
    folder = tmp_path_factory.mktemp("study")
    (folder / "scene.toml").write_text(SCENE)
    (folder / "study.toml").write_text('base = "scene.toml"\npacks = 1\n')
    pypack.run_study(folder / "study.toml", folder / "study.nc")
    return folder / "study.nc"


# ---------------------------------------------------------------------------- TOML files

@pytest.mark.parametrize(("text", "where", "what"), [
    ("[domain]\ndimension = \n", "line 2, column 13", "invalid value"),
    ("[domain]\ndimension = 2\ndimension = 3\n", "line 3, column 14",
     "duplicate key 'dimension'"),
    ("[domain]\ndimension = 2\n[domain]\n", "line 3, column 8", "duplicate table [domain]"),
    ("[domain]\nlength = [0.3,\n", "line 3, column 1 (the end of the file)", "invalid value"),
    ("[domain\n", "line 1, column 8", "expected ']'"),
])
def test_toml_syntax_error_names_file_line_and_column(tmp_path: Path, text: str, where: str,
                                                       what: str) -> None:
    path = tmp_path / "bad.toml"
    path.write_text(text, encoding="utf-8")
    with pytest.raises(pypack.ParameterError) as err:
        pypack.Scene.from_toml(path)
    assert str(err.value).startswith(f"{path}, {where}: invalid TOML: {what}")


def test_toml_with_a_utf8_bom_is_read(tmp_path: Path) -> None:
    path = tmp_path / "bom.toml"
    path.write_bytes(b"\xef\xbb\xbf" + SCENE.encode())
    assert pypack.Scene.from_toml(path) == pypack.Scene.from_toml_text(SCENE)
    data, text = read_toml(path)
    assert text == SCENE and data["domain"]["dimension"] == 2


@pytest.mark.parametrize("encoding", ["utf-16", "utf-16-le", "utf-16-be", "utf-32"])
def test_utf16_toml_is_refused_naming_the_encoding(tmp_path: Path, encoding: str) -> None:
    path = tmp_path / "wide.toml"
    path.write_bytes(SCENE.encode(encoding))
    wide = "UTF-32" if encoding == "utf-32" else "UTF-16"
    with pytest.raises(pypack.ParameterError,
                       match=rf"^{path}: the file is {wide} text; TOML files must be UTF-8"):
        pypack.Scene.from_toml(path)


def test_non_utf8_toml_names_the_line_and_column(tmp_path: Path) -> None:
    path = tmp_path / "latin1.toml"
    path.write_bytes('[domain]\nname = "Düsseldorf"\n'.encode("latin-1"))
    with pytest.raises(pypack.ParameterError,
                       match=rf"^{path}, line 2, column 10: not UTF-8 text \(byte 0xfc\)"):
        load_toml(path)


def test_toml_loader_names_the_kind_of_file_found(tmp_path: Path, pack_file: Path) -> None:
    with pytest.raises(pypack.ParameterError,
                       match=rf"^{pack_file}: expected a scene TOML file, found a netCDF file"):
        pypack.Scene.from_toml(pack_file)
    png = tmp_path / "plot.toml"
    png.write_bytes(b"\x89PNG\r\n\x1a\n" + bytes(range(256)))
    with pytest.raises(pypack.ParameterError, match="found a PNG image"):
        load_toml(png)
    with pytest.raises(pypack.ParameterError, match=r"is a folder, expected a TOML file"):
        load_toml(tmp_path)
    with pytest.raises(pypack.ParameterError, match=r"missing\.toml: no such file"):
        load_toml(tmp_path / "missing.toml")


def test_wrong_scene_value_names_the_file_and_the_key(tmp_path: Path) -> None:
    path = tmp_path / "scene.toml"
    path.write_text(SCENE.replace("dimension = 2", "dimension = 4"))
    with pytest.raises(pypack.ParameterError, match=rf"^{path}: domain\.dimension"):
        pypack.Scene.from_toml(path)


def test_describe_kinds() -> None:
    assert describe(b"") == "an empty file"
    assert describe(b"CDF\x01\x00") == "a netCDF file"
    assert describe(b'a = "b"\n') == "a TOML file"
    assert describe(b"hello world\n") == "a text file"
    assert describe(bytes(range(256))) == "binary data"


# --------------------------------------------------------------------- wrong netCDF files

def test_pack_and_study_files_open_as_their_kind(pack_file: Path, study_file: Path) -> None:
    assert float(schema.open_pypack_dataset(pack_file, "pack").phi) > 0.5
    assert schema.open_pypack_dataset(study_file, "study").phi.dims == ("pack",)


def test_a_file_of_the_other_kind_is_refused(pack_file: Path, study_file: Path) -> None:
    with pytest.raises(pypack.ParameterError,
                       match=rf"^{pack_file}: this is a pypack pack file, not a study file; "
                             r"use `pypack export`"):
        schema.open_pypack_dataset(pack_file, "study")
    with pytest.raises(pypack.ParameterError,
                       match=rf"^{study_file}: this is a pypack study file, not a pack file; "
                             r"use `pypack report`"):
        pypack.Pack.from_netcdf(study_file)


def test_a_netcdf_file_pypack_did_not_write_is_refused(tmp_path: Path) -> None:
    path = tmp_path / "other.nc"
    xr.Dataset({"t": ("time", np.arange(3.0))}, attrs={"title": "weather"}).to_netcdf(
        path, engine="netcdf4")
    for kind in ("pack", "study"):
        with pytest.raises(pypack.ParameterError,
                           match=rf"^{path}: not a pypack {kind} file \(pypack did not write "
                                 r"it, no variable phi; its title: 'weather'\)"):
            schema.open_pypack_dataset(path, kind)


def test_a_pack_file_missing_a_variable_is_refused(tmp_path: Path, pack_file: Path) -> None:
    path = tmp_path / "cut.nc"
    xr.load_dataset(pack_file).drop_vars("radius").to_netcdf(path, engine="netcdf4")
    with pytest.raises(pypack.ParameterError,
                       match=rf"^{path}: not a pypack pack file \(no variable radius\)"):
        pypack.Pack.from_netcdf(path)


@pytest.mark.parametrize(("content", "found"), [
    (b"x,y\n1,2\n", "a text file"), (b"", "an empty file"), (SCENE.encode(), "a TOML file")])
def test_a_file_that_is_not_netcdf_is_refused(tmp_path: Path, content: bytes, found: str
                                              ) -> None:
    path = tmp_path / "pack.nc"
    path.write_bytes(content)
    with pytest.raises(pypack.ParameterError,
                       match=rf"^{path}: not a netCDF file \(expected a pypack pack file "
                             rf"written by `pypack pack -o`, found {found}\)"):
        pypack.Pack.from_netcdf(path)


# ------------------------------------------------------------------- checksums and damage

def test_every_array_is_written_with_a_checksum(pack_file: Path) -> None:
    with netCDF4.Dataset(pack_file) as nc:
        arrays = [v for v in nc.variables.values() if v.ndim]
        assert arrays and all(v.filters()["fletcher32"] for v in arrays)
    schema.verify_dataset(pack_file)


def test_checksum_false_writes_plain_arrays(tmp_path: Path, pack_file: Path) -> None:
    path = tmp_path / "plain.nc"
    durable.write_dataset(xr.load_dataset(pack_file), path, checksum=False)
    with netCDF4.Dataset(path) as nc:
        assert not nc["radius"].filters()["fletcher32"]


def _radius_offset(path: Path) -> int:
    raw = path.read_bytes()
    radius = xr.load_dataset(path).radius.values
    offset = raw.find(radius.astype("<f8").tobytes())
    assert offset > 0
    return offset + 8 * (radius.size // 2)


def test_an_altered_byte_is_found_by_its_checksum(tmp_path: Path, pack_file: Path) -> None:
    raw = bytearray(pack_file.read_bytes())
    raw[_radius_offset(pack_file) + 3] ^= 0x10          # one radius, slightly changed
    path = tmp_path / "altered.nc"
    path.write_bytes(raw)
    with pytest.raises(pypack.ParameterError,
                       match=rf"^{path}: damaged netCDF file: variable 'radius' cannot be read"):
        schema.verify_dataset(path)
    with pytest.raises(pypack.ParameterError, match=rf"^{path}: damaged netCDF file"):
        pypack.Pack.from_netcdf(path)


def test_altered_plain_file_goes_unnoticed_without_checksum(tmp_path: Path,
                                                            pack_file: Path) -> None:
    """The reason for the checksums: the same change in a file without them reads back."""
    path = tmp_path / "plain.nc"
    durable.write_dataset(xr.load_dataset(pack_file), path, checksum=False)
    raw = bytearray(path.read_bytes())
    raw[_radius_offset(path) + 3] ^= 0x10
    path.write_bytes(raw)
    schema.verify_dataset(path)


@pytest.mark.parametrize("keep", [0.3, 0.7, 0.95])
def test_a_truncated_file_is_damaged(tmp_path: Path, pack_file: Path, keep: float) -> None:
    raw = pack_file.read_bytes()
    path = tmp_path / "short.nc"
    path.write_bytes(raw[:int(keep * len(raw))])
    with pytest.raises(pypack.ParameterError, match=rf"^{path}: damaged netCDF file"):
        schema.verify_dataset(path)
    with pytest.raises(pypack.ParameterError, match=rf"^{path}: damaged"):
        pypack.Pack.from_netcdf(path)


def test_random_bytes_after_the_signature_are_damaged(tmp_path: Path) -> None:
    path = tmp_path / "noise.nc"
    path.write_bytes(b"\x89HDF\r\n\x1a\n" + np.random.default_rng(0).bytes(4096))
    with pytest.raises(pypack.ParameterError, match=rf"^{path}: damaged netCDF file"):
        schema.verify_dataset(path)
    with pytest.raises(pypack.ParameterError, match=rf"^{path}: damaged"):
        schema.open_pypack_dataset(path, "study")


# ------------------------------------------------------------------------ output safety

def _big() -> xr.Dataset:
    return xr.Dataset({"a": ("x", np.random.default_rng(1).random(40_000))})


def test_full_disk_names_the_file_and_leaves_no_part(tmp_path: Path) -> None:
    with tmpfs(tmp_path / "tiny", "64k") as disk:
        target = disk / "big.nc"
        with pytest.raises(durable.OutputError,
                           match=rf"^cannot write {target}: no space left on device"):
            durable.write_dataset(_big(), target)
        assert os.listdir(disk) == []


def test_an_interrupted_write_keeps_the_old_file_and_removes_its_temporary_file(
        tmp_path: Path, pack_file: Path) -> None:
    target = tmp_path / "out.nc"
    target.write_bytes(pack_file.read_bytes())
    before = target.read_bytes()
    seen: list[Path] = []

    def interrupt(tmp: Path) -> None:          # the dataset is written, not yet renamed
        seen.append(tmp)
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        durable.write_dataset(xr.load_dataset(pack_file), target, finish=interrupt)
    (tmp,) = seen
    assert tmp.parent == tmp_path and tmp.name.startswith(f".out.nc.{os.getpid()}.")
    assert tmp.name.endswith(durable.TMP_SUFFIX)
    assert target.read_bytes() == before and os.listdir(tmp_path) == ["out.nc"]


def test_full_disk_csv_export_leaves_no_part(tmp_path: Path, pack_file: Path) -> None:
    pack = pypack.Pack.from_netcdf(pack_file)
    with tmpfs(tmp_path / "tiny", "16k") as disk:
        (disk / "filler").write_bytes(b"x" * 14 * 1024)
        with pytest.raises(durable.OutputError, match="no space left on device"):
            pypack.export.to_csv(pack, disk / "pack.csv")
        assert os.listdir(disk) == ["filler"]


def test_check_output_refuses_a_disk_without_room(tmp_path: Path) -> None:
    with tmpfs(tmp_path / "tiny", "64k") as disk:
        with pytest.raises(durable.OutputError, match=r"not enough free space .*needs about 1\.0 MB"):
            durable.check_output(disk / "out.nc", size=10**6)
        durable.check_output(disk / "out.nc", size=1000)
        assert os.listdir(disk) == []                  # the probe file is removed


def test_read_only_folder_names_the_cause(tmp_path: Path, pack_file: Path) -> None:
    (tmp_path / "src").mkdir()
    with read_only(tmp_path / "src", tmp_path / "ro") as ro:
        with pytest.raises(durable.OutputError,
                           match=rf"^cannot write {ro / 'x.nc'}: read-only file system"):
            durable.check_output(ro / "x.nc")
        with pytest.raises(durable.OutputError, match="read-only file system"):
            durable.write_dataset(xr.load_dataset(pack_file), ro / "x.nc")
        with pytest.raises(durable.OutputError, match="read-only file system"):
            pypack.export.to_csv(pack_file, ro / "x.csv")
    assert os.listdir(tmp_path / "src") == []


def test_output_under_a_regular_file(tmp_path: Path, pack_file: Path) -> None:
    (tmp_path / "plain").write_text("not a folder")
    target = tmp_path / "plain" / "sub" / "x.nc"
    for call in (lambda: durable.check_output(target),
                 lambda: durable.write_dataset(xr.load_dataset(pack_file), target)):
        with pytest.raises(durable.OutputError,
                           match=rf"^cannot write {target}: its folder cannot be created, "
                                 rf"{tmp_path / 'plain'} is a file, not a folder"):
            call()


def test_check_output_refuses_an_input_by_any_spelling(tmp_path: Path) -> None:
    scene = tmp_path / "scene.toml"
    scene.write_text(SCENE)
    (tmp_path / "sub").mkdir()
    (tmp_path / "link.toml").symlink_to(scene)
    os.link(scene, tmp_path / "hard.toml")
    for spelling in (scene, tmp_path / "sub" / ".." / "scene.toml", tmp_path / "link.toml",
                     tmp_path / "hard.toml"):
        with pytest.raises(durable.OutputError, match="it is the input"):
            durable.check_output(spelling, inputs=[scene])
    with pytest.raises(durable.OutputError, match="it is a folder"):
        durable.check_output(tmp_path / "sub")
    assert durable.check_output(tmp_path / "new" / "out.nc", inputs=[scene]).parent.is_dir()


def test_pack_size_bound_is_above_the_file(pack_file: Path) -> None:
    scene = pypack.Scene.from_toml_text(SCENE)
    assert pack_file.stat().st_size < schema.pack_size_bound(scene) < 20 * pack_file.stat().st_size


# ------------------------------------------------------------- the scene at a glance

SCENES = {
    "box": (SCENE, {"domain_shape": "box", "periodic": 0, "size_law": "congruent"}),
    "periodic": (SCENE.replace("height = 0.12", "height = 0.12\nperiodic = true").replace(
        "radius = 0.01", 'distribution = "uniform"\nmin = 0.008\nmax = 0.012'),
        {"domain_shape": "box", "periodic": 1, "size_law": "uniform"}),
    "cylinder": ("""\
[domain]
dimension = 3
shape = "cylinder"
radius = 0.06
height = 0.04

[particles]
distribution = "lognormal"
median = 0.01
sigma = 0.1
min = 0.008
max = 0.012

[layers]
thickness = 0.04
density = 0.25

[dynamics]
settle_time = 0.2
""", {"domain_shape": "cylinder", "domain_radius": 0.06, "periodic": 0,
      "size_law": "lognormal"}),
}


@pytest.mark.parametrize("name", list(SCENES))
def test_pack_file_attributes_name_the_container_and_the_size_law(tmp_path: Path,
                                                                  name: str) -> None:
    """Global attributes read with netCDF4 itself: domain_shape, domain_radius (a
    cylinder only, absent for a box), periodic 0/1 and size_law, beside scene_toml; the
    round trip stays exact."""
    text, expected = SCENES[name]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", pypack.UnsettledPackWarning)
        pack = pypack.generate(pypack.Scene.from_toml_text(text), seed=2)
    path = tmp_path / "pack.nc"
    pack.to_netcdf(path)
    with netCDF4.Dataset(path) as nc:
        attrs = {key: nc.getncattr(key) for key in nc.ncattrs()}
    assert {key: attrs.get(key) for key in expected} == expected
    assert ("domain_radius" in attrs) == (name == "cylinder")
    assert "scene_toml" in attrs and attrs["dimension"] == (3 if name == "cylinder" else 2)
    back = pypack.Pack.from_netcdf(path)
    assert back.scene == pack.scene and back.phi == pack.phi
    for field in ("positions", "radii", "velocities", "spins", "layer"):
        np.testing.assert_array_equal(getattr(back, field), getattr(pack, field))
    assert back.to_dataset().attrs.keys() == pack.to_dataset().attrs.keys()


def test_a_pack_file_without_the_new_attributes_still_reads(tmp_path: Path,
                                                            pack_file: Path) -> None:
    """A file written before domain_shape, domain_radius, periodic and size_law existed:
    the scene comes from scene_toml."""
    old = tmp_path / "old.nc"
    old.write_bytes(pack_file.read_bytes())
    with netCDF4.Dataset(old, "a") as nc:
        for key in ("domain_shape", "periodic", "size_law"):
            nc.delncattr(key)
        assert "domain_radius" not in nc.ncattrs()
    schema.verify_dataset(old)
    back, new = pypack.Pack.from_netcdf(old), pypack.Pack.from_netcdf(pack_file)
    assert back.scene == new.scene == pypack.Scene.from_toml_text(SCENE)
    np.testing.assert_array_equal(back.positions, new.positions)
