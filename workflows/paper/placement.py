"""The two RSA placement rules side by side on a paper example, at Scene.fast() settings
and the same seeds: ``per-try`` (the paper's: a new radius on every try) against ``law``
(each layer's radii drawn first, placed largest first, the rest carried over).

    python workflows/paper/placement.py 5.4 3     # example, packs per rule (default 5.2 5)

Prints one JSON line per pack, then per rule: phi (mean ± sample std), the mean placed
radius over the law's mean, the Kolmogorov-Smirnov distance of the placed radii from
the law, N and the wall time per pack.
"""

from __future__ import annotations

import argparse
import json
import time
import warnings

import numpy as np
from scipy import stats

import pypack
from pypack.scene.paper import example_scene


def main(name: str, packs: int) -> None:
    warnings.simplefilter("ignore", pypack.UnsettledPackWarning)
    base = example_scene(name).fast()
    law = base.particles.law
    rows = []
    for placement in ("per-try", "law"):
        scene = base.replace(**{"layers.placement": placement})
        for seed in range(packs):
            start = time.perf_counter()
            pack = pypack.generate(scene, seed=seed, yes=True)
            wall = time.perf_counter() - start
            rows.append({"placement": placement, "seed": seed, "phi": pack.phi,
                         "n": pack.info["n_particles"], "mean_r": float(pack.radii.mean()),
                         "ks": float(stats.kstest(pack.radii, law.cdf).statistic),
                         "wall": wall, "left": pack.info["radii_not_placed"]})
            print(json.dumps(rows[-1]), flush=True)
    law_mean = float(law.sample(np.random.default_rng(0), 10**6).mean())
    for placement in ("per-try", "law"):
        sel = [r for r in rows if r["placement"] == placement]
        phi = np.array([r["phi"] for r in sel])
        ratio = np.mean([r["mean_r"] for r in sel]) / law_mean
        print(f"{name} {placement}: phi {phi.mean():.4f} ± {phi.std(ddof=1):.4f}, "
              f"mean r / law mean {ratio:.4f}, KS {np.mean([r['ks'] for r in sel]):.3f}, "
              f"N {np.mean([r['n'] for r in sel]):.0f}, "
              f"wall {np.mean([r['wall'] for r in sel]):.1f} s per pack")


def parse(argv: list[str] | None = None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("example", nargs="?", default="5.2", choices=("5.1", "5.2", "5.3", "5.4"),
                        help="paper example (default 5.2)")
    parser.add_argument("packs", nargs="?", type=int, default=5,
                        help="packs per rule, seeds 0, 1, ... (default 5)")
    return parser.parse_args(argv)


if __name__ == "__main__":
    args = parse()
    main(args.example, args.packs)
