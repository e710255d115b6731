"""Placed radii follow the requested size law (pypack.scene.sizes, pypack.packing.layers).

Every reference below is written here, independently of pypack.scene.sizes: the truncated
laws from scipy.stats, the sieve curve's number CDF from its definition (log-uniform
diameters within a class, a class's number share its mass share over its mean particle
mass), binomial bounds from scipy.stats.binom. The radii are those RSA placed, in real
packs (pypack.generate) or in stacks of RSA layers without settling (LayerPlacer, the
same placement generate uses, much faster).

Statistical checks use fixed seeds and a stated significance, not tuned bounds: a
Kolmogorov-Smirnov test passes when its p-value is above P_MIN = 0.001; bounds on shares
and means are 4 standard errors (or the binomial 1e-4 / 1 - 1e-4 quantiles).
"""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest
from scipy import stats

import pypack
from pypack.native.rsa import rng_state
from pypack.packing.layers import LayerPlacer

#: Significance of every KS test: it fails when p <= P_MIN.
P_MIN = 1e-3
#: Standard errors allowed on a share or a mean (two-sided p ~ 6e-5 for a normal).
Z = 4.0
#: Lower and upper quantile of the binomial bounds.
Q_BINOM = 1e-4


# ---------------------------------------------------------------- references (no pypack)

def truncnorm(mean: float, std: float, lo: float, hi: float):
    return stats.truncnorm((lo - mean) / std, (hi - mean) / std, loc=mean, scale=std)


def truncated_lognormal_cdf(median: float, sigma: float, lo: float, hi: float):
    base = stats.lognorm(s=sigma, scale=median)
    a, b = base.cdf(lo), base.cdf(hi)
    return lambda r: np.clip((base.cdf(r) - a) / (b - a), 0.0, 1.0)


def sieve_number_cdf(diameters: list[float], passing: list[float]):
    """Number CDF in radius of a sieve curve: class k, diameters log-uniform on
    [d_k, d_k+1], holds mass share passing[k+1] - passing[k]; its number share is that
    over the class's mean d^3 (the 3rd moment of scipy's loguniform)."""
    classes = [(diameters[k], diameters[k + 1], passing[k + 1] - passing[k])
               for k in range(len(diameters) - 1) if passing[k + 1] > passing[k]]
    laws = [stats.loguniform(d1, d2) for d1, d2, _ in classes]
    weights = np.array([mass / law.moment(3) for (_, _, mass), law in zip(classes, laws,
                                                                        strict=True)])
    weights /= weights.sum()
    return lambda r: sum(w * law.cdf(2.0 * np.asarray(r)) for w, law in zip(weights, laws,
                                                                           strict=True))


# ---------------------------------------------------------------- packs

def rsa_stack(scene: pypack.Scene, seed: int, n_layers: int) -> np.ndarray:
    """Radii placed in ``n_layers`` RSA layers stacked one on another (no settling), the
    way generate places them: one LayerPlacer (carrying unplaced radii over), the seed's
    RSA stream."""
    state = rng_state(seed)
    placer = LayerPlacer(scene, np.random.SeedSequence(seed))
    dim = scene.domain.dimension
    positions, radii = np.zeros((0, dim)), np.zeros(0)
    h0 = scene.layers.thickness
    for k in range(n_layers):
        x, r, _ = placer.place(positions, radii, k * h0, (k + 1) * h0, state)
        positions, radii = np.vstack([positions, x]), np.concatenate([radii, r])
    return radii


def scene_2d(particles: dict, *, length: float = 1.0, thickness: float = 0.08,
             density: float = 0.4, placement: str = "law",
             height: float = 0.2) -> pypack.Scene:
    return pypack.Scene.from_dict({
        "domain": {"dimension": 2, "length": length, "height": height},
        "particles": particles,
        "layers": {"thickness": thickness, "density": density, "placement": placement},
        "dynamics": {"settle_time": 0.3}})


def generated_radii(scene: pypack.Scene, seed: int) -> np.ndarray:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", pypack.UnsettledPackWarning)
        return pypack.generate(scene, seed=seed).radii


GAUSSIAN = {"distribution": "gaussian", "mean": 0.01, "std": 0.003, "min": 0.005,
            "max": 0.015}
LOGNORMAL = {"distribution": "lognormal", "median": 0.01, "sigma": 0.3, "min": 0.005,
             "max": 0.02}
UNIFORM = {"distribution": "uniform", "min": 0.006, "max": 0.014}
TABLE = {"distribution": "table", "diameters": [0.01, 0.016, 0.022, 0.03],
         "passing": [0.0, 0.3, 0.7, 1.0]}

REFERENCE_CDF = {
    "gaussian": truncnorm(0.01, 0.003, 0.005, 0.015).cdf,
    "lognormal": truncated_lognormal_cdf(0.01, 0.3, 0.005, 0.02),
    "uniform": stats.uniform(loc=0.006, scale=0.008).cdf,
    "table": sieve_number_cdf(TABLE["diameters"], TABLE["passing"]),
}
LAWS = {"gaussian": GAUSSIAN, "lognormal": LOGNORMAL, "uniform": UNIFORM, "table": TABLE}


# ---------------------------------------------------------------- KS tests

def test_reference_cdfs_are_proper():
    """The references themselves: 0 below the smallest radius, 1 at the largest."""
    for name, law in LAWS.items():
        cdf = REFERENCE_CDF[name]
        lo = law.get("min", min(law.get("diameters", [1.0])) / 2)
        hi = law.get("max", max(law.get("diameters", [0.0])) / 2)
        assert float(cdf(0.999 * lo)) == pytest.approx(0.0, abs=1e-12), name
        assert float(cdf(hi)) == pytest.approx(1.0, abs=1e-12), name


@pytest.mark.parametrize("name", sorted(LAWS))
def test_radii_of_rsa_layers_follow_the_law(name: str):
    """~700-1000 radii from 6 RSA layers (phi0 = 0.4, placement "law"): KS p > 0.001."""
    radii = rsa_stack(scene_2d(LAWS[name]), seed=11, n_layers=6)
    assert radii.size >= 400
    result = stats.kstest(radii, REFERENCE_CDF[name])
    assert result.pvalue > P_MIN, (name, radii.size, result)


@pytest.mark.parametrize("name", ["lognormal", "table"])
def test_radii_of_a_generated_pack_follow_the_law(name: str):
    """A real 2D pack (RSA + settling, ~300-450 particles): KS p > 0.001."""
    scene = scene_2d(LAWS[name], length=1.0, thickness=0.06, height=0.12)
    radii = generated_radii(scene, seed=3)
    assert radii.size >= 250
    result = stats.kstest(radii, REFERENCE_CDF[name])
    assert result.pvalue > P_MIN, (name, radii.size, result)


def test_near_saturation_law_follows_the_law_and_per_try_leans_small():
    """phi0 = 0.5 (close to 2D RSA saturation, ~0.547 in bulk, lower in a slab five mean
    diameters thick), Gaussian radii on [0.5, 1.5] r_m: "law" passes the KS test and its
    mean radius is within 4 standard errors of the law's; "per-try" places radii whose
    mean is more than 4 standard errors below it."""
    law = truncnorm(0.01, 0.003, 0.005, 0.015)
    means = {}
    for placement in ("law", "per-try"):
        scene = scene_2d(GAUSSIAN, thickness=0.1, density=0.5, placement=placement)
        radii = rsa_stack(scene, seed=5, n_layers=6)
        assert radii.size >= 500
        se = law.std() / math.sqrt(radii.size)
        means[placement] = (radii.mean(), se)
        if placement == "law":
            assert stats.kstest(radii, law.cdf).pvalue > P_MIN
            assert abs(radii.mean() - law.mean()) < Z * se, means
        else:
            assert radii.mean() < law.mean() - Z * se, means
            assert stats.kstest(radii, law.cdf).pvalue < P_MIN


# ---------------------------------------------------------------- discrete mixtures

def binomial_bounds(n: int, p: float) -> tuple[float, float]:
    """The Q_BINOM and 1 - Q_BINOM quantiles of Binomial(n, p), as counts."""
    return float(stats.binom.ppf(Q_BINOM, n, p)), float(stats.binom.isf(Q_BINOM, n, p))


def test_discrete_by_number_gives_the_number_shares():
    """Three radii, number fractions 0.5 / 0.3 / 0.2: the count of each radius among N
    placed lies within the binomial(N, f) 1e-4 and 1 - 1e-4 quantiles."""
    radii_req, fractions = [0.006, 0.01, 0.014], [0.5, 0.3, 0.2]
    scene = scene_2d({"distribution": "discrete", "radii": radii_req,
                      "fractions": fractions, "basis": "number"})
    radii = rsa_stack(scene, seed=21, n_layers=6)
    assert set(np.unique(radii)) <= set(radii_req)
    n = radii.size
    assert n >= 500
    for r, f in zip(radii_req, fractions, strict=True):
        count = int(np.sum(radii == r))
        lo, hi = binomial_bounds(n, f)
        assert lo <= count <= hi, (r, count, n, f, lo, hi)


@pytest.mark.parametrize("dimension", [2, 3])
def test_discrete_by_volume_gives_the_volume_shares(dimension: int):
    """Two radii with volume (mass) fractions 0.4 / 0.6: the number share of the small
    one is p = (0.4 / r1^3) / (0.4 / r1^3 + 0.6 / r2^3) (particles are spheres also in
    2D, mass ~ r^3); its count N1 among N placed is Binomial(N, p), and the placed volume
    share N1 r1^3 / (N1 r1^3 + (N - N1) r2^3), increasing in N1, lies between its values
    at the binomial 1e-4 and 1 - 1e-4 quantiles."""
    r1, r2, f1, f2 = 0.006, 0.014, 0.4, 0.6
    part = {"distribution": "discrete", "radii": [r1, r2], "fractions": [f1, f2],
            "basis": "volume"}
    if dimension == 2:
        scene = scene_2d(part)
        n_layers = 6
    else:
        scene = pypack.Scene.from_dict({
            "domain": {"dimension": 3, "length": 0.25, "width": 0.25, "height": 0.2},
            "particles": part, "layers": {"thickness": 0.06, "density": 0.3}})
        n_layers = 3
    radii = rsa_stack(scene, seed=31, n_layers=n_layers)
    n = radii.size
    assert n >= 800
    n1 = int(np.sum(radii == r1))
    assert n1 + int(np.sum(radii == r2)) == n
    p = (f1 / r1**3) / (f1 / r1**3 + f2 / r2**3)

    def share(k: float) -> float:
        return k * r1**3 / (k * r1**3 + (n - k) * r2**3)

    lo, hi = binomial_bounds(n, p)
    placed = share(n1)
    assert share(lo) <= placed <= share(hi), (placed, share(lo), share(hi), n1, n, p)
    # the bound is tight enough to mean something: the requested share sits inside it
    # and the interval is narrower than +-0.1
    assert share(lo) <= f1 <= share(hi)
    assert share(hi) - share(lo) < 0.2


# ---------------------------------------------------------------- sieve curve

def test_table_mass_passing_each_sieve_follows_the_curve():
    """The mass (sum of r^3) of the placed particles passing each aperture equals the
    requested passing within 4 standard errors of the ratio estimator
    sum(m_i I_i) / sum(m_i) (linearised: se^2 = sum(m_i (I_i - P))^2 / (sum m_i)^2),
    and within 0.05 absolute in any case."""
    scene = scene_2d(TABLE)
    radii = rsa_stack(scene, seed=41, n_layers=8)
    assert radii.size >= 400
    d = 2.0 * radii
    m = d**3
    for aperture, wanted in zip(TABLE["diameters"], TABLE["passing"], strict=True):
        inside = (d <= aperture * (1 + 1e-12)).astype(float)
        got = float(np.sum(m * inside) / np.sum(m))
        se = float(np.sqrt(np.sum((m * (inside - got)) ** 2)) / np.sum(m))
        assert abs(got - wanted) <= max(Z * se, 1e-9), (aperture, got, wanted, se)
        assert abs(got - wanted) < 0.05, (aperture, got, wanted)


# ---------------------------------------------------------------- validation

def build(particles: dict, **layers) -> pypack.Scene:
    return pypack.Scene.from_dict({
        "domain": {"dimension": 2, "length": 1.0, "height": 0.2},
        "particles": particles, "layers": {"thickness": 0.1, **layers}})


@pytest.mark.parametrize(("particles", "layers", "keys"), [
    ({"distribution": "discrete", "radii": [0.01, 0.02], "fractions": [0.5, 0.4]}, {},
     ["particles.fractions", "sum to 1"]),
    ({"distribution": "discrete", "radii": [0.01, 0.02, 0.03], "fractions": [0.5, 0.5]}, {},
     ["particles.radii", "particles.fractions"]),
    ({"distribution": "table", "diameters": [0.01, 0.03, 0.02], "passing": [0, 0.5, 1]}, {},
     ["particles.diameters"]),
    ({"distribution": "table", "diameters": [0.01, 0.02, 0.02], "passing": [0, 0.5, 1]}, {},
     ["particles.diameters"]),
    ({"distribution": "table", "diameters": [0.01, 0.02, 0.03], "passing": [0.1, 0.5, 1]},
     {}, ["particles.passing"]),
    ({"distribution": "table", "diameters": [0.01, 0.02, 0.03], "passing": [0, 0.5, 0.9]},
     {}, ["particles.passing"]),
    ({"distribution": "table", "diameters": [0.01, 0.02, 0.03], "passing": [0, 0.6, 0.4]},
     {}, ["particles.passing"]),
    ({"distribution": "table", "diameters": [0.01, 0.02, 0.03], "passing": [0, 1]}, {},
     ["particles.diameters", "particles.passing"]),
    ({"distribution": "uniform", "min": 0.001, "max": 0.031}, {}, ["particles", "30"]),
    ({"distribution": "discrete", "radii": [0.001, 0.0305], "fractions": [0.5, 0.5]}, {},
     ["particles", "30"]),
    ({"distribution": "lognormal", "median": 0.01, "sigma": 0.3, "min": 0.005,
      "max": 0.02}, {"placement": "per-try"}, ["layers.placement", "lognormal"]),
    ({"distribution": "uniform", "min": 0.005, "max": 0.01}, {"placement": "per-try"},
     ["layers.placement", "uniform"]),
])
def test_invalid_size_laws_are_refused_naming_the_key(particles, layers, keys):
    with pytest.raises(pypack.ParameterError) as info:
        build(particles, **layers)
    for key in keys:
        assert key in str(info.value), (key, str(info.value))


def test_limits_of_validation_are_where_stated():
    """Just inside every limit is accepted: fractions summing to 1 within 1e-6, a ratio
    of exactly 30, passing flat over a class, per-try with the gaussian law."""
    build({"distribution": "discrete", "radii": [0.01, 0.02], "fractions": [0.5, 0.5000005]})
    build({"distribution": "uniform", "min": 0.001, "max": 0.03})
    build({"distribution": "table", "diameters": [0.01, 0.02, 0.03, 0.04],
           "passing": [0.0, 0.5, 0.5, 1.0]})
    build(GAUSSIAN, placement="per-try")


def test_lognormal_far_in_its_upper_tail_is_sampled_by_its_law() -> None:
    """median 15 mm, sigma 0.0866, truncated to [10, 20] mm: draws follow scipy's
    truncated normal of ln r (no collapse onto a few values in the tail)."""
    from pypack.scene.sizes import TruncatedLogNormal

    law = TruncatedLogNormal(0.015, 0.0866, 0.01, 0.02)
    x = law.sample(np.random.default_rng(3), 20000)
    a, b = (np.log(0.01) - np.log(0.015)) / 0.0866, (np.log(0.02) - np.log(0.015)) / 0.0866
    ref = stats.truncnorm(a, b, loc=np.log(0.015), scale=0.0866)
    assert stats.kstest(np.log(x), ref.cdf).pvalue > 1e-3
    assert len(np.unique(x)) > 19000


def test_size_law_keys_refused_or_accepted_where_they_should_be() -> None:
    base = {"domain": {"dimension": 2, "length": 0.5, "height": 0.1},
            "layers": {"thickness": 0.1}}
    with pytest.raises(pypack.ParameterError, match="particles.median"):
        pypack.Scene.from_dict(base | {"particles": {"distribution": "lognormal",
                                                     "median": 0.005, "sigma": 0.05,
                                                     "min": 0.01, "max": 0.011}})
    with pytest.raises(pypack.ParameterError, match="layers.keep_radius"):
        pypack.Scene.from_dict(base | {"layers": {"thickness": 0.1, "keep_radius": True}})
    # a radius with no share sets neither bound (it is never drawn)
    zero = pypack.Scene.from_dict(base | {"particles": {"distribution": "discrete",
                                                        "radii": [0.01, 0.4],
                                                        "fractions": [1.0, 0.0]}})
    assert zero.particles.r_max == 0.01
