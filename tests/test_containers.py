"""Containers: the vertical cylinder and the periodic box (pypack.scene.sections.Domain).

References are hand-built configurations, closed forms (cap volumes by numerical
quadrature of the sphere's cross-sections), brute-force minimum-image distances, the same
pair away from the periodic seam, and the packs stored before the containers existed.
"""

from __future__ import annotations

import math
import warnings
from pathlib import Path

import numpy as np
import pytest
from scipy import integrate

import pypack
from pypack.analysis.density import max_height, packing_density
from pypack.native.rsa import rng_state
from pypack.packing.layers import LayerPlacer

REFERENCE = Path(__file__).parent / "data" / "packs_before_restructure.npz"


# ---------------------------------------------------------------- helpers (no pypack)

def below_by_quadrature(z: float, r: float, cut: float) -> float:
    """Volume of the sphere (centre height z, radius r) below the plane at ``cut``:
    the integral of its cross-sections pi (r^2 - (s - z)^2) from z - r to min(cut, z + r)."""
    top = min(cut, z + r)
    if top <= z - r:
        return 0.0
    value, _ = integrate.quad(lambda s: math.pi * (r * r - (s - z) ** 2), z - r, top)
    return value


def phi_by_hand(z: np.ndarray, r: np.ndarray, floor_area: float, cut: float) -> float:
    return sum(below_by_quadrature(zi, ri, cut) for zi, ri in zip(z, r, strict=True)) / (
        floor_area * cut)


def minimum_image_gaps(x: np.ndarray, r: np.ndarray, period: tuple[float, ...]):
    """(gap / min(r_i, r_j)) of every pair i < j, distances by minimum image along the
    axes with a period > 0 (brute force, O(N^2))."""
    d = x[:, None, :] - x[None, :, :]
    for axis, length in enumerate(period):
        if length > 0.0:
            d[..., axis] -= length * np.round(d[..., axis] / length)
    i, j = np.triu_indices(r.size, 1)
    dist = np.linalg.norm(d[i, j], axis=-1)
    return (dist - r[i] - r[j]) / np.minimum(r[i], r[j]), dist - r[i] - r[j]


def layered_pack(scene: pypack.Scene, seed: int, n_layers: int):
    """Algorithm 1's loop written out (RSA layer on top of the bed, then settle), for a
    fixed number of layers: (positions, radii, largest overlap reported)."""
    dim = scene.domain.dimension
    state = rng_state(seed)
    placer = LayerPlacer(scene, np.random.SeedSequence(seed))
    x, v, r = np.zeros((0, dim)), np.zeros((0, dim)), np.zeros(0)
    w = np.zeros((0, 3))
    top, overlap = 0.0, 0.0
    for _ in range(n_layers):
        nx, nr, _ = placer.place(x, r, top, top + scene.layers.thickness, state)
        x, r = np.vstack([x, nx]), np.concatenate([r, nr])
        v, w = np.vstack([v, np.zeros_like(nx)]), np.vstack([w, np.zeros((nr.size, 3))])
        out = pypack.simulate(x, v, r, scene, scene.dynamics.settle_time, spins=w)
        x, v, w = out.positions, out.velocities, out.spins
        overlap = max(overlap, out.info["max_overlap"])
        top = max_height(x, r)
    return x, r, overlap


def generate(scene: pypack.Scene, seed: int) -> pypack.Pack:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", pypack.UnsettledPackWarning)
        return pypack.generate(scene, seed=seed)


# ---------------------------------------------------------------- cylinder

CYLINDER_R = 0.11          # 5.5 mean diameters
CYLINDER = {"domain": {"dimension": 3, "shape": "cylinder", "radius": CYLINDER_R,
                       "height": 0.06},
            "particles": {"distribution": "gaussian", "mean": 0.01, "std": 0.001,
                          "min": 0.008, "max": 0.012},
            "layers": {"thickness": 0.06, "density": 0.25},
            "dynamics": {"settle_time": 0.3}}


def test_cylinder_pack_stays_inside_the_curved_wall():
    """Two RSA + settling layers (~270 spheres) in a cylinder of R = 5.5 mean diameters:
    every centre lies within R - r of the axis up to its wall overlap (the reported
    largest overlap times r, itself below dynamics.max_overlap); no pair overlaps by
    more than that (brute force); centres fill the disc around x = y = 0 (both signs of
    x and y, some particle on the wall)."""
    scene = pypack.Scene.from_dict(CYLINDER)
    x, r, overlap = layered_pack(scene, seed=1, n_layers=2)
    assert r.size >= 200
    assert overlap < scene.dynamics.max_overlap
    rho = np.hypot(x[:, 0], x[:, 1])
    beyond = (rho + r - CYLINDER_R) / r          # wall overlap / r, > 0 when pressing
    assert beyond.max() <= overlap * (1 + 1e-9) + 1e-12, beyond.max()
    assert beyond.max() > -0.01                  # the wall at R is reached
    assert (x[:, 2] - r).min() / r.min() >= -overlap * (1 + 1e-9)
    for axis in (0, 1):
        assert x[:, axis].min() < -0.7 * CYLINDER_R and x[:, axis].max() > 0.7 * CYLINDER_R
    rel, _ = minimum_image_gaps(x, r, ())
    assert -rel.min() <= overlap * (1 + 1e-9) + 1e-12
    # phi of this pack by hand, over pi R^2 H_d
    hand = phi_by_hand(x[:, 2], r, math.pi * CYLINDER_R**2, scene.domain.height)
    assert packing_density(x, r, scene) == pytest.approx(hand, rel=1e-9)


def test_generate_finishes_a_cylinder_pack():
    """pypack.generate in a cylinder returns a pack, with phi over pi R^2 H_d, centres
    inside R - r (up to the overlap bound), and a contact count (pairs and the floor and
    curved wall, gap <= 0, brute force)."""
    scene = pypack.Scene.from_dict(CYLINDER)
    pack = generate(scene, seed=2)
    x, r = pack.positions, pack.radii
    assert pack.phi == pytest.approx(
        phi_by_hand(x[:, 2], r, math.pi * CYLINDER_R**2, scene.domain.height), rel=1e-9)
    rho = np.hypot(x[:, 0], x[:, 1])
    assert np.all(rho + r - CYLINDER_R <= scene.dynamics.max_overlap * r)
    _, gaps = minimum_image_gaps(x, r, ())
    touches = 2 * int(np.sum(gaps <= 0.0)) + int(np.sum(x[:, 2] - r <= 0.0)) \
        + int(np.sum(rho + r >= CYLINDER_R))
    assert pack.info["contacts_per_particle"] == pytest.approx(touches / r.size)


def test_phi_of_a_hand_built_cylinder_configuration():
    """Four spheres (r = 1 cm) in a cylinder R = 5 cm, H_d = 5 cm: two whole below, one
    straddling H_d with 1.5 cm below (a cap), one wholly above. phi = (2 (4/3) pi r^3 +
    cap) / (pi R^2 H_d), the cap pi h^2 (3 r - h) / 3 = 2.475 pi cm^3 / ... checked
    against the cross-section quadrature as well."""
    scene = pypack.Scene.from_dict({
        "domain": {"dimension": 3, "shape": "cylinder", "radius": 0.05, "height": 0.05},
        "particles": {"radius": 0.01}, "layers": {"thickness": 0.05}})
    r = np.full(4, 0.01)
    z = np.array([0.01, 0.03, 0.045, 0.07])
    x = np.column_stack([[0.0, 0.02, -0.03, 0.01], [0.0, -0.01, 0.02, 0.03], z])
    h = 0.05 - (0.045 - 0.01)
    cap = math.pi * h**2 * (3 * 0.01 - h) / 3
    want = (2 * 4 / 3 * math.pi * 0.01**3 + cap) / (math.pi * 0.05**2 * 0.05)
    assert cap == pytest.approx(below_by_quadrature(0.045, 0.01, 0.05), rel=1e-12)
    assert packing_density(x, r, scene) == pytest.approx(want, rel=1e-12)
    # the lateral positions do not matter, nor does the floor area's shape: the same
    # spheres in a box of the same floor area give the same phi
    side = math.sqrt(math.pi) * 0.05
    box = pypack.Scene.from_dict({
        "domain": {"dimension": 3, "length": side, "width": side, "height": 0.05},
        "particles": {"radius": 0.01}, "layers": {"thickness": 0.05}})
    assert packing_density(x + [side / 2, side / 2, 0], r, box) == pytest.approx(want,
                                                                               rel=1e-12)


def test_box_pack_is_unaffected_by_the_containers():
    """The 2D box scene of tests/test_same_packs.py with ``shape = "box"`` and
    ``periodic = false`` written out gives the pack stored before the containers existed,
    bit for bit."""
    data = {"domain": {"dimension": 2, "length": 0.3, "height": 0.12, "shape": "box",
                       "periodic": False},
            "particles": {"distribution": "gaussian", "mean": 0.01, "std": 0.001,
                          "min": 0.007, "max": 0.013},
            "layers": {"thickness": 0.06, "density": 0.4, "placement": "per-try"},
            "dynamics": {"settle_time": 0.4}}
    pack = generate(pypack.Scene.from_dict(data), seed=3)
    ref = np.load(REFERENCE)
    np.testing.assert_array_equal(pack.positions, ref["pack2d_positions"])
    np.testing.assert_array_equal(pack.radii, ref["pack2d_radii"])
    assert pack.phi == float(ref["pack2d_phi"])


# ---------------------------------------------------------------- periodic: a pair

def pair_scene(dimension: int, periodic: bool) -> pypack.Scene:
    domain = {"dimension": dimension, "length": 0.3, "height": 0.3, "periodic": periodic}
    if dimension == 3:
        domain["width"] = 0.3
    return pypack.Scene.from_dict({
        "domain": domain, "particles": {"radius": 0.01},
        "forces": {"gravity": 0.0, "drag": 0.0},
        "dynamics": {"dt": 1e-6, "settle_time": 0.01}})


def pair(dimension: int, axis: int, centre: float, gap: float, drift: float = 0.0):
    """Two spheres r = 1 cm at rest (or both drifting along ``axis``) at height 0.1 m,
    their centres ``gap`` apart along ``axis`` around ``centre``, taken modulo L."""
    x = np.full((2, dimension), 0.15)
    x[:, -1] = 0.1
    x[0, axis] = (centre + gap / 2) % 0.3
    x[1, axis] = (centre - gap / 2) % 0.3
    v = np.zeros((2, dimension))
    v[:, axis] = drift
    return x, v


@pytest.mark.parametrize(("dimension", "axis"), [(2, 0), (3, 0), (3, 1)])
def test_pair_across_the_seam_feels_the_same_force_as_away_from_it(dimension, axis):
    """Centres 1.95 cm apart (overlap 0.05 r) across x = 0 = L: after 2 ms they have
    pushed each other apart along the axis, equal and opposite (momentum conserved), with
    the same velocities as the same pair in the middle of the domain."""
    scene = pair_scene(dimension, periodic=True)
    out = {}
    for where, centre in (("seam", 0.0), ("middle", 0.15)):
        x, v = pair(dimension, axis, centre, 0.0195)
        out[where] = pypack.simulate(x, v, [0.01, 0.01], scene, 2e-3)
    vel = out["seam"].velocities
    assert vel[0, axis] > 0.5 and vel[1, axis] < -0.5          # they repel
    np.testing.assert_allclose(vel.sum(axis=0), 0.0, atol=1e-12 * abs(vel[0, axis]))
    np.testing.assert_allclose(vel, out["middle"].velocities, rtol=1e-9, atol=1e-12)
    rel, _ = minimum_image_gaps(out["seam"].positions, np.full(2, 0.01),
                                (0.3,) * (dimension - 1) + (0.0,))
    assert rel[0] > 0.0                                          # they have separated


def test_pair_drifting_across_the_seam_matches_the_pair_in_the_middle():
    """The same pair with a common drift of +5 m/s along x over 6 ms: the trailing one
    crosses the seam while they interact; positions modulo L and velocities agree with
    the pair started 0.15 m further in."""
    scene = pair_scene(2, periodic=True)
    runs = []
    for centre in (-0.006, 0.144):
        x, v = pair(2, 0, centre, 0.0195, drift=5.0)
        runs.append((x, pypack.simulate(x, v, [0.01, 0.01], scene, 6e-3)))
    (x_seam, seam), (_, middle) = runs
    assert x_seam[1, 0] > 0.25                                   # started left of the seam
    assert seam.velocities[1, 0] > 0.0                           # ... moving towards it
    np.testing.assert_allclose(seam.velocities, middle.velocities, rtol=1e-9, atol=1e-12)
    shifted = np.mod(seam.positions[:, 0] - middle.positions[:, 0], 0.3)
    np.testing.assert_allclose(shifted, np.mod(-0.15, 0.3), atol=1e-9)
    assert np.mod(seam.positions[1, 0], 0.3) < 0.05             # it has crossed
    assert middle.velocities[0, 0] - middle.velocities[1, 0] > 1.0   # they did interact


def test_no_side_wall_in_a_periodic_box():
    """A sphere whose centre is 3 mm from x = 0 (0.7 r inside where a wall would be)
    stays at rest in a periodic box; in the walled box it is refused as overlapping."""
    x, v = np.array([[0.003, 0.1]]), np.zeros((1, 2))
    out = pypack.simulate(x, v, [0.01], pair_scene(2, periodic=True), 1e-3)
    np.testing.assert_array_equal(out.velocities, 0.0)
    with pytest.raises(pypack.ParameterError, match="overlaps"):
        pypack.simulate(x, v, [0.01], pair_scene(2, periodic=False), 1e-3)


# ---------------------------------------------------------------- periodic: packs

def small_box(periodic: bool) -> pypack.Scene:
    return pypack.Scene.from_dict({
        "domain": {"dimension": 3, "length": 0.12, "width": 0.12, "height": 0.08,
                   "periodic": periodic},
        "particles": {"radius": 0.01}, "layers": {"thickness": 0.06, "density": 0.25},
        "dynamics": {"settle_time": 0.3}})


SEEDS = (0, 1, 2, 3)


@pytest.fixture(scope="module")
def box_packs() -> dict[bool, list[pypack.Pack]]:
    return {periodic: [generate(small_box(periodic), seed) for seed in SEEDS]
            for periodic in (False, True)}


def test_periodic_packs_are_wrapped_and_do_not_overlap_by_minimum_image(box_packs):
    """Every centre in [0, L) x [0, B); minimum-image overlaps (brute force) below
    dynamics.max_overlap times the smaller radius, and no more than the largest overlap
    the run reported; some pairs do touch across a seam."""
    across = 0
    for pack in box_packs[True]:
        x, r = pack.positions, pack.radii
        assert np.all(x[:, :2] >= 0.0) and np.all(x[:, :2] < 0.12)
        rel, gaps = minimum_image_gaps(x, r, (0.12, 0.12, 0.0))
        assert -rel.min() < pack.scene.dynamics.max_overlap
        assert -rel.min() <= pack.info["max_overlap"] * (1 + 1e-9) + 1e-12
        _, direct = minimum_image_gaps(x, r, ())
        across += int(np.sum((gaps <= 0.0) & (direct > 0.0)))
    assert across > 0


def test_periodic_contact_count_includes_the_seam_and_no_side_walls(box_packs):
    """info["contacts_per_particle"] of a periodic pack: (2 touching pairs by minimum
    image + floor touches) / N, gaps <= 0 (brute force); there are no side walls."""
    for pack in box_packs[True]:
        x, r = pack.positions, pack.radii
        _, gaps = minimum_image_gaps(x, r, (0.12, 0.12, 0.0))
        touches = 2 * int(np.sum(gaps <= 0.0)) + int(np.sum(x[:, 2] - r <= 0.0))
        assert pack.info["contacts_per_particle"] == pytest.approx(touches / r.size)


def test_walled_packs_stay_inside_the_walls(box_packs):
    for pack in box_packs[False]:
        x, r = pack.positions, pack.radii
        slack = pack.scene.dynamics.max_overlap * r
        for axis in (0, 1):
            assert np.all(x[:, axis] - r >= -slack) and np.all(x[:, axis] + r <= 0.12 + slack)


def test_periodic_packs_are_denser_than_walled_ones(box_packs):
    """Same scene (3D, L = B = 6 diameters, r = 1 cm) and seeds 0-3: with no side walls
    (no wall-ordering, no wall gaps) every periodic pack is denser than every walled one.
    Measured: walled 0.509-0.525, periodic 0.549-0.590. phi is also checked against the
    caps by hand over L B H_d."""
    phis = {}
    for periodic, packs in box_packs.items():
        for pack in packs:
            hand = phi_by_hand(pack.positions[:, 2], pack.radii, 0.12 * 0.12, 0.08)
            assert pack.phi == pytest.approx(hand, rel=1e-9)
        phis[periodic] = [pack.phi for pack in packs]
    assert min(phis[True]) > max(phis[False]) + 0.01, phis


# ---------------------------------------------------------------- validation

@pytest.mark.parametrize(("domain", "keys"), [
    ({"dimension": 2, "shape": "cylinder", "radius": 0.1, "height": 0.1},
     ["domain.shape", "3D"]),
    ({"dimension": 3, "shape": "cylinder", "radius": 0.1, "height": 0.1, "periodic": True},
     ["domain.periodic"]),
    ({"dimension": 3, "shape": "cylinder", "height": 0.1}, ["domain.radius"]),
    ({"dimension": 3, "shape": "cylinder", "radius": 0.1, "length": 0.2, "height": 0.1},
     ["domain.length"]),
    ({"dimension": 3, "length": 0.2, "width": 0.2, "radius": 0.1, "height": 0.1},
     ["domain.radius"]),
    ({"dimension": 2, "length": 0.059, "height": 0.1, "periodic": True},
     ["domain.length", "6 r_max"]),
    ({"dimension": 3, "length": 0.2, "width": 0.059, "height": 0.1, "periodic": True},
     ["domain.length/width", "6 r_max"]),
])
def test_invalid_containers_are_refused_naming_the_key(domain, keys):
    with pytest.raises(pypack.ParameterError) as info:
        pypack.Scene.from_dict({"domain": domain, "particles": {"radius": 0.01},
                                "layers": {"thickness": 0.05}})
    for key in keys:
        assert key in str(info.value), (key, str(info.value))


def test_limits_of_container_validation():
    """A periodic length of exactly 6 r_max, a walled box narrower than that, and a
    cylinder of radius r_max are accepted."""
    for domain in ({"dimension": 2, "length": 0.06, "height": 0.1, "periodic": True},
                   {"dimension": 2, "length": 0.03, "height": 0.1},
                   {"dimension": 3, "shape": "cylinder", "radius": 0.01, "height": 0.1}):
        pypack.Scene.from_dict({"domain": domain, "particles": {"radius": 0.01},
                                "layers": {"thickness": 0.05}})


def test_periodic_length_must_hold_twice_the_contact_reach() -> None:
    """6 r_max is not enough with a wide Verlet skin or a near-field cut-off: the period
    must hold twice max(2 r_max, cut-off) + skin r_max, checked before anything runs."""
    base = {"domain": {"dimension": 2, "length": 0.06, "height": 0.05, "periodic": True},
            "particles": {"radius": 0.01}, "layers": {"thickness": 0.05}}
    pypack.Scene.from_dict(base)                                   # 6 r_max, skin 0.2: fine
    with pytest.raises(pypack.ParameterError, match="dynamics.skin"):
        pypack.Scene.from_dict(base | {"dynamics": {"skin": 1.5}})
    near = {"nearfield": {"alpha1": 1e-6, "beta1": 2.0, "cutoff": 0.035}}
    with pytest.raises(pypack.ParameterError, match="forces.nearfield.cutoff"):
        pypack.Scene.from_dict(base | {"forces": near})
