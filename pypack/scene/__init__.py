"""The scene: what defines a pack, in SI units, validated on construction.

:mod:`~pypack.scene.fields` (field specs and their checks, the size laws' keys),
:mod:`~pypack.scene.sections` (the TOML sections), :mod:`~pypack.scene.container`
(:class:`Scene`, reading and writing TOML), :mod:`~pypack.scene.sizes` (the radius laws),
:mod:`~pypack.scene.physics` (the step and the load checks a scene implies),
:mod:`~pypack.scene.fast` (the fast settings), :mod:`~pypack.scene.paper` (the paper's
scenes and reference data), :mod:`~pypack.scene.reference` (the key reference
docs/scene.md).
"""

from typing import TYPE_CHECKING

from .._lazy import lazy_names

if TYPE_CHECKING:
    from .container import Scene

#: Imported when first used: ``pypack.scene.fields`` or ``.paper`` alone stay light.
_LAZY = {"Scene": ".container"}

__all__ = ["Scene"]
__getattr__, __dir__ = lazy_names(__name__, _LAZY, globals())
