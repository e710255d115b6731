"""The command line's output levels (-q/--quiet, -v/--verbose on every command) and its
refusal of an -o whose suffix is not what the command writes: real `pypack` processes."""

from __future__ import annotations

import subprocess
from pathlib import Path

import pytest
from faults import PYPACK, SCENE, STUDY

import pypack as pp

COMMANDS = ["pack", "study", "report", "export", "bench"]


def run(*args: str, cwd: Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run([*PYPACK, *args], cwd=cwd, capture_output=True, text=True,
                          timeout=300, check=False)


@pytest.fixture
def files(tmp_path: Path) -> Path:
    (tmp_path / "scene.toml").write_text(SCENE)
    (tmp_path / "study.toml").write_text(STUDY)
    return tmp_path


@pytest.mark.parametrize("command", COMMANDS)
def test_every_command_takes_quiet_and_verbose_but_not_both(files: Path, command: str
                                                            ) -> None:
    help_text = run(command, "--help", cwd=files).stdout
    assert "-q, --quiet" in help_text and "-v, --verbose" in help_text
    both = run(command, "-q", "-v", "x", cwd=files)
    assert both.returncode == 2
    assert both.stderr.strip().splitlines() == [
        f"pypack: error: argument -v/--verbose: not allowed with argument -q/--quiet "
        f"(see: pypack {command} --help)"]


def test_pack_quiet_prints_the_path_verbose_a_line_per_layer(files: Path) -> None:
    quiet = run("pack", "scene.toml", "-q", "-o", "q.nc", cwd=files)
    assert quiet.returncode == 0, quiet.stderr
    assert quiet.stdout == "q.nc\n" and quiet.stderr == ""
    normal = run("pack", "scene.toml", "-o", "n.nc", cwd=files)
    verbose = run("pack", "scene.toml", "-v", "-o", "v.nc", cwd=files)
    layers = pp.Pack.from_netcdf(files / "v.nc").info.n_layers
    lines = verbose.stdout.splitlines()
    stage = [x for x in lines if x.startswith("layer ")]
    assert len(stage) == layers and stage[-1].endswith("(last layer)")
    kinds = [x.split()[0] for x in normal.stdout.splitlines()]   # verbose keeps them all
    assert [x.split()[0] for x in lines if not x.startswith(("layer ", "  from"))] == kinds
    assert len(lines) == len(kinds) + layers + 1
    assert normal.stdout.startswith("estimate: ") and normal.stdout.endswith("wrote n.nc\n")
    nothing = run("pack", "scene.toml", "-q", cwd=files)      # no file: the result is phi
    assert nothing.stdout.startswith("phi = ") and len(nothing.stdout.splitlines()) == 1


def test_study_and_report_quiet_and_verbose(files: Path) -> None:
    quiet = run("study", "study.toml", "-o", "q.nc", "-q", cwd=files)
    assert quiet.returncode == 0, quiet.stderr
    assert quiet.stdout == "q.nc\n"
    verbose = run("study", "study.toml", "-o", "v.nc", "-v", cwd=files)
    ds = pp.open_study(files / "v.nc")
    per_pack = [x for x in verbose.stdout.splitlines() if x.startswith("pack c")]
    assert len(per_pack) == ds.phi.size and all(" phi = 0." in x for x in per_pack)
    assert "nan" not in verbose.stdout
    report = run("report", "q.nc", "-o", "rep", "-q", cwd=files)
    assert report.stdout.splitlines() == [str(Path("rep") / n) for n in
                                          ("tables.md", "phi.png", "snapshots.png")]
    assert "nan" not in (files / "rep" / "tables.md").read_text()


@pytest.mark.parametrize("args, message", [
    (["pack", "scene.toml", "-o", "p3d.data"],
     "pypack: error: -o p3d.data: pypack pack writes a netCDF pack file, but the name has "
     "the suffix '.data'; name the file with the suffix .nc (e.g. p3d.nc)"),
    (["pack", "scene.toml", "-o", "pack"],
     "pypack: error: -o pack: pypack pack writes a netCDF pack file, but the name has no "
     "suffix; name the file with the suffix .nc (e.g. pack.nc)"),
    (["study", "study.toml", "-o", "s.csv"],
     "pypack: error: -o s.csv: pypack study writes a netCDF study file, but the name has "
     "the suffix '.csv'; name the file with the suffix .nc (e.g. s.nc)"),
])
def test_an_output_of_the_wrong_suffix_is_refused(files: Path, args: list[str],
                                                  message: str) -> None:
    proc = run(*args, cwd=files)
    assert proc.returncode == 2 and proc.stderr.strip().splitlines() == [message]
    assert sorted(p.name for p in files.iterdir()) == ["scene.toml", "study.toml"]


def test_a_plot_of_an_image_format_is_written_and_another_refused(files: Path) -> None:
    proc = run("pack", "scene.toml", "--plot", "p.data", cwd=files)
    assert proc.returncode == 2
    line = proc.stderr.strip()
    assert line.startswith("pypack: error: --plot p.data: pypack pack writes an image")
    assert ".png" in line and ".svg" in line and "\n" not in line
    ok = run("pack", "scene.toml", "-q", "--plot", "p.svg", cwd=files)
    assert ok.returncode == 0 and ok.stdout == "p.svg\n"
    assert (files / "p.svg").read_text().lstrip().startswith("<?xml")
