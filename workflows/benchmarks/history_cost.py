"""What the contact laws with history cost per particle-step, side by side in one run.

On the settled beds of ``pypack bench`` (example 5.3 in 3D, 5.1 in 2D), the same steps
from the same state are timed, alternately, ``--repeats`` times, with

- ``sliding``: the paper's continuous sliding (the default law);
- ``mindlin``: ``material.tangential = "mindlin"``;
- ``mindlin + sds``: and ``material.rolling = "sds"`` (k_roll, gamma_roll, mu_roll of
  ``--rolling``).

One thread; M particle-steps per second of wall time, medians, and the ratios the
laws' costs are judged by (mindlin / sliding, mindlin + sds / mindlin). Also the memory
each law holds per contact, from the core's arrays (docs/architecture.md).

Usage::

    python workflows/benchmarks/history_cost.py [--steps 2000] [--repeats 5]
        [--rolling 1000 0 0.1] [--out workflows/benchmarks/results/history_cost.md]
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

import pypack
from pypack.bench.beds import Bed, build_bed
from pypack.bench.machine import format_machine, revision
from pypack.bench.tables import write_report

HERE = Path(__file__).resolve().parent


def law_scenes(bed: Bed, rolling: tuple[float, float, float]) -> dict[str, pypack.Scene]:
    """The bed's scene with each law."""
    sds = {"material.rolling": "sds", "material.rolling_stiffness": rolling[0],
           "material.rolling_damping": rolling[1], "material.rolling_friction": rolling[2]}
    mindlin = bed.scene.replace(**{"material.tangential": "mindlin"})
    return {"sliding": bed.scene, "mindlin": mindlin, "mindlin + sds": mindlin.replace(**sds)}


def speed(bed: Bed, scene: pypack.Scene, steps: int) -> tuple[float, int]:
    """M particle-steps/s of one run, and the contacts holding a history at its end."""
    state = pypack.simulate(bed.positions, bed.velocities, bed.radii, scene,
                            steps * float(scene.dynamics.dt), spins=bed.spins, threads=1)
    info = state.info
    held = 0 if state.history is None else len(state.history)
    return info["particle_steps"] / info["wall_time_s"] / 1e6, held


def memory_per_contact(dim: int, rolling: bool) -> dict[str, int]:
    """Bytes the core holds for the histories: per listed pair (the list's slot and the
    previous list's copy with its partner index), and per particle (one slot per wall
    kind)."""
    per_vector = 8 * dim
    vectors = 2 if rolling else 1
    pair = vectors * per_vector * 2 + 4                   # slots, previous copy, its partner
    wall = vectors * per_vector * (2 * dim - 1)           # floor, two per lateral axis
    return {"per listed pair": pair, "per particle (walls)": wall}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--steps", type=int, default=2000)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--rolling", type=float, nargs=3, default=(1000.0, 0.0, 0.1),
                        metavar=("K", "GAMMA", "MU"))
    parser.add_argument("--out", type=Path, default=HERE / "results" / "history_cost.md")
    args = parser.parse_args(argv)
    machine = format_machine()
    lines = ["# The cost of contact history, per particle-step\n", f"Machine: {machine}\n",
             f"pypack {pypack.__version__} ({revision(HERE)}); one thread; {args.steps} "
             f"steps per run, median of {args.repeats} alternating runs; sds rolling "
             f"k_roll, gamma_roll, mu_roll = {tuple(args.rolling)}. Command: `python "
             "workflows/benchmarks/history_cost.py`\n",
             "| bed | law | M particle-steps/s | runs | / sliding | / mindlin | contacts "
             "with history |", "|---|---|---|---|---|---|---|"]
    t0 = time.perf_counter()
    for dim in (3, 2):
        bed = build_bed(dim)
        scenes = law_scenes(bed, tuple(args.rolling))
        runs: dict[str, list[float]] = {k: [] for k in scenes}
        held: dict[str, int] = {}
        for _ in range(args.repeats):
            for name, scene in scenes.items():
                mps, held[name] = speed(bed, scene, args.steps)
                runs[name].append(mps)
        med = {k: statistics.median(v) for k, v in runs.items()}
        for name in scenes:
            lines.append(
                f"| {bed.label} | {name} | {med[name]:.2f} | "
                + ", ".join(f"{v:.2f}" for v in runs[name])
                + f" | {med['sliding'] / med[name]:.3f} | "
                + (f"{med['mindlin'] / med[name]:.3f}" if name != "sliding" else "—")
                + f" | {held[name]} |")
        print(f"  {bed.label} done", file=sys.stderr, flush=True)
    lines.append("\n'/ sliding' is the cost of the law relative to the paper's sliding "
                 "friction (time per particle-step, > 1 is slower).\n")
    lines.append("Memory of the histories (bytes, from the core's arrays):\n")
    for dim in (3, 2):
        for rolling in (False, True):
            mem = memory_per_contact(dim, rolling)
            lines.append(f"- {dim}D, {'mindlin + sds' if rolling else 'mindlin'}: "
                         + ", ".join(f"{v} B {k}" for k, v in mem.items()))
    lines.append(f"\nWhole run {time.perf_counter() - t0:.0f} s.")
    write_report(args.out, lines)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
