"""The exported run scripts run as they are in the real programs: LAMMPS (the pip
wheel), LIGGGHTS 3.8 and Yade (Debian packages), and the viewer files open in OVITO.
Each test skips where its program is missing."""

from __future__ import annotations

import math
import re
import shutil
from pathlib import Path

import numpy as np
import pytest
from export_clients import displacement, lammps_env, lammps_exe, read_dump, run, settled_pack

import pypack
from pypack import export

CONTAINERS = ["box", "cylinder", "periodic", "box2d"]
#: Median displacement bound over 1 s at rest: 1e-3 of a diameter. A settled bed under
#: Hertz-Mindlin moves by the elastic slip its tangential springs take up as they load
#: (about the overlaps, 1e-5 to 1e-4 d here), far below this; creep under the paper's
#: sliding law moves the 3D beds 1.6e-2 to 1.9e-2 d in the same time.
AT_REST = 1e-3

needs_lammps = pytest.mark.skipif(lammps_env() is None,
                                  reason="LAMMPS is not installed (pip install lammps mpich)")


@pytest.fixture(scope="module", params=CONTAINERS)
def bed(request: pytest.FixtureRequest) -> pypack.Pack:
    return settled_pack(request.param)


def mean_diameter(pack: pypack.Pack) -> float:
    return 2.0 * float(np.mean(pack.radii))


# ---------------------------------------------------------------------------------- LAMMPS

def run_lammps(pack: pypack.Pack, folder: Path, law: str = "mindlin",
               duration: float = 1.0) -> dict[str, np.ndarray]:
    data = export.to_lammps(pack, folder / "pack.data", velocities=True, law=law)
    out = run([lammps_exe() or "lmp", "-in", "pack.in", "-log", "none", "-nocite", "-var",
               "duration", repr(duration)], folder, env=lammps_env())
    assert data.with_suffix(".in").is_file() and "Lost atoms" not in out
    cols, _, _ = read_dump(folder / "pack.final.dump")
    return cols


@needs_lammps
def test_lammps_script_runs_and_the_bed_stays_at_rest(bed: pypack.Pack, tmp_path: Path) -> None:
    """1 s of LAMMPS from the exported files: every atom kept, radii as pypack's, and with
    the default Mindlin law the median displacement is below 1e-3 d."""
    cols = run_lammps(bed, tmp_path)
    n = len(bed.radii)
    np.testing.assert_array_equal(cols["id"], np.arange(1, n + 1))      # 0 atoms lost
    np.testing.assert_allclose(cols["radius"], bed.radii, rtol=1e-15)
    moved = displacement(bed, np.column_stack([cols["x"], cols["y"], cols["z"]]))
    assert np.median(moved) < AT_REST * mean_diameter(bed), np.median(moved)


@needs_lammps
@pytest.mark.parametrize("name", ["box", "cylinder"])
def test_lammps_sliding_law_creeps_where_mindlin_rests(name: str, tmp_path: Path) -> None:
    """The paper's continuous sliding (--law sliding) has no static friction: the same bed
    moves several times more in the same second."""
    pack = settled_pack(name)
    (tmp_path / "m").mkdir()
    (tmp_path / "s").mkdir()
    rest = run_lammps(pack, tmp_path / "m")
    creep = run_lammps(pack, tmp_path / "s", law="sliding")
    at = [np.median(displacement(pack, np.column_stack([c["x"], c["y"], c["z"]])))
          for c in (rest, creep)]
    assert at[1] > 5 * at[0] and at[1] > AT_REST * mean_diameter(pack), at


@needs_lammps
def test_lammps_runs_a_pack_made_with_the_history_laws(tmp_path: Path) -> None:
    """A pack settled with Mindlin friction (x_gamma,t = 0.5) and sds rolling exports
    them as the same LAMMPS sub-models, and LAMMPS keeps it at rest."""
    pack = settled_pack("box", **{"material.tangential": "mindlin",
                                  "material.tangential_damping": 0.5,
                                  "material.rolling": "sds",
                                  "material.rolling_stiffness": 1000.0,
                                  "material.rolling_friction": 0.1})
    cols = run_lammps(pack, tmp_path)
    text = (tmp_path / "pack.in").read_text()
    assert "tangential mindlin NULL 0.5 0.2 rolling sds 1000.0 0.0 0.1 limit_damping" in text
    moved = displacement(pack, np.column_stack([cols["x"], cols["y"], cols["z"]]))
    assert np.median(moved) < AT_REST * mean_diameter(pack), np.median(moved)


def numbers(line: str) -> list[float]:
    return [float(w) for w in line.split() if re.fullmatch(r"-?[0-9.]+(e-?\d+)?", w)]


def test_lammps_script_values_are_the_scene(tmp_path: Path) -> None:
    """The script's numbers against the scene, computed here independently: E, nu, mu,
    the wall E that LAMMPS's wall mixing E / (2 (1 - nu^2)) turns into pypack's wall E*,
    e from LAMMPS's documented damping formula, g, c, the auto time step t_c / 5 of the
    paper's eq. 23 and the skin."""
    pack = settled_pack("box", **{"material.wall_young": 3e8, "material.wall_friction": 0.4,
                                  "material.damping": 0.3, "forces.drag": 0.01})
    export.to_lammps(pack, tmp_path / "p.data")
    lines = (tmp_path / "p.in").read_text().splitlines()
    cmd = {line.split()[0] + ":" + line.split()[1]: line for line in lines
           if line and not line.startswith("#")}
    young, nu, xi = 1e8, 0.25, 0.3
    pair = cmd["pair_coeff:*"].split()
    assert pair[3:5] == ["hertz/material", repr(young)] and float(pair[6]) == nu
    e = float(pair[5])
    q = -math.log(e) / math.sqrt(math.pi**2 + math.log(e) ** 2)
    assert math.sqrt(5 / 6) * q == pytest.approx(xi, rel=1e-12)         # LAMMPS's damping
    assert pair[pair.index("mindlin") + 1:pair.index("mindlin") + 4] == ["NULL", "1.0", "0.2"]
    wall_star = 1 / ((1 - nu**2) / young + (1 - nu**2) / 3e8)
    floor = cmd["fix:floor"].split()
    assert float(floor[6]) / (2 * (1 - nu**2)) == pytest.approx(wall_star, rel=1e-12)
    assert floor[floor.index("mindlin") + 3] == "0.4"
    assert numbers(cmd["fix:wallx"])[-2:] == [0.0, 0.25]
    assert numbers(cmd["fix:wally"])[-2:] == [0.0, 0.25]
    assert "zplane 0.0 NULL" in cmd["fix:floor"]
    assert cmd["fix:gravity"].split()[3:] == ["gravity", "2.0", "vector", "0", "0", "-1"]
    assert cmd["fix:drag"].split()[3:] == ["viscous", "0.01"]
    r, rho, g, h0 = 0.02, 1000.0, 2.0, 0.12
    m = rho * 4 / 3 * math.pi * r**3
    v = math.sqrt(2 * g * h0)
    pair_tc = 2.87 * ((m / 2) ** 2 / (r / 2 * (young / (2 * (1 - nu**2))) ** 2 * v)) ** 0.2
    wall_tc = 2.87 * (m**2 / (r * wall_star**2 * v)) ** 0.2
    dt = min(pair_tc, wall_tc) / 5
    step = next(line for line in lines if line.startswith("timestep"))
    assert float(step.split()[1]) == pytest.approx(min(dt, m / 0.01), rel=1e-12)
    skin = next(line for line in lines if line.startswith("neighbor"))
    assert float(skin.split()[1]) == pytest.approx(0.2 * r, rel=1e-15)
    assert "boundary        f f m" in lines
    header = "\n".join(line for line in lines if line.startswith("#"))
    for key in ("material.young", "material.poisson", "material.damping",
                "material.wall_friction", "forces.gravity", "forces.drag", "dynamics.dt",
                "dynamics.skin", "dynamics.settle_time"):
        assert key in header


def test_lammps_script_of_each_container(tmp_path: Path) -> None:
    """Cylinder: a cylinder region wall; periodic: p p m and the floor only; 2D: dimension
    2, enforce2d, walls along x and the floor along y; rotations off: nve."""
    cyl = export.lammps_input(settled_pack("cylinder"), "c.data")
    assert "region          container cylinder z 0.0 0.0 0.08 0.0 INF side in" in cyl
    assert "wall/gran/region" in cyl and "xplane" not in cyl and "boundary        f f m" in cyl
    per = export.lammps_input(settled_pack("periodic"), "p.data")
    assert "boundary        p p m" in per and "xplane" not in per and "zplane 0.0 NULL" in per
    flat = export.lammps_input(settled_pack("box2d", **{"dynamics.rotations": False}), "f.data")
    assert "dimension       2" in flat and "enforce2d" in flat and "yplane 0.0 NULL" in flat
    assert "xplane 0.0 0.3" in flat and "fix             integrate all nve\n" in flat
    assert "gravity 2.0 vector 0 -1 0" in flat


# -------------------------------------------------------------------------------- LIGGGHTS

@pytest.mark.skipif(shutil.which("liggghts") is None,
                    reason="LIGGGHTS is not installed (apt-get install liggghts)")
@pytest.mark.parametrize("name", ["box", "cylinder", "periodic"])
def test_liggghts_script_runs_and_the_bed_stays_at_rest(name: str, tmp_path: Path) -> None:
    """LIGGGHTS 3.8 runs the exported script for 1 s: every particle kept, the median
    displacement below 1e-3 d (its Hertz-Mindlin ``tangential history`` holds the bed)."""
    pack = settled_pack(name)
    export.to_liggghts(pack, tmp_path / "pack.data", velocities=True)
    out = run(["liggghts", "-in", "pack.liggghts", "-log", "none", "-var", "duration", "1.0"],
              tmp_path)
    assert re.search(rf"Loop time of .* steps with {len(pack.radii)} atoms", out), out[-2000:]
    cols, _, _ = read_dump(tmp_path / "pack.final.dump")
    np.testing.assert_array_equal(cols["id"], np.arange(1, len(pack.radii) + 1))
    moved = displacement(pack, np.column_stack([cols["x"], cols["y"], cols["z"]]))
    assert np.median(moved) < AT_REST * mean_diameter(pack), np.median(moved)


# ------------------------------------------------------------------------------------ Yade

@pytest.mark.skipif(shutil.which("yade") is None,
                    reason="Yade is not installed (apt-get install yade)")
@pytest.mark.parametrize("name", ["box", "cylinder"])
def test_yade_script_runs_and_the_bed_stays_at_rest(name: str, tmp_path: Path) -> None:
    """Yade loads the ``x y z r`` file with ymport.text and runs 0.3 s: every sphere kept
    with pypack's radius, the median displacement below 1e-3 d. The cylinder's facets
    circumscribe the circle, leaving a gap R (1 / cos(pi / 180) - 1) = 1.2e-5 m = 6e-4 d
    at their corners, which is within the bound."""
    pack = settled_pack(name)
    export.to_yade(pack, tmp_path / "pack.txt")
    out = run(["yade", "-n", "-x", "pack.yade.py", "0.3"], tmp_path)
    assert f"pypack export: {len(pack.radii)} spheres" in out, out[-2000:]
    final = np.loadtxt(tmp_path / "pack.final.txt")
    assert final.shape == (len(pack.radii), 4)
    np.testing.assert_allclose(final[:, 3], pack.radii, rtol=1e-15)
    moved = displacement(pack, final[:, :3])
    assert np.median(moved) < AT_REST * mean_diameter(pack), np.median(moved)


# ----------------------------------------------------------------------------------- OVITO

def brute_force_coordination(pos: np.ndarray, r: np.ndarray, periods: list[float | None],
                             slack: float) -> np.ndarray:
    """Neighbours of each particle closer than (r_i + r_j)(1 + slack), by all pairs, the
    minimum image along the periodic axes."""
    d = pos[:, None, :] - pos[None, :, :]
    for axis, period in enumerate(periods):
        if period:
            d[..., axis] -= period * np.round(d[..., axis] / period)
    dist = np.linalg.norm(d, axis=2)
    reach = (r[:, None] + r[None, :]) * (1.0 + slack)
    np.fill_diagonal(dist, np.inf)
    return np.sum(dist < reach, axis=1)


@pytest.mark.parametrize("fmt", ["dump", "vtk"])
def test_ovito_reads_the_viewer_files(bed: pypack.Pack, fmt: str, tmp_path: Path) -> None:
    """OVITO detects the format, reads pypack's count and radii, sees the walls as
    non-periodic (the dump's ff faces) and counts the same radius-aware coordination as a
    brute-force count here (pairs within 1.01 (r_i + r_j), OVITO's bonds modifier with a
    pair cut-off per radius)."""
    io = pytest.importorskip("ovito.io")
    from ovito.modifiers import CreateBondsModifier

    path = export.export(bed, fmt, tmp_path / f"pack{export.SUFFIXES[fmt]}")
    pipeline = io.import_file(str(path))
    data = pipeline.compute()
    n = len(bed.radii)
    assert data.particles.count == n
    radius = data.particles["Radius"]          # the dump's and the .vtp's radius column
    np.testing.assert_allclose(np.asarray(radius), bed.radii, rtol=6e-8)   # OVITO: float32
    dom = bed.scene.domain
    if fmt == "vtk":
        assert data.cell is None                   # PolyData has no box: nothing periodic
    else:
        want = [bool(dom.periodic)] * (dom.dimension - 1) + [False]
        assert list(data.cell.pbc)[: dom.dimension] == want
    slack = 0.01
    pos = np.asarray(data.particles.positions)
    periods = ([*dom.lateral, None] if dom.periodic and fmt == "dump" else [None, None, None])
    expected = brute_force_coordination(
        np.column_stack([bed.positions, np.zeros(n)]) if dom.dimension == 2 else bed.positions,
        bed.radii, periods, slack)
    # OVITO: bonds by a uniform cut-off of the largest reach, then kept where the pair's
    # distance is within (r_i + r_j)(1 + slack)
    cutoff = 2.0 * float(bed.radii.max()) * (1.0 + slack)
    pipeline.modifiers.append(CreateBondsModifier(cutoff=cutoff))
    bonds = pipeline.compute().particles.bonds
    pairs = np.asarray(bonds.topology)
    vec = pos[pairs[:, 1]] - pos[pairs[:, 0]]
    if data.cell is not None:
        vec += np.asarray(bonds.pbc_vectors) @ np.asarray(data.cell[:3, :3]).T
    keep = np.linalg.norm(vec, axis=1) < (bed.radii[pairs[:, 0]] + bed.radii[pairs[:, 1]]) \
        * (1.0 + slack)
    count = np.bincount(pairs[keep].ravel(), minlength=n)
    np.testing.assert_array_equal(count, expected)
    assert expected.mean() > 2.0          # a dense bed, not an empty comparison
