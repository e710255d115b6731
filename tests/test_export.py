"""Exports: the LAMMPS data file parsed back (and read by LAMMPS when installed), the
VTK PolyData file parsed as XML and read by VTK (when installed), CSV round trip."""

from __future__ import annotations

import base64
import importlib.util
import math
import os
import re
import shutil
import subprocess
import sys
import warnings
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest
from conftest import small_scene

import pypack
from pypack import export


@pytest.fixture(scope="module", params=[2, 3], ids=["2d", "3d"])
def pack(request: pytest.FixtureRequest) -> pypack.Pack:
    return pypack.generate(small_scene(request.param), seed=4)


def xyz(pack: pypack.Pack) -> np.ndarray:
    pos = pack.positions
    return np.column_stack([pos, np.zeros(len(pos))]) if pos.shape[1] == 2 else pos


# ---------------------------------------------------------------------------------------
# LAMMPS
# ---------------------------------------------------------------------------------------


def parse_lammps(path: Path) -> dict[str, object]:
    """A small independent reader of the data file: header, box, sections."""
    lines = path.read_text().splitlines()
    out: dict[str, object] = {"comment": lines[0], "box": {}}
    sections: dict[str, list[list[float]]] = {}
    current = None
    for line in lines[1:]:
        text = line.split("#")[0].strip()
        if not text:
            continue
        words = text.split()
        if words[-1] == "atoms":
            out["atoms"] = int(words[0])
        elif words[-2:] == ["atom", "types"]:
            out["types"] = int(words[0])
        elif len(words) == 4 and words[2].endswith("lo"):
            out["box"][words[2][0]] = (float(words[0]), float(words[1]))  # type: ignore[index]
        elif words[0] in ("Atoms", "Velocities"):
            current = words[0]
            sections[current] = []
        else:
            assert current is not None, line
            sections[current].append([float(w) for w in words])
    out.update({k: np.array(v) for k, v in sections.items()})
    return out


def test_lammps_data_file_parsed_back(pack: pypack.Pack, tmp_path: Path) -> None:
    path = export.to_lammps(pack, tmp_path / "pack.data")
    d = parse_lammps(path)
    n = len(pack.radii)
    assert d["atoms"] == n and d["types"] == 1
    atoms = d["Atoms"]
    assert isinstance(atoms, np.ndarray) and atoms.shape == (n, 7)
    np.testing.assert_array_equal(atoms[:, 0], np.arange(1, n + 1))
    np.testing.assert_array_equal(atoms[:, 1], 1)
    np.testing.assert_array_equal(atoms[:, 2], 2 * pack.radii)          # exact: %.17g
    np.testing.assert_array_equal(atoms[:, 3], pack.scene.particles.density)
    np.testing.assert_array_equal(atoms[:, 4:7], xyz(pack))
    box = d["box"]
    assert isinstance(box, dict)
    dom = pack.scene.domain
    assert box["x"] == (0.0, dom.length)
    pos = xyz(pack)
    for axis, name in enumerate("xyz"):
        lo, hi = box[name]
        assert np.all((pos[:, axis] >= lo) & (pos[:, axis] <= hi))
    if dom.dimension == 2:
        assert box["z"][0] < 0.0 < box["z"][1]          # thin z box around z = 0
    else:
        assert box["y"] == (0.0, dom.width)
    assert "Velocities" not in d


def test_lammps_velocities_section(pack: pypack.Pack, tmp_path: Path) -> None:
    d = parse_lammps(export.to_lammps(pack, tmp_path / "pack.data", velocities=True))
    vel = d["Velocities"]
    assert isinstance(vel, np.ndarray)
    dim = pack.scene.domain.dimension
    np.testing.assert_array_equal(vel[:, 1:1 + dim], pack.velocities)
    assert pack.spins is not None
    spins = vel[:, 6] if dim == 2 else vel[:, 4:7]
    np.testing.assert_array_equal(spins, pack.spins)


def test_to_lammps_is_the_array_writer_on_the_pack(pack: pypack.Pack, tmp_path: Path) -> None:
    """to_lammps writes through write_lammps_data: the same file from the pack's arrays."""
    dom = pack.scene.domain
    for vel in (False, True):
        a = export.to_lammps(pack, tmp_path / "a.data", velocities=vel).read_text()
        b = export.write_lammps_data(
            tmp_path / "b.data", pack.positions, pack.radii, dom.lateral,
            density=pack.scene.particles.density,
            velocities=pack.velocities if vel else None, spins=pack.spins if vel else None,
            height=dom.height, title=a.splitlines()[0]).read_text()
        assert a == b


def test_lammps_array_writer_3d(tmp_path: Path) -> None:
    """Plain arrays: per-atom density, velocities and spins, the box from the particles."""
    rng = np.random.default_rng(1)
    n = 5
    pos = rng.uniform(0.1, 0.9, size=(n, 3))
    r = rng.uniform(0.01, 0.03, size=n)
    rho = rng.uniform(900.0, 1100.0, size=n)
    v, w = rng.normal(size=(n, 3)), rng.normal(size=(n, 3))
    d = parse_lammps(export.write_lammps_data(tmp_path / "x.data", pos, r, (1.0, 2.0),
                                              density=rho, velocities=v, spins=w,
                                              title="five spheres"))
    assert d["comment"] == "five spheres" and d["atoms"] == n
    atoms, vel = d["Atoms"], d["Velocities"]
    assert isinstance(atoms, np.ndarray) and isinstance(vel, np.ndarray)
    np.testing.assert_array_equal(atoms[:, 2], 2 * r)
    np.testing.assert_array_equal(atoms[:, 3], rho)
    np.testing.assert_array_equal(atoms[:, 4:7], pos)
    np.testing.assert_array_equal(vel[:, 1:4], v)
    np.testing.assert_array_equal(vel[:, 4:7], w)
    assert d["box"] == {"x": (0.0, 1.0), "y": (0.0, 2.0), "z": (0.0, float(np.max(pos[:, 2] + r)))}
    higher = parse_lammps(export.write_lammps_data(tmp_path / "y.data", pos, r, (1.0, 2.0),
                                                   density=1000.0, height=3.0))
    assert higher["box"]["z"] == (0.0, 3.0) and "Velocities" not in higher  # type: ignore[index]


def test_lammps_array_writer_2d_and_bad_shapes(tmp_path: Path) -> None:
    """2D: z = 0 in a thin z box, the spin as wz, zero spins if none; shapes are checked."""
    pos = np.array([[0.1, 0.2], [0.3, 0.4]])
    r = np.array([0.01, 0.02])
    v = np.array([[1.0, 2.0], [3.0, 4.0]])
    d = parse_lammps(export.write_lammps_data(tmp_path / "a.data", pos, r, (1.0,),
                                              density=1000.0, velocities=v,
                                              spins=np.array([5.0, 6.0])))
    atoms, vel = d["Atoms"], d["Velocities"]
    assert isinstance(atoms, np.ndarray) and isinstance(vel, np.ndarray)
    np.testing.assert_array_equal(atoms[:, 6], 0.0)
    np.testing.assert_array_equal(vel[:, 1:4], [[1.0, 2.0, 0.0], [3.0, 4.0, 0.0]])
    np.testing.assert_array_equal(vel[:, 4:7], [[0.0, 0.0, 5.0], [0.0, 0.0, 6.0]])
    assert d["box"]["z"] == (-0.02, 0.02)  # type: ignore[index]
    d = parse_lammps(export.write_lammps_data(tmp_path / "b.data", pos, r, (1.0,),
                                              density=1000.0, velocities=v))
    np.testing.assert_array_equal(d["Velocities"][:, 4:7], 0.0)  # type: ignore[index]
    bad = [({"lateral": (1.0, 1.0)}, "positions must be"),
           ({"velocities": np.zeros((2, 3))}, "velocities must be"),
           ({"velocities": v, "spins": np.zeros((2, 3))}, "spins must be"),
           ({"spins": np.zeros(2)}, "only with velocities")]
    for change, match in bad:
        kwargs = {"lateral": (1.0,), "density": 1000.0, **change}
        with pytest.raises(pypack.ParameterError, match=match):
            export.write_lammps_data(tmp_path / "c.data", pos, r, **kwargs)


def lammps_command() -> tuple[list[str], dict[str, str]] | None:
    """The LAMMPS executable of this environment (pip's ``lammps`` wheel), or None."""
    lmp = Path(sys.executable).parent / "lmp"
    exe = str(lmp) if lmp.exists() else shutil.which("lmp")
    if exe is None:
        return None
    libs = [str(Path(sys.prefix) / "lib")]
    spec = importlib.util.find_spec("lammps")
    if spec is not None and spec.submodule_search_locations:
        libs += list(spec.submodule_search_locations)
    env = dict(os.environ, OMP_NUM_THREADS="1",
               LD_LIBRARY_PATH=os.pathsep.join([*libs, os.environ.get("LD_LIBRARY_PATH", "")]))
    return [exe], env


@pytest.mark.skipif(lammps_command() is None, reason="LAMMPS (lmp) is not installed")
def test_lammps_reads_the_data_file(pack: pypack.Pack, tmp_path: Path) -> None:
    data = export.to_lammps(pack, tmp_path / "pack.data", velocities=True)
    dim = pack.scene.domain.dimension
    dump = tmp_path / "atoms.dump"
    script = "\n".join([
        "units si",
        f"dimension {dim}",
        "boundary f f p" if dim == 2 else "boundary f f f",
        "atom_style sphere",
        f"read_data {data}",
        "comm_modify vel yes",
        "pair_style gran/hooke 1.0e5 NULL 0.0 NULL 0.2 0",
        "pair_coeff * *",
        "fix 1 all nve/sphere",
        *(["fix 2 all enforce2d"] if dim == 2 else []),
        "timestep 1.0e-6",
        f"write_dump all custom {dump} id radius mass x y z vx vy vz "
        "modify sort id format float %.17g",
        "run 0",
    ]) + "\n"
    (tmp_path / "in.check").write_text(script)
    cmd, env = lammps_command()  # type: ignore[misc]
    run = subprocess.run([*cmd, "-in", "in.check", "-log", "none", "-nocite"], cwd=tmp_path,
                         env=env, capture_output=True, text=True, timeout=120)
    assert run.returncode == 0, run.stdout[-2000:] + run.stderr[-2000:]
    assert "ERROR" not in run.stdout and "Lost atoms" not in run.stdout
    atoms = np.loadtxt(dump, skiprows=9)
    n = len(pack.radii)
    assert atoms.shape == (n, 9)
    np.testing.assert_array_equal(atoms[:, 0], np.arange(1, n + 1))
    np.testing.assert_allclose(atoms[:, 1], pack.radii, rtol=1e-15)
    mass = 4.0 / 3.0 * math.pi * pack.radii**3 * pack.scene.particles.density
    np.testing.assert_allclose(atoms[:, 2], mass, rtol=1e-14)   # pypack's sphere mass
    np.testing.assert_allclose(atoms[:, 3:6], xyz(pack), rtol=1e-15, atol=1e-300)
    np.testing.assert_allclose(atoms[:, 6:6 + dim], pack.velocities, rtol=1e-15)


# ---------------------------------------------------------------------------------------
# LAMMPS: containers (periodic box, cylinder)
# ---------------------------------------------------------------------------------------

CONTAINERS = {
    "periodic2d": {"domain": {"dimension": 2, "length": 0.2, "height": 0.06, "periodic": True},
                   "layers": {"thickness": 0.06}},
    "periodic3d": {"domain": {"dimension": 3, "length": 0.12, "width": 0.1, "height": 0.04,
                              "periodic": True},
                   "layers": {"thickness": 0.04, "density": 0.25}},
    "cylinder": {"domain": {"dimension": 3, "shape": "cylinder", "radius": 0.06,
                            "height": 0.04},
                 "layers": {"thickness": 0.04, "density": 0.25}},
}


@pytest.fixture(scope="module", params=list(CONTAINERS))
def container_pack(request: pytest.FixtureRequest) -> pypack.Pack:
    """About a hundred particles of r = 1 cm in a periodic box or a cylinder (~0.1 s)."""
    data = {**CONTAINERS[request.param], "particles": {"radius": 0.01},
            "dynamics": {"settle_time": 0.2}}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", pypack.UnsettledPackWarning)
        return pypack.generate(pypack.Scene.from_dict(data), seed=1)


def comments(path: Path) -> list[str]:
    """The comment lines of the data file's header (before the Atoms section)."""
    head = path.read_text().split("Atoms")[0].splitlines()[1:]
    return [line for line in head if line.startswith("#")]


def test_lammps_container_bounds_and_image_flags(container_pack: pypack.Pack,
                                                 tmp_path: Path) -> None:
    """Periodic: the box is exactly [0, L) x [0, B) and every atom line ends with the
    image flags 0 0 0; cylinder: x and y in [-R, R], R in a header comment, no flags."""
    pack = container_pack
    dom = pack.scene.domain
    path = export.to_lammps(pack, tmp_path / "pack.data")
    d = parse_lammps(path)
    n, dim = len(pack.radii), dom.dimension
    atoms, box = d["Atoms"], d["box"]
    assert isinstance(atoms, np.ndarray) and isinstance(box, dict) and d["atoms"] == n
    pos = xyz(pack)
    np.testing.assert_array_equal(atoms[:, 4:7], pos)
    top = float(np.max(pos[:, dim - 1] + pack.radii))
    if dom.cylinder:
        assert atoms.shape == (n, 7)                                 # no image flags
        assert box == {"x": (-0.06, 0.06), "y": (-0.06, 0.06), "z": (0.0, top)}
        (note,) = comments(path)
        assert "radius R = 0.06 m" in note and "boundary f f f" in note
        assert np.all(np.hypot(pos[:, 0], pos[:, 1]) < 0.06)         # inside [-R, R]^2
    else:
        assert atoms.shape == (n, 10)
        np.testing.assert_array_equal(atoms[:, 7:10], 0)              # wrapped: 0 0 0
        (note,) = comments(path)
        if dim == 3:
            assert box == {"x": (0.0, 0.12), "y": (0.0, 0.1), "z": (0.0, top)}
            assert "boundary p p f" in note
        else:
            assert box["x"] == (0.0, 0.2) and box["y"] == (0.0, top)  # type: ignore[index]
            assert "boundary p f p" in note
        for axis, period in enumerate(dom.lateral):
            assert np.all((pos[:, axis] >= 0.0) & (pos[:, axis] < period))
        vel = parse_lammps(export.to_lammps(pack, tmp_path / "v.data", velocities=True))
        np.testing.assert_array_equal(vel["Atoms"], atoms)  # type: ignore[arg-type]
        assert vel["Velocities"].shape == (n, 7)  # type: ignore[union-attr]


def test_lammps_array_writer_wraps_periodic_positions(tmp_path: Path) -> None:
    """Positions outside [0, L) x [0, B) are wrapped and their image flags count the
    periods: x = -0.25 in L = 1 is 0.75 with ix = -1, y = 4.5 in B = 2 is 0.5 with
    iy = 2; z is never wrapped; -1e-18 wraps to 0 (not to L, rounded) with ix = 0."""
    pos = np.array([[-0.25, 4.5, 0.5], [1.5, -2.0, 0.25], [0.5, 1.0, 0.125],
                    [-1e-18, 0.0, 0.75]])
    r = np.full(4, 0.01)
    d = parse_lammps(export.write_lammps_data(tmp_path / "w.data", pos, r, (1.0, 2.0),
                                              density=1000.0, periodic=True))
    atoms = d["Atoms"]
    assert isinstance(atoms, np.ndarray)
    np.testing.assert_array_equal(atoms[:, 4:7], [[0.75, 0.5, 0.5], [0.5, 0.0, 0.25],
                                                  [0.5, 1.0, 0.125], [0.0, 0.0, 0.75]])
    np.testing.assert_array_equal(atoms[:, 7:10], [[-1, 2, 0], [1, -1, 0], [0, 0, 0],
                                                   [0, 0, 0]])
    assert d["box"] == {"x": (0.0, 1.0), "y": (0.0, 2.0), "z": (0.0, 0.76)}
    np.testing.assert_array_equal(pos[0], [-0.25, 4.5, 0.5])           # input untouched
    d2 = parse_lammps(export.write_lammps_data(tmp_path / "w2.data", [[2.25, 0.5]], [0.01],
                                               (1.0,), density=1000.0, periodic=True))
    np.testing.assert_array_equal(d2["Atoms"][:, 4:10],  # type: ignore[index]
                                  [[0.25, 0.5, 0.0, 2, 0, 0]])


def test_lammps_array_writer_cylinder_and_bad_containers(tmp_path: Path) -> None:
    pos = np.array([[0.05, -0.02, 0.01], [-0.03, 0.04, 0.03]])
    r = np.array([0.01, 0.005])
    path = export.write_lammps_data(tmp_path / "c.data", pos, r, None, density=1000.0,
                                    cylinder_radius=0.25, height=0.1)
    d = parse_lammps(path)
    assert d["box"] == {"x": (-0.25, 0.25), "y": (-0.25, 0.25), "z": (0.0, 0.1)}
    assert "radius R = 0.25 m" in comments(path)[0]
    bad = [({"lateral": (1.0, 1.0), "cylinder_radius": 0.25}, "lateral=None"),
           ({"lateral": None, "cylinder_radius": 0.25, "periodic": True}, "no periodic"),
           ({"lateral": None}, "cylinder_radius for a cylinder"),
           ({"lateral": None, "cylinder_radius": 0.0}, "must be > 0")]
    for kwargs, match in bad:
        with pytest.raises(pypack.ParameterError, match=match):
            export.write_lammps_data(tmp_path / "x.data", pos, r, density=1000.0, **kwargs)
    with pytest.raises(pypack.ParameterError, match="a cylinder is 3D"):
        export.write_lammps_data(tmp_path / "x.data", pos[:, :2], r, None, density=1000.0,
                                 cylinder_radius=0.25)


def run_lammps(script: list[str], folder: Path) -> str:
    """Run a LAMMPS input in ``folder``; its screen output (the run must succeed)."""
    (folder / "in.check").write_text("\n".join(script) + "\n")
    cmd, env = lammps_command()  # type: ignore[misc]
    run = subprocess.run([*cmd, "-in", "in.check", "-log", "none", "-nocite"], cwd=folder,
                         env=env, capture_output=True, text=True, timeout=120)
    assert run.returncode == 0, run.stdout[-2000:] + run.stderr[-2000:]
    assert "ERROR" not in run.stdout and "Lost atoms" not in run.stdout
    return run.stdout


@pytest.mark.skipif(lammps_command() is None, reason="LAMMPS (lmp) is not installed")
def test_lammps_reads_container_exports(container_pack: pypack.Pack, tmp_path: Path) -> None:
    """LAMMPS reads a periodic export with ``boundary p p f`` (2D: ``p f p``) and a
    cylinder export in a ``boundary f f f`` box; the cylinder's wall as a region with
    ``fix wall/gran/region`` (the README's lines) and a periodic bed on a
    ``fix wall/gran ... zplane`` floor run 10 steps, every atom kept."""
    pack = container_pack
    dom = pack.scene.domain
    dim = dom.dimension
    data = export.to_lammps(pack, tmp_path / "pack.data", velocities=True)
    law = "hertz/material 1.0e8 0.7 0.25 damping coeff_restitution tangential " \
          "linear_nohistory 1.0 0.2"
    top = parse_lammps(data)["box"]["z" if dim == 3 else "y"][1]  # type: ignore[index]
    if dom.cylinder:
        boundary = "f f f"
        walls = [f"region die cylinder z 0.0 0.0 {dom.radius!r} 0.0 {top!r} side in "
                 "units box open 2",
                 f"fix walls all wall/gran/region granular {law} region die"]
    else:
        boundary = "p p f" if dim == 3 else "p f p"
        walls = [f"fix floor all wall/gran granular {law} {'zplane' if dim == 3 else 'yplane'}"
                 " 0.0 NULL"]
    dump = tmp_path / "atoms.dump"
    out = run_lammps([
        "units si", f"dimension {dim}", f"boundary {boundary}", "atom_style sphere",
        f"read_data {data}", "comm_modify vel yes",
        "pair_style granular", f"pair_coeff * * {law}", *walls,
        "fix move all nve/sphere", *(["fix 2d all enforce2d"] if dim == 2 else []),
        f"fix down all gravity 9.81 vector 0 {-1 if dim == 2 else 0} {-1 if dim == 3 else 0}",
        "timestep 1.0e-6",
        f"write_dump all custom {dump} id x y z modify sort id format float %.17g",
        "run 10",
    ], tmp_path)
    n = len(pack.radii)
    assert f"  {n} atoms" in out
    assert re.search(rf"Loop time of .* for 10 steps with {n} atoms", out)
    atoms = np.loadtxt(dump, skiprows=9)
    np.testing.assert_allclose(atoms[:, 1:4], xyz(pack), rtol=1e-15, atol=1e-300)


# ---------------------------------------------------------------------------------------
# VTK
# ---------------------------------------------------------------------------------------


def parse_vtp(path: Path) -> dict[str, np.ndarray]:
    """DataArrays of a .vtp file by name, decoding ASCII or base64 (UInt64 header)."""
    root = ET.parse(path).getroot()
    assert root.tag == "VTKFile" and root.get("type") == "PolyData"
    assert root.get("header_type") == "UInt64" and root.get("byte_order") == "LittleEndian"
    piece = root.find("PolyData/Piece")
    assert piece is not None
    types = {"Float64": "<f8", "Int32": "<i4", "Int64": "<i8"}
    out: dict[str, np.ndarray] = {"_n": np.array(int(piece.get("NumberOfPoints", -1)))}
    for arr in piece.iter("DataArray"):
        dtype = np.dtype(types[arr.get("type", "")])
        comps = int(arr.get("NumberOfComponents", "1"))
        text = (arr.text or "").strip()
        if arr.get("format") == "binary":
            raw = base64.b64decode(text)
            size = int(np.frombuffer(raw[:8], "<u8")[0])
            values = np.frombuffer(raw[8:8 + size], dtype)
            assert len(raw) == 8 + size
        else:
            values = np.array(text.split(), dtype=dtype)
        out[arr.get("Name", "")] = values.reshape(-1, comps) if comps > 1 else values
    return out


@pytest.mark.parametrize("binary", [False, True], ids=["ascii", "binary"])
def test_vtk_file_parsed_back(pack: pypack.Pack, tmp_path: Path, binary: bool) -> None:
    path = export.to_vtk(pack, tmp_path / "pack.vtp", binary=binary)
    arrays = parse_vtp(path)
    n = len(pack.radii)
    assert int(arrays["_n"]) == n
    np.testing.assert_array_equal(arrays["Points"], xyz(pack))
    np.testing.assert_array_equal(arrays["radius"], pack.radii)
    np.testing.assert_array_equal(arrays["diameter"], 2 * pack.radii)
    np.testing.assert_array_equal(arrays["layer"], pack.layer)
    np.testing.assert_array_equal(arrays["connectivity"], np.arange(n))
    np.testing.assert_array_equal(arrays["offsets"], np.arange(1, n + 1))
    dim = pack.scene.domain.dimension
    np.testing.assert_array_equal(arrays["velocity"][:, :dim], pack.velocities)


@pytest.mark.parametrize("binary", [False, True], ids=["ascii", "binary"])
def test_vtk_reader_and_sphere_glyphs(pack: pypack.Pack, tmp_path: Path, binary: bool) -> None:
    io_xml = pytest.importorskip("vtkmodules.vtkIOXML")
    from vtkmodules.util.numpy_support import vtk_to_numpy
    from vtkmodules.vtkFiltersCore import vtkGlyph3D
    from vtkmodules.vtkFiltersSources import vtkSphereSource

    path = export.to_vtk(pack, tmp_path / "pack.vtp", binary=binary)
    reader = io_xml.vtkXMLPolyDataReader()
    reader.SetFileName(str(path))
    reader.Update()
    assert reader.GetErrorCode() == 0
    poly = reader.GetOutput()
    n = len(pack.radii)
    assert poly.GetNumberOfPoints() == n and poly.GetNumberOfVerts() == n
    np.testing.assert_array_equal(vtk_to_numpy(poly.GetPoints().GetData()), xyz(pack))
    np.testing.assert_array_equal(vtk_to_numpy(poly.GetPointData().GetArray("radius")),
                                  pack.radii)
    # what ParaView's Glyph filter does: radius-0.5 spheres scaled by the diameter
    poly.GetPointData().SetActiveScalars("diameter")
    sphere = vtkSphereSource()
    sphere.SetRadius(0.5)
    sphere.SetThetaResolution(16)
    sphere.SetPhiResolution(17)                   # vertices on the equator and poles
    glyph = vtkGlyph3D()
    glyph.SetInputData(poly)
    glyph.SetSourceConnection(sphere.GetOutputPort())
    glyph.SetScaleModeToScaleByScalar()
    glyph.SetScaleFactor(1.0)
    glyph.OrientOff()
    glyph.Update()
    bounds = np.array(glyph.GetOutput().GetBounds()).reshape(3, 2)
    pos, r = xyz(pack), pack.radii
    np.testing.assert_allclose(bounds[:, 0], (pos - r[:, None]).min(axis=0), atol=1e-6)
    np.testing.assert_allclose(bounds[:, 1], (pos + r[:, None]).max(axis=0), atol=1e-6)


# ---------------------------------------------------------------------------------------
# CSV and dispatch
# ---------------------------------------------------------------------------------------


def test_csv_round_trip(pack: pypack.Pack, tmp_path: Path) -> None:
    path = export.to_csv(pack, tmp_path / "pack.csv")
    lines = path.read_text().splitlines()
    dim = pack.scene.domain.dimension
    assert lines[0].startswith("# pypack") and "units" in lines[1] and " m" in lines[1]
    assert lines[2] == "id," + ",".join(a + "_m" for a in "xyz"[:dim]) + ",radius_m,layer"
    table = np.loadtxt(path, delimiter=",", skiprows=3)
    n = len(pack.radii)
    np.testing.assert_array_equal(table[:, 0], np.arange(1, n + 1))
    np.testing.assert_array_equal(table[:, 1:1 + dim], pack.positions)
    np.testing.assert_array_equal(table[:, 1 + dim], pack.radii)
    np.testing.assert_array_equal(table[:, 2 + dim], pack.layer)


def test_export_dispatch_and_netcdf_input(tmp_path: Path) -> None:
    pack = pypack.generate(small_scene(2), seed=2)
    nc = tmp_path / "pack.nc"
    pack.to_netcdf(str(nc))
    pack3 = pypack.generate(small_scene(3), seed=2)
    nc3 = tmp_path / "pack3.nc"
    pack3.to_netcdf(str(nc3))
    for fmt, suffix in export.SUFFIXES.items():
        source = nc3 if fmt in ("liggghts", "yade") else nc       # 3D only
        out = export.export(str(source), fmt)           # default path: the .nc's stem
        assert out == source.with_suffix(suffix) and out.exists()
        assert not out.with_name(out.name + ".part").exists()
    for fmt in ("liggghts", "yade"):
        with pytest.raises(pypack.ParameterError, match=f"format {fmt} takes 3D packs only"):
            export.export(pack, fmt, tmp_path / f"x{export.SUFFIXES[fmt]}")
    explicit = export.export(pack, "vtk", tmp_path / "b.vtp", binary=True)
    assert 'format="binary"' in explicit.read_text()
    with pytest.raises(pypack.ParameterError, match="format"):
        export.export(pack, "xyz", tmp_path / "x")
    with pytest.raises(pypack.ParameterError, match="Pack"):
        export.to_csv(object(), tmp_path / "x.csv")


# ---------------------------------------------------------------------------------------
# The figure of `pypack pack --plot` and its --color-by
# ---------------------------------------------------------------------------------------


def pixels_of(png: Path, colour: tuple[float, ...]) -> int:
    """How many pixels of the PNG have this RGB colour (to 0.02)."""
    import matplotlib.image as mpimg

    img = mpimg.imread(png)[..., :3]
    return int(np.sum(np.all(np.abs(img - np.asarray(colour[:3])) < 0.02, axis=-1)))


@pytest.mark.parametrize("color_by", [None, "radius", "layer", "height"])
def test_pack_command_color_by(tmp_path: Path, color_by: str | None) -> None:
    """``pypack pack --plot`` on discs of one radius (faults.SCENE): by radius (the
    default in 2D) every disc has one colour, viridis(0.1); by layer the tab10 colours
    of layers 0 and 1; by height viridis up to 0.9 (the highest disc)."""
    import contextlib
    import io as text_io

    import matplotlib.pyplot as plt
    from faults import SCENE

    from pypack.cli import main

    (tmp_path / "scene.toml").write_text(SCENE)
    png = tmp_path / "pack.png"
    args = ["pack", str(tmp_path / "scene.toml"), "-q", "--plot", str(png)]
    with contextlib.redirect_stdout(text_io.StringIO()):
        assert main(args + (["--color-by", color_by] if color_by else [])) == 0
    viridis, tab10 = plt.get_cmap("viridis"), plt.get_cmap("tab10")
    found = {name: pixels_of(png, colour) for name, colour in
             {"low": viridis(0.1), "high": viridis(0.9), "layer0": tab10(0),
              "layer1": tab10(1)}.items()}
    disc = 1000              # pixels: a disc (r = 1 cm, L = 0.3 m) is ~60 px across
    if color_by in (None, "radius"):
        assert found["low"] > 20 * disc and found["high"] == found["layer1"] == 0
    elif color_by == "layer":
        assert found["layer0"] > 5 * disc and found["layer1"] > 5 * disc
        assert found["low"] == 0
    else:
        assert 0 < found["high"] < found["low"] and found["layer1"] == 0


def test_pack_command_color_by_refuses_other_values(tmp_path: Path,
                                                    capsys: pytest.CaptureFixture[str]
                                                    ) -> None:
    from pypack.cli import main

    with pytest.raises(SystemExit) as stop:
        main(["pack", str(tmp_path / "scene.toml"), "--plot", "x.png", "--color-by", "speed"])
    assert stop.value.code == 2
    err = capsys.readouterr().err
    assert "invalid choice: 'speed'" in err and "'radius', 'layer', 'height'" in err
