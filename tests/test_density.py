"""Packing density of the paper's eq. 22 (docs/model.md §4) against analytic segment
areas and cap volumes."""

from __future__ import annotations

import math

import numpy as np
import pytest

import pypack
from pypack.analysis.density import packing_density, surface_height, volume_below


def scene(dim: int, length: float = 1.0, height: float = 0.5) -> pypack.Scene:
    dom = {"dimension": dim, "length": length, "height": height}
    if dim == 3:
        dom["width"] = length
    return pypack.Scene.from_dict({"domain": dom, "particles": {"radius": 0.05},
                                   "layers": {"thickness": 0.1}})


def test_disc_segments_at_the_cut():
    """Discs below, above, halved and cut at 1.5 r below the line H_d."""
    r, hd = 0.05, 0.5
    s = scene(2, height=hd)
    z = np.array([0.2, hd + 0.2, hd, hd - r / 2])
    x = np.column_stack([np.full(4, 0.5), z])
    radii = np.full(4, r)
    # segment of height 1.5 r: r^2 acos(-1/2) + (r/2) sqrt(3/4) r = r^2 (2 pi/3 + sqrt(3)/4)
    want = [math.pi * r**2, 0.0, math.pi * r**2 / 2, r**2 * (2 * math.pi / 3 + math.sqrt(3) / 4)]
    np.testing.assert_allclose(volume_below(z, radii, hd, 2), want, rtol=1e-13, atol=1e-18)
    assert packing_density(x, radii, s) == pytest.approx(sum(want) / (1.0 * hd), rel=1e-13)


def test_sphere_caps_at_the_cut():
    """Spheres: whole, none, half, and a cap of height r/2 = 5 pi r^3 / 24."""
    r, hd = 0.05, 0.5
    s = scene(3, height=hd)
    z = np.array([0.2, hd + 0.2, hd, hd + r / 2])
    x = np.column_stack([np.full(4, 0.5), np.full(4, 0.5), z])
    radii = np.full(4, r)
    want = [4 / 3 * math.pi * r**3, 0.0, 2 / 3 * math.pi * r**3, 5 * math.pi * r**3 / 24]
    np.testing.assert_allclose(volume_below(z, radii, hd, 3), want, rtol=1e-13, atol=1e-18)
    assert packing_density(x, radii, s) == pytest.approx(sum(want) / hd, rel=1e-13)


@pytest.mark.parametrize("dim", [2, 3])
def test_parts_sum_to_the_whole(dim):
    """Below-cut part plus the part above (by symmetry z -> 2H - z) is the whole particle."""
    rng = np.random.default_rng(3)
    r = rng.uniform(0.01, 0.05, 500)
    z = rng.uniform(0.4, 0.6, 500)
    below = volume_below(z, r, 0.5, dim)
    above = volume_below(1.0 - z, r, 0.5, dim)          # mirror: part above the cut
    whole = math.pi * r**2 if dim == 2 else 4 / 3 * math.pi * r**3
    np.testing.assert_allclose(below + above, whole, rtol=1e-12)


def test_surface_height_ignores_one_tall_particle():
    """A flat row of discs with one disc on top: the max rule sees the peak, the surface
    rule moves by only one column's share of it."""
    r, length = 0.01, 1.0
    s = scene(2, length=length)
    xs = np.arange(r, length, 2 * r)
    pos = np.column_stack([xs, np.full(xs.size, r)])
    pos = np.vstack([pos, [[0.5, 3 * r]]])
    radii = np.full(len(pos), r)
    columns = round(length / (2 * r))
    assert surface_height(pos, radii, s) == pytest.approx(2 * r + 2 * r / columns, rel=1e-12)
    assert np.max(pos[:, 1] + radii) == pytest.approx(4 * r)
