"""Contact laws with history (docs/model.md §2): the Mindlin tangential spring and the
sds rolling resistance, checked against numbers derived by hand.

- Stick: a sphere on the floor under a tangential load F below mu F_n stays at the
  elastic displacement F / k_t, k_t = 8 G* a, a = sqrt(delta r*), delta the static Hertz
  overlap under its weight (G* = 1 / ((2 - nu_i) / G_i + (2 - nu_j) / G_j)).
- Slip: above mu F_n it slides with the Coulomb force: under a drag load c (v_f - v) its
  terminal speed is v_f - mu m g / c.
- Identity: a history survives neighbour-list rebuilds, settling stages, periodic seams
  and the curved wall of a cylinder, to round-off; a contact that opens drops it.
- Rolling: a sphere rolling on the floor with sds slows at (5/7) mu_r g (the rolling
  moment mu_r F_n r against the spin, with no slip at the contact) and stops after
  v0^2 / (2 (5/7) mu_r g).

The tangential load is the drag of a fluid moving at v_f (``forces.fluid_velocity``):
at rest it is c v_f, a constant force through the centre.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import pypack
from pypack.errors import ParameterError
from pypack.native.state import ContactHistory

R = 0.01              # m
RHO = 1000.0          # kg/m^3
YOUNG = 1.0e8         # Pa
POISSON = 0.25
G = 9.81
MASS = RHO * 4.0 / 3.0 * math.pi * R**3
E_STAR = YOUNG / (2.0 * (1.0 - POISSON**2))
SHEAR = YOUNG / (2.0 * (1.0 + POISSON))
G_STAR = 1.0 / (2.0 * (2.0 - POISSON) / SHEAR)      # two bodies of one material
MU = 0.2
DRAG = 0.05           # N s/m: m / c = 0.084 s


def scene(dim: int = 3, *, mu: float = MU, vf: float = 0.0, drag: float = DRAG,
          rotations: bool = False, length: float = 0.2, period: bool = False,
          cylinder: float | None = None, g: float = G, **material: object) -> pypack.Scene:
    """A Mindlin scene with the tests' material; ``material`` adds or replaces keys."""
    if cylinder is not None:
        domain = {"dimension": 3, "shape": "cylinder", "radius": cylinder, "height": 0.1}
    else:
        domain = {"dimension": dim, "length": length, "height": 0.1}
        if dim == 3:
            domain["width"] = length
        if period:
            domain["periodic"] = True
    fluid = [vf, 0.0, 0.0] if dim == 3 else [vf, 0.0]
    return pypack.Scene.from_dict({
        "domain": domain,
        "particles": {"density": RHO, "radius": R},
        "material": {"young": YOUNG, "poisson": POISSON, "damping": 0.1, "friction": mu,
                     "tangential": "mindlin", **material},
        "forces": {"gravity": g, "drag": drag, "fluid_velocity": fluid},
        "dynamics": {"rotations": rotations, "dt": 2.0e-5},
    })


def resting_overlap(force: float, rstar: float = R) -> float:
    """delta solving force = (4/3) E* sqrt(r*) delta^(3/2)."""
    return (3.0 * force / (4.0 * E_STAR * math.sqrt(rstar))) ** (2.0 / 3.0)


def mindlin_stiffness(delta: float, rstar: float = R) -> float:
    """k_t = 8 G* sqrt(delta r*)."""
    return 8.0 * G_STAR * math.sqrt(delta * rstar)


def on_floor(dim: int, x0: float = 0.1) -> tuple[np.ndarray, np.ndarray]:
    delta = resting_overlap(MASS * G)
    x = np.array([[x0, 0.1, R - delta]]) if dim == 3 else np.array([[x0, R - delta]])
    return x, np.zeros_like(x)


# ----------------------------------------------------------------------------- stick, slip

@pytest.mark.parametrize("dim", [3, 2])
def test_stick_holds_the_elastic_displacement(dim: int) -> None:
    """A load 0.3 mu m g (its step start overshoots to 0.6 mu m g: no slip) moves the
    sphere by F / k_t and no further; the history is that displacement."""
    load = 0.3 * MU * MASS * G
    x, v = on_floor(dim)
    state = pypack.simulate(x, v, [R], scene(dim, vf=load / DRAG), 0.5)
    k_t = mindlin_stiffness(resting_overlap(MASS * G))
    assert state.positions[0, 0] - x[0, 0] == pytest.approx(load / k_t, rel=1e-6)
    assert np.abs(state.velocities).max() < 1e-9
    h = state.history
    assert h is not None and h.pairs.tolist() == [[0, -1]]
    assert h.values[0, 0] == pytest.approx(load / k_t, rel=1e-6)
    assert np.all(h.values[0, 1:] == 0.0)


@pytest.mark.parametrize("dim", [3, 2])
def test_slip_has_the_coulomb_force(dim: int) -> None:
    """A load 2 mu m g: the sphere slides, and its terminal speed (after 12 m / c) is
    v_f - mu m g / c, the friction being mu F_n exactly."""
    vf = 2.0 * MU * MASS * G / DRAG
    x, v = on_floor(dim, x0=0.02)
    state = pypack.simulate(x, v, [R], scene(dim, vf=vf, length=1.5), 1.0)
    terminal = vf - MU * MASS * G / DRAG
    expected = terminal * (1.0 - math.exp(-1.0 / (MASS / DRAG)))
    assert state.velocities[0, 0] == pytest.approx(expected, rel=2e-3)


def test_sliding_law_carries_no_history() -> None:
    """The paper's law (the default) keeps no history, whatever is passed in."""
    sliding = scene(tangential="sliding")
    x, v = on_floor(3)
    given = ContactHistory(np.array([[0, -1]]), np.ones((1, 6)))
    state = pypack.simulate(x, v, [R], sliding, 0.01, history=given)
    assert state.history is None


# ------------------------------------------------------------------------------ identity

def _stack(x0: float = 0.1, tilt: float = 0.08) -> tuple[np.ndarray, np.ndarray]:
    """B on the floor, A resting on B with its line of centres tilted by ``tilt`` rad
    from the vertical (tan tilt < mu: it sticks)."""
    lower = [x0, 0.1, R - resting_overlap(2.0 * MASS * G)]
    d = 2.0 * R - resting_overlap(MASS * G * math.cos(tilt), R / 2.0)
    upper = [x0 + d * math.sin(tilt), 0.1, lower[2] + d * math.cos(tilt)]
    return np.array([lower, upper]), np.zeros((2, 3))


def test_history_survives_neighbour_list_rebuilds() -> None:
    """A stack in a stick phase gives the same positions, to round-off, whether or not a
    free-falling sphere far away forces a list rebuild every few steps."""
    x, v = _stack()
    quiet = pypack.simulate(x, v, [R, R], scene(drag=0.0), 0.2)
    faller = np.vstack([x, [0.9 * 0.2, 0.9 * 0.2, 0.09]])
    busy = pypack.simulate(faller, np.zeros((3, 3)), [R, R, R],
                           scene(drag=0.0, g=G), 0.12)
    quiet_short = pypack.simulate(x, v, [R, R], scene(drag=0.0), 0.12)
    assert busy.info["rebuilds"] > 20 and quiet_short.info["rebuilds"] == 1
    np.testing.assert_allclose(busy.positions[:2], quiet_short.positions, rtol=0, atol=1e-13)
    # The stack does stick: it moved by its elastic settling only.
    assert np.abs(quiet.positions - x).max() < 2e-6
    assert np.abs(quiet.velocities).max() < 1e-6


def test_history_is_carried_between_stages() -> None:
    """Two stages with the history passed on = one stage of their length; without it the
    spring reloads from zero and the stack creeps (the check is sensitive)."""
    x, v = _stack(tilt=0.15)
    s = scene(drag=0.0, mu=0.2)
    whole = pypack.simulate(x, v, [R, R], s, 0.1)
    first = pypack.simulate(x, v, [R, R], s, 0.05)
    second = pypack.simulate(first.positions, first.velocities, [R, R], s, 0.05,
                             history=first.history)
    fresh = pypack.simulate(first.positions, first.velocities, [R, R], s, 0.05)
    np.testing.assert_allclose(second.positions, whole.positions, rtol=0, atol=1e-13)
    assert np.abs(fresh.positions - whole.positions).max() > 1e-9


def test_history_follows_particles_reordered_by_the_caller() -> None:
    """Rows given in another order with the history renumbered: the same motion."""
    x, v = _stack(tilt=0.15)
    s = scene(drag=0.0)
    first = pypack.simulate(x, v, [R, R], s, 0.05)
    swap = np.array([1, 0])
    again = pypack.simulate(first.positions[swap], first.velocities[swap], [R, R], s, 0.05,
                            history=first.history.renumbered(np.argsort(swap)))
    second = pypack.simulate(first.positions, first.velocities, [R, R], s, 0.05,
                             history=first.history)
    np.testing.assert_allclose(again.positions[swap], second.positions, rtol=0, atol=1e-13)


def test_history_across_a_periodic_seam() -> None:
    """The stack straddling the seam of a periodic x moves as the same stack away from it."""
    length = 0.2
    x, v = _stack(x0=length - 0.001)      # A's centre lies across the seam, at x = 0.0006
    across = pypack.simulate(x, v, [R, R], scene(drag=0.0, period=True, length=length), 0.1)
    y, w = _stack(x0=0.1)
    inside = pypack.simulate(y, w, [R, R], scene(drag=0.0, period=True, length=length), 0.1)
    assert x[1, 0] > length
    moved_across = (across.positions - x + length / 2) % length - length / 2
    np.testing.assert_allclose(moved_across, inside.positions - y, rtol=0, atol=1e-12)
    assert across.history is not None and sorted(across.history.pairs.tolist()) == [[0, -1], [0, 1]]


def test_history_on_the_cylinder_wall() -> None:
    """A sphere pressed against the curved wall by a radial load c v_f hangs on it by
    static friction, slipped down by m g / k_t of the wall contact."""
    radius = 0.1
    load = 1.0                                   # N, >> m g / mu
    delta = resting_overlap(load)
    x = np.array([[radius - R + delta, 0.0, 0.05]])
    state = pypack.simulate(x, np.zeros((1, 3)), [R], scene(cylinder=radius, mu=0.5,
                                                              vf=load / DRAG), 0.3)
    k_t = mindlin_stiffness(delta)
    assert x[0, 2] - state.positions[0, 2] == pytest.approx(MASS * G / k_t, rel=1e-3)
    assert state.history.pairs.tolist() == [[0, -2]]


def test_a_contact_that_opens_drops_its_history() -> None:
    """A sphere that bounces off the floor obliquely is in flight at the end: no history;
    caught resting at the end of a shorter stage it holds one."""
    x = np.array([[0.1, 0.1, R + 1e-4]])
    v = np.array([[0.3, 0.0, -0.5]])
    s = scene(drag=0.0, g=0.0, rotations=True)
    during = pypack.simulate(x, v, [R], s, 3e-4)
    after = pypack.simulate(x, v, [R], s, 0.01)
    assert during.history.pairs.tolist() == [[0, -1]]
    assert len(after.history) == 0 and after.velocities[0, 2] > 0.0


# ------------------------------------------------------------------------------- rolling

@pytest.mark.parametrize("dim", [3, 2])
def test_sds_rolling_slows_and_stops_as_derived(dim: int) -> None:
    """v0 = 0.1 m/s rolling (no slip): v(t) = v0 - (5/7) mu_r g t, stop after
    v0^2 / (2 (5/7) mu_r g) = 7.3 mm; at rest only the spring's elastic rocking is left."""
    mu_r, v0 = 0.1, 0.1
    x, v = on_floor(dim, x0=0.05)
    v[0, 0] = v0
    spins = np.array([0.0, v0 / R, 0.0]) if dim == 3 else np.array([-v0 / R])
    s = scene(dim, drag=0.0, rotations=True, mu=0.5, rolling="sds",
              rolling_stiffness=1000.0, rolling_friction=mu_r, length=0.3)
    decel = 5.0 / 7.0 * mu_r * G
    mid = pypack.simulate(x, v, [R], s, 0.07, spins=spins[None] if dim == 3 else spins)
    assert mid.velocities[0, 0] == pytest.approx(v0 - decel * 0.07, abs=0.01 * v0)
    end = pypack.simulate(x, v, [R], s, 0.3, spins=spins[None] if dim == 3 else spins)
    assert end.positions[0, 0] - x[0, 0] == pytest.approx(v0**2 / (2.0 * decel), rel=0.02)
    assert abs(end.velocities[0, 0]) < 0.03 * v0


# ------------------------------------------------------------------------------- the keys

@pytest.mark.parametrize(("changes", "message"), [
    ({"material.tangential": "history"}, r"material.tangential = 'history' is not allowed"),
    ({"material.rolling": "epsd"}, r"material.rolling = 'epsd' is not allowed"),
    ({"material.tangential_damping": -1.0}, r"material.tangential_damping"),
    ({"material.rolling": "sds", "material.rolling_stiffness": 0.0},
     r"material.rolling_stiffness must be > 0"),
    ({"material.rolling": "sds", "material.rolling_stiffness": 1.0,
      "dynamics.rotations": False}, r"needs dynamics.rotations = true"),
    ({"material.rolling_friction": -0.1}, r"material.rolling_friction"),
    ({"material.rolling_damping": -0.1}, r"material.rolling_damping"),
])
def test_bad_history_keys_get_one_line_errors(changes: dict, message: str) -> None:
    base = scene(rotations=True)
    with pytest.raises(ParameterError, match=message) as err:
        base.replace(**changes)
    assert "\n" not in str(err.value)


def test_bad_history_arrays_are_refused() -> None:
    x, v = on_floor(3)
    s = scene()
    for pairs, values in (([[0, 0]], np.zeros((1, 6))), ([[0, -6]], np.zeros((1, 6))),
                          ([[0, 1]], np.zeros((1, 6))), ([[0, -1]], np.zeros((1, 4)))):
        with pytest.raises(ParameterError, match="history"):
            pypack.simulate(x, v, [R], s, 0.001,
                            history=ContactHistory(np.array(pairs), values))


def test_a_scene_without_history_reads_as_before_the_keys_existed() -> None:
    """The history keys are left out of a scene's TOML while they hold their defaults, so
    a study's parts made before they existed stay current; set, they round-trip."""
    plain = scene(tangential="sliding")
    assert "tangential" not in plain.to_toml() and "rolling" not in plain.to_toml()
    full = scene(rotations=True, rolling="sds", rolling_stiffness=10.0, rolling_friction=0.1,
                 tangential_damping=0.5)
    text = full.to_toml()
    assert 'tangential = "mindlin"' in text and 'rolling = "sds"' in text
    assert pypack.Scene.from_toml_text(text) == full


# ------------------------------------------------------------------------- the time step

def test_spring_factor_of_the_mindlin_spring() -> None:
    """At one overlap k_t / k_n' = 8 G* a / (2 E* a) = 4 G*/E*, and with the spins free the
    tangential inertia is 7/2 times smaller: the tangential vibration is sqrt(3.5 x 4 G*/E*)
    times the normal one (1.73 for nu = 0.25); rotations off: below 1, so 1."""
    from pypack.scene.physics import spring_factor

    expected = math.sqrt(3.5 * 4.0 * G_STAR / E_STAR)
    assert expected == pytest.approx(math.sqrt(3.0), rel=1e-12)
    assert spring_factor(scene(rotations=True)) == pytest.approx(expected, rel=1e-12)
    assert spring_factor(scene(rotations=False)) == 1.0
    assert spring_factor(scene(rotations=True, tangential="sliding")) == 1.0
    stiff_roll = scene(rotations=True, rolling="sds", rolling_stiffness=1e9, rolling_friction=0.1)
    from pypack.scene.physics import scene_collision_time
    omega = math.sqrt(2.5 * 1e9 / MASS)
    assert spring_factor(stiff_roll) == pytest.approx(
        omega * scene_collision_time(stiff_roll) / math.pi, rel=1e-12)


def test_fast_step_and_the_step_guard_follow_the_spring_factor() -> None:
    """Scene.fast() takes t_c / (3.2 f); generate refuses a step beyond t_c / (3 f) before
    it runs, with a one-line error that names the history springs."""
    from pypack.scene.physics import check_step, scene_collision_time, spring_factor

    s = scene(rotations=True, drag=0.0)
    tc, f = scene_collision_time(s), spring_factor(s)
    assert float(s.fast().dynamics.dt) == pytest.approx(tc / (3.2 * f), rel=1e-12)
    check_step(s, tc / (3.0 * f) * 0.99)
    with pytest.raises(pypack.UnstableStepError, match="history springs") as err:
        check_step(s, tc / (3.0 * f) * 1.01)
    assert "\n" not in str(err.value)
    check_step(scene(rotations=True, drag=0.0, tangential="sliding"), tc / 3.0 * 0.99)


def test_stiff_mindlin_pack_is_stable() -> None:
    """E = 1e10 Pa with Mindlin friction, sds rolling and rotations (the spring factor's
    step): a small 2D pack settles with small overlaps."""
    s = pypack.Scene.from_dict({
        "domain": {"dimension": 2, "length": 0.1, "height": 0.04},
        "particles": {"radius": 0.005},
        "material": {"young": 1e10, "tangential": "mindlin", "rolling": "sds",
                     "rolling_stiffness": 1e4, "rolling_friction": 0.05},
        "layers": {"thickness": 0.02},
        "dynamics": {"dt": "auto", "settle_time": 0.2, "final_settle_time": 0.4},
    })
    pack = pypack.generate(s, 3, yes=True)
    assert pack.info["settled"] and pack.info["max_overlap"] < 0.01
    assert 0.75 < pack.phi < 0.92


def test_a_history_law_is_not_the_papers_example() -> None:
    """Reports compare a cell with the paper's tables only where its law is the paper's."""
    from pypack.scene.paper import example_scene, match_example

    assert match_example(example_scene("5.3")) == "5.3"
    assert match_example(pypack.Scene.from_toml("workflows/laws/example_5_3_mindlin.toml")) is None


def test_fast_settings_hold_the_deep_bed_under_mindlin_friction_only() -> None:
    """Scene.fast() adds an active zone of 8 largest diameters under Mindlin friction (its
    beds stick), none under the paper's sliding friction, and keeps a zone the scene sets."""
    from pypack.scene.paper import example_scene

    mindlin = example_scene("5.3").replace(**{"material.tangential": "mindlin"})
    assert mindlin.fast().dynamics.active_depth == 8.0
    assert example_scene("5.3").fast().dynamics.active_depth == "off"
    own = mindlin.replace(**{"dynamics.active_depth": 3.0})
    assert own.fast().dynamics.active_depth == 3.0
