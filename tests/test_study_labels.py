"""A study cell's labels are its scene: sweeps that would overwrite each other are
refused before anything runs, sweep values of every documented kind (lists, vectors,
mixed strings and numbers) are stored as coordinates, a part of another scene is never
combined, and a pack's warnings name the pack and its cell."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import netCDF4
import numpy as np
import pytest

from pypack import ParameterError, PypackError
from pypack.study import Study, Sweep, run_study
from pypack.study.coordinates import sweep_coordinate
from pypack.study.ensemble import combine
from pypack.study.plan import plan
from pypack.study.resume import resume_command

BASE = """
[domain]
dimension = 2
length = 0.2
height = 0.03

[particles]
radius = 0.01

[layers]
thickness = 0.08

[dynamics]
settle_time = 0.05
"""

GAUSSIAN = BASE.replace("radius = 0.01", 'distribution = "gaussian"\nmean = 0.01\n'
                                         "std = 0.001\nmin = 0.008\nmax = 0.012")


def study(folder: Path, text: str) -> Study:
    (folder / "box.toml").write_text(BASE)
    (folder / "wide.toml").write_text(BASE.replace("length = 0.2", "length = 0.3"))
    (folder / "gauss.toml").write_text(GAUSSIAN)
    path = folder / "study.toml"
    path.write_text('base = "box.toml"\npacks = 1\n' + text)
    return Study.from_toml(path)


# --- labels that would lie --------------------------------------------------------------

@pytest.mark.parametrize("sweeps, message", [
    # two sweeps that both switch the base scene: the later one would silently win
    ('[sweep.law]\ncongruent = {}\ngaussian = { base = "gauss.toml" }\n'
     '[sweep.container]\nnarrow = {}\nwide = { base = "wide.toml" }\n',
     r"sweeps 'sweep.law' and 'sweep.container' both switch the base scene"),
    # a list sweep and a named entry that set the same key
    ('[sweep]\n"material.friction" = [0.1, 0.2]\n'
     '[sweep.variant]\nplain = {}\nslippery = { "material.friction" = 0.0 }\n',
     r"sweeps 'material.friction' and 'sweep.variant' both set 'material.friction'"),
    # a named entry given as a nested table sets the same key
    ('[sweep]\n"material.friction" = [0.1, 0.2]\n'
     '[sweep.variant]\nplain = {}\nslippery = { material = { friction = 0.0 } }\n',
     r"both set 'material.friction'"),
    # a table holds a key another sweep sets
    ('[sweep]\n"forces.nearfield.cutoff" = [0.01, 0.02]\n'
     '[sweep.field]\noff = {}\n'
     'on = { "forces.nearfield" = { alpha1 = 1e-6, cutoff = 0.03 } }\n',
     r"set 'forces.nearfield.cutoff' and 'forces.nearfield'"),
    # two named sweeps
    ('[sweep.a]\nx = { "layers.density" = 0.3 }\ny = {}\n'
     '[sweep.b]\nu = {}\nv = { "layers.density" = 0.35 }\n',
     r"sweeps 'sweep.a' and 'sweep.b' both set 'layers.density'"),
])
def test_sweeps_that_overwrite_each_other_are_refused(tmp_path, sweeps, message):
    with pytest.raises(ParameterError, match=message):
        study(tmp_path, sweeps)


def test_one_sweep_may_switch_base_and_keys_together(tmp_path):
    """The precedence problem needs two sweeps: one named sweep holding both is fine,
    and its cells run exactly the scene their label names."""
    s = study(tmp_path, '[sweep.law]\ncongruent = {}\n'
                        'gaussian = { base = "gauss.toml", "material.friction" = 0.0 }\n'
                        '[sweep]\n"dynamics.rotations" = [true, false]\n')
    cells = {(c.labels[0], c.labels[1]): c.scene for c in s.cells()}
    assert cells[("gaussian", False)].particles.distribution == "gaussian"
    assert cells[("gaussian", False)].material.friction == 0.0
    assert cells[("congruent", True)].particles.distribution == "congruent"
    assert cells[("congruent", True)].material.friction == 0.2
    assert cells[("gaussian", True)].dynamics.rotations is True


def test_a_part_of_another_scene_is_never_combined(tmp_path):
    """A part whose recorded scene is not its cell's (swapped in by hand, here with its
    fingerprint made to match) is refused at combine time, naming the cell."""
    s = study(tmp_path, '[sweep]\n"material.friction" = [0.1, 0.3]\n')
    out = tmp_path / "out.nc"
    run_study(s, out, log=lambda m: None)
    tasks = plan(s, out)
    a, b = tasks
    # Part b gets part a's pack and a fingerprint that claims b's task.
    shutil.copy(a.part, b.part)
    with netCDF4.Dataset(b.part, "a") as nc:
        fp = json.loads(nc.getncattr("part_fingerprint"))
        fp["scene_toml"] = b.scene_toml
        fp["spawn_key"] = list(b.spawn_key)
        nc.setncattr("part_fingerprint", json.dumps(fp, sort_keys=True))
        from pypack.study.parts import _digest
        nc.setncattr("part_sha256", _digest(nc))
    with pytest.raises(PypackError, match=r"does not hold a pack of the scene of its cell "
                                          r"\(friction=0.3\)"):
        combine(s, tasks)


# --- sweep values of every kind -----------------------------------------------------------

@pytest.mark.parametrize("values, labels, dtype", [
    ('["auto", 1e-4]', ["auto", "0.0001"], object),
    ('["off", 3.0]', ["off", "3.0"], object),
    ("[[0.0, 0.0], [0.5, 0.0]]", ["[0.0, 0.0]", "[0.5, 0.0]"], object),
    ("[1, 2]", [1, 2], np.int64),
    ("[1, 2.5]", [1.0, 2.5], np.float64),
    ("[true, false]", [True, False], bool),
])
def test_sweep_values_of_every_kind_are_stored(tmp_path, values, labels, dtype):
    """Lists, vectors and mixed strings and numbers become coordinates the dataset can
    store (planned and test-written before the first pack runs); the cells ran the value
    their label says."""
    key = {'["auto", 1e-4]': "dynamics.dt", '["off", 3.0]': "dynamics.active_depth",
           "[[0.0, 0.0], [0.5, 0.0]]": "forces.fluid_velocity",
           "[1, 2]": "layers.max_tries", "[1, 2.5]": "dynamics.skin",
           "[true, false]": "dynamics.rotations"}[values]
    if key == "layers.max_tries":
        labels, values = [100000, 200000], "[100000, 200000]"
    s = study(tmp_path, f'[sweep]\n"{key}" = {values}\n')
    ds = run_study(s, tmp_path / "out.nc", log=lambda m: None)
    name = key.split(".")[-1]
    assert ds[name].values.tolist() == labels
    assert ds[name].dtype == dtype or (dtype is object and ds[name].dtype.kind in "OU")
    for cell in s.cells():
        text = str(ds.scene_toml.sel({name: ds[name].values[cell.index[0]]}).values)
        assert text == cell.scene.to_toml()


def test_values_stored_as_one_label_are_refused():
    """No valid scene value is a string that reads as a number, so the check is met only
    through a hand-made sweep; it stands guard for keys to come."""
    sweep = Sweep("dt", ("1e-05", 1e-05), ({}, {}), "dynamics.dt")
    with pytest.raises(ParameterError, match=r"sweep 'dynamics.dt'.*not all different"):
        sweep_coordinate(sweep)


def test_the_same_vector_twice_is_refused(tmp_path):
    with pytest.raises(ParameterError, match=r"more than once"):
        study(tmp_path, '[sweep]\n"forces.fluid_velocity" = [[1, 0], [1.0, 0.0]]\n')


# --- messages -----------------------------------------------------------------------------

def test_worker_warnings_name_the_pack_and_cell(tmp_path):
    """A pack's UnsettledPackWarning comes back with its outcome (as from a worker
    process, through the same tuple) as one line naming the pack and its cell, not as a
    raw warning with a source path."""
    s = study(tmp_path, '[sweep]\n"material.friction" = [0.1, 0.3]\n')
    messages: list[str] = []
    run_study(s, tmp_path / "out.nc", log=messages.append)
    notes = [m for m in messages if m.startswith("warning:")]
    assert notes, messages
    for note in notes:
        assert "\n" not in note and ".py" not in note
        assert note.startswith(("warning: pack c0-p0000 (friction=0.1): ",
                                "warning: pack c1-p0000 (friction=0.3): "))
        assert "not settled" in note


@pytest.mark.parametrize("kw, tail", [
    ({}, []),
    ({"workers": 2}, ["--workers", "2"]),
    ({"workers": 2, "scheduler": "tcp://127.0.0.1:8786"}, ["--scheduler",
                                                            "tcp://127.0.0.1:8786"]),
    ({"threads": 2, "fast": True}, ["--threads", "2", "--fast"]),
])
def test_resume_command_keeps_every_option_and_quotes_paths(kw, tail):
    import shlex

    line = resume_command("my studies/s t.toml", "out dir/o'ut.nc", **kw)
    assert shlex.split(line) == ["pypack", "study", "my studies/s t.toml", "-o",
                                 "out dir/o'ut.nc", *tail, "--resume"]


def test_resume_confirms_only_the_packs_that_will_run(tmp_path):
    s = study(tmp_path, '[sweep]\n"material.friction" = [0.1, 0.3]\n')
    out = tmp_path / "out.nc"
    seen: list[list[str]] = []
    run_study(s, out, log=lambda m: None, confirm=lambda todo: seen.append(
        [t.name for t in todo]))
    assert seen == [["c0-p0000", "c1-p0000"]]
    Path(plan(s, out)[1].part).unlink()
    run_study(s, out, resume=True, log=lambda m: None,
              confirm=lambda todo: seen.append([t.name for t in todo]))
    assert seen[1] == ["c1-p0000"]
    run_study(s, out, resume=True, log=lambda m: None,
              confirm=lambda todo: seen.append([t.name for t in todo]))
    assert len(seen) == 2                 # nothing to run: nothing to confirm


def test_cli_estimates_only_what_runs_and_prints_no_nan_for_one_pack(tmp_path, capsys):
    from pypack.cli import main

    study(tmp_path, '[sweep]\n"material.friction" = [0.1, 0.3]\n')
    out = str(tmp_path / "out.nc")
    assert main(["study", str(tmp_path / "study.toml"), "-o", out]) == 0
    first = capsys.readouterr().out
    assert first.startswith("estimate: 2 packs")
    assert "friction=0.1: phi = " in first and "(1 pack)" in first and "nan" not in first
    Path(out).unlink()
    Path(tmp_path / "out.nc.parts" / "c1-p0000.nc").unlink()
    assert main(["study", str(tmp_path / "study.toml"), "-o", out, "--resume"]) == 0
    again = capsys.readouterr().out
    assert again.startswith("estimate: ") and "2 packs" not in again.splitlines()[0]
    Path(out).unlink()
    assert main(["study", str(tmp_path / "study.toml"), "-o", out, "--resume"]) == 0
    assert not capsys.readouterr().out.startswith("estimate")     # nothing to run
