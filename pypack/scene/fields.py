"""The validation machinery of scene sections: a field's allowed range, choices, type,
units and one-line ``doc`` as dataclass metadata, and the base class that checks every
field of a section against it (used by :mod:`pypack.scene`; read by
:mod:`pypack.scene.reference`); the keys of each radius law of ``[particles]``, and
:func:`apply_changes`, which sets dotted keys in a scene table across a change of law."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import field
from typing import Any, ClassVar

from ..errors import ParameterError

INF = math.inf


def spec(default: Any, lo: float = -INF, hi: float = INF, *, lo_open: bool = False,
          hi_open: bool = False, choices: tuple[Any, ...] | None = None, units: str = "",
          kind: type | tuple[type, ...] = float, doc: str = "", default_doc: str = "",
          range_doc: str = "", quiet_default: bool = False) -> Any:
    """A dataclass field with its allowed range, choices, type and units as metadata.

    ``doc`` (what the key means), ``default_doc`` (the default in words, where the value
    alone says too little, e.g. "required") and ``range_doc`` (the allowed values in words,
    where a cross-field check narrows them) are read only by the key reference.
    ``quiet_default``: the key is left out of :meth:`Section.to_dict` (and so of a scene's
    TOML) while it holds its default, so that a scene that does not use a later key reads
    as it did before the key existed (a study's parts made then stay current).
    """
    meta = {"lo": lo, "hi": hi, "lo_open": lo_open, "hi_open": hi_open,
            "choices": choices, "units": units, "kind": kind, "doc": doc,
            "default_doc": default_doc, "range_doc": range_doc,
            "quiet_default": quiet_default}
    return field(default=default, metadata=meta)


def _bound(value: float) -> str:
    """A range bound as written: an integer exactly, a float in short form."""
    return str(value) if isinstance(value, int) else f"{value:g}"


def range_text(meta: dict[str, Any]) -> str:
    if meta["choices"] is not None:
        return "one of " + ", ".join(repr(c) for c in meta["choices"])
    lo, hi = meta["lo"], meta["hi"]
    left = "(" if meta["lo_open"] or lo == -INF else "["
    right = ")" if meta["hi_open"] or hi == INF else "]"
    text = f"{left}{_bound(lo)}, {_bound(hi)}{right}"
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
    def check_keys(cls, data: dict[str, Any]) -> None:
        """Raise ParameterError for a key of ``data`` that is not a field of the section."""
        names = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(data) - names)
        if unknown:
            raise ParameterError(
                f"unknown key {cls._name}.{unknown[0]}; allowed keys in [{cls._name}]: "
                + ", ".join(sorted(names)))

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> Any:
        """The section from a table shaped like the TOML file (:meth:`check_keys` first)."""
        cls.check_keys(data)
        return cls(**data)

    def to_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {}
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            if f.metadata.get("quiet_default") and value == f.default:
                continue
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


# --------------------------------------------------------------------------------------
# The keys of the radius laws of [particles]
# --------------------------------------------------------------------------------------

#: The keys of each radius law of ``[particles]``, besides :data:`COMMON_PARTICLE_KEYS`
#: (docs/model.md §1). A key of another law is an error, not ignored.
LAW_KEYS: dict[str, tuple[str, ...]] = {
    "congruent": ("radius",),
    "gaussian": ("mean", "std", "min", "max"),
    "lognormal": ("median", "sigma", "min", "max"),
    "uniform": ("min", "max"),
    "discrete": ("radii", "fractions", "basis"),
    "table": ("diameters", "passing"),
}
#: The keys of ``[particles]`` that every law takes.
COMMON_PARTICLE_KEYS = ("distribution", "density")
#: The law of a ``[particles]`` table without ``distribution``.
DEFAULT_LAW = "congruent"
#: The scalar keys of every law, all of which ``Scene.to_toml`` wrote before it wrote the
#: keys of the scene's law only (:func:`read_legacy_particles`).
LEGACY_PARTICLE_KEYS = ("radius", "mean", "std", "median", "sigma", "min", "max", "basis")


def foreign_key_message(key: str, law: str, *, default: bool = False) -> str:
    """The error for ``particles.<key>`` in a scene whose law ``law`` does not take it
    (``default``: the law is the default, not given)."""
    owners = [name for name, keys in LAW_KEYS.items() if key in keys]
    if not owners:
        return f"unknown key particles.{key}"
    laws = (f"the {owners[0]} law" if len(owners) == 1
            else f"the {', '.join(owners[:-1])} and {owners[-1]} laws")
    given = " (the default)" if default else ""
    return (f"particles.{key} is a key of {laws}; this scene's particles.distribution = "
            f"\"{law}\"{given} uses {', '.join(LAW_KEYS[law])}")


def check_law_keys(table: dict[str, Any]) -> None:
    """Raise ParameterError for a key of a ``[particles]`` table that its law does not
    take, whatever its value (an unknown law is left to the field check)."""
    law = table.get("distribution", DEFAULT_LAW)
    if not (isinstance(law, str) and law in LAW_KEYS):
        return
    for key in table:
        if key not in COMMON_PARTICLE_KEYS and key not in LAW_KEYS[law]:
            raise ParameterError(foreign_key_message(key, law,
                                                     default="distribution" not in table))


def check_law_fields(particles: Any) -> None:
    """Raise ParameterError for a field of a ``Particles`` section that its law does not
    take and that is not at its default: a key of another law, in a section built
    directly rather than from a table (:func:`check_law_keys`)."""
    law = particles.distribution
    for f in dataclasses.fields(particles):
        if (f.name not in COMMON_PARTICLE_KEYS and f.name not in LAW_KEYS[law]
                and getattr(particles, f.name) != f.default):
            raise ParameterError(foreign_key_message(f.name, law))


def check_discrete(p: Any) -> None:
    """The checks across the keys of a ``discrete`` law (``Particles``)."""
    if p.radii is None or p.fractions is None:
        raise ParameterError('particles.distribution = "discrete" needs particles.radii '
                             "(m) and particles.fractions")
    if len(p.radii) != len(p.fractions):
        raise ParameterError(
            f"particles.radii has {len(p.radii)} entries but particles.fractions has "
            f"{len(p.fractions)}: give one fraction per radius")
    if abs(sum(p.fractions) - 1.0) > 1e-6:
        raise ParameterError(f"particles.fractions must sum to 1, got "
                             f"{sum(p.fractions):.9g}")


def check_table(p: Any) -> None:
    """The checks across the keys of a ``table`` law, a sieve curve (``Particles``)."""
    d, q = p.diameters, p.passing
    if d is None or q is None:
        raise ParameterError('particles.distribution = "table" needs particles.diameters'
                             " (m) and particles.passing")
    if len(d) < 2 or len(d) != len(q):
        raise ParameterError(
            f"particles.diameters ({len(d)} entries) and particles.passing ({len(q)}) "
            "must have the same length, at least 2")
    if any(b <= a for a, b in zip(d, d[1:], strict=False)):
        raise ParameterError(f"particles.diameters must increase strictly, got {list(d)}")
    if any(b < a for a, b in zip(q, q[1:], strict=False)):
        raise ParameterError(f"particles.passing must not decrease, got {list(q)}")
    if q[0] != 0.0 or abs(q[-1] - 1.0) > 1e-9:
        raise ParameterError(
            f"particles.passing must rise from 0 at the first aperture to 1 at the last, "
            f"got {q[0]:g} ... {q[-1]:g}")


def law_table(table: dict[str, Any], law: str) -> dict[str, Any]:
    """The entries of a ``[particles]`` table that the law ``law`` takes."""
    keep = set(COMMON_PARTICLE_KEYS) | set(LAW_KEYS[law])
    return {k: v for k, v in table.items() if k in keep}


def read_legacy_particles(data: dict[str, Any]) -> dict[str, Any]:
    """``data`` (a scene table), with a ``[particles]`` table holding every one of
    :data:`LEGACY_PARTICLE_KEYS` -- as ``Scene.to_toml`` wrote it before it wrote the
    keys of the scene's law only, e.g. in older pack files -- cut to its law's keys."""
    particles = data.get("particles")
    if isinstance(particles, dict) and set(LEGACY_PARTICLE_KEYS) <= set(particles):
        law = particles.get("distribution", DEFAULT_LAW)
        if isinstance(law, str) and law in LAW_KEYS:
            data["particles"] = law_table(particles, law)
    return data


def apply_changes(data: dict[str, Any], changes: dict[str, Any]) -> None:
    """Set dotted-key ``changes`` in a scene's nested table ``data``, in place.

    Each change is set as by :func:`set_dotted`. When the changes switch
    ``particles.distribution`` to another law, the keys of ``data``'s old law that the
    new law does not take are dropped first: they belonged to the law that is replaced
    (a congruent base's ``radius`` when the changes ask for ``gaussian`` with ``mean``,
    ``std``, ``min`` and ``max``; a uniform base keeps ``min`` and ``max`` for
    ``gaussian``). Keys of another law given in ``changes`` itself are kept, so that
    ``Scene.from_dict`` refuses them (:func:`check_law_keys`).

    Parameters
    ----------
    data : dict
        Nested dicts shaped like a scene TOML file (``Scene.to_dict()``, or a base scene
        file as read by :func:`tomllib.load`).
    changes : dict
        Dotted keys, e.g. ``{"particles.distribution": "lognormal", "particles.median":
        0.01}``, and their values.
    """
    new = changes.get("particles.distribution")
    particles = data.get("particles")
    if isinstance(particles, dict) and isinstance(new, str) and new in LAW_KEYS:
        old = particles.get("distribution", DEFAULT_LAW)
        if isinstance(old, str) and old in LAW_KEYS and old != new:
            for key in LAW_KEYS[old]:
                if key not in LAW_KEYS[new]:
                    particles.pop(key, None)
    for key, value in changes.items():
        set_dotted(data, key, value)
