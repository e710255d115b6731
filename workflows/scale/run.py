"""Cost and memory of a whole pack against its size, up to 10^6 spheres.

Paper example 5.3 (3D congruent spheres, r = 0.02 m, H_d = 0.5 m; about 9 700 spheres on
its 1 m x 1 m floor) at ``Scene.fast()`` settings, on square floors of side
L = sqrt(N_target / 9700) m. Each size is one whole pack, ``pypack.generate(scene, seed,
threads=..., yes=True)``, in its own child process, so that its peak memory is its own:
the child imports pypack, builds the scene, takes this build's measured speed
(``pypack.bench.speed.measured_speed``, measured once and stored, outside the timed
part), returns freed heap to the system, reads VmRSS and resets the peak
(``/proc/self/clear_refs``), runs the pack and reads VmHWM. It then
replays the two memory-heavy phases of a pack on the finished bed, each with its own
peak: one short settling stage of the particles the last stage had (cell-order copies,
the core's work arrays, neighbour list, per-pair coefficients) and the contact count
that ``generate`` ends with. The parent writes ``results/scale.md`` (with a model of the
peak from the code in bytes per particle, memory_model.py) and ``results/scale.csv``.

    python workflows/scale/run.py                         # N = 1e4 (the 1 m floor), 1e5, 1e6
    python workflows/scale/run.py --floors 0.3 0.5 --reference 0.3   # a quick test

See README.md in this folder.
"""

from __future__ import annotations

import argparse
import ctypes
import gc
import json
import math
import os
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

from memory_model import MB, grid_cells, memory_table, model_totals, phase_sentence

from pypack.bench.tables import command_line, write_csv

HERE = Path(__file__).resolve().parent
#: Spheres of example 5.3 on its 1 m x 1 m floor (at H_d = 0.5 m), to size the floors.
SPHERES_PER_M2 = 9700.0
#: A target whose floor lies within this fraction of the reference floor runs on the
#: reference floor itself (N = 1e4 gives L = 1.015 m: it is the 1 m floor).
SNAP = 0.05
#: Steps of the replayed settling stage (the memory of a stage does not grow with steps).
REPLAY_STEPS = 50
#: The marker of the child's one result line on stdout.
MARK = "SCALE-RESULT "


# ---------------------------------------------------------------------------------------
# Child: one pack, its time and its memory
# ---------------------------------------------------------------------------------------

def proc_status() -> dict[str, int]:
    """VmRSS and VmHWM of this process, bytes (/proc/self/status)."""
    out = {}
    with open("/proc/self/status", encoding="ascii") as fh:
        for line in fh:
            key, _, value = line.partition(":")
            if key in ("VmRSS", "VmHWM"):
                out[key] = int(value.split()[0]) * 1024
    return out


def fresh_baseline() -> tuple[int, bool]:
    """Collect garbage, give freed heap back (malloc_trim) and reset the peak RSS to the
    current RSS (writing 5 to /proc/self/clear_refs). Returns (VmRSS, whether the peak
    was reset; if not, VmHWM keeps the peak since the process started)."""
    gc.collect()
    try:
        ctypes.CDLL("libc.so.6").malloc_trim(0)
    except OSError:
        pass
    try:
        with open("/proc/self/clear_refs", "w", encoding="ascii") as fh:
            fh.write("5")
        reset = True
    except OSError:
        reset = False
    return proc_status()["VmRSS"], reset


def peak_of(call: Any) -> tuple[Any, dict[str, Any]]:
    """Run ``call()`` from a fresh baseline: (its result, its memory record in bytes and
    its wall time)."""
    before, reset = fresh_baseline()
    t0 = time.perf_counter()
    result = call()
    wall = time.perf_counter() - t0
    status = proc_status()
    return result, {"rss_before": before, "hwm_after": status["VmHWM"],
                    "rss_after": status["VmRSS"], "peak_reset": reset,
                    "peak": status["VmHWM"] - before, "wall_s": wall}


def scale_scene(floor: float) -> Any:
    """Example 5.3 on an L x L floor, at the fast settings (``Scene.fast()`` last, so it
    sees the scene it is applied to)."""
    import pypack.scene.paper
    base = pypack.scene.paper.example_scene("5.3")
    return base.replace(**{"domain.length": floor, "domain.width": floor}).fast()


def last_stage(pack: Any) -> tuple[Any, Any]:
    """(index, held) of the particles of the pack's last stage, taken on the finished bed:
    the active zone (``stage_split``) below the top before the last layer (the bed top
    the pack recorded after the layer before it), or, as ``generate`` passes the whole
    bed, ``slice(None)`` with none held."""
    import numpy as np

    from pypack.packing.active_zone import stage_split
    tops = pack.layers["height_max"]
    top = float(tops[-2]) if tops.size > 1 else 0.0
    split = stage_split(pack.positions, pack.radii, top, pack.scene)
    if split is None:
        return slice(None), np.zeros(pack.radii.size, dtype=bool)
    return split


def list_pairs(pack: Any, index: Any, held: Any) -> int:
    """Pairs the core's neighbour list holds for the particles ``index`` on the finished
    bed: |x_j - x_i| < max(r_i + r_j, cut-off) + skin, not both held."""
    import numpy as np

    import pypack
    scene = pack.scene
    r = pack.radii[index]
    skin = scene.dynamics.skin * float(r.max())
    pairs = pypack.neighbour_pairs(pack.positions[index], r, scene.forces.nearfield.cutoff, skin)
    return int(np.count_nonzero(~(held[pairs[:, 0]] & held[pairs[:, 1]])))


def replay_stage(pack: Any, index: Any, held: Any, threads: int) -> None:
    """A short settling stage of the last stage's particles, as ``generate`` runs it
    (views of the whole bed without an active zone, copies of the zone with one)."""
    import pypack
    from pypack.scene.physics import time_step
    scene = pack.scene
    spins = None if pack.spins is None else pack.spins[index]
    pypack.simulate(pack.positions[index], pack.velocities[index], pack.radii[index], scene,
                    REPLAY_STEPS * time_step(scene), spins=spins, threads=threads,
                    held=held if held.any() else None)


def replay_contacts(pack: Any) -> float:
    """The contact count ``generate`` ends with (contacts per particle, walls included)."""
    from pypack.analysis.contacts import contacts_per_particle
    return contacts_per_particle(pack.positions, pack.radii, pack.scene.domain)


def plane_particles(positions: Any, reach: float, n: int) -> float:
    """Particles per horizontal plane of grid cells (the core's cells are at least
    ``reach`` high): what a thread block's spill buffers span, about two planes."""
    height = float(positions[:, -1].max() - positions[:, -1].min())
    return n / (math.floor(height / reach) + 1.0)


def pack_arrays(pack: Any) -> dict[str, int]:
    """Bytes of the pack's own arrays."""
    arrays = {"positions": pack.positions, "velocities": pack.velocities,
              "spins": pack.spins, "radii": pack.radii, "layer": pack.layer}
    return {k: 0 if a is None else int(a.nbytes) for k, a in arrays.items()}


def child(floor: float, seed: int, threads: int) -> dict[str, Any]:
    """One pack on an L x L floor: time, memory and the counts the memory model needs."""
    import numpy as np

    import pypack
    from pypack.bench.speed import measured_speed
    from pypack.packing.estimate import estimate
    scene = scale_scene(floor)
    # This build's speed (measured once and stored), for the estimate's time: taken
    # here, outside the timed part and before the baseline; generate measures nothing.
    speed = measured_speed(scene.domain.dimension, threads)
    est = estimate(scene, threads, speed=speed)
    # A small pack of the same scene first, outside the measure: the modules generate
    # imports on first use (SciPy, xarray, ...: about 45 MB, whatever N), the OpenMP
    # threads and their allocator arenas belong to the process, not to the pack.
    _, first_use = peak_of(lambda: pypack.generate(
        scene.replace(**{"domain.length": 0.3, "domain.width": 0.3, "domain.height": 0.1}),
        seed, threads=threads, yes=True, speed=speed))
    pack, mem = peak_of(lambda: pypack.generate(scene, seed, threads=threads, yes=True,
                                                speed=speed))
    index, held = last_stage(pack)
    _, stage_mem = peak_of(lambda: replay_stage(pack, index, held, threads))
    contacts, contact_mem = peak_of(lambda: replay_contacts(pack))
    r_max = float(pack.radii.max())
    dyn = scene.dynamics
    reach = max(2.0 * r_max, scene.forces.nearfield.cutoff) + dyn.skin * r_max
    touching = pypack.neighbour_pairs(pack.positions, pack.radii, skin=1e-12 * r_max)
    return {
        "floor": floor, "seed": seed, "threads": threads, "n": int(pack.radii.size),
        "dim": scene.domain.dimension, "rotations": bool(dyn.rotations),
        "phi": float(pack.phi), "layers": int(pack.info["n_layers"]),
        "particle_steps": int(pack.info["particle_steps"]), "steps": int(pack.info["steps"]),
        "wall_s": mem["wall_s"], "generate_wall_s": float(pack.info["wall_time_s"]),
        "layer_wall_s": [float(t) for t in pack.layers["wall_time"]],
        "settled": bool(pack.info["settled"]), "contacts": contacts,
        "max_overlap": float(pack.info["max_overlap"]), "dt": float(pack.info["dt"]),
        "settings": {"settle_time": dyn.settle_time, "dt": dyn.dt, "active_depth": dyn.active_depth,
                     "settled_energy": dyn.settled_energy, "ke_stop": dyn.ke_stop},
        "memory": mem, "stage_memory": stage_mem, "contact_memory": contact_mem,
        "first_use_memory": first_use,
        "pack_bytes": pack_arrays(pack),
        "list_pairs_all": int(len(pypack.neighbour_pairs(pack.positions, pack.radii,
                                                         skin=dyn.skin * r_max))),
        "stage_n": int(held.size), "stage_held": int(np.count_nonzero(held)),
        "stage_pairs": list_pairs(pack, index, held),
        "stage_cells": grid_cells(pack.positions[index], reach, int(held.size)),
        "stage_plane": plane_particles(pack.positions[index], reach, int(held.size)),
        "alike": bool(pack.radii.min() == pack.radii.max()),
        "active_zone": not isinstance(index, slice),
        "contact_candidates": int(len(touching)),
        "estimate": {"n": est.n_particles, "memory_bytes": est.memory_bytes,
                     "time_s": est.time_s, "speed_measured": est.speed_measured,
                     "list_entries": est.list_entries},
    }


# ---------------------------------------------------------------------------------------
# Parent: run the sizes, write the tables
# ---------------------------------------------------------------------------------------

def floors_for(sizes: list[float], floors: list[float] | None, reference: float) -> list[float]:
    """Floor sides to run, ascending, the reference floor among them; a target whose floor
    is within SNAP of the reference runs on the reference floor."""
    if floors is None:
        floors = [math.sqrt(n / SPHERES_PER_M2) for n in sizes]
        floors = [reference if abs(f / reference - 1.0) <= SNAP else f for f in floors]
    chosen = {round(f, 9) for f in floors} | {round(reference, 9)}
    return sorted(chosen)


def run_child(floor: float, seed: int, threads: int) -> dict[str, Any]:
    """One size in a fresh process; its stderr passes through."""
    cmd = [sys.executable, str(Path(__file__).resolve()), "--child", "--floors", repr(floor),
           "--seed", str(seed), "--threads", str(threads)]
    proc = subprocess.run(cmd, stdout=subprocess.PIPE, text=True, check=True)
    lines = [ln for ln in proc.stdout.splitlines() if ln.startswith(MARK)]
    if not lines:
        raise RuntimeError(f"the child for L = {floor} m printed no result:\n{proc.stdout}")
    res = json.loads(lines[-1][len(MARK):])
    res["load_average"] = os.getloadavg()[0]
    return res


def table_rows(results: list[dict[str, Any]], reference: float) -> list[dict[str, Any]]:
    """One row per size, as written to scale.csv."""
    ref = next(r for r in results if math.isclose(r["floor"], reference))
    smallest = min(results, key=lambda r: r["n"])
    base_cost = smallest["wall_s"] / smallest["n"]
    rows = []
    for r in results:
        cost = r["wall_s"] / r["n"]
        model = model_totals(r)
        rows.append({
            "floor_m": r["floor"], "n": r["n"], "layers": r["layers"],
            "wall_s": r["wall_s"], "cost_ms_per_particle": 1e3 * cost,
            "cost_ratio": cost / base_cost,
            "particle_steps_per_particle": r["particle_steps"] / r["n"],
            "phi": r["phi"], "dphi_reference": r["phi"] - ref["phi"],
            "peak_mb": r["memory"]["peak"] / MB, "peak_b_per_particle": r["memory"]["peak"] / r["n"],
            "pack_b_per_particle": sum(r["pack_bytes"].values()) / r["n"],
            "stage_replay_b_per_particle": r["stage_memory"]["peak"] / r["n"],
            "contact_replay_b_per_particle": r["contact_memory"]["peak"] / r["n"],
            "model_peak_b_per_particle": model["peak"] / r["n"],
            "list_pairs_per_particle": r["list_pairs_all"] / r["n"],
            "stage_particles": r["stage_n"], "stage_held": r["stage_held"],
            "estimate_n": r["estimate"]["n"], "estimate_peak_mb": r["estimate"]["memory_bytes"] / MB,
            "estimate_time_s": r["estimate"]["time_s"],
            "estimate_list_per_particle": (r["estimate"].get("list_entries", math.nan)
                                           / r["estimate"]["n"]),
            "settled": r["settled"], "max_overlap": r["max_overlap"], "threads": r["threads"],
            "seed": r["seed"], "load_average": r["load_average"],
        })
    return rows


def main_table(rows: list[dict[str, Any]], reference: float) -> list[str]:
    head = ("| floor L (m) | N | layers | wall (s) | cost per particle (ms) | ratio to smallest "
            f"| particle-steps per particle | φ | φ − φ(L = {reference:g} m) | peak (MB) "
            "| peak (B/particle) | pack arrays (B/particle) | settled |")
    out = [head, "|" + "---|" * (head.count("|") - 1)]
    for r in rows:
        out.append(
            f"| {r['floor_m']:.4g} | {r['n']} | {r['layers']} | {r['wall_s']:.1f} "
            f"| {r['cost_ms_per_particle']:.3f} | {r['cost_ratio']:.2f} "
            f"| {r['particle_steps_per_particle']:.0f} | {r['phi']:.4f} "
            f"| {r['dphi_reference']:+.4f} | {r['peak_mb']:.1f} "
            f"| {r['peak_b_per_particle']:.0f} | {r['pack_b_per_particle']:.0f} "
            f"| {'yes' if r['settled'] else 'no'} |")
    return out


def write_markdown(results: list[dict[str, Any]], rows: list[dict[str, Any]], args: Any,
                   path: Path) -> None:
    from pypack.bench.machine import format_machine
    s = results[0]["settings"]
    lines = [
        "# Cost and memory of a whole pack against N (example 5.3, `Scene.fast()`)",
        "",
        f"Command: `{command_line(__file__)}`",
        "",
        f"Machine: {format_machine()}",
        "",
        f"Example 5.3 on square floors, `scene.fast()` as found at run time: settle_time = "
        f"{s['settle_time']:g} s, dt = {results[0]['dt']:.4g} s, active_depth = "
        f"{s['active_depth']}, settled_energy = {s['settled_energy']:g}, ke_stop = "
        f"{s['ke_stop']:g}; threads {args.threads}, seed {args.seed}; each size in its own "
        "process. Wall time: `generate` alone (import, scene and speed cache before it). "
        "Peak: VmHWM after `generate` minus VmRSS just before it (freed heap trimmed and the "
        "peak reset first), after a small pack of the same scene in the same process (its "
        "first use of modules, threads and allocator arenas: "
        + ", ".join(f"{r['first_use_memory']['peak'] / MB:.1f}" for r in results
                    if "first_use_memory" in r)
        + " MB). MB = 10^6 B. Load average (1 min) at each size's end: "
        + ", ".join(f"{r['load_average']:.2f}" for r in results) + ".",
        "",
        *main_table(rows, args.reference),
        "",
        "Estimate of `pypack.packing.estimate.estimate` (upper bounds, densest packing) "
        "against the run: "
        + "; ".join(f"L = {r['floor']:.4g} m: N {r['estimate']['n']} vs {r['n']}, peak "
                    f"{r['estimate']['memory_bytes'] / MB:.1f} MB vs "
                    f"{r['memory']['peak'] / MB:.1f} MB" for r in results) + ".",
        "",
        "## What holds the peak (bytes per pack particle)",
        "",
        "Model from the code (README.md of this folder gives each row's source); the stage "
        "rows scale with the last stage's particles, listed pairs and grid cells counted "
        "on the finished bed (neighbour_pairs with skin = dynamics.skin r_max; the list's "
        "items array is allocated for 8 entries per particle, of which only the used "
        "entries are touched). The two phases are replayed on the finished bed, each "
        "from a fresh baseline, to measure them one by one.",
        "",
        *memory_table(results),
        "",
        *(phase_sentence(r) for r in results),
        "",
    ]
    path.write_text("\n".join(lines), encoding="utf-8")


def parse(argv: list[str] | None) -> argparse.Namespace:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--sizes", type=float, nargs="+", default=[1e4, 1e5, 1e6],
                    help="target sphere counts; floor L = sqrt(N / 9700) m (default 1e4 1e5 1e6)")
    ap.add_argument("--floors", type=float, nargs="+", default=None,
                    help="floor sides L (m) instead of --sizes")
    ap.add_argument("--reference", type=float, default=1.0,
                    help="floor (m) whose phi the others are compared with; always run "
                         "(default 1.0, the paper's)")
    ap.add_argument("--threads", type=int, default=2, help="OpenMP threads (default 2)")
    ap.add_argument("--seed", type=int, default=1, help="seed of every pack (default 1)")
    ap.add_argument("--out", type=Path, default=HERE / "results", help="output folder")
    ap.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    return ap.parse_args(argv)


def main(argv: list[str] | None = None) -> int:
    args = parse(argv)
    if args.child:
        print(MARK + json.dumps(child(args.floors[0], args.seed, args.threads)), flush=True)
        return 0
    floors = floors_for(args.sizes, args.floors, args.reference)
    args.out.mkdir(parents=True, exist_ok=True)
    results: list[dict[str, Any]] = []
    for floor in floors:
        print(f"L = {floor:.4g} m ...", flush=True)
        res = run_child(floor, args.seed, args.threads)
        results.append(res)
        print(f"  N = {res['n']}, {res['wall_s']:.1f} s, phi = {res['phi']:.4f}, peak "
              f"{res['memory']['peak'] / MB:.1f} MB ({res['memory']['peak'] / res['n']:.0f} "
              "B/particle)", flush=True)
        if any(math.isclose(r["floor"], args.reference) for r in results):
            done = sorted(results, key=lambda r: r["floor"])
            rows = table_rows(done, args.reference)       # written after every size
            write_csv(args.out / "scale.csv", rows)
            write_markdown(done, rows, args, args.out / "scale.md")
    print((args.out / "scale.md").read_text(encoding="utf-8"))
    return 0


if __name__ == "__main__":
    sys.exit(main())
