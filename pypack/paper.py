"""Reference data of the paper (SPEC section 5): which scene is which example, and the
per-pack densities of its Tables 1-4 (``data/paper_tables.csv``)."""

from __future__ import annotations

import csv
from dataclasses import dataclass
from functools import cache
from pathlib import Path

import numpy as np

from .scene import Scene

#: Bounds worth printing beside results.
BOUNDS = {"2D hexagonal": 0.9069, "3D fcc/hcp": 0.7405, "3D random close packing": 0.64}

_EXAMPLES = {
    # example: (dimension, distribution, radius or mean, std, min, max, phi0)
    "5.1": (2, "congruent", 0.01, None, None, None, 0.40),
    "5.2": (2, "gaussian", 0.01, 0.001, 0.007, 0.013, 0.40),
    "5.3": (3, "congruent", 0.02, None, None, None, 0.25),
    "5.4": (3, "gaussian", 0.02, 0.002, 0.014, 0.026, 0.25),
}


@dataclass(frozen=True)
class PaperCell:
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
    with open(Path(__file__).parent / "data" / "paper_tables.csv", newline="") as fh:
        for row in csv.DictReader(fh):
            rows.setdefault((row["example"], row["rotations"] == "on"), []).append(
                float(row["phi"]))
    return {k: np.array(v) for k, v in rows.items()}


def _close(a: float, b: float) -> bool:
    return abs(a - b) <= 1e-9 * max(abs(a), abs(b), 1.0)


def match_example(scene: Scene) -> str | None:
    """The paper example (e.g. "5.1") whose data the scene has, else None.

    Matches the domain, radius law, layer data, material, forces and dt of SPEC section 5;
    the stop rule, settling time and rotations are free.
    """
    d, p, m, f, lay = scene.domain, scene.particles, scene.material, scene.forces, scene.layers
    common = (_close(d.length, 1.0) and _close(d.height, 0.5)
              and (d.dimension == 2 or _close(float(d.width), 1.0))
              and _close(lay.thickness, 0.1) and _close(m.young, 1e8)
              and _close(m.poisson, 0.25) and _close(m.damping, 0.1) and _close(m.friction, 0.2)
              and _close(f.gravity, 2.0) and _close(f.drag, 0.005) and not f.nearfield.active
              and _close(p.density, 1000.0) and scene.dynamics.dt == 1e-4)
    if not common:
        return None
    for name, (dim, law, r, std, lo, hi, phi0) in _EXAMPLES.items():
        if d.dimension != dim or p.distribution != law or not _close(lay.density, phi0):
            continue
        if law == "congruent" and _close(p.radius, r):
            return name
        if law == "gaussian" and all(_close(a, b) for a, b in
                                     ((p.mean, r), (p.std, std), (p.min, lo), (p.max, hi))):
            return name
    return None


def paper_cell(scene: Scene) -> PaperCell | None:
    """The paper's per-pack values for this scene's example and rotation switch."""
    example = match_example(scene)
    if example is None:
        return None
    rot = scene.dynamics.rotations
    return PaperCell(example, rot, _table()[(example, rot)])
