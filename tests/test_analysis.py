"""Pack analysis: perfect lattices, hand-built contacts, ideal gas, random packs, and
agreement with independent implementations (freud, and brute force in this file)."""

from __future__ import annotations

import math
import sys

import numpy as np
import pytest
from conftest import small_scene

import pypack
import pypack.study
from pypack import analysis
from pypack.analysis.contacts import contacts_per_particle, touching_pairs, wall_touches
from pypack.scene.sections import Domain

# ---------------------------------------------------------------------------------------
# Lattices and helpers
# ---------------------------------------------------------------------------------------


def triangular(n: int, a: float = 1.0) -> np.ndarray:
    """An n x n patch of the triangular lattice, spacing a."""
    i, j = np.meshgrid(np.arange(n), np.arange(n), indexing="ij")
    x = a * (i + 0.5 * (j % 2))
    y = a * j * math.sqrt(3.0) / 2.0
    return np.column_stack([x.ravel(), y.ravel()])


def cubic_cell(basis: list[list[float]], n: int, a: float = 1.0) -> np.ndarray:
    g = np.stack(np.meshgrid(*[np.arange(n)] * 3, indexing="ij"), -1).reshape(-1, 1, 3)
    return a * (g + np.array(basis)).reshape(-1, 3)


def fcc(n: int) -> np.ndarray:
    return cubic_cell([[0, 0, 0], [0.5, 0.5, 0], [0.5, 0, 0.5], [0, 0.5, 0.5]], n)


def bcc(n: int) -> np.ndarray:
    return cubic_cell([[0, 0, 0], [0.5, 0.5, 0.5]], n)


def hcp(n: int, a: float = 1.0) -> np.ndarray:
    """ABAB stacking of triangular layers, c = sqrt(8/3) a."""
    c = math.sqrt(8.0 / 3.0) * a
    i, j, k = (g.ravel() for g in np.meshgrid(*[np.arange(n)] * 3, indexing="ij"))
    base = np.column_stack([a * (i + 0.5 * j), a * j * math.sqrt(3) / 2, c * k])
    shift = np.array([0.5 * a, a * math.sqrt(3) / 6, c / 2])
    return np.concatenate([base, base + shift])


def rotation(rng: np.random.Generator) -> np.ndarray:
    q, r = np.linalg.qr(rng.normal(size=(3, 3)))
    return q * np.sign(np.diag(r))


def full_shells(pos: np.ndarray, shells: list[tuple[float, int]]) -> np.ndarray:
    """Particles whose neighbour shells (distance, count) are all complete."""
    ok = np.ones(len(pos), dtype=bool)
    d = np.linalg.norm(pos[:, None] - pos[None], axis=-1)
    for dist, count in shells:
        ok &= (np.abs(d - dist) < 1e-6 * dist).sum(axis=1) == count
    return ok


def brute_neighbours(pos: np.ndarray, k: int) -> np.ndarray:
    """(N, k) indices of the k nearest others, by a full distance matrix."""
    d = np.linalg.norm(pos[:, None] - pos[None], axis=-1)
    np.fill_diagonal(d, np.inf)
    return np.argsort(d, axis=1, kind="stable")[:, :k]


def brute_ql(pos: np.ndarray, nbrs: list[np.ndarray], ll: int) -> tuple[np.ndarray, float]:
    """q_l per particle and the global Q_l with scipy's spherical harmonics."""
    special = pytest.importorskip("scipy.special")
    m = np.arange(-ll, ll + 1)
    qlm = np.zeros((len(pos), 2 * ll + 1), dtype=complex)
    for i, nb in enumerate(nbrs):
        v = pos[nb] - pos[i]
        r = np.linalg.norm(v, axis=1)
        theta = np.arccos(np.clip(v[:, 2] / r, -1, 1))
        phi = np.mod(np.arctan2(v[:, 1], v[:, 0]), 2 * np.pi)
        qlm[i] = special.sph_harm_y(ll, m[None, :], theta[:, None], phi[:, None]).mean(axis=0)
    norm = 4 * np.pi / (2 * ll + 1)
    q = np.sqrt(norm * np.sum(np.abs(qlm) ** 2, axis=1))
    return q, float(np.sqrt(norm * np.sum(np.abs(qlm.mean(axis=0)) ** 2)))


# ---------------------------------------------------------------------------------------
# Bond order on perfect lattices
# ---------------------------------------------------------------------------------------


@pytest.mark.parametrize("neighbours", ["nearest", "contacts", "cutoff"])
def test_psi6_is_one_on_a_perfect_triangular_patch(neighbours: str) -> None:
    rng = np.random.default_rng(3)
    a = 0.02
    pos = triangular(12, a)
    angle = rng.uniform(0, 2 * np.pi)
    rot = np.array([[np.cos(angle), -np.sin(angle)], [np.sin(angle), np.cos(angle)]])
    pos = pos @ rot.T + 0.5                      # psi6 does not depend on the orientation
    h = analysis.hexatic(pos, a / 2, neighbours=neighbours, r_max=1.2 * a)  # type: ignore[arg-type]
    inner = full_shells(pos, [(a, 6)])
    assert inner.sum() == 100
    np.testing.assert_allclose(h.per_particle[inner], 1.0, atol=1e-12)
    assert np.all(h.n_neighbours[inner] == 6)
    assert h.crystalline[inner].all()
    assert abs(abs(h.psi6[inner].mean()) - 1.0) < 1e-12
    if neighbours == "nearest":
        assert 0.5 < h.mean < 1.0                 # edge particles lower it
    else:                                         # any subset of lattice bonds gives 1
        np.testing.assert_allclose(h.per_particle, 1.0, atol=1e-12)


# Steinhardt et al. 1983 (Table I) and later reproductions: Q4, Q6 per lattice with the
# neighbour count used. bcc: 8 = first shell, 14 = first and second shells.
LATTICES = {
    "fcc": (fcc, 12, [(1 / math.sqrt(2), 12)], 0.19094, 0.57452),
    "hcp": (hcp, 12, [(1.0, 12)], 0.09722, 0.48476),
    "bcc14": (bcc, 14, [(math.sqrt(3) / 2, 8), (1.0, 6)], 0.03637, 0.51069),
    "bcc8": (bcc, 8, [(math.sqrt(3) / 2, 8)], 0.50918, 0.62854),
}


@pytest.mark.parametrize("name", list(LATTICES))
def test_steinhardt_on_perfect_lattices(name: str) -> None:
    build, k, shells, q4, q6 = LATTICES[name]
    rng = np.random.default_rng(5)
    pos = build(6) @ rotation(rng).T             # Q_l is rotationally invariant
    inner = full_shells(pos, shells)
    assert inner.sum() >= 20
    for ll, expected in ((4, q4), (6, q6)):
        s = analysis.steinhardt(pos, 0.3, l=ll, k=k)
        np.testing.assert_allclose(s.per_particle[inner], expected, atol=5e-5)
        assert np.all(s.n_neighbours == k)
    s6 = analysis.steinhardt(pos, 0.3, l=6, k=k)
    # ten Wolde: all k bonds solid where the neighbours' shells are complete too
    src, dst = analysis.neighbours.k_nearest(pos, k)
    deep = inner & (np.bincount(src, weights=~inner[dst], minlength=len(pos)) == 0)
    assert deep.sum() >= 8
    assert s6.crystalline[deep].all() and np.all(s6.solid_bonds[deep] == k)
    # the reference values: 0.575 (fcc), 0.485 (hcp), 0.511 (bcc, 14 neighbours)
    assert round(float(s6.per_particle[inner].mean()), 3) == round(q6, 3)


def test_steinhardt_cutoff_neighbours_on_fcc() -> None:
    pos = fcc(5)
    d = 1 / math.sqrt(2)                         # nearest-neighbour distance
    s = analysis.steinhardt(pos, 0.3, neighbours="cutoff", r_max=1.2 * d)
    inner = full_shells(pos, [(d, 12)])
    np.testing.assert_allclose(s.per_particle[inner], 0.57452, atol=5e-5)
    assert s.neighbours.startswith("centre distance")


# ---------------------------------------------------------------------------------------
# Agreement with independent implementations
# ---------------------------------------------------------------------------------------


@pytest.mark.parametrize("dim", [2, 3])
def test_nearest_neighbours_match_brute_force(dim: int) -> None:
    rng = np.random.default_rng(11)
    # a dense cluster and a sparse halo
    pos = np.concatenate([rng.normal(scale=0.05, size=(300, dim)),
                          rng.uniform(-1, 1, size=(40, dim))])
    k = 6 if dim == 2 else 12
    src, dst = analysis.neighbours.k_nearest(pos, k)
    assert np.all(np.bincount(src, minlength=len(pos)) == k)
    got = np.sort(dst.reshape(len(pos), k), axis=1)
    np.testing.assert_array_equal(got, np.sort(brute_neighbours(pos, k), axis=1))


@pytest.mark.parametrize(("dim", "k"), [(2, 3), (2, 6), (3, 8), (3, 12)])
def test_nearest_neighbour_ties_go_to_the_lowest_index(dim: int, k: int) -> None:
    # integer lattice: exact ties at the k-th distance (4 at 1, 4 at sqrt 2 in 2D; 6 at 1,
    # 12 at sqrt 2 in 3D); brute_neighbours orders by (distance, index)
    g = np.stack(np.meshgrid(*[np.arange(6)] * dim, indexing="ij"), -1).reshape(-1, dim)
    pos = g.astype(float)
    src, dst = analysis.neighbours.k_nearest(pos, k)
    np.testing.assert_array_equal(src, np.repeat(np.arange(len(pos)), k))
    np.testing.assert_array_equal(dst.reshape(len(pos), k), brute_neighbours(pos, k))


def test_nearest_neighbours_of_coincident_particles() -> None:
    pos = np.repeat(np.random.default_rng(1).uniform(size=(30, 2)), 4, axis=0)
    src, dst = analysis.neighbours.k_nearest(pos, 6)
    np.testing.assert_array_equal(dst.reshape(len(pos), 6), brute_neighbours(pos, 6))
    assert not np.any(src == dst)
    src, dst = analysis.neighbours.k_nearest(pos[:4], 6)       # fewer than k others
    assert len(src) == 12 and not np.any(src == dst)


def test_steinhardt_matches_brute_force_reference() -> None:
    rng = np.random.default_rng(2)
    pos = rng.uniform(0, 1, size=(400, 3))
    nb = brute_neighbours(pos, 12)
    for ll in (4, 6):
        q, q_global = brute_ql(pos, list(nb), ll)
        s = analysis.steinhardt(pos, 0.01, l=ll)
        np.testing.assert_allclose(s.per_particle, q, rtol=1e-12, atol=1e-13)
        assert s.mean == pytest.approx(q.mean(), rel=1e-12)
        assert s.global_order == pytest.approx(q_global, rel=1e-10)
    # cutoff neighbours
    r_max = 0.12
    d = np.linalg.norm(pos[:, None] - pos[None], axis=-1)
    np.fill_diagonal(d, np.inf)
    cut = [np.flatnonzero(row < r_max) for row in d]
    has = np.array([c.size > 0 for c in cut])
    q, _ = brute_ql(pos, [c if c.size else np.array([0]) for c in cut], 6)
    s = analysis.steinhardt(pos, 0.01, neighbours="cutoff", r_max=r_max)
    np.testing.assert_allclose(s.per_particle[has], q[has], rtol=1e-12, atol=1e-13)
    assert np.all(np.isnan(s.per_particle[~has]))


def test_hexatic_matches_brute_force_reference() -> None:
    rng = np.random.default_rng(4)
    pos = rng.uniform(0, 1, size=(500, 2))
    nb = brute_neighbours(pos, 6)
    v = pos[nb] - pos[:, None, :]
    psi = np.exp(6j * np.arctan2(v[..., 1], v[..., 0])).mean(axis=1)
    h = analysis.hexatic(pos, 0.01)
    np.testing.assert_allclose(h.psi6, psi, rtol=0, atol=1e-12)
    assert h.mean == pytest.approx(np.abs(psi).mean(), rel=1e-12)
    assert h.global_order == pytest.approx(abs(psi.mean()), rel=1e-12)


def test_agreement_with_freud() -> None:
    freud = pytest.importorskip("freud")
    rng = np.random.default_rng(7)
    # freud works in single precision: agreement to ~1e-4 is its round-off
    pos3 = rng.uniform(0, 1, size=(1500, 3))
    box3 = freud.box.Box.cube(10.0)                 # large: no periodic images
    system3 = (box3, (pos3 - 0.5).astype(np.float32))
    for ll in (4, 6):
        ref = freud.order.Steinhardt(ll)
        ref.compute(system3, neighbors={"num_neighbors": 12})
        s = analysis.steinhardt(pos3, 0.01, l=ll)
        np.testing.assert_allclose(s.per_particle, ref.particle_order, atol=5e-4)
        assert s.global_order == pytest.approx(float(ref.order), abs=5e-4)
    sl = freud.order.SolidLiquid(6, q_threshold=0.7, solid_threshold=7)
    sl.compute(system3, neighbors={"num_neighbors": 12})
    s = analysis.steinhardt(pos3, 0.01)
    assert np.mean(s.solid_bonds != sl.num_connections) < 0.005   # threshold round-off
    pos2 = rng.uniform(0, 1, size=(1500, 2))
    hx = freud.order.Hexatic(6)
    hx.compute((freud.box.Box.square(10.0), np.column_stack([pos2 - 0.5, np.zeros(1500)])),
               neighbors={"num_neighbors": 6})
    h = analysis.hexatic(pos2, 0.01)
    np.testing.assert_allclose(h.psi6, hx.particle_order, atol=2e-3)
    np.testing.assert_allclose(h.per_particle, np.abs(hx.particle_order), atol=2e-3)


def test_contacts_match_brute_force() -> None:
    rng = np.random.default_rng(8)
    n = 400
    pos = rng.uniform(0, 0.3, size=(n, 3))
    r = rng.uniform(0.01, 0.02, size=n)
    tol = 0.05
    c = analysis.contacts(pos, r, tolerance=tol)
    d = np.linalg.norm(pos[:, None] - pos[None], axis=-1)
    gap = d - (r[:, None] + r[None])
    touch = np.triu(gap <= tol * np.minimum(r[:, None], r[None]), 1)
    ref = np.argwhere(touch)
    np.testing.assert_array_equal(c.pairs, ref)
    np.testing.assert_allclose(c.gaps, gap[ref[:, 0], ref[:, 1]], rtol=1e-12, atol=1e-15)
    np.testing.assert_array_equal(c.per_particle, touch.sum(0) + touch.sum(1))
    assert c.mean == pytest.approx(2 * len(ref) / n)
    assert c.walls.sum() == 0 and c.wall_flags.shape == (n, 0)


def test_contact_primitives_match_brute_force() -> None:
    rng = np.random.default_rng(9)
    scene = small_scene(3)
    dom = scene.domain
    n = 600
    r = rng.uniform(0.01, 0.02, size=n)
    pos = rng.uniform(0, 1, size=(n, 3)) * np.array([dom.length, dom.width, dom.height])
    d = np.linalg.norm(pos[:, None] - pos[None], axis=-1)
    gap = d - (r[:, None] + r[None])
    for tol in (0.0, 0.05, -0.2):
        ref = np.argwhere(np.triu(gap <= tol * np.minimum(r[:, None], r[None]), 1))
        got = touching_pairs(pos, r, tol)
        assert got.dtype == np.int64 and got.shape == (len(ref), 2)
        np.testing.assert_array_equal(got, ref)
    walls = (np.sum(pos[:, :2] - r[:, None] <= 0.0)
             + np.sum(np.array([dom.length, dom.width]) - pos[:, :2] - r[:, None] <= 0.0)
             + np.sum(pos[:, 2] - r <= 0.0))
    assert walls > 0
    assert wall_touches(pos, r, dom) == walls
    assert wall_touches(pos, r, scene) == walls                 # a Scene works too
    m = len(touching_pairs(pos, r))
    assert m > 0
    assert contacts_per_particle(pos, r) == pytest.approx(2 * m / n)
    assert contacts_per_particle(pos, r, dom) == pytest.approx((2 * m + walls) / n)
    assert contacts_per_particle(np.zeros((0, 3)), np.zeros(0)) == 0.0


def test_contact_primitives_on_touching_discs() -> None:
    # exactly touching (gap 0) counts, a gap of 1e-9 r does not
    scene = pypack.Scene.from_dict({"domain": {"dimension": 2, "length": 2.0, "height": 1.0}})
    pos = np.array([[0.25, 0.25], [0.75, 0.25], [1.25 + 0.25e-9, 0.25], [1.75, 0.6]])
    np.testing.assert_array_equal(touching_pairs(pos, 0.25), [[0, 1]])
    np.testing.assert_array_equal(touching_pairs(pos, 0.25, 1e-8), [[0, 1], [1, 2]])
    # 0: x = 0 and the floor; 1, 2: the floor; 3: x = L
    assert wall_touches(pos, 0.25, scene.domain) == 5
    assert contacts_per_particle(pos, 0.25, scene.domain) == pytest.approx((2 + 5) / 4)
    assert contacts_per_particle(pos, 0.25) == pytest.approx(2 / 4)


def test_contact_functions_live_in_the_contacts_module() -> None:
    # the functions contacts() and fabric() hide their modules as attributes of the
    # package; from-imports (as at the top of this file) reach the modules' contents
    module = sys.modules["pypack.analysis.contacts"]
    assert module.touching_pairs is touching_pairs is analysis.touching_pairs
    assert module.wall_touches is wall_touches is analysis.wall_touches
    assert module.contacts_per_particle is contacts_per_particle
    assert analysis.contacts is module.contacts and callable(analysis.contacts)
    assert analysis.fabric is sys.modules["pypack.analysis.fabric"].fabric


# ---------------------------------------------------------------------------------------
# Contacts and coordination of a hand-built configuration
# ---------------------------------------------------------------------------------------


def test_coordination_of_a_hand_built_configuration() -> None:
    r = 0.1
    s = math.sqrt(3.0) * r
    eps = 0.5e-3 * r                              # a gap inside the 1e-3 r tolerance
    pos = np.array([
        [0.1, 0.1],                # 0: on the floor against the wall x = 0; touches 1, 3
        [0.3, 0.1],                # 1: on the floor; touches 0, 2, 3
        [0.5 + eps, 0.1],          # 2: on the floor; touches 1 across a small gap
        [0.2, 0.1 + s],            # 3: in the pocket on 0 and 1
        [0.8, 0.5],                # 4: alone
    ])
    radii = np.full(5, r)
    scene = pypack.Scene.from_dict({"domain": {"dimension": 2, "length": 1.0, "height": 1.0}})
    c = analysis.contacts(pos, radii, scene=scene)
    np.testing.assert_array_equal(c.pairs, [[0, 1], [0, 3], [1, 2], [1, 3]])
    np.testing.assert_array_equal(c.per_particle, [2, 3, 1, 2, 0])
    assert c.wall_names == ("x=0", "x=L", "floor")
    np.testing.assert_array_equal(c.walls, [2, 1, 1, 0, 0])     # 0: wall and floor
    np.testing.assert_allclose(c.normals[1], [0.5, math.sqrt(3) / 2], atol=1e-12)
    assert c.gaps[2] == pytest.approx(eps)

    co = analysis.coordination(pos, radii, scene=scene)
    assert co.mean == pytest.approx(8 / 5)
    assert co.mean_with_walls == pytest.approx((8 + 4) / 5)
    # fewer than 3 contacts, walls counted: 2 (1 + floor), 3 (2), 4 (0) are rattlers
    np.testing.assert_array_equal(co.rattlers, [False, False, True, True, True])
    assert co.n_rattlers == 3 and co.rattler_fraction == pytest.approx(0.6)
    assert co.mean_no_rattlers == pytest.approx(1.0)            # only 0-1 remains
    np.testing.assert_array_equal(co.distribution, [1, 1, 2, 1])
    # recursively: 0 and 1 keep 0-1 and their wall/floor contacts: 0 has 1 + 2 = 3, 1
    # has 1 + 1 = 2 -> removed, then 0 has 2 -> removed
    rec = analysis.coordination(pos, radii, scene=scene, recursive=True)
    assert rec.n_rattlers == 5 and math.isnan(rec.mean_no_rattlers)
    # a tighter tolerance loses the 1-2 contact; no walls without a scene
    tight = analysis.contacts(pos, radii, tolerance=1e-4)
    assert len(tight.pairs) == 3 and tight.walls.sum() == 0


def test_coordination_of_a_square_lattice_has_no_rattlers() -> None:
    g = np.stack(np.meshgrid(np.arange(6), np.arange(6), indexing="ij"), -1).reshape(-1, 2)
    pos = 0.1 + 0.2 * g.astype(float)
    scene = pypack.Scene.from_dict({"domain": {"dimension": 2, "length": 1.2, "height": 1.2}})
    co = analysis.coordination(pos, 0.1, scene=scene)
    assert co.mean == pytest.approx(2 * 60 / 36)
    assert co.n_rattlers == 0                     # top row: 3 contacts, corners: 2 + wall
    f = analysis.fabric(pos, 0.1)
    np.testing.assert_allclose(f.tensor, np.eye(2) / 2, atol=1e-12)
    assert f.anisotropy == pytest.approx(0.0, abs=1e-12)


def test_fabric_of_aligned_contacts() -> None:
    chain2 = np.column_stack([np.zeros(5), 0.2 * np.arange(5)])
    f2 = analysis.fabric(chain2, 0.1)
    np.testing.assert_allclose(f2.tensor, [[0, 0], [0, 1]], atol=1e-12)
    assert f2.anisotropy == pytest.approx(2.0)
    assert f2.n_contacts == 4
    chain3 = np.column_stack([np.zeros(5), np.zeros(5), 0.2 * np.arange(5)])
    f3 = analysis.fabric(chain3, 0.1)
    np.testing.assert_allclose(f3.deviator, np.diag([-1, -1, 2]) / 3, atol=1e-12)
    assert f3.anisotropy == pytest.approx(7.5)
    cubic = cubic_cell([[0, 0, 0]], 4, 0.2)
    np.testing.assert_allclose(analysis.fabric(cubic, 0.1).tensor, np.eye(3) / 3, atol=1e-12)


def test_fabric_with_walls() -> None:
    scene = pypack.Scene.from_dict({"domain": {"dimension": 2, "length": 1.0, "height": 1.0}})
    f = analysis.fabric(np.array([[0.1, 0.1]]), 0.1, scene=scene, walls=True)
    np.testing.assert_allclose(f.tensor, np.eye(2) / 2)           # wall x=0 and floor
    assert f.n_contacts == 2


# ---------------------------------------------------------------------------------------
# g(r) and profiles
# ---------------------------------------------------------------------------------------


@pytest.mark.parametrize("dim", [2, 3])
def test_rdf_of_an_ideal_gas_is_one(dim: int) -> None:
    rng = np.random.default_rng(dim)
    n = 5000 if dim == 2 else 20000
    pos = rng.uniform(0, 1, size=(n, dim))
    g = analysis.rdf(pos, 0.0, r_max=0.1, bins=20, box=[(0, 1)] * dim)
    assert g.n_reference == pytest.approx(n * 0.8**dim, rel=0.05)
    assert g.number_density == pytest.approx(n)             # number density, 1 / m^dim
    far = g.r > 0.03
    # the shells of all references overlap: their common error is the density
    # fluctuation of the reference region, ~1 / sqrt(n / 2), about 1 % here
    np.testing.assert_allclose(g.g[far], 1.0, atol=0.05)
    assert np.average(g.g[far], weights=g.r[far] ** (dim - 1)) == pytest.approx(1.0, abs=0.03)


def test_rdf_of_a_lattice_peaks_at_the_spacing() -> None:
    a = 0.02
    pos = triangular(30, a)
    g = analysis.rdf(pos, a / 2, r_max=1.5 * a, bins=30)
    assert g.r[np.argmax(g.g)] == pytest.approx(a, abs=g.edges[1])
    assert np.all(g.g[g.r < 0.9 * a] == 0.0)


def test_density_profile_reproduces_the_pack_density(scene2d: pypack.Scene) -> None:
    pack = pypack.generate(scene2d, seed=3)
    prof = analysis.density_profile(pack, z_range=(0.0, scene2d.domain.height))
    # docs/model.md §4, same cut; the profile starts at the floor, phi also counts the ~1e-3 r
    # overlaps into it
    assert prof.phi_overall == pytest.approx(pack.phi, rel=1e-4)
    assert prof.phi.max() <= 1.0 + 1e-9
    whole = analysis.density_profile(pack)
    area = float(np.sum(np.pi * pack.radii**2))
    width = np.diff(whole.edges)[0]
    assert np.sum(whole.phi) * width * scene2d.domain.length == pytest.approx(area, rel=1e-4)


def test_profiles_of_a_single_sphere() -> None:
    scene = pypack.Scene.from_dict({"domain": {"dimension": 3, "length": 1.0, "width": 0.5,
                                               "height": 1.0}})
    r = 0.1
    pos = np.array([[r, 0.25, 0.5]])              # touching the wall x = 0
    prof = analysis.density_profile(pos, r, scene=scene, width=0.01)
    vol = 4 / 3 * math.pi * r**3
    assert np.sum(prof.phi) * 0.01 * 0.5 == pytest.approx(vol, rel=1e-12)
    wall = analysis.wall_profile(pos, r, scene=scene, width=0.01)
    faces = 2 * 0.5 * 1.0 + 2 * 1.0 * 1.0          # x walls B H, y walls L H
    assert np.sum(wall.phi) * 0.01 * faces == pytest.approx(2 * vol, rel=1e-12)
    # nearest the wall x = 0 the first slab holds the cap of height 0.01
    cap = math.pi * 0.01**2 * (3 * r - 0.01) / 3
    assert wall.phi[0] * 0.01 * faces == pytest.approx(cap, rel=1e-12)
    assert wall.edges[-1] == pytest.approx(0.25)                  # min(L, B) / 2


def test_wall_profile_shows_the_wall_layer(scene2d: pypack.Scene) -> None:
    pack = pypack.generate(scene2d, seed=3)
    w = analysis.wall_profile(pack)
    d = 2 * float(pack.radii.mean())
    # discs touching the wall: dense near s = r, the gap behind them just past s = d
    assert w.phi[w.centres < 0.1 * d].mean() < w.phi[np.abs(w.centres - d / 2) < 0.1 * d].mean()
    assert 0.5 < w.phi_overall < 1.0


# ---------------------------------------------------------------------------------------
# Random packs against the literature
# ---------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def pack3d() -> pypack.Pack:
    """About 950 spheres, 10 diameters wide, in about a second."""
    scene = pypack.Scene.from_dict({
        "domain": {"dimension": 3, "length": 0.2, "width": 0.2, "height": 0.15},
        "particles": {"radius": 0.01}, "layers": {"thickness": 0.1, "density": 0.25},
        "dynamics": {"settle_time": 0.5}})
    return pypack.generate(scene, seed=1)


def interior(pack: pypack.Pack, margin: float) -> np.ndarray:
    x = pack.positions
    dom = pack.scene.domain
    keep = np.ones(len(x), dtype=bool)
    for axis, extent in enumerate(dom.lateral):
        keep &= (x[:, axis] > margin) & (x[:, axis] < extent - margin)
    z = x[:, -1]
    return keep & (z > margin) & (z < dom.height - margin)


def test_random_3d_pack_in_the_literature_range(pack3d: pypack.Pack) -> None:
    inner = interior(pack3d, 0.03)
    assert inner.sum() > 150
    s = analysis.steinhardt(pack3d)
    # amorphous: global Q6 near 0 (Torquato et al. 2000: Q6 -> 0 for random packings,
    # ~1/sqrt(N) here; fcc 0.575); local q6 of dense random packs ~0.35-0.40 (Klumov et
    # al. 2011), above the ideal gas (~0.28 with 12 neighbours) and below hcp (0.485)
    assert s.global_order < 0.1
    assert 0.33 < s.per_particle[inner].mean() < 0.45
    assert s.crystalline[inner].mean() < 0.1
    # frictional random sphere packs: Z between ~4 (loose, high friction) and 6
    # (frictionless RCP) (Silbert et al. 2002; Song, Wang & Makse 2008)
    c = analysis.coordination(pack3d)
    assert 4.0 < c.per_particle[inner].mean() < 6.5
    assert 4.0 < c.mean_no_rattlers < 6.5
    g = analysis.rdf(pack3d)
    d = 2 * float(pack3d.radii.mean())
    assert g.r[np.argmax(g.g)] == pytest.approx(d, rel=0.05)        # contact peak


def test_random_2d_pack_in_the_literature_range() -> None:
    scene = pypack.Scene.from_dict({
        "domain": {"dimension": 2, "length": 0.4, "height": 0.2},
        "particles": {"distribution": "gaussian", "mean": 0.01, "std": 0.003, "min": 0.005,
                      "max": 0.015},
        "layers": {"thickness": 0.1}, "dynamics": {"settle_time": 0.5}})
    pack = pypack.generate(scene, seed=1)
    inner = interior(pack, 0.04)
    h = analysis.hexatic(pack)
    # polydisperse discs do not crystallise: psi6 between the ideal gas (~0.37 with 6
    # neighbours) and a crystal (1), no global orientation
    assert 0.35 < h.per_particle[inner].mean() < 0.7
    assert h.global_order < 0.3
    # frictional discs: 3 (infinite friction) <= Z <= 4 (frictionless), Silbert 2010
    c = analysis.coordination(pack)
    assert 3.0 <= c.mean_no_rattlers <= 4.5


def test_pack_measures(scene2d: pypack.Scene, pack3d: pypack.Pack) -> None:
    m2 = pypack.analysis.measures.pack_measures(pypack.generate(scene2d, seed=1))
    assert set(m2) == {"coordination", "coordination_no_rattlers", "rattler_fraction",
                       "fabric_anisotropy", "psi6", "psi6_global", "crystalline_fraction"}
    m3 = pypack.analysis.measures.pack_measures(pack3d)
    assert {"q6", "q6_global"} <= set(m3) and "psi6" not in m3
    for m in (m2, m3):
        for value, units, long_name in m.values():
            assert isinstance(value, float) and math.isfinite(value)
            assert units == "1" and long_name
        assert 0.0 <= m["rattler_fraction"][0] <= 1.0
        assert m["coordination_no_rattlers"][0] >= m["coordination"][0] - 1.0


# ---------------------------------------------------------------------------------------
# Input handling
# ---------------------------------------------------------------------------------------


def test_input_errors() -> None:
    p2 = np.zeros((3, 2))
    p3 = np.zeros((3, 3))
    with pytest.raises(pypack.ParameterError, match="2D"):
        analysis.steinhardt(p2 + np.arange(3)[:, None], 0.1)
    with pytest.raises(pypack.ParameterError, match="2D packs"):
        analysis.hexatic(p3 + np.arange(3)[:, None], 0.1)
    with pytest.raises(pypack.ParameterError, match="shape"):
        analysis.contacts(np.zeros((3, 4)), 0.1)
    with pytest.raises(pypack.ParameterError, match="Pack"):
        analysis.contacts(p2)
    with pytest.raises(pypack.ParameterError, match="neighbours"):
        analysis.hexatic(p2 + np.arange(3)[:, None], 0.1, neighbours="voronoi")  # type: ignore[arg-type]
    with pytest.raises(pypack.ParameterError, match="r_max"):
        analysis.hexatic(p2, 0.1, neighbours="cutoff")
    with pytest.raises(pypack.ParameterError, match="domain"):
        analysis.wall_profile(p2, 0.1)
    scene3 = small_scene(3)
    with pytest.raises(pypack.ParameterError, match="3D"):
        analysis.contacts(p2, 0.1, scene=scene3)


# ---------------------------------------------------------------------------------------
# Periodic boxes: contacts and bonds across the seams
# ---------------------------------------------------------------------------------------


def periodic_domain(dim: int, length: float, width: float | None = None,
                    height: float = 1.0) -> Domain:
    d: dict[str, object] = {"dimension": dim, "length": length, "height": height,
                            "periodic": True}
    if dim == 3:
        d["width"] = width
    return pypack.Scene.from_dict({"domain": d}).domain


def test_a_pair_touching_across_the_seam_is_a_contact() -> None:
    r = 0.1
    pos = np.array([[0.04, r], [0.84 + 1e-5, r]])      # 1e-5 overlap across x = 0 = L
    dom = periodic_domain(2, 1.0)
    c = analysis.contacts(pos, r, scene=dom)
    np.testing.assert_array_equal(c.pairs, [[0, 1]])
    assert c.gaps[0] == pytest.approx(-1e-5, abs=1e-12)
    np.testing.assert_allclose(c.normals[0], [-1.0, 0.0], atol=1e-12)   # j's nearest image
    assert c.wall_names == ("floor",)
    np.testing.assert_array_equal(c.walls, [1, 1])          # the floor, no side walls
    assert wall_touches(pos, r, dom) == 2
    assert contacts_per_particle(pos, r, dom) == pytest.approx((2 + 2) / 2)
    np.testing.assert_array_equal(touching_pairs(pos, r, period=[1.0, 0.0]), [[0, 1]])
    f = analysis.fabric(pos, r, scene=dom, walls=True)       # (-1, 0) and two (0, -1)
    np.testing.assert_allclose(f.tensor, np.diag([1 / 3, 2 / 3]), atol=1e-12)
    # the same discs in a box with walls: no pair, particle 0 touches x = 0 and the floor
    box = pypack.Scene.from_dict({"domain": {"dimension": 2, "length": 1.0,
                                             "height": 1.0}}).domain
    cb = analysis.contacts(pos, r, scene=box)
    assert len(cb.pairs) == 0 and cb.walls.tolist() == [2, 1]
    # 3D: across the corner x = 0 = L, y = 0 = B, distance sqrt(2) 0.12 < 2 r
    p3 = np.array([[0.06, 0.06, r], [0.94, 0.74, r], [0.5, 0.4, 0.5]])
    d3 = periodic_domain(3, 1.0, 0.8)
    c3 = analysis.contacts(p3, r, scene=d3)
    np.testing.assert_array_equal(c3.pairs, [[0, 1]])
    assert c3.gaps[0] == pytest.approx(math.sqrt(2) * 0.12 - 2 * r, rel=1e-12)
    np.testing.assert_allclose(c3.normals[0], [-1 / math.sqrt(2), -1 / math.sqrt(2), 0])
    assert c3.wall_names == ("floor",) and c3.walls.tolist() == [1, 1, 0]
    assert wall_touches(p3, r, d3) == 2


def square_layer(n: int, m: int, a: float) -> np.ndarray:
    g = np.stack(np.meshgrid(np.arange(n), np.arange(m), indexing="ij"), -1).reshape(-1, 2)
    return a * g.astype(float)


def triangular_layer(n: int, m: int, a: float) -> np.ndarray:
    """n columns x m rows (m even: the patch repeats with periods n a, m a sqrt(3) / 2)."""
    i, j = (g.ravel() for g in np.meshgrid(np.arange(n), np.arange(m), indexing="ij"))
    return np.column_stack([a * (i + 0.5 * (j % 2)), a * j * math.sqrt(3) / 2])


@pytest.mark.parametrize(("lattice", "z"), [("square", 4), ("triangular", 6)])
def test_coordination_of_a_periodic_monolayer_is_exact(lattice: str, z: int) -> None:
    # one layer on the floor filling the periods exactly: every sphere has z neighbours
    # (no surface) and the floor; shifted off [0, L) to check the wrapping; overlaps of
    # 1e-9 r so that the rounding of the shifted positions cannot open a contact
    r = 0.05
    a = 2 * r * (1 - 1e-9)
    n, m = 5, 6
    if lattice == "square":
        xy, period = square_layer(n, m, a), (n * a, m * a)
    else:
        xy, period = triangular_layer(n, m, a), (n * a, m * a * math.sqrt(3) / 2)
    xy = xy - np.array([0.31, -0.17])
    pos = np.column_stack([xy, np.full(len(xy), r)])
    dom = periodic_domain(3, *period)
    co = analysis.coordination(pos, r, scene=dom)
    np.testing.assert_array_equal(co.per_particle, z)
    np.testing.assert_array_equal(co.walls, 1)
    assert co.mean == z and co.n_rattlers == 0
    assert co.mean_with_walls == pytest.approx(z + 1)
    assert contacts_per_particle(pos, r, dom) == pytest.approx(z + 1)
    f = analysis.fabric(pos, r, scene=dom)                  # in-plane and isotropic
    np.testing.assert_allclose(f.tensor, np.diag([0.5, 0.5, 0.0]), atol=1e-12)
    # 2D, periodic in both axes (explicit periods): the same counts
    pairs = touching_pairs(xy, r, 1e-9, period=period)
    np.testing.assert_array_equal(np.bincount(pairs.ravel(), minlength=len(xy)), z)
    # without the periods the seam particles lose their neighbours across it
    assert analysis.coordination(pos, r).mean < z


def test_psi6_of_a_periodic_hexagonal_patch_is_one() -> None:
    a = 0.02
    n, m = 8, 6
    pos = triangular_layer(n, m, a) + np.array([0.0, a / 2])
    period = [n * a, m * a * math.sqrt(3) / 2]
    for rule in ("nearest", "cutoff"):
        h = analysis.hexatic(pos, a / 2, neighbours=rule, r_max=1.2 * a,  # type: ignore[arg-type]
                             period=period)
        np.testing.assert_allclose(h.per_particle, 1.0, atol=1e-12)
        np.testing.assert_array_equal(h.n_neighbours, 6)
        assert h.global_order == pytest.approx(1.0, abs=1e-12)
    open_ = analysis.hexatic(pos, a / 2)
    assert open_.per_particle.min() < 0.9                   # the edges, without periods
    # a 2D periodic box (x periodic, the floor below): with the contacts as neighbours
    # every disc, across the seam and at the top and bottom rows, has psi6 = 1
    dom = periodic_domain(2, period[0])
    hc = analysis.hexatic(pos, a / 2, neighbours="contacts", scene=dom)
    np.testing.assert_allclose(hc.per_particle, 1.0, atol=1e-12)
    rows = np.round(pos[:, 1] / (a * math.sqrt(3) / 2) - 0.5 / math.sqrt(3)).astype(int)
    np.testing.assert_array_equal(hc.n_neighbours[(rows > 0) & (rows < m - 1)], 6)
    # the k nearest along the periodic x axis: every row but the top and bottom is exact
    hn = analysis.hexatic(pos, a / 2, scene=dom)
    np.testing.assert_allclose(hn.per_particle[(rows > 0) & (rows < m - 1)], 1.0, atol=1e-12)


def test_steinhardt_of_a_periodic_fcc_crystal() -> None:
    n = 3
    pos = fcc(n) + 0.1                                  # cubic cell a = 1, 4 n^3 spheres
    s = analysis.steinhardt(pos, 0.3, l=6, period=[n, n, n])
    np.testing.assert_allclose(s.per_particle, 0.57452, atol=5e-5)
    assert s.crystalline.all() and np.all(s.solid_bonds == 12)
    # a periodic box (x, y periodic, z open): the layers with full shells are exact
    dom = periodic_domain(3, n, n, height=float(n))
    sd = analysis.steinhardt(pos, 0.3, l=6, scene=dom)
    z = pos[:, 2] - 0.1
    inner = (z > 0.6) & (z < n - 1.1)
    assert inner.sum() == 4 * n * n
    np.testing.assert_allclose(sd.per_particle[inner], 0.57452, atol=5e-5)
    assert sd.mean < 0.57452 - 1e-3                     # the open faces in z differ


def brute_rdf_hist(pos: np.ndarray, period: np.ndarray, edges: np.ndarray,
                   ref: np.ndarray) -> np.ndarray:
    vec = pos[None] - pos[:, None]
    vec -= np.where(period > 0, period, 1) * np.round(vec / np.where(period > 0, period, 1)) \
        * (period > 0)
    d = np.linalg.norm(vec, axis=-1)
    np.fill_diagonal(d, np.inf)
    return np.histogram(d[ref].ravel(), bins=edges)[0].astype(float)


def test_rdf_of_a_periodic_box_matches_brute_force() -> None:
    rng = np.random.default_rng(21)
    length, height, n = 2.0, 1.0, 1500
    pos = rng.uniform(0, 1, size=(n, 2)) * [length, height]
    dom = periodic_domain(2, length, height=height)
    g = analysis.rdf(pos, 0.0, r_max=0.2, bins=10, scene=dom)
    ref = (pos[:, 1] >= 0.2) & (pos[:, 1] <= height - 0.2)   # only y needs a guard zone
    assert g.n_reference == ref.sum() and g.n_particles == n
    hist = brute_rdf_hist(pos, np.array([length, 0.0]), g.edges, ref)
    rho = n / (length * height)
    shell = math.pi * np.diff(g.edges**2)
    np.testing.assert_allclose(g.g, hist / (ref.sum() * rho * shell), rtol=1e-12)
    np.testing.assert_allclose(g.g[g.r > 0.05], 1.0, atol=0.12)           # an ideal gas
    with pytest.raises(pypack.ParameterError, match="half a period"):
        analysis.rdf(pos, 0.0, r_max=1.2, box=[(0, 2.0), (-2.0, 3.0)], scene=dom)


def test_profiles_of_a_periodic_box() -> None:
    dom = periodic_domain(3, 1.0, 0.5)
    r = 0.1
    pos = np.array([[0.02, 0.48, 0.3]])                     # across both seams
    prof = analysis.density_profile(pos, r, scene=dom, width=0.01)
    assert np.sum(prof.phi) * 0.01 * 0.5 == pytest.approx(4 / 3 * math.pi * r**3, rel=1e-12)
    with pytest.raises(pypack.ParameterError, match="periodic"):
        analysis.wall_profile(pos, r, scene=dom)


# ---------------------------------------------------------------------------------------
# Cylinders: the curved wall and the radial profile
# ---------------------------------------------------------------------------------------


def cylinder_domain(radius: float = 1.0, height: float = 1.0) -> Domain:
    return pypack.Scene.from_dict({"domain": {"dimension": 3, "shape": "cylinder",
                                              "radius": radius, "height": height}}).domain


def test_wall_touches_in_a_cylinder() -> None:
    big_r, r = 1.0, 0.1
    c45 = math.sqrt(0.5)
    pos = np.array([
        [0.9, 0.0, 0.5],                 # 0: rho + r = R, just meets the wall
        [0.0, -(0.9 - 1e-6), 0.5],       # 1: a gap of 1e-6 (1e-5 r) to the wall
        [0.95 * c45, 0.95 * c45, r],     # 2: overlaps the wall by 0.05, on the floor
        [0.0, 0.0, r],                   # 3: the floor only
        [-0.5, -0.5, 0.5],               # 4: nothing (a box would see x < 0, y < 0)
        [0.5, 0.0, 0.5],                 # 5: nothing
    ])
    dom = cylinder_domain(big_r)
    assert wall_touches(pos, r, dom) == 4                   # 0; 2 twice; 3
    assert contacts_per_particle(pos, r, dom) == pytest.approx(4 / 6)
    c = analysis.contacts(pos, r, scene=dom)                # tolerance 1e-3 r: 1 too
    assert c.wall_names == ("r=R", "floor")
    np.testing.assert_array_equal(c.wall_flags, [[1, 0], [1, 0], [1, 1], [0, 1], [0, 0],
                                                 [0, 0]])
    assert analysis.contacts(pos, r, scene=dom, tolerance=1e-6).walls.tolist() == [
        1, 0, 2, 1, 0, 0]
    # wall normals are radial: (1, 0, 0), (0, -1, 0), (c45, c45, 0), floor (0, 0, -1)
    f = analysis.fabric(pos[:3], r, scene=dom, walls=True)
    normals = np.array([[1, 0, 0], [0, -1, 0], [c45, c45, 0], [0, 0, -1]])
    np.testing.assert_allclose(f.tensor, normals.T @ normals / 4, atol=1e-12)
    assert f.n_contacts == 4


def test_sphere_in_a_coaxial_cylinder_against_closed_forms() -> None:
    from pypack.analysis.radial import sphere_in_cylinder
    r = np.full(7, 0.3)
    a = np.array([0.0, 0.05, 0.1, 0.2, 0.29, 0.3, 0.5])
    # centred: the sphere less the napkin ring outside radius a
    ring = 4 / 3 * math.pi * np.maximum(r**2 - a**2, 0.0) ** 1.5
    np.testing.assert_allclose(sphere_in_cylinder(0.0 * r, r, a),
                               4 / 3 * math.pi * r**3 - ring, rtol=1e-12, atol=1e-15)
    # wholly inside or wholly outside
    np.testing.assert_allclose(sphere_in_cylinder([0.4, 0.9], 0.3, [0.7, 0.6]),
                               [4 / 3 * math.pi * 0.027, 0.0], rtol=1e-13, atol=1e-16)


def test_sphere_in_a_cylinder_against_monte_carlo() -> None:
    from pypack.analysis.radial import sphere_in_cylinder
    rng = np.random.default_rng(23)
    u = rng.uniform(-1, 1, size=(300_000, 3))
    u = u[np.sum(u * u, axis=1) <= 1.0]                     # uniform in the unit ball
    for d, a in [(0.3, 0.5), (1.2, 1.0), (0.5, 0.2), (1.0, 1.0), (2.0, 2.5), (0.1, 1.05)]:
        frac = float(np.mean(np.hypot(u[:, 0] + d, u[:, 1]) < a))
        sigma = math.sqrt(frac * (1 - frac) / len(u)) + 1e-12
        got = float(sphere_in_cylinder(d, 1.0, a)) / (4 / 3 * math.pi)
        assert abs(got - frac) < 4 * sigma + 1e-9, (d, a, got, frac)


def test_radial_profile_of_a_uniform_random_configuration() -> None:
    # overlapping spheres with centres uniform in a cylinder reaching past the wall; the
    # solid fraction of each shell (sum of the spheres' parts) against brute-force Monte
    # Carlo: the mean number of spheres covering random points of the shell
    rng = np.random.default_rng(29)
    big_r, height, n = 1.0, 1.0, 400
    radii = rng.choice([0.06, 0.1], size=n)
    rho = (big_r + 0.1) * np.sqrt(rng.uniform(size=n))
    ang = rng.uniform(0, 2 * math.pi, size=n)
    pos = np.column_stack([rho * np.cos(ang), rho * np.sin(ang),
                           rng.uniform(0.1, height - 0.1, size=n)])
    dom = cylinder_domain(big_r, height)
    prof = analysis.wall_profile(pos, radii, scene=dom, width=0.1)
    assert prof.edges[-1] == pytest.approx(big_r) and prof.coordinate == "wall distance"
    m = 300_000
    pts = np.column_stack([big_r * np.sqrt(rng.uniform(size=m)),
                           rng.uniform(0, 2 * math.pi, size=m), rng.uniform(0, height, m)])
    pts = np.column_stack([pts[:, 0] * np.cos(pts[:, 1]), pts[:, 0] * np.sin(pts[:, 1]),
                           pts[:, 2]])
    cover = np.zeros(m)
    for rad in (0.06, 0.1):
        tree = pypack.analysis.neighbours.cKDTree(pos[radii == rad])
        cover += tree.query_ball_point(pts, rad, return_length=True)
    shell = np.minimum(((big_r - np.hypot(pts[:, 0], pts[:, 1])) / 0.1).astype(int), 9)
    for k in range(10):
        c = cover[shell == k]
        sigma = c.std() / math.sqrt(c.size)
        assert abs(prof.phi[k] - c.mean()) < 4 * sigma + 1e-3, (k, prof.phi[k], c.mean())
    assert prof.phi_overall == pytest.approx(cover.mean(), abs=4 * cover.std() / math.sqrt(m))
    # the parts add up: every sphere counts whole once it is inside [0, R] of the wall
    inside = np.hypot(pos[:, 0], pos[:, 1]) + radii <= big_r
    whole = analysis.wall_profile(pos[inside], radii[inside], scene=dom, width=0.1)
    shells = math.pi * ((big_r - whole.edges[:-1]) ** 2 - (big_r - whole.edges[1:]) ** 2)
    assert np.sum(whole.phi * shells * height) == pytest.approx(
        np.sum(4 / 3 * math.pi * radii[inside] ** 3), rel=1e-9)


def test_vertical_profile_and_rdf_of_a_cylinder() -> None:
    dom = cylinder_domain(0.5)
    r = 0.1
    prof = analysis.density_profile(np.array([[0.3, -0.2, 0.4]]), r, scene=dom, width=0.01)
    area = math.pi * 0.25                                   # the disc's, pi R^2
    assert np.sum(prof.phi) * 0.01 * area == pytest.approx(4 / 3 * math.pi * r**3, rel=1e-12)
    rng = np.random.default_rng(31)
    pos = np.column_stack([rng.uniform(-0.5, 0.5, (6000, 2)), rng.uniform(0, 1, 6000)])
    pos = pos[np.hypot(pos[:, 0], pos[:, 1]) < 0.5]
    g = analysis.rdf(pos, 0.0, r_max=0.1, bins=5, scene=dom)
    half = 0.5 / math.sqrt(2)                               # the inscribed square
    assert g.box == ((-half, half), (-half, half), (0.0, 1.0))
    box = np.all(np.abs(pos[:, :2]) <= half, axis=1)
    assert g.n_particles == box.sum()
    np.testing.assert_allclose(g.g, 1.0, atol=0.15)
