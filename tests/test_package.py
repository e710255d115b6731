"""The package as a whole: no import cycles, modules of a readable size, the version
written once, ``pypack --version`` and ``python -m pypack``, no reference to documents
users do not have."""

from __future__ import annotations

import ast
import importlib.util
import re
import subprocess
import sys
from importlib.metadata import version
from pathlib import Path

import pytest

import pypack

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "pypack"


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _imports(tree: ast.AST) -> list[ast.Import | ast.ImportFrom]:
    """Every import statement: at the top, in functions, and under ``if TYPE_CHECKING:``
    (a type-level dependency is a dependency)."""
    return [n for n in ast.walk(tree) if isinstance(n, ast.Import | ast.ImportFrom)]


def _compiled(name: str) -> bool:
    """Is ``name`` a compiled extension module (e.g. pypack._core), a leaf of the graph?"""
    try:
        spec = importlib.util.find_spec(name)
    except (ImportError, ValueError):
        return False
    return spec is not None and spec.origin is not None and not spec.origin.endswith(".py")


def import_graph() -> dict[str, set[str]]:
    """Module -> the pypack modules it imports (relative and absolute, at any level). A
    package's ``__init__`` is the module of the package's name."""
    files = {_module_name(p): p for p in PACKAGE.rglob("*.py")}
    graph: dict[str, set[str]] = {name: set() for name in files}
    for name, path in files.items():
        is_package = path.name == "__init__.py"
        here = name.split(".") if is_package else name.split(".")[:-1]
        for node in _imports(ast.parse(path.read_text(), str(path))):
            if isinstance(node, ast.Import):
                targets = [a.name for a in node.names]
            else:
                base = here[: len(here) - node.level + 1] if node.level else []
                stem = ".".join(base + ([node.module] if node.module else []))
                targets = [f"{stem}.{a.name}" if f"{stem}.{a.name}" in files else stem
                           for a in node.names if not _compiled(f"{stem}.{a.name}")]
            for target in targets:
                while target and target not in files:      # pypack.x.y -> pypack.x
                    target = target.rpartition(".")[0]
                if target and target != name:
                    graph[name].add(target)
    return graph


def find_cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """One import cycle as a list of modules, or None."""
    state: dict[str, int] = {}
    stack: list[str] = []

    def dfs(node: str) -> list[str] | None:
        state[node] = 1
        stack.append(node)
        for nxt in sorted(graph[node]):
            if state.get(nxt) == 1:
                return stack[stack.index(nxt):] + [nxt]
            if nxt not in state and (cycle := dfs(nxt)):
                return cycle
        stack.pop()
        state[node] = 2
        return None

    for node in sorted(graph):
        if node not in state and (cycle := dfs(node)):
            return cycle
    return None


def room(module: str) -> str:
    """The room a module is in: its subpackage (pypack.scene for pypack.scene.sizes), or
    the module itself for a top-level module."""
    return ".".join(module.split(".")[:2])


def room_graph() -> dict[str, set[str]]:
    """Subpackage (or top-level module) -> the others it imports. The package's own
    ``__init__`` (the lazy public names) is left out: it is the door, not a room."""
    rooms: dict[str, set[str]] = {}
    for module, targets in import_graph().items():
        if module == "pypack":
            continue
        here = room(module)
        rooms.setdefault(here, set()).update(
            room(t) for t in targets if t != "pypack" and room(t) != here)
    for targets in rooms.values():
        targets &= set(rooms)
    return rooms


#: The lab: the benchmark and the reference checks. The library never imports them; the
#: command line (the application) may.
LAB = ("pypack.bench", "pypack.testing")
APPLICATION = ("pypack.cli", "pypack.__main__")


def test_the_cycle_finder_finds_a_cycle() -> None:
    assert find_cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]
    assert find_cycle({"a": {"b"}, "b": set()}) is None


def test_the_graph_sees_imports_in_functions_and_for_types() -> None:
    graph = import_graph()
    assert "pypack.packing.generate" in graph["pypack.study.executors"]      # in a function
    assert "pypack.study.plan" in graph["pypack.study.ensemble"]              # for types


def test_no_import_cycle_between_modules() -> None:
    graph = import_graph()
    assert find_cycle(graph) is None, " -> ".join(find_cycle(graph) or [])


def test_no_import_cycle_between_subpackages() -> None:
    graph = room_graph()
    assert find_cycle(graph) is None, " -> ".join(find_cycle(graph) or [])


def test_the_library_does_not_import_the_lab() -> None:
    hits = [f"{m} imports {t}" for m, targets in import_graph().items()
            if not m.startswith(LAB + APPLICATION)
            for t in targets if t.startswith(LAB)]
    assert not hits, hits


def _architecture_rooms() -> list[tuple[list[str], set[str]]]:
    """The rooms table of docs/architecture.md: (rooms of a row, the rooms it uses)."""
    text = (ROOT / "docs" / "architecture.md").read_text(encoding="utf-8")
    table = text.split("## The rooms", 1)[1].split("\n\n| room |", 1)[1].split("\n\n")[0]
    rows = []
    for line in table.splitlines()[2:]:
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        names = re.findall(r"`([a-z_]+)(?:/|\.py)`", cells[0])
        uses = set() if cells[-1] == "—" else {u.strip() for u in cells[-1].split(",")}
        rows.append((["pypack." + n for n in names], {"pypack." + u for u in uses}))
    return rows


def test_the_architecture_page_says_what_each_room_uses() -> None:
    """docs/architecture.md's rooms table: every room is in it, its "uses" column is the
    code's (errors, _version and _lazy left out), and a room uses only rooms above it."""
    graph = room_graph()
    rows = _architecture_rooms()
    listed = [room for names, _ in rows for room in names]
    assert set(graph) - {"pypack.__main__"} == set(listed), set(graph) ^ set(listed)
    above: set[str] = set()
    for names, uses in rows:
        for room in names:
            actual = graph[room] - {"pypack.errors", "pypack._version", "pypack._lazy"}
            assert actual == uses, f"{room} uses {sorted(actual)}, the page says {sorted(uses)}"
            assert actual <= above, f"{room} uses {sorted(actual - above)}, listed below it"
        above.update(names)


def test_only_native_calls_the_compiled_core() -> None:
    """``pypack._core`` is imported by the modules of pypack.native and by no other."""
    callers = []
    for path in PACKAGE.rglob("*.py"):
        name = _module_name(path)
        for node in _imports(ast.parse(path.read_text(), str(path))):
            names = ([a.name for a in node.names] if isinstance(node, ast.Import) else
                     [f"{node.module or ''}.{a.name}" for a in node.names])
            if any(n.endswith("_core") or n.endswith("._core") for n in names) or (
                    isinstance(node, ast.ImportFrom) and (node.module or "").endswith("_core")):
                callers.append(name)
    assert callers and all(c.startswith("pypack.native.") for c in callers), callers


def test_no_module_is_named_like_a_standard_library_module() -> None:
    clashes = [name for name in import_graph()
               if name.rpartition(".")[2] in sys.stdlib_module_names]
    assert not clashes, clashes


def test_files_do_not_import_the_algorithm() -> None:
    assert not any(t.startswith("pypack.packing") for m, targets in import_graph().items()
                   if m.startswith("pypack.files") for t in targets)


@pytest.mark.parametrize("path", sorted(PACKAGE.rglob("*.py")), ids=lambda p: p.name)
def test_module_is_of_readable_size(path: Path) -> None:
    assert len(path.read_text().splitlines()) <= 600


def test_version_is_the_one_in_meson_build() -> None:
    meson = (ROOT / "meson.build").read_text()
    written = re.search(r"version:\s*'([^']+)'", meson).group(1)
    assert pypack.__version__ == version("pypack") == written
    assert "version =" not in (ROOT / "pyproject.toml").read_text().split("[project]")[1] \
        .split("\n[")[0]


@pytest.mark.parametrize("command", [["pypack"], [sys.executable, "-m", "pypack"]])
def test_version_flag(command: list[str]) -> None:
    if command == ["pypack"]:
        command = [str(Path(sys.executable).with_name("pypack"))]
    out = subprocess.run(command + ["--version"], capture_output=True, text=True, timeout=60,
                         check=True)
    assert out.stdout.strip() == f"pypack {pypack.__version__}"


def test_import_and_the_command_line_start_at_once() -> None:
    """``import pypack`` and the command's own module import no NumPy, SciPy or xarray
    (a Ctrl-C or SIGTERM during start-up then meets the command's handlers); the public
    names still resolve, ``pypack.generate`` to the function."""
    code = ("import sys, pypack, pypack.cli; heavy = [m for m in ('numpy', 'scipy', "
            "'xarray', 'netCDF4') if m in sys.modules]; print(heavy); "
            "import pypack.study; print(callable(pypack.generate), pypack.Scene.__name__)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=120, check=True)
    assert out.stdout.split("\n")[:2] == ["[]", "True Scene"], out.stdout


#: Modules whose import takes a large part of a second: none may load before a command
#: runs. The compiled core, psutil and tomli_w are small but needed only by the work.
HEAVY = ("numpy", "scipy", "xarray", "netCDF4", "matplotlib", "pandas", "dask",
         "distributed", "tqdm", "psutil", "tomli_w", "pypack._core")
#: Modules `pypack --version` or `pypack CMD --help` may import beyond a bare interpreter:
#: generous (the command line and argparse need about 100); NumPy alone brings 250.
START_MODULES = 150


@pytest.mark.parametrize("argv", [["--version"], ["--help"], ["pack", "--help"],
                                  ["study", "--help"], ["report", "--help"],
                                  ["export", "--help"], ["bench", "--help"]],
                         ids=" ".join)
def test_the_command_line_starts_without_heavy_modules(argv: list[str]) -> None:
    """Counted, not timed: the modules loaded by a bare interpreter, then by the command
    (its parser built, its help or version printed)."""
    code = ("import sys; before = set(sys.modules); from pypack import cli\n"
            "try:\n    cli.main(sys.argv[1:])\nexcept SystemExit:\n    pass\n"
            f"heavy = [m for m in {HEAVY!r} if m in sys.modules]\n"
            "print(len(set(sys.modules) - before), heavy, file=sys.stderr)")
    out = subprocess.run([sys.executable, "-c", code, *argv], capture_output=True,
                         text=True, timeout=60, check=True)
    count, heavy = out.stderr.strip().splitlines()[-1].split(" ", 1)
    assert heavy == "[]", out.stderr
    assert int(count) <= START_MODULES, out.stderr


@pytest.mark.parametrize("module", ["pypack.study.resume", "pypack.scene.fields",
                                    "pypack.formats"])
def test_a_light_module_imports_no_heavy_neighbour(module: str) -> None:
    """What the command line imports after a signal (the resume line) or for its checks
    loads no heavy module through its package's ``__init__``: an import stopped
    half-way by a second signal could leave a broken module behind."""
    code = (f"import sys, {module}; "
            f"print([m for m in {HEAVY!r} if m in sys.modules])")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=60, check=True)
    assert out.stdout.strip() == "[]", out.stdout


def test_python_dash_m_pypack_runs_the_cli() -> None:
    out = subprocess.run([sys.executable, "-m", "pypack", "--help"], capture_output=True,
                         text=True, timeout=60)
    assert out.returncode == 0 and "pack" in out.stdout and "study" in out.stdout


INTERNAL_DOCUMENT = "SP" + "EC"    # the team's own notes, which users never see


def _product_files() -> list[Path]:
    tracked = subprocess.run(["git", "ls-files"], cwd=ROOT, capture_output=True, text=True,
                             check=False).stdout.split()
    if not tracked:
        pytest.skip("not a git checkout")
    keep = (".py", ".f90", ".in", ".inc", ".toml", ".md", ".build", ".sh", ".csv")
    return [ROOT / f for f in tracked if f.endswith(keep) and (ROOT / f).is_file()]


def test_no_reference_to_internal_documents() -> None:
    word = re.compile(rf"\b{INTERNAL_DOCUMENT}\b")
    hits = [f"{p.relative_to(ROOT)}:{i}" for p in _product_files()
            for i, line in enumerate(p.read_text(errors="replace").splitlines(), 1)
            if word.search(line)]
    assert not hits, hits[:20]
