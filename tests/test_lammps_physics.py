"""The physics LAMMPS is given (pypack/peer/law.py, docs/model.md §7), one sphere at a time,
against numbers derived here and not taken from pypack: the restitution of a floor impact
(the closed form of e(xi) and an ODE integration of the contact law), a sphere that slides
into rolling at 5/7 of its speed, and Hertz's static overlap at a cylinder's curved wall,
where LAMMPS uses the wall's curvature and pypack's core does not."""

from __future__ import annotations

import importlib.util
import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import solve_ivp

import pypack
from pypack.native.settle import simulate

HAS_LAMMPS = importlib.util.find_spec("lammps") is not None
needs_lammps = pytest.mark.skipif(not HAS_LAMMPS, reason='LAMMPS is not installed: pip '
                                  'install "pypack[lammps]" (workflows/engines records runs)')

R = 0.01                 # sphere radius, m
RHO = 2500.0             # kg/m^3
YOUNG, POISSON = 2.0e7, 0.3
MASS = RHO * 4.0 / 3.0 * math.pi * R**3
#: E* of a sphere on a wall of its own material, eq. 8: E / (2 (1 - nu^2)).
E_WALL = YOUNG / (2.0 * (1.0 - POISSON**2))


def hertz_overlap(force: float, rstar: float, estar: float = E_WALL) -> float:
    """Hertz's static overlap under ``force``: F = (4/3) E* sqrt(r*) delta^(3/2)."""
    return (3.0 * force / (4.0 * estar * math.sqrt(rstar))) ** (2.0 / 3.0)


def run_lammps(scene: pypack.Scene, position: Sequence[float], velocity: Sequence[float],
               duration: float, folder: Path, commands: Sequence[str] = ()
               ) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """One sphere of radius R at ``position`` with ``velocity`` (no spin), run for
    ``duration`` by the engine's own LAMMPS stage (its law, walls and forces), after the
    extra LAMMPS ``commands``. Returns its final (position, velocity, spin or None)."""
    from pypack.peer.stages import LammpsStages, write_layer

    stages = LammpsStages(scene)
    try:
        path = folder / "sphere.data"
        write_layer(str(path), np.array([position], dtype=float), np.array([R]), scene)
        stages.add_layer(str(path), 1)
        path.unlink()
        for command in commands:
            stages.lmp.command(command)
        if any(velocity):
            stages.lmp.command("velocity all set " + " ".join(repr(float(c)) for c in velocity)
                               + " units box")
        out = stages.settle(None, 0, duration)
    finally:
        stages.close()
    assert out is not None
    return out.positions[0], out.velocities[0], None if out.spins is None else out.spins[0]


def run_core(scene: pypack.Scene, position: Sequence[float], velocity: Sequence[float],
             duration: float) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """The same run in pypack's compiled core (``simulate``, Algorithm 2)."""
    state = simulate(np.array([position], dtype=float), np.array([velocity], dtype=float),
                     np.array([R]), scene, duration)
    return (state.positions[0], state.velocities[0],
            None if state.spins is None else state.spins[0])


# ------------------------------------------------------------------ floor restitution

def closed_form_restitution(xi: float) -> float:
    """e = exp(-pi q / sqrt(1 - q^2)), q = xi / sqrt(5/6) (docs/model.md §7): the e that
    makes LAMMPS's ``damping coeff_restitution`` the damping of eq. 10."""
    q = xi / math.sqrt(5.0 / 6.0)
    return math.exp(-math.pi * q / math.sqrt(1.0 - q * q))


def integrated_restitution(xi: float, clamp: bool) -> float:
    """Restitution of one normal impact under eqs. 7 and 10, m delta'' = -(k delta^1.5 +
    c delta^0.25 delta'), k = (4/3) E* sqrt(r*), c = 2 xi sqrt(2 sqrt(r*) E* m*), by a
    tight-tolerance ODE integration; with ``clamp`` the force is max(0, ...) (pypack's
    clamp, LAMMPS's ``limit_damping``). In units where k = m = v_in = 1 it reads
    s'' = -(s^1.5 + C s^0.25 s'), C = c / sqrt(m k) = 2 xi sqrt(3/2): e depends on xi
    alone."""
    c = 2.0 * xi * math.sqrt(1.5)

    def rhs(_t: float, y: np.ndarray) -> list[float]:
        s = max(y[0], 0.0)
        force = s**1.5 + c * s**0.25 * y[1]
        return [y[1], -(max(force, 0.0) if clamp else force)]

    def separated(_t: float, y: np.ndarray) -> float:
        return float(y[0])

    separated.terminal, separated.direction = True, -1     # type: ignore[attr-defined]
    sol = solve_ivp(rhs, (0.0, 50.0), [0.0, 1.0], method="DOP853", events=separated,
                    rtol=1e-11, atol=1e-14, first_step=1e-8)
    return -float(sol.y_events[0][0][1])


IMPACT_SPEED = 0.5       # m/s
GAP = 1.0e-4             # m, between the sphere and the floor at the start
STEPS_PER_CONTACT = 200


@needs_lammps
@pytest.mark.parametrize("xi", [0.1, 0.3])
@pytest.mark.parametrize("law", ["as given", "without limit_damping"])
def test_a_floor_impact_restitutes_the_damping_ratios_e(xi: float, law: str,
                                                        tmp_path: Path) -> None:
    """One sphere hits the floor head-on at 0.5 m/s (no gravity, drag or friction, so it
    flies at constant speed before and after): the rebound speed over the impact speed
    is the restitution e.

    Expected numbers, both derived here from xi: the closed form
    e = exp(-pi q / sqrt(1 - q^2)), q = xi / sqrt(5/6), is the restitution of the law
    without the clamp F_n >= 0 (LAMMPS's ``coeff_restitution`` is defined by it), so
    LAMMPS without ``limit_damping`` must give it; the law LAMMPS is given has the clamp
    (as pypack has), which restitutes more (0.7247 against 0.7074 at xi = 0.1, 0.4231
    against 0.3352 at xi = 0.3): that value comes from an ODE integration of eqs. 7 and 10
    with the clamp. pypack's core on the same impact must give it too.

    Tolerance: dt = t_c / 200 (t_c of eq. 23 at the impact speed); an explicit scheme
    resolves the start and the end of the contact to within one step, which is a
    first-order error in e, bounded by dt / t_c = 0.5 % (measured: 0.04-0.35 %, first
    order in dt). No other error enters: the flight is force-free.

    LAMMPS's velocity Verlet against pypack's Algorithm 2 (semi-implicit Euler): LAMMPS
    evaluates the forces with the half-step velocities, and semi-implicit Euler's
    velocities are exactly those half-step velocities, so the two run the same sequence
    of positions; here they start in free flight, where both velocities coincide, and
    they agree to round-off (measured 3e-16), not just within the step error."""
    from pypack.peer.law import contact_models

    t_c = 2.87 * (MASS**2 / (R * E_WALL**2 * IMPACT_SPEED)) ** 0.2
    dt = t_c / STEPS_PER_CONTACT
    scene = pypack.Scene.from_dict({
        "domain": {"dimension": 3, "length": 0.1, "width": 0.1, "height": 0.05},
        "particles": {"radius": R, "density": RHO},
        "material": {"young": YOUNG, "poisson": POISSON, "damping": xi, "friction": 0.0},
        "forces": {"gravity": 0.0, "drag": 0.0},
        "dynamics": {"rotations": False, "dt": dt}})
    start, velocity = [0.05, 0.05, R + GAP], [0.0, 0.0, -IMPACT_SPEED]
    duration = GAP / IMPACT_SPEED + 3.0 * t_c
    tolerance = dt / t_c

    commands: list[str] = []
    if law == "without limit_damping":
        pair, wall = contact_models(scene)
        assert pair.endswith(" limit_damping") and wall.endswith(" limit_damping")
        commands = [f"pair_coeff * * {pair.removesuffix(' limit_damping')}", "unfix floor",
                    f"fix floor all wall/gran granular {wall.removesuffix(' limit_damping')} "
                    "zplane 0.0 NULL"]
        expected = closed_form_restitution(xi)
    else:
        expected = integrated_restitution(xi, clamp=True)
    x, v, _ = run_lammps(scene, start, velocity, duration, tmp_path, commands)
    assert x[2] > R and v[2] > 0.0, "the sphere must have left the floor"
    assert v[0] == v[1] == 0.0
    e_lammps = v[2] / IMPACT_SPEED
    assert e_lammps == pytest.approx(expected, rel=tolerance)
    # the closed form is the integrated law without the clamp (a check of this test's
    # two references), and the clamp is far more than the tolerance here
    assert closed_form_restitution(xi) == pytest.approx(integrated_restitution(xi, False),
                                                        rel=1e-6)
    assert integrated_restitution(xi, True) > closed_form_restitution(xi) * (1 + 4 * tolerance)

    if law == "as given":
        _, v_core, _ = run_core(scene, start, velocity, duration)
        e_core = v_core[2] / IMPACT_SPEED
        assert e_core == pytest.approx(expected, rel=tolerance)
        assert e_lammps == pytest.approx(e_core, rel=1e-9)


# ---------------------------------------------------------------- sliding to rolling

@needs_lammps
@pytest.mark.parametrize("tangential", ["sliding", "mindlin"])
def test_a_sliding_sphere_ends_rolling_at_five_sevenths_of_its_speed(tangential: str,
                                                                     tmp_path: Path) -> None:
    """A sphere on the floor, rotations on, launched along x at v0 = 0.1 m/s without spin,
    friction mu = 0.2, g = 2 m/s^2. Friction mu m g at the contact point slows it (mu g)
    and spins it up (5 mu g / (2 r)) until it rolls; its angular momentum about the
    contact point, m v r + (2/5) m r^2 omega, is conserved (friction acts at that point,
    and weight and normal force pass through it), so it rolls on at v = (5/7) v0, reached
    after t* = 2 v0 / (7 mu g), having slid s = 12 v0^2 / (49 mu g). Since
    x(T) - (5/7) v0 T = s - (5/7) v0 t* = s / 6 for T > t*, the run's end gives s.

    Checked for the paper's sliding law (LAMMPS's ``linear_nohistory`` with a large
    damping multiplier) and for Mindlin's spring, in LAMMPS and in pypack's core:
    - v + (2/5) r omega_y = v0 to round-off (both integrators apply the friction impulse
      to v and its moment, arm r at a wall, to omega in the same step: exact);
    - |v / v0 - 5/7| <= mu g dt / v0: at rolling the sliding law chatters about zero slip
      by at most one step's change of slip at full friction, (7/2) mu g dt, and
      v = (5/7) v0 + (2/7) slip; Mindlin's spring comes to rest at zero slip;
    - s within 6 (mu g dt T + mu m g / k_t): the velocity is known to one step's friction
      impulse over the run time T, and Mindlin's stick ends within its elastic
      displacement mu F_n / k_t, k_t = 8 G* a (docs/model.md §2).

    Not included: sds rolling resistance, under which the rolling sphere keeps slowing at
    (5/7) mu_r g (docs/model.md §2, tests/test_contact_history.py) and has no final
    speed to compare with 5/7 v0."""
    mu, g, v0, dt = 0.2, 2.0, 0.1, 2.0e-5
    scene = pypack.Scene.from_dict({
        "domain": {"dimension": 3, "length": 0.3, "width": 0.1, "height": 0.05},
        "particles": {"radius": R, "density": RHO},
        "material": {"young": YOUNG, "poisson": POISSON, "damping": 0.3, "friction": mu,
                     "tangential": tangential},
        "forces": {"gravity": g, "drag": 0.0},
        "dynamics": {"rotations": True, "dt": dt}})
    rest = hertz_overlap(MASS * g, R)        # on the floor at its static overlap
    start = [0.02, 0.05, R - rest]
    t_star = 2.0 * v0 / (7.0 * mu * g)
    duration = 1.5 * t_star
    slide = 12.0 * v0**2 / (49.0 * mu * g)
    slack = mu * g * dt * duration
    if tangential == "mindlin":
        shear = YOUNG / (2.0 * (1.0 + POISSON))
        g_star = 1.0 / (2.0 * (2.0 - POISSON) / shear)
        slack += mu * MASS * g / (8.0 * g_star * math.sqrt(R * rest))

    results = {"lammps": run_lammps(scene, start, [v0, 0.0, 0.0], duration, tmp_path),
               "fortran": run_core(scene, start, [v0, 0.0, 0.0], duration)}
    for engine, (x, v, w) in results.items():
        assert w is not None
        assert (v[0] + 0.4 * R * w[1]) / v0 == pytest.approx(1.0, rel=1e-9), engine
        assert abs(v[0] / v0 - 5.0 / 7.0) <= mu * g * dt / v0, (engine, v[0] / v0)
        assert 6.0 * (x[0] - start[0] - 5.0 / 7.0 * v0 * duration) == pytest.approx(
            slide, abs=6.0 * slack), engine
        assert abs(v[1]) < 1e-12 and abs(v[2]) < 1e-9 and abs(x[2] - start[2]) < 1e-9


# ----------------------------------------------------- the cylinder wall's contact radius

PUSH_DRAG, PUSH_FLUID = 1.0, 0.2     # N s/m, m/s: a steady push c v_fluid = 0.2 N


@needs_lammps
@pytest.mark.parametrize("ratio", [12.0, 3.0])
def test_lammps_gives_the_cylinder_wall_its_curvature_and_the_core_does_not(
        ratio: float, tmp_path: Path) -> None:
    """A sphere in a cylinder of radius R = ratio r, on the floor, pushed radially
    against the curved wall by a steady force F = c v_fluid (the drag of eq. 4 with a
    fluid velocity, which vanishes once the sphere is at rest; no friction, spins off).
    At rest the wall carries F, and its overlap rho + r - R is Hertz's static one,
    delta = (3 F / (4 E* sqrt(r*)))^(2/3), for the contact radius r* the law uses:

    - pypack's core treats every wall as flat (docs/model.md §2): r* = r;
    - LAMMPS's ``fix wall/gran/region`` takes the radius of curvature the region reports
      for the contact, r_w, and r* = r r_w / (r + r_w) (GranularModel::check_contact,
      src/GRANULAR/granular_model.cpp); a cylinder's interior reports r_w = -2R
      (RegCylinder::surface_interior, src/region_cylinder.cpp:
      ``contact[n].radius = -2.0 * radius``; its exterior +2R, "2*radius for curved
      portion"), so r* = 2 R r / (2R - r): the concave wall of mean curvature 1/(2R).

    This test finds LAMMPS on the second to 1e-5 and the core on the first. At one
    overlap the wall's force differs by sqrt(r*/r) = sqrt(2R / (2R - r)): LAMMPS's wall
    is 2.1 % stiffer than the core's at R/r = 12 (the overlap 1.4 % smaller) and 9.5 %
    stiffer at R/r = 3 (5.9 % smaller). For scale: Hertz's elliptical contact of a sphere
    in a cylinder has the geometric-mean radius r / sqrt(1 - r/R), 1.0445 r at R/r = 12,
    where LAMMPS has 1.0435 r and the core r; r* = R r / (R - r), the circumferential
    curvature alone, is checked not to be what LAMMPS uses. The floor, a plane wall, has
    r* = r in both."""
    radius = ratio * R
    g = 2.0
    scene = pypack.Scene.from_dict({
        "domain": {"dimension": 3, "shape": "cylinder", "radius": radius, "height": 0.05},
        "particles": {"radius": R, "density": RHO},
        "material": {"young": YOUNG, "poisson": POISSON, "damping": 0.3, "friction": 0.0},
        "forces": {"gravity": g, "drag": PUSH_DRAG,
                   "fluid_velocity": [PUSH_FLUID, 0.0, 0.0]},
        "dynamics": {"rotations": False, "dt": 2.0e-5}})
    push = PUSH_DRAG * PUSH_FLUID
    start = [radius - R, 0.0, R - hertz_overlap(MASS * g, R)]     # touching the wall
    duration = 0.2                     # 19 drag times m / c; at rest to 1e-12 m/s
    flat = hertz_overlap(push, R)
    curved = hertz_overlap(push, 2.0 * radius * R / (2.0 * radius - R))
    circumferential = hertz_overlap(push, radius * R / (radius - R))
    rtol = 1e-5
    assert abs(curved / flat - 1.0) > 100 * rtol          # the predictions are told apart
    assert abs(circumferential / curved - 1.0) > 100 * rtol

    for engine, expected in (("lammps", curved), ("fortran", flat)):
        x, v, _ = (run_lammps(scene, start, [0.0] * 3, duration, tmp_path)
                   if engine == "lammps" else run_core(scene, start, [0.0] * 3, duration))
        assert np.max(np.abs(v)) < 1e-9, engine
        assert abs(x[1]) < 1e-12, engine
        overlap = math.hypot(x[0], x[1]) + R - radius
        assert overlap == pytest.approx(expected, rel=rtol), (engine, overlap, flat, curved)
        assert R - x[2] == pytest.approx(hertz_overlap(MASS * g, R), rel=rtol), engine
