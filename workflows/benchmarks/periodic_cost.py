"""Cost of a periodic cell against the walled box, per step, side by side: 300 steps of
pypack.simulate on the same settled 2000-sphere bed of example 5.3 (0.5 m floor), walled
and with periodic x and y, 5 interleaved repeats, median wall time of the compiled call.

    python workflows/benchmarks/periodic_cost.py
"""

import statistics

from pypack.bench.benchmark.beds import build_bed

import pypack


def main() -> None:
    bed = build_bed(3, lateral=0.5, threads=1)
    scenes = {"walled": bed.scene, "periodic": bed.scene.replace(**{"domain.periodic": True})}
    times: dict[str, list[float]] = {name: [] for name in scenes}
    for _ in range(5):
        for name, scene in scenes.items():
            state = pypack.simulate(bed.positions, bed.velocities, bed.radii, scene,
                                    300 * float(scene.dynamics.dt), spins=bed.spins)
            times[name].append(state.info["wall_time_s"])
    median = {name: statistics.median(t) for name, t in times.items()}
    print(f"{bed.n} spheres, 300 steps: walled {median['walled']:.3f} s, periodic "
          f"{median['periodic']:.3f} s, periodic / walled {median['periodic'] / median['walled']:.2f}")


if __name__ == "__main__":
    main()
