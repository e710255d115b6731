"""Scene validation: unknown keys, wrong types and out-of-range values name the key."""

from __future__ import annotations

import pytest

import pypack
from pypack import ParameterError

BASE = {"domain": {"dimension": 3, "length": 1.0, "width": 1.0, "height": 0.5},
        "particles": {"radius": 0.02}}


def scene_with(section: str, key: str, value: object) -> pypack.Scene:
    data = {k: dict(v) for k, v in BASE.items()}
    data.setdefault(section, {})[key] = value
    return pypack.Scene.from_dict(data)


@pytest.mark.parametrize(("section", "key", "value", "message"), [
    ("material", "poisson", 0.5, r"material\.poisson = 0\.5 is out of range; allowed \(-1, 0\.5\)"),
    ("material", "poisson", -1.0, r"material\.poisson"),
    ("material", "young", -1.0, r"material\.young .*allowed \(0, inf\) Pa"),
    ("dynamics", "dt", 0.0, r"dynamics\.dt = 0\.0 is out of range"),
    ("dynamics", "dt", -1e-4, r"dynamics\.dt"),
    ("dynamics", "dt", "fast", r'dynamics\.dt must be a number > 0 s or "auto"'),
    ("domain", "dimension", 4, r"domain\.dimension = 4 is not allowed; use one of 2, 3"),
    ("particles", "radius", -0.01, r"particles\.radius .*out of range"),
    ("particles", "density", 0.0, r"particles\.density"),
    ("dynamics", "rotations", 1, r"dynamics\.rotations must be true or false"),
    ("material", "friction", True, r"material\.friction must be a number"),
    ("material", "young", "1e8", r"material\.young must be a number"),
    ("dynamics", "integrator", "rk4", r"dynamics\.integrator = 'rk4' is not allowed"),
    ("dynamics", "theta", 0.5, r"dynamics\.theta = 0\.5 is not implemented"),
    ("layers", "density", 1.2, r"layers\.density"),
    ("layers", "stop", "median", r"layers\.stop"),
    ("layers", "max_tries", 2**31,
     r"layers\.max_tries = 2147483648 is out of range; allowed \[1, 2147483647\]$"),
    ("layers", "max_tries", 0, r"layers\.max_tries = 0 is out of range"),
    ("layers", "max_tries", 1.5, r"layers\.max_tries must be an integer"),
    ("particles", "mean", 0.01, r"particles\.mean is a key of the gaussian law; this "
     r"scene's particles\.distribution = \"congruent\" \(the default\) uses radius$"),
    ("dynamics", "dt", 5e-324, r"dynamics\.dt = 4\.94066e-324 s makes a settling stage"),
])
def test_out_of_range_values_name_key_and_range(section, key, value, message):
    with pytest.raises(ParameterError, match=message):
        scene_with(section, key, value)


def test_unknown_key_and_section_are_errors():
    with pytest.raises(ParameterError, match=r"unknown key material\.youngs"):
        scene_with("material", "youngs", 1e8)
    with pytest.raises(ParameterError, match=r"unknown section \[solver\]"):
        pypack.Scene.from_dict({**BASE, "solver": {}})


def test_required_and_cross_field_checks():
    with pytest.raises(ParameterError, match=r"domain\.height is required"):
        pypack.Scene.from_dict({"domain": {"dimension": 2, "length": 1.0}})
    with pytest.raises(ParameterError, match=r"domain\.width is required in 3D"):
        pypack.Scene.from_dict({"domain": {"dimension": 3, "length": 1.0, "height": 0.5}})
    with pytest.raises(ParameterError, match=r"forces\.nearfield\.cutoff must be > 0"):
        scene_with("forces", "nearfield", {"alpha1": 1e-6, "beta1": 2.0})


def test_replace_and_toml_round_trip(tmp_path):
    scene = pypack.Scene.from_dict(BASE)
    off = scene.replace(**{"dynamics.rotations": False, "material.friction": 0.0})
    assert scene.dynamics.rotations and not off.dynamics.rotations
    assert off.material.friction == 0.0
    path = tmp_path / "scene.toml"
    path.write_text(off.to_toml())
    assert pypack.Scene.from_toml(path) == off


def test_paper_scenes_load():
    from pathlib import Path
    for path in sorted(Path(__file__).parents[1].glob("workflows/paper/example_5_*.toml")):
        scene = pypack.Scene.from_toml(path)
        assert scene.material.young == 1e8 and scene.forces.gravity == 2.0
        assert scene.dynamics.dt == 1e-4 and scene.layers.thickness == 0.1


def test_fast_settings():
    """Scene.fast(): 0.5 s per layer (1 s for the last), skin 0.4 r_max, dt = t_c / 3.2
    with xi >= 0.1 (Algorithm 2); no active zone and no early end (docs/performance.md, "Only what
    moves")."""
    from pypack.scene.physics import scene_collision_time
    scene = pypack.Scene.from_toml(
        __import__("pathlib").Path(__file__).parents[1] / "workflows/paper/example_5_1.toml")
    fast = scene.fast()
    assert fast.dynamics.settle_time == 0.5 and fast.dynamics.skin == 0.4
    assert fast.dynamics.final_settle_time == 1.0
    assert fast.dynamics.active_depth == "off" and fast.dynamics.settled_energy == 0.0
    assert fast.dynamics.dt == pytest.approx(scene_collision_time(scene) / 3.2, rel=1e-12)
    undamped = scene.replace(**{"material.damping": 0.0}).fast()
    assert undamped.dynamics.dt == scene.dynamics.dt
