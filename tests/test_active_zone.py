"""The active zone and the early end of a stage (docs/model.md §3): held particles are
fixed contact partners, the moving ones feel exactly the forces of the full simulation,
the zone is chosen by depth, and a settled stage ends early."""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import small_scene

import pypack
from pypack import ParameterError
from pypack.packing.active_zone import stage_split
from pypack.scene.physics import effective_modulus

E, NU, RHO, G = 1.0e8, 0.25, 1000.0, 2.0


def _scene(dim: int, **changes) -> pypack.Scene:
    data = {"domain": {"dimension": dim, "length": 1.0, "height": 1.0},
            "particles": {"radius": 0.01, "density": RHO},
            "material": {"young": E, "poisson": NU, "damping": 0.1, "friction": 0.0},
            "forces": {"gravity": G, "drag": 0.0},
            "dynamics": {"dt": 1e-5, "settle_time": 1.0, "rotations": False}}
    if dim == 3:
        data["domain"]["width"] = 1.0
    return pypack.Scene.from_dict(data).replace(**changes)


@pytest.mark.parametrize("dim", [2, 3])
def test_a_sphere_comes_to_rest_on_a_held_one_at_the_hertz_overlap(dim):
    """A sphere on a held sphere in mid-air: the held one feels no gravity and stays put;
    the moving one settles at the static Hertz overlap m g = (4/3) E* sqrt(r*) delta^1.5
    with r* = r/2, computed here by hand."""
    r = 0.01
    below = [0.5] * (dim - 1) + [0.3]
    above = [0.5] * (dim - 1) + [0.3 + 2 * r]
    x = np.array([above, below])
    v = np.zeros_like(x)
    v[1, -1] = 0.7                                    # a held particle's velocity is ignored
    scene = _scene(dim, **{"forces.drag": 0.02})
    out = pypack.simulate(x, v, np.full(2, r), scene, 0.5, held=np.array([False, True]))
    mass = RHO * 4.0 / 3.0 * math.pi * r**3
    k = 4.0 / 3.0 * effective_modulus(E, NU, E, NU) * math.sqrt(r / 2)
    delta = (mass * G / k) ** (2.0 / 3.0)
    np.testing.assert_array_equal(out.positions[1], x[1])
    np.testing.assert_array_equal(out.velocities[1], 0.0)
    gap = out.positions[0, -1] - out.positions[1, -1]
    assert gap == pytest.approx(2 * r - delta, abs=1e-3 * delta)
    assert out.info["particle_steps"] == out.info["steps"]          # one moving particle


def test_held_particles_have_no_pairs_among_themselves():
    """Two held spheres overlapping by half a radius raise no overlap error: their pair is
    never listed. The same two moving would stop the run at once."""
    r = 0.01
    x = np.array([[0.5, 0.5, 0.3], [0.5, 0.5, 0.3 + 1.5 * r], [0.2, 0.2, 0.5]])
    scene = _scene(3)
    out = pypack.simulate(x, np.zeros_like(x), np.full(3, r), scene, 0.01,
                          held=np.array([True, True, False]))
    np.testing.assert_array_equal(out.positions[:2], x[:2])
    assert out.positions[2, 2] < x[2, 2]                         # the free one falls
    with pytest.raises(ParameterError, match="already overlaps"):
        pypack.simulate(x, np.zeros_like(x), np.full(3, r), scene, 0.01)


@pytest.mark.parametrize("rotations", [False, True])
def test_moving_particles_feel_the_forces_of_the_full_simulation(rotations):
    """One step of a random overlapping cluster with frictional contacts: the moving
    particles end where the full simulation puts them when the held ones are at rest
    (forces at time t do not depend on who moves), to round-off."""
    rng = np.random.default_rng(5)
    n = 60
    r = rng.uniform(0.008, 0.012, n)
    x = np.column_stack([rng.uniform(0.4, 0.6, n), rng.uniform(0.4, 0.6, n),
                         rng.uniform(0.0, 0.1, n)])
    keep = [0]
    for i in range(1, n):                 # drop spheres that overlap by more than 5 %
        d = np.linalg.norm(x[keep] - x[i], axis=1) - (r[keep] + r[i])
        if d.min() > -0.05 * r[i]:
            keep.append(i)
    x, r = x[keep], r[keep]
    x[:, 2] += 0.3
    m = r.size
    held = np.zeros(m, dtype=bool)
    held[x[:, 2] < np.median(x[:, 2])] = True
    v = rng.normal(0.0, 0.05, (m, 3))
    v[held] = 0.0
    spins = rng.normal(0.0, 2.0, (m, 3)) if rotations else None
    if rotations:
        spins[held] = 0.0
    scene = _scene(3, **{"material.friction": 0.3, "dynamics.rotations": rotations,
                         "dynamics.max_overlap": 0.5})
    dt = 1e-5
    full = pypack.simulate(x, v, r, scene, dt, spins=spins)
    part = pypack.simulate(x, v, r, scene, dt, spins=spins, held=held)
    assert full.info["steps"] == part.info["steps"] == 1
    np.testing.assert_allclose(part.positions[~held], full.positions[~held], rtol=0,
                               atol=1e-15)
    np.testing.assert_allclose(part.velocities[~held], full.velocities[~held], rtol=1e-12,
                               atol=1e-15)
    if rotations:
        np.testing.assert_allclose(part.spins[~held], full.spins[~held], rtol=1e-12,
                                   atol=1e-12)
    np.testing.assert_array_equal(part.positions[held], x[held])


def test_held_mask_is_checked():
    x = np.array([[0.5, 0.5]])
    with pytest.raises(ParameterError, match="held must be a boolean array of shape"):
        pypack.simulate(x, np.zeros_like(x), [0.01], _scene(2), 1e-4, held=[1])


def test_stage_split_by_depth_below_the_top():
    """A column of spheres 0.01 m apart: moving are those within active_depth largest
    diameters of the top, held the next contact reach plus one diameter, the rest out."""
    r = 0.005
    z = np.arange(0.005, 0.5, 0.01)
    x = np.column_stack([np.full_like(z, 0.5), np.full_like(z, 0.5), z])
    radii = np.full(z.size, r)
    top = float(z.max() + r)
    scene = small_scene(3, **{"dynamics.active_depth": 3.0})
    index, held = stage_split(x, radii, top, scene)
    moving = index[~held]
    z_cut = top - 3.0 * 2 * r
    np.testing.assert_array_equal(moving, np.flatnonzero(z >= z_cut))
    reach = 2 * r + scene.dynamics.skin * r
    np.testing.assert_array_equal(index[held], np.flatnonzero((z < z_cut)
                                                              & (z >= z_cut - reach - 2 * r)))
    assert stage_split(x, radii, top, scene.replace(**{"dynamics.active_depth": "off"})) is None
    assert stage_split(x, radii, top, scene.replace(**{"dynamics.active_depth": 100.0})) is None


@pytest.mark.parametrize("value", ["on", -1.0, 0.0])
def test_active_depth_names_its_range(value):
    with pytest.raises(ParameterError, match="active_depth"):
        small_scene(2, **{"dynamics.active_depth": value})


def test_a_settled_stage_ends_early():
    """Spheres dropped onto the floor: with settled_energy = 1e-3 the stage ends once the
    kinetic energy is below 1e-3 N m g d (tested every 100 steps), well before its 2 s;
    without it the stage runs all its steps."""
    r = 0.01
    x = np.array([[0.3, 0.3, 0.05], [0.6, 0.6, 0.08], [0.5, 0.2, 0.03]])
    scene = _scene(3, **{"forces.drag": 0.02, "dynamics.settle_time": 2.0,
                         "dynamics.dt": 1e-4})
    full = pypack.simulate(x, np.zeros_like(x), np.full(3, r), scene, 2.0)
    assert full.info["steps"] == 20000
    early = pypack.simulate(x, np.zeros_like(x), np.full(3, r),
                            scene.replace(**{"dynamics.settled_energy": 1e-3}), 2.0)
    mass = RHO * 4.0 / 3.0 * math.pi * r**3
    assert early.info["steps"] < 20000 and early.info["steps"] % 100 == 0
    assert early.info["kinetic_energy"][-1] < 1e-3 * 3 * mass * G * 2 * r
    np.testing.assert_allclose(early.positions[:, 2], r, rtol=1e-3)  # on the floor


def _zone_scenes() -> dict[int, pypack.Scene]:
    """A 2D bed of 9 layers (207 discs) and a 3D bed of 5 layers (355 spheres)."""
    return {2: small_scene(2, **{"domain.height": 0.25}),
            3: small_scene(3, **{"domain.height": 0.2, "domain.length": 0.2,
                                 "domain.width": 0.2, "particles.radius": 0.015,
                                 "layers.thickness": 0.1})}


#: Bound on the mean phi change of 3 packs (seeds 0-2) from an active zone of 4 largest
#: diameters on _zone_scenes(), against the whole bed on the same seeds: the measured mean
#: shift plus 3 standard errors of a 3-pack mean. Measured over seeds 0-9 (10 packs each):
#: 2D mean -0.004, sd 0.013 per pack (the chaos of a 207-disc pack); 3D mean -0.003, sd
#: 0.0025. On the paper's examples the zone lowers phi more (docs/performance.md, "Only what moves").
ZONE_PHI_BOUND = {2: 0.004 + 3 * 0.013 / math.sqrt(3), 3: 0.003 + 3 * 0.0025 / math.sqrt(3)}


@pytest.mark.parametrize("dim", [2, 3])
def test_active_zone_changes_phi_within_its_measured_error(dim):
    scene = _zone_scenes()[dim]
    zone = scene.replace(**{"dynamics.active_depth": 4.0})
    diffs, work = [], []
    for seed in range(3):
        full, part = pypack.generate(scene, seed=seed), pypack.generate(zone, seed=seed)
        assert part.info["n_particles"] == full.info["n_particles"]
        diffs.append(part.phi - full.phi)
        work.append(part.info["particle_steps"] / full.info["particle_steps"])
    assert abs(np.mean(diffs)) < ZONE_PHI_BOUND[dim]
    assert max(work) < 0.9                      # the zone did leave particles out
