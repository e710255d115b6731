"""The stage hook of :func:`pypack.generate`: called once after every settling stage with
a :class:`~pypack.packing.records.StageState` that agrees with the pack, changes nothing,
and stops the run cleanly when it raises."""

from __future__ import annotations

import time
import warnings

import numpy as np
import pytest
from conftest import small_scene

import pypack
from pypack.analysis.density import packing_density
from pypack.packing.active_zone import stage_split
from pypack.packing.generate import bed_height, default_max_layers
from pypack.packing.records import StageState
from pypack.scene.physics import masses

pytestmark = pytest.mark.filterwarnings("ignore::pypack.UnsettledPackWarning")


def collect(scene: pypack.Scene, seed: int = 2, **kw) -> tuple[pypack.Pack, list[StageState]]:
    states: list[StageState] = []
    pack = pypack.generate(scene, seed=seed, on_stage=states.append, **kw)
    return pack, states


def bed_top(positions: np.ndarray, radii: np.ndarray) -> float:
    return float(np.max(positions[:, -1] + radii)) if radii.size else 0.0


def kinetic_energy(state: StageState, scene: pypack.Scene) -> float:
    """Translational plus rotational energy of the state, J (inertia 2 m r^2 / 5, in 2D
    too: docs/model.md section 2)."""
    m = masses(state.radii, scene.particles.density)
    ke = 0.5 * float(np.sum(m * np.sum(state.velocities**2, axis=1)))
    if state.spins is not None:
        w2 = state.spins**2 if state.spins.ndim == 1 else np.sum(state.spins**2, axis=1)
        ke += 0.5 * float(np.sum(0.4 * m * state.radii**2 * w2))
    return ke


@pytest.mark.parametrize("dim", [2, 3])
def test_one_state_per_stage_agreeing_with_the_pack(dim: int) -> None:
    scene = small_scene(dim, **{"dynamics.settle_time": 0.3})
    pack, states = collect(scene)
    n_layers = pack.layers["added"].size
    assert len(states) == n_layers == pack.info.n_layers
    assert [s.stage for s in states] == list(range(n_layers))
    assert [s.final for s in states] == [False] * (n_layers - 1) + [True]
    for key in ("added", "height", "height_max", "kinetic_energy", "wall_time", "steps",
                "tries"):
        assert [getattr(s, key) for s in states] == pack.layers[key].tolist(), key
    assert sum(s.steps for s in states) == pack.info.steps
    assert sum(s.particle_steps for s in states) == pack.info.particle_steps
    assert max(s.max_overlap for s in states) == pack.info.max_overlap
    assert states[-1].kinetic_energy == pack.info.kinetic_energy
    h0, hd = scene.layers.thickness, scene.domain.height
    n_before = 0
    for k, s in enumerate(states):
        n = n_before + s.added
        assert s.n_particles == n and s.positions.shape == (n, dim)
        assert s.velocities.shape == (n, dim) and s.radii.shape == (n,)
        assert s.spins is not None and s.spins.shape == ((n,) if dim == 2 else (n, 3))
        np.testing.assert_array_equal(s.layer, np.repeat(np.arange(k + 1),
                                                         pack.layers["added"][: k + 1]))
        # the heights and energy, recomputed from the state's own arrays
        assert s.height_max == bed_top(s.positions, s.radii)
        assert s.height == bed_height(s.positions, s.radii, scene) <= s.height_max
        assert (s.height >= hd) == s.final
        assert s.kinetic_energy == pytest.approx(kinetic_energy(s, scene), rel=1e-6,
                                                 abs=1e-15)
        # the slab the layer was placed in: [top before, top before + h0]
        top_before = states[k - 1].height_max if k else 0.0
        assert s.top_before == top_before
        r_new = s.radii[n_before:]
        assert s.placed.shape == (s.added, dim)
        assert np.all(s.placed[:, -1] - r_new >= top_before - 1e-12)
        assert np.all(s.placed[:, -1] + r_new <= top_before + h0 + 1e-12)
        # every particle moved for the whole stage (no active zone, no ke_stop)
        assert s.duration == scene.dynamics.settle_time
        assert s.steps == round(scene.dynamics.settle_time / pack.info.dt)
        assert s.particle_steps == s.steps * n
        n_before = n
    last = states[-1]
    for name in ("positions", "velocities", "spins", "radii", "layer"):
        np.testing.assert_array_equal(getattr(last, name), getattr(pack, name))
    assert packing_density(last.positions, last.radii, scene) == pack.phi


def test_the_hook_changes_no_pack() -> None:
    scene = small_scene(3, **{"dynamics.settle_time": 0.3})
    plain = pypack.generate(scene, seed=4)
    hooked, states = collect(scene, seed=4)
    assert states
    for name in ("positions", "velocities", "spins", "radii", "layer"):
        np.testing.assert_array_equal(getattr(hooked, name), getattr(plain, name))
    assert hooked.phi == plain.phi
    for key in plain.layers:
        if key != "wall_time":
            np.testing.assert_array_equal(hooked.layers[key], plain.layers[key])
    assert hooked.info.replace(wall_time_s=0.0) == plain.info.replace(wall_time_s=0.0)


def test_states_are_read_only_and_stay_as_they_were() -> None:
    """The views are not written by later stages: each state still gives its own stage's
    heights once the pack is finished."""
    scene = small_scene(2, **{"dynamics.settle_time": 0.3})
    pack, states = collect(scene, seed=5)
    assert len(states) >= 2
    for k, s in enumerate(states):
        assert bed_top(s.positions, s.radii) == pack.layers["height_max"][k]
        for name in ("positions", "velocities", "spins", "radii", "layer", "placed"):
            array = getattr(s, name)
            assert not array.flags.writeable, name
            with pytest.raises(ValueError, match="read-only"):
                array[...] = 0
    assert pack.positions.flags.writeable                  # the pack's own arrays are not
    with pytest.raises(AttributeError):
        states[0].stage = 7                                # type: ignore[misc]


def test_each_stage_starts_from_the_last_one_with_the_new_layer_at_rest() -> None:
    """With an active zone, the particles a stage moves follow from the previous state,
    the placed layer and ``top_before`` (the zone of :func:`stage_split`)."""
    scene = small_scene(2, **{"dynamics.settle_time": 0.2, "domain.height": 0.3,
                              "layers.thickness": 0.05, "layers.density": 0.3,
                              "dynamics.active_depth": 2.0})
    pack, states = collect(scene, seed=6)
    zoned = 0
    previous = np.zeros((0, 2))
    for s in states:
        start = np.vstack([previous, s.placed])
        split = stage_split(start, s.radii, s.top_before, scene)
        moving = s.radii.size if split is None else int(np.count_nonzero(~split[1]))
        zoned += split is not None
        assert s.particle_steps == s.steps * moving
        previous = s.positions
    assert zoned >= 2
    assert sum(s.particle_steps for s in states) == pack.info.particle_steps


def test_the_time_in_the_hook_is_not_the_packs() -> None:
    scene = small_scene(2, **{"dynamics.settle_time": 0.2})
    pause = 0.25

    def slow(state: StageState) -> None:
        time.sleep(pause)

    t0 = time.perf_counter()
    pack = pypack.generate(scene, seed=1, on_stage=slow)
    elapsed = time.perf_counter() - t0
    stages = pack.info.n_layers
    # the layers and the hook's calls are disjoint spans of the call
    assert pack.info.wall_time_s <= elapsed - pause * stages
    assert float(np.sum(pack.layers["wall_time"])) <= pack.info.wall_time_s


def test_the_stage_times_nest() -> None:
    """The compiled call lies within the settling stage, which lies within the layer;
    every stage builds the neighbour list at least once."""
    _, states = collect(small_scene(2, **{"dynamics.settle_time": 0.2}), seed=1)
    for s in states:
        assert 0.0 < s.core_wall_time <= s.settle_wall_time <= s.wall_time
        assert s.rebuilds >= 1


class Refused(Exception):
    pass


def test_an_exception_in_the_hook_propagates_and_nothing_is_written(tmp_path) -> None:
    scene = small_scene(2, **{"dynamics.settle_time": 0.2})
    seen: list[int] = []
    error = Refused("no more")

    def refuse(state: StageState) -> None:
        seen.append(state.stage)
        if state.stage == 1:
            raise error

    before = pypack.generate(scene, seed=3)          # made before the failing run
    out = tmp_path / "pack.nc"
    with pytest.raises(Refused) as caught:
        pypack.generate(scene, seed=3, on_stage=refuse).to_netcdf(out)
    assert caught.value is error
    assert seen == [0, 1]
    assert list(tmp_path.iterdir()) == []
    # nothing of the stopped run is left over: the next run is the one made before it
    again = pypack.generate(scene, seed=3)
    np.testing.assert_array_equal(again.positions, before.positions)


def test_should_stop_is_asked_after_the_hook() -> None:
    scene = small_scene(2, **{"dynamics.settle_time": 0.2})
    order: list[str] = []
    with pytest.raises(pypack.RunInterrupted):
        pypack.generate(scene, seed=3, on_stage=lambda s: order.append(f"hook {s.stage}"),
                        should_stop=lambda: order.append("ask") or True)
    assert order == ["hook 0", "ask"]


def test_max_layers_default() -> None:
    scene = small_scene(2)
    # H_d = 0.12 m, h0 = 0.06 m, phi0 = 0.4 (the default): ceil(0.12 / 0.024) = 5
    assert scene.layers.density == 0.4
    assert default_max_layers(scene) == 4 * 5 + 10
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        with pytest.raises(pypack.PypackError, match="in 1 layers"):
            pypack.generate(scene, seed=1, max_layers=1)
