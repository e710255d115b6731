"""The reference of every scene key, generated from the field specifications of
:mod:`pypack.scene` so that it cannot drift from the validation.

``python -m pypack.scene.reference docs/scene.md`` writes it (``--check`` compares
instead of writing; without a path it prints the reference).
"""

from __future__ import annotations

import argparse
import dataclasses
import inspect
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from .container import _SECTIONS, Scene
from .fields import COMMON_PARTICLE_KEYS, DEFAULT_LAW, LAW_KEYS
from .fields import Section as _Section
from .fields import range_text as _range_text
from .sections import Particles

COMMAND = "python -m pypack.scene.reference docs/scene.md"

INTRO = f"""\
# Scene keys

<!-- Generated from pypack/scene/sections.py by `{COMMAND}`; do not edit by hand. -->

A scene is a TOML file in SI units with the tables below (`pypack.Scene.from_toml`).
Every key is optional except `domain.dimension`, `domain.length` and `domain.height`
(and `domain.width` in 3D); the defaults are the paper's common data of its section 5
(see [model.md](model.md) §5). An unknown table or key, a `[particles]` key of another
radius law than the scene's, a value of the wrong type or one outside its allowed range
raises `pypack.ParameterError` naming the dotted key and the allowed range or keys. The
dotted keys of the first column are also what `Scene.replace(**{{"dynamics.rotations":
False}})` and the sweeps of a study take; a change of `particles.distribution` there
drops the base's keys of the old law that the new law does not take
(`pypack.scene.fields.apply_changes`). In the ranges, `[` and `]` include the bound, `(` and
`)` exclude it."""


def _number(value: float | int) -> str:
    text = f"{value:g}"
    return text.replace("e+0", "e").replace("e-0", "e-").replace("e+", "e")


def _literal(value: Any) -> str:
    """A value as it is written in TOML."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return f'"{value}"'
    if isinstance(value, list | tuple):
        return "[" + ", ".join(_literal(v) for v in value) + "]"
    return _number(value)


def _cell(text: str) -> str:
    return text.replace("|", "\\|").replace("\n", " ")


def _default(f: dataclasses.Field[Any]) -> str:
    meta = f.metadata
    if meta.get("default_doc"):
        return str(meta["default_doc"])
    if f.default is dataclasses.MISSING or f.default is None:
        return "—"
    return f"`{_literal(f.default)}`"


def _allowed(meta: Any) -> str:
    if meta.get("range_doc"):
        return str(meta["range_doc"])
    kinds = meta["kind"] if isinstance(meta["kind"], tuple) else (meta["kind"],)
    if meta["choices"] is not None:
        return ", ".join(f"`{_literal(c)}`" for c in meta["choices"])
    if kinds == (bool,):
        return "`true`, `false`"
    text = _range_text({**meta, "units": ""})
    if int in kinds and float not in kinds:
        text += ", an integer"
    return text


def _subsections(cls: type[_Section]) -> list[type[_Section]]:
    out = []
    for f in dataclasses.fields(cls):
        factory = f.default_factory
        if isinstance(factory, type) and issubclass(factory, _Section):
            out.append(factory)
    return out


def _table(cls: type[_Section]) -> list[str]:
    doc = inspect.cleandoc(cls.__doc__ or "").replace("docs/model.md", "[model.md](model.md)")
    lines = [f"## [{cls._name}]", ""]
    if doc:
        lines += [doc, ""]
    lines += ["| key | unit | default | allowed | meaning |", "|---|---|---|---|---|"]
    for f in dataclasses.fields(cls):
        meta = f.metadata
        key = f"`{cls._name}.{f.name}`"
        unit = meta.get("units") or "—"
        allowed = _allowed(meta) if "kind" in meta else meta.get("range_doc", "")
        cells = [key, unit, _default(f), allowed, meta.get("doc", "")]
        lines.append("| " + " | ".join(_cell(c) for c in cells) + " |")
    if cls._rules:
        lines += ["", "Checks across keys:", ""]
        lines += [f"- {rule}" for rule in cls._rules]
    if cls is Particles:
        lines += ["", *_law_table()]
    return lines + [""]


def _law_table() -> list[str]:
    """Which ``[particles]`` keys each radius law takes (:data:`pypack.scene.fields.LAW_KEYS`)."""
    common = ", ".join(f"`particles.{k}`" for k in COMMON_PARTICLE_KEYS)
    lines = [f"Keys of each law (every law also takes {common}):", "",
             "| `particles.distribution` | its keys |", "|---|---|"]
    for law, keys in LAW_KEYS.items():
        default = " (default)" if law == DEFAULT_LAW else ""
        lines.append(f"| `{_literal(law)}`{default} | "
                     + ", ".join(f"`particles.{k}`" for k in keys) + " |")
    return lines


def scene_reference() -> str:
    """The key reference as markdown: one table per scene section (key, unit, default,
    allowed range or choices, meaning), then the checks across sections."""
    lines = [INTRO, ""]
    for cls in _SECTIONS.values():
        lines += _table(cls)
        for sub in _subsections(cls):
            lines += _table(sub)
    lines += ["## Checks across sections", "",
              "r_max and r_min are the largest and smallest radius of the law: "
              "`particles.radius` (congruent), `particles.max` and `particles.min` "
              "(gaussian, lognormal, uniform), the extremes of `particles.radii` (discrete) "
              "or half the extreme apertures of the classes with mass of "
              "`particles.diameters` (table).", ""]
    lines += [f"- {rule}" for rule in Scene._rules]
    return "\n".join(lines) + "\n"


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m pypack.scene.reference",
        description="Write the scene key reference (markdown) generated from pypack/scene/sections.py.")
    parser.add_argument("path", nargs="?", help="output file, e.g. docs/scene.md "
                                                "(default: print it)")
    parser.add_argument("--check", action="store_true",
                        help="do not write: exit 1 when the file differs from the reference")
    args = parser.parse_args(argv)
    text = scene_reference()
    if args.path is None:
        sys.stdout.write(text)
        return 0
    path = Path(args.path)
    if args.check:
        if not path.is_file() or path.read_text(encoding="utf-8") != text:
            print(f"{path} is out of date; regenerate it with: {COMMAND}", file=sys.stderr)
            return 1
        return 0
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text, encoding="utf-8")
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
