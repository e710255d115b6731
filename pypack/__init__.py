"""pypack: dense random packs of spheres and discs for DEM (Campello & Cassares 2016)."""

from ._version import __version__
from .core import State, neighbour_pairs, simulate
from .errors import ParameterError, PypackError, RSASaturationError, UnstableStepError
from .generate import Pack, generate
from .scene import Scene

__all__ = [
    "Pack", "ParameterError", "PypackError", "RSASaturationError", "Scene", "State",
    "UnstableStepError", "__version__", "generate", "neighbour_pairs", "simulate",
]
