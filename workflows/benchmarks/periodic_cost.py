"""Cost of a periodic cell against the walled box, per step, side by side: ``--steps``
steps of pypack.simulate on the same settled 2000-sphere bed of example 5.3 (0.5 m
floor), walled and with periodic x and y, ``--repeats`` interleaved repeats, median wall
time of the compiled call.

    python workflows/benchmarks/periodic_cost.py [--steps 300] [--repeats 5]
"""

from __future__ import annotations

import argparse
import statistics

import pypack
from pypack.bench.beds import build_bed


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--steps", type=int, default=300, help="steps per run (default 300)")
    parser.add_argument("--repeats", type=int, default=5, help="runs per case (default 5)")
    args = parser.parse_args(argv)
    bed = build_bed(3, lateral=0.5, threads=1)
    scenes = {"walled": bed.scene, "periodic": bed.scene.replace(**{"domain.periodic": True})}
    times: dict[str, list[float]] = {name: [] for name in scenes}
    for _ in range(args.repeats):
        for name, scene in scenes.items():
            state = pypack.simulate(bed.positions, bed.velocities, bed.radii, scene,
                                    args.steps * float(scene.dynamics.dt), spins=bed.spins)
            times[name].append(state.info["wall_time_s"])
    median = {name: statistics.median(t) for name, t in times.items()}
    print(f"{bed.n} spheres, {args.steps} steps: walled {median['walled']:.3f} s, periodic "
          f"{median['periodic']:.3f} s, periodic / walled "
          f"{median['periodic'] / median['walled']:.2f}")


if __name__ == "__main__":
    main()
