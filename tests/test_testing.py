"""The reference drivers of pypack.testing checked against independent numbers.

The collision driver against Hertz's exact contact time and maximum overlap (closed
form, with the exact constant 2 sqrt(pi) Gamma(7/5) / Gamma(9/10) (15/16)^(2/5)), its
ODE reference against a fixed-step RK4 integration written here; the energy against
hand-built overlaps with the formula written out here; the brute-force searches and the
pack checks against hand-made cases.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest

import pypack
from pypack.testing.checks import (
    brute_force_pairs,
    check_pack,
    elastic_energy,
    kinetic_energy,
    max_pair_overlap,
    pack_problems,
    pair_overlaps,
    scene_periods,
    total_energy,
    wall_gaps,
)
from pypack.testing.collision import (
    HERTZ_CONSTANT,
    effective,
    energy_ratio,
    head_on,
    hertz_time,
    reference,
)

R, RHO, YOUNG, POISSON = 0.01, 1000.0, 1.0e8, 0.25
MASS = RHO * 4.0 / 3.0 * math.pi * R**3
E_PAIR = YOUNG / (2.0 * (1.0 - POISSON**2))
#: Hertz's exact contact-time constant (2.86827; the paper's eq. 23 rounds it to 2.87).
HERTZ_C = 2.0 * math.sqrt(math.pi) * math.gamma(1.4) / math.gamma(0.9) * (15.0 / 16.0) ** 0.4


def hertz_exact(mstar: float, rstar: float, estar: float, v: float) -> float:
    return HERTZ_C * (mstar**2 / (rstar * estar**2 * v)) ** 0.2


def hertz_max_overlap(mstar: float, rstar: float, estar: float, v: float) -> float:
    """delta_max with (1/2) m* v^2 = (8/15) E* sqrt(r*) delta_max^(5/2)."""
    return (15.0 * mstar * v**2 / (16.0 * estar * math.sqrt(rstar))) ** 0.4


def collision_scene(dim: int, dt: float, *, xi: float = 0.0, **extra: Any) -> pypack.Scene:
    domain: dict[str, Any] = {"dimension": dim, "length": 0.3, "height": 0.5}
    if dim == 3:
        domain["width"] = 0.2
    return pypack.Scene.from_dict({
        "domain": domain,
        "particles": {"radius": R, "density": RHO},
        "material": {"young": YOUNG, "poisson": POISSON, "damping": xi, "friction": 0.0,
                     **extra},
        "forces": {"gravity": 0.0, "drag": 0.0},
        "dynamics": {"dt": dt, "rotations": False},
    })


# --------------------------------------------------------------------------------------
# Collision driver
# --------------------------------------------------------------------------------------

@pytest.mark.parametrize("dim", [2, 3])
def test_pair_collision_matches_hertz_contact_time_and_overlap(dim: int) -> None:
    """Two spheres at 1 m/s, xi = 0, dt = t_c/200: contact time within 1e-4 of Hertz's
    exact t_c (m* = m/2, r* = r/2), e = 1 within 1e-4, max overlap delta_max / r within
    1e-3; the surfaces meet 2.25 steps after the start; the run has
    ceil((gap / v + after) / dt) steps and nothing moves off the x axis."""
    v = 1.0
    tc = hertz_exact(MASS / 2.0, R / 2.0, E_PAIR, v)
    dt = tc / 200.0
    c = head_on(collision_scene(dim, dt), v, phase=0.25, after=2.0 * tc)
    assert c.separated
    assert c.dt == dt
    assert c.gap == pytest.approx(2.25 * v * dt, rel=1e-12)
    assert c.steps == math.ceil((c.gap / v + 2.0 * tc) / dt)
    assert c.contact_time == pytest.approx(tc, rel=1e-4)
    assert c.restitution == pytest.approx(1.0, abs=1e-4)
    dmax = hertz_max_overlap(MASS / 2.0, R / 2.0, E_PAIR, v)
    assert c.max_overlap == pytest.approx(dmax / R, rel=1e-3)
    assert np.all(c.state.velocities[:, 1:] == 0.0)
    assert np.all(c.state.positions[:, 1:] == c.state.positions[0, 1:])


@pytest.mark.parametrize(("dim", "wall"), [(3, 0), (3, 1), (3, 2), (2, 0), (2, 1)])
def test_wall_collision_matches_hertz_on_every_wall(dim: int, wall: int) -> None:
    """One sphere on the floor or on the far lateral wall (x = L = 0.3 m, y = B = 0.2 m)
    at 0.5 m/s: contact time within 1e-4 of Hertz's with m* = m, r* = r, e = 1 within
    1e-4, and the sphere rebounds from the wall it was sent to."""
    v = 0.5
    tc = hertz_exact(MASS, R, E_PAIR, v)
    c = head_on(collision_scene(dim, tc / 200.0), v, wall=wall)
    assert c.separated
    assert c.contact_time == pytest.approx(tc, rel=1e-4)
    assert c.restitution == pytest.approx(1.0, abs=1e-4)
    extent = (0.3, 0.2, 0.5)[wall] if dim == 3 else (0.3, 0.5)[wall]
    pos, vel = c.state.positions[0, wall], c.state.velocities[0, wall]
    if wall == dim - 1:
        assert vel == pytest.approx(v, rel=1e-4) and pos > R
    else:
        assert vel == pytest.approx(-v, rel=1e-4) and pos < extent - R


def test_wall_collision_uses_the_wall_material() -> None:
    """Floor of E_w = 3e8 Pa, nu_w = 0.3: Hertz's time with
    E* = E E_w / (E_w (1 - nu^2) + E (1 - nu_w^2)), within 1e-4."""
    ew, nuw, v = 3.0e8, 0.3, 1.0
    estar = YOUNG * ew / (ew * (1.0 - POISSON**2) + YOUNG * (1.0 - nuw**2))
    tc = hertz_exact(MASS, R, estar, v)
    scene = collision_scene(3, tc / 200.0, wall_young=ew, wall_poisson=nuw)
    c = head_on(scene, v, wall=2, gap=1e-4)
    assert c.gap == 1e-4
    assert c.contact_time == pytest.approx(tc, rel=1e-4)


def test_collision_cut_short_is_not_separated() -> None:
    """Stopped at 0.3 t_c after the touch, the spheres still overlap: separated is
    False and the contact time NaN; the restitution is the (negative) approach speed
    ratio at that moment."""
    tc = hertz_exact(MASS / 2.0, R / 2.0, E_PAIR, 1.0)
    c = head_on(collision_scene(3, tc / 200.0), 1.0, after=0.3 * tc)
    assert not c.separated
    assert math.isnan(c.contact_time)
    assert -1.0 < c.restitution < 0.0


def test_collision_refuses_a_lateral_wall_without_walls() -> None:
    """A cylinder or a periodic box has no plane lateral wall to hit."""
    cyl = pypack.Scene.from_dict({"domain": {"dimension": 3, "shape": "cylinder",
                                             "radius": 0.2, "height": 0.5},
                                  "forces": {"gravity": 0.0, "drag": 0.0}})
    periodic = collision_scene(2, 1e-6).replace(**{"domain.periodic": True})
    for scene in (cyl, periodic):
        with pytest.raises(pypack.ParameterError, match="lateral wall"):
            head_on(scene, 1.0, wall=0)


@pytest.mark.parametrize("change", [{"forces.gravity": 9.81}, {"forces.drag": 0.01},
                                    {"forces.nearfield": {"alpha1": 1e-6, "beta1": 2.0,
                                                          "cutoff": 0.03}}])
def test_collision_refuses_forces_outside_the_contact(change: dict[str, Any]) -> None:
    scene = collision_scene(3, 1e-6).replace(**change)
    with pytest.raises(pypack.ParameterError, match="free flight"):
        head_on(scene, 1.0)


def test_effective_values_and_hertz_times_by_hand() -> None:
    """Pair: m* = m/2, r* = r/2, E* = E / (2 (1 - nu^2)); wall of E_w = 3e8 Pa, nu_w = 0.3:
    m* = m, r* = r, E* = E E_w / (E_w (1 - nu^2) + E (1 - nu_w^2)). eq. 23 has the
    constant 2.87, the exact time 2.86827."""
    scene = collision_scene(3, 1e-6, wall_young=3.0e8, wall_poisson=0.3)
    e_wall = YOUNG * 3.0e8 / (3.0e8 * (1.0 - POISSON**2) + YOUNG * (1.0 - 0.3**2))
    assert effective(scene) == pytest.approx((MASS / 2.0, R / 2.0, E_PAIR), rel=1e-12)
    assert effective(scene, wall=True) == pytest.approx((MASS, R, e_wall), rel=1e-12)
    assert HERTZ_CONSTANT == pytest.approx(HERTZ_C, rel=1e-15)
    assert HERTZ_CONSTANT == pytest.approx(2.86827, abs=5e-6)
    pair = (MASS**2 / 4.0 / (R / 2.0 * E_PAIR**2 * 2.0)) ** 0.2
    assert hertz_time(scene, 2.0) == pytest.approx(2.87 * pair, rel=1e-12)
    assert hertz_time(scene, 2.0, exact=True) == pytest.approx(HERTZ_C * pair, rel=1e-12)
    wall = (MASS**2 / (R * e_wall**2 * 2.0)) ** 0.2
    assert hertz_time(scene, 2.0, wall=True) == pytest.approx(2.87 * wall, rel=1e-12)
    r2 = 2.0 * R
    m2 = 8.0 * MASS
    assert hertz_time(scene, 2.0, radius=r2) == pytest.approx(
        2.87 * (m2**2 / 4.0 / (r2 / 2.0 * E_PAIR**2 * 2.0)) ** 0.2, rel=1e-12)


def rk4_contact(xi: float, h: float = 1e-3) -> tuple[float, float]:
    """Contact time and restitution of the scaled damped Hertz law
    s'' = -max(0, s^1.5 + C s^0.25 s'), C = 2 xi sqrt(3/2), s(0) = 0, s'(0) = 1 (delta in
    units of L = (m* v^2 / k)^(2/5), k = (4/3) E* sqrt(r*), time in L / v), by classical
    RK4 at a fixed step h and a linear interpolation of the exit."""
    c = 2.0 * xi * math.sqrt(1.5)

    def f(s: float, u: float) -> tuple[float, float]:
        d = max(s, 0.0)
        return u, -max(0.0, d**1.5 + c * d**0.25 * u)

    s, u, t = 0.0, 1.0, 0.0
    while True:
        k1 = f(s, u)
        k2 = f(s + h / 2 * k1[0], u + h / 2 * k1[1])
        k3 = f(s + h / 2 * k2[0], u + h / 2 * k2[1])
        k4 = f(s + h * k3[0], u + h * k3[1])
        s1 = s + h / 6 * (k1[0] + 2 * k2[0] + 2 * k3[0] + k4[0])
        u1 = u + h / 6 * (k1[1] + 2 * k2[1] + 2 * k3[1] + k4[1])
        if t > 0.5 and s1 < 0.0:
            frac = s / (s - s1)
            return t + frac * h, -(u + frac * (u1 - u))
        s, u, t = s1, u1, t + h


@pytest.mark.parametrize(("xi", "wall"), [(0.0, False), (0.2, False), (0.5, True)])
def test_reference_matches_rk4_and_hertz(xi: float, wall: bool) -> None:
    """reference() (scipy DOP853) against the RK4 of the scaled law: contact time and e
    within 1e-4; undamped, against Hertz's exact time and e = 1 within 1e-9."""
    scene = collision_scene(3, 1e-6, xi=xi)
    v = 0.7
    mstar, rstar, estar = (MASS, R, E_PAIR) if wall else (MASS / 2.0, R / 2.0, E_PAIR)
    length = (mstar * v**2 / (4.0 / 3.0 * estar * math.sqrt(rstar))) ** 0.4
    t_ref, e_ref = reference(scene, v, wall=wall)
    tau, e = rk4_contact(xi)
    assert t_ref == pytest.approx(tau * length / v, rel=1e-4)
    assert e_ref == pytest.approx(e, rel=1e-4)
    if xi == 0.0:
        assert t_ref == pytest.approx(hertz_exact(mstar, rstar, estar, v), rel=1e-9)
        assert e_ref == pytest.approx(1.0, abs=1e-9)


def test_energy_ratio_of_the_integrators() -> None:
    """Undamped pair over 8 contact phases at dt = t_c/50: Algorithm 2 keeps e^2 within
    1e-3 of 1, forward Euler gains more than 5% per collision; at dt = 4 t_c the overlap
    guard stops the core and the ratio is inf."""
    tc = hertz_exact(MASS / 2.0, R / 2.0, E_PAIR, 1.0)
    scene = collision_scene(3, tc / 50.0)
    assert energy_ratio(scene, 1.0, phases=8) == pytest.approx(1.0, abs=1e-3)
    euler = scene.replace(**{"dynamics.integrator": "forward-euler"})
    assert energy_ratio(euler, 1.0, phases=8) > 1.05
    assert energy_ratio(scene.replace(**{"dynamics.dt": 4.0 * tc}), 1.0, phases=2) == math.inf


# --------------------------------------------------------------------------------------
# Energy
# --------------------------------------------------------------------------------------

def energy_scene(dim: int) -> pypack.Scene:
    domain: dict[str, Any] = {"dimension": dim, "length": 1.0, "height": 1.0}
    if dim == 3:
        domain["width"] = 0.8
    return pypack.Scene.from_dict({
        "domain": domain, "particles": {"density": RHO},
        "material": {"young": YOUNG, "poisson": POISSON, "wall_young": 3.0e8,
                     "wall_poisson": 0.3},
        "forces": {"gravity": 9.81}})


def test_total_energy_of_hand_built_overlaps_3d() -> None:
    """Two spheres (r = 0.01, 0.02 m) overlapping by 1e-4 m, one pressed 2e-4 m into the
    floor, one 3e-4 m into the wall y = B = 0.8 m, all moving and spinning: total energy
    = sum (1/2 m v^2 + 1/5 m r^2 w^2 + m g z) + (8/15) E* sqrt(r*) delta^(5/2) per contact
    (pair: r* = r1 r2 / (r1 + r2), E* of the particles; walls: r* = r, the walls' E*)."""
    r = np.array([0.01, 0.02, 0.01, 0.015])
    x = np.array([[0.3, 0.4, 0.5], [0.3 + 0.03 - 1e-4, 0.4, 0.5],
                  [0.7, 0.4, 0.01 - 2e-4], [0.5, 0.8 - 0.015 + 3e-4, 0.6]])
    v = np.array([[0.1, -0.2, 0.3], [0.0, 0.5, 0.0], [-0.4, 0.0, 0.1], [0.2, 0.2, 0.2]])
    w = np.array([[1.0, 2.0, 3.0], [0.0, 0.0, -4.0], [5.0, 0.0, 0.0], [1.0, 1.0, 1.0]])
    m = RHO * 4.0 / 3.0 * math.pi * r**3
    e_pair = YOUNG / (2.0 * (1.0 - POISSON**2))
    e_wall = YOUNG * 3.0e8 / (3.0e8 * (1.0 - POISSON**2) + YOUNG * (1.0 - 0.3**2))
    elastic = (8.0 / 15.0 * e_pair * math.sqrt(0.01 * 0.02 / 0.03) * 1e-4**2.5
               + 8.0 / 15.0 * e_wall * (math.sqrt(0.01) * 2e-4**2.5
                                        + math.sqrt(0.015) * 3e-4**2.5))
    kinetic = sum(0.5 * m[k] * v[k] @ v[k] + 0.2 * m[k] * r[k]**2 * w[k] @ w[k]
                  for k in range(4))
    potential = sum(m[k] * 9.81 * x[k, 2] for k in range(4))
    scene = energy_scene(3)
    assert elastic_energy(x, r, scene) == pytest.approx(elastic, rel=1e-9)
    assert kinetic_energy(v, r, scene, w) == pytest.approx(kinetic, rel=1e-12)
    assert total_energy(x, v, r, scene, w) == pytest.approx(kinetic + potential + elastic,
                                                            rel=1e-12)
    assert total_energy(x, v, r, scene) == pytest.approx(
        kinetic + potential + elastic - sum(0.2 * m[k] * r[k]**2 * w[k] @ w[k]
                                            for k in range(4)), rel=1e-12)


def test_total_energy_of_hand_built_overlaps_2d() -> None:
    """Two equal discs overlapping by 5e-5 m, one of them 1e-4 m into the wall x = 0,
    spins (N,): the same formula with sphere masses (docs/model.md §2)."""
    r = np.array([0.01, 0.01])
    x = np.array([[0.01 - 1e-4, 0.5], [0.01 - 1e-4 + 0.02 - 5e-5, 0.5]])
    v = np.array([[0.1, 0.0], [0.0, -0.3]])
    w = np.array([2.0, -7.0])
    m = RHO * 4.0 / 3.0 * math.pi * 0.01**3
    e_pair = YOUNG / (2.0 * (1.0 - POISSON**2))
    e_wall = YOUNG * 3.0e8 / (3.0e8 * (1.0 - POISSON**2) + YOUNG * (1.0 - 0.3**2))
    expected = (0.5 * m * (0.01 + 0.09) + 0.2 * m * 1e-4 * (4.0 + 49.0) + m * 9.81 * 1.0
                + 8.0 / 15.0 * e_pair * math.sqrt(0.005) * 5e-5**2.5
                + 8.0 / 15.0 * e_wall * math.sqrt(0.01) * 1e-4**2.5)
    assert total_energy(x, v, r, energy_scene(2), w) == pytest.approx(expected, rel=1e-9)


# --------------------------------------------------------------------------------------
# Brute-force pairs and overlaps
# --------------------------------------------------------------------------------------

def test_brute_force_pairs_hand_case() -> None:
    """Four discs of r = 0.01 m at x = 0, 0.019, 0.045, 0.1 m: touching (0, 1); with a
    skin of 0.007 m also (1, 2) (0.026 < 0.027); with a cut-off of 0.05 m also (0, 2)."""
    x = np.array([[0.0, 0.0], [0.019, 0.0], [0.045, 0.0], [0.1, 0.0]])
    r = np.full(4, 0.01)
    assert brute_force_pairs(x, r).tolist() == [[0, 1]]
    assert brute_force_pairs(x, r, skin=0.007).tolist() == [[0, 1], [1, 2]]
    assert brute_force_pairs(x, r, cutoff=0.05).tolist() == [[0, 1], [0, 2], [1, 2]]
    assert brute_force_pairs(x[:1], r[:1]).shape == (0, 2)


def test_brute_force_pairs_across_blocks_equal_a_double_loop() -> None:
    """700 random polydisperse spheres (more than one block of 256): the same set as a
    plain double loop over all pairs."""
    rng = np.random.default_rng(5)
    x = rng.uniform(0.0, 0.1, (700, 3))
    r = rng.uniform(0.002, 0.01, 700)
    pts, rad = x.tolist(), r.tolist()
    want = {(i, j) for i in range(700) for j in range(i + 1, 700)
            if math.dist(pts[i], pts[j]) < max(rad[i] + rad[j], 0.015) + 0.001}
    got = brute_force_pairs(x, r, cutoff=0.015, skin=0.001)
    assert {(int(i), int(j)) for i, j in got} == want and len(want) > 700


def test_pair_overlaps_and_max_overlap_hand_case() -> None:
    """r = 0.01, 0.02, 0.01 m at x = 0, 0.029, 0.0585 m: overlaps 1e-3 m (0.1 of the
    smaller radius) and 5e-4 m (0.05); the largest relative overlap is 0.1."""
    x = np.array([[0.0, 0.0, 0.0], [0.029, 0.0, 0.0], [0.0585, 0.0, 0.0]])
    r = np.array([0.01, 0.02, 0.01])
    pairs, delta = pair_overlaps(x, r)
    assert pairs.tolist() == [[0, 1], [1, 2]]
    assert delta == pytest.approx([1e-3, 5e-4], rel=1e-9)
    assert max_pair_overlap(x, r) == pytest.approx(0.1, rel=1e-9)
    x[:, 0] *= 2.0
    assert max_pair_overlap(x, r) == 0.0


def test_periodic_box_uses_minimum_images_and_has_no_side_walls() -> None:
    """Periodic 2D box, L = 0.1 m: discs of r = 0.01 m at x = 0.004 and 0.085 m are 0.019 m
    apart through the seam, an overlap of 1e-3 m (0.1 r), and 0.081 m apart directly; only
    the floor is a wall; the energy is the pair term alone (8/15) E* sqrt(r/2) delta^(5/2)."""
    scene = pypack.Scene.from_dict({"domain": {"dimension": 2, "length": 0.1, "height": 0.05,
                                               "periodic": True},
                                    "particles": {"density": RHO},
                                    "material": {"young": YOUNG, "poisson": POISSON},
                                    "forces": {"gravity": 0.0}})
    x = np.array([[0.004, 0.02], [0.085, 0.02]])
    r = np.full(2, 0.01)
    assert scene_periods(scene) == (0.1,)
    pairs, delta = pair_overlaps(x, r, periods=(0.1,))
    assert pairs.tolist() == [[0, 1]] and delta == pytest.approx([1e-3], rel=1e-9)
    assert pair_overlaps(x, r)[0].shape == (0, 2)
    assert brute_force_pairs(x, r, periods=(0.1,)).tolist() == [[0, 1]]
    assert max_pair_overlap(x, r, periods=(0.1,)) == pytest.approx(0.1, rel=1e-9)
    assert wall_gaps(x, r, scene) == pytest.approx(np.array([[0.01], [0.01]]), rel=1e-12)
    expected = 8.0 / 15.0 * E_PAIR * math.sqrt(0.005) * 1e-3**2.5
    assert elastic_energy(x, r, scene) == pytest.approx(expected, rel=1e-9)


def test_cylinder_wall_gap_is_radial() -> None:
    """Cylinder of R = 0.1 m: a sphere of r = 0.01 m centred 0.091 m from the axis, 0.05 m
    up, is 1e-3 m into the curved wall and 0.04 m above the floor."""
    scene = pypack.Scene.from_dict({"domain": {"dimension": 3, "shape": "cylinder",
                                               "radius": 0.1, "height": 0.2}})
    x = np.array([[0.091 * 0.6, 0.091 * 0.8, 0.05]])
    assert wall_gaps(x, [0.01], scene) == pytest.approx(np.array([[-1e-3, 0.04]]), rel=1e-9)


# --------------------------------------------------------------------------------------
# Pack checks
# --------------------------------------------------------------------------------------

def row_pack(phi: float = 0.785, height: float = 0.02, **changes: Any) -> pypack.Pack:
    """Five touching discs of r = 0.01 m on the floor of a 0.1 m wide box, H_d = 0.02 m
    (g = 2 m/s^2, the scene default)."""
    scene = pypack.Scene.from_dict({"domain": {"dimension": 2, "length": 0.1,
                                               "height": 0.02}})
    x = np.column_stack([0.01 + 0.02 * np.arange(5), np.full(5, 0.01)])
    fields: dict[str, Any] = {"positions": x, "velocities": np.zeros((5, 2)),
                              "spins": np.zeros(5)}
    fields.update(changes)
    return pypack.Pack(scene=scene, radii=np.full(5, 0.01), layer=np.zeros(5, int), phi=phi,
                       info={"height": height}, **fields)


def test_check_pack_accepts_a_correct_pack() -> None:
    chk = check_pack(row_pack())
    assert chk.ok and chk.problems == () and pack_problems(row_pack()) == []
    assert chk.finite and chk.inside and chk.max_overlap < 1e-12 and chk.settled == 0.0


def test_check_pack_finds_each_problem() -> None:
    x = row_pack().positions
    through = x.copy()
    through[0, 0] = 0.0094                       # 6% of r into the wall x = 0
    assert pack_problems(row_pack(positions=through)) == ["particle through a wall"]
    close = x.copy()
    close[1, 0] = 0.0285                         # 0.15 r into disc 0
    assert pack_problems(row_pack(positions=close)) == ["overlap 0.15 r"]
    nan = x.copy()
    nan[2, 1] = math.nan
    chk = check_pack(row_pack(positions=nan))
    assert chk.problems[0] == "non-finite state" and chk.max_overlap == math.inf
    assert pack_problems(row_pack(height=0.019)) == ["H_d not reached"]
    assert pack_problems(row_pack(phi=0.6)) == ["loose (phi = 0.600)"]
    assert pack_problems(row_pack(phi=0.95)) == ["too dense (phi = 0.950)"]
    assert pack_problems(row_pack(phi=0.6), loose_ok=True) == []
    assert pack_problems(row_pack(phi=0.6), phi_range=(0.5, 0.7)) == []


def test_check_pack_rest_criterion_is_kinetic_energy_over_m_g_d() -> None:
    """v = 0.04 m/s for every disc: (1/2) m v^2 = 0.02 m g d (g = 2 m/s^2, d = 0.02 m);
    spins of 2 rad/s add (1/5) m r^2 w^2 = 0.002 m g d: 0.022, above the 1% bound.
    Half the speed without spins (0.005) passes; at_rest = False skips the test."""
    v = np.column_stack([np.full(5, 0.04), np.zeros(5)])
    w = np.full(5, 2.0)
    chk = check_pack(row_pack(velocities=v, spins=w))
    expected = (0.5 * 0.04**2 + 0.2 * 0.01**2 * 2.0**2) / (2.0 * 0.02)
    assert chk.settled == pytest.approx(expected, rel=1e-12)
    assert chk.problems == (f"not settled (KE/(N m g d) = {expected:.2g})",)
    assert pack_problems(row_pack(velocities=v), at_rest=False) == []
    assert pack_problems(row_pack(velocities=0.5 * v)) == []          # 0.005 m g d
