"""The README's examples work as written.

A fenced block directly after a marker line is checked:

- ``<!-- readme-test: run -->``: a Python block, run in a subprocess from a temporary
  folder that sees the checkout's ``workflows/`` (the README's paths are relative to the
  checkout);
- ``<!-- readme-test: run slow -->``: the same, only with ``pytest -m slow``;
- ``<!-- readme-test: study PATH -->``: a study TOML, read and validated (every cell) as
  if saved at PATH.

Every other Python block must at least compile.
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

from pypack.study import Study

ROOT = Path(__file__).parents[1]
README = ROOT / "README.md"
MARKER = "<!-- readme-test:"
BLOCK = re.compile(r"(?:<!-- readme-test: (?P<mark>[^>]*?) -->\n)?```(?P<lang>[\w-]*)\n"
                   r"(?P<code>.*?)^```", re.DOTALL | re.MULTILINE)


def readme_blocks() -> list[tuple[str, str, str, int]]:
    """(mark, language, code, line of the fence) of every fenced block."""
    text = README.read_text(encoding="utf-8")
    return [(m["mark"] or "", m["lang"], m["code"], text.count("\n", 0, m.start("lang")) + 1)
            for m in BLOCK.finditer(text)]


BLOCKS = readme_blocks()


def marked(kind: str) -> list[pytest.param]:
    """The blocks marked ``kind`` ("run", "run slow" or "study", which takes a path)."""
    return [pytest.param(code, mark, id=f"README.md:{line}")
            for mark, _, code, line in BLOCKS
            if mark == kind or (kind == "study" and mark.startswith("study "))]


def run_block(code: str, tmp_path: Path) -> None:
    (tmp_path / "workflows").symlink_to(ROOT / "workflows", target_is_directory=True)
    script = tmp_path / "example.py"
    script.write_text(code, encoding="utf-8")
    env = dict(os.environ, MPLBACKEND="Agg")
    done = subprocess.run([sys.executable, str(script)], cwd=tmp_path, env=env,
                          capture_output=True, text=True, timeout=600, check=False)
    assert done.returncode == 0, f"README example failed:\n{code}\n{done.stderr[-3000:]}"


def test_every_marker_belongs_to_a_block():
    text = README.read_text(encoding="utf-8")
    marks = [mark for mark, _, _, _ in BLOCKS if mark]
    assert len(marks) == text.count(MARKER), "a readme-test marker is not right above a fence"
    for mark in marks:
        assert mark in ("run", "run slow") or (mark.split()[0] == "study"
                                               and len(mark.split()) == 2), mark
    assert marked("run") and marked("study"), "no marked example found in the README"


@pytest.mark.parametrize(("code", "line"),
                         [pytest.param(code, line, id=f"README.md:{line}")
                          for _, lang, code, line in BLOCKS if lang == "python"])
def test_python_blocks_compile(code, line):
    compile(code, f"README.md:{line}", "exec")


@pytest.mark.parametrize(("code", "mark"), marked("run"))
def test_runnable_examples(code, mark, tmp_path):
    run_block(code, tmp_path)


@pytest.mark.slow
@pytest.mark.parametrize(("code", "mark"), marked("run slow"))
def test_slow_runnable_examples(code, mark, tmp_path):
    run_block(code, tmp_path)


@pytest.mark.parametrize(("code", "mark"), marked("study"))
def test_study_examples_are_valid(code, mark):
    where = ROOT / mark.split(maxsplit=1)[1]
    study = Study.from_dict(tomllib.loads(code), where.parent, code)
    names = [s.name for s in study.sweeps] + ["pack"]
    # The README names the dimensions of the example's dataset.
    assert f"({', '.join(names)})" in README.read_text(encoding="utf-8")
