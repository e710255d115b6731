"""Where the LAMMPS engine's time goes: the pack of ``run.py ranks`` (5.3 on a 4 m x 4 m
floor) built in this process by ``pypack.generate(scene, engine="lammps")`` on the MPI
ranks ``mpiexec`` gave it, with the time of every stage split by its ``on_stage`` hook:

- LAMMPS's ``run`` of the stage (``StageState.core_wall_time``);
- the rest of the stage: the layer's data file, ``read_data``, gathering the bed to
  rank 0 and the end-of-stage overlap (``settle_wall_time`` - ``core_wall_time``);
- RSA, the stop rule and the log (``wall_time`` - ``settle_wall_time``).

Usage::

    mpiexec -n N python workflows/engines/stage_split.py [--layers 2] [--settle 0.5]
"""

from __future__ import annotations

import argparse
import time

import pypack
from pypack.scene.paper import example_scene


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--layers", type=int, default=2)
    parser.add_argument("--settle", type=float, default=0.5)
    args = parser.parse_args(argv)
    scene = example_scene("5.3").replace(**{
        "domain.length": 4.0, "domain.width": 4.0, "domain.height": 0.045 * args.layers,
        "dynamics.settle_time": args.settle})
    split = {"lammps_run": 0.0, "stage_rest": 0.0, "rsa_and_log": 0.0}

    def on_stage(stage: pypack.StageState) -> None:
        split["lammps_run"] += stage.core_wall_time
        split["stage_rest"] += stage.settle_wall_time - stage.core_wall_time
        split["rsa_and_log"] += stage.wall_time - stage.settle_wall_time

    t0 = time.perf_counter()
    pack = pypack.generate(scene, 1, engine="lammps", on_stage=on_stage)
    if pack is None:               # a follower rank
        return
    total = time.perf_counter() - t0
    parts = ", ".join(f"{k} {v:.1f} s ({v / total:.0%})" for k, v in split.items())
    print(f"{pack.info['ranks']} ranks, N = {pack.info['n_particles']}: {total:.1f} s; "
          f"{parts}")


if __name__ == "__main__":
    main()
