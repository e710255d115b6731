"""Export formats without a client here: the damping mapping against an integrated
collision, MercuryDPM's .data layout read back by a parser written from its documented
format, the dump layout, the refusals, and exports out of a study file."""

from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from export_clients import read_dump, settled_pack
from scipy.integrate import solve_ivp

import pypack
from pypack import export


def collision_restitution(xi: float, clamp: bool) -> float:
    """Restitution of one head-on collision under pypack's law (docs/model.md §2),
    integrated here: m* x'' = -(4/3 E* sqrt(r*) d^1.5 + 2 xi sqrt(2 sqrt(r*) E* m*) d^0.25 d'),
    the force clamped at 0 with ``clamp``."""
    k, c = 4.0 / 3.0, 2.0 * xi * math.sqrt(2.0)          # E* = r* = m* = 1

    def rhs(_t: float, y: np.ndarray) -> list[float]:
        d, v = y
        f = k * max(d, 0.0) ** 1.5 + c * max(d, 0.0) ** 0.25 * v
        return [v, -(max(f, 0.0) if clamp else f)]

    def separated(_t: float, y: np.ndarray) -> float:
        return float(y[0])

    separated.terminal, separated.direction = True, -1     # type: ignore[attr-defined]
    sol = solve_ivp(rhs, [0.0, 1e3], [1e-300, 1e-2], events=separated, rtol=1e-11,
                    atol=1e-16, max_step=0.05)
    return float(-sol.y_events[0][0][1] / 1e-2)


@pytest.mark.parametrize("xi", [0.0, 0.01, 0.1, 0.3, 0.6, 0.9])
def test_restitution_mapping_is_the_collision_of_the_same_force(xi: float) -> None:
    """e(xi) is the restitution of the integrated collision without the clamp (the force
    LAMMPS, LIGGGHTS and Yade apply for e); the clamp restitutes more."""
    e = export.restitution_coefficient(xi)
    assert e == pytest.approx(collision_restitution(xi, clamp=False), rel=2e-5)
    assert export.damping_ratio(e) == pytest.approx(xi, abs=1e-12)
    if xi > 0:
        assert collision_restitution(xi, clamp=True) > e


def test_restitution_mapping_refuses_what_no_e_gives() -> None:
    for xi in (math.sqrt(5 / 6), 1.0):
        with pytest.raises(pypack.ParameterError, match=r"material.damping = .* \[0, 0.9129\)"):
            export.restitution_coefficient(xi)


def read_mercury(path: Path) -> tuple[list[float], np.ndarray]:
    """MercuryDPM's 3D .data layout: ``N t xmin ymin zmin xmax ymax zmax``, then per
    particle ``x y z vx vy vz r alpha beta gamma wx wy wz info``."""
    lines = path.read_text().split("\n")
    head = lines[0].split()
    assert len(head) == 8 and head[1] == "0"
    n = int(head[0])
    body = np.array([[float(w) for w in line.split()] for line in lines[1:] if line.strip()])
    assert body.shape == (n, 14)
    return [float(w) for w in head[2:]], body


@pytest.mark.parametrize("name", ["box", "cylinder", "box2d"])
def test_mercury_layout_read_back(name: str, tmp_path: Path) -> None:
    pack = settled_pack(name)
    box, body = read_mercury(export.to_mercury(pack, tmp_path / "p.data"))
    dim, dom = pack.scene.domain.dimension, pack.scene.domain
    np.testing.assert_array_equal(body[:, :dim], pack.positions)
    np.testing.assert_array_equal(body[:, 3:3 + dim], pack.velocities)
    np.testing.assert_array_equal(body[:, 6], pack.radii)
    np.testing.assert_array_equal(body[:, 7:10], 0.0)
    np.testing.assert_array_equal(body[:, 13], 0)
    if dim == 2:
        np.testing.assert_array_equal(body[:, [2, 5, 10, 11]], 0.0)
        np.testing.assert_array_equal(body[:, 12], pack.spins)
    else:
        np.testing.assert_array_equal(body[:, 10:13], pack.spins)
    lo, hi = np.array(box[:3]), np.array(box[3:])
    pos = body[:, :3]
    assert np.all((pos >= lo) & (pos <= hi))            # every centre in the box
    assert hi[dim - 1] >= np.max(pos[:, dim - 1] + body[:, 6])
    if dom.cylinder:
        assert box[:2] == [-0.08, -0.08]


@pytest.mark.parametrize("name", ["box", "periodic", "box2d"])
def test_dump_layout(name: str, tmp_path: Path) -> None:
    pack = settled_pack(name)
    cols, flags, box = read_dump(export.to_dump(pack, tmp_path / "p.dump"))
    dim = pack.scene.domain.dimension
    lateral = "pp" if pack.scene.domain.periodic else "ff"
    assert flags == ([lateral] * 2 + ["ff"] if dim == 3 else [lateral, "ff", "ff"])
    np.testing.assert_array_equal(cols["radius"], pack.radii)
    np.testing.assert_array_equal(cols["layer"], pack.layer)
    np.testing.assert_array_equal(cols["x"], pack.positions[:, 0])
    np.testing.assert_array_equal(cols["vy"], pack.velocities[:, 1])
    assert box[0].tolist() == [0.0, pack.scene.domain.lateral[0]]


def test_refusals_are_one_line_errors(tmp_path: Path) -> None:
    pack = settled_pack("box")
    with pytest.raises(pypack.ParameterError, match="--law must be one of mindlin, sliding"):
        export.to_lammps(pack, tmp_path / "p.data", law="hooke")
    with pytest.raises(pypack.ParameterError, match="format vtk writes .vtp files, not .data"):
        export.export(pack, "vtk", tmp_path / "p3d.data")
    with pytest.raises(pypack.ParameterError, match="format must be one of"):
        export.export(pack, "xyz", tmp_path / "p.xyz")
    with pytest.raises(pypack.ParameterError, match="yade takes a box with walls or a"):
        export.to_yade(settled_pack("periodic"), tmp_path / "p.txt")
    undamped = pack.scene.replace(**{"material.damping": 0.0})
    with pytest.raises(pypack.ParameterError, match="--law sliding needs material.damping"):
        export.lammps_input(pypack.Pack(undamped, pack.positions, pack.radii, pack.velocities,
                                        pack.spins, pack.layer, pack.phi), "p.data",
                            law="sliding")
    assert not list(tmp_path.iterdir())


def cli(*args: str | Path, cwd: Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "pypack", *map(str, args)], cwd=cwd,
                          capture_output=True, text=True, timeout=120)


def test_cli_export_errors_and_a_study_cell(tmp_path: Path) -> None:
    pack = settled_pack("box")
    pack.to_netcdf(tmp_path / "p.nc")
    bad = cli("export", "p.nc", "--format", "vtk", "-o", "p3d.data", cwd=tmp_path)
    assert bad.returncode == 2 and bad.stderr.strip().splitlines() == [
        "pypack: error: -o p3d.data: format vtk writes .vtp files, not .data; name the "
        "output *.vtp"]
    bad = cli("export", "p.nc", "--format", "lammps", "--law", "x", cwd=tmp_path)
    assert bad.returncode == 2 and "argument --law: invalid choice: 'x'" in bad.stderr
    ok = cli("export", "p.nc", "--format", "lammps", "-o", "out/bed.data", cwd=tmp_path)
    assert ok.returncode == 0, ok.stderr
    assert (tmp_path / "out" / "bed.in").is_file()
    assert "\nVelocities\n" in (tmp_path / "out" / "bed.data").read_text()
    (tmp_path / "scene.toml").write_text(
        '[domain]\ndimension = 2\nlength = 0.2\nheight = 0.04\n[particles]\nradius = 0.01\n'
        '[layers]\nthickness = 0.06\ndensity = 0.3\n[dynamics]\nsettle_time = 0.2\n')
    (tmp_path / "study.toml").write_text('base = "scene.toml"\npacks = 2\nseed = 3\n'
                                         '[sweep]\n"dynamics.rotations" = [true, false]\n')
    pypack.run_study(tmp_path / "study.toml", tmp_path / "s.nc")
    ok = cli("export", "s.nc", "--cell", "rotations=false", "--pack", "1", "--format", "csv",
             "-o", "c.csv", cwd=tmp_path)
    assert ok.returncode == 0, ok.stderr
    ds = pypack.open_study(tmp_path / "s.nc")
    want = pypack.study.cell_pack(ds, rotations=False, pack=1)
    got = np.loadtxt(tmp_path / "c.csv", delimiter=",", skiprows=3)
    np.testing.assert_array_equal(got[:, 1:3], want.positions)
    for cell, why in (("rotations=maybe", "rotations='maybe' is not a value of the study's "
                                          "coordinate rotations"),
                      ("spin=true", "the study has no coordinate 'spin'"),
                      ("rotations", "--cell 'rotations': give KEY=VALUE")):
        bad = cli("export", "s.nc", "--cell", cell, "--format", "csv", "-o", "d.csv",
                  cwd=tmp_path)
        lines = bad.stderr.strip().splitlines()
        assert bad.returncode == 2 and len(lines) == 1, bad.stderr
        assert lines[0].startswith(f"pypack: error: {why}"), lines[0]
        if "give KEY" not in why:
            assert lines[0].endswith("its coordinates: rotations (True, False), pack (0 to 1)")
