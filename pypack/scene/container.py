"""The scene container :class:`Scene`: its sections, the checks across them, TOML
reading and writing.

A scene holds everything that defines a pack, in SI units. Every key is optional except
``domain.dimension``, ``domain.length`` and ``domain.height``; the defaults are the
paper's common data of its section 5 (docs/model.md §5). Unknown keys, keys of another
radius law than the scene's (:data:`LAW_KEYS`), wrong types and out-of-range values raise
:class:`~pypack.errors.ParameterError` naming the dotted key and the allowed range or keys.

The sections are in :mod:`pypack.scene.sections`; each field carries its range,
choices, type, units and a one-line ``doc`` as metadata, which
:mod:`pypack.scene.reference` turns into the key reference docs/scene.md.
"""

from __future__ import annotations

import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, ClassVar

import tomli_w

from ..errors import ParameterError
from ..formats import load_toml as load_toml  # re-exported: the TOML loader of pypack
from ..formats import read_toml as read_toml
from . import fields as _fields
from .fields import Section, apply_changes
from .fields import set_dotted as set_dotted  # re-exported
from .sections import (
    PERIODIC_MIN_RADII,
    Domain,
    Dynamics,
    Forces,
    Layers,
    Material,
    NearField,
    Particles,
)

_SECTIONS: dict[str, type[Section]] = {
    "domain": Domain, "particles": Particles, "material": Material,
    "forces": Forces, "layers": Layers, "dynamics": Dynamics,
}

#: The sections, re-exported where the scene is.
__all__ = ["Domain", "Dynamics", "Forces", "Layers", "Material", "NearField", "Particles",
           "Scene", "load_toml", "read_toml", "set_dotted"]


@dataclass(frozen=True)
class Scene:
    """A complete, validated scene. Build it with :meth:`from_toml` or :meth:`from_dict`."""

    #: Checks across sections, in words (for the key reference); r_max and r_min are
    #: ``particles.radius`` (congruent) or ``particles.max`` and ``particles.min``.
    _rules: ClassVar[tuple[str, ...]] = (
        "`domain.length` (and `domain.width` in 3D), or 2 `domain.radius`, ≥ 2 r_max, one "
        "largest diameter; a periodic axis needs ≥ 6 r_max and ≥ twice the contact reach "
        "max(2 r_max, `forces.nearfield.cutoff`) + `dynamics.skin` r_max (the minimum "
        "image).",
        '`layers.keep_radius = true` only with `layers.placement = "per-try"`.',
        '`layers.placement = "per-try"` only with the `congruent` and `gaussian` laws.',
        "`domain.height` ≥ 2 r_min, one smallest diameter.",
        "`layers.thickness` ≥ 2 r_max.",
        '`material.rolling = "sds"` only with `dynamics.rotations = true`.',
    )

    domain: Domain
    particles: Particles = field(default_factory=Particles)
    material: Material = field(default_factory=Material)
    forces: Forces = field(default_factory=Forces)
    layers: Layers = field(default_factory=Layers)
    dynamics: Dynamics = field(default_factory=Dynamics)

    def __post_init__(self) -> None:
        d = self.domain.dimension
        fv = self.forces.fluid_velocity
        if len(fv) == 3 and d == 2 and fv[2] != 0.0:
            raise ParameterError("forces.fluid_velocity has 2 components in 2D")
        if len(fv) == 2 and d == 3:
            raise ParameterError(f"forces.fluid_velocity has 3 components (x, y, z) in 3D, "
                                 f"got {list(fv)}")
        r_max = self.particles.r_max
        across = self.domain.narrowest
        if across < 2.0 * r_max:
            raise ParameterError(
                f"the domain ({across:g} m across) is narrower than one particle (diameter "
                f"{2 * r_max:g} m); domain.length/width (or 2 domain.radius) must be "
                ">= 2 r_max")
        if self.domain.periodic:
            # The contact cells, max(2 r_max, cut-off) + skin wide, must fit twice into a
            # period, so that the minimum image is the only image within reach.
            reach = (max(2.0 * r_max, self.forces.nearfield.cutoff)
                     + self.dynamics.skin * r_max)
            need = max(PERIODIC_MIN_RADII * r_max, 2.0 * reach)
            if across < need:
                raise ParameterError(
                    f"a periodic domain.length/width of {across:g} m is below {need:g} m, "
                    f"twice the contact reach max(2 r_max, forces.nearfield.cutoff) + "
                    f"dynamics.skin r_max = {reach:g} m (and at least "
                    f"{PERIODIC_MIN_RADII:g} r_max): a particle would reach more than one "
                    "image of another; widen the domain or lower the skin or cut-off")
        if self.layers.keep_radius and self.layers.placement != "per-try":
            raise ParameterError(
                'layers.keep_radius = true applies to layers.placement = "per-try" only; '
                'the default placement = "law" already places the law\'s radii')
        if (self.layers.placement == "per-try"
                and self.particles.distribution not in ("congruent", "gaussian")):
            raise ParameterError(
                'layers.placement = "per-try" draws radii in the compiled core, which knows '
                f"the congruent and gaussian laws only, not {self.particles.distribution!r}; "
                'use layers.placement = "law"')
        if self.domain.height < 2.0 * self.particles.r_min:
            raise ParameterError(
                f"domain.height = {self.domain.height:g} m is below one particle "
                f"(diameter {2 * self.particles.r_min:g} m)")
        if self.material.rolling == "sds" and not self.dynamics.rotations:
            raise ParameterError(
                'material.rolling = "sds" needs dynamics.rotations = true: a rolling '
                "resistance acts through the spins")
        if self.layers.thickness < 2.0 * r_max:
            raise ParameterError(
                f"layers.thickness = {self.layers.thickness:g} m is smaller than the largest "
                f"diameter {2 * r_max:g} m; it must be >= 2 r_max")

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> Scene:
        """Build a scene from nested dicts shaped like the TOML file (also with every
        ``[particles]`` key, as ``to_toml`` once wrote it: ``read_legacy_particles``)."""
        data = _fields.read_legacy_particles(dict(data))     # a copy: the caller's stays
        unknown = sorted(set(data) - set(_SECTIONS))
        if unknown:
            raise ParameterError(
                f"unknown section [{unknown[0]}]; allowed: " + ", ".join(_SECTIONS))
        if "domain" not in data:
            raise ParameterError("section [domain] is required (dimension, length, height)")
        parts = {}
        for name, section in _SECTIONS.items():
            raw = data.get(name, {})
            if not isinstance(raw, dict):
                raise ParameterError(f"[{name}] must be a table, got {raw!r}")
            parts[name] = section.from_dict(dict(raw))
        return cls(**parts)

    @classmethod
    def from_toml(cls, path: str | Path) -> Scene:
        """Load a scene TOML file (SI units; every key in docs/scene.md).

        UTF-8 with or without a byte order mark. A ParameterError names the file, and
        the line and column of a syntax error or duplicate key (:func:`load_toml`), or
        the dotted key of a wrong value.
        """
        data = load_toml(path, "a scene TOML file")
        try:
            return cls.from_dict(data)
        except ParameterError as exc:
            raise ParameterError(f"{path}: {exc}") from None

    @classmethod
    def from_toml_text(cls, text: str) -> Scene:
        """A scene from TOML text, as :meth:`to_toml` writes it and pack files store it
        (also with every ``[particles]`` key, as it once did: ``read_legacy_particles``)."""
        return cls.from_dict(tomllib.loads(text))

    def to_dict(self) -> dict[str, Any]:
        """Nested dicts shaped like the TOML file (``[particles]``: its law's keys only)."""
        return {name: getattr(self, name).to_dict() for name in _SECTIONS}

    def to_toml(self) -> str:
        """The scene as TOML text; ``Scene.from_toml_text(s.to_toml()) == s``."""
        return tomli_w.dumps(self.to_dict())

    def fast(self) -> Scene:
        """The "fast" settings (:func:`pypack.scene.fast.fast_scene`): the cheapest measured
        settings whose packs stay within their own scatter of the paper's settings."""
        from .fast import fast_scene

        return fast_scene(self)

    def replace(self, **changes: Any) -> Scene:
        """A modified copy; keys are dotted, e.g. ``replace(**{"dynamics.rotations": False})``;
        a change of law drops the old law's keys (:func:`apply_changes`)."""
        data = self.to_dict()
        apply_changes(data, changes)
        return Scene.from_dict(data)

