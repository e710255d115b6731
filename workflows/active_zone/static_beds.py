"""Static beds: do the active zone and the early stage end save work once contacts stick?

Under the paper's sliding friction a settled bed creeps down to the floor at every stage,
so neither an active zone nor an early stage end could be used without moving phi by
about 0.01 (README.md in this folder). With Mindlin's tangential spring
(``material.tangential = "mindlin"``, docs/model.md §2) a bed can stand still. This
script makes the same packs with each law at ``Scene.fast()`` and with

- ``zone D``: ``dynamics.active_depth = D`` largest diameters,
- ``end E``: ``dynamics.settled_energy = E`` (a stage ends once KE < E N m g d),
- both,

and compares phi (mean and standard deviation over the seeds) and the particle-steps
(the work) against the same law without them. A lever "saves work within the scatter"
when its mean phi is within the packs' standard deviation of the reference's.

Usage::

    python workflows/active_zone/static_beds.py [--examples 5.3 5.4] [--seeds 1 2 3]
        [--laws sliding mindlin] [--zones 4] [--out workflows/active_zone/results/static_beds.md]
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
import warnings
from pathlib import Path
from typing import Any

import pypack
from pypack.bench.machine import format_machine, revision
from pypack.bench.tables import write_report
from pypack.scene.paper import example_scene

HERE = Path(__file__).resolve().parent

#: The stage end tried, a fraction of N m g d.
END = 1e-3


def variants(zones: list[float]) -> dict[str, dict[str, Any]]:
    """name -> dynamics keys set on the fast scene (no zone unless named: Scene.fast()
    itself takes one under Mindlin friction)."""
    off = {"dynamics.active_depth": "off"}
    out: dict[str, dict[str, Any]] = {"reference": off,
                                      f"end {END:g}": off | {"dynamics.settled_energy": END}}
    for depth in zones:
        out[f"zone {depth:g}"] = {"dynamics.active_depth": depth}
        out[f"zone {depth:g} + end {END:g}"] = {"dynamics.active_depth": depth,
                                                "dynamics.settled_energy": END}
    return out


def one_pack(scene: pypack.Scene, seed: int) -> dict[str, float]:
    t0 = time.perf_counter()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", pypack.UnsettledPackWarning)
        pack = pypack.generate(scene, seed, yes=True)
    return {"phi": pack.phi, "work": float(pack.info["particle_steps"]),
            "wall": time.perf_counter() - t0, "n": float(pack.info["n_particles"])}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--examples", nargs="+", default=["5.3", "5.4"])
    parser.add_argument("--seeds", nargs="+", type=int, default=[1, 2, 3])
    parser.add_argument("--laws", nargs="+", default=["sliding", "mindlin"],
                        choices=("sliding", "mindlin"))
    parser.add_argument("--zones", nargs="+", type=float, default=[4.0],
                        help="active-zone depths to try, largest diameters (default 4)")
    parser.add_argument("--out", type=Path, default=HERE / "results" / "static_beds.md")
    args = parser.parse_args(argv)
    machine = format_machine()
    t_all = time.perf_counter()
    lines = ["# Static beds: active zone and early stage end under each tangential law\n",
             f"Machine: {machine}\n",
             f"pypack {pypack.__version__} ({revision(HERE)}); `Scene.fast()` of each "
             f"example, rotations on, seeds {args.seeds}, one thread. Command: `python "
             "workflows/active_zone/static_beds.py`\n",
             "| example | law | variant | phi mean | phi sd | Δphi vs reference | within "
             "sd | work (M particle-steps) | work / reference | wall s |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for example in args.examples:
        for law in args.laws:
            base = example_scene(example).replace(**{"material.tangential": law}).fast()
            ref: dict[str, float] = {}
            for name, changes in variants(args.zones).items():
                scene = base.replace(**changes)
                runs = [one_pack(scene, seed) for seed in args.seeds]
                phi = [r["phi"] for r in runs]
                mean, sd = statistics.fmean(phi), statistics.stdev(phi) if len(phi) > 1 \
                    else 0.0
                work = statistics.fmean(r["work"] for r in runs)
                wall = statistics.fmean(r["wall"] for r in runs)
                if name == "reference":
                    ref = {"phi": mean, "sd": sd, "work": work}
                dphi = mean - ref["phi"]
                within = "yes" if abs(dphi) <= max(sd, ref["sd"]) else "no"
                lines.append(f"| {example} | {law} | {name} | {mean:.4f} | {sd:.4f} | "
                             f"{dphi:+.4f} | {within if name != 'reference' else '—'} | "
                             f"{work / 1e6:.1f} | {work / ref['work']:.2f} | {wall:.1f} |")
                print(f"  {example} {law} {name}: phi {mean:.4f} ± {sd:.4f}, work "
                      f"{work / ref['work']:.2f}, {wall:.1f} s", file=sys.stderr, flush=True)
    lines.append(f"\nWhole run {time.perf_counter() - t_all:.0f} s. 'within sd': |Δphi| <= "
                 "the larger standard deviation of the two variants' packs.")
    write_report(args.out, lines)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
