"""The sweeps of a study and its cells: what each dimension changes, and the refusals
that keep a cell's labels true to the scene it ran (no key set by two sweeps, no value
twice in one sweep)."""

from __future__ import annotations

import itertools
import json
from dataclasses import dataclass
from typing import Any

from ..errors import ParameterError
from ..scene.container import Scene


@dataclass(frozen=True)
class Sweep:
    """One dimension of a study: its name, coordinate labels and per-label changes;
    ``source`` is how the study file names it (``"material.friction"`` for a list,
    ``"sweep.variant"`` for a table of named entries)."""

    name: str
    labels: tuple[Any, ...]
    changes: tuple[dict[str, Any], ...]
    source: str = ""

    @property
    def keys(self) -> set[str]:
        """Every key some entry of the sweep sets (``base`` included)."""
        return {k for change in self.changes for k in change}


def _overlap(a: str, b: str) -> bool:
    """Whether the dotted keys ``a`` and ``b`` set the same value (one may hold the other,
    as ``forces.nearfield`` holds ``forces.nearfield.cutoff``)."""
    return a == b or a.startswith(b + ".") or b.startswith(a + ".")


def _refuse_overlaps(sweeps: list[Sweep]) -> None:
    """A cell's labels must say what it ran: no key is set by two sweeps, and at most one
    sweep switches the base scene (otherwise the later sweep would silently win)."""
    for a, b in itertools.combinations(sweeps, 2):
        for ka in sorted(a.keys):
            kb = next((k for k in sorted(b.keys) if _overlap(ka, k)), None)
            if kb is None:
                continue
            what = ("both switch the base scene (key 'base')" if ka == "base" else
                    f"both set {ka!r}" if ka == kb else f"set {ka!r} and {kb!r}")
            raise ParameterError(
                f"sweeps {a.source!r} and {b.source!r} {what}: the cells' labels would not "
                "say which value ran; set each key (and base) in one sweep only, e.g. one "
                "named sweep whose entries combine both")


@dataclass(frozen=True)
class Cell:
    """One point of the sweep product."""

    index: tuple[int, ...]
    labels: tuple[Any, ...]
    scene: Scene

    @property
    def key(self) -> str:
        return "c" + "-".join(str(i) for i in self.index) if self.index else "c"


def _same(value: Any) -> Any:
    """A key under which sweep values that make the same coordinate compare equal."""
    if isinstance(value, bool):
        return ("bool", value)
    if isinstance(value, int | float):
        return ("number", float(value))
    if isinstance(value, str):
        return ("str", value)
    if isinstance(value, list | tuple):         # a vector: [1, 0] is [1.0, 0.0]
        return ("list", tuple(_same(v) for v in value))
    return ("other", json.dumps(value, sort_keys=True, default=str))


def _refuse_duplicates(key: str, values: list[Any]) -> None:
    seen: set[Any] = set()
    for value in values:
        if _same(value) in seen:
            raise ParameterError(f"sweep {key!r} has the value {value!r} more than once; "
                                 "every value of a sweep must differ")
        seen.add(_same(value))


def _flatten(prefix: str, value: Any, out: dict[str, Any]) -> None:
    if isinstance(value, dict) and prefix != "forces.nearfield":
        for k, v in value.items():
            _flatten(f"{prefix}.{k}" if prefix else k, v, out)
    else:
        out[prefix] = value
