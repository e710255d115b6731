"""The examples of the README and of the pages in docs/ work as written.

A fenced block directly after a marker line is checked, in README.md and in every
docs/*.md page alike:

- ``<!-- readme-test: run -->``: a Python block, run in a subprocess from a temporary
  folder that sees the checkout's ``workflows/`` (the pages' paths are relative to the
  checkout);
- ``<!-- readme-test: run slow -->``: the same, only with ``pytest -m slow``;
- ``<!-- readme-test: study PATH -->``: a study TOML, read and validated (every cell) as
  if saved at PATH; the page that holds it names the dimensions of its dataset.

Every other Python block must at least compile. A fence may be indented (a block in a
list item); its code is dedented.
"""

from __future__ import annotations

import importlib
import os
import re
import subprocess
import sys
import textwrap
import tomllib
from pathlib import Path

import pytest

ROOT = Path(__file__).parents[1]
README = ROOT / "README.md"
PAGES = [README, *sorted((ROOT / "docs").glob("*.md"))]
MARKER = "<!-- readme-test:"
BLOCK = re.compile(r"^(?:[ \t]*<!-- readme-test: (?P<mark>[^>]*?) -->\n)?"
                   r"(?P<indent>[ \t]*)```(?P<lang>[\w-]*)\n(?P<code>.*?)^(?P=indent)```",
                   re.DOTALL | re.MULTILINE)


def name(page: Path) -> str:
    return page.relative_to(ROOT).as_posix()


def page_blocks(page: Path) -> list[tuple[str, str, str, int]]:
    """(mark, language, code, line of the fence) of every fenced block of a page."""
    text = page.read_text(encoding="utf-8")
    return [(m["mark"] or "", m["lang"], textwrap.dedent(m["code"]),
             text.count("\n", 0, m.start("lang")) + 1)
            for m in BLOCK.finditer(text)]


BLOCKS = {page: page_blocks(page) for page in PAGES}


def marked(kind: str, pages: list[Path] = PAGES) -> list:
    """The blocks marked ``kind`` ("run", "run slow" or "study", which takes a path)."""
    return [pytest.param(code, mark, page, id=f"{name(page)}:{line}")
            for page in pages
            for mark, _, code, line in BLOCKS[page]
            if mark == kind or (kind == "study" and mark.startswith("study "))]


def run_block(code: str, tmp_path: Path) -> None:
    (tmp_path / "workflows").symlink_to(ROOT / "workflows", target_is_directory=True)
    script = tmp_path / "example.py"
    script.write_text(code, encoding="utf-8")
    env = dict(os.environ, MPLBACKEND="Agg")
    done = subprocess.run([sys.executable, str(script)], cwd=tmp_path, env=env,
                          capture_output=True, text=True, timeout=600, check=False)
    assert done.returncode == 0, f"example failed:\n{code}\n{done.stderr[-3000:]}"


def study_class():
    """pypack's Study (the study package may keep it in a submodule)."""
    for module in ("pypack.study", "pypack.study.plan"):
        try:
            found = getattr(importlib.import_module(module), "Study", None)
        except ImportError:
            continue
        if found is not None:
            return found
    raise ImportError("pypack's Study class was not found in pypack.study")


@pytest.mark.parametrize("page", PAGES, ids=name)
def test_every_marker_belongs_to_a_block(page):
    text = page.read_text(encoding="utf-8")
    marks = [mark for mark, _, _, _ in BLOCKS[page] if mark]
    assert len(marks) == text.count(MARKER), "a readme-test marker is not right above a fence"
    for mark in marks:
        assert mark in ("run", "run slow") or (mark.split()[0] == "study"
                                               and len(mark.split()) == 2), mark


def test_the_readme_and_the_docs_have_marked_examples():
    assert marked("run", [README]), "no runnable example in the README"
    assert marked("study"), "no marked study example in the README or docs/"


@pytest.mark.parametrize(("code", "line"),
                         [pytest.param(code, f"{name(page)}:{line}",
                                       id=f"{name(page)}:{line}")
                          for page in PAGES
                          for _, lang, code, line in BLOCKS[page] if lang == "python"])
def test_python_blocks_compile(code, line):
    compile(code, line, "exec")


@pytest.mark.parametrize(("code", "mark", "page"), marked("run"))
def test_runnable_examples(code, mark, page, tmp_path):
    run_block(code, tmp_path)


@pytest.mark.slow
@pytest.mark.parametrize(("code", "mark", "page"), marked("run slow"))
def test_slow_runnable_examples(code, mark, page, tmp_path):
    run_block(code, tmp_path)


@pytest.mark.parametrize(("code", "mark", "page"), marked("study"))
def test_study_examples_are_valid(code, mark, page):
    where = ROOT / mark.split(maxsplit=1)[1]
    study = study_class().from_dict(tomllib.loads(code), where.parent, code)
    names = [s.name for s in study.sweeps] + ["pack"]
    # The page names the dimensions of the example's dataset.
    assert f"({', '.join(names)})" in page.read_text(encoding="utf-8")
