"""Reference data of the paper (section 5 of the paper, ``docs/model.md`` §5): the scenes of
its four examples and the per-pack densities of its Tables 1-4.

The scenes are written down once, in ``data/scenes/example_5_1.toml`` ...
``example_5_4.toml`` of the installed package: :func:`example_scene` reads them, and the
user-facing ``workflows/paper/example_5_*.toml`` are links to them. The tables are
``data/paper_tables.csv``.
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from functools import cache
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import ParameterError
from .container import Scene

#: Bounds worth printing beside results.
BOUNDS = {"2D hexagonal": 0.9069, "3D fcc/hcp": 0.7405, "3D random close packing": 0.64}

#: The paper's examples, in order.
EXAMPLES = ("5.1", "5.2", "5.3", "5.4")

_DATA = Path(__file__).parents[1] / "data"


def example_path(name: str) -> Path:
    """The scene file of the paper's example ``name`` ("5.1" ... "5.4") in the package.

    Raises
    ------
    ParameterError
        If ``name`` is not one of :data:`EXAMPLES`.
    """
    if name not in EXAMPLES:
        raise ParameterError(f"paper example must be one of {', '.join(EXAMPLES)}, got {name!r}")
    return _DATA / "scenes" / f"example_{name.replace('.', '_')}.toml"


@cache
def example_scene(name: str) -> Scene:
    """The scene of the paper's example ``name`` ("5.1" ... "5.4"), rotations on.

    Parameters
    ----------
    name : str
        "5.1" (2D congruent discs), "5.2" (2D Gaussian discs), "5.3" (3D congruent
        spheres) or "5.4" (3D Gaussian spheres).

    Returns
    -------
    Scene
        The paper's domain, radius law, layers, material, forces and time step, with the
        surface stop rule, 1 s of settling per layer and rotations on.

    Raises
    ------
    ParameterError
        If ``name`` is not one of :data:`EXAMPLES`.
    """
    return Scene.from_toml(example_path(name))


@dataclass(frozen=True)
class PaperCell:
    """The paper's per-pack densities of one example with rotations on or off."""

    example: str
    rotations: bool
    phi: np.ndarray          #: per-pack values of the paper's table

    @property
    def mean(self) -> float:
        return float(self.phi.mean())

    @property
    def std(self) -> float:
        return float(self.phi.std(ddof=1))


@cache
def _table() -> dict[tuple[str, bool], np.ndarray]:
    rows: dict[tuple[str, bool], list[float]] = {}
    with open(_DATA / "paper_tables.csv", newline="") as fh:
        for row in csv.DictReader(fh):
            rows.setdefault((row["example"], row["rotations"] == "on"), []).append(
                float(row["phi"]))
    return {k: np.array(v) for k, v in rows.items()}


def _paper_data(scene: Scene) -> dict[str, Any]:
    """The values of the scene that the paper fixes for an example.

    Domain, radius law, layer thickness and density, material (the paper's sliding
    friction and no rolling resistance among it), gravity, drag, whether a
    near-field force acts, and the time step; not the stop rule, the settling time or
    the rotation switch (which the studies vary), nor the RSA placement rule, nor
    numerical settings the paper does not give (neighbour skin, wall material, ...).
    """
    d, p, m, f, lay = scene.domain, scene.particles, scene.material, scene.forces, scene.layers
    data: dict[str, Any] = {
        "domain.dimension": d.dimension, "domain.shape": d.shape, "domain.periodic": d.periodic,
        "domain.length": d.length, "domain.height": d.height,
        "particles.distribution": p.distribution, "particles.density": p.density,
        "layers.thickness": lay.thickness, "layers.density": lay.density,
        "material.young": m.young, "material.poisson": m.poisson,
        "material.damping": m.damping, "material.friction": m.friction,
        "material.tangential": m.tangential, "material.rolling": m.rolling,
        "forces.gravity": f.gravity, "forces.drag": f.drag,
        "forces.nearfield": f.nearfield.active, "dynamics.dt": scene.dynamics.dt,
    }
    if d.dimension == 3:
        data["domain.width"] = d.width
    if p.distribution == "congruent":
        data["particles.radius"] = p.radius
    else:
        data.update({"particles.mean": p.mean, "particles.std": p.std,
                     "particles.min": p.min, "particles.max": p.max})
    return data


def _same(a: Any, b: Any) -> bool:
    """Equal values; floats to a relative 1e-9 (bool and str exactly)."""
    if isinstance(a, bool) or isinstance(b, bool) or isinstance(a, str) or isinstance(b, str):
        return a == b
    if isinstance(a, int | float) and isinstance(b, int | float):
        return math.isclose(a, b, rel_tol=1e-9, abs_tol=1e-9)
    return a == b


def match_example(scene: Scene) -> str | None:
    """The paper example (e.g. "5.1") whose data the scene has, else None.

    The scene is compared with each :func:`example_scene` on the domain, radius law,
    layer data, material, forces and dt (section 5 of the paper); the stop rule, settling
    time and rotations are free.
    """
    mine = _paper_data(scene)
    for name in EXAMPLES:
        ref = _paper_data(example_scene(name))
        if ref.keys() == mine.keys() and all(_same(mine[k], v) for k, v in ref.items()):
            return name
    return None


def paper_cell(scene: Scene) -> PaperCell | None:
    """The paper's per-pack values for this scene's example and rotation switch."""
    example = match_example(scene)
    if example is None:
        return None
    rot = scene.dynamics.rotations
    return PaperCell(example, rot, _table()[(example, rot)])
