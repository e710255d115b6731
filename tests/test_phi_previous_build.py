"""Packs on two threads keep their density across the rebuild of the threaded time loop.

With two threads only the order of the force sums changed, so frictional packs differ
from the earlier build's in their details (round-off grows at near-stick contacts), but
not in their statistics: φ of 10 packs (seeds 1-10) of a small 2D and a small 3D scene
must lie within the scatter of the 10 packs the build before made
(``tests/data/phi_two_threads_before_threaded_loop.json``). One thread gives
bit-identical packs (``tests/test_same_packs.py``).
"""

from __future__ import annotations

import json
import math
import statistics
from pathlib import Path

import pytest

import pypack

BEFORE = Path(__file__).parent / "data" / "phi_two_threads_before_threaded_loop.json"
SCENES = {
    "2d": {"domain": {"dimension": 2, "length": 0.3, "height": 0.1},
           "particles": {"distribution": "gaussian", "mean": 0.01, "std": 0.001,
                         "min": 0.007, "max": 0.013},
           "layers": {"thickness": 0.05, "density": 0.4},
           "dynamics": {"settle_time": 0.3, "dt": "auto"}},
    "3d": {"domain": {"dimension": 3, "length": 0.16, "width": 0.16, "height": 0.1},
           "particles": {"radius": 0.01}, "layers": {"thickness": 0.06, "density": 0.25},
           "dynamics": {"settle_time": 0.3, "dt": "auto"}},
}


@pytest.mark.filterwarnings("ignore::pypack.UnsettledPackWarning")
@pytest.mark.parametrize("name", sorted(SCENES))
def test_two_thread_packs_keep_the_previous_density(name: str) -> None:
    scene = pypack.Scene.from_dict(SCENES[name])
    now = [pypack.generate(scene, seed=k, threads=2).phi for k in range(1, 11)]
    before = json.loads(BEFORE.read_text())[name]
    assert now != before                 # the packs did change (frictional, 2 threads)
    # The difference of the two means within 3 standard errors of that difference.
    error = math.sqrt(statistics.variance(now) / len(now)
                      + statistics.variance(before) / len(before))
    assert abs(statistics.mean(now) - statistics.mean(before)) <= 3.0 * error, (now, before)
