"""``pypack deck`` (a pure LAMMPS input that runs Algorithm 1) run by the real ``lmp`` of
the LAMMPS wheel, on one rank and under ``mpiexec -n 2``, and ``pypack import`` of its
dump; and the dump -> pack round trip of any pack."""

from __future__ import annotations

import shutil
import subprocess
import sys
from collections.abc import Callable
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


def test_a_deck_makes_the_checks_of_a_pack_run() -> None:
    """What a pack run refuses before its first step, a deck refuses too: a settling
    stage shorter than the step, and a load the contact stiffness cannot carry within
    dynamics.max_overlap (docs/model.md §3)."""
    scene = pypack.Scene.from_dict(BOX)
    with pytest.raises(ParameterError, match=r"dynamics\.settle_time = 1e-07 s is shorter"):
        lammps_deck(scene.replace(**{"dynamics.dt": "auto", "dynamics.settle_time": 1e-7}))
    with pytest.raises(ParameterError, match=r"raise material\.young"):
        lammps_deck(scene.replace(**{"material.young": 1e3, "dynamics.dt": 1e-4}))


# ------------------------------------------------------------ what an import refuses

def edited_dump(source: Path, target: Path, *, header: str | None = None,
                box: list[str] | None = None,
                rows: Callable[[list[list[str]], list[str]], list[list[str]]] | None = None,
                ) -> None:
    """``source`` rewritten as ``target``: its ATOMS header line, box lines or rows
    (each a list of words, given with the column names) replaced; NUMBER OF ATOMS follows
    the rows."""
    lines = source.read_text().splitlines()
    head = next(i for i, line in enumerate(lines) if line.startswith("ITEM: ATOMS"))
    names = lines[head].split()[2:]
    table = [line.split() for line in lines[head + 1:]]
    if rows is not None:
        table = rows(table, names)
    boxed = next(i for i, line in enumerate(lines) if line.startswith("ITEM: BOX BOUNDS"))
    bounds = box if box is not None else lines[boxed + 1:boxed + 4]
    out = (lines[:3] + [str(len(table))] + lines[boxed:boxed + 1] + bounds
           + [header or lines[head]] + [" ".join(row) for row in table])
    target.write_text("\n".join(out) + "\n")


def test_an_import_refuses_a_dump_of_another_box(tmp_path: Path) -> None:
    """A dump whose box across the floor is not the scene's is of another scene: one
    line that names both boxes and the keys; the height of the box is free (LAMMPS's
    grows with the bed)."""
    scene = exported_dump(tmp_path)
    wider = scene.replace(**{"domain.length": 0.3})
    with pytest.raises(ParameterError, match=r"x in \[0, 0\.2\] x y in \[0, 0\.2\] m, not "
                       r"the scene's x in \[0, 0\.3\].*domain\.length = 0\.3 m"):
        pack_from_dump(tmp_path / "a.dump", wider)
    edited_dump(tmp_path / "a.dump", tmp_path / "tall.dump",
                box=["0.0 0.2", "0.0 0.2", "0.0 7.5"])
    assert pack_from_dump(tmp_path / "tall.dump", scene).info["n_particles"] == 432
    (tmp_path / "scene.toml").write_text(wider.to_toml())
    out = cli("import", "a.dump", "--scene", "scene.toml", "-o", "b.nc", cwd=tmp_path)
    assert out.returncode == 2 and len(out.stderr.strip().splitlines()) == 1
    assert "its box (ITEM: BOX BOUNDS)" in out.stderr and not (tmp_path / "b.nc").exists()


@pytest.mark.parametrize("change, message", [
    ("repeated id", r"repeats atom ids \(id 1 twice\)"),
    ("no id", r"has no column id"),
    ("one spin", r"has omegax but no omegay, omegaz"),
    ("half a layer", r"its column layer must hold whole numbers >= 0"),
    ("triclinic", r"has a triclinic box"),
    ("general triclinic", r"has a triclinic box"),
    ("two box lines", r"3 lines of box bounds lo hi"),
    ("no box", r"has no 'ITEM: BOX BOUNDS' line"),
    ("no column", r"names no column"),
])
def test_an_import_refuses_a_malformed_dump_in_one_line(tmp_path: Path, change: str,
                                                        message: str) -> None:
    scene = exported_dump(tmp_path)
    source, target = tmp_path / "a.dump", tmp_path / "bad.dump"
    names = next(line for line in source.read_text().splitlines()
                 if line.startswith("ITEM: ATOMS")).split()[2:]
    if change == "repeated id":
        edited_dump(source, target, rows=lambda t, n: [*t[:-1], [t[0][0], *t[-1][1:]]])
    elif change == "no id":
        edited_dump(source, target, header="ITEM: ATOMS " + " ".join(["atom", *names[1:]]))
    elif change == "one spin":
        edited_dump(source, target, header="ITEM: ATOMS " + " ".join([*names, "omegax"]),
                    rows=lambda t, n: [[*row, "0.0"] for row in t])
    elif change == "half a layer":
        edited_dump(source, target, rows=lambda t, n: [[*row[:-1], "0.5"] for row in t])
    elif change == "triclinic":
        text = source.read_text().replace("ITEM: BOX BOUNDS ff ff ff",
                                          "ITEM: BOX BOUNDS xy xz yz ff ff ff")
        target.write_text(text)
    elif change == "general triclinic":
        text = source.read_text().replace("ITEM: BOX BOUNDS ff ff ff",
                                          "ITEM: BOX BOUNDS abc origin ff ff ff")
        target.write_text(text)
    elif change == "two box lines":
        lines = source.read_text().splitlines()
        target.write_text("\n".join(lines[:7] + lines[8:]) + "\n")
    elif change == "no box":
        lines = source.read_text().splitlines()
        target.write_text("\n".join(lines[:4] + lines[8:]) + "\n")
    else:
        edited_dump(source, target, header="ITEM: ATOMS")
    with pytest.raises(ParameterError, match=message) as caught:
        pack_from_dump(target, scene)
    assert "\n" not in str(caught.value)


def test_an_import_wraps_a_periodic_pack_into_its_cell(tmp_path: Path) -> None:
    """LAMMPS wraps a periodic axis only when it rebuilds its neighbour lists, so a
    dump may hold centres a period outside [0, L): they come back inside, where the
    pack file keeps them (docs/model.md §1), with the same phi."""
    scene = pypack.Scene.from_dict(DECK_SCENES["periodic"])
    pack = pypack.generate(scene, 3)
    pack.to_netcdf(tmp_path / "a.nc")
    assert cli("export", "a.nc", "--format", "dump", "-o", "a.dump",
               cwd=tmp_path).returncode == 0

    def shift(table: list[list[str]], names: list[str]) -> list[list[str]]:
        x, y = names.index("x"), names.index("y")
        for k, row in enumerate(table):
            row[x if k % 2 else y] = repr(float(row[x if k % 2 else y]) + (0.2 if k % 4 < 2
                                                                           else -0.2))
        return table

    edited_dump(tmp_path / "a.dump", tmp_path / "out.dump", rows=shift)
    back = pack_from_dump(tmp_path / "out.dump", scene)
    assert np.all((back.positions[:, :2] >= 0.0) & (back.positions[:, :2] < 0.2))
    np.testing.assert_allclose(back.positions, pack.positions, rtol=0, atol=1e-15)
    assert back.phi == pytest.approx(pack.phi, abs=1e-12)


def test_an_import_checks_the_layer_log_beside_the_dump(tmp_path: Path) -> None:
    """``<dump>.layers``: a malformed one is refused in one line naming its file and
    line; one of another run (its layers do not add up to the dump's particles) is
    left out with a warning; layers that hold fewer particles than pypack's RSA count
    for one (LAMMPS's create_atoms ran out of tries) are named in a warning."""
    scene = exported_dump(tmp_path)
    dump, log = tmp_path / "a.dump", tmp_path / "a.dump.layers"
    full = layer_count(scene)
    header = "# " + " ".join(("layer", "added", "height", "height_max", "kinetic_energy",
                              "elapsed", "steps"))

    def lines(*added: int) -> str:
        return "\n".join([header] + [f"{k} {a} 0.05 0.06 1e-9 {k + 1.0} 1000"
                                     for k, a in enumerate(added)]) + "\n"

    for text, where in [(header + "\n", "has no layer line"),
                        (f"# layer added\n0 {full}\n", "line 1: the columns layer added"),
                        (lines(full, full).replace(f"1 {full}", f"1 {full}.5"),
                         "line 3 is malformed"),
                        (lines(full, full).replace(f"1 {full}", f"2 {full}"),
                         "line 3 is malformed"),
                        (lines(full, full) + "2 1 2\n", "line 4 is malformed: 3 columns")]:
        log.write_text(text)
        with pytest.raises(ParameterError, match=where) as caught:
            pack_from_dump(dump, scene)
        assert "a.dump.layers" in str(caught.value) and "\n" not in str(caught.value)
    log.write_text(lines(full, full))                  # two of the dump's three layers
    with pytest.warns(UserWarning, match=f"its 2 layers add {2 * full}, the dump has "
                      f"{3 * full}"):
        pack = pack_from_dump(dump, scene)
    np.testing.assert_array_equal(pack.layers["added"], [full] * 3)
    assert np.isnan(pack.layers["height"]).all()

    def drop(table: list[list[str]], names: list[str]) -> list[list[str]]:
        return [row for row in table if not (row[-1] == "1" and int(row[0]) % 10 == 0)]

    edited_dump(dump, tmp_path / "short.dump", rows=drop)
    scene = scene.replace(**{"domain.height": 0.05})    # the thinner bed is still finished
    fewer = int(np.sum(np.loadtxt(tmp_path / "short.dump", skiprows=9)[:, -1] == 1))
    (tmp_path / "short.dump.layers").write_text(lines(full, fewer, full))
    with pytest.warns(UserWarning, match=rf"1 of 3 layers are under-filled, layer 1 "
                      rf"\(\+{fewer}\) of the {full} particles"):
        pack = pack_from_dump(tmp_path / "short.dump", scene)
    np.testing.assert_array_equal(pack.layers["added"], [full, fewer, full])
    np.testing.assert_array_equal(pack.layers["steps"], [1000] * 3)
    log.write_text(lines(full, full, full).replace("1000\n", "1000   # settled\n", 1))
    assert pack_from_dump(dump, scene.replace(**{"domain.height": 0.05})).layers[
        "steps"].tolist() == [1000] * 3                # a comment may end a line


def test_a_layer_log_gives_a_dump_without_a_layer_column_its_layers(tmp_path: Path) -> None:
    """A dump with no layer column and a ``<dump>.layers`` that holds its particles: in
    the order of the ids 1..N (a deck's), the log gives each particle its layer; with
    other ids it cannot, and is left out with a warning."""
    scene = exported_dump(tmp_path)
    full = layer_count(scene)
    pack = pypack.Pack.from_netcdf(tmp_path / "a.nc")
    (tmp_path / "a.dump.layers").write_text(
        "# layer added height height_max kinetic_energy elapsed steps\n"
        + "".join(f"{k} {full} 0.05 0.06 1e-9 {k + 1.0} 1000\n" for k in range(3)))

    def no_layer(table: list[list[str]], names: list[str]) -> list[list[str]]:
        return [row[:-1] for row in table]

    header = "ITEM: ATOMS id type x y z radius vx vy vz"
    edited_dump(tmp_path / "a.dump", tmp_path / "b.dump", header=header, rows=no_layer)
    (tmp_path / "b.dump.layers").write_text((tmp_path / "a.dump.layers").read_text())
    back = pack_from_dump(tmp_path / "b.dump", scene)
    assert np.all(np.diff(pack.layer) >= 0)         # the export numbers ids in layers
    np.testing.assert_array_equal(back.layer, pack.layer)
    np.testing.assert_array_equal(back.layers["steps"], [1000] * 3)

    def renumbered(table: list[list[str]], names: list[str]) -> list[list[str]]:
        return [[str(2 * int(row[0])), *row[1:-1]] for row in table]

    edited_dump(tmp_path / "a.dump", tmp_path / "c.dump", header=header, rows=renumbered)
    (tmp_path / "c.dump.layers").write_text((tmp_path / "a.dump.layers").read_text())
    with pytest.warns(UserWarning, match=r"no layer column, and its ids are not 1\.\.N"):
        other = pack_from_dump(tmp_path / "c.dump", scene)
    assert other.layers["added"].tolist() == [3 * full] and not other.layer.any()
