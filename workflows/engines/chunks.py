"""What the LAMMPS engine's chunked stages cost: the same pack (5.3's law and spheres on
a 2 m x 2 m floor, H_d = 0.09 m, 0.5 s of settling per layer) built with stages run in
chunks of about ``pypack.peer.stages.CHUNK_SECONDS`` (the engine's way, so that a stop
signal ends a stage soon) and in one ``run`` per stage, interleaved, on the MPI ranks
``mpiexec`` gives it. Prints one line per pack: the way, the ranks, the time inside
``generate`` and phi (the same pack both ways shows as the same phi).

Usage::

    mpiexec -n N python workflows/engines/chunks.py [--repeats 2]
"""

from __future__ import annotations

import argparse
import time

import pypack
import pypack.peer.stages as stages
from pypack.scene.paper import example_scene


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeats", type=int, default=2)
    args = parser.parse_args(argv)
    scene = example_scene("5.3").replace(**{
        "domain.length": 2.0, "domain.width": 2.0, "domain.height": 0.09,
        "dynamics.settle_time": 0.5})
    chunked = (stages.CHUNK_SECONDS, stages.FIRST_CHUNK_STEPS)
    for _ in range(args.repeats):
        for way, (seconds, first) in (("chunks", chunked), ("one run", (1e9, 10**9))):
            # rank 0 decides the chunks; the other ranks follow its decisions
            stages.CHUNK_SECONDS, stages.FIRST_CHUNK_STEPS = seconds, first
            t0 = time.perf_counter()
            pack = pypack.generate(scene, 1, engine="lammps")
            if pack is not None:
                print(f"{way:8s} {pack.info['ranks']} ranks: {time.perf_counter() - t0:6.2f} s, "
                      f"phi {pack.phi!r}", flush=True)


if __name__ == "__main__":
    main()
