"""The fast step under a history law: example 5.3 with Mindlin friction (rotations on) at
``Scene.fast()``, with its step t_c / (3.2 f), f the spring factor of
``pypack.scene.physics.spring_factor`` (1.73 here), and with ``--paper-step`` the same
fast scene at the paper's step, 1e-4 s; one pack per seed and step, one thread. The paper's settings
(exact) and the sliding law's fast step t_c / 3.2, which generate now refuses for this
scene, are in workflows/peer/results/mindlin.

Usage::

    python workflows/fast/history_step.py [--seeds 1 2 3] [--paper-step]
        [--out workflows/fast/results/history_step.md]
"""

from __future__ import annotations

import argparse
import statistics
import time
import warnings
from pathlib import Path

import pypack
from pypack.bench.machine import format_machine, revision
from pypack.bench.tables import write_report
from pypack.scene.paper import example_scene
from pypack.scene.physics import scene_collision_time

HERE = Path(__file__).resolve().parent


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seeds", nargs="+", type=int, default=[1, 2, 3])
    parser.add_argument("--out", type=Path, default=HERE / "results" / "history_step.md")
    parser.add_argument("--paper-step", action="store_true",
                        help="also the fast scene at the paper's step 1e-4 s (3x longer)")
    args = parser.parse_args(argv)
    base = example_scene("5.3").replace(**{"material.tangential": "mindlin"})
    fast = base.fast()
    tc = scene_collision_time(base)
    steps = {f"t_c/{tc / float(fast.dynamics.dt):.2f} (Scene.fast())": fast}
    if args.paper_step:
        steps[f"1e-4 s = t_c/{tc / 1e-4:.1f} (the paper's)"] = fast.replace(
            **{"dynamics.dt": 1e-4})
    lines = ["# The fast step under Mindlin friction: example 5.3, rotations on\n",
             f"Machine: {format_machine()}\n",
             f"pypack {pypack.__version__} ({revision(HERE)}); seeds {args.seeds}; one "
             "thread; command: `python workflows/fast/history_step.py`\n",
             "| step | φ per seed | φ mean | layers | wall s (mean) |", "|---|---|---|---|---|"]
    for name, scene in steps.items():
        phis, layers, walls = [], [], []
        for seed in args.seeds:
            t0 = time.perf_counter()
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", pypack.UnsettledPackWarning)
                pack = pypack.generate(scene, seed, yes=True)
            walls.append(time.perf_counter() - t0)
            phis.append(pack.phi)
            layers.append(pack.info["n_layers"])
        lines.append(f"| {name} | " + ", ".join(f"{p:.4f}" for p in phis)
                     + f" | {statistics.fmean(phis):.4f} | "
                     + ", ".join(str(k) for k in layers)
                     + f" | {statistics.fmean(walls):.1f} |")
        print(lines[-1], flush=True)
    write_report(args.out, lines)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
