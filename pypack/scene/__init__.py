"""The scene: what defines a pack, in SI units, validated on construction.

:mod:`~pypack.scene.fields` (field specs and their checks, the size laws' keys),
:mod:`~pypack.scene.sections` (the TOML sections), :mod:`~pypack.scene.container`
(:class:`Scene`, reading and writing TOML), :mod:`~pypack.scene.sizes` (the radius laws),
:mod:`~pypack.scene.physics` (the step and the load checks a scene implies),
:mod:`~pypack.scene.fast` (the fast settings), :mod:`~pypack.scene.paper` (the paper's
scenes and reference data), :mod:`~pypack.scene.reference` (the key reference
docs/scene.md).
"""

from .container import Scene

__all__ = ["Scene"]
