"""Physics of the compiled core checked against independent numbers.

Every expected value here comes from a closed-form solution (Hertz contact, static
Hertz overlap, sliding-to-rolling, conservation laws), from a high-accuracy ODE
integration done in the test itself (scipy), or from a brute-force O(N^2) search, never
from an earlier run of pypack. The model is that of docs/model.md §2-§3: Hertz normal
force F = (4/3) E* sqrt(r*) delta^(3/2) + d* ddelta/dt with d* = 2 xi sqrt(2 sqrt(r*) E*
m*) delta^(1/4), walls as r* = r, m* = m, and Algorithm 2 (symplectic Euler). The runs
share the drivers of pypack.testing (the head-on collision, the brute-force energy and
pair search); the expected numbers are computed here.
"""

from __future__ import annotations

import math
import re

import numpy as np
import pytest
from scipy.integrate import solve_ivp

import pypack
from pypack.testing.checks import brute_force_pairs, total_energy
from pypack.testing.collision import head_on

# Common material (docs/model.md §5, except the damping, friction and gravity of each test).
R = 0.01              # m
RHO = 1000.0          # kg/m^3
YOUNG = 1.0e8         # Pa
POISSON = 0.25
MASS = RHO * 4.0 / 3.0 * math.pi * R**3           # sphere mass, also in 2D (docs/model.md §2)
E_PAIR = YOUNG / (2.0 * (1.0 - POISSON**2))       # E* of two equal materials
E_WALL = E_PAIR                                   # wall of the particles' own material


def effective_modulus(e_i: float, nu_i: float, e_j: float, nu_j: float) -> float:
    """E* = E_i E_j / (E_j (1 - nu_i^2) + E_i (1 - nu_j^2)) (docs/model.md §2), written out."""
    return e_i * e_j / (e_j * (1.0 - nu_i**2) + e_i * (1.0 - nu_j**2))


def hertz_tc(mstar: float, rstar: float, estar: float, vrel: float) -> float:
    """Eq. 23 of the paper: t_c = 2.87 [(m*)^2 / (r* E*^2 v_rel)]^(1/5)."""
    return 2.87 * (mstar**2 / (rstar * estar**2 * vrel)) ** 0.2


def hertz_static_overlap(force: float, estar: float, rstar: float) -> float:
    """delta solving F = (4/3) E* sqrt(r*) delta^(3/2)."""
    return (3.0 * force / (4.0 * estar * math.sqrt(rstar))) ** (2.0 / 3.0)


def make_scene(dim: int = 3, *, xi: float = 0.0, mu: float = 0.0, g: float = 0.0,
               dt: float = 1.0e-5, rotations: bool = True, integrator: str = "algorithm2",
               young: float = YOUNG, length: float = 1.0, drag: float = 0.0,
               max_overlap: float = 0.1, **material: float) -> pypack.Scene:
    """A scene with the common material and the given switches (SI units)."""
    domain = {"dimension": dim, "length": length, "height": 1.0}
    if dim == 3:
        domain["width"] = length
    return pypack.Scene.from_dict({
        "domain": domain,
        "particles": {"density": RHO, "radius": R},
        "material": {"young": young, "poisson": POISSON, "damping": xi, "friction": mu,
                     **material},
        "forces": {"gravity": g, "drag": drag},
        "dynamics": {"rotations": rotations, "dt": dt, "integrator": integrator,
                     "max_overlap": max_overlap},
    })


# --------------------------------------------------------------------------------------
# Binary collisions: contact time and restitution
# --------------------------------------------------------------------------------------

GAP0 = 1.0e-3    # initial surface gap, m


def pair_collision(dim: int, xi: float, vrel: float, steps_per_tc: float,
                   integrator: str = "algorithm2") -> tuple[float, float, float]:
    """Head-on collision of two equal spheres along x, far from every wall.

    Returns (measured contact time, restitution, Hertz t_c of eq. 23). The driver runs
    ceil((GAP0 / vrel + 3 t_c) / dt) steps in one simulate call; outside contact nothing
    acts, so the contact time follows from the final gap (pypack.testing.collision).
    """
    tc = hertz_tc(MASS / 2.0, R / 2.0, E_PAIR, vrel)
    dt = tc / steps_per_tc
    scene = make_scene(dim, xi=xi, dt=dt, integrator=integrator)
    c = head_on(scene, vrel, radius=R, gap=GAP0, after=3.0 * tc)
    assert c.steps == int(math.ceil((GAP0 / vrel + 3.0 * tc) / dt))
    assert c.separated, "the spheres must have separated"
    # the other components stay exactly zero in a head-on collision
    assert np.all(c.state.velocities[:, 1:] == 0.0)
    return c.contact_time, c.restitution, tc


def wall_collision(dim: int, axis: int, xi: float, vn: float, steps_per_tc: float,
                   estar: float = E_WALL, **material: float) -> tuple[float, float, float]:
    """Normal impact of one sphere on a wall (axis = dim-1: the floor at 0; axis 0: the
    lateral wall x = L). Returns (contact time, restitution, eq. 23 with r* = r, m* = m)."""
    tc = hertz_tc(MASS, R, estar, vn)
    dt = tc / steps_per_tc
    c = head_on(make_scene(dim, xi=xi, dt=dt, **material), vn, radius=R, wall=axis,
                gap=GAP0, after=3.0 * tc)
    assert c.separated, "the sphere must have rebounded"
    return c.contact_time, c.restitution, tc


def restitution_reference(xi: float) -> float:
    """Restitution of the normal law of docs/model.md §2 by a tight-tolerance ODE integration.

    m* delta'' = -max(0, k delta^1.5 + c delta^0.25 delta'), k = (4/3) E* sqrt(r*),
    c = 2 xi sqrt(2 sqrt(r*) E* m*). Scaling delta by L and t by T with
    k L^0.5 T^2 / m* = 1 and v0 T / L = 1 leaves s'' = -max(0, s^1.5 + C s^0.25 s'),
    s(0) = 0, s'(0) = 1, with C = c / sqrt(m* k) = 2 xi sqrt(3/2): e depends on xi only
    (not on the impact speed, mass, radius or modulus).
    """
    c = 2.0 * xi * math.sqrt(1.5)

    def rhs(_t: float, y: np.ndarray) -> list[float]:
        d = max(y[0], 0.0)
        return [y[1], -max(0.0, d**1.5 + c * d**0.25 * y[1])]

    def leave(_t: float, y: np.ndarray) -> float:
        return y[0]

    leave.terminal = True
    leave.direction = -1
    sol = solve_ivp(rhs, (0.0, 50.0), [0.0, 1.0], events=leave, method="DOP853",
                    rtol=1e-11, atol=1e-14, first_step=1e-8)
    return -float(sol.y_events[0][0][1])


XIS = (0.0, 0.05, 0.1, 0.2, 0.4)


@pytest.mark.parametrize("dim", [3, 2])
def test_pair_collision_hertz_time_and_elastic_restitution(dim: int) -> None:
    """Head-on, xi = 0: contact time within 2% of eq. 23 with m* = m/2, r* = r/2,
    E* = E / (2 (1 - nu^2)), v_rel = 1 m/s; restitution 1 within 1e-3 at dt = t_c/200.
    2D gives the same numbers (spheres whose centres move in a plane, docs/model.md §2)."""
    t_contact, e, tc = pair_collision(dim, 0.0, 1.0, 200.0)
    assert t_contact == pytest.approx(tc, rel=0.02)
    assert e == pytest.approx(1.0, abs=1e-3)


def test_pair_contact_time_scales_as_v_to_minus_one_fifth() -> None:
    """eq. 23 at three impact speeds (0.2, 1, 5 m/s): each within 2% of its own t_c,
    so the code follows the v^(-1/5) law, not just one point of it."""
    for vrel in (0.2, 1.0, 5.0):
        t_contact, e, tc = pair_collision(3, 0.0, vrel, 200.0)
        assert t_contact == pytest.approx(tc, rel=0.02)
        assert e == pytest.approx(1.0, abs=1e-3)


def test_pair_restitution_decreases_with_damping_and_matches_ode() -> None:
    """e(xi) for xi = 0, 0.05, 0.1, 0.2, 0.4 is strictly decreasing, and each value
    agrees within 1% with a scipy DOP853 integration of the same contact law (first
    order scheme at dt = t_c/200: O(dt/t_c) = 0.5% expected)."""
    es = [pair_collision(3, xi, 1.0, 200.0)[1] for xi in XIS]
    assert all(a > b for a, b in zip(es, es[1:], strict=False)), es
    assert es[-1] > 0.0
    for xi, e in zip(XIS, es, strict=True):
        assert e == pytest.approx(restitution_reference(xi), rel=0.01), xi


def test_pair_restitution_independent_of_impact_speed() -> None:
    """With d* ~ delta^(1/4) the damped Hertz law is scale free: e at xi = 0.2 must be
    the same at 0.2, 1 and 5 m/s (and equal the ODE value) within 1%."""
    ref = restitution_reference(0.2)
    for vrel in (0.2, 1.0, 5.0):
        assert pair_collision(3, 0.2, vrel, 200.0)[1] == pytest.approx(ref, rel=0.01)


@pytest.mark.parametrize(("dim", "axis"), [(3, 2), (3, 0), (3, 1), (2, 1), (2, 0)])
def test_wall_collision_hertz_time_and_elastic_restitution(dim: int, axis: int) -> None:
    """Sphere on the floor or a lateral wall, xi = 0, v = 1 m/s: contact time within 2%
    of eq. 23 with r* = r, m* = m, E* = E / (2 (1 - nu^2)); restitution 1 within 1e-3."""
    t_contact, e, tc = wall_collision(dim, axis, 0.0, 1.0, 200.0)
    assert t_contact == pytest.approx(tc, rel=0.02)
    assert e == pytest.approx(1.0, abs=1e-3)


def test_wall_collision_uses_wall_material() -> None:
    """With wall_young = 3e8 Pa, wall_poisson = 0.3 the floor contact time follows eq. 23
    with E* = E E_w / (E_w (1 - nu^2) + E (1 - nu_w^2)) within 2%."""
    estar = effective_modulus(YOUNG, POISSON, 3.0e8, 0.3)
    t_contact, e, tc = wall_collision(3, 2, 0.0, 1.0, 200.0, estar=estar,
                                      wall_young=3.0e8, wall_poisson=0.3)
    assert t_contact == pytest.approx(tc, rel=0.02)
    assert e == pytest.approx(1.0, abs=1e-3)


@pytest.mark.parametrize("dim", [3, 2])
def test_wall_restitution_decreases_with_damping_and_matches_ode(dim: int) -> None:
    """Floor impacts at xi = 0 ... 0.4: e strictly decreasing and within 1% of the ODE
    value (the same scale-free law as for a pair)."""
    es = [wall_collision(dim, dim - 1, xi, 1.0, 200.0)[1] for xi in XIS]
    assert all(a > b for a, b in zip(es, es[1:], strict=False)), es
    for xi, e in zip(XIS, es, strict=True):
        assert e == pytest.approx(restitution_reference(xi), rel=0.01), xi


# --------------------------------------------------------------------------------------
# Statics: Hertz overlaps under gravity
# --------------------------------------------------------------------------------------

@pytest.mark.parametrize("dim", [3, 2])
def test_sphere_resting_on_floor_static_overlap(dim: int) -> None:
    """A sphere dropped from touching the floor (g = 9.81, xi = 0.5) settles to
    delta = (3 m g / (4 E* sqrt(r)))^(2/3), E* = E / (2 (1 - nu^2)), within 1%."""
    g = 9.81
    scene = make_scene(dim, xi=0.5, g=g, dt=1.0e-5)
    x = np.zeros((1, dim)) + 0.5
    x[0, -1] = R
    state = pypack.simulate(x, np.zeros((1, dim)), [R], scene, 0.2)
    delta = R - state.positions[0, -1]
    assert delta == pytest.approx(hertz_static_overlap(MASS * g, E_WALL, R), rel=0.01)
    assert np.allclose(state.positions[0, :-1], 0.5, rtol=0, atol=1e-15)


def test_sphere_resting_on_stiffer_floor_uses_wall_modulus() -> None:
    """Same with wall_young = 1e9 Pa, wall_poisson = 0.3: the overlap uses
    E* = E E_w / (E_w (1 - nu^2) + E (1 - nu_w^2)), within 1%."""
    g = 9.81
    scene = make_scene(3, xi=0.5, g=g, dt=1.0e-5, wall_young=1.0e9, wall_poisson=0.3)
    state = pypack.simulate([[0.5, 0.5, R]], [[0.0, 0.0, 0.0]], [R], scene, 0.2)
    estar = effective_modulus(YOUNG, POISSON, 1.0e9, 0.3)
    delta = R - state.positions[0, 2]
    assert delta == pytest.approx(hertz_static_overlap(MASS * g, estar, R), rel=0.01)


@pytest.mark.parametrize("dim", [3, 2])
def test_column_carries_weight_above_each_contact(dim: int) -> None:
    """Five touching spheres stacked on the floor (mu = 0, xi = 0.5, g = 9.81): the floor
    overlap is Hertz for 5 m g with r* = r, E*_wall; the overlap of the contact between
    spheres k and k+1 is Hertz for (4 - k) m g with r* = r/2, E*_pair; each within 1%."""
    g, n = 9.81, 5
    scene = make_scene(dim, xi=0.5, g=g, dt=1.0e-5)
    x = np.zeros((n, dim)) + 0.5
    x[:, -1] = R + 2.0 * R * np.arange(n)
    state = pypack.simulate(x, np.zeros((n, dim)), [R] * n, scene, 0.5)
    z = state.positions[:, -1]
    assert R - z[0] == pytest.approx(hertz_static_overlap(n * MASS * g, E_WALL, R), rel=0.01)
    for k in range(n - 1):
        delta = 2.0 * R - (z[k + 1] - z[k])
        expected = hertz_static_overlap((n - 1 - k) * MASS * g, E_PAIR, R / 2.0)
        assert delta == pytest.approx(expected, rel=0.01), k
    assert np.all(state.positions[:, :-1] == 0.5)        # nothing pushes it sideways


# --------------------------------------------------------------------------------------
# Energy: elastic frictionless gas
# --------------------------------------------------------------------------------------

def _gas(seed: int = 1, n: int = 60, box: float = 0.15) -> tuple[np.ndarray, np.ndarray]:
    """n non-overlapping spheres in [R, box-R]^2 x [R, 0.1], lateral speed 1 m/s, small
    vertical speeds (there is no lid; nothing acts above, so energy is still conserved)."""
    rng = np.random.default_rng(seed)
    pos: list[np.ndarray] = []
    while len(pos) < n:
        p = rng.uniform([R * 1.05, R * 1.05, R * 1.05], [box - 1.05 * R, box - 1.05 * R, 0.1])
        if all(np.linalg.norm(p - q) > 2.1 * R for q in pos):
            pos.append(p)
    angle = rng.uniform(0.0, 2.0 * math.pi, n)
    vel = np.column_stack([np.cos(angle), np.sin(angle), rng.uniform(-0.2, 0.2, n)])
    return np.array(pos), vel


GAS_TC = hertz_tc(MASS / 2.0, R / 2.0, E_PAIR, 2.5)   # initially v_rel <= 2 sqrt(1.04)


def _run_gas(integrator: str, duration: float) -> tuple[float, float, pypack.State]:
    box = 0.15
    x, v = _gas(box=box)
    scene = make_scene(3, xi=0.0, mu=0.0, g=0.0, dt=GAS_TC / 50.0, length=box,
                       integrator=integrator)
    radii = np.full(len(x), R)
    e0 = total_energy(x, v, radii, scene)
    state = pypack.simulate(x, v, radii, scene, duration)
    return e0, total_energy(state.positions, state.velocities, radii, scene), state


def test_elastic_gas_conserves_energy_algorithm2() -> None:
    """60 spheres, xi = mu = 0, no gravity or drag, domain walls as the box, dt = t_c/50
    with t_c of eq. 23 at v_rel = 2.5 m/s (initial maximum 2.04): total energy (kinetic
    plus Hertz elastic of every pair and wall contact, by brute force from the state)
    drifts by less than 1e-3 relative over 0.2 s; the velocities change a lot, so many
    collisions happened."""
    x0, v0 = _gas()
    e0, e1, state = _run_gas("algorithm2", 0.2)
    assert abs(e1 - e0) / e0 < 1e-3
    # most particles have been deflected (by pairs or walls): many collisions
    changed = np.linalg.norm(state.velocities - v0, axis=1) > 0.1
    assert changed.sum() >= 50
    assert state.spins is not None and np.all(state.spins == 0.0)   # mu = 0: no moments


def test_elastic_gas_forward_euler_gains_energy() -> None:
    """The same gas with forward Euler (x advanced with v(t)) at the same step gains
    energy (docs/model.md §3: it gains energy in every undamped contact) and drifts more than
    Algorithm 2."""
    e0, e1_a2, _ = _run_gas("algorithm2", 0.05)
    e0_fe, e1_fe, _ = _run_gas("forward-euler", 0.05)
    assert e0_fe == e0
    assert e1_fe > e0 * (1.0 + 1e-3)
    assert e1_fe - e0 > 10.0 * abs(e1_a2 - e0)


# --------------------------------------------------------------------------------------
# Friction and rotations
# --------------------------------------------------------------------------------------

G_ROLL = 9.81
MU_ROLL = 0.2


def _sliding_start(dim: int) -> tuple[np.ndarray, np.ndarray]:
    """A sphere at its static floor overlap (no bounce) moving at 1 m/s along +x."""
    x = np.zeros((1, dim)) + 0.5
    x[0, 0] = 0.1
    x[0, -1] = R - hertz_static_overlap(MASS * G_ROLL, E_WALL, R)
    v = np.zeros((1, dim))
    v[0, 0] = 1.0
    return x, v


@pytest.mark.parametrize("dim", [3, 2])
def test_sliding_sphere_ends_rolling_at_five_sevenths(dim: int) -> None:
    """mu = 0.2, rotations on, v0 = 1 m/s, omega0 = 0: sliding stops at
    t = 2 v0 / (7 mu g) = 0.146 s; then v = 5/7 v0 and |omega| r = v, within 1%.
    The spin axis is +y in 3D (omega_y r = v_x) and -z in 2D (-omega r = v_x)."""
    x, v = _sliding_start(dim)
    scene = make_scene(dim, xi=0.3, mu=MU_ROLL, g=G_ROLL, dt=1.0e-5, rotations=True)
    state = pypack.simulate(x, v, [R], scene, 0.3)
    vx = state.velocities[0, 0]
    assert vx == pytest.approx(5.0 / 7.0, rel=0.01)
    if dim == 3:
        omega = state.spins[0]
        assert omega[1] * R == pytest.approx(vx, rel=0.01)
        assert abs(omega[0]) < 1e-9 and abs(omega[2]) < 1e-9
    else:
        assert state.spins.shape == (1,)
        assert -state.spins[0] * R == pytest.approx(vx, rel=0.01)


@pytest.mark.parametrize("dim", [3, 2])
def test_sliding_sphere_mid_slip_kinematics(dim: int) -> None:
    """While slipping, v = v0 - mu g t and omega r = (5/2) mu g t (friction mu m g,
    moment mu m g r, j = 2/5 m r^2): at t = 0.07 s both within 1%."""
    x, v = _sliding_start(dim)
    scene = make_scene(dim, xi=0.3, mu=MU_ROLL, g=G_ROLL, dt=1.0e-5, rotations=True)
    t = 0.07
    state = pypack.simulate(x, v, [R], scene, t)
    assert state.velocities[0, 0] == pytest.approx(1.0 - MU_ROLL * G_ROLL * t, rel=0.01)
    spin = state.spins[0][1] if dim == 3 else -state.spins[0]
    assert spin * R == pytest.approx(2.5 * MU_ROLL * G_ROLL * t, rel=0.01)


@pytest.mark.parametrize("rotations", [True, False])
@pytest.mark.parametrize("dim", [3, 2])
def test_oblique_wall_impact_friction_impulse(dim: int, rotations: bool) -> None:
    """Floor impact at v_n = 1, v_t = 3 m/s, mu = 0.2, xi = 0: the contact point slips
    throughout (3 > 7/2 mu (1 + e) v_n), so the tangential impulse is mu times the normal
    one: dv_t = -mu dv_n and, with rotations, |omega| r = (5/2) mu dv_n (spin +y in 3D,
    -z in 2D), both to 1e-9 relative; dv_n = 2 v_n within 1e-3 (e = 1)."""
    mu, vn, vt = 0.2, 1.0, 3.0
    tc = hertz_tc(MASS, R, E_WALL, vn)
    dt = tc / 200.0
    scene = make_scene(dim, mu=mu, dt=dt, rotations=rotations)
    x = np.zeros((1, dim)) + 0.5
    x[0, -1] = R + GAP0
    v = np.zeros((1, dim))
    v[0, -1], v[0, 0] = -vn, vt
    state = pypack.simulate(x, v, [R], scene, GAP0 / vn + 2.0 * tc)
    dvn = state.velocities[0, -1] - v[0, -1]
    dvt = state.velocities[0, 0] - v[0, 0]
    assert dvn == pytest.approx(2.0 * vn, rel=1e-3)
    assert dvt == pytest.approx(-mu * dvn, rel=1e-9)
    if rotations:
        spin = state.spins[0][1] if dim == 3 else -state.spins[0]
        assert spin * R == pytest.approx(2.5 * mu * dvn, rel=1e-9)
        if dim == 3:
            assert state.spins[0][0] == 0.0 and state.spins[0][2] == 0.0
    else:
        assert state.spins is None


@pytest.mark.parametrize("dim", [3, 2])
def test_pair_friction_moments_oppose_slip(dim: int) -> None:
    """Head-on pair at v_rel = 1 m/s, both spinning at omega_z = 50 rad/s (contact points
    slip at 2 omega r = 1 m/s > 7 mu v_rel, so they slip throughout), mu = 0.05: the
    friction moments r n x F_t change each spin by -(5/2) mu J_n / (m r), with J_n = m
    |dv_x| the normal impulse, within 1%; the tangential impulses are equal and
    opposite (i pushed along -y, j along +y)."""
    mu, vrel, omega = 0.05, 1.0, 0.5 / R
    tc = hertz_tc(MASS / 2.0, R / 2.0, E_PAIR, vrel)
    scene = make_scene(dim, mu=mu, dt=tc / 200.0, rotations=True)
    x = np.zeros((2, dim)) + 0.5
    x[0, 0] -= R + GAP0 / 2.0
    x[1, 0] += R + GAP0 / 2.0
    v = np.zeros((2, dim))
    v[0, 0], v[1, 0] = vrel / 2.0, -vrel / 2.0
    spins = np.array([[0.0, 0.0, omega]] * 2) if dim == 3 else np.array([omega, omega])
    state = pypack.simulate(x, v, [R, R], scene, GAP0 / vrel + 2.0 * tc, spins=spins)
    dv = state.velocities - v
    jn = abs(dv[0, 0])
    assert jn == pytest.approx(vrel, rel=1e-3)             # e = 1: dv_x = -v_rel
    dspin = (state.spins - spins)[:, 2] if dim == 3 else state.spins - spins
    for k in range(2):
        assert dspin[k] * R == pytest.approx(-2.5 * mu * jn, rel=0.01)
    assert dv[0, 1] < 0.0 < dv[1, 1]
    assert dv[0, 1] == pytest.approx(-dv[1, 1], rel=1e-12)


@pytest.mark.parametrize("dim", [3, 2])
def test_sliding_sphere_without_rotations_stops(dim: int) -> None:
    """Rotations off: the sphere only slides, decelerating at mu g. At t_stop/2 its
    speed is v0/2 within 1%; after 1.2 t_stop (t_stop = v0 / (mu g)) it is at rest (to
    the one-step friction impulse mu g dt) and has slid v0^2 / (2 mu g) within 1%."""
    x, v = _sliding_start(dim)
    dt = 1.0e-5
    scene = make_scene(dim, xi=0.3, mu=MU_ROLL, g=G_ROLL, dt=dt, rotations=False)
    t_stop = 1.0 / (MU_ROLL * G_ROLL)
    half = pypack.simulate(x, v, [R], scene, 0.5 * t_stop)
    assert half.spins is None
    assert half.velocities[0, 0] == pytest.approx(0.5, rel=0.01)
    end = pypack.simulate(x, v, [R], scene, 1.2 * t_stop)
    assert abs(end.velocities[0, 0]) <= 2.0 * MU_ROLL * G_ROLL * dt
    slid = end.positions[0, 0] - x[0, 0]
    assert slid == pytest.approx(1.0 / (2.0 * MU_ROLL * G_ROLL), rel=0.01)


# --------------------------------------------------------------------------------------
# Body and field forces (closed-form free motion)
# --------------------------------------------------------------------------------------

@pytest.mark.parametrize("dim", [3, 2])
def test_free_fall_under_gravity(dim: int) -> None:
    """No contact, no drag: after n steps of Algorithm 2, v = -g t exactly and the drop
    is g dt^2 n (n + 1) / 2 (= g t^2 / 2 + g t dt / 2), both to 1e-12 relative."""
    g, dt, n = 9.81, 1.0e-4, 1000
    scene = make_scene(dim, g=g, dt=dt)
    x = np.zeros((1, dim)) + 0.5
    x[0, -1] = 0.9
    state = pypack.simulate(x, np.zeros((1, dim)), [R], scene, n * dt)
    assert state.velocities[0, -1] == pytest.approx(-g * n * dt, rel=1e-12)
    assert 0.9 - state.positions[0, -1] == pytest.approx(g * dt**2 * n * (n + 1) / 2.0,
                                                         rel=1e-12)


@pytest.mark.parametrize("dim", [3, 2])
def test_linear_drag_relaxes_to_fluid_velocity(dim: int) -> None:
    """Drag -c (v - v_f) alone, c = 0.005 N s/m: v(t) - v_f = (v0 - v_f) exp(-c t / m)
    (m the sphere mass, tau = 0.84 s) within 1e-3 relative at t = 0.5 s, dt = 1e-4."""
    c, dt, t = 0.005, 1.0e-4, 0.5
    vf = [0.1, -0.05, 0.02][:dim]
    scene = pypack.Scene.from_dict({
        "domain": {"dimension": dim, "length": 1.0, "height": 1.0,
                   **({"width": 1.0} if dim == 3 else {})},
        "particles": {"density": RHO, "radius": R},
        "material": {"damping": 0.0, "friction": 0.0},
        "forces": {"gravity": 0.0, "drag": c, "fluid_velocity": vf},
        "dynamics": {"dt": dt},
    })
    v0 = np.array([[0.3, 0.2, -0.1][:dim]])
    state = pypack.simulate(np.zeros((1, dim)) + 0.5, v0, [R], scene, t)
    expected = np.array(vf) + (v0[0] - np.array(vf)) * math.exp(-c * t / MASS)
    assert np.allclose(state.velocities[0], expected, rtol=1e-3, atol=0.0)


def test_nearfield_force_law_and_cutoff() -> None:
    """Eq. 5 between two spheres 0.05 m apart (not touching), alpha1 = 2e-4 N m^2,
    beta1 = 2, alpha2 = 1e-7 N m^4, beta2 = 4: after one step each velocity is
    dt (alpha1 d^-2 - alpha2 d^-4) / m towards the other (alpha1 attracts), and
    equal and opposite; with the cut-off below d nothing acts."""
    d, dt = 0.05, 1.0e-4
    a1, b1, a2, b2 = 2.0e-4, 2.0, 1.0e-7, 4.0
    x = [[0.5 - d / 2, 0.5, 0.5], [0.5 + d / 2, 0.5, 0.5]]
    v = np.zeros((2, 3))

    def run(cutoff: float) -> np.ndarray:
        scene = make_scene(3, dt=dt).replace(**{
            "forces.nearfield": {"alpha1": a1, "beta1": b1, "alpha2": a2, "beta2": b2,
                                 "cutoff": cutoff}})
        return pypack.simulate(x, v, [R, R], scene, dt).velocities

    fmag = a1 * d**-b1 - a2 * d**-b2          # 0.08 - 0.016 = 0.064 N, attractive
    vel = run(0.1)
    assert vel[0, 0] == pytest.approx(dt * fmag / MASS, rel=1e-12)
    assert vel[1, 0] == pytest.approx(-dt * fmag / MASS, rel=1e-12)
    assert np.all(vel[:, 1:] == 0.0)
    assert np.all(run(0.04) == 0.0)


def test_kinetic_energy_record_matches_state() -> None:
    """info["kinetic_energy"][-1] equals 1/2 sum m v^2 + 1/5 sum m r^2 |omega|^2 of the
    returned state (translational plus rotational, j = 2/5 m r^2), to 1e-12."""
    x, v = _sliding_start(3)
    scene = make_scene(3, xi=0.3, mu=MU_ROLL, g=G_ROLL, dt=1.0e-5, rotations=True)
    state = pypack.simulate(x, v, [R], scene, 0.05)
    ke = 0.5 * MASS * np.sum(state.velocities**2) + 0.2 * MASS * R**2 * np.sum(state.spins**2)
    assert state.info["kinetic_energy_steps"][-1] == state.info["steps"]
    assert state.info["kinetic_energy"][-1] == pytest.approx(ke, rel=1e-12)


# --------------------------------------------------------------------------------------
# Conservation laws of the pair forces
# --------------------------------------------------------------------------------------

def _cluster(dim: int, n: int, seed: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A dense cluster of polydisperse spheres at the domain centre, converging."""
    rng = np.random.default_rng(seed)
    radii = rng.uniform(0.6 * R, 1.2 * R, n)
    side = int(math.ceil(n ** (1.0 / dim)))
    grid = np.stack(np.meshgrid(*[np.arange(side)] * dim, indexing="ij"), -1).reshape(-1, dim)
    x = 0.5 + (grid[:n] - (side - 1) / 2.0) * 2.8 * R + rng.uniform(-0.1, 0.1, (n, dim)) * R
    v = -2.0 * (x - 0.5) + rng.normal(0.0, 0.3, (n, dim))
    return x, v, radii


@pytest.mark.parametrize("dim", [3, 2])
def test_pair_forces_conserve_momentum(dim: int) -> None:
    """~200 colliding spheres, no gravity, drag or walls touched, xi = 0.2, mu = 0.2,
    rotations on: total momentum sum m_i v_i is unchanged to 1e-10 of sum m_i |v_i|
    (Newton's third law; the velocities themselves change by O(1))."""
    n = 200 if dim == 3 else 150
    x, v, radii = _cluster(dim, n, 3)
    scene = make_scene(dim, xi=0.2, mu=0.2, g=0.0, dt=2.0e-6, rotations=True)
    mass = RHO * 4.0 / 3.0 * math.pi * radii**3
    state = pypack.simulate(x, v, radii, scene, 0.01)
    p0 = mass @ v
    p1 = mass @ state.velocities
    scale = float(np.sum(mass * np.linalg.norm(v, axis=1)))
    assert np.all(np.abs(p1 - p0) <= 1e-10 * scale)
    # it was a real test: collisions changed the velocities and no wall was reached
    assert np.max(np.abs(state.velocities - v)) > 0.1
    lo = (state.positions - radii[:, None]).min()
    hi = (state.positions + radii[:, None]).max()
    assert lo > 0.0 and hi < 1.0


def test_central_pair_forces_conserve_angular_momentum() -> None:
    """Frictionless (central) damped contacts, no walls: Algorithm 2 conserves the total
    angular momentum sum x_i x m_i v_i exactly in exact arithmetic (x_{n+1} x v_{n+1} =
    x_n x v_{n+1}); check to 1e-10 of sum m_i |x_i - c| |v_i|."""
    x, v, radii = _cluster(3, 200, 5)
    scene = make_scene(3, xi=0.2, mu=0.0, g=0.0, dt=2.0e-6, rotations=False)
    mass = RHO * 4.0 / 3.0 * math.pi * radii**3
    state = pypack.simulate(x, v, radii, scene, 0.01)
    c = np.full(3, 0.5)
    l0 = np.sum(np.cross(x - c, mass[:, None] * v), axis=0)
    l1 = np.sum(np.cross(state.positions - c, mass[:, None] * state.velocities), axis=0)
    scale = float(np.sum(mass * np.linalg.norm(x - c, axis=1) * np.linalg.norm(v, axis=1)))
    assert np.all(np.abs(l1 - l0) <= 1e-10 * scale)
    assert np.max(np.abs(state.velocities - v)) > 0.1


# --------------------------------------------------------------------------------------
# Linked cells
# --------------------------------------------------------------------------------------

def _brute_pairs(x: np.ndarray, r: np.ndarray, cutoff: float, skin: float) -> set:
    """All i < j with |x_j - x_i| < max(r_i + r_j, cutoff) + skin, by O(N^2)."""
    return {(int(i), int(j)) for i, j in brute_force_pairs(x, r, cutoff, skin)}


@pytest.mark.parametrize("dim", [2, 3])
@pytest.mark.parametrize(("cutoff_factor", "skin"), [(0.0, 0.0), (0.0, 0.002), (3.0, 0.0),
                                                      (2.5, 0.001)])
def test_linked_cells_equal_brute_force(dim: int, cutoff_factor: float, skin: float) -> None:
    """Random polydisperse positions (r in [0.002, 0.02], size ratio 10, plus one stray
    particle far away that forces enlarged cells): neighbour_pairs returns exactly the
    brute-force set, sorted by (i, j), also with a near-field cut-off of 2.5-3 r_max >
    2 r_max and a skin (the wide ones need more room than the core's first guess)."""
    rng = np.random.default_rng(11 + dim)
    n = 600 if dim == 2 else 800
    r = rng.uniform(0.002, 0.02, n)
    r[0], r[1] = 0.002, 0.02                      # exact size ratio 10
    x = rng.uniform(0.0, 0.3 if dim == 2 else 0.15, (n, dim))
    x[-1] = 5.0                                   # a stray particle, far from the rest
    cutoff = cutoff_factor * r.max()
    got = pypack.neighbour_pairs(x, r, cutoff=cutoff, skin=skin)
    assert got.shape[1] == 2
    assert np.all(got[:, 0] < got[:, 1])
    np.testing.assert_array_equal(got, sorted(map(tuple, got.tolist())))   # by (i, j)
    got_set = {(int(i), int(j)) for i, j in got}
    assert len(got_set) == len(got)               # no duplicates
    want = _brute_pairs(x, r, cutoff, skin)
    assert len(want) > n                          # a non-trivial test
    assert got_set == want


def test_linked_cells_touching_lattice() -> None:
    """A 3D square lattice with spacing just below 2r: every sphere touches exactly its
    face neighbours (brute force agrees), including along cell boundaries."""
    side = 8
    grid = np.stack(np.meshgrid(*[np.arange(side)] * 3, indexing="ij"), -1).reshape(-1, 3)
    x = grid * (2.0 * R * 0.999) + 0.1
    r = np.full(len(x), R)
    got = {(int(i), int(j)) for i, j in pypack.neighbour_pairs(x, r)}
    assert got == _brute_pairs(x, r, 0.0, 0.0)
    assert len(got) == 3 * side * side * (side - 1)   # face neighbours of a cube lattice


# --------------------------------------------------------------------------------------
# Step stability and threads
# --------------------------------------------------------------------------------------

def test_too_large_step_raises_unstable_step_error() -> None:
    """E = 1e12 Pa, dt = 1e-4 s and a head-on collision at 1 m/s: t_c of eq. 23 is about
    1.4e-5 s, so dt > 7 t_c; simulate raises UnstableStepError (never returns NaN), and
    its message names the Hertz step t_c/5 with the value of eq. 23 for the scene's
    impact speed sqrt(2 g h0) and smallest particles (pair or wall), here computed."""
    g = 2.0
    scene = make_scene(3, xi=0.0, g=g, dt=1.0e-4, young=1.0e12)
    x = [[0.5 - R - 5e-4, 0.5, 0.5], [0.5 + R + 5e-4, 0.5, 0.5]]
    v = [[0.5, 0.0, 0.0], [-0.5, 0.0, 0.0]]
    with pytest.raises(pypack.UnstableStepError) as err:
        pypack.simulate(x, v, [R, R], scene, 0.1)
    msg = str(err.value)
    assert "Hertz step" in msg
    estar = 1.0e12 / (2.0 * (1.0 - POISSON**2))
    vimp = math.sqrt(2.0 * g * scene.layers.thickness)
    step = min(hertz_tc(MASS / 2.0, R / 2.0, estar, vimp), hertz_tc(MASS, R, estar, vimp)) / 5.0
    numbers = [float(s) for s in re.findall(r"\d\.\d+e[-+]\d+", msg)]
    assert any(abs(s - step) <= 1e-3 * step for s in numbers), (msg, step)


def _dense_bed() -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
    """600 spheres (r in [0.985, 1] R) on a 10 x 10 x 6 lattice of spacing 1.98 R with
    a little jitter: about 1100 initial contacts; random velocities of 0.05 m/s."""
    rng = np.random.default_rng(7)
    nx, ny, nz = 10, 10, 6
    grid = np.stack(np.meshgrid(np.arange(nx), np.arange(ny), np.arange(nz), indexing="ij"),
                    -1).reshape(-1, 3)
    radii = rng.uniform(0.985 * R, 1.0 * R, len(grid))
    spacing = 1.98 * R
    x = 1.02 * R + grid * spacing + rng.uniform(-0.01, 0.01, grid.shape) * R
    v = rng.normal(0.0, 0.05, x.shape)
    length = 2.04 * R + (nx - 1) * spacing
    return x, v, radii, length


def _compare_threads(scene: pypack.Scene, steps: int) -> tuple[pypack.State, pypack.State]:
    x, v, radii, _ = _dense_bed()
    assert len(pypack.neighbour_pairs(x, radii)) > 1000          # dense: many contacts
    one = pypack.simulate(x, v, radii, scene, steps * scene.dynamics.dt, threads=1)
    two = pypack.simulate(x, v, radii, scene, steps * scene.dynamics.dt, threads=2)
    assert two.info["threads"] == 2 and one.info["steps"] == two.info["steps"] == steps
    pairs = [(one.positions, two.positions), (one.velocities, two.velocities)]
    if one.spins is not None:
        pairs.append((one.spins, two.spins))
    for a, b in pairs:
        assert np.max(np.abs(a - b)) <= 1e-10 * np.max(np.abs(a))
    # the bed really interacted: velocities changed by far more than gravity alone
    assert np.max(np.abs(one.velocities - v)) > 0.1
    return one, two


def test_threads_agree_to_round_off_frictionless_bed() -> None:
    """Dense bed of 600 spheres (more than the 256-particle OpenMP chunk, so both threads
    work), gravity, xi = 0.1, mu = 0, rotations on, 500 steps: threads = 2 and
    threads = 1 give positions and velocities equal to 1e-10 relative."""
    x, v, radii, length = _dense_bed()
    scene = make_scene(3, xi=0.1, mu=0.0, g=2.0, dt=1.0e-5, rotations=True, length=length)
    _compare_threads(scene, 500)


def test_threads_agree_to_round_off_frictional_bed() -> None:
    """The same bed with mu = 0.2 and rotations on (moments in the threaded pair loop):
    positions, velocities and spins equal to 1e-10 relative after 25 steps. The horizon
    is short on purpose: with continuous-sliding friction, near-stick contacts amplify
    round-off by ~1e5 per 70 steps in this bed (so after 300 steps even two threads = 2
    runs differ at 1e-4); a threading error would show at O(1) on the first step."""
    x, v, radii, length = _dense_bed()
    scene = make_scene(3, xi=0.1, mu=0.2, g=2.0, dt=1.0e-5, rotations=True, length=length)
    one, _ = _compare_threads(scene, 25)
    assert np.max(np.abs(one.spins)) > 1.0                  # friction produced moments
