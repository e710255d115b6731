"""pypack: dense random packs of spheres and discs for DEM (Campello & Cassares 2016)."""

from . import analysis, export
from ._version import __version__
from .core import neighbour_pairs, simulate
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
from .generate import generate
from .results import Pack, State
from .scene import Scene
from .study import open_study, run_study

__all__ = [
    "ConfirmationRequired", "OutputError", "Pack", "ParameterError", "PypackError",
    "RSASaturationError", "RunInterrupted", "Scene", "State", "UnsettledPackWarning",
    "UnstableStepError", "__version__", "analysis", "export", "generate", "neighbour_pairs",
    "open_study", "run_study", "simulate",
]
