"""Radius laws: congruent and truncated Gaussian (sampled in the compiled core)."""

from __future__ import annotations

import math

import numpy as np

from .scene import Particles

LAW_CODES = {"congruent": 0, "gaussian": 1}


def law_arguments(p: Particles) -> tuple[int, float, float, float, float, float]:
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
