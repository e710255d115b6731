"""Algorithm 1 on small scenes: no large overlaps, nothing outside the walls, a sensible
phi, reproducible from the seed, both stop rules, validation errors."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import small_scene

import pypack
from pypack import ParameterError, RSASaturationError
from pypack.scene.sizes import truncated_normal_moments


def overlaps(pack: pypack.Pack) -> np.ndarray:
    """Pair overlaps / smaller radius, by brute force over all pairs."""
    x, r = pack.positions, pack.radii
    d = np.sqrt(((x[:, None, :] - x[None, :, :]) ** 2).sum(-1))
    iu = np.triu_indices(r.size, 1)
    return ((r[:, None] + r[None, :] - d) / np.minimum(r[:, None], r[None, :]))[iu]


def check_pack(pack: pypack.Pack) -> None:
    s = pack.scene
    dim = s.domain.dimension
    # Settled contacts under g = 2 m/s^2 overlap by ~1e-4 r; 1 % of r means a real defect.
    assert overlaps(pack).max() < 0.01
    lo = pack.positions - pack.radii[:, None]
    hi = pack.positions + pack.radii[:, None]
    tol = 0.01 * pack.radii.min()
    assert lo.min() > -tol                                   # floor and walls at 0
    for axis, extent in enumerate(s.domain.lateral):
        assert hi[:, axis].max() < extent + tol
    assert pack.info["height"] >= s.domain.height
    assert pack.info["n_particles"] == pack.radii.size == sum(pack.layers["added"])
    assert pack.positions.shape == (pack.radii.size, dim)


def test_small_2d_pack(scene2d):
    """2D congruent discs under gravity with friction: above random loose packing of discs
    (~0.80 in a big box; the walls of a 15-diameter box cost a little) and below the
    hexagonal bound 0.9069."""
    pack = pypack.generate(scene2d, seed=3)
    check_pack(pack)
    assert 0.75 < pack.phi < 0.9069
    assert pack.info["settled"] and pack.info["contacts_per_particle"] > 3


def test_small_3d_pack(scene3d):
    """3D spheres in a box only ~6 diameters wide: the walls loosen the pack well below
    the bulk values (random loose ~0.55, random close ~0.64), so the band is 0.45-0.64."""
    pack = pypack.generate(scene3d, seed=3)
    check_pack(pack)
    assert 0.45 < pack.phi < 0.64


@pytest.mark.parametrize("dim", [2, 3])
def test_same_seed_same_pack(dim):
    s = small_scene(dim, **{"dynamics.settle_time": 0.2})
    a = pypack.generate(s, seed=11)
    b = pypack.generate(s, seed=11)
    c = pypack.generate(s, seed=12)
    np.testing.assert_array_equal(a.positions, b.positions)
    np.testing.assert_array_equal(a.radii, b.radii)
    assert a.phi == b.phi
    assert not np.array_equal(a.positions[: c.radii.size], c.positions[: a.radii.size])


def test_stop_rules():
    """'max' stops when max(z + r) >= H_d, 'surface' when the mean column top does; the
    surface is never above the max, so 'surface' never needs fewer layers."""
    base = small_scene(2, **{"dynamics.settle_time": 0.3})
    by_max = pypack.generate(base.replace(**{"layers.stop": "max"}), seed=5)
    by_surface = pypack.generate(base.replace(**{"layers.stop": "surface"}), seed=5)
    hd = base.domain.height
    for pack in (by_max, by_surface):
        h, hmax = pack.layers["height"], pack.layers["height_max"]
        assert h[-1] >= hd and np.all(h[:-1] < hd)          # stopped at the first layer past H_d
        assert np.all(h <= hmax + 1e-15)
    np.testing.assert_array_equal(by_max.layers["height"], by_max.layers["height_max"])
    assert by_surface.info["n_layers"] >= by_max.info["n_layers"]


def test_gaussian_radii_follow_the_truncated_law():
    """With per-try placement and layers.keep_radius the placed radii of a Gaussian pack
    follow the truncated law: within [min, max], its mean and std within 4 standard
    errors."""
    s = small_scene(2, **{"layers.keep_radius": True, "layers.placement": "per-try",
                          "particles.distribution": "gaussian",
                          "particles.mean": 0.01,
                          "particles.std": 0.002, "particles.min": 0.008,
                          "particles.max": 0.014, "domain.length": 1.0,
                          "layers.thickness": 0.1, "dynamics.settle_time": 0.05,
                          "domain.height": 0.05})
    pack = pypack.generate(s, seed=2)
    r = pack.radii
    assert r.min() >= 0.008 and r.max() <= 0.014
    mean, std = truncated_normal_moments(0.01, 0.002, 0.008, 0.014)
    n = r.size
    assert abs(r.mean() - mean) < 4 * std / np.sqrt(n)        # 4 standard errors
    assert abs(r.std(ddof=1) - std) < 4 * std / np.sqrt(2 * (n - 1))


def test_redrawn_radii_lean_small_near_saturation():
    """Default RSA (a new radius each try, docs/model.md §1) on a dense layer: large radii fail more
    often, so the placed mean radius falls below the law's; with keep_radius it does not.
    A dilute layer (almost every try accepted) follows the law either way."""
    from pypack.native.rsa import rng_state, rsa_layer
    law = {"particles.distribution": "gaussian", "particles.mean": 0.01,      # example 5.2
           "particles.std": 0.001, "particles.min": 0.007, "particles.max": 0.013,
           "domain.length": 1.0}
    mean, std = truncated_normal_moments(0.01, 0.001, 0.007, 0.013)

    def placed(phi0: float, keep: bool) -> np.ndarray:
        s = small_scene(2, **law, **{"layers.density": phi0, "layers.keep_radius": keep,
                                     "layers.placement": "per-try", "layers.thickness": 0.1})
        return np.concatenate([rsa_layer(np.zeros((0, 2)), np.zeros(0), s, 0.0, 0.1,
                                         rng_state(k))[1] for k in range(16)])

    dense, exact, dilute = placed(0.40, False), placed(0.40, True), placed(0.05, False)
    assert dense.mean() < mean - 4 * std / np.sqrt(dense.size)
    assert abs(exact.mean() - mean) < 4 * std / np.sqrt(exact.size)
    assert abs(dilute.mean() - mean) < 4 * std / np.sqrt(dilute.size)


def test_netcdf_round_trip_is_exact(tmp_path, scene3d):
    pack = pypack.generate(scene3d.replace(**{"dynamics.settle_time": 0.1}), seed=1)
    path = tmp_path / "pack.nc"
    pack.to_netcdf(path)
    back = pypack.Pack.from_netcdf(path)
    for name in ("positions", "radii", "velocities", "spins", "layer"):
        np.testing.assert_array_equal(getattr(back, name), getattr(pack, name))
    assert back.scene == pack.scene and back.phi == pack.phi
    assert back.info["seed"] == 1 and back.info["version"] == pypack.__version__
    for key, values in pack.layers.items():
        np.testing.assert_array_equal(back.layers[key], values)
    ds = pack.to_dataset()
    assert all("units" in ds[v].attrs and "long_name" in ds[v].attrs for v in ds.variables)


def test_rotations_off_has_no_spins(scene2d):
    pack = pypack.generate(scene2d.replace(**{"dynamics.rotations": False,
                                              "dynamics.settle_time": 0.1}), seed=1)
    assert pack.spins is None
    assert "spin" not in pack.to_dataset()


@pytest.mark.parametrize(("changes", "message"), [
    ({"layers.thickness": 0.015}, r"layers\.thickness = 0\.015 m is smaller than the largest "
                                  r"diameter 0\.02 m"),
    ({"domain.length": 0.015}, r"narrower than one particle"),
    ({"domain.height": 0.01}, r"domain\.height = 0\.01 m is below one particle"),
    ({"particles.distribution": "gaussian", "particles.min": 0.02, "particles.max": 0.01},
     r"particles\.min = 0\.02 m must not exceed particles\.max = 0\.01 m"),
])
def test_validation_errors(scene2d, changes, message):
    with pytest.raises(ParameterError, match=message):
        scene2d.replace(**changes)


@pytest.mark.parametrize(("dim", "phi0", "saturation"), [(2, 0.6, "0.547"), (3, 0.45, "0.38")])
def test_unreachable_layer_density(dim, phi0, saturation):
    s = small_scene(dim, **{"layers.density": phi0, "layers.max_tries": 20000})
    with pytest.raises(RSASaturationError, match=rf"layers\.density = {phi0} is not reachable"
                                                 rf".*saturates near {saturation}"):
        pypack.generate(s, seed=0)


def test_unsettled_pack_warns():
    """Layers given 0.1 s to fall 0.06 m under g = 2 m/s^2 (they need 0.25 s) have not
    landed: the pack comes with an UnsettledPackWarning and info["settled"] False."""
    s = small_scene(2, **{"dynamics.settle_time": 0.1})
    with pytest.warns(pypack.UnsettledPackWarning, match="not settled"):
        pack = pypack.generate(s, seed=1)
    assert not pack.info["settled"]


def test_the_layer_that_completes_the_bed_settles_for_final_settle_time():
    """With final_settle_time = 0.5 s and settle_time = 0.2 s, a stage has 0.2 s of steps,
    or 0.5 s when the bed reached H_d after its first 0.2 s: always the last one, and an
    earlier one only if the bed then sank below H_d again. With the default (0) every
    stage has 0.2 s. The packs are the same up to the first extended stage, bit for bit."""
    base = small_scene(2, **{"dynamics.settle_time": 0.2, "dynamics.dt": 1e-4})
    hd = base.domain.height
    plain = pypack.generate(base, seed=4)
    longer = pypack.generate(base.replace(**{"dynamics.final_settle_time": 0.5}), seed=4)
    assert list(plain.layers["steps"]) == [2000] * plain.info["n_layers"]
    steps = list(longer.layers["steps"])
    assert set(steps) <= {2000, 5000} and steps[-1] == 5000
    assert longer.info["height"] >= hd
    for k, n in enumerate(steps[:-1]):
        if n == 5000:
            assert longer.layers["height"][k] < hd
    first = steps.index(5000)
    np.testing.assert_array_equal(plain.layers["height"][:first],
                                  longer.layers["height"][:first])


def test_the_unsettled_warning_points_at_the_caller() -> None:
    """The warning names the line that called generate(), not pypack's own."""
    import warnings

    scene = pypack.Scene.from_dict({
        "domain": {"dimension": 3, "length": 0.2, "width": 0.2, "height": 0.05},
        "particles": {"radius": 0.01}, "layers": {"thickness": 0.06, "density": 0.25},
        "dynamics": {"settle_time": 0.01}})
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        pypack.generate(scene, 1)
    unsettled = [w for w in caught if issubclass(w.category, pypack.UnsettledPackWarning)]
    assert unsettled and all(w.filename == __file__ for w in unsettled)
