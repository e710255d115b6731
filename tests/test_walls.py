"""Wall friction as its own parameter (material.wall_friction, default: material.friction)."""

from __future__ import annotations

import math

import numpy as np
import pytest

import pypack


def sliding(wall_friction: float | None) -> float:
    """Speed after 0.1 s of a sphere sliding on the floor at 1 m/s, rotations off."""
    material = {"friction": 0.2, "damping": 0.1}
    if wall_friction is not None:
        material["wall_friction"] = wall_friction
    scene = pypack.Scene.from_dict({
        "domain": {"dimension": 3, "length": 1.0, "width": 1.0, "height": 0.5},
        "particles": {"radius": 0.01}, "material": material,
        "forces": {"gravity": 2.0, "drag": 0.0},
        "dynamics": {"rotations": False, "dt": 1e-5}})
    e_star = 1e8 / (2 * (1 - 0.25**2))
    m = 1000 * 4 / 3 * math.pi * 0.01**3
    rest = (3 * m * 2.0 / (4 * e_star * math.sqrt(0.01))) ** (2 / 3)   # static overlap
    x = np.array([[0.5, 0.5, 0.01 - rest]])
    state = pypack.simulate(x, [[1.0, 0.0, 0.0]], [0.01], scene, 0.1)
    return float(state.velocities[0, 0])


def test_wall_friction_defaults_to_friction_and_can_be_set():
    """v(t) = v0 - mu_wall g t while sliding: 0.96 m/s for mu = 0.2, 1 m/s for mu = 0."""
    assert sliding(None) == pytest.approx(1.0 - 0.2 * 2.0 * 0.1, rel=2e-3)
    assert sliding(0.2) == pytest.approx(1.0 - 0.2 * 2.0 * 0.1, rel=2e-3)
    assert sliding(0.0) == pytest.approx(1.0, abs=1e-9)
    assert sliding(0.5) == pytest.approx(1.0 - 0.5 * 2.0 * 0.1, rel=2e-3)
