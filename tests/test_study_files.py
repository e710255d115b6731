"""A study and its base scenes read from Python as from the command line: a broken file
is one ParameterError naming it (and the line and column of a syntax error), never a
parser's traceback; a study builds its cell scenes once."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest
from conftest import small_scene

import pypack
from pypack.errors import ParameterError
from pypack.study import Study


def _base(folder: Path) -> Path:
    path = folder / "base.toml"
    path.write_text(small_scene(2).to_toml(), encoding="utf-8")
    return path


def test_a_syntax_error_in_the_study_names_file_line_and_column(tmp_path: Path) -> None:
    _base(tmp_path)
    study = tmp_path / "study.toml"
    study.write_text('base = "base.toml"\npacks = 2\n[sweep]\n"material.friction" = [0.1, \n',
                     encoding="utf-8")
    with pytest.raises(ParameterError, match=r"^\S*study\.toml, line \d+, column \d+.*: "
                                             r"invalid TOML"):
        Study.from_toml(study)


def test_a_study_in_utf16_or_a_netcdf_file_is_named(tmp_path: Path) -> None:
    _base(tmp_path)
    study = tmp_path / "study.toml"
    study.write_text('base = "base.toml"\n', encoding="utf-16")
    with pytest.raises(ParameterError, match="UTF-16 text; TOML files must be UTF-8"):
        Study.from_toml(study)
    study.write_bytes(b"CDF\x01" + bytes(60))
    with pytest.raises(ParameterError, match="expected a study TOML file, found"):
        Study.from_toml(study)
    with pytest.raises(ParameterError, match="no such file"):
        Study.from_toml(tmp_path / "missing.toml")


def test_a_syntax_error_in_a_base_scene_names_that_file(tmp_path: Path) -> None:
    base = _base(tmp_path)
    base.write_text(base.read_text() + "\n[layers\n", encoding="utf-8")
    study = tmp_path / "study.toml"
    study.write_text('base = "base.toml"\n', encoding="utf-8")
    with pytest.raises(ParameterError, match=r"base\.toml, line \d+, column \d+.*invalid TOML"):
        Study.from_toml(study)


def test_cell_scenes_are_built_once(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    _base(tmp_path)
    study = tmp_path / "study.toml"
    study.write_text('base = "base.toml"\npacks = 3\n[sweep]\n'
                     '"material.friction" = [0.1, 0.3]\n"dynamics.rotations" = [true, false]\n',
                     encoding="utf-8")
    built = []
    original = pypack.Scene.from_dict.__func__

    def counting(cls: type, data: dict) -> pypack.Scene:
        built.append(1)
        return original(cls, data)

    monkeypatch.setattr(pypack.Scene, "from_dict", classmethod(counting))
    s = Study.from_toml(study)
    assert len(built) == 4                       # one per cell, while reading
    cells = s.cells()
    from pypack.study.plan import plan
    tasks = plan(s, tmp_path / "out.nc")
    assert len(built) == 4 and len(cells) == 4 and len(tasks) == 12
    assert s.cells() is not cells and s.cells() == cells      # a copy of the one list


def test_simulate_takes_the_runs_step(tmp_path: Path) -> None:
    """dt given (as generate passes it) runs duration / dt steps; the same dt as the
    scene's gives the same state; a bad dt is named."""
    from pypack.scene.physics import time_step

    scene = small_scene(2)
    x = np.column_stack([np.arange(0.02, 0.29, 0.04), np.full(7, 0.05)])
    v = np.zeros_like(x)
    r = np.full(7, 0.01)
    dt = time_step(scene)
    a = pypack.simulate(x, v, r, scene, 0.05)
    b = pypack.simulate(x, v, r, scene, 0.05, dt=dt)
    assert np.array_equal(a.positions, b.positions) and a.info["steps"] == b.info["steps"]
    c = pypack.simulate(x, v, r, scene, 0.05, dt=dt / 2)
    assert c.info["steps"] == round(0.05 / (dt / 2)) and c.info["dt"] == dt / 2
    for bad in (0.0, -dt, float("nan"), float("inf")):
        with pytest.raises(ParameterError, match=r"^dt must be a finite number > 0 s, got "):
            pypack.simulate(x, v, r, scene, 0.05, dt=bad)


def test_generate_takes_the_checked_estimate_of_its_own_run_only() -> None:
    """generate(cost=) runs without checking the cost again, at the estimate's step; an
    Estimate of another scene (other step or dimension) or thread count is refused."""
    from pypack.packing.estimate import ConfirmationRequired, estimate

    scene = small_scene(2)
    est = estimate(scene)
    a = pypack.generate(scene, 0, cost=est)
    b = pypack.generate(scene, 0)
    assert np.array_equal(a.positions, b.positions) and a.info.dt == est.dt
    other = scene.replace(**{"dynamics.dt": est.dt / 2})
    for wrong in (estimate(other), estimate(small_scene(3)), estimate(scene, 2), "estimate"):
        with pytest.raises(ParameterError, match=r"^cost must be the Estimate of this run"):
            pypack.generate(scene, 0, cost=wrong)
    # the caller's checked estimate stands for the guard: a long one is not asked again
    long = dataclasses.replace(est, time_s=10 * 3600.0)
    with pytest.raises(ConfirmationRequired):
        from pypack.packing.estimate import check_cost
        check_cost(long)
    assert pypack.generate(scene, 0, cost=long).info.n_particles == a.info.n_particles


@pytest.mark.parametrize("bad", [0.0, -1.0, float("nan"), float("inf"), True, "1e-4"])
def test_estimate_names_a_bad_step_or_speed(bad: object) -> None:
    from pypack.packing.estimate import estimate

    with pytest.raises(ParameterError, match=r"^dt must be a finite number > 0 s, got "):
        estimate(small_scene(2), dt=bad)
    with pytest.raises(ParameterError, match=r"^speed must be a finite number > 0"):
        estimate(small_scene(2), speed=bad)
    assert estimate(small_scene(2), np.int64(2), speed=np.float64(2e6)).threads == 2
