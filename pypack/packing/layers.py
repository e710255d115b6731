"""How each layer's particles are chosen and placed by RSA (docs/model.md §1).

``layers.placement = "law"`` (the default): a layer's radii are drawn from the size law
first, until their volume reaches the layer's target, then placed largest first; a
radius that finds no place in ``layers.max_tries`` tries is carried into the next layer.
So the radii of the pack follow the law, also near RSA saturation, where large radii
fail more often than small ones.

``layers.placement = "per-try"``: every RSA try draws a new radius in the compiled core,
the paper's literal reading; near saturation the placed radii lean small.

For one radius (``congruent``) both give the same pack: the same number of particles,
placed with the same random numbers.
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import RSASaturationError
from ..native.rsa import layer_target, rsa_layer, rsa_place, saturation_message
from ..scene.container import Scene

#: A layer has saturated, and the requested layers.density is beyond RSA's reach, when
#: its smallest radius finds no place, or when its unplaced radii hold more than this
#: share of its target volume (carrying that much over would grow from layer to layer).
MAX_CARRIED = 0.25

#: Spawn-key suffix of the stream that draws radii (the core's RSA stream is the seed's).
RADII_STREAM = 0x52414449


def _volumes(r: np.ndarray, dim: int) -> np.ndarray:
    """Disc areas (2D) or sphere volumes (3D), written as the compiled core sums them."""
    return math.pi * (r * r) if dim == 2 else (4.0 / 3.0) * math.pi * (r * r * r)


class LayerPlacer:
    """Places the layers of one pack; holds the radii carried over between layers.

    Parameters
    ----------
    scene : Scene
    seed : numpy.random.SeedSequence
        The pack's seed; radii are drawn from a stream spawned from it.
    """

    def __init__(self, scene: Scene, seed: np.random.SeedSequence) -> None:
        self.scene = scene
        self.law = scene.particles.law
        key = tuple(seed.spawn_key) + (RADII_STREAM,)
        self.rng = np.random.default_rng(np.random.SeedSequence(seed.entropy, spawn_key=key))
        self.carried = np.zeros(0)

    def draw(self, volume: float) -> np.ndarray:
        """Radii drawn from the law until their volume reaches ``volume`` (the last one
        passes it), m."""
        dim = self.scene.domain.dimension
        mean = self.law.mean_volume(dim)
        chunks: list[np.ndarray] = []
        total = 0.0
        while total < volume:
            batch = self.law.sample(self.rng, max(16, int(1.1 * (volume - total) / mean) + 1))
            cum = total + np.cumsum(_volumes(batch, dim))
            k = int(np.searchsorted(cum, volume, side="left"))
            if k < batch.size:
                chunks.append(batch[: k + 1])
                break
            chunks.append(batch)
            total = float(cum[-1])
        return np.concatenate(chunks) if chunks else np.zeros(0)

    def place(self, positions: np.ndarray, radii: np.ndarray, z_lo: float, z_hi: float,
              state: np.ndarray) -> tuple[np.ndarray, np.ndarray, int]:
        """One layer in the slab [z_lo, z_hi]: (positions (M, dim) m, radii (M,) m, tries)."""
        scene = self.scene
        if scene.layers.placement == "per-try":
            return rsa_layer(positions, radii, scene, z_lo, z_hi, state)
        dim = scene.domain.dimension
        wanted = layer_target(scene, z_lo, z_hi)
        carried = float(_volumes(self.carried, dim).sum())
        todo = np.concatenate([self.carried, self.draw(wanted - carried)])
        todo = todo[np.argsort(-todo, kind="stable")]          # largest first
        x_new, placed, tries = rsa_place(positions, radii, scene, z_lo, z_hi, todo, state)
        left = float(_volumes(todo[~placed], dim).sum())
        # The smallest radius comes last: if even it found no place the slab is full.
        if not placed[-1] or left > MAX_CARRIED * wanted:
            raise RSASaturationError(saturation_message(scene, z_lo, z_hi, int(placed.sum())))
        self.carried = todo[~placed]
        return x_new, todo[placed].copy(), tries
