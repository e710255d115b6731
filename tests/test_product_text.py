"""The user documents speak of the product.

The README, the pages in docs/, and the workflows' READMEs and result pages are read by
users: they name no work item ("issue 12"), no working session, no helper, and no
absolute path of the machine they were written on. (Code may say "helper function";
these rules hold for the user documents only.) Their relative links lead to files that
exist and to headings that exist, and the README stays a short door to the docs.
"""

from __future__ import annotations

import re
from pathlib import Path
from urllib.parse import unquote

import pytest

ROOT = Path(__file__).parents[1]
README = ROOT / "README.md"
DOCS = sorted((ROOT / "docs").glob("*.md"))
WORKFLOW_PAGES = sorted({*ROOT.glob("workflows/**/README.md"),
                         *ROOT.glob("workflows/**/results/**/*.md")})
DOCUMENTS = [README, *DOCS, *WORKFLOW_PAGES]

#: Workflow pages that broke these rules when the rules were written; each is expected
#: to fail until it is cleaned (a cleaned page passes as XPASS).
BEING_CLEANED: set[str] = set()

#: Pages linked from the README that are still being written: a link to one is checked
#: once it exists.
PENDING = {"docs/architecture.md"}

#: What a user document must not say, with the reason shown when it does.
RULES = {
    "a work item number": re.compile(r"\bissues?\s*#?\s*\d+", re.IGNORECASE),
    "a working session": re.compile(r"\bsessions?\b", re.IGNORECASE),
    "a helper": re.compile(r"\bhelpers?\b", re.IGNORECASE),
    "an absolute machine path": re.compile(r"(?<![\w.~-])/(?:work|tmp|root|home)/"),
}

README_MAX_LINES = 320
LINK = re.compile(r"!?\[[^\]]*\]\(([^)\s]+)\)")
HEADING = re.compile(r"^#{1,6}[ \t]+(.+?)[ \t]*#*[ \t]*$", re.MULTILINE)
FENCE = re.compile(r"^[ \t]*```.*?^[ \t]*```", re.DOTALL | re.MULTILINE)


def name(path: Path) -> str:
    return path.relative_to(ROOT).as_posix()


def document(path: Path):
    marks = ()
    if name(path) in BEING_CLEANED:
        marks = pytest.mark.xfail(strict=False, reason="workflow pages being cleaned")
    return pytest.param(path, id=name(path), marks=marks)


def offences(text: str) -> list[str]:
    """Each line that breaks a rule: "line N (rule): the line"."""
    found = []
    for number, line in enumerate(text.splitlines(), 1):
        for rule, pattern in RULES.items():
            if pattern.search(line):
                found.append(f"line {number} ({rule}): {line.strip()}")
    return found


def slug(heading: str) -> str:
    """The anchor GitHub gives a heading: lower case, punctuation dropped, spaces to
    hyphens."""
    text = re.sub(r"\[([^\]]*)\]\([^)]*\)", r"\1", heading.strip().lower())
    kept = "".join(c for c in text if c.isalnum() or c in " -_")
    return kept.replace(" ", "-")


def anchors(path: Path) -> set[str]:
    text = FENCE.sub("", path.read_text(encoding="utf-8"))
    seen: dict[str, int] = {}
    out = set()
    for heading in HEADING.findall(text):
        base = slug(heading)
        n = seen.get(base, 0)
        seen[base] = n + 1
        out.add(base if n == 0 else f"{base}-{n}")
    return out


def test_the_rules_catch_what_they_should():
    bad = ("Results of issue 12", "(issues #3)", "in this session", "the helper's run",
           "saved in /work/main/out", "see /tmp/x.nc", "/root/.cache", "/home/me/pypack")
    good = ("an issue with the step", "helpful", "~/.cache/pypack", "workflows/tmp/x",
            "out/paper.nc", "https://distributed.dask.org/en/")
    assert all(offences(line) for line in bad)
    assert not any(offences(line) for line in good)
    assert slug("The paper's Tables 1–4") == "the-papers-tables-14"
    assert slug("Only what moves: active zone, early stage end, `Scene.fast()`") == \
        "only-what-moves-active-zone-early-stage-end-scenefast"


def test_the_documents_are_found():
    names = {name(p) for p in DOCUMENTS}
    assert {"README.md", "docs/validation.md", "docs/performance.md"} <= names
    assert any(n.startswith("workflows/") and n.endswith("/README.md") for n in names)
    assert any("/results/" in n for n in names)


@pytest.mark.parametrize("path", [document(p) for p in DOCUMENTS])
def test_document_speaks_of_the_product(path):
    found = offences(path.read_text(encoding="utf-8"))
    assert not found, f"{name(path)}:\n" + "\n".join(found)


@pytest.mark.parametrize("path", [README, *DOCS], ids=name)
def test_links_lead_somewhere(path):
    text = FENCE.sub("", path.read_text(encoding="utf-8"))
    broken = []
    for target in LINK.findall(text):
        if re.match(r"[a-z][a-z0-9+.-]*:", target):          # http:, https:, mailto:
            continue
        file, _, anchor = unquote(target).partition("#")
        where = (path.parent / file).resolve() if file else path
        if file and name(where) in PENDING and not where.exists():
            continue
        if not where.exists():
            broken.append(f"{target}: no file {file}")
        elif anchor and where.suffix == ".md" and anchor not in anchors(where):
            broken.append(f"{target}: no heading #{anchor} in {name(where)}")
    assert not broken, f"{name(path)}:\n" + "\n".join(broken)


def test_the_readme_is_a_short_door():
    lines = README.read_text(encoding="utf-8").count("\n")
    assert lines <= README_MAX_LINES, (
        f"README.md has {lines} lines; details belong in docs/ (at most {README_MAX_LINES})")
