"""``Pack.info`` is a typed, frozen :class:`~pypack.packing.records.PackInfo` that still
reads as the mapping a pack file stores, and files written before an entry existed
read back without it."""

from __future__ import annotations

import copy
import dataclasses
import json
import pickle

import netCDF4
import numpy as np
import pytest
from conftest import small_scene

import pypack
from pypack.packing.records import PackInfo

pytestmark = pytest.mark.filterwarnings("ignore::pypack.UnsettledPackWarning")

#: The entries of a pack's info, in the order a file stores them.
KEYS = ["n_particles", "n_layers", "height", "height_max", "wall_time_s", "steps",
        "particle_steps", "max_overlap", "kinetic_energy", "dt", "seed", "spawn_key",
        "version", "stop", "threads", "settled", "ke_ratio", "contacts_per_particle",
        "placement", "radii_not_placed", "engine", "ranks"]

#: The info of a pack file of the first pypack that wrote one: no settled, ke_ratio,
#: contacts_per_particle (added later), placement, radii_not_placed (later still).
OLD_INFO = {"n_particles": 57, "n_layers": 3, "height": 0.1234, "height_max": 0.1311,
            "wall_time_s": 1.5, "steps": 15000, "particle_steps": 570000,
            "max_overlap": 0.0021, "kinetic_energy": 1.25e-05, "dt": 0.0001, "seed": 7,
            "spawn_key": [0, 2], "version": "0.1.0", "stop": "surface", "threads": 1}


@pytest.fixture(scope="module")
def pack() -> pypack.Pack:
    return pypack.generate(small_scene(2, **{"dynamics.settle_time": 0.2}), seed=3)


def test_attributes_and_mapping_agree_with_the_pack(pack: pypack.Pack) -> None:
    info = pack.info
    assert isinstance(info, PackInfo)
    assert info.n_particles == info["n_particles"] == pack.radii.size
    assert info.n_layers == info["n_layers"] == pack.layers["added"].size
    assert info.height_max == info["height_max"] == float(np.max(pack.positions[:, 1]
                                                                 + pack.radii))
    assert info.seed == 3 and info.spawn_key == () and info["spawn_key"] == []
    assert info.version == pypack.__version__ and info.threads == 1
    assert info.stop == "surface" and info.placement == "law"
    assert info.engine == "fortran" and info.ranks == 1
    assert list(info) == list(info.keys()) == KEYS and len(info) == len(KEYS)
    assert dict(info.items()) == {k: info[k] for k in KEYS}
    assert info.get("settled") is info.settled and info.get("nothing", 5) == 5
    assert "steps" in info and "nothing" not in info
    with pytest.raises(KeyError):
        info["nothing"]
    plain = info.to_dict()
    assert type(plain) is dict and list(plain) == KEYS
    assert json.loads(json.dumps(plain)) == plain
    assert info == plain and PackInfo.from_mapping(plain) == info


def test_the_record_travels_to_worker_processes(pack: pypack.Pack) -> None:
    """A study's workers send packs between processes: the record pickles as it is."""
    back = pickle.loads(pickle.dumps(pack.info))
    assert isinstance(back, PackInfo) and back == pack.info and back.to_dict() == pack.info
    assert copy.deepcopy(pack.info) == pack.info


def test_the_record_is_frozen(pack: pypack.Pack) -> None:
    with pytest.raises(dataclasses.FrozenInstanceError):
        pack.info.n_particles = 1                           # type: ignore[misc]
    with pytest.raises(TypeError):
        pack.info["n_particles"] = 1                        # type: ignore[index]
    changed = pack.info.replace(seed=99)
    assert changed.seed == 99 and pack.info.seed == 3


def test_round_trip_through_a_pack_file(pack: pypack.Pack, tmp_path) -> None:
    path = tmp_path / "pack.nc"
    pack.to_netcdf(path)
    with netCDF4.Dataset(path) as nc:
        stored = json.loads(nc.getncattr("info_json"))
    assert list(stored) == KEYS and stored == pack.info.to_dict()
    back = pypack.Pack.from_netcdf(path)
    assert isinstance(back.info, PackInfo) and back.info == pack.info
    assert back.info.spawn_key == () and back.info.settled is pack.info.settled
    assert back.info.extra == {}


def test_an_old_file_reads_without_the_newer_entries(pack: pypack.Pack, tmp_path) -> None:
    path = tmp_path / "old.nc"
    pack.to_netcdf(path)
    with netCDF4.Dataset(path, "a") as nc:
        nc.setncattr("info_json", json.dumps(OLD_INFO))
    old = pypack.Pack.from_netcdf(path).info
    assert isinstance(old, PackInfo)
    assert list(old) == list(OLD_INFO) and old == OLD_INFO
    assert old.n_particles == 57 and old.spawn_key == (0, 2) and old["spawn_key"] == [0, 2]
    for key in ("settled", "ke_ratio", "contacts_per_particle", "placement",
                "radii_not_placed"):
        assert getattr(old, key) is None and key not in old and old.get(key) is None
        with pytest.raises(KeyError):
            old[key]
    # written again, the file holds what it held: no entry is invented
    again = tmp_path / "again.nc"
    pypack.Pack.from_netcdf(path).to_netcdf(again)
    with netCDF4.Dataset(again) as nc:
        assert json.loads(nc.getncattr("info_json")) == OLD_INFO


def test_entries_of_a_newer_file_are_kept(pack: pypack.Pack, tmp_path) -> None:
    path = tmp_path / "newer.nc"
    pack.to_netcdf(path)
    newer = {**pack.info.to_dict(), "cpu_time_s": 2.5, "notes": {"by": "a later pypack"}}
    with netCDF4.Dataset(path, "a") as nc:
        nc.setncattr("info_json", json.dumps(newer))
    info = pypack.Pack.from_netcdf(path).info
    assert info.extra == {"cpu_time_s": 2.5, "notes": {"by": "a later pypack"}}
    assert info["cpu_time_s"] == 2.5 and info.to_dict() == newer and list(info) == list(newer)
    with pytest.raises(ValueError, match="n_layers"):
        PackInfo(extra={"n_layers": 3})


def test_a_pack_made_with_a_dict_gets_a_record() -> None:
    """A pack built by hand, or a study's cell (``pypack.study.ensemble.cell_pack``),
    passes the entries it has as a dict."""
    scene = small_scene(2)
    made = pypack.Pack(scene, np.zeros((1, 2)), np.ones(1), np.zeros((1, 2)), None,
                       np.zeros(1, dtype=np.int64), 0.5, {"n_layers": 2, "height": 0.1})
    assert isinstance(made.info, PackInfo)
    assert made.info.n_layers == 2 and made.info.height == 0.1 and made.info.seed is None
    assert dict(made.info) == {"n_layers": 2, "height": 0.1}
    bare = pypack.Pack(scene, np.zeros((0, 2)), np.zeros(0), np.zeros((0, 2)), None,
                       np.zeros(0, dtype=np.int64), 0.0)
    assert bare.info == {} and len(bare.info) == 0


def test_the_info_copies_into_a_plain_dict_as_it_did_when_it_was_one() -> None:
    info = PackInfo.from_mapping({"n_particles": 3, "seed": 1, "spawn_key": [0, 2]})
    copied = info.copy()
    assert type(copied) is dict and copied == {"n_particles": 3, "seed": 1, "spawn_key": [0, 2]}
    merged = info | {"note": "x"}
    assert type(merged) is dict and merged["note"] == "x" and merged["n_particles"] == 3
    assert json.loads(json.dumps(info.to_dict())) == copied
