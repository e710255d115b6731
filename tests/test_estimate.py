"""The cost estimate and guard (pypack.packing.estimate) and the load check (pypack.scene.physics).

Counts are checked against numbers worked out by hand from the scene (docs/model.md §1:
a layer holds phi0 of its slab; the bed is taken to the densest packing bound of §5,
0.91 in 2D and 0.74 in 3D); overlaps against Hertz's law (eq. 7) evaluated here.
No test times anything: the speed comes from a cache file the test writes, except in
the one test that checks that measuring returns a plausible number.
"""

from __future__ import annotations

import json
import math
from collections import namedtuple
from pathlib import Path
from typing import Any

import pytest
from conftest import small_scene

import pypack
from pypack.bench import speed as S
from pypack.errors import ConfirmationRequired, ParameterError, UnstableStepError
from pypack.packing import estimate as E
from pypack.packing import speed_cache as C
from pypack.scene.paper import example_scene
from pypack.scene.physics import LOAD_SAFETY, check_load, static_overlaps

#: Speed written to the test cache, particle-steps per second.
SPEED = 1.0e7


@pytest.fixture
def cache(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """An empty cache directory of the test's own; the path of the speed file in it."""
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    return tmp_path / "pypack" / "speed.json"


@pytest.fixture
def speed(cache: Path, monkeypatch: pytest.MonkeyPatch) -> float:
    """A cache holding SPEED for this build, 2D and 3D, 1 and 2 threads; measuring fails."""
    cache.parent.mkdir(parents=True)
    cache.write_text(json.dumps({C.build_key(d, t): SPEED for d in (2, 3) for t in (1, 2)}))
    monkeypatch.setattr(S, "measure_speed", _no_measuring)
    return SPEED


def _no_measuring(dimension: int, threads: int = 1) -> float:
    raise AssertionError("the speed was measured")


Memory = namedtuple("Memory", "available")


def fix_memory(monkeypatch: pytest.MonkeyPatch, available: int) -> None:
    monkeypatch.setattr(E.psutil, "virtual_memory", lambda: Memory(available))


def made(**changes: Any) -> E.Estimate:
    """An estimate of 1000 particles, 10 s and 10 MB, with the given fields changed."""
    values: dict[str, Any] = {
        "n_particles": 1000, "n_layers": 10, "particles_per_layer": 100.0,
        "steps_per_stage": 10_000, "particle_steps": 5.5e7, "memory_bytes": 10 * 2**20,
        "list_entries": 4000, "time_s": 10.0, "speed": 5.5e6, "speed_measured": True,
        "dimension": 2, "threads": 1, "density_bound": 0.91, "dt": 1e-5}
    values.update(changes)
    return E.Estimate(**values)


# --------------------------------------------------------------------------------------
# The counts
# --------------------------------------------------------------------------------------

def test_counts_of_example_5_1_by_hand(speed: float) -> None:
    """5.1: a layer holds 0.4 x 1 m x 0.1 m / (pi 0.01^2) = 127.3 discs (128 whole); the
    bound 0.91 x 0.5 m needs 0.455 / 0.04 = 11.4, so 12 layers, 1536 discs; 1e4 steps per
    stage; 1e4 x 127.3 x (1 + ... + 12 = 78) = 9.932e7 particle-steps, 9.93 s at 1e7/s."""
    est = E.estimate(example_scene("5.1"))
    assert est.particles_per_layer == pytest.approx(0.04 / (math.pi * 1e-4), rel=1e-12)
    assert (est.n_layers, est.n_particles, est.steps_per_stage) == (12, 1536, 10_000)
    assert est.particle_steps == 10_000 * 9932
    assert est.time_s == pytest.approx(9.932, rel=1e-9)
    assert est.speed_measured and est.density_bound == 0.91
    text = str(est)
    assert "\n" not in text
    assert text.startswith("estimate: ~1,536 particles, 12 layers, 10,000 steps per layer, "
                           "9.9e7 particle-steps, ~9.9 s, peak ~")
    assert text.endswith(" MB")


def test_counts_of_example_5_3_fast_by_hand(speed: float) -> None:
    """5.3: 0.25 x 1 m^2 x 0.1 m / ((4/3) pi 0.02^3) = 746.0 spheres per layer (747);
    0.74 x 0.5 / 0.025 = 14.8, so 15 layers, 11 205 spheres. fast(): dt = t_c / 3.2,
    0.5 s per stage, 1 s for the last."""
    s = example_scene("5.3").fast()
    est = E.estimate(s)
    per = 0.025 / (4.0 / 3.0 * math.pi * 0.02**3)
    assert est.particles_per_layer == pytest.approx(per, rel=1e-12)
    assert (est.n_layers, est.n_particles) == (15, 15 * 747)
    steps = round(0.5 / s.dynamics.dt)
    assert est.steps_per_stage == steps
    # ... and the last layer's stage runs another 0.5 s (final_settle_time = 1 s) over
    # all 15 layers
    assert est.particle_steps == steps * math.ceil(per * 120) + steps * math.ceil(per * 15)
    assert est.dimension == 3 and est.density_bound == 0.74


def test_truncated_gaussian_moments_match_quadrature() -> None:
    """E[r^2], E[r^3] of example 5.2's law (mean 0.01, std 0.001, truncated to
    [0.007, 0.013] m) and of a strongly truncated one, against a midpoint rule."""
    def quad(mean: float, std: float, lo: float, hi: float, k: int) -> float:
        n = 200_000
        h = (hi - lo) / n
        num = den = 0.0
        for i in range(n):
            r = lo + (i + 0.5) * h
            w = math.exp(-0.5 * ((r - mean) / std) ** 2)
            num += w * r**k
            den += w
        return num / den

    for law in ({"mean": 0.01, "std": 0.001, "min": 0.007, "max": 0.013},
                {"mean": 0.008, "std": 0.004, "min": 0.002, "max": 0.02}):
        p = pypack.Scene.from_dict({"domain": {"dimension": 2, "length": 1.0, "height": 1.0},
                                    "particles": {"distribution": "gaussian", **law},
                                    "layers": {"thickness": 0.1}}).particles
        for k in (1, 2, 3):
            want = quad(law["mean"], law["std"], law["min"], law["max"], k)
            assert E.radius_moment(p, k) == pytest.approx(want, rel=1e-6)


def test_memory_holds_at_least_the_state_and_grows_with_threads(speed: float) -> None:
    """At least positions, velocities, spin, radius and layer index (2D: 2 + 2 + 1 + 1 +
    1 float64 = 56 B) and the 8 int32 list entries (32 B) per particle; with 2 threads
    the pair loop's buffers add 2 threads x (2 forces + 1 moment) x 8 B per particle."""
    s = example_scene("5.1")
    one, two = E.estimate(s, 1), E.estimate(s, 2)
    assert one.memory_bytes > one.n_particles * (56 + 32)
    assert two.memory_bytes - one.memory_bytes == 2 * 3 * 8 * one.n_particles


def test_nearfield_cutoff_lengthens_the_neighbour_list(speed: float) -> None:
    """A cut-off of 6 r: the list reaches 6.2 r instead of 2.2 r, (6.2 / 2.2)^2 = 7.9 times
    the entries in 2D, and the memory grows."""
    s = example_scene("5.1")
    nf = s.replace(**{"forces.nearfield": {"alpha1": 1e-9, "beta1": 2.0, "cutoff": 0.06}})
    a, b = E.estimate(s), E.estimate(nf)
    assert b.list_entries / a.list_entries == pytest.approx((6.2 / 2.2) ** 2, rel=1e-3)
    assert b.memory_bytes > a.memory_bytes


# --------------------------------------------------------------------------------------
# The speed cache
# --------------------------------------------------------------------------------------

def test_speed_is_measured_once_then_read_from_the_cache(
        cache: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    calls = []
    monkeypatch.setattr(S, "measure_speed", lambda d, t=1: calls.append((d, t)) or 1.23e6)
    assert C.cached_speed(2) is None
    assert S.measured_speed(2) == 1.23e6
    assert S.measured_speed(2) == 1.23e6
    assert calls == [(2, 1)]
    assert C.cached_speed(2) == 1.23e6
    data = json.loads(cache.read_text())
    assert data == {C.build_key(2, 1): 1.23e6}
    key = C.build_key(2, 1)
    assert key.startswith(pypack.__version__ + "|") and key.endswith("|2D|1t")
    assert f"|{Path(pypack._core.__file__).stat().st_size}|" in key


def test_entries_of_earlier_builds_are_dropped(cache: Path,
                                              monkeypatch: pytest.MonkeyPatch) -> None:
    """A rebuilt module (other mtime) replaces its old entry; other installs' stay."""
    key = C.build_key(2, 1)
    version, module, mtime, size, rest = key.split("|", 4)
    old = "|".join([version, module, "1", size, rest])
    other = "|".join([version, "/elsewhere/_core.so", mtime, size, rest])
    cache.parent.mkdir(parents=True)
    cache.write_text(json.dumps({old: 1.0e6, other: 2.0e6}))
    monkeypatch.setattr(S, "measure_speed", lambda d, t=1: 3.0e6)
    assert S.measured_speed(2) == 3.0e6
    assert json.loads(cache.read_text()) == {other: 2.0e6, key: 3.0e6}


@pytest.mark.parametrize("content", ["{not json", "[1, 2]", '{"x": "fast"}'])
def test_broken_cache_is_ignored_and_replaced(cache: Path, monkeypatch: pytest.MonkeyPatch,
                                              content: str) -> None:
    cache.parent.mkdir(parents=True)
    cache.write_text(content)
    monkeypatch.setattr(S, "measure_speed", lambda d, t=1: 2.0e6)
    assert C.cached_speed(3) is None
    assert S.measured_speed(3) == 2.0e6
    assert C.cached_speed(3) == 2.0e6


def test_unwritable_cache_is_ignored(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    blocker = tmp_path / "a-file"
    blocker.write_text("")
    monkeypatch.setenv("XDG_CACHE_HOME", str(blocker))      # pypack/ cannot be made in it
    monkeypatch.setattr(S, "measure_speed", lambda d, t=1: 3.0e6)
    assert S.measured_speed(2) == 3.0e6
    assert C.cached_speed(2) is None


def test_small_pack_is_not_measured(cache: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """generate on a few hundred discs with an empty cache runs without measuring."""
    monkeypatch.setattr(S, "measure_speed", _no_measuring)
    s = small_scene(2)
    est = E.estimate(s)
    assert not S.needs_speed([est])
    assert not est.speed_measured and est.speed == E.NOMINAL_SPEED[2]
    low, high = est.particle_steps / (3.0 * 8.0e6), est.particle_steps / (0.25 * 8.0e6)
    assert est.time_range == pytest.approx((low, high))
    assert (f"~{E.format_seconds(est.time_s)} ({E.format_seconds(low)} - "
            f"{E.format_seconds(high)}, speed not measured)") in str(est)
    pack = pypack.generate(s, 0)
    assert pack.info["n_particles"] <= est.n_particles


def test_a_given_speed_is_the_estimates_and_a_bad_one_is_named(cache: Path) -> None:
    s = small_scene(2)
    est = E.estimate(s, speed=2.0e6)
    assert est.speed_measured and est.speed == 2.0e6
    assert est.time_s == pytest.approx(est.particle_steps / 2.0e6)
    for bad in (0.0, -1.0, math.nan, math.inf, "fast"):
        with pytest.raises(ParameterError, match=r"^speed must be a finite number > 0"):
            E.estimate(s, speed=bad)


def test_the_library_never_measures(cache: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """generate() of a scene that could take above an hour on a slow machine, with no
    stored speed, asks for confirmation (judged at the slow end of the nominal range)
    instead of running a benchmark; one whose nominal time is well within the hour
    but whose slow end is not asks too."""
    monkeypatch.setattr(S, "measure_speed", _no_measuring)
    big = example_scene("5.3").replace(**{"domain.length": 2.5, "domain.width": 2.5})
    est = E.estimate(big)
    assert S.needs_speed([est]) and not est.speed_measured
    assert est.time_s < E.CONFIRM_SECONDS < est.time_range[1]
    with pytest.raises(ConfirmationRequired, match="which may be above the 60 min.*speed "
                                                   "was not measured"):
        pypack.generate(big, 0)
    small = example_scene("5.3")               # its slow end is within the hour
    assert E.estimate(small).time_range[1] < E.CONFIRM_SECONDS


def test_measured_speed_is_plausible(cache: Path) -> None:
    """A real measurement (about a second): millions of particle-steps per second on this
    build, and never below the floor the guard assumes."""
    speed = S.measured_speed(2)
    assert E.FLOOR_SPEED < speed < 1e10
    assert C.cached_speed(2) == speed


# --------------------------------------------------------------------------------------
# The guard
# --------------------------------------------------------------------------------------

HUGE = [
    # 2D, L = 100 m, H_d = 100 m, r = 5 mm: 2275 layers of 50 930 discs, 1.2e8
    ({"domain": {"dimension": 2, "length": 100.0, "height": 100.0},
      "particles": {"radius": 0.005}}, 2275 * 50930),
    # 2D, L = 1000 m: 2275 layers of 509 296 discs, 1.2e9
    ({"domain": {"dimension": 2, "length": 1000.0, "height": 100.0},
      "particles": {"radius": 0.005}}, 2275 * 509296),
    # 3D, 100 m x 100 m x 10 m, r = 1 cm, phi0 = 0.25: 296 layers of 5.97e7 spheres
    ({"domain": {"dimension": 3, "length": 100.0, "width": 100.0, "height": 10.0},
      "particles": {"radius": 0.01}, "layers": {"density": 0.25}}, 296 * 59683104),
    # the same 100 m high: 2960 layers, 1.8e11
    ({"domain": {"dimension": 3, "length": 100.0, "width": 100.0, "height": 100.0},
      "particles": {"radius": 0.01}, "layers": {"density": 0.25}}, 2960 * 59683104),
]


@pytest.mark.parametrize(("data", "n"), HUGE, ids=["1e8", "1e9", "1e10", "1e11"])
def test_huge_packs_are_refused_for_memory_with_the_estimate(
        data: dict[str, Any], n: int, speed: float, monkeypatch: pytest.MonkeyPatch) -> None:
    """10^8 to 10^11 particles on a machine with 16 GiB available: a ParameterError about
    memory that quotes the estimate; from 10^9 on also the 32-bit counts."""
    fix_memory(monkeypatch, 16 * 2**30)
    s = pypack.Scene.from_dict(data)
    est = E.estimate(s)
    assert est.n_particles == n
    with pytest.raises(ParameterError) as err:
        E.check_cost(est, yes=True)
    msg = str(err.value)
    assert "memory" in msg and str(est) in msg
    assert ("32-bit" in msg) == (n > 2**31 // 8)


def test_generate_refuses_a_huge_pack_before_running(speed: float) -> None:
    """Whatever the machine: 1.8e11 spheres need terabytes; generate says so at once."""
    s = pypack.Scene.from_dict(HUGE[-1][0])
    with pytest.raises(ParameterError, match="memory") as err:
        pypack.generate(s, 0, yes=True)
    assert "estimate: ~176,661,987,840 particles" in str(err.value)


@pytest.mark.parametrize(("key", "value", "steps"), [
    ("dynamics.settle_time", 1.0e9, 1.0e13),   # 1e9 s / 1e-4 s
    ("dynamics.dt", 1.0e-12, 1.0e12),          # 1 s / 1e-12 s
])
def test_steps_beyond_32_bits_are_refused(key: str, value: float, steps: float,
                                          speed: float) -> None:
    s = example_scene("5.1").replace(**{key: value})
    assert E.estimate(s).steps_per_stage == steps
    with pytest.raises(ParameterError) as err:
        pypack.generate(s, 0, yes=True)
    msg = str(err.value)
    assert "32-bit step count" in msg and "dynamics.settle_time" in msg
    assert "dynamics.dt" in msg and "estimate: ~1,536 particles" in msg


def test_two_hour_run_needs_confirmation() -> None:
    est = made(time_s=7200.0)
    with pytest.raises(ConfirmationRequired) as err:
        E.check_cost(est)
    assert "2.0 h" in str(err.value) and "yes=True" in str(err.value)
    assert str(est) in str(err.value)
    assert E.check_cost(est, yes=True) is None
    assert not issubclass(ConfirmationRequired, ParameterError)


def test_packs_and_workers_count_in_the_time() -> None:
    """6 packs of 20 min: 2 h on one worker (ask), 1 h on two (not above: run), 40 min on
    three; 4 cells of 15 min x 2 packs on 2 workers: 1 h."""
    est = made(time_s=1200.0)
    with pytest.raises(ConfirmationRequired, match="6 packs: ~2.0 h"):
        E.check_cost(est, packs=6)
    E.check_cost(est, packs=6, workers=2)
    E.check_cost(est, packs=6, workers=3)
    assert E.run_cost(est, packs=6, workers=3)[0] == pytest.approx(2400.0)
    cells = [made(time_s=900.0)] * 4
    assert E.run_cost(cells, packs=2, workers=2)[0] == pytest.approx(3600.0)
    with pytest.raises(ConfirmationRequired, match="10 packs on 2 workers"):
        E.check_cost(cells + [made(time_s=10.0)], packs=2, workers=2)


def test_memory_counts_the_packs_that_run_at_once(monkeypatch: pytest.MonkeyPatch) -> None:
    """3 GiB per pack with 8 GiB available: one worker fits, three (9 GiB plus two
    processes) do not; the message says how many run at once and suggests fewer."""
    fix_memory(monkeypatch, 8 * 2**30)
    est = made(memory_bytes=3 * 2**30)
    E.check_cost(est, packs=3, workers=1)
    E.check_cost(est, packs=3, workers=2)
    with pytest.raises(ParameterError, match=r"3 packs at once.*fewer workers"):
        E.check_cost(est, packs=3, workers=3)
    assert E.run_cost(est, packs=3, workers=3)[1] == 9 * 2**30 + 2 * E.PROCESS_MEMORY


def test_check_cost_rejects_wrong_arguments() -> None:
    for kwargs in ({"packs": 0}, {"workers": 0}, {"packs": 1.5}):
        with pytest.raises(ParameterError):
            E.check_cost(made(), **kwargs)
    with pytest.raises(ParameterError):
        E.check_cost([])


@pytest.mark.parametrize(("seconds", "text"), [
    (0.5, "0.5 s"), (45.0, "45 s"), (600.0, "10 min"), (7200.0, "2.0 h"),
    (86400.0 * 3, "3 days")])
def test_format_seconds(seconds: float, text: str) -> None:
    assert E.format_seconds(seconds) == text


@pytest.mark.parametrize(("n", "text"), [
    (512, "512 B"), (12 * 2**20, "12 MB"), (3.1 * 2**30, "3.1 GB"), (2.5 * 2**40, "2.5 TB")])
def test_format_bytes(n: float, text: str) -> None:
    assert E.format_bytes(n) == text


# --------------------------------------------------------------------------------------
# The load check
# --------------------------------------------------------------------------------------

def hertz_ratio(force: float, rstar: float, estar: float, r: float) -> float:
    """delta / r from F = (4/3) E* sqrt(r*) delta^(3/2)."""
    return (3.0 * force / (4.0 * estar * math.sqrt(rstar))) ** (2.0 / 3.0) / r


def test_static_overlap_of_example_5_1_by_hand() -> None:
    """F = 1000 x 2 x 0.5 x pi 0.01^2 = 0.314 N; E* = 1e8 / (2 x 0.9375) = 5.33e7 Pa for a
    pair (r* = r / 2), delta / r = 1.57e-3; on a floor of E_w = 3e8 Pa, E* = 8e7 Pa, r* = r."""
    s = example_scene("5.1").replace(**{"material.wall_young": 3.0e8})
    ov = static_overlaps(s)
    force = 1000.0 * 2.0 * 0.5 * math.pi * 1e-4
    assert ov["force"] == pytest.approx(force, rel=1e-12)
    assert ov["pair"] == pytest.approx(hertz_ratio(force, 0.005, 1e8 / 1.875, 0.01), rel=1e-9)
    assert ov["pair"] == pytest.approx(1.5745e-3, rel=1e-4)
    assert ov["wall"] == pytest.approx(hertz_ratio(force, 0.01, 8.0e7, 0.01), rel=1e-9)


@pytest.mark.parametrize("dt", [1e-4, 1e-2, "auto"])
def test_too_heavy_load_is_a_parameter_error_at_any_step(dt: Any) -> None:
    """rho = 1e6 kg/m^3 and g = 1e4 m/s^2 on example 5.1: F = 1.57e6 N, delta / r = 46 for
    a pair: a ParameterError that names the stiffness and the load, not the step."""
    s = example_scene("5.1").replace(**{"particles.density": 1e6, "forces.gravity": 1e4,
                                        "dynamics.dt": dt})
    with pytest.raises(ParameterError) as err:
        pypack.generate(s, 0)
    assert not isinstance(err.value, UnstableStepError)
    msg = str(err.value)
    assert "too heavy for the contact stiffness" in msg
    for key in ("material.young", "particles.density", "forces.gravity", "domain.height"):
        assert key in msg
    force = 1e6 * 1e4 * 0.5 * math.pi * 1e-4
    assert f"{hertz_ratio(force, 0.005, 1e8 / 1.875, 0.01):.3g}" == "46"
    assert "static overlap of 46 r" in msg
    assert 'dt = "auto"' not in msg and "use a smaller" not in msg


@pytest.mark.parametrize(("young", "refused"), [(2.31e5, True), (3.37e5, False)])
def test_load_bound_is_max_overlap_over_the_safety_factor(young: float, refused: bool) -> None:
    """delta / r = 1.5745e-3 (1e8 / E)^(2/3): 0.090 at E = 2.31e5 Pa, above 0.1 / 1.25,
    and 0.070 at 3.37e5 Pa, below."""
    s = example_scene("5.1").replace(**{"material.young": young})
    ratio = 1.5745e-3 * (1e8 / young) ** (2.0 / 3.0)
    assert static_overlaps(s)["pair"] == pytest.approx(ratio, rel=1e-3)
    assert (LOAD_SAFETY * ratio > 0.1) == refused
    if refused:
        with pytest.raises(ParameterError, match="too heavy"):
            check_load(s)
    else:
        check_load(s)


def test_soft_wall_names_the_wall_modulus() -> None:
    """E_w = 5e4 Pa under the 5.1 bed: E* = 5.33e4 Pa against the floor, delta / r = 0.125."""
    s = example_scene("5.1").replace(**{"material.wall_young": 5.0e4})
    estar = 1e8 * 5e4 / (5e4 * 0.9375 + 1e8 * 0.9375)
    assert static_overlaps(s)["wall"] == pytest.approx(
        hertz_ratio(0.1 * math.pi, 0.01, estar, 0.01), rel=1e-9)
    with pytest.raises(ParameterError, match=r"against the floor.*material\.wall_young"):
        check_load(s)


@pytest.mark.parametrize("name", ["5.1", "5.2", "5.3", "5.4"])
def test_paper_examples_pass_the_load_check(name: str) -> None:
    check_load(example_scene(name))
    assert LOAD_SAFETY * max(static_overlaps(example_scene(name))["pair"],
                             static_overlaps(example_scene(name))["wall"]) < 0.01


def test_no_gravity_no_load() -> None:
    check_load(example_scene("5.1").replace(**{"forces.gravity": 0.0,
                                               "material.young": 1.0}))


def test_active_zone_counts_only_the_layers_within_its_depth():
    """Example 5.3 (r = 0.02 m, phi0 h0 = 0.025 m per layer, at most 0.025 / 0.74 m thick
    when settled): a depth of 4 diameters (0.16 m) spans ceil(0.16 / 0.0338) = 5 settled
    layers, so a stage integrates at most 2 + 5 = 7 layers; the sum over the 15 estimated
    layers is 1 + 2 + ... + 7 + 8 x 7 = 84 layer-stages instead of 120."""
    scene = example_scene("5.3")
    full = E.estimate(scene, )
    zone = E.estimate(scene.replace(**{"dynamics.active_depth": 4.0}), )
    assert full.n_layers == zone.n_layers == 15
    steps = full.steps_per_stage
    # particle-steps = steps x ceil(particles per layer x layer-stages): within one particle
    assert zone.particle_steps == pytest.approx(84 * full.particles_per_layer * steps,
                                                abs=steps)
    assert full.particle_steps == pytest.approx(120 * full.particles_per_layer * steps,
                                                abs=steps)
