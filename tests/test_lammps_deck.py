"""``pypack deck`` (a pure LAMMPS input that runs Algorithm 1) run by the real ``lmp`` of
the LAMMPS wheel, on one rank and under ``mpiexec -n 2``, and ``pypack import`` of its
dump; and the dump -> pack round trip of any pack."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from export_clients import lammps_env, lammps_exe
from test_cf import compliance

import pypack
from pypack.errors import ParameterError
from pypack.export.deck import lammps_deck, layer_count
from pypack.export.from_dump import pack_from_dump
from pypack.packing.generate import bed_height
from pypack.testing.checks import check_pack

MPIEXEC = shutil.which("mpiexec", path=str(Path(sys.executable).parent))
needs_lmp = pytest.mark.skipif(lammps_env() is None, reason='LAMMPS is not installed: pip '
                               'install "pypack[lammps]" (workflows/engines records runs)')

BOX = {"domain": {"dimension": 3, "length": 0.2, "width": 0.2, "height": 0.08},
       "particles": {"radius": 0.01},
       "layers": {"thickness": 0.06, "density": 0.25}}
DECK_SCENES = {
    "box": BOX,
    "box-max": {**BOX, "layers": {**BOX["layers"], "stop": "max"}},
    "periodic": {**BOX, "domain": {**BOX["domain"], "periodic": True}},
    "box2d": {"domain": {"dimension": 2, "length": 0.5, "height": 0.1},
              "particles": {"radius": 0.01}},
    "mindlin": {**BOX, "material": {"tangential": "mindlin"}, "dynamics": {"dt": "auto"}},
}


def cli(*args: str, cwd: Path | None = None) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "pypack", *args], capture_output=True,
                          text=True, timeout=120, cwd=cwd)


def run_deck(folder: Path, scene: pypack.Scene, ranks: int = 1, seed: int = 1) -> Path:
    (folder / "scene.toml").write_text(scene.to_toml())
    out = cli("deck", "scene.toml", "-o", "in.pack", "--seed", str(seed), cwd=folder)
    assert out.returncode == 0, out.stderr
    command = [lammps_exe() or "lmp", "-in", "in.pack", "-log", "none", "-screen", "none"]
    if ranks > 1:
        command = [MPIEXEC or "mpiexec", "-n", str(ranks), *command]
    done = subprocess.run(command, cwd=folder, env=lammps_env(), capture_output=True,
                          text=True, timeout=300)
    assert done.returncode == 0, done.stdout[-2000:] + done.stderr[-2000:]
    return folder / "pack.dump"


@needs_lmp
@pytest.mark.parametrize("name", sorted(DECK_SCENES))
def test_a_deck_builds_the_pack_and_imports_with_its_own_stop_rule(tmp_path: Path,
                                                                    name: str) -> None:
    """The deck's loop, in LAMMPS variables alone, stops at the first layer whose bed
    height reaches H_d; its height is pypack's rule computed independently from the
    imported dump (1e-12 m); every layer has pypack's RSA count; the imported pack passes
    pypack's checks (inside, overlaps, at rest, H_d)."""
    scene = pypack.Scene.from_dict(DECK_SCENES[name])
    dump = run_deck(tmp_path, scene)
    out = cli("import", "pack.dump", "-o", "pack.nc", cwd=tmp_path)
    assert out.returncode == 0, out.stderr
    pack = pypack.Pack.from_netcdf(tmp_path / "pack.nc")
    assert pack.info["engine"] == "lammps"
    log = np.loadtxt(str(dump) + ".layers", ndmin=2)
    assert log[-1, 2] >= scene.domain.height > log[:-1, 2].max(initial=0.0)
    assert abs(log[-1, 2] - bed_height(pack.positions, pack.radii, scene)) < 1e-12
    assert abs(log[-1, 3] - pack.info["height_max"]) < 1e-12
    np.testing.assert_array_equal(pack.layers["added"], layer_count(scene))
    np.testing.assert_array_equal(np.bincount(pack.layer), pack.layers["added"])
    assert check_pack(pack, loose_ok=True).problems == ()


@needs_lmp
@pytest.mark.skipif(MPIEXEC is None, reason="mpiexec is not installed (pip install mpich)")
def test_a_deck_runs_on_two_ranks(tmp_path: Path) -> None:
    scene = pypack.Scene.from_dict(BOX)
    run_deck(tmp_path, scene, ranks=2)
    pack = pack_from_dump(tmp_path / "pack.dump")
    assert pack.info["height"] >= scene.domain.height
    assert check_pack(pack, loose_ok=True).problems == ()


@pytest.mark.parametrize("changes, key", [
    ({"particles.distribution": "gaussian"}, "particles.distribution"),
    ({"forces.nearfield.alpha1": 1e-3, "forces.nearfield.beta1": 100.0,
      "forces.nearfield.cutoff": 0.005}, "forces.nearfield"),
    ({"dynamics.active_depth": 4.0}, "dynamics.active_depth"),
])
def test_what_a_deck_cannot_run_is_refused(changes: dict, key: str) -> None:
    scene = pypack.Scene.from_dict(BOX).replace(**changes)
    with pytest.raises(ParameterError, match=key.replace(".", r"\.")):
        lammps_deck(scene)
    cylinder = pypack.Scene.from_dict({**BOX, "domain": {"dimension": 3, "shape": "cylinder",
                                                         "radius": 0.1, "height": 0.08}})
    with pytest.raises(ParameterError, match="domain.shape"):
        lammps_deck(cylinder)


def test_the_deck_command_checks_its_output(tmp_path: Path) -> None:
    (tmp_path / "scene.toml").write_text(pypack.Scene.from_dict(BOX).to_toml())
    out = cli("deck", "scene.toml", "-o", "in.nc", cwd=tmp_path)
    assert out.returncode == 2 and "a LAMMPS input" in out.stderr
    out = cli("deck", "scene.toml", "-o", "in.pack", "--seed", "-1", cwd=tmp_path)
    assert out.returncode == 2
    out = cli("deck", "scene.toml", "-o", "in.pack", "--seed", str(2**31), cwd=tmp_path)
    assert out.returncode == 2 and "a deck's seed must be in [0," in out.stderr
    for name in ("my pack.dump", "pack$.dump", 'a"b'):
        out = cli("deck", "scene.toml", "-o", "in.pack", "--dump", name, cwd=tmp_path)
        assert out.returncode == 2 and "--dump" in out.stderr, out.stderr
    assert not (tmp_path / "in.pack").exists() and not (tmp_path / "in.nc").exists()


# ------------------------------------------------------------------- the round trip

@pytest.mark.parametrize("where", ["box", "periodic", "box2d", "cylinder"])
def test_a_pack_comes_back_from_its_dump_unchanged(tmp_path: Path, where: str) -> None:
    """pack -> ``pypack export --format dump`` -> ``pypack import --scene``: the same
    positions, radii, velocities and layers, digit for digit, and so the same phi and
    bed height."""
    scenes = {"box": BOX, "periodic": DECK_SCENES["periodic"], "box2d": DECK_SCENES["box2d"],
              "cylinder": {**BOX, "domain": {"dimension": 3, "shape": "cylinder",
                                             "radius": 0.1, "height": 0.06}}}
    scene = pypack.Scene.from_dict(scenes[where])
    pack = pypack.generate(scene, 2)
    pack.to_netcdf(tmp_path / "a.nc")
    (tmp_path / "scene.toml").write_text(scene.to_toml())
    assert cli("export", "a.nc", "--format", "dump", "-o", "a.dump",
               cwd=tmp_path).returncode == 0
    out = cli("import", "a.dump", "--scene", "scene.toml", "-o", "b.nc", cwd=tmp_path)
    assert out.returncode == 0, out.stderr
    back = pypack.Pack.from_netcdf(tmp_path / "b.nc")
    np.testing.assert_array_equal(back.positions, pack.positions)
    np.testing.assert_array_equal(back.radii, pack.radii)
    np.testing.assert_array_equal(back.velocities, pack.velocities)
    np.testing.assert_array_equal(back.layer, pack.layer)
    assert back.phi == pack.phi and back.info["height"] == pack.info["height"]
    np.testing.assert_array_equal(back.layers["added"], pack.layers["added"])
    if where == "box":        # its unrecorded layer values (NaN) keep the file CF-clean
        assert compliance(tmp_path / "b.nc") == ([], [])


def exported_dump(folder: Path) -> pypack.Scene:
    """A pack of BOX exported as ``folder/a.dump`` by the command line; its scene."""
    scene = pypack.Scene.from_dict(BOX)
    pypack.generate(scene, 2).to_netcdf(folder / "a.nc")
    assert cli("export", "a.nc", "--format", "dump", "-o", "a.dump",
               cwd=folder).returncode == 0
    return scene


def test_an_import_names_what_is_missing(tmp_path: Path) -> None:
    scene = exported_dump(tmp_path)
    out = cli("import", "a.dump", "-o", "b.nc", cwd=tmp_path)       # no scene anywhere
    assert out.returncode == 2 and "--scene" in out.stderr
    assert len(out.stderr.strip().splitlines()) == 1
    text = (tmp_path / "a.dump").read_text().splitlines()
    (tmp_path / "cut.dump").write_text("\n".join(text[:-5]) + "\n")
    (tmp_path / "scene.toml").write_text(scene.to_toml())
    out = cli("import", "cut.dump", "--scene", "scene.toml", "-o", "c.nc", cwd=tmp_path)
    assert out.returncode == 2 and "cut short" in out.stderr
    out = cli("import", "scene.toml", "--scene", "scene.toml", "-o", "d.nc", cwd=tmp_path)
    assert out.returncode == 2 and "not a LAMMPS text dump" in out.stderr
    assert not any((tmp_path / f).exists() for f in ("b.nc", "c.nc", "d.nc"))
    head = next(i for i, line in enumerate(text) if line.startswith("ITEM: ATOMS"))
    names = text[head].split()[2:]
    k = names.index("z")
    rows = [" ".join(v for j, v in enumerate(line.split()) if j != k)
            for line in text[head + 1:]]
    header = "ITEM: ATOMS " + " ".join(n for n in names if n != "z")
    (tmp_path / "flat.dump").write_text("\n".join(text[:head] + [header] + rows) + "\n")
    with pytest.raises(ParameterError, match="has no column z"):
        pack_from_dump(tmp_path / "flat.dump", scene)


def test_an_import_of_an_unfinished_run_warns(tmp_path: Path) -> None:
    taller = exported_dump(tmp_path).replace(**{"domain.height": 0.5})
    with pytest.warns(pypack.UnsettledPackWarning, match="below domain.height = 0.5 m"):
        pack_from_dump(tmp_path / "a.dump", taller)


def test_an_import_keeps_no_file_of_a_failed_read(tmp_path: Path) -> None:
    (tmp_path / "empty.dump").write_text("")
    out = cli("import", "empty.dump", "--scene", "nowhere.toml", "-o", "e.nc", cwd=tmp_path)
    assert out.returncode == 2 and not (tmp_path / "e.nc").exists()
