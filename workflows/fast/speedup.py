"""Scene.fast() against the paper's settings on the same seed, side by side in one run.

For each example and seed, the exact pack (the scene as given) and the fast pack
(``scene.fast()``) are generated one after the other in this process, on one thread
each, ``--repeats`` times alternately; the table gives the median wall time of each, the
ratio, and phi and the coordination of both (phi does not depend on the repeat).

    python workflows/fast/speedup.py                      # 5.3 and 5.2, seed 1
    python workflows/fast/speedup.py --examples 5.3 --seeds 1 2 --repeats 3
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

import pypack
from pypack.analysis.contacts import contacts_per_particle
from pypack.bench.machine import format_machine
from pypack.bench.tables import command_line
from pypack.scene.paper import example_scene

RESULTS = Path(__file__).resolve().parent / "results"


def timed_pack(scene: pypack.Scene, seed: int, threads: int) -> tuple[float, pypack.Pack]:
    t0 = time.perf_counter()
    pack = pypack.generate(scene, seed=seed, threads=threads, yes=True)
    return time.perf_counter() - t0, pack


def compare(example: str, seed: int, repeats: int, threads: int) -> dict[str, float]:
    """Exact and fast packs of one example and seed, interleaved ``repeats`` times."""
    exact_scene = example_scene(example)
    fast_scene = exact_scene.fast()
    times: dict[str, list[float]] = {"exact": [], "fast": []}
    packs: dict[str, pypack.Pack] = {}
    for _ in range(repeats):
        for name, scene in (("exact", exact_scene), ("fast", fast_scene)):
            wall, packs[name] = timed_pack(scene, seed, threads)
            times[name].append(wall)
            print(f"  {example} seed {seed} {name}: {wall:.1f} s, phi {packs[name].phi:.4f}",
                  flush=True)
    row: dict[str, float] = {}
    for name, pack in packs.items():
        row[f"{name}_s"] = statistics.median(times[name])
        row[f"{name}_phi"] = pack.phi
        row[f"{name}_z"] = contacts_per_particle(pack.positions, pack.radii, pack.scene.domain)
        row[f"{name}_n"] = pack.info["n_particles"]
    row["speedup"] = row["exact_s"] / row["fast_s"]
    row["dphi"] = row["fast_phi"] - row["exact_phi"]
    return row


def table(rows: list[tuple[str, int, dict[str, float]]], fast: pypack.Scene) -> str:
    dyn = fast.dynamics
    lines = [format_machine(), "",
             f"Scene.fast() of example 5.3: dt = {dyn.dt:.3g} s, settle_time = "
             f"{dyn.settle_time:g} s, active_depth = {dyn.active_depth}, settled_energy = "
             f"{dyn.settled_energy:g}; one thread each.", "",
             "| example | seed | exact (s) | fast (s) | speed-up | phi exact | phi fast | "
             "Δphi | Z exact | Z fast |", "|---|---|---|---|---|---|---|---|---|---|"]
    for example, seed, r in rows:
        lines.append(f"| {example} | {seed} | {r['exact_s']:.1f} | {r['fast_s']:.1f} | "
                     f"**{r['speedup']:.1f}×** | {r['exact_phi']:.4f} | {r['fast_phi']:.4f} | "
                     f"{r['dphi']:+.4f} | {r['exact_z']:.2f} | {r['fast_z']:.2f} |")
    return "\n".join(lines) + "\n"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--examples", nargs="+", default=["5.3", "5.2"])
    ap.add_argument("--seeds", nargs="+", type=int, default=[1])
    ap.add_argument("--repeats", type=int, default=1)
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--out", type=Path, default=RESULTS, help="output folder (results/)")
    args = ap.parse_args()
    rows = [(ex, seed, compare(ex, seed, args.repeats, args.threads))
            for ex in args.examples for seed in args.seeds]
    text = table(rows, example_scene("5.3").fast())
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "speedup.md").write_text(text + f"\nCommand: {command_line(__file__)}\n")
    print(text)


if __name__ == "__main__":
    main()
