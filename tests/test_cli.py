"""The ``pypack`` command as a user meets it: one error style (``pypack: error: ...``,
exit 2, no traceback unless ``--debug``), bad numbers, wrong files, outputs that are
inputs or cannot be written, warnings, the cost estimate and ``--yes``, and Ctrl-C
(exit 130, one line).

The cases where the process matters (the exit status seen by a shell, the traceback
printed or not, SIGINT, the console script) run ``pypack`` as a subprocess; the others
call :func:`pypack.cli.main` in this process (the same code, without the 2 s start of a
Python process that imports pypack) on real files and real mounts.
"""

from __future__ import annotations

import contextlib
import io
import os
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
import xarray as xr
from faults import PYPACK, SCENE, STUDY, one_error, pypack, read_only, terminal_sigint, tmpfs

import pypack as pp
from pypack.cli import main


@contextlib.contextmanager
def _cwd(folder: Path | None) -> Iterator[None]:
    old = os.getcwd()
    if folder is not None:
        os.chdir(folder)
    try:
        yield
    finally:
        os.chdir(old)


def cli(*args: str | os.PathLike[str], cwd: Path | None = None
        ) -> subprocess.CompletedProcess[str]:
    """Run ``pypack ARGS`` in this process (``main``), in ``cwd``; the outputs and the
    exit status as a finished process."""
    out, err = io.StringIO(), io.StringIO()
    with _cwd(cwd), contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            status = main([str(a) for a in args])
        except SystemExit as exc:                     # argparse
            status = int(exc.code or 0)
    return subprocess.CompletedProcess(["pypack", *map(str, args)], status, out.getvalue(),
                                       err.getvalue())


@pytest.fixture
def files(tmp_path: Path) -> Path:
    """A folder with scene.toml and study.toml (STUDY on SCENE)."""
    (tmp_path / "scene.toml").write_text(SCENE)
    (tmp_path / "study.toml").write_text(STUDY)
    return tmp_path


@pytest.fixture(scope="module")
def made(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A folder holding pack.nc and study.nc, written by pypack."""
    folder = tmp_path_factory.mktemp("made")
    (folder / "scene.toml").write_text(SCENE)
    (folder / "study.toml").write_text(STUDY)
    pp.generate(pp.Scene.from_toml_text(SCENE), seed=2).to_netcdf(folder / "pack.nc")
    pp.run_study(folder / "study.toml", folder / "study.nc")
    return folder


# --------------------------------------------------------------------------- bad numbers

@pytest.mark.parametrize(("args", "expected"), [
    (["pack", "scene.toml", "--seed", "-1"],
     "argument --seed: seeds are integers >= 0, got '-1'"),
    (["pack", "scene.toml", "--seed", "1.5"],
     "argument --seed: seeds are integers >= 0, got '1.5'"),
    (["pack", "scene.toml", "--threads", "0"],
     "argument --threads: must be an integer >= 1 or \"auto\", got '0'"),
    (["study", "study.toml", "-o", "s.nc", "--workers", "0"],
     "argument --workers: must be an integer >= 1, got '0'"),
    (["study", "study.toml", "-o", "s.nc", "--threads", "-2"],
     "argument --threads: must be an integer >= 1, got '-2'"),
    (["bench", "--repeats", "0"], "argument --repeats: must be an integer >= 1, got '0'"),
    (["export", "pack.nc", "--format", "xyz"], "argument --format: invalid choice: 'xyz'"),
])
def test_bad_numbers_name_the_option_and_the_range(files: Path, args: list[str],
                                                   expected: str) -> None:
    line = one_error(cli(*args, cwd=files))
    assert line.startswith(f"pypack: error: {expected}")
    assert not list(files.glob("*.nc"))


# ---------------------------------------------------------------------------- TOML files

def test_toml_syntax_error_names_file_line_and_column(files: Path) -> None:
    (files / "bad.toml").write_text("[domain]\ndimension = 2\nlength = 0.3 m\n")
    line = one_error(cli("pack", "bad.toml", cwd=files))
    assert line == ("pypack: error: bad.toml, line 3, column 14: invalid TOML: expected "
                    "newline or end of document after a statement (the line reads "
                    "'length = 0.3 m')")


def test_debug_shows_the_traceback(files: Path) -> None:
    (files / "bad.toml").write_text("a = 1\na = 2\n")
    proc = pypack("--debug", "pack", "bad.toml", cwd=files)
    assert proc.returncode == 2
    assert "Traceback" in proc.stderr and "ParameterError" in proc.stderr
    assert proc.stderr.splitlines()[-1] == (
        "pypack: error: bad.toml, line 2, column 6: invalid TOML: duplicate key 'a' (the line "
        "reads 'a = 2')")


def test_utf16_scene_and_bom_scene(files: Path) -> None:
    (files / "wide.toml").write_bytes(SCENE.encode("utf-16"))
    assert one_error(cli("pack", "wide.toml", cwd=files)) == (
        "pypack: error: wide.toml: the file is UTF-16 text; TOML files must be UTF-8 (save it "
        "as UTF-8)")
    (files / "bom.toml").write_bytes(b"\xef\xbb\xbf" + SCENE.encode())
    proc = cli("pack", "bom.toml", "-q", cwd=files)
    assert proc.returncode == 0 and "phi = " in proc.stdout, proc.stderr


def test_study_toml_and_its_base_scene_errors(files: Path) -> None:
    (files / "bad_study.toml").write_text('base = "scene.toml"\npacks = 1\npacks = 2\n')
    assert one_error(cli("study", "bad_study.toml", "-o", "s.nc", cwd=files)) == (
        "pypack: error: bad_study.toml, line 3, column 10: invalid TOML: duplicate key "
        "'packs' (the line reads 'packs = 2')")
    (files / "broken.toml").write_text("[domain\n")
    (files / "study2.toml").write_text('base = "broken.toml"\n')
    line = one_error(cli("study", "study2.toml", "-o", "s.nc", cwd=files))
    assert line.startswith("pypack: error: broken.toml, line 1, column 8: invalid TOML")


def test_a_netcdf_file_given_as_the_scene(made: Path) -> None:
    assert one_error(cli("pack", "pack.nc", cwd=made)) == (
        "pypack: error: pack.nc: expected a scene TOML file, found a netCDF file")


# --------------------------------------------------------------------------- wrong files

def test_a_pack_file_given_to_report(made: Path, tmp_path: Path) -> None:
    line = one_error(pypack("report", made / "pack.nc", "-o", tmp_path / "rep"))
    assert line == (f"pypack: error: {made / 'pack.nc'}: this is a pypack pack file, not a "
                    "study file; use `pypack export` (or pypack.Pack.from_netcdf) for it")
    assert not (tmp_path / "rep").exists()


def test_a_study_file_given_to_export(made: Path, tmp_path: Path) -> None:
    line = one_error(pypack("export", made / "study.nc", "--format", "csv", "-o",
                            tmp_path / "x.csv"))
    assert line == (f"pypack: error: {made / 'study.nc'}: this is a pypack study file; "
                    "export one of its packs with --cell KEY=VALUE (one per sweep) and "
                    "--pack I, or summarise it with `pypack report`")
    assert not (tmp_path / "x.csv").exists()


def test_a_netcdf_file_pypack_did_not_write(tmp_path: Path) -> None:
    xr.Dataset({"phi": ("x", np.ones(3))}, attrs={"title": "porosity log"}).to_netcdf(
        tmp_path / "other.nc", engine="netcdf4")
    assert one_error(cli("export", "other.nc", "--format", "csv", cwd=tmp_path)) == (
        "pypack: error: other.nc: not a pypack pack file (pypack did not write it, phi has "
        "dimensions ('x',), a pack's phi is a scalar; its title: 'porosity log')")
    assert one_error(cli("report", "other.nc", cwd=tmp_path)) == (
        "pypack: error: other.nc: not a pypack study file (pypack did not write it, phi has "
        "no dimension pack; its title: 'porosity log')")


def test_a_text_file_given_as_a_pack(files: Path) -> None:
    (files / "pack.csv").write_text("id,x_m,y_m\n1,0.1,0.2\n")
    assert one_error(cli("export", "pack.csv", "--format", "vtk", cwd=files)) == (
        "pypack: error: pack.csv: not a netCDF file (expected a pypack pack file written by "
        "`pypack pack -o`, found a text file)")
    assert one_error(cli("report", "scene.toml", cwd=files)) == (
        "pypack: error: scene.toml: not a netCDF file (expected a pypack study file written by "
        "`pypack study`, found a TOML file)")
    assert one_error(cli("export", "missing.nc", "--format", "vtk", cwd=files)) == (
        "pypack: error: missing.nc: no such file (expected a pypack pack file written by "
        "`pypack pack -o`)")


# ------------------------------------------------------------------------ output safety

@pytest.mark.parametrize("spelling", ["scene.toml", "./sub/../scene.toml", "link.toml"])
def test_pack_output_that_is_the_input(files: Path, spelling: str) -> None:
    """A TOML input named as -o is refused by its suffix; a scene whose own name ends in
    .nc (every spelling of it) by the input check."""
    (files / "sub").mkdir()
    (files / "link.toml").symlink_to(files / "scene.toml")
    line = one_error(cli("pack", "scene.toml", "-o", spelling, cwd=files))
    assert "pypack pack writes a netCDF pack file" in line and "'.toml'" in line
    assert (files / "scene.toml").read_text() == SCENE
    (files / "scene.nc").write_text(SCENE)
    odd = spelling.replace("scene.toml", "scene.nc").replace("link.toml", "link.nc")
    if odd == "link.nc":
        (files / "link.nc").symlink_to(files / "scene.nc")
    line = one_error(cli("pack", "scene.nc", "-o", odd, cwd=files))
    assert "it is the input scene.nc; writing it would destroy the input" in line
    assert (files / "scene.nc").read_text() == SCENE


def test_plot_and_output_of_the_same_file(files: Path) -> None:
    """-o (netCDF) and --plot (an image) can never name one file: their suffixes differ."""
    line = one_error(cli("pack", "scene.toml", "-o", "p.nc", "--plot", "./p.nc", cwd=files))
    assert line.startswith("pypack: error: --plot ./p.nc: pypack pack writes an image")
    line = one_error(cli("pack", "scene.toml", "--plot", "scene.toml", cwd=files))
    assert "--plot scene.toml" in line and "'.toml'" in line
    (files / "scene.png").write_text(SCENE)          # a scene with an image's name
    line = one_error(cli("pack", "scene.png", "--plot", "scene.png", cwd=files))
    assert "cannot write scene.png: it is the input scene.png" in line
    assert not list(files.glob("p.nc*"))


def test_study_output_that_is_an_input(files: Path) -> None:
    for out in ("study.toml", "scene.toml"):
        line = one_error(cli("study", "study.toml", "-o", out, cwd=files))
        assert f"-o {out}: pypack study writes a netCDF study file" in line
    (files / "study.nc").write_text(STUDY)           # a study TOML with a netCDF name
    line = one_error(cli("study", "study.nc", "-o", "study.nc", cwd=files))
    assert "cannot write study.nc: it is the input" in line
    assert (files / "study.nc").read_text() == STUDY
    assert (files / "study.toml").read_text() == STUDY
    assert (files / "scene.toml").read_text() == SCENE


def test_export_output_that_is_the_pack(made: Path) -> None:
    before = (made / "pack.nc").read_bytes()
    line = one_error(cli("export", "pack.nc", "--format", "csv", "-o", "pack.nc", cwd=made))
    assert "cannot write pack.nc: it is the input pack.nc" in line
    assert (made / "pack.nc").read_bytes() == before


def test_output_under_a_regular_file(files: Path) -> None:
    t0 = time.monotonic()
    line = one_error(cli("pack", "scene.toml", "-o", "scene.toml/out/pack.nc", cwd=files))
    assert line == ("pypack: error: cannot write scene.toml/out/pack.nc: its folder cannot be "
                    "created, scene.toml is a file, not a folder")
    line = one_error(cli("report", "../made.nc", "-o", "scene.toml", cwd=files))
    assert "no such file" in line
    assert time.monotonic() - t0 < 60


def test_report_into_a_file(made: Path) -> None:
    line = one_error(cli("report", "study.nc", "-o", "scene.toml", cwd=made))
    assert line == ("pypack: error: cannot write the report into scene.toml: it is a file, "
                    "not a folder")


def test_read_only_output_is_refused_before_computing(files: Path, tmp_path: Path) -> None:
    (tmp_path / "src").mkdir()
    with read_only(tmp_path / "src", tmp_path / "ro") as ro:
        proc = cli("pack", "scene.toml", "-o", ro / "pack.nc", cwd=files)
        assert one_error(proc) == f"pypack: error: cannot write {ro / 'pack.nc'}: read-only " \
                                  "file system"
        assert "phi =" not in proc.stdout and "estimate" not in proc.stdout
        line = one_error(cli("study", "study.toml", "-o", ro / "s.nc", cwd=files))
        assert line == f"pypack: error: cannot write {ro / 's.nc'}: read-only file system"
    assert os.listdir(tmp_path / "src") == []


def test_full_disk_is_refused_before_computing(files: Path, tmp_path: Path) -> None:
    with tmpfs(tmp_path / "tiny", "64k") as disk:
        proc = cli("pack", "scene.toml", "-o", disk / "pack.nc", cwd=files)
        line = one_error(proc)
        assert line.startswith(f"pypack: error: cannot write {disk / 'pack.nc'}: not enough "
                               "free space on its file system (")
        assert "phi =" not in proc.stdout
        line = one_error(cli("study", "study.toml", "-o", disk / "s.nc", cwd=files))
        assert "not enough free space" in line
        assert os.listdir(disk) == []


# ------------------------------------------------------- estimate, --yes, warnings, Ctrl-C

def test_pack_prints_the_estimate_first_and_writes(files: Path) -> None:
    proc = cli("pack", "scene.toml", "-o", "out/pack.nc", cwd=files)
    assert proc.returncode == 0, proc.stderr
    first = proc.stdout.splitlines()[0]
    assert first.startswith("estimate: ~") and "particles" in first and " s" in first
    assert pp.Pack.from_netcdf(files / "out" / "pack.nc").radii.size > 50
    assert not list((files / "out").glob("*.part"))


def test_study_prints_the_estimate_and_report_and_export_run(files: Path) -> None:
    proc = cli("study", "study.toml", "-o", "s.nc", cwd=files)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.startswith("estimate: 2 packs: ~")
    proc = cli("report", "s.nc", "-o", "rep", cwd=files)
    assert proc.returncode == 0 and (files / "rep" / "tables.md").is_file(), proc.stderr


def _long_scene(folder: Path) -> Path:
    """A small scene with a day of settling per layer: estimated far above an hour even
    at the fastest speed a machine may have measured (5 h at 2e7 particle-steps/s)."""
    path = folder / "long.toml"
    path.write_text(SCENE.replace("settle_time = 0.5", "settle_time = 100000.0"))
    return path


def test_a_long_run_needs_yes(files: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    env = {**os.environ, "XDG_CACHE_HOME": str(files / "cache")}
    monkeypatch.setenv("XDG_CACHE_HOME", env["XDG_CACHE_HOME"])
    proc = cli("pack", _long_scene(files), cwd=files)
    line = one_error(proc)
    assert "--yes" in line and proc.stdout.startswith("estimate: ~")
    started = subprocess.Popen([*PYPACK, "pack", str(_long_scene(files)), "--yes"],
                               cwd=files, env=env, stdout=subprocess.PIPE,
                               stderr=subprocess.PIPE, text=True)
    try:
        assert started.stdout is not None
        assert started.stdout.readline().startswith("estimate: ~")
        time.sleep(0.5)
        assert started.poll() is None                  # running, not refused
    finally:
        started.kill()
        started.communicate(timeout=30)


def test_warnings_are_shown_in_pypack_style(files: Path) -> None:
    (files / "short.toml").write_text(SCENE.replace("settle_time = 0.5", "settle_time = 0.02"))
    proc = cli("pack", "short.toml", "-q", cwd=files)
    assert proc.returncode == 0, proc.stderr
    assert "pypack: warning: the pack is not settled" in proc.stderr
    assert "UnsettledPackWarning" not in proc.stderr and "warnings.warn" not in proc.stderr


def _interrupt(args: list[str], cwd: Path, ready: str, started: float = 0.5
               ) -> subprocess.CompletedProcess[str]:
    """Start ``pypack ARGS``, wait for ``ready`` on stdout, send SIGINT after ``started``
    seconds and return the finished process."""
    proc = subprocess.Popen([*PYPACK, *args], cwd=cwd, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, preexec_fn=terminal_sigint)
    assert proc.stdout is not None
    head = proc.stdout.readline()
    assert ready in head, head
    time.sleep(started)
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=120)
    return subprocess.CompletedProcess(proc.args, proc.returncode, head + out, err)


def test_ctrl_c_in_pack_exits_130_with_one_line(files: Path) -> None:
    (files / "slow.toml").write_text(SCENE.replace("settle_time = 0.5", "settle_time = 20.0"))
    proc = _interrupt(["pack", "slow.toml", "-o", "slow.nc"], files, "estimate")
    assert proc.returncode == 130, proc.stderr
    assert "Traceback" not in proc.stderr
    assert proc.stderr.strip().splitlines()[-1].startswith("pypack: interrupted")
    assert not list(files.glob("slow.nc*"))


def test_ctrl_c_in_study_says_how_to_resume(files: Path) -> None:
    (files / "slow.toml").write_text(SCENE.replace("settle_time = 0.5", "settle_time = 5.0"))
    (files / "slow_study.toml").write_text('base = "slow.toml"\npacks = 3\n')
    proc = _interrupt(["study", "slow_study.toml", "-o", "s.nc"], files, "estimate")
    assert proc.returncode == 130, proc.stderr
    assert "Traceback" not in proc.stderr
    last = proc.stderr.strip().splitlines()[-1]
    assert last.startswith("pypack: ") and "--resume" in last, proc.stderr


def test_python_dash_m_and_the_script_agree(files: Path) -> None:
    script = Path(sys.executable).with_name("pypack")
    proc = subprocess.run([str(script), "pack", "scene.toml", "--seed", "-3"], cwd=files,
                          capture_output=True, text=True, timeout=60)
    assert one_error(proc).startswith("pypack: error: argument --seed: seeds are integers")
