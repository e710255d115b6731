"""The paper's scenes in one home, the settled beds of pypack.bench.beds, the machine
probing of the benchmark and the tables of the workflows (pypack.bench.tables)."""

from __future__ import annotations

import csv
import math
import subprocess
from pathlib import Path

import numpy as np
import pytest

import pypack
from pypack.analysis.contacts import contacts_per_particle
from pypack.bench import beds, machine, tables
from pypack.bench import benchmark as bench
from pypack.scene import paper
from pypack.study import Study

WORKFLOWS = Path(__file__).parents[1] / "workflows" / "paper"


# ---------------------------------------------------------------------------------------
# The paper's scenes
# ---------------------------------------------------------------------------------------


@pytest.mark.parametrize("name", paper.EXAMPLES)
def test_workflow_scene_is_the_package_scene(name: str) -> None:
    """workflows/paper/example_5_*.toml load and are the package's scene of the example."""
    path = WORKFLOWS / f"example_{name.replace('.', '_')}.toml"
    scene = pypack.Scene.from_toml(path)
    assert scene == paper.example_scene(name)
    assert path.resolve() == paper.example_path(name).resolve()
    assert paper.match_example(scene) == name


def test_example_scenes_hold_the_papers_data() -> None:
    dims = {"5.1": 2, "5.2": 2, "5.3": 3, "5.4": 3}
    for name, dim in dims.items():
        s = paper.example_scene(name)
        assert s.domain.dimension == dim and s.dynamics.rotations
        assert s.material.young == 1e8 and s.forces.gravity == 2.0 and s.dynamics.dt == 1e-4
        assert s.layers.density == (0.40 if dim == 2 else 0.25)
    assert paper.example_scene("5.3").particles.radius == 0.02
    assert paper.example_scene("5.2").particles.distribution == "gaussian"
    with pytest.raises(pypack.ParameterError, match="5.1"):
        paper.example_scene("5.5")


@pytest.mark.parametrize("name", paper.EXAMPLES)
def test_match_example_free_and_fixed_keys(name: str) -> None:
    """The stop rule, settling time and rotations are free; the paper's data are not."""
    s = paper.example_scene(name)
    free = s.replace(**{"layers.stop": "max", "dynamics.settle_time": 0.5,
                        "dynamics.rotations": False})
    assert paper.match_example(free) == name
    cell = paper.paper_cell(free)
    assert cell is not None and cell.example == name and not cell.rotations
    for change in ({"domain.length": 0.5}, {"material.friction": 0.5},
                   {"dynamics.dt": 5e-5}, {"layers.density": 0.3}, {"forces.drag": 0.0},
                   {"forces.nearfield": {"alpha1": 1e-7, "beta1": 2.0, "cutoff": 0.05}}):
        assert paper.match_example(s.replace(**change)) is None, change


def test_paper_studies_sweep_the_four_examples() -> None:
    """The study TOMLs (base = "example_5_1.toml" ...) reach the package's scenes."""
    for toml in ("study.toml", "stop_rule_study.toml"):
        study = Study.from_toml(WORKFLOWS / toml)
        cells = study.cells()
        assert {c.labels[0] for c in cells} == set(paper.EXAMPLES)
        for cell in cells:
            assert paper.match_example(cell.scene) == cell.labels[0]
    factors = Study.from_toml(WORKFLOWS / "factors_3d.toml").cells()
    assert all(c.scene.particles.radius == 0.02 for c in factors)


# ---------------------------------------------------------------------------------------
# Beds
# ---------------------------------------------------------------------------------------


def test_bed_scene_is_the_example_resized() -> None:
    assert beds.bed_scene(3) == paper.example_scene("5.3")
    assert beds.bed_scene(2) == paper.example_scene("5.1")
    s = beds.bed_scene(3, 0.25)
    assert s.domain.lateral == (0.25, 0.25)
    assert s.replace(**{"domain.length": 1.0, "domain.width": 1.0}) == paper.example_scene("5.3")
    assert beds.bed_scene(2, 0.3).domain.lateral == (0.3,)
    with pytest.raises(ValueError, match="dim"):
        beds.bed_scene(4)


@pytest.mark.parametrize("lateral", [(0.3,), (0.2, 0.15)])
def test_lattice_gas_does_not_overlap(lateral: tuple[float, ...]) -> None:
    r = 0.01
    pos = beds.lattice_gas(lateral, 300, r, np.random.default_rng(3))
    assert pos.shape == (300, len(lateral) + 1)
    assert np.all(pos[:, -1] >= r)
    assert np.all((pos[:, :-1] >= r) & (pos[:, :-1] <= np.asarray(lateral) - r))
    d = np.linalg.norm(pos[:, None, :] - pos[None, :, :], axis=-1)
    np.fill_diagonal(d, np.inf)
    assert d.min() > 2.0 * r


def test_build_bed_is_settled_dense_and_repeatable() -> None:
    n = 200
    lateral = math.sqrt(n / beds.AREAL_COUNT_3D)
    a = beds.build_bed(3, lateral=lateral, n=n, seed=5, threads=1)
    b = beds.build_bed(3, lateral=lateral, n=n, seed=5, threads=1)
    assert a.label == "3D 200 spheres" and a.n == n and a.dim == 3
    assert a.spins.shape == (n, 3)
    for field in ("positions", "velocities", "spins", "radii"):
        np.testing.assert_array_equal(getattr(a, field), getattr(b, field))
    assert contacts_per_particle(a.positions, a.radii) > 3.0
    # at rest but for a few rolling surface spheres (the fall reaches about 4 m/s)
    assert float(np.median(np.linalg.norm(a.velocities, axis=1))) < 0.01


# ---------------------------------------------------------------------------------------
# Machine probing
# ---------------------------------------------------------------------------------------


def test_machine_info_and_cores() -> None:
    info = bench.machine_info()
    assert set(info) == {"cpu", "logical_cpus", "physical_cores", "usable_cpus", "mhz",
                         "platform", "python", "numpy", "load_average"}
    assert isinstance(info["cpu"], str) and info["cpu"]
    assert 1 <= info["usable_cpus"] <= info["logical_cpus"]
    assert 1 <= beds.idle_cores(0.05) <= beds.available_cores()
    line = bench.format_machine(info)
    assert line.startswith(info["cpu"]) and f"{info['logical_cpus']} logical CPUs" in line


def test_format_table_rows() -> None:
    row = {"group": "3D bed", "case": "rotations on, 1 thread", "n": 10, "steps": 5,
           "threads": 1, "mps": 2.0, "ns_per_particle_step": 500.0, "ratio": 1.0,
           "runs_mps": [2.0, 2.1], "cpu_mps": 2.2, "rebuilds": 1, "contacts": 4.5,
           "note": ""}
    text = bench.format_table([row], with_machine=False)
    lines = text.splitlines()
    assert lines[0].startswith("| group | case |") and len(lines) == 3
    assert "| 2.00 | 500 | 1.00 | 2.00, 2.10 | 2.20 | 1 | 4.50 |" in lines[2]


def test_the_benchmark_still_offers_the_machine_names() -> None:
    """``pypack bench`` and older callers import them from the benchmark module."""
    assert bench.machine_info is machine.machine_info
    assert bench.format_machine is machine.format_machine


def test_revision_is_the_checkouts_commit(tmp_path: Path) -> None:
    root = Path(__file__).parents[1]
    head = subprocess.run(["git", "-C", str(root), "rev-parse", "--short", "HEAD"],
                          capture_output=True, text=True, check=False).stdout.strip()
    if not head:
        pytest.skip("not a git checkout")
    found = machine.revision(root / "pypack")
    assert found in (head, f"{head} + changes")
    assert machine.revision(tmp_path) == ""


# ---------------------------------------------------------------------------------------
# Tables of the workflows
# ---------------------------------------------------------------------------------------


def test_write_csv_formats_floats_only(tmp_path: Path) -> None:
    rows = [{"name": "a", "n": 3, "ok": True, "x": 1.0 / 3.0},
            {"name": "b|c", "n": 12345678, "ok": False, "x": 2.5e-12}]
    path = tables.write_csv(tmp_path / "t.csv", rows, lead={"run": "r1"})
    assert path == tmp_path / "t.csv"
    with path.open(newline="") as fh:
        back = list(csv.DictReader(fh))
    assert list(back[0]) == ["run", "name", "n", "ok", "x"]
    assert back[0] == {"run": "r1", "name": "a", "n": "3", "ok": "True", "x": "0.333333"}
    assert back[1]["n"] == "12345678" and back[1]["x"] == "2.5e-12"
    tables.write_csv(tmp_path / "all.csv", rows, digits=None, fields=["x", "name"],
                     extra="ignore")
    with (tmp_path / "all.csv").open(newline="") as fh:
        back = list(csv.DictReader(fh))
    assert back == [{"x": repr(1.0 / 3.0), "name": "a"}, {"x": "2.5e-12", "name": "b|c"}]
    with pytest.raises(ValueError):
        tables.write_csv(tmp_path / "bad.csv", rows, fields=["x"])
    assert tables.write_csv(tmp_path / "none.csv", []) is None
    assert not (tmp_path / "none.csv").exists()


def test_markdown_table() -> None:
    text = tables.markdown_table(["a", "b"], [[1, "x|y"], [2.5, ""]])
    assert text.splitlines() == ["| a | b |", "|---|---|", "| 1 | x/y |", "| 2.5 |  |"]
    assert tables.markdown_table(["only"], []) == "| only |\n|---|"


@pytest.mark.parametrize(("value", "digits", "text"), [
    (0.0, 2, "0"), (None, 2, "–"), (float("nan"), 2, "–"), (0.012345, 2, "0.012"),
    (0.012345, 3, "0.0123"), (-1.5, 2, "-1.5"), (12345.0, 2, "1.2e+04"),
    (5e-4, 2, "5.0e-04"), (3, 2, "3")])
def test_significant(value: float | None, digits: int, text: str) -> None:
    assert tables.significant(value, digits) == text


def test_command_line_names_no_machine_path(tmp_path: Path) -> None:
    root = Path(__file__).parents[1]
    script = root / "workflows" / "scale" / "run.py"
    assert tables.command_line(script, ["--floors", "0.3", "--out", "my dir"]) == \
        "python workflows/scale/run.py --floors 0.3 --out 'my dir'"
    assert tables.command_line(script, []) == "python workflows/scale/run.py"
    assert tables.command_line(tmp_path / "loose.py", ["-q"]) == "python loose.py -q"
