"""Radius laws (docs/model.md §1): what a scene's ``[particles]`` asks for, as objects
that draw radii by number and give the number CDF.

Every law is stated *by number* here: a discrete mixture given by volume (mass, for one
density) and a sieve curve (mass passing) are turned into number shares by dividing
each class's share by its mean particle volume. Particles are spheres also in 2D, so a
particle's mass is always proportional to r³.

Laws: :class:`Congruent`, :class:`TruncatedNormal`, :class:`TruncatedLogNormal`,
:class:`Uniform`, :class:`Discrete`, :class:`SieveCurve`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np
from scipy import stats


class ParticleKeys(Protocol):
    """The ``[particles]`` keys a size law is built from (:class:`pypack.scene.sections.
    Particles` is one; the laws know nothing else of the scene)."""

    distribution: str
    radius: float
    mean: float
    std: float
    median: float
    sigma: float
    min: float
    max: float
    basis: str
    radii: tuple[float, ...]
    fractions: tuple[float, ...]
    diameters: tuple[float, ...]
    passing: tuple[float, ...]

#: Codes of the laws the compiled core draws itself (the paper's draw-per-try RSA).
LAW_CODES = {"congruent": 0, "gaussian": 1}


def law_arguments(p: ParticleKeys) -> tuple[int, float, float, float, float, float]:
    """(law code, radius, mean, std, min, max) as the core's rsa_layer takes them, m."""
    return (LAW_CODES[p.distribution], p.radius, p.mean, p.std, p.min, p.max)


def particle_volume(radii: np.ndarray | float, dim: int) -> np.ndarray:
    """Disc area pi r^2 (2D, m^2) or sphere volume (4/3) pi r^3 (3D, m^3)."""
    r = np.asarray(radii, dtype=np.float64)
    return math.pi * r**2 if dim == 2 else (4.0 / 3.0) * math.pi * r**3


def truncated_normal_moments(mean: float, std: float, lo: float, hi: float) -> tuple[float, float]:
    """Mean and standard deviation of Normal(mean, std) truncated to [lo, hi], m."""
    if std == 0.0:
        return mean, 0.0
    a, b = (lo - mean) / std, (hi - mean) / std
    pdf = lambda t: math.exp(-0.5 * t * t) / math.sqrt(2.0 * math.pi)  # noqa: E731
    cdf = lambda t: 0.5 * (1.0 + math.erf(t / math.sqrt(2.0)))  # noqa: E731
    z = cdf(b) - cdf(a)
    m = mean + std * (pdf(a) - pdf(b)) / z
    var = std**2 * (1.0 + (a * pdf(a) - b * pdf(b)) / z - ((pdf(a) - pdf(b)) / z) ** 2)
    return m, math.sqrt(var)


def _truncated_standard(lo: float, hi: float, centre: float, scale: float) -> Any:
    """The standard normal truncated to [(lo - centre) / scale, (hi - centre) / scale]
    (scipy's truncnorm, accurate also far in a tail, where differences of the normal CDF
    cancel)."""
    return stats.truncnorm((lo - centre) / scale, (hi - centre) / scale)


class SizeLaw:
    """A radius law by number: :meth:`sample`, :meth:`cdf`, bounds and moments."""

    r_min: float
    r_max: float

    def sample(self, rng: np.random.Generator, n: int) -> np.ndarray:
        """n radii drawn independently by number, m."""
        return self.quantile(rng.random(n))

    def quantile(self, u: np.ndarray) -> np.ndarray:        # pragma: no cover - abstract
        raise NotImplementedError

    def cdf(self, r: Any) -> np.ndarray:                    # pragma: no cover - abstract
        """Fraction by number of particles with radius <= r."""
        raise NotImplementedError

    def moment(self, k: int) -> float:
        """E[r^k] by number, m^k, from the CDF on a fine grid (midpoint rule on 4000
        intervals; atoms of a discrete law fall inside one interval each)."""
        if self.r_max == self.r_min:
            return float(self.r_min**k)
        grid = np.linspace(self.r_min, self.r_max, 4001)
        c = self.cdf(grid)
        mids = 0.5 * (grid[1:] + grid[:-1])
        return float(self.r_min**k * c[0] + np.sum(np.diff(c) * mids**k))

    def mean_volume(self, dim: int) -> float:
        """Mean particle volume (3D, m^3) or disc area (2D, m^2) by number."""
        return math.pi * self.moment(2) if dim == 2 else 4.0 / 3.0 * math.pi * self.moment(3)


@dataclass(frozen=True)
class Congruent(SizeLaw):
    radius: float

    @property
    def r_min(self) -> float:   # type: ignore[override]
        return self.radius

    @property
    def r_max(self) -> float:   # type: ignore[override]
        return self.radius

    def quantile(self, u: np.ndarray) -> np.ndarray:
        return np.full(np.shape(u), self.radius)

    def cdf(self, r: Any) -> np.ndarray:
        return (np.asarray(r, dtype=np.float64) >= self.radius).astype(np.float64)


class _Bounded(SizeLaw):
    """A law on [lo, hi]: its bounds are the smallest and largest radius."""

    lo: float
    hi: float

    @property
    def r_min(self) -> float:   # type: ignore[override]
        return self.lo

    @property
    def r_max(self) -> float:   # type: ignore[override]
        return self.hi


@dataclass(frozen=True)
class TruncatedNormal(_Bounded):
    mean: float
    std: float
    lo: float
    hi: float

    def quantile(self, u: np.ndarray) -> np.ndarray:
        if self.std == 0.0:
            return np.full(np.shape(u), min(max(self.mean, self.lo), self.hi))
        t = _truncated_standard(self.lo, self.hi, self.mean, self.std).ppf(np.asarray(u))
        return np.clip(self.mean + self.std * t, self.lo, self.hi)

    def cdf(self, r: Any) -> np.ndarray:
        r = np.asarray(r, dtype=np.float64)
        if self.std == 0.0:
            return (r >= min(max(self.mean, self.lo), self.hi)).astype(np.float64)
        law = _truncated_standard(self.lo, self.hi, self.mean, self.std)
        return np.clip(law.cdf((r - self.mean) / self.std), 0.0, 1.0)


@dataclass(frozen=True)
class TruncatedLogNormal(_Bounded):
    """ln r normal with median ``median`` and standard deviation ``sigma``, truncated to
    [lo, hi]."""

    median: float
    sigma: float
    lo: float
    hi: float

    def _log_law(self) -> Any:
        return _truncated_standard(math.log(self.lo), math.log(self.hi),
                                   math.log(self.median), self.sigma)

    def quantile(self, u: np.ndarray) -> np.ndarray:
        if self.sigma == 0.0:
            return np.full(np.shape(u), min(max(self.median, self.lo), self.hi))
        t = self._log_law().ppf(np.asarray(u))
        return np.clip(self.median * np.exp(self.sigma * t), self.lo, self.hi)

    def cdf(self, r: Any) -> np.ndarray:
        r = np.asarray(r, dtype=np.float64)
        if self.sigma == 0.0:
            return (r >= min(max(self.median, self.lo), self.hi)).astype(np.float64)
        t = (np.log(np.maximum(r, 1e-300)) - math.log(self.median)) / self.sigma
        return np.clip(self._log_law().cdf(t), 0.0, 1.0)


@dataclass(frozen=True)
class Uniform(_Bounded):
    """Radius uniform by number on [lo, hi]."""

    lo: float
    hi: float

    def quantile(self, u: np.ndarray) -> np.ndarray:
        return self.lo + np.asarray(u) * (self.hi - self.lo)

    def cdf(self, r: Any) -> np.ndarray:
        r = np.asarray(r, dtype=np.float64)
        if self.hi == self.lo:
            return (r >= self.lo).astype(np.float64)
        return np.clip((r - self.lo) / (self.hi - self.lo), 0.0, 1.0)


@dataclass(frozen=True)
class Discrete(SizeLaw):
    """A mixture of radii with number fractions ``number`` (summing to 1)."""

    radii: tuple[float, ...]
    number: tuple[float, ...]

    @classmethod
    def by_basis(cls, radii: Any, fractions: Any, basis: str) -> Discrete:
        """From fractions by "number" or by "volume" (mass, for one density): a volume
        share becomes a number share proportional to share / r³."""
        r = np.asarray(radii, dtype=np.float64)
        f = np.asarray(fractions, dtype=np.float64)
        order = np.argsort(r)
        r, f = r[order], f[order]
        n = f / r**3 if basis == "volume" else f
        return cls(tuple(float(x) for x in r), tuple(float(x) for x in n / n.sum()))

    @property
    def r_min(self) -> float:   # type: ignore[override]
        return min(r for r, n in zip(self.radii, self.number, strict=True) if n > 0.0)

    @property
    def r_max(self) -> float:   # type: ignore[override]
        return max(r for r, n in zip(self.radii, self.number, strict=True) if n > 0.0)

    def quantile(self, u: np.ndarray) -> np.ndarray:
        edges = np.cumsum(self.number)
        k = np.minimum(np.searchsorted(edges, np.asarray(u), side="right"), len(self.radii) - 1)
        return np.asarray(self.radii)[k]

    def cdf(self, r: Any) -> np.ndarray:
        r = np.asarray(r, dtype=np.float64)
        return np.sum(np.where(r[..., None] >= np.asarray(self.radii), self.number, 0.0),
                      axis=-1)

    def volume_shares(self) -> np.ndarray:
        """Volume (mass) share of each radius."""
        v = np.asarray(self.number) * np.asarray(self.radii) ** 3
        return v / v.sum()


@dataclass(frozen=True)
class SieveCurve(SizeLaw):
    """A sieve curve: ``passing[k]`` of the mass passes aperture ``diameters[k]``.

    Class k holds the mass between apertures d_k and d_{k+1}; within a class diameters
    are spread uniformly in log d. A class's number share is its mass share divided by
    its mean particle mass, which for log-uniform d on [d1, d2] is proportional to
    mean(d³) = (d2³ − d1³) / (3 ln(d2 / d1)).
    """

    diameters: tuple[float, ...]
    passing: tuple[float, ...]

    @property
    def r_min(self) -> float:   # type: ignore[override]
        return 0.5 * self._classes()[0][0]

    @property
    def r_max(self) -> float:   # type: ignore[override]
        return 0.5 * self._classes()[-1][1]

    def _classes(self) -> list[tuple[float, float, float]]:
        """(d1, d2, mass share) of every class with mass."""
        d, p = self.diameters, self.passing
        return [(d[k], d[k + 1], p[k + 1] - p[k]) for k in range(len(d) - 1)
                if p[k + 1] > p[k]]

    def _number_shares(self) -> np.ndarray:
        shares = []
        for d1, d2, mass in self._classes():
            mean_d3 = (d2**3 - d1**3) / (3.0 * math.log(d2 / d1))
            shares.append(mass / mean_d3)
        s = np.asarray(shares)
        return s / s.sum()

    def quantile(self, u: np.ndarray) -> np.ndarray:
        u = np.asarray(u, dtype=np.float64)
        classes = self._classes()
        edges = np.concatenate([[0.0], np.cumsum(self._number_shares())])
        k = np.clip(np.searchsorted(edges, u, side="right") - 1, 0, len(classes) - 1)
        lo, hi = edges[k], edges[k + 1]
        t = np.clip((u - lo) / np.where(hi > lo, hi - lo, 1.0), 0.0, 1.0)
        d1 = np.array([c[0] for c in classes])[k]
        d2 = np.array([c[1] for c in classes])[k]
        return 0.5 * d1 * (d2 / d1) ** t

    def cdf(self, r: Any) -> np.ndarray:
        d = 2.0 * np.asarray(r, dtype=np.float64)
        out = np.zeros_like(d)
        for (d1, d2, _), share in zip(self._classes(), self._number_shares(), strict=True):
            frac = np.clip(np.log(np.maximum(d, 1e-300) / d1) / math.log(d2 / d1), 0.0, 1.0)
            out += share * frac
        return out

    def mass_passing(self, radii: Any) -> np.ndarray:
        """Mass fraction of ``radii`` passing each aperture (for checking a pack)."""
        d = 2.0 * np.asarray(radii, dtype=np.float64)
        m = d**3
        return np.array([m[d <= a].sum() / m.sum() for a in self.diameters])


def size_law(p: ParticleKeys) -> SizeLaw:
    """The law of a scene's ``[particles]`` section."""
    kind = p.distribution
    if kind == "congruent":
        return Congruent(p.radius)
    if kind == "gaussian":
        return TruncatedNormal(p.mean, p.std, p.min, p.max)
    if kind == "lognormal":
        return TruncatedLogNormal(p.median, p.sigma, p.min, p.max)
    if kind == "uniform":
        return Uniform(p.min, p.max)
    if kind == "discrete":
        return Discrete.by_basis(p.radii, p.fractions, p.basis)
    if kind == "table":
        return SieveCurve(tuple(p.diameters), tuple(p.passing))
    raise ValueError(f"unknown particles.distribution {kind!r}")
