"""The validation machinery of scene sections: a field's allowed range, choices, type,
units and one-line ``doc`` as dataclass metadata, and the base class that checks every
field of a section against it (used by :mod:`pypack.scene`; read by
:mod:`pypack.scene_reference`)."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import field
from typing import Any, ClassVar

from .errors import ParameterError

INF = math.inf


def spec(default: Any, lo: float = -INF, hi: float = INF, *, lo_open: bool = False,
          hi_open: bool = False, choices: tuple[Any, ...] | None = None, units: str = "",
          kind: type | tuple[type, ...] = float, doc: str = "", default_doc: str = "",
          range_doc: str = "") -> Any:
    """A dataclass field with its allowed range, choices, type and units as metadata.

    ``doc`` (what the key means), ``default_doc`` (the default in words, where the value
    alone says too little, e.g. "required") and ``range_doc`` (the allowed values in words,
    where a cross-field check narrows them) are read only by the key reference.
    """
    meta = {"lo": lo, "hi": hi, "lo_open": lo_open, "hi_open": hi_open,
            "choices": choices, "units": units, "kind": kind, "doc": doc,
            "default_doc": default_doc, "range_doc": range_doc}
    return field(default=default, metadata=meta)


def range_text(meta: dict[str, Any]) -> str:
    if meta["choices"] is not None:
        return "one of " + ", ".join(repr(c) for c in meta["choices"])
    lo, hi = meta["lo"], meta["hi"]
    left = "(" if meta["lo_open"] or lo == -INF else "["
    right = ")" if meta["hi_open"] or hi == INF else "]"
    text = f"{left}{lo:g}, {hi:g}{right}"
    return text + (f" {meta['units']}" if meta["units"] else "")


def _check_value(key: str, value: Any, meta: dict[str, Any]) -> Any:
    """Coerce and check one value; return it or raise ParameterError."""
    kind = meta["kind"]
    kinds = kind if isinstance(kind, tuple) else (kind,)
    if value is None and type(None) in kinds:
        return None
    if list in kinds:
        return _check_list(key, value, meta)
    if isinstance(value, str) and str in kinds:
        if meta["choices"] is not None and value not in meta["choices"]:
            raise ParameterError(f"{key} = {value!r} is not allowed; use {range_text(meta)}")
        return value
    if isinstance(value, bool):
        if bool in kinds:
            return value
        raise ParameterError(f"{key} must be a number, got the boolean {value!r}")
    if bool in kinds and kinds == (bool,):
        raise ParameterError(f"{key} must be true or false, got {value!r}")
    if int in kinds and float not in kinds:
        if not isinstance(value, int):
            raise ParameterError(f"{key} must be an integer, got {value!r}")
    elif float in kinds:
        if not isinstance(value, int | float):
            allowed = range_text(meta)
            raise ParameterError(f"{key} must be a number in {allowed}, got {value!r}")
        value = float(value)
    elif str in kinds and not isinstance(value, str):
        raise ParameterError(f"{key} must be a string, got {value!r}")
    if isinstance(value, int | float) and not isinstance(value, bool):
        if meta["choices"] is not None:
            if value not in meta["choices"]:
                raise ParameterError(f"{key} = {value!r} is not allowed; use {range_text(meta)}")
            return value
        if not math.isfinite(value):
            raise ParameterError(f"{key} = {value!r} must be a finite number; allowed "
                                 f"{range_text(meta)}")
        lo, hi = meta["lo"], meta["hi"]
        bad = (value < lo or value > hi
               or (meta["lo_open"] and value == lo) or (meta["hi_open"] and value == hi))
        if bad:
            raise ParameterError(f"{key} = {value!r} is out of range; allowed {range_text(meta)}")
    return value


def _check_list(key: str, value: Any, meta: dict[str, Any]) -> tuple[float, ...]:
    """A non-empty list of finite numbers, each in the field's range, as a tuple."""
    if (not isinstance(value, list | tuple) or not value
            or not all(isinstance(v, int | float) and not isinstance(v, bool) for v in value)):
        raise ParameterError(f"{key} must be a non-empty list of numbers, got {value!r}")
    item = dict(meta, kind=float)
    return tuple(_check_value(f"{key}[{k}]", v, item) for k, v in enumerate(value))


class Section:
    """Validation shared by every section: each field checked against its metadata."""

    _name = ""
    #: Checks across keys of the section, in words (for the key reference).
    _rules: ClassVar[tuple[str, ...]] = ()

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            if "kind" not in f.metadata:
                continue
            value = _check_value(f"{self._name}.{f.name}", getattr(self, f.name), f.metadata)
            object.__setattr__(self, f.name, value)
        self._check()

    def _check(self) -> None:
        """Cross-field checks of the section (overridden where needed)."""

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> Any:
        names = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(data) - names)
        if unknown:
            raise ParameterError(
                f"unknown key {cls._name}.{unknown[0]}; allowed keys in [{cls._name}]: "
                + ", ".join(sorted(names)))
        return cls(**data)

    def to_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {}
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            if isinstance(value, Section):
                out[f.name] = value.to_dict()
            elif value is not None:
                out[f.name] = list(value) if isinstance(value, tuple) else value
        return out


def set_dotted(data: dict[str, Any], key: str, value: Any) -> None:
    """Set ``data["a"]["b"] = value`` for the dotted key ``"a.b"``, creating tables."""
    parts = key.split(".")
    node = data
    for part in parts[:-1]:
        node = node.setdefault(part, {})
        if not isinstance(node, dict):
            raise ParameterError(f"{key}: {part} is not a table")
    node[parts[-1]] = value
