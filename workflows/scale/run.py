"""Cost and memory of a whole pack against its size, up to 10^6 spheres.

Paper example 5.3 (3D congruent spheres, r = 0.02 m, H_d = 0.5 m; about 9 700 spheres on
its 1 m x 1 m floor) at ``Scene.fast()`` settings, on square floors of side
L = sqrt(N_target / 9700) m. Each size is one whole pack, ``pypack.generate(scene, seed,
threads=..., yes=True)``, in its own child process, so that its peak memory is its own:
the child imports pypack, builds the scene, fills the speed cache the cost guard may
ask for (outside the timed part), returns freed heap to the system, reads VmRSS and
resets the peak (``/proc/self/clear_refs``), runs the pack and reads VmHWM. It then
replays the two memory-heavy phases of a pack on the finished bed, each with its own
peak: one short settling stage of the particles the last stage had (cell-order copies,
the core's work arrays, neighbour list, per-pair coefficients) and the contact count
that ``generate`` ends with. The parent writes ``results/scale.md`` (with a model of the
peak from the code, in bytes per particle) and ``results/scale.csv``.

    python workflows/scale/run.py                         # N = 1e4 (the 1 m floor), 1e5, 1e6
    python workflows/scale/run.py --floors 0.3 0.5 --reference 0.3   # a quick test

See README.md in this folder.
"""

from __future__ import annotations

import argparse
import csv
import ctypes
import gc
import json
import math
import os
import shlex
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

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
MB = 1.0e6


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


def grid_cells(positions: Any, reach: float, n: int) -> int:
    """Cells of the core's linked-cell grid for these positions (fortran/pypack_cells.f90
    grid_build: edge >= reach, enlarged by 1.25 until at most 4 n + 64 cells)."""
    import numpy as np
    extent = positions.max(axis=0) - positions.min(axis=0)
    size = reach
    while True:
        cells = np.floor(extent / size) + 1.0
        if float(np.prod(cells)) <= 4.0 * n + 64.0:
            return int(np.prod(cells))
        size *= 1.25


def last_stage(pack: Any) -> tuple[Any, Any]:
    """(index, held) of the particles of the pack's last stage, taken on the finished bed:
    the active zone below the top before the last layer (``stage_split``), or, as
    ``generate`` passes the whole bed, ``slice(None)`` with none held."""
    import numpy as np

    from pypack.packing.active_zone import stage_split
    older = pack.layer < pack.layer.max()
    top = float(np.max(pack.positions[older, -1] + pack.radii[older])) if older.any() else 0.0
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


def pack_arrays(pack: Any) -> dict[str, int]:
    """Bytes of the pack's own arrays."""
    arrays = {"positions": pack.positions, "velocities": pack.velocities,
              "spins": pack.spins, "radii": pack.radii, "layer": pack.layer}
    return {k: 0 if a is None else int(a.nbytes) for k, a in arrays.items()}


def child(floor: float, seed: int, threads: int) -> dict[str, Any]:
    """One pack on an L x L floor: time, memory and the counts the memory model needs."""
    import numpy as np

    import pypack
    from pypack.packing.estimate import estimate
    scene = scale_scene(floor)
    # The cost guard of generate measures this build's speed (once, cached) when the
    # work is large: done here, outside the timed part and before the baseline.
    est = estimate(scene, threads, measure=None)
    pack, mem = peak_of(lambda: pypack.generate(scene, seed, threads=threads, yes=True))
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
        "pack_bytes": pack_arrays(pack),
        "list_pairs_all": int(len(pypack.neighbour_pairs(pack.positions, pack.radii,
                                                         skin=dyn.skin * r_max))),
        "stage_n": int(held.size), "stage_held": int(np.count_nonzero(held)),
        "stage_pairs": list_pairs(pack, index, held),
        "stage_cells": grid_cells(pack.positions[index], reach, int(held.size)),
        "active_zone": not isinstance(index, slice),
        "contact_candidates": int(len(touching)),
        "estimate": {"n": est.n_particles, "memory_bytes": est.memory_bytes,
                     "time_s": est.time_s, "speed_measured": est.speed_measured},
    }


# ---------------------------------------------------------------------------------------
# Memory model: what the code keeps alive, bytes (docs: README.md of this folder)
# ---------------------------------------------------------------------------------------

def stage_model(res: dict[str, Any]) -> list[tuple[str, str, float]]:
    """(component, bytes per stage particle, total bytes) alive during the core call of
    the last stage, beyond the pack's state, from core.simulate and
    fortran/pypack_integrate.inc + pypack_cells.f90."""
    n, nd, t = res["stage_n"], res["dim"], res["threads"]
    ns = (1 if nd == 2 else 3) if res["rotations"] else 0
    p, cells = res["stage_pairs"], res["stage_cells"]
    rows = []
    if res["active_zone"]:
        rows.append(("generate: stage copies x, v, w, r [index], index, held",
                     f"{(2 * nd + ns + 1) * 8 + 9}", n * ((2 * nd + ns + 1) * 8 + 9)))
    extra = 8 if res["active_zone"] else 0              # moving/fixed index arrays
    rows += [
        ("simulate: x, v, w, r in cell order, order, held mask (+ moving/fixed indices)",
         f"{(2 * nd + ns + 1) * 8 + 9 + extra}", n * ((2 * nd + ns + 1) * 8 + 9 + extra)),
        ("core: mass, inv_m, inv_r, inv_j", f"{24 + (8 if ns else 0)}",
         n * (24 + (8 if ns else 0))),
        ("core: xref, f, tq", f"{(2 * nd + ns) * 8}", n * (2 * nd + ns) * 8),
        ("core: per-thread f, tq (nd + ns, n, threads), threads > 1",
         f"{(nd + ns) * 8 * t if t > 1 else 0}", n * (nd + ns) * 8 * t if t > 1 else 0),
        ("core: cell grid start (cells + 1), items, cell_of", "4 cells/n + 8",
         4 * (cells + 1) + 8 * n),
        ("core: neighbour list start, items (touched entries)", "4 + 4 pairs/n",
         4 * (n + 1) + 4 * p),
        ("core: pair_k, pair_d per listed pair", "16 pairs/n", 16 * p),
        ("core: transients (grid fill, settled-test touch mask)", "max(4 cells/n, 4)",
         4 * max(cells, n)),
    ]
    return rows


def contact_model(res: dict[str, Any]) -> list[tuple[str, str, float]]:
    """(component, bytes per particle, total bytes) of the contact count at the end of
    generate (analysis.contacts.touching_pairs -> core.neighbour_pairs), at its two
    peaks; m = candidate pairs (gap below 1e-12 r_max)."""
    n, m = res["n"], res["contact_candidates"]
    return [
        ("neighbour_pairs: position copies (2), radii copy", "56", 56 * n),
        ("neighbour_pairs: pairs buffer (2, 8 n) int32, zero-filled by f2py", "64", 64 * n),
        ("neighbour_pairs: int64 pairs, lexsort order, sorted copy", "40 m/n", 40 * m),
        ("touching_pairs: pairs, x[j], x[i], x[j] - x[i] (the later peak)", "88 m/n + 8",
         88 * m + 8 * n),
    ]


def model_totals(res: dict[str, Any]) -> dict[str, float]:
    """Predicted peak beyond the state at start, bytes: the pack's state plus the larger
    of the two phases (the contact count's later peak counted, not its first)."""
    state = sum(res["pack_bytes"].values())
    stage = sum(b for _, _, b in stage_model(res))
    c = contact_model(res)
    contact = max(c[0][2] + c[1][2] + c[2][2], c[3][2])
    return {"state": state, "stage": stage, "contact": contact,
            "peak": state + max(stage, contact)}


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
            "settled": r["settled"], "max_overlap": r["max_overlap"], "threads": r["threads"],
            "seed": r["seed"], "load_average": r["load_average"],
        })
    return rows


def write_csv(rows: list[dict[str, Any]], path: Path) -> None:
    with open(path, "w", newline="", encoding="utf-8") as fh:
        writer = csv.DictWriter(fh, fieldnames=list(rows[0]))
        writer.writeheader()
        for row in rows:
            writer.writerow({k: f"{v:.6g}" if isinstance(v, float) else v for k, v in row.items()})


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


def memory_table(results: list[dict[str, Any]]) -> list[str]:
    """The model's components in bytes per pack particle, one column per size, against
    the measured peaks."""
    cols = " | ".join(f"L = {r['floor']:.4g} m, N = {r['n']}" for r in results)
    out = [f"| component | B per stage particle | {cols} |",
           "|---|---|" + "---|" * len(results)]

    def line(name: str, formula: str, values: list[float]) -> None:
        out.append(f"| {name} | {formula} | " + " | ".join(f"{v:.0f}" for v in values) + " |")

    first = results[0]
    line("pack state: positions, velocities, spins, radii, layer (measured nbytes)", "—",
         [sum(r["pack_bytes"].values()) / r["n"] for r in results])
    stages = ", ".join(str(r["stage_n"]) for r in results)
    out.append(f"| *during the last stage's core call (stage: {stages} particles)* | | "
               + " | ".join("" for _ in results) + " |")
    for k, (name, formula, _) in enumerate(stage_model(first)):
        line(name, formula, [stage_model(r)[k][2] / r["n"] for r in results])
    line("**stage phase, model**", "", [model_totals(r)["stage"] / r["n"] for r in results])
    line("**stage phase, measured** (replayed stage: VmHWM − VmRSS)", "",
         [r["stage_memory"]["peak"] / r["n"] for r in results])
    out.append("| *the contact count at the end of generate* | B per particle | "
               + " | ".join("" for _ in results) + " |")
    for k, (name, formula, _) in enumerate(contact_model(first)):
        line(name, formula, [contact_model(r)[k][2] / r["n"] for r in results])
    line("**contact phase, model** (larger of its two peaks)", "",
         [model_totals(r)["contact"] / r["n"] for r in results])
    line("**contact phase, measured** (replayed: VmHWM − VmRSS)", "",
         [r["contact_memory"]["peak"] / r["n"] for r in results])
    line("**model: state + larger phase**", "", [model_totals(r)["peak"] / r["n"] for r in results])
    line("**measured peak of the pack** (VmHWM − VmRSS before generate)", "",
         [r["memory"]["peak"] / r["n"] for r in results])
    out.append("| counts: listed pairs per stage particle; cells per stage particle; "
               "contact candidates per particle | | "
               + " | ".join(f"{r['stage_pairs'] / r['stage_n']:.2f}; "
                            f"{r['stage_cells'] / r['stage_n']:.2f}; "
                            f"{r['contact_candidates'] / r['n']:.2f}" for r in results) + " |")
    return out


def phase_sentence(r: dict[str, Any]) -> str:
    """Which phase holds the peak of one size, by the replays and by the model."""
    n, model = r["n"], model_totals(r)
    stage, contact = r["stage_memory"]["peak"] / n, r["contact_memory"]["peak"] / n
    holder = "the settling stage" if stage >= contact else "the final contact count"
    rest = r["memory"]["peak"] - sum(r["pack_bytes"].values()) - max(stage, contact) * n
    return (f"- L = {r['floor']:.4g} m: {holder} holds the peak (replayed: stage {stage:.0f}, "
            f"contact count {contact:.0f} B/particle; model {model['stage'] / n:.0f} and "
            f"{model['contact'] / n:.0f}); the pack's peak exceeds state + larger phase by "
            f"{rest / MB:.2f} MB ({rest / n:.0f} B/particle: costs that do not grow with N, "
            "such as first-use allocations and allocator slack, weigh heavily per particle "
            "at small N; the replays carry some too).")


def write_markdown(results: list[dict[str, Any]], rows: list[dict[str, Any]], args: Any,
                   path: Path) -> None:
    from pypack.bench.benchmark.benchmark import format_machine
    s = results[0]["settings"]
    lines = [
        "# Cost and memory of a whole pack against N (example 5.3, `Scene.fast()`)",
        "",
        f"Command: `{command_line()}`",
        "",
        f"Machine: {format_machine()}",
        "",
        f"Example 5.3 on square floors, `scene.fast()` as found at run time: settle_time = "
        f"{s['settle_time']:g} s, dt = {results[0]['dt']:.4g} s, active_depth = "
        f"{s['active_depth']}, settled_energy = {s['settled_energy']:g}, ke_stop = "
        f"{s['ke_stop']:g}; threads {args.threads}, seed {args.seed}; each size in its own "
        "process. Wall time: `generate` alone (import, scene and speed cache before it). "
        "Peak: VmHWM after `generate` minus VmRSS just before it (freed heap trimmed and the "
        "peak reset first). MB = 10^6 B. Load average (1 min) at each size's end: "
        + ", ".join(f"{r['load_average']:.2f}" for r in results) + ".",
        "",
        *main_table(rows, args.reference),
        "",
        "Estimate of `pypack.estimate` (upper bounds, densest packing) against the run: "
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


def command_line() -> str:
    argv = sys.argv[1:]
    return "python workflows/scale/run.py" + (" " + shlex.join(argv) if argv else "")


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
            write_csv(rows, args.out / "scale.csv")
            write_markdown(done, rows, args, args.out / "scale.md")
    print((args.out / "scale.md").read_text(encoding="utf-8"))
    return 0


if __name__ == "__main__":
    sys.exit(main())
