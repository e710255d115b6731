"""pypack: dense random packs of spheres and discs for DEM (Campello & Cassares 2016).

The public names are imported when first used (PEP 562), so that ``import pypack`` and
the ``pypack`` command start at once; ``from pypack import generate`` works as usual.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from ._lazy import lazy_names
from ._version import __version__
from .errors import (
    ConfirmationRequired,
    OutputError,
    ParameterError,
    PypackError,
    RSASaturationError,
    RunInterrupted,
    UnsettledPackWarning,
    UnstableStepError,
)

if TYPE_CHECKING:
    from . import analysis, export
    from .native.neighbours import neighbour_pairs
    from .native.settle import simulate
    from .native.state import State
    from .packing.generate import generate
    from .packing.records import Pack, PackInfo, StageState
    from .scene.container import Scene
    from .study.cells import cell_pack
    from .study.run import open_study, run_study

#: Public name -> the module that defines it (a subpackage: the name is the module).
_LAZY = {
    "analysis": ".analysis", "export": ".export",
    "neighbour_pairs": ".native.neighbours", "simulate": ".native.settle",
    "generate": ".packing.generate",
    "Pack": ".packing.records", "PackInfo": ".packing.records",
    "StageState": ".packing.records", "State": ".native.state", "Scene": ".scene.container",
    "open_study": ".study.run", "run_study": ".study.run", "cell_pack": ".study.cells",
}

__all__ = [
    "ConfirmationRequired", "OutputError", "Pack", "PackInfo", "ParameterError",
    "PypackError", "RSASaturationError", "RunInterrupted", "Scene", "StageState", "State",
    "UnsettledPackWarning", "UnstableStepError", "__version__", "analysis", "cell_pack",
    "export",
    "generate", "neighbour_pairs", "open_study", "run_study", "simulate",
]


__getattr__, __dir__ = lazy_names(__name__, _LAZY, globals(), modules=("analysis", "export"))
