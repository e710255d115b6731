"""Scene keys that nothing would read are errors, integer keys fit the compiled core,
values in range whose derived quantities double precision cannot hold are named, the
fast settings say what they changed, and generate() checks its seed.

The key sets of the radius laws are those of docs/scene.md, written out here; the
double-precision limits are IEEE 754's (largest finite 1.8e308, smallest subnormal
4.9e-324); the 32-bit limit is that of the core's default Fortran integer.
"""

from __future__ import annotations

import importlib
import math
import subprocess
import tomllib
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import pypack
from pypack import ParameterError, UnstableStepError
from pypack.scene.container import Particles, apply_changes

ROOT = Path(__file__).parents[1]

#: Each law's keys besides distribution and density (docs/scene.md).
KEYS = {
    "congruent": {"radius": 0.01},
    "gaussian": {"mean": 0.01, "std": 0.001, "min": 0.008, "max": 0.012},
    "lognormal": {"median": 0.01, "sigma": 0.1, "min": 0.008, "max": 0.012},
    "uniform": {"min": 0.008, "max": 0.012},
    "discrete": {"radii": [0.009, 0.011], "fractions": [0.5, 0.5], "basis": "volume"},
    "table": {"diameters": [0.016, 0.02, 0.024], "passing": [0.0, 0.5, 1.0]},
}
ALL_KEYS = sorted({k for keys in KEYS.values() for k in keys})
DOMAIN = {"dimension": 2, "length": 0.3, "height": 0.1}


def scene_of(particles: dict[str, Any], **sections: Any) -> pypack.Scene:
    return pypack.Scene.from_dict({"domain": dict(DOMAIN), "particles": particles, **sections})


# --------------------------------------------------------------------------------------
# Every [particles] key belongs to the scene's law
# --------------------------------------------------------------------------------------

FOREIGN = [(law, key) for law in KEYS for key in ALL_KEYS if key not in KEYS[law]]


@pytest.mark.parametrize(("law", "key"), FOREIGN, ids=[f"{law}-{key}" for law, key in FOREIGN])
def test_a_key_of_another_law_is_an_error_naming_it_and_the_laws(law: str, key: str) -> None:
    owners = [name for name, keys in KEYS.items() if key in keys]
    # a valid value of the key, from a law that takes it
    value = KEYS[owners[0]][key]
    with pytest.raises(ParameterError) as err:
        scene_of({"distribution": law, **KEYS[law], key: value})
    msg = str(err.value)
    assert "\n" not in msg
    assert msg.startswith(f"particles.{key} is a key of the ")
    for name in owners:
        assert name in msg.split(";")[0]
    assert f'particles.distribution = "{law}"' in msg
    assert msg.endswith("uses " + ", ".join(KEYS[law]))


def test_the_lognormal_scene_with_a_mean_says_so_in_one_line() -> None:
    with pytest.raises(ParameterError) as err:
        scene_of({"distribution": "lognormal", "mean": 0.005})
    assert str(err.value) == (
        'particles.mean is a key of the gaussian law; this scene\'s particles.distribution '
        '= "lognormal" uses median, sigma, min, max')


def test_a_default_value_of_another_law_is_still_an_error() -> None:
    """particles.mean = 0.01 is the default of the (unused) field: still not read."""
    with pytest.raises(ParameterError, match=r"particles\.mean is a key of the gaussian"):
        scene_of({"distribution": "lognormal", "mean": 0.01})
    with pytest.raises(ParameterError, match=r'"congruent" \(the default\) uses radius'):
        scene_of({"min": 0.005})


def test_particles_built_directly_with_a_key_of_another_law() -> None:
    with pytest.raises(ParameterError, match=r"particles\.basis is a key of the discrete"):
        Particles(distribution="uniform", basis="volume")


@pytest.mark.parametrize("law", list(KEYS))
def test_each_law_writes_its_own_keys_only_and_reads_back_equal(law: str) -> None:
    scene = scene_of({"distribution": law, "density": 2500.0, **KEYS[law]})
    table = tomllib.loads(scene.to_toml())["particles"]
    assert set(table) == {"distribution", "density", *KEYS[law]}
    assert pypack.Scene.from_toml_text(scene.to_toml()) == scene


def test_an_unknown_key_is_still_unknown() -> None:
    with pytest.raises(ParameterError, match=r"unknown key particles\.medain"):
        scene_of({"distribution": "lognormal", "medain": 0.01})


#: What Scene.to_toml wrote before it wrote the law's keys only: every scalar key.
OLD_TEXT = """\
[domain]
dimension = 2
height = 0.1
shape = "box"
length = 0.3
periodic = false

[particles]
distribution = "uniform"
radius = 0.02
mean = 0.01
std = 0.001
median = 0.01
sigma = 0.2
min = 0.008
max = 0.012
basis = "number"
density = 1000.0
"""


def test_stored_text_of_the_earlier_writer_is_read_with_the_law_keys() -> None:
    scene = pypack.Scene.from_toml_text(OLD_TEXT)
    assert scene == scene_of({"distribution": "uniform", "min": 0.008, "max": 0.012})
    with pytest.raises(ParameterError, match=r"particles\.radius is a key of the congruent"):
        pypack.Scene.from_toml_text(OLD_TEXT.replace("mean = 0.01\n", ""))


# --------------------------------------------------------------------------------------
# A change of law (Scene.replace, study cells): apply_changes
# --------------------------------------------------------------------------------------

GAUSS = {"particles.distribution": "gaussian", "particles.mean": 0.01,
         "particles.std": 0.002, "particles.min": 0.006, "particles.max": 0.014}


def test_a_raw_base_switched_to_another_law_drops_the_old_law_keys() -> None:
    data = {"domain": dict(DOMAIN), "particles": {"radius": 0.01, "density": 2000.0}}
    apply_changes(data, GAUSS)
    assert data["particles"] == {"density": 2000.0, "distribution": "gaussian",
                                 "mean": 0.01, "std": 0.002, "min": 0.006, "max": 0.014}
    p = pypack.Scene.from_dict(data).particles
    assert (p.r_min, p.r_max, p.density) == (0.006, 0.014, 2000.0)


def test_a_switch_with_a_key_of_neither_law_is_an_error() -> None:
    data = {"domain": dict(DOMAIN), "particles": {"radius": 0.01}}
    apply_changes(data, {"particles.distribution": "lognormal", "particles.mean": 0.005})
    with pytest.raises(ParameterError, match=r'particles\.mean is a key of the gaussian law; '
                                             r'this scene\'s particles\.distribution = '
                                             r'"lognormal"'):
        pypack.Scene.from_dict(data)


def test_the_changes_own_key_of_the_old_law_is_not_dropped() -> None:
    base = scene_of({"radius": 0.01})
    with pytest.raises(ParameterError, match=r"particles\.radius is a key of the congruent"):
        base.replace(**GAUSS, **{"particles.radius": 0.012})


def test_keys_both_laws_take_are_kept() -> None:
    base = scene_of({"distribution": "uniform", "min": 0.008, "max": 0.012})
    gauss = base.replace(**{"particles.distribution": "gaussian", "particles.mean": 0.01})
    assert (gauss.particles.min, gauss.particles.max) == (0.008, 0.012)
    back = gauss.replace(**{"particles.distribution": "congruent"})
    assert back.particles == Particles()


def test_without_a_switch_a_key_of_another_law_is_an_error() -> None:
    base = scene_of({"distribution": "lognormal"})
    with pytest.raises(ParameterError, match=r"particles\.mean is a key of the gaussian"):
        base.replace(**{"particles.mean": 0.005})
    assert base.replace(**{"particles.distribution": "lognormal"}) == base


def test_a_study_cell_switching_the_law_of_a_raw_base(tmp_path: Path) -> None:
    from pypack.study import Study

    (tmp_path / "base.toml").write_text(
        "[domain]\ndimension = 2\nlength = 0.3\nheight = 0.05\n\n[particles]\nradius = 0.01\n")
    gauss = ", ".join(f'"{k}" = {v!r}' if isinstance(v, float) else f'"{k}" = "{v}"'
                      for k, v in GAUSS.items())
    text = f'base = "base.toml"\npacks = 1\n\n[sweep.radii]\ng = {{ {gauss} }}\n'
    (tmp_path / "ok.toml").write_text(text)
    cell = Study.from_toml(tmp_path / "ok.toml").cells()[0]
    assert cell.scene.particles.distribution == "gaussian"
    bad = ('base = "base.toml"\npacks = 1\n\n[sweep.radii]\n'
           'ln = { "particles.distribution" = "lognormal", "particles.mean" = 0.005 }\n')
    (tmp_path / "bad.toml").write_text(bad)
    with pytest.raises(ParameterError, match=r"particles\.mean is a key of the gaussian"):
        Study.from_toml(tmp_path / "bad.toml")


def tracked_scene_files() -> list[Path]:
    out = subprocess.run(["git", "ls-files", "*.toml"], cwd=ROOT, capture_output=True,
                         text=True, check=False).stdout.split()
    files = [ROOT / f for f in out if f != "pyproject.toml"]
    return [f for f in files if "domain" in tomllib.loads(f.read_text(encoding="utf-8"))]


def test_every_tracked_scene_file_loads() -> None:
    files = tracked_scene_files()
    if not files:
        pytest.skip("not a git work tree")
    for path in files:
        pypack.Scene.from_toml(path)


# --------------------------------------------------------------------------------------
# Other sections: what only one container or option reads
# --------------------------------------------------------------------------------------

@pytest.mark.parametrize(("domain", "message"), [
    ({"dimension": 2, "length": 0.3, "width": 0.3, "height": 0.1}, r"domain\.width is for 3D"),
    ({"dimension": 3, "length": 0.3, "width": 0.3, "height": 0.1, "radius": 0.1},
     r'domain\.radius is for domain\.shape = "cylinder"'),
    ({"dimension": 3, "shape": "cylinder", "radius": 0.1, "length": 0.3, "height": 0.1},
     r"domain\.length is for boxes"),
    ({"dimension": 3, "shape": "cylinder", "radius": 0.1, "height": 0.1, "periodic": True},
     r"domain\.periodic is for boxes only"),
])
def test_domain_keys_of_another_container_are_errors(domain: dict[str, Any],
                                                     message: str) -> None:
    with pytest.raises(ParameterError, match=message):
        pypack.Scene.from_dict({"domain": domain})


def test_a_3d_fluid_velocity_has_three_components() -> None:
    domain = {"dimension": 3, "length": 0.3, "width": 0.3, "height": 0.1}
    with pytest.raises(ParameterError, match=r"forces\.fluid_velocity has 3 components"):
        pypack.Scene.from_dict({"domain": domain, "forces": {"fluid_velocity": [0.1, 0.0]}})


def test_keep_radius_is_for_the_per_try_placement_only() -> None:
    with pytest.raises(ParameterError, match=r"layers\.keep_radius = true applies to"):
        scene_of({"radius": 0.01}, layers={"keep_radius": True})


# --------------------------------------------------------------------------------------
# Integer keys fit the compiled core's 32-bit integers
# --------------------------------------------------------------------------------------

INT32_MAX = 2**31 - 1


@pytest.mark.parametrize("value", [INT32_MAX + 1, 2**63])
def test_max_tries_beyond_32_bits_is_refused(value: int) -> None:
    with pytest.raises(ParameterError) as err:
        scene_of({"radius": 0.01}, layers={"max_tries": value})
    assert str(err.value) == (f"layers.max_tries = {value} is out of range; allowed "
                              f"[1, {INT32_MAX}]")


def test_the_largest_max_tries_reaches_the_core() -> None:
    """One sphere into an empty slab with max_tries = 2^31 - 1: placed, no OverflowError."""
    from pypack.native.rsa import rng_state, rsa_place

    scene = scene_of({"radius": 0.01}, layers={"max_tries": INT32_MAX})
    x, placed, tries = rsa_place(np.zeros((0, 2)), np.zeros(0), scene, 0.0, 0.1,
                                 np.array([0.01]), rng_state(0))
    assert placed.tolist() == [True] and x.shape == (1, 2) and tries >= 1


# --------------------------------------------------------------------------------------
# Values in range whose derived quantities do not fit double precision
# --------------------------------------------------------------------------------------

SMALL = {"domain": {"dimension": 2, "length": 0.2, "height": 0.06},
         "particles": {"radius": 0.01}, "layers": {"thickness": 0.05}}


class Reached(Exception):
    """The first layer was asked for: every check before it passed."""


@pytest.fixture
def no_stage(monkeypatch: pytest.MonkeyPatch) -> None:
    """generate() stops with Reached where it would place the first layer."""
    module = importlib.import_module("pypack.packing.generate")

    def place(*args: Any, **kwargs: Any) -> Any:
        raise Reached

    monkeypatch.setattr(module.LayerPlacer, "place", place)


def small(changes: dict[str, Any]) -> pypack.Scene:
    data = {k: dict(v) for k, v in SMALL.items()}
    apply_changes(data, changes)
    return pypack.Scene.from_dict(data)


def tiny_radius(r: float) -> dict[str, Any]:
    return {"particles.radius": r, "domain.length": 20 * r, "domain.height": 6 * r,
            "layers.thickness": 5 * r}


#: (changes, what the message names): each in range, each beyond double precision in a
#: quantity the checks before the first stage derive from it.
EXTREME = [
    ({"material.young": 1e-300}, ["effective modulus", "material.young = 1e-300"]),
    ({"material.young": 1e300}, ["effective modulus", "material.young = 1e+300"]),
    ({"material.young": 1e300, "dynamics.dt": "auto"}, ["material.young = 1e+300"]),
    ({"material.young": 1e-300, "dynamics.dt": "auto"}, ["material.young = 1e-300"]),
    ({"material.wall_young": 1e-300, "dynamics.dt": "auto"},
     ["against a wall", "material.wall_young = 1e-300"]),
    ({"particles.density": 1e-300}, ["collision time", "particles.density = 1e-300"]),
    ({"particles.density": 1e-300, "dynamics.dt": "auto"}, ["particles.density = 1e-300"]),
    ({"particles.density": 1e300, "dynamics.dt": "auto"}, ["particles.density = 1e+300"]),
    ({"forces.gravity": 1e308}, ["column load", "forces.gravity = 1e+308"]),
    ({"forces.gravity": 1e308, "dynamics.dt": "auto"}, ["forces.gravity = 1e+308"]),
    ({"forces.drag": 1e300, "particles.density": 1e-22, "dynamics.dt": "auto"},
     ["drag step", "forces.drag = 1e+300"]),
    ({"dynamics.dt": 5e-324}, ["dynamics.dt = 4.94066e-324", "infinitely many steps"]),
    (tiny_radius(1e-300), ["= 1e-300 m (particles.radius)"]),
    (tiny_radius(1e-100), ["= 1e-100 m (particles.radius)"]),
    (tiny_radius(1e100), ["the load is too heavy", "6e+100 m bed"]),   # H_d = 6e100 m
    (tiny_radius(1e300), ["= 1e+300 m (particles.radius)"]),
    ({"particles.distribution": "uniform", "particles.min": 1e-200, "particles.max": 2e-200,
      "domain.length": 1e-198, "domain.height": 1e-198, "layers.thickness": 1e-198},
     ["(particles.min)"]),
]


@pytest.mark.parametrize(("changes", "names"), EXTREME,
                         ids=[", ".join(f"{k.split('.')[-1]}={v}" for k, v in c.items())
                              for c, _ in EXTREME])
@pytest.mark.parametrize("fast", [False, True], ids=["plain", "fast"])
def test_extreme_values_name_the_keys_before_the_first_stage(
        changes: dict[str, Any], names: list[str], fast: bool, no_stage: None) -> None:
    with pytest.raises(ParameterError) as err:
        scene = small(changes)
        pypack.generate(scene.fast() if fast else scene, 0)
    msg = str(err.value)
    assert "\n" not in msg
    if fast and "dynamics.dt" not in changes:
        assert msg.startswith("with --fast (Scene.fast() changes ")
    assert "dynamics.dt = 0.0" not in msg
    if fast and "dynamics.dt" not in changes:     # fast stops at its own step t_c/3.2
        names = [f"{k} = {v:g}" for k, v in changes.items() if k.startswith("material.")
                 or k in ("particles.density", "forces.gravity")] or [
            "(particles.radius)" if "particles.radius" in changes else "(particles.min)"]
    for name in names:
        assert name in msg, (name, msg)


AUTO = [c for c, _ in EXTREME if c.get("dynamics.dt") == "auto"]


@pytest.mark.parametrize("changes", AUTO, ids=[", ".join(f"{k.split('.')[-1]}={v}"
                                                         for k, v in c.items()) for c in AUTO])
def test_the_estimate_of_an_auto_step_beyond_double_precision_names_the_keys(
        changes: dict[str, Any]) -> None:
    from pypack.packing.estimate import estimate

    with pytest.raises(ParameterError, match=r"in double precision for .*"
                                             + list(changes)[0].replace(".", r"\.")):
        estimate(small(changes))


@pytest.mark.parametrize("changes", [
    {"material.young": 1e12, "dynamics.dt": "auto"},
    {"material.young": 1e5},
    {"material.poisson": -0.9, "dynamics.dt": "auto"},
    {"material.poisson": 0.499, "dynamics.dt": "auto"},
    {"material.wall_young": 1e300},                 # a rigid wall: E* = E / (1 - nu^2)
    {"forces.gravity": 1e-300},
    {"forces.drag": 1e-300, "dynamics.dt": "auto"},
    {"particles.density": 1e-3, "dynamics.dt": "auto", "forces.drag": 0.0},
], ids=lambda c: ", ".join(f"{k.split('.')[-1]}={v}" for k, v in c.items()))
def test_representable_values_reach_the_first_stage(changes: dict[str, Any],
                                                    no_stage: None) -> None:
    with pytest.raises(Reached):
        pypack.generate(small(changes), 0)


def test_a_wall_of_1e300_pa_acts_as_a_rigid_wall() -> None:
    """E* of a sphere on a rigid wall is E / (1 - nu^2) (Johnson, Contact Mechanics)."""
    from pypack.scene.physics import effective_moduli

    _, wall = effective_moduli(small({"material.wall_young": 1e300}))
    assert wall == pytest.approx(1e8 / (1.0 - 0.25**2), rel=1e-12)


def test_a_step_beyond_the_drag_limit_is_refused_before_the_run(no_stage: None) -> None:
    """Explicit drag alone multiplies v by 1 - c dt / m per step: unstable beyond
    dt = 2 m / c (here m = 1000 (4/3) pi 0.01^3 = 4.19e-3 kg, c = 100 N s/m)."""
    m = 1000.0 * 4.0 / 3.0 * math.pi * 0.01**3
    with pytest.raises(UnstableStepError) as err:
        pypack.generate(small({"forces.drag": 100.0, "dynamics.dt": 1e-4}), 0)
    assert "forces.drag = 100" in str(err.value)
    assert f"{2 * m / 100.0:.3e}" in str(err.value)
    with pytest.raises(Reached):
        pypack.generate(small({"forces.drag": 2 * m / 1e-4 * 0.99, "dynamics.dt": 1e-4}), 0)


# --------------------------------------------------------------------------------------
# Scene.fast() names its changes
# --------------------------------------------------------------------------------------

def test_fast_says_it_raised_the_skin_of_a_narrow_periodic_scene() -> None:
    """L = 0.065 m holds twice the reach 0.03 + 0.2 r = 0.032 m, not 0.03 + 0.4 r."""
    scene = pypack.Scene.from_dict({
        "domain": {"dimension": 2, "length": 0.065, "height": 0.06, "periodic": True},
        "particles": {"radius": 0.01}, "layers": {"thickness": 0.05},
        "forces": {"nearfield": {"alpha1": 1e-6, "beta1": 2.0, "cutoff": 0.03}}})
    with pytest.raises(ParameterError) as err:
        scene.fast()
    msg = str(err.value)
    assert "\n" not in msg
    assert msg.startswith("with --fast (Scene.fast() changes ")
    assert "dynamics.skin from 0.2 to 0.4 r_max" in msg and "lower the skin" in msg


def test_keys_kept_over_fast_are_applied_with_it() -> None:
    """A study cell's own skin wins over fast's 0.4 r_max, in the same step; its own dt
    makes t_c/3.2 unnecessary (here without gravity, where there is no t_c)."""
    from pypack.scene.fast import fast_scene
    from pypack.scene.physics import scene_collision_time

    scene = pypack.Scene.from_dict({
        "domain": {"dimension": 2, "length": 0.065, "height": 0.06, "periodic": True},
        "particles": {"radius": 0.01}, "layers": {"thickness": 0.05},
        "forces": {"nearfield": {"alpha1": 1e-6, "beta1": 2.0, "cutoff": 0.03}}})
    kept = fast_scene(scene, {"dynamics.skin": 0.2})
    assert kept.dynamics.skin == 0.2 and kept.dynamics.settle_time == 0.5
    assert kept.dynamics.dt == scene_collision_time(scene) / 3.2
    still = small({"forces.gravity": 0.0})
    assert fast_scene(still, {"dynamics.dt": 2e-4}).dynamics.dt == 2e-4


@pytest.mark.parametrize(("changes", "key"), [
    ({"particles.density": 1e-300}, "particles.density = 1e-300"),
    ({"forces.gravity": 1e308}, "forces.gravity = 1e+308"),
    ({"forces.gravity": 1e-300}, "forces.gravity = 1e-300"),   # t_c/3.2 > 0.5 s
    ({"material.young": 1e-30}, "material.young = 1e-30"),
])
def test_fast_names_the_users_keys_behind_its_step(changes: dict[str, Any], key: str) -> None:
    with pytest.raises(ParameterError) as err:
        small(changes).fast()
    msg = str(err.value)
    assert msg.startswith("with --fast (Scene.fast() changes ") and "t_c/3.2" in msg
    assert key in msg and "is out of range" not in msg and "\n" not in msg


def test_fast_without_gravity_names_gravity() -> None:
    with pytest.raises(ParameterError, match=r"^with --fast .*forces\.gravity = 0 m/s\^2"):
        small({"forces.gravity": 0.0}).fast()


# --------------------------------------------------------------------------------------
# generate(seed=...)
# --------------------------------------------------------------------------------------

BAD_SEEDS = [-5, 3.5, "3", None, True, False, np.int64(-1), np.bool_(True), [3],
             np.float64(3.0)]


@pytest.mark.parametrize("seed", BAD_SEEDS, ids=[repr(s) for s in BAD_SEEDS])
def test_a_seed_that_is_not_a_non_negative_integer_is_named(seed: Any) -> None:
    with pytest.raises(ParameterError) as err:
        pypack.generate(small({}), seed)
    assert str(err.value) == ("seed must be an integer >= 0 or a numpy.random.SeedSequence, "
                              f"got {seed!r}")


@pytest.mark.parametrize("seed", [0, 7, np.int64(7), np.uint8(7), 2**70,
                                  np.random.SeedSequence(7)],
                         ids=["0", "7", "int64", "uint8", "2**70", "SeedSequence"])
def test_integer_and_seed_sequence_seeds_are_taken(seed: Any, no_stage: None) -> None:
    with pytest.raises(Reached):
        pypack.generate(small({}), seed)


@pytest.mark.filterwarnings("ignore::pypack.UnsettledPackWarning")
def test_a_numpy_integer_seed_gives_the_pack_of_the_same_python_int() -> None:
    scene = small({"dynamics.settle_time": 0.02, "domain.height": 0.02})
    a = pypack.generate(scene, np.uint16(9))
    b = pypack.generate(scene, 9)
    np.testing.assert_array_equal(a.positions, b.positions)
    assert a.info["seed"] == 9


def test_simulate_takes_no_seed() -> None:
    import inspect

    assert "seed" not in inspect.signature(pypack.simulate).parameters


def test_laws_and_keys_of_this_file_match_the_documented_table() -> None:
    """docs/scene.md lists, for each law, exactly the keys written out above."""
    text = (ROOT / "docs" / "scene.md").read_text(encoding="utf-8")
    for law, keys in KEYS.items():
        row = next(line for line in text.splitlines() if line.startswith(f'| `"{law}"`'))
        assert row.split("|")[2].strip() == ", ".join(f"`particles.{k}`" for k in keys)


def test_a_scene_file_written_by_the_old_to_toml_still_loads(tmp_path):
    """Scene files (and study base scenes) written when to_toml wrote every [particles]
    key load as before, from a file too, cut to their law's keys."""
    old = ('[domain]\ndimension = 2\nlength = 0.3\nheight = 0.05\n\n[particles]\n'
           'distribution = "congruent"\nradius = 0.01\nmean = 0.01\nstd = 0.001\n'
           'median = 0.01\nsigma = 0.2\nmin = 0.007\nmax = 0.013\nbasis = "number"\n'
           'density = 1000.0\n')
    path = tmp_path / "old.toml"
    path.write_text(old)
    scene = pypack.Scene.from_toml(path)
    assert scene.particles.radius == 0.01 and "mean" not in scene.to_dict()["particles"]
    assert pypack.Scene.from_toml_text(old) == scene
    (tmp_path / "study.toml").write_text('base = "old.toml"\n[sweep]\n'
                                         '"material.friction" = [0.1, 0.2]\n')
    from pypack.study import Study
    assert [c.scene.particles.radius for c in Study.from_toml(tmp_path / "study.toml")
            .cells()] == [0.01, 0.01]
