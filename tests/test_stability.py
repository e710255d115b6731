"""Stability on stiff and extreme cases, and clear errors for wrong input.

Fast versions of the cases of workflows/stability/run.py. Each case must end either in a
correct pack -- checked independently of the core by pypack.testing.checks.check_pack:
finite state, no particle through a wall, pair overlaps (brute force) below 5% of the
smaller radius, the bed settled, H_d reached and a jammed 2D density -- or in a clear
error: UnstableStepError naming the Hertz step t_c/5 of eq. 23 of the paper,
RSASaturationError naming the RSA limit, ParameterError naming the parameter. The
FORMERLY_UNCAUGHT cases were found by the stability workflow; the third field says what
happened before the fix.
"""

from __future__ import annotations

import copy
import math
import re
import subprocess
import sys
from typing import Any

import numpy as np
import pytest

import pypack
from pypack.analysis.contacts import contacts_per_particle
from pypack.scene.container import set_dotted
from pypack.scene.physics import hertz_step, scene_collision_time
from pypack.testing.checks import brute_force_pairs, pack_problems
from pypack.testing.collision import head_on

#: 2D scene of the paper's material, forces and settle time: 0.2 m wide, H_d = 0.06 m,
#: ~40 discs.
SMALL: dict[str, Any] = {
    "domain": {"dimension": 2, "length": 0.2, "height": 0.06},
    "particles": {"radius": 0.01},
    "layers": {"thickness": 0.05},
    "dynamics": {"settle_time": 1.0},
}


def scene(base: dict[str, Any] | None = None, **changes: Any) -> pypack.Scene:
    s = pypack.Scene.from_dict(copy.deepcopy(base or SMALL))
    return s.replace(**changes) if changes else s


def scene_with(key: str, value: Any, base: dict[str, Any] | None = None) -> pypack.Scene:
    """The scene with one raw value set (bypassing nothing: Scene validates it)."""
    data = copy.deepcopy(base or SMALL)
    set_dotted(data, key, value)
    return pypack.Scene.from_dict(data)


def assert_correct_pack(pack: pypack.Pack, loose_ok: bool = False,
                        at_rest: bool = True) -> None:
    """No failed check of pypack.testing.checks.check_pack (phi in (0.70, 0.92) in 2D
    unless loose_ok; the kinetic energy per particle below 1% of m g d if at_rest)."""
    assert pack_problems(pack, loose_ok=loose_ok, at_rest=at_rest) == []


# --------------------------------------------------------------------------------------
# Stiff contacts
# --------------------------------------------------------------------------------------

@pytest.mark.parametrize("young", [1.0e10, 1.0e12])
def test_stiff_contacts_with_auto_step_give_correct_packs(young: float) -> None:
    """E = 1e10 and 1e12 Pa (100 and 10^4 times the paper's) with dt = "auto" (t_c/5 of
    eq. 23, ~2e-5 and ~3.4e-6 s): a correct pack; the step used is the Hertz step."""
    s = scene(**{"material.young": young, "dynamics.dt": "auto"})
    pack = pypack.generate(s, 1)
    assert pack.info["dt"] == pytest.approx(hertz_step(s), rel=1e-12)
    assert pack.info["dt"] < 1e-4 / 4
    assert_correct_pack(pack)


@pytest.mark.parametrize("young", [3.0e9, 1.0e10, 1.0e11, 1.0e12])
def test_stiff_contacts_with_paper_step_raise_naming_the_hertz_step(young: float) -> None:
    """The paper's dt = 1e-4 s with E >= 3e9 Pa (dt >= 0.58 t_c): UnstableStepError, never
    NaN or a pack, and the message gives the scene's Hertz step t_c/5 (eq. 23)."""
    s = scene(**{"material.young": young})
    with pytest.raises(pypack.UnstableStepError) as err:
        pypack.generate(s, 1)
    msg = str(err.value)
    assert "Hertz step" in msg
    assert f"{hertz_step(s):.3e}" in msg
    assert "dynamics.dt" in msg


def test_paper_step_on_1e9_contacts_raises() -> None:
    s = scene(**{"material.young": 1.0e9})
    assert 1e-4 / scene_collision_time(s) > 1.0 / 3.0
    with pytest.raises(pypack.UnstableStepError, match="Hertz step"):
        pypack.generate(s, 1)


def test_forward_euler_undamped_collision_gains_energy_at_any_step() -> None:
    """Plain forward Euler (docs/model.md §3) on an undamped head-on collision: e > 1 already at
    dt = t_c/200 (e - 1 ~ 5.6 dt/t_c); Algorithm 2 keeps |e - 1| < 1e-4 there."""
    r, v = 0.01, 1.0
    mass = 1000.0 * 4 / 3 * math.pi * r**3
    estar = 1.0e8 / (2.0 * (1.0 - 0.25**2))
    tc = 2.868 * ((mass / 2) ** 2 / (r / 2 * estar**2 * v)) ** 0.2
    out = {}
    for integ in ("forward-euler", "algorithm2"):
        s = pypack.Scene.from_dict({
            "domain": {"dimension": 2, "length": 1.0, "height": 1.0},
            "material": {"damping": 0.0, "friction": 0.0},
            "forces": {"gravity": 0.0, "drag": 0.0},
            "dynamics": {"dt": tc / 200, "integrator": integ, "rotations": False}})
        out[integ] = head_on(s, v, radius=r, gap=2e-4, after=2 * tc).restitution
    assert out["forward-euler"] > 1.02
    assert abs(out["algorithm2"] - 1.0) < 1e-4


# --------------------------------------------------------------------------------------
# Extreme sizes
# --------------------------------------------------------------------------------------

RATIO: dict[str, Any] = {
    "domain": {"dimension": 2, "length": 0.2, "height": 0.06},
    "particles": {"distribution": "gaussian", "mean": 0.008, "std": 0.004, "min": 0.002,
                  "max": 0.02},
    "layers": {"thickness": 0.1, "density": 0.35},
    "dynamics": {"settle_time": 1.0, "dt": "auto"},
}


def test_size_ratio_one_to_ten_pack_is_correct_and_grid_exact() -> None:
    """Gaussian radii truncated to [0.002, 0.02] m (1:10) with dt = "auto" (set by the
    smallest): a correct pack, radii spanning at least 1:5, and the core's cell grid
    (cells sized by r_max) finds exactly the brute-force neighbour pairs of the pack."""
    pack = pypack.generate(scene(RATIO), 0)
    assert_correct_pack(pack)
    r, x = pack.radii, pack.positions
    assert r.max() / r.min() > 5.0
    skin = 0.2 * r.max()
    got = {(int(i), int(j)) for i, j in pypack.neighbour_pairs(x, r, skin=skin)}
    want = {(int(i), int(j)) for i, j in brute_force_pairs(x, r, skin=skin)}
    assert got == want and len(want) > len(r)


def test_size_ratio_one_to_ten_with_paper_step_raises() -> None:
    """The same radii with dt = 1e-4 s: the smallest discs (t_c/5 = 2.5e-5 s) make the
    step unstable: UnstableStepError naming the Hertz step of the smallest particles."""
    s = scene(RATIO, **{"dynamics.dt": 1e-4})
    with pytest.raises(pypack.UnstableStepError) as err:
        pypack.generate(s, 0)
    assert f"{hertz_step(s):.3e}" in str(err.value)


def test_tiny_particles_pack_is_correct() -> None:
    """r = 1e-4 m (L = 20 d, H_d = 5 d), no drag, dt = "auto" (~2e-6 s): a correct pack."""
    tiny = {"domain": {"dimension": 2, "length": 4e-3, "height": 1e-3},
            "particles": {"radius": 1e-4}, "layers": {"thickness": 1e-3},
            "forces": {"drag": 0.0}, "dynamics": {"settle_time": 0.06, "dt": "auto"}}
    pack = pypack.generate(scene(tiny), 0)
    assert pack.info["dt"] < 3e-6
    assert_correct_pack(pack)


def test_auto_step_respects_the_drag_time() -> None:
    tiny = {"domain": {"dimension": 2, "length": 4e-3, "height": 1e-3},
            "particles": {"radius": 1e-4}, "layers": {"thickness": 1e-3},
            "dynamics": {"settle_time": 0.02, "dt": "auto"}}
    try:
        pypack.generate(scene(tiny), 0)
    except pypack.UnstableStepError as exc:
        pytest.fail(f"dt = auto is unstable: {exc}")
    except pypack.ParameterError as exc:
        assert "drag" in str(exc)


def test_tall_column_h_over_r_500_is_stable_and_carries_its_weight() -> None:
    """250 discs stacked in a channel 2.2 r wide (H / r = 500), mu = 0, xi = 0.5, the
    paper's dt = 1e-4 s, started at the static Hertz overlaps: after 0.2 s nothing has
    blown up and the floor overlap is Hertz's for the weight of 250 discs (1%), the
    deepest load of a 500 r pack."""
    n, r, g = 250, 0.01, 2.0
    s = pypack.Scene.from_dict({
        "domain": {"dimension": 2, "length": 2.2 * r, "height": 2 * n * r},
        "particles": {"radius": r},
        "material": {"damping": 0.5, "friction": 0.0},
        "forces": {"gravity": g, "drag": 0.0},
        "dynamics": {"dt": 1e-4}})
    mass = 1000.0 * 4 / 3 * math.pi * r**3
    estar = 1.0e8 / (2.0 * (1.0 - 0.25**2))

    def hertz(force: float, rstar: float) -> float:
        return (3.0 * force / (4.0 * estar * math.sqrt(rstar))) ** (2.0 / 3.0)

    y = np.empty(n)
    y[0] = r - hertz(n * mass * g, r)
    for k in range(n - 1):
        y[k + 1] = y[k] + 2 * r - hertz((n - 1 - k) * mass * g, r / 2)
    x = np.column_stack([np.full(n, 1.1 * r), y])
    st = pypack.simulate(x, np.zeros((n, 2)), np.full(n, r), s, 0.2)
    assert np.all(np.isfinite(st.positions))
    assert np.all(st.positions[:, 0] == 1.1 * r)
    assert r - st.positions[0, 1] == pytest.approx(hertz(n * mass * g, r), rel=0.01)
    assert st.info["max_overlap"] < 0.01


# --------------------------------------------------------------------------------------
# Extreme parameters
# --------------------------------------------------------------------------------------

@pytest.mark.parametrize("changes", [
    {"material.damping": 0.0},                          # elastic: friction and drag settle it
    {"material.damping": 1.0},
    {"material.damping": 1.0, "dynamics.dt": "auto"},
    {"material.friction": 0.0},
    {"material.friction": 1.0},
], ids=["xi=0", "xi=1", "xi=1-auto", "mu=0", "mu=1"])
def test_extreme_material_parameters_give_correct_packs(changes: dict[str, Any]) -> None:
    assert_correct_pack(pypack.generate(scene(**changes), 0))


def test_damping_above_one_is_rejected() -> None:
    with pytest.raises(pypack.ParameterError, match="material.damping"):
        scene(**{"material.damping": 1.5})


@pytest.mark.parametrize("beta", [6.0, 12.0])
def test_strong_nearfield_repulsion_with_cutoff(beta: float) -> None:
    """Near-field repulsion alpha2 d^-beta2 (beta2 = 6, 12) equal to the weight m g at
    contact, cut off at 2.5 r: a correct pack (the law is steep but the Hertz step still
    resolves it)."""
    weight = 1000.0 * 4 / 3 * math.pi * 0.01**3 * 2.0
    s = scene(**{"forces.nearfield": {"alpha2": weight * 0.02**beta, "beta2": beta,
                                      "cutoff": 0.025}})
    assert_correct_pack(pypack.generate(s, 0))


def test_layer_density_beyond_rsa_saturation_raises() -> None:
    """phi0 = 0.56 (above 2D RSA saturation, 0.547) in a slab 7.5 diameters thick:
    RSASaturationError naming the reachable density; phi0 = 0.5 still packs."""
    base = {"domain": {"dimension": 2, "length": 0.3, "height": 0.15},
            "particles": {"radius": 0.01}, "layers": {"thickness": 0.15},
            "dynamics": {"settle_time": 1.0}}
    with pytest.raises(pypack.RSASaturationError, match="0.547"):
        pypack.generate(scene(base, **{"layers.density": 0.56}), 0)
    assert_correct_pack(pypack.generate(scene(base, **{"layers.density": 0.5}), 0))


def test_zero_gravity_with_nearfield_attraction() -> None:
    """g = 0, attraction alpha1 d^-2 within 3 r as the only jamming force: the layers
    cluster (contacts form) without blowing up or leaving the box; the pack is loose,
    since nothing pulls it down, and the clusters may still drift (no rest test).
    dt = "auto" has no impact speed: a ParameterError."""
    nf = {"alpha1": 1e-5, "beta1": 2.0, "cutoff": 0.03}
    pack = pypack.generate(scene(**{"forces.gravity": 0.0, "forces.nearfield": nf}), 0)
    assert_correct_pack(pack, loose_ok=True, at_rest=False)
    assert contacts_per_particle(pack.positions, pack.radii) > 1.0    # clustered: Z > 1
    with pytest.raises(pypack.ParameterError, match="forces.gravity"):
        pypack.generate(scene(**{"forces.gravity": 0.0, "forces.nearfield": nf,
                                 "dynamics.dt": "auto"}), 0)


def test_ke_stop_does_not_end_a_stage_before_the_layer_has_fallen() -> None:
    s = scene(**{"dynamics.ke_stop": 1e-6})
    pack = pypack.generate(s, 0)
    fall_steps = math.sqrt(2 * s.layers.thickness / s.forces.gravity) / 1e-4
    assert np.all(pack.layers["steps"] >= fall_steps)
    assert_correct_pack(pack)


# --------------------------------------------------------------------------------------
# Wrong input: a clear ParameterError naming the parameter
# --------------------------------------------------------------------------------------

CAUGHT = [
    ("domain.length", math.nan), ("domain.length", 0.0), ("domain.length", -1.0),
    ("domain.length", 0.015),                        # narrower than one particle
    ("domain.height", math.nan), ("domain.height", 0.0), ("domain.height", -0.1),
    ("particles.radius", math.nan), ("particles.radius", 0.0), ("particles.radius", -0.01),
    ("particles.density", math.nan), ("particles.density", 0.0),
    ("material.young", math.nan), ("material.young", -1.0), ("material.poisson", math.inf),
    ("material.damping", math.nan), ("material.friction", math.nan),
    ("forces.gravity", math.nan), ("forces.drag", -0.1),
    ("layers.thickness", math.nan), ("layers.thickness", 0.015),   # < one diameter
    ("layers.density", math.nan), ("layers.density", 1.0),
    ("dynamics.dt", math.nan), ("dynamics.dt", 0.0), ("dynamics.dt", -1e-4),
    ("dynamics.settle_time", math.nan), ("dynamics.settle_time", 0.0),
    ("dynamics.ke_stop", math.nan), ("dynamics.skin", 0.0),
]


@pytest.mark.parametrize(("key", "value"), CAUGHT, ids=[f"{k}={v}" for k, v in CAUGHT])
def test_wrong_scene_value_raises_parameter_error_naming_it(key: str, value: float) -> None:
    with pytest.raises(pypack.ParameterError, match=re.escape(key)):
        pypack.generate(scene_with(key, value), 0)


FORMERLY_UNCAUGHT = [
    ("domain.length", math.inf, "OverflowError in generate"),
    ("domain.height", math.inf, "OverflowError in generate"),
    ("layers.thickness", math.inf, "OverflowError in generate"),
    ("dynamics.settle_time", math.inf, "OverflowError in simulate"),
    ("particles.density", math.inf, "UnstableStepError after 1 step"),
    ("material.young", math.inf, "UnstableStepError blaming the step"),
    ("material.wall_young", math.inf, "UnstableStepError blaming the step"),
    ("material.friction", math.inf, "UnstableStepError (non-finite state)"),
    ("forces.gravity", math.inf, "UnstableStepError (non-finite state)"),
    ("forces.drag", math.inf, "UnstableStepError (non-finite state)"),
    ("dynamics.dt", math.inf, "accepted: 0 steps per stage, an unsettled pack"),
    ("dynamics.dt", 1.0, "accepted: dt > settle_time gives 0 steps, an unsettled pack"),
    ("dynamics.ke_stop", math.inf, "accepted: every stage ends after 100 steps"),
    ("dynamics.skin", math.inf, "accepted: one cell, O(N^2) neighbour search"),
    ("forces.fluid_velocity", [math.nan, 0.0], "UnstableStepError (non-finite state)"),
    ("forces.fluid_velocity", [math.inf, 0.0], "UnstableStepError (non-finite state)"),
    ("forces.nearfield", {"alpha1": 1e-6, "beta1": 2.0, "cutoff": math.inf},
     "accepted: infinite cut-off, O(N^2)"),
]


@pytest.mark.parametrize(
    ("key", "value", "before"),
    [pytest.param(k, v, t) for k, v, t in FORMERLY_UNCAUGHT],
    ids=[f"{k}={v}" for k, v, _ in FORMERLY_UNCAUGHT])
def test_non_finite_or_inconsistent_scene_value_raises_parameter_error(
        key: str, value: Any, before: str) -> None:
    """Infinite values pass the scene's range checks (an open upper bound of inf is
    tested as value > inf, which inf is not), and a step longer than the settling time
    leaves no step at all; each should be a ParameterError naming the key."""
    with pytest.raises(pypack.ParameterError, match=re.escape(key)):
        s = scene_with(key, value, dict(SMALL, dynamics={"settle_time": 0.2}))
        pypack.generate(s, 0)


X2 = np.array([[0.05, 0.05], [0.1, 0.05]])
V2 = np.zeros((2, 2))


@pytest.mark.parametrize(("kwargs", "name"), [
    ({"positions": [[math.nan, 0.05], [0.1, 0.05]]}, "positions"),
    ({"velocities": [[math.inf, 0.0], [0.0, 0.0]]}, "velocities"),
    ({"radii": [0.0, 0.01]}, "radii"),
    ({"radii": [-0.01, 0.01]}, "radii"),
    ({"radii": [math.nan, 0.01]}, "radii"),
    ({"duration": math.nan}, "duration"),
    ({"duration": -1.0}, "duration"),
    ({"positions": [[0.05, 0.05, 0.0], [0.1, 0.05, 0.0]]}, "positions"),
], ids=["pos-nan", "vel-inf", "r=0", "r<0", "r-nan", "t-nan", "t<0", "pos-shape"])
def test_wrong_simulate_input_raises_parameter_error(kwargs: dict[str, Any], name: str) -> None:
    args = {"positions": X2, "velocities": V2, "radii": [0.01, 0.01], "duration": 0.01}
    args.update(kwargs)
    with pytest.raises(pypack.ParameterError, match=name):
        pypack.simulate(args["positions"], args["velocities"], args["radii"], scene(),
                        args["duration"])


SIMULATE_FORMERLY_UNCAUGHT = [
    ("spins-nan", {"spins": [math.nan, 0.0]}, "spins", "accepted: NaN spins are returned"),
    ("spins-inf", {"spins": [math.inf, 0.0]}, "spins", "accepted: inf spins are returned"),
    ("t-inf", {"duration": math.inf}, "duration", "OverflowError"),
    ("N=0", {"positions": np.zeros((0, 2)), "velocities": np.zeros((0, 2)), "radii": []},
     "positions", "bare ValueError from f2py (unexpected array size)"),
    ("outside-walls", {"positions": [[-0.05, 0.05], [0.1, 0.05]]}, "positions",
     "UnstableStepError 'unstable time step ... after 0 steps'"),
    ("overlapping", {"positions": [[0.05, 0.05], [0.051, 0.05]]}, "positions",
     "UnstableStepError 'unstable time step ... after 0 steps'"),
]


@pytest.mark.parametrize(
    ("kwargs", "name"),
    [pytest.param(kw, nm, id=i) for i, kw, nm, t in SIMULATE_FORMERLY_UNCAUGHT])
def test_wrong_simulate_input_not_yet_caught(kwargs: dict[str, Any], name: str) -> None:
    """Should be a ParameterError naming the argument (N = 0 may instead return an empty
    State); the third field says what happened before the fix."""
    args: dict[str, Any] = {"positions": X2, "velocities": V2, "radii": [0.01, 0.01],
                            "duration": 0.01, "spins": None}
    args.update(kwargs)
    try:
        st = pypack.simulate(args["positions"], args["velocities"], args["radii"], scene(),
                             args["duration"], spins=args["spins"])
    except pypack.ParameterError as exc:
        assert name in str(exc)
        return
    assert len(args["radii"]) == 0 and st.positions.shape == (0, 2), "accepted wrong input"


def test_far_away_particle_does_not_crash() -> None:
    """A finite but absurd position (y = 1e8 m) must give a ParameterError or a result,
    never a crash; run in a child process."""
    code = ("import numpy as np, pypack\n"
            "s = pypack.Scene.from_dict({'domain': {'dimension': 2, 'length': 0.2, "
            "'height': 0.06}})\n"
            "try:\n"
            "    pypack.simulate([[0.05, 1e8], [0.1, 0.05]], np.zeros((2, 2)), [0.01, 0.01],"
            " s, 0.01)\n"
            "except pypack.ParameterError:\n"
            "    pass\n")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, timeout=120)
    assert proc.returncode == 0, f"exit status {proc.returncode}: {proc.stderr.decode()[-300:]}"


def test_overlap_at_a_resolved_step_blames_the_load_not_the_step() -> None:
    """dt = t_c/10 resolves every collision, but dynamics.max_overlap = 2e-3 is below the
    overlap the impacts of a falling layer make (Hertz: ~1e-2 r at sqrt(2 g h0)) though
    above the static one (~3e-4 r): the error must not advise a smaller step (which would
    fail the same way) but the stiffness, the drop or the bound."""
    base = {"domain": {"dimension": 2, "length": 0.2, "height": 0.05},
            "particles": {"radius": 0.01}, "layers": {"thickness": 0.05},
            "dynamics": {"settle_time": 0.5, "max_overlap": 2e-3}}
    s = scene(base)
    s = s.replace(**{"dynamics.dt": scene_collision_time(s) / 10.0})
    with pytest.raises(pypack.UnstableStepError, match="within the Hertz step") as info:
        pypack.generate(s, 0)
    assert "smaller dynamics.dt" not in str(info.value)
    assert "material.young" in str(info.value)
