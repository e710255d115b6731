"""pypack: dense random packs of spheres and discs for DEM (Campello & Cassares 2016)."""

from .core import State, neighbour_pairs, simulate
from .errors import ParameterError, PypackError, RSASaturationError, UnstableStepError
from .scene import Scene

__version__ = "0.1.0"

__all__ = [
    "ParameterError", "PypackError", "RSASaturationError", "Scene", "State",
    "UnstableStepError", "__version__", "neighbour_pairs", "simulate",
]
