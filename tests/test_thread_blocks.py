"""The threaded time loop (docs/architecture.md, "The time loop on threads") against the
serial one, over the cases its blocks and spill buffers must get right.

Each thread owns a contiguous block of particles and writes the reactions on partners
beyond its block into spill buffers that the partner's owner adds. The serial loop is
the independent reference: with several threads only the order of the force sums
changes, so positions and velocities must agree with one thread's to round-off, in
every container (walls, periodic seams, the cylinder), with held particles (the active
zone, whose partners share one scratch slot), with the near-field force, with more
threads than cores or than moving particles, and across list builds, at which the
blocks are balanced anew. Frictionless beds, so that round-off is not amplified by
near-stick contacts (tests/test_physics.py has the frictional case on a short horizon).
"""

from __future__ import annotations

import numpy as np
import pytest

import pypack

R = 0.01


def bed(dim: int, periodic: bool = False, cylinder: bool = False, alike: bool = False
        ) -> tuple[pypack.Scene, np.ndarray, np.ndarray, np.ndarray]:
    """A dense, jittered lattice bed (about 400 particles) touching the floor and the side
    walls (or straddling the periodic seams), random velocities of 0.3 m/s and a thin skin
    (many list builds)."""
    rng = np.random.default_rng(11)
    counts = (8, 8, 6) if dim == 3 else (24, 16)
    spacing = 1.99 * R
    grid = np.stack(np.meshgrid(*[np.arange(c) for c in counts], indexing="ij"),
                    -1).reshape(-1, dim)
    x = R + grid * spacing + rng.uniform(-0.02, 0.02, grid.shape) * R
    length = 2.0 * R + (counts[0] - 1) * spacing
    if periodic:
        x[:, : dim - 1] = np.mod(x[:, : dim - 1] - 3.0 * R, length)   # across the seams
    domain: dict = {"dimension": dim, "length": length, "height": 1.0}
    if dim == 3:
        domain["width"] = length
    if periodic:
        domain["periodic"] = True
    if cylinder:
        radius = 0.5 * length
        x[:, :2] -= radius
        keep = np.hypot(x[:, 0], x[:, 1]) < radius - 1.05 * R
        x = x[keep]
        domain = {"dimension": 3, "shape": "cylinder", "radius": radius, "height": 1.0}
    radii = np.full(len(x), R) if alike else rng.uniform(0.98 * R, R, len(x))
    v = rng.normal(0.0, 0.3, x.shape)
    scene = pypack.Scene.from_dict({
        "domain": domain, "particles": {"radius": R},
        "material": {"friction": 0.0, "damping": 0.1},
        "forces": {"gravity": 9.81, "drag": 0.002,
                   "nearfield": {"alpha1": 1e-8, "beta1": 2.0, "cutoff": 2.4 * R}},
        "dynamics": {"rotations": True, "dt": 2.0e-6, "skin": 0.02},
    })
    return scene, x, v, radii


def agree(one: pypack.State, other: pypack.State) -> None:
    for a, b in ((one.positions, other.positions), (one.velocities, other.velocities)):
        assert np.max(np.abs(a - b)) <= 1e-10 * np.max(np.abs(a))


CASES = [(3, False, False), (3, True, False), (3, False, True), (2, False, False),
         (2, True, False)]


@pytest.mark.parametrize("threads", [2, 3])
@pytest.mark.parametrize("held", [False, True])
@pytest.mark.parametrize("dim,periodic,cylinder", CASES)
def test_threads_agree_with_one_thread(dim, periodic, cylinder, held, threads) -> None:
    scene, x, v, radii = bed(dim, periodic, cylinder)
    hold = None
    if held:                             # the lower half held, as the active zone does
        hold = x[:, -1] < np.median(x[:, -1])
    duration = 400 * scene.dynamics.dt
    one = pypack.simulate(x, v, radii, scene, duration, threads=1, held=hold)
    many = pypack.simulate(x, v, radii, scene, duration, threads=threads, held=hold)
    assert one.info["rebuilds"] >= 3, one.info        # the blocks were rebalanced
    assert np.max(np.abs(one.velocities - v)) > 0.05   # the bed interacted
    agree(one, many)
    if held:
        assert np.all(many.positions[hold] == x[hold])


def test_the_same_thread_count_gives_the_same_bits() -> None:
    scene, x, v, radii = bed(3, periodic=True)
    duration = 300 * scene.dynamics.dt
    a = pypack.simulate(x, v, radii, scene, duration, threads=2)
    b = pypack.simulate(x, v, radii, scene, duration, threads=2)
    for field in ("positions", "velocities", "spins"):
        np.testing.assert_array_equal(getattr(a, field), getattr(b, field))


@pytest.mark.parametrize("moving", [1, 2, 3])
def test_more_threads_than_moving_particles(moving: int) -> None:
    """Blocks of no particle: the threads without rows still take part in every step."""
    scene, x, v, radii = bed(3)
    hold = np.ones(len(x), dtype=bool)
    hold[np.argsort(x[:, -1])[-moving:]] = False     # the top ones move
    duration = 200 * scene.dynamics.dt
    one = pypack.simulate(x, v, radii, scene, duration, threads=1, held=hold)
    many = pypack.simulate(x, v, radii, scene, duration, threads=4, held=hold)
    agree(one, many)


@pytest.mark.parametrize("friction", [0.0, 0.2])
def test_equal_radii_share_one_set_of_coefficients(friction: float) -> None:
    """All radii equal: the core keeps one set of contact coefficients instead of one per
    pair; one and two threads agree to round-off (with friction, moments included, on a
    short horizon: near-stick contacts amplify round-off)."""
    scene, x, v, radii = bed(3, alike=True)
    scene = scene.replace(**{"material.friction": friction})
    steps = 400 if friction == 0.0 else 25
    one = pypack.simulate(x, v, radii, scene, steps * scene.dynamics.dt, threads=1)
    two = pypack.simulate(x, v, radii, scene, steps * scene.dynamics.dt, threads=2)
    agree(one, two)
    if friction:
        assert np.max(np.abs(one.spins - two.spins)) <= 1e-10 * np.max(np.abs(one.spins))
        assert np.max(np.abs(one.spins)) > 0.0
