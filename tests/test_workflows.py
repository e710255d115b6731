"""The workflows run on the library as it is: every script starts (``--help``), every
pypack name they import exists, no script grows past a readable size, and the
active-zone measurement measures ``generate``'s own packs."""

from __future__ import annotations

import ast
import importlib
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import pypack

ROOT = Path(__file__).parents[1]
WORKFLOWS = ROOT / "workflows"
MODULES = sorted(WORKFLOWS.glob("*/*.py"))
SCRIPTS = [p for p in MODULES if "__main__" in p.read_text(encoding="utf-8")]
MAX_LINES = 450


def name(path: Path) -> str:
    return path.relative_to(ROOT).as_posix()


def test_the_scripts_are_found() -> None:
    found = {name(p) for p in SCRIPTS}
    assert {"workflows/active_zone/measure.py", "workflows/scale/run.py",
            "workflows/peer/run.py"} <= found
    assert "workflows/active_zone/zone_report.py" not in found      # a module, not a script


@pytest.mark.parametrize("path", MODULES, ids=name)
def test_module_is_of_readable_size(path: Path) -> None:
    lines = len(path.read_text(encoding="utf-8").splitlines())
    assert lines <= MAX_LINES, f"{name(path)} has {lines} lines (at most {MAX_LINES})"


def pypack_imports(path: Path) -> list[tuple[str, str | None]]:
    """(module, name) of every pypack import in the file, at any level."""
    out: list[tuple[str, str | None]] = []
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.ImportFrom) and node.module and node.level == 0 \
                and node.module.split(".")[0] == "pypack":
            out += [(node.module, alias.name) for alias in node.names]
        elif isinstance(node, ast.Import):
            out += [(alias.name, None) for alias in node.names
                    if alias.name.split(".")[0] == "pypack"]
    return out


@pytest.mark.parametrize("path", MODULES, ids=name)
def test_every_pypack_name_imported_exists(path: Path) -> None:
    missing = []
    for module, attr in pypack_imports(path):
        try:
            mod = importlib.import_module(module)
        except ImportError as exc:
            missing.append(f"{module}: {exc}")
            continue
        if attr is not None and not hasattr(mod, attr):
            try:
                importlib.import_module(f"{module}.{attr}")
            except ImportError:
                missing.append(f"{module}.{attr}")
    assert not missing, missing


@pytest.mark.parametrize("path", SCRIPTS, ids=name)
def test_script_starts(path: Path, tmp_path: Path) -> None:
    """``--help`` imports the script and its own modules from another folder."""
    out = subprocess.run([sys.executable, str(path), "--help"], capture_output=True,
                         text=True, timeout=120, cwd=tmp_path, check=False)
    assert out.returncode == 0, out.stderr[-2000:]
    assert out.stdout.startswith("usage:")
    assert list(tmp_path.iterdir()) == []                 # --help writes nothing


@pytest.fixture
def active_zone(monkeypatch: pytest.MonkeyPatch):
    monkeypatch.syspath_prepend(str(WORKFLOWS / "active_zone"))
    return importlib.import_module("measure")


@pytest.mark.filterwarnings("ignore::pypack.UnsettledPackWarning")
def test_the_active_zone_measures_generates_own_pack(active_zone) -> None:
    """Two layers of example 5.1: the bed measure.py records is the one generate makes,
    and the records of its stages agree with each other."""
    spec = active_zone.RunSpec("5.1", False, seed=1, chunks=2, max_layers=2, tail=False)
    data = active_zone.run(spec, log=False)
    scene = active_zone.scene_for(spec)
    seen = []

    def stop(state) -> None:
        seen.append(np.array(state.positions))
        if state.stage == 1:
            raise StopIteration

    with pytest.raises(StopIteration):
        pypack.generate(scene, seed=1, on_stage=stop)
    np.testing.assert_array_equal(data["f_positions"], seen[1])
    added = data["s_added"].astype(int)
    assert data["s_n"].tolist() == np.cumsum(added).tolist() == [len(s) for s in seen]
    # (a): every particle of the first layer, once, in stage 2
    assert data["a_stage"].tolist() == [2] * added[0]
    np.testing.assert_allclose(
        data["a_disp"], np.linalg.norm(seen[1][: added[0]] - seen[0], axis=1)
        / (2.0 * scene.particles.radius), rtol=1e-6)
    # (c): t = 0, settle_time / 2, settle_time per stage; nothing left at the stage's end
    assert data["c_t"].tolist() == [0.0, 0.5, 1.0] * 2
    assert data["c_rem_max"][2] == data["c_rem_max"][5] == 0.0
