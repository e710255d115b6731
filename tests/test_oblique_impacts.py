"""Oblique impacts with the Mindlin law (``material.tangential = "mindlin"``,
docs/model.md §2): a sphere on the floor and two equal spheres, by
:func:`pypack.simulate`, against numbers that do not come from pypack's core.

- Gross sliding (large angles): every contact step holds the Coulomb force mu F_n, so
  the tangential impulse is mu times the normal one. On the floor, with v_n' the
  rebound normal speed pypack gives (the normal law does not depend on the tangential
  one): (v_t - v_t') / (v_n + v_n') = mu and r omega' = (5/2) mu (v_n + v_n'). The sums
  are exact step by step (the floor's normal is fixed), so the check is to round-off.
- Stick, microslip and sliding alike: an independent step-by-step integration of the
  same equations in NumPy, written here from docs/model.md §2-3 (Hertz with damping,
  clamp F_n >= 0; the history xi turned into the tangent plane, advanced by -u dt,
  F_t = -k_t xi + eta_t u capped at mu F_n; moments r_i n x F_t; symplectic Euler),
  agrees with the compiled core to round-off.
- Two equal spheres sliding: equal spins r omega' = (5/4) mu (v_n + v_n') each, and
  the contact points' relative tangential velocity falls by (7/2) mu (v_n + v_n'). The
  line of centres turns by phi during an oblique contact (phi < v_t t_c / 2r = 5.4e-3
  rad here), so along fixed axes the friction carries a share mu phi < 6e-4 of the
  normal impulse (the spin check, 1e-3), but the normal force a share phi / mu of the
  tangential one: the 7/2 factor is checked on two spheres meeting head-on with equal
  spins (contact points sliding at 6 m/s, centres at 1 m/s), where phi < 3.3e-4 is
  turned by friction alone and weighs below (phi / mu) / 3.5 < 1e-3.

The case is Chung & Ooi (2011), test 4: alumina, r = 2.5 mm, 3.9 m/s, mu = 0.092,
e = 0.98, on a rigid plane; dt = t_c / 50.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import pypack
from pypack.export.contact import damping_ratio

R = 2.5e-3            # m
RHO = 4000.0          # kg/m^3
YOUNG = 3.8e11        # Pa
NU = 0.23
MU = 0.092
E_REST = 0.98
SPEED = 3.9           # m/s
RIGID = 1.0e30        # Pa: material.wall_young of a rigid plane
MASS = RHO * 4.0 / 3.0 * math.pi * R**3
XI = damping_ratio(E_REST)
BOX = 0.1


def e_star(e_j: float) -> float:
    """Eq. 8 for equal nu."""
    return YOUNG * e_j / (e_j * (1.0 - NU**2) + YOUNG * (1.0 - NU**2))


def g_star(e_j: float) -> float:
    """1 / ((2 - nu) / G_i + (2 - nu) / G_j), G = E / (2 (1 + nu))."""
    return 1.0 / (2.0 * (2.0 - NU) * (1.0 + NU) / YOUNG + 2.0 * (2.0 - NU) * (1.0 + NU) / e_j)


def contact_time(estar: float, mstar: float, rstar: float, vn: float) -> float:
    """Hertz: 2.868 (m*^2 / (r* E*^2 v))^(1/5)."""
    return 2.868 * (mstar**2 / (rstar * estar**2 * vn)) ** 0.2


DT_WALL = contact_time(e_star(RIGID), MASS, R, SPEED) / 50.0
DT_PAIR = contact_time(e_star(YOUNG), MASS / 2.0, R / 2.0, SPEED) / 50.0


def scene(dt: float, x_gamma_t: float) -> pypack.Scene:
    return pypack.Scene.from_dict({
        "domain": {"dimension": 3, "length": BOX, "width": BOX, "height": BOX},
        "particles": {"density": RHO, "radius": R},
        "material": {"young": YOUNG, "poisson": NU, "damping": XI, "friction": MU,
                     "tangential": "mindlin", "tangential_damping": x_gamma_t,
                     "wall_young": RIGID},
        "forces": {"gravity": 0.0, "drag": 0.0},
        "dynamics": {"rotations": True, "dt": dt},
    })


def wall_start(angle: float) -> tuple[np.ndarray, np.ndarray, float, float]:
    """Half a step's travel above the floor, moving +x and -z at ``angle`` degrees."""
    vn, vt = SPEED * math.cos(math.radians(angle)), SPEED * math.sin(math.radians(angle))
    x = np.array([[0.5 * BOX, 0.5 * BOX, R + 0.5 * vn * DT_WALL]])
    return x, np.array([[vt, 0.0, -vn]]), vn, vt


def pair_start(angle: float) -> tuple[np.ndarray, np.ndarray, float, float]:
    """Line of centres x, relative velocity v_1 - v_2 = (v_n, v_t, 0)."""
    vn, vt = SPEED * math.cos(math.radians(angle)), SPEED * math.sin(math.radians(angle))
    half = R + 0.25 * vn * DT_PAIR
    c = np.full(3, 0.5 * BOX)
    x = np.array([c - [half, 0.0, 0.0], c + [half, 0.0, 0.0]])
    return x, np.array([[vn / 2, vt / 2, 0.0], [-vn / 2, -vt / 2, 0.0]]), vn, vt


def steps_for(vn: float, dt: float, estar: float, mstar: float, rstar: float) -> int:
    """Three contact times: the impact is over and the spheres fly free."""
    return math.ceil(3.0 * contact_time(estar, mstar, rstar, vn) / dt)


# ----------------------------------------------------------------------------- replica

def _mindlin(xi: np.ndarray, n: np.ndarray, kt: float, eta: float, fcrit: float,
             u: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """One step of the history xi and the force on i (docs/model.md §2, steps 1-4)."""
    xn = float(xi @ n)
    if abs(xn) * kt > 1e-10 * fcrit:
        size = math.sqrt(float(xi @ xi))
        xi = xi - xn * n
        p = math.sqrt(float(xi @ xi))
        xi = xi * (size / p) if p > 0.0 else np.zeros(3)
    xi = xi - dt * u
    ft = -kt * xi + eta * u
    f = math.sqrt(float(ft @ ft))
    if f > fcrit:
        if np.any(xi != 0.0):
            ft = ft * (fcrit / f)
            xi = (eta * u - ft) / kt
        else:
            ft = np.zeros(3)
    return xi, ft


def _law(n: np.ndarray, delta: float, rate: float, u: np.ndarray, estar: float,
         gstar: float, rstar: float, mstar: float, x_gamma_t: float, dt: float,
         xi: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Force on i (n from i to its partner), tangential force, new history."""
    damp = 2.0 * XI * math.sqrt(2.0 * math.sqrt(rstar) * estar * mstar) * delta**0.25
    fn = max(0.0, 4.0 / 3.0 * estar * math.sqrt(rstar) * delta**1.5 + damp * rate)
    kt = 8.0 * gstar * math.sqrt(delta * rstar)
    xi, ft = _mindlin(xi, n, kt, x_gamma_t * damp, MU * fn, u, dt)
    return -fn * n + ft, ft, xi


def replica(x: np.ndarray, v: np.ndarray, nsteps: int, dt: float, x_gamma_t: float
            ) -> tuple[np.ndarray, np.ndarray]:
    """Velocities and spins after ``nsteps``: one sphere on the floor (1 row) or two
    equal spheres (2 rows, no floor contact), without spin at the start."""
    x, v = x.copy(), v.copy()
    w = np.zeros_like(v)
    inertia = 0.4 * MASS * R * R
    floor = np.array([0.0, 0.0, -1.0])           # from the particle to the wall
    xi = np.zeros(3)
    for _ in range(nsteps):
        f, t = np.zeros_like(v), np.zeros_like(w)
        if len(x) == 1:
            delta = R - x[0, 2]
            if delta > 0.0:
                dv = -v[0]
                u = dv - np.cross(w[0], R * floor)
                u = u - (u @ floor) * floor
                f[0], ft, xi = _law(floor, delta, -(dv @ floor), u, e_star(RIGID),
                                    g_star(RIGID), R, MASS, x_gamma_t, dt, xi)
                t[0] = R * np.cross(floor, ft)
            else:
                xi = np.zeros(3)
        else:
            dx = x[1] - x[0]
            d = math.sqrt(float(dx @ dx))
            if d < 2.0 * R:
                n = dx / d
                dv = v[1] - v[0]
                rate = -(dv @ n)
                u = dv + rate * n - np.cross(R * w[1] + R * w[0], n)
                fi, ft, xi = _law(n, 2.0 * R - d, rate, u, e_star(YOUNG), g_star(YOUNG),
                                  R / 2.0, MASS / 2.0, x_gamma_t, dt, xi)
                f[0], f[1] = fi, -fi
                t[0] = t[1] = R * np.cross(n, ft)
            else:
                xi = np.zeros(3)
        v = v + dt * f / MASS
        w = w + dt * t / inertia
        x = x + dt * v
    return v, w


def simulate(x: np.ndarray, v: np.ndarray, nsteps: int, dt: float, x_gamma_t: float,
             spins: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    w = np.zeros((len(x), 3)) if spins is None else spins
    state = pypack.simulate(x, v, np.full(len(x), R), scene(dt, x_gamma_t), nsteps * dt,
                            spins=w, dt=dt)
    assert state.info["steps"] == nsteps
    return state.velocities, state.spins


# ----------------------------------------------------------------------------- floor

@pytest.mark.parametrize("angle", [40.0, 60.0, 85.0])
def test_floor_sliding_impulse_is_mu_times_the_normal_one(angle: float) -> None:
    x, v, vn, vt = wall_start(angle)
    n = steps_for(vn, DT_WALL, e_star(RIGID), MASS, R)
    u, w = simulate(x, v, n, DT_WALL, 1.0)
    assert u[0, 2] > 0.0 and u[0, 1] == 0.0                    # it has left the floor
    vn_out = u[0, 2]
    assert vn_out / vn == pytest.approx(E_REST, abs=2e-3)       # the normal law: e
    assert (vt - u[0, 0]) / (vn + vn_out) == pytest.approx(MU, rel=1e-9)
    assert R * w[0, 1] == pytest.approx(2.5 * MU * (vn + vn_out), rel=1e-9)
    assert w[0, 0] == 0.0 and w[0, 2] == 0.0


@pytest.mark.parametrize(("angle", "x_gamma_t"), [(5.0, 0.0), (10.0, 0.0), (20.0, 0.0),
                                                  (10.0, 1.0), (60.0, 0.0)])
def test_floor_impact_matches_an_independent_integration(angle: float,
                                                         x_gamma_t: float) -> None:
    """Below ~30 degrees the contact sticks and slips (the tangential impulse is then
    well below mu J_n: e_t dips under the rigid 5/7); the replica follows it."""
    x, v, vn, vt = wall_start(angle)
    n = steps_for(vn, DT_WALL, e_star(RIGID), MASS, R)
    u, w = simulate(x, v, n, DT_WALL, x_gamma_t)
    ru, rw = replica(x[0:1], v, n, DT_WALL, x_gamma_t)
    np.testing.assert_allclose(u, ru, rtol=0, atol=1e-9 * SPEED)
    np.testing.assert_allclose(R * w, R * rw, rtol=0, atol=1e-9 * SPEED)
    if angle < 25.0:                     # it sticks for part of the contact: below Coulomb
        assert (vt - u[0, 0]) / (vn + u[0, 2]) < 0.99 * MU


def test_floor_stick_regime_matches_lammps() -> None:
    """The rebound LAMMPS (22Jul2025, hertz/material + mindlin + limit_damping, wall
    E = 2 E) gives for the same start and dt at 10 and 20 degrees, x_gamma_t = 0
    (workflows/impacts/results/impacts.csv, 10 digits): its Verlet, read at half
    steps, takes the same steps, so the numbers agree to round-off."""
    for angle, e_t, omega in ((10.0, 0.6985028507, 204.1822791),
                              (20.0, 0.620114802, 506.7207205)):
        x, v, vn, vt = wall_start(angle)
        u, w = simulate(x, v, steps_for(vn, DT_WALL, e_star(RIGID), MASS, R), DT_WALL, 0.0)
        assert u[0, 0] / vt == pytest.approx(e_t, rel=1e-9)
        assert w[0, 1] == pytest.approx(omega, rel=1e-9)


# ----------------------------------------------------------------------------- pair

@pytest.mark.parametrize(("angle", "x_gamma_t"), [(10.0, 0.0), (20.0, 1.0), (60.0, 0.0)])
def test_pair_impact_matches_an_independent_integration(angle: float,
                                                        x_gamma_t: float) -> None:
    x, v, vn, _ = pair_start(angle)
    n = steps_for(vn, DT_PAIR, e_star(YOUNG), MASS / 2.0, R / 2.0)
    u, w = simulate(x, v, n, DT_PAIR, x_gamma_t)
    ru, rw = replica(x, v, n, DT_PAIR, x_gamma_t)
    np.testing.assert_allclose(u, ru, rtol=0, atol=1e-9 * SPEED)
    np.testing.assert_allclose(R * w, R * rw, rtol=0, atol=1e-9 * SPEED)


@pytest.mark.parametrize("angle", [45.0, 60.0])
def test_pair_sliding_spins(angle: float) -> None:
    """Equal spins r omega' = (5/4) mu (v_n + v_n') each; momentum is conserved."""
    x, v, vn, _ = pair_start(angle)
    n = steps_for(vn, DT_PAIR, e_star(YOUNG), MASS / 2.0, R / 2.0)
    u, w = simulate(x, v, n, DT_PAIR, 0.0)
    np.testing.assert_allclose(u[0] + u[1], 0.0, rtol=0, atol=1e-15 * SPEED)
    assert w[0, 2] == pytest.approx(w[1, 2], rel=1e-12)          # the same moment on both
    vn_out = u[1, 0] - u[0, 0]
    assert vn_out / vn == pytest.approx(E_REST, abs=0.01)
    assert -R * w[0, 2] == pytest.approx(1.25 * MU * (vn + vn_out), rel=1e-3)


def test_pair_sliding_seven_halves() -> None:
    """Head-on at 1 m/s with equal spins r omega_0 = 3 m/s: the contact points slide at
    6 m/s relative to each other throughout, and that falls by (7/2) mu (v_n + v_n')."""
    vn, r_omega = 1.0, 3.0
    x, v, _, _ = pair_start(0.0)
    v = v * (vn / SPEED)
    spins = np.array([[0.0, 0.0, r_omega / R], [0.0, 0.0, r_omega / R]])
    n = steps_for(vn, DT_PAIR, e_star(YOUNG), MASS / 2.0, R / 2.0)
    u, w = simulate(x, v, n, DT_PAIR, 0.0, spins)
    vn_out = u[1, 0] - u[0, 0]
    vc = u[0, 1] - u[1, 1] + R * (w[0, 2] + w[1, 2])
    assert vc > 0.0                                                # still sliding at the end
    assert (2.0 * r_omega - vc) / (MU * (vn + vn_out)) == pytest.approx(3.5, rel=1e-3)
