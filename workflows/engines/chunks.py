"""What the LAMMPS engine's chunked stages cost: the same pack (5.3's law and spheres on
a 2 m x 2 m floor, H_d = 0.09 m, 0.5 s of settling per layer) built with stages run in
chunks of about ``pypack.peer.stages.CHUNK_SECONDS`` (the engine's way, so that a stop
signal ends a stage soon) and in one ``run`` per stage, interleaved (the order turned
round from one repeat to the next, after one pack that warms the machine up and is not
counted), on the MPI ranks ``mpiexec`` gives it. Prints one line per pack: the way, the
ranks, the time inside ``generate`` and phi (the same pack both ways shows as the same
phi), then each way's mean.

Usage::

    mpiexec -n N python workflows/engines/chunks.py [--repeats 4]
"""

from __future__ import annotations

import argparse
import time

import pypack
import pypack.peer.stages as stages
from pypack.scene.paper import example_scene


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeats", type=int, default=4)
    args = parser.parse_args(argv)
    scene = example_scene("5.3").replace(**{
        "domain.length": 2.0, "domain.width": 2.0, "domain.height": 0.09,
        "dynamics.settle_time": 0.5})
    ways = [("chunks", (stages.CHUNK_SECONDS, stages.FIRST_CHUNK_STEPS)),
            ("one run", (1e9, 10**9))]
    times: dict[str, list[float]] = {way: [] for way, _ in ways}
    pypack.generate(scene, 1, engine="lammps")                     # the warm-up
    for repeat in range(args.repeats):
        for way, (seconds, first) in ways if repeat % 2 == 0 else ways[::-1]:
            # rank 0 decides the chunks; the other ranks follow its decisions
            stages.CHUNK_SECONDS, stages.FIRST_CHUNK_STEPS = seconds, first
            t0 = time.perf_counter()
            pack = pypack.generate(scene, 1, engine="lammps")
            if pack is not None:
                times[way].append(time.perf_counter() - t0)
                print(f"{way:8s} {pack.info['ranks']} ranks: {times[way][-1]:6.2f} s, "
                      f"phi {pack.phi!r}", flush=True)
    for way, seconds in times.items():
        if seconds:
            print(f"{way:8s} mean {sum(seconds) / len(seconds):6.2f} s over {len(seconds)}")


if __name__ == "__main__":
    main()
