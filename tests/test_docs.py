"""docs/: the scene key reference is the one generated from pypack/scene/sections.py, and the
model description has the sections that the code cites."""

from __future__ import annotations

import dataclasses
import re
from pathlib import Path

import pytest

from pypack.scene.container import _SECTIONS
from pypack.scene.reference import COMMAND, _subsections, main, scene_reference

ROOT = Path(__file__).parents[1]
DOCS = ROOT / "docs"

#: The sections of docs/model.md, which code, docs and the README cite as "§N".
MODEL_SECTIONS = (
    "§1 Layers (Algorithm 1) and the stop rules",
    "§2 Forces",
    "§3 Time integration and the time step",
    "§4 Packing density",
    "§5 Reference data",
    "§6 Corrections to the paper",
    "§7 Engines: the compiled core and LAMMPS",
)


def all_sections():
    for cls in _SECTIONS.values():
        yield cls
        yield from _subsections(cls)


def test_scene_reference_is_current():
    text = (DOCS / "scene.md").read_text(encoding="utf-8")
    assert text == scene_reference(), f"docs/scene.md is out of date; run: {COMMAND}"


def test_every_field_of_every_section_appears():
    text = (DOCS / "scene.md").read_text(encoding="utf-8")
    chapters = re.split(r"^## ", text, flags=re.MULTILINE)
    by_heading = {c.split("\n", 1)[0]: c for c in chapters[1:]}
    names = [cls._name for cls in all_sections()]
    assert "forces.nearfield" in names
    for cls in all_sections():
        chapter = by_heading[f"[{cls._name}]"]
        for f in dataclasses.fields(cls):
            assert f"| `{cls._name}.{f.name}` |" in chapter, f"{cls._name}.{f.name}"


def test_every_field_has_a_meaning():
    for cls in all_sections():
        for f in dataclasses.fields(cls):
            assert f.metadata.get("doc"), \
                f"{cls._name}.{f.name} has no doc= in pypack/scene/sections.py"


def test_main_writes_and_checks(tmp_path, capsys):
    out = tmp_path / "scene.md"
    assert main([str(out)]) == 0
    assert out.read_text(encoding="utf-8") == scene_reference()
    assert main(["--check", str(out)]) == 0
    out.write_text("stale\n", encoding="utf-8")
    assert main(["--check", str(out)]) == 1
    assert "out of date" in capsys.readouterr().err


def test_model_has_the_cited_sections():
    text = (DOCS / "model.md").read_text(encoding="utf-8")
    headings = re.findall(r"^## (.+)$", text, flags=re.MULTILINE)
    assert tuple(headings) == MODEL_SECTIONS


@pytest.mark.parametrize("folder", ["pypack", "fortran", "docs", "tests", "workflows"])
def test_citations_of_model_sections_exist(folder):
    numbers = {h.split()[0] for h in MODEL_SECTIONS}
    for path in sorted((ROOT / folder).rglob("*")):
        if path.suffix not in {".py", ".f90", ".inc", ".in", ".md", ".toml"}:
            continue
        text = path.read_text(encoding="utf-8", errors="replace")
        for cited in re.findall(r"model\.md\)? (§\d+)", text):
            assert cited in numbers, f"{path.relative_to(ROOT)} cites docs/model.md {cited}"


def test_user_documents_name_no_internal_document():
    word = "".join(("S", "P", "E", "C"))        # the internal team document's name
    for path in [ROOT / "README.md", *sorted(DOCS.glob("*.md"))]:
        assert word not in path.read_text(encoding="utf-8"), path.name
