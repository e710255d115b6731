"""Whole-pack speed-up of 2 threads against 1, and where one whole pack spends its time.

(a) Speed-up. Example 5.3 at ``Scene.fast()`` on its 1 m floor (``--floor``), one whole
pack ``pypack.generate(scene, seed, threads=t)`` with t = 1 and t = 2, interleaved
(1, 2, then 2, 1, ...), ``--repeats`` times, the same seed, in this process. Per pack:
wall time of ``generate``, process CPU time, and the time inside its settling stages,
from the :class:`~pypack.packing.records.StageState` that ``generate`` hands its
``on_stage`` hook after every stage (the hook only keeps three numbers, so the pack is
the same): the stage time (``settle_wall_time``: ``simulate`` with its Python copies and
cell order, and with an active zone choosing and copying the zone) and the core time
(``core_wall_time``, the compiled call alone). The ratios are of the medians.

(b) Profile. One whole pack at threads = 1 in a child process under
``py-spy record --native`` (raw collapsed stacks), from interpreter start to exit; each
sample is put in one category by the innermost frame that names one (the compiled
core's routines, the RSA, the Python steps between stages, import).

    python workflows/scale/threads.py                          # 1 m floor, 3 repeats
    python workflows/scale/threads.py --floor 0.4 --repeats 1  # a quick test

See README.md in this folder.
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import shlex
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from collections import Counter
from pathlib import Path
from typing import Any

from pypack.bench.tables import command_line, write_csv

HERE = Path(__file__).resolve().parent
MARK = "THREADS-RESULT "

#: Native frames (a piece of the symbol) -> category. gfortran names module routines
#: __<module>_MOD_<routine> and internal procedures <name>.<k>. The stage's routines
#: count only under the core's settle (the contact count at the end also builds a grid).
#: A routine the compiler inlined (-O3 with LTO: pair_row into block_forces, advance and
#: all_touching into settle's parallel region) has no frame: its samples go to its caller.
STAGE_RULES = (
    ("pair_row", "pair loop (block_forces: pair_row, gravity, drag)"),
    ("block_forces", "pair loop (block_forces: pair_row, gravity, drag)"),
    ("wall_contact", "walls (wall_contacts)"),
    ("_MOD_advance", "update (advance)"),
    ("grid_build", "list rebuilds (grid, rows, coefficients)"),
    ("neighbour_rows", "list rebuilds (grid, rows, coefficients)"),
    ("neighbour_list_build", "list rebuilds (grid, rows, coefficients)"),
    ("row_coefficients", "list rebuilds (grid, rows, coefficients)"),
    ("rebuild.", "list rebuilds (grid, rows, coefficients)"),
    ("settle_block", "list rebuilds (grid, rows, coefficients)"),
    ("split_by_work", "list rebuilds (grid, rows, coefficients)"),
    ("kinetic_energy", "kinetic energy and settled tests"),
    ("all_touching", "kinetic energy and settled tests"),
    ("add_spills", "spill sums of the thread blocks"),
    ("GOMP_", "OpenMP runtime (barriers, waits)"),
    ("gomp_", "OpenMP runtime (barriers, waits)"),
    ("_MOD_settle", "settle itself (inlined: advance, settled test, loop)"),
    ("f2py_rout__core_settle", "settle itself (inlined: advance, settled test, loop)"),
)
NATIVE_RULES = (
    ("pypack_rsa", "RSA placement"),
    ("_core_rsa", "RSA placement"),
    ("PyArray_Concatenate", "between stages: numpy vstack / concatenate"),
)
#: Python frames (function, file ending) -> category.
PY_RULES = (
    ("progress", "pypack/native/settle.py", "progress callback (Ctrl-C check)"),
    ("place", "pypack/packing/layers.py", "RSA placement"),
    ("rsa_layer", "pypack/native/rsa.py", "RSA placement"),
    ("rsa_place", "pypack/native/rsa.py", "RSA placement"),
    ("cell_order", "pypack/native/convert.py", "between stages: cell order"),
    ("stage_split", "pypack/packing/active_zone.py", "between stages: stage_split"),
    ("vstack", "", "between stages: numpy vstack / concatenate"),
    ("concatenate", "", "between stages: numpy vstack / concatenate"),
    ("simulate", "pypack/native/settle.py", "between stages: simulate's copies and checks"),
    ("surface_height", "", "between stages: bed height"),
    ("max_height", "", "between stages: bed height"),
    ("settling_state", "pypack/packing/generate.py", "end: phi and contact count"),
    ("contacts_per_particle", "", "end: phi and contact count"),
    ("packing_density", "", "end: phi and contact count"),
    ("estimate", "pypack/packing/estimate.py", "before: checks and cost estimate"),
    ("check_cost", "", "before: checks and cost estimate"),
    ("check_load", "", "before: checks and cost estimate"),
    ("check_step", "", "before: checks and cost estimate"),
)
OTHER = "between stages: other Python in generate"
#: The categories the report sums as "Python between stages".
BETWEEN = "between stages"


# ---------------------------------------------------------------------------------------
# (a) Speed-up
# ---------------------------------------------------------------------------------------

def fast_scene(floor: float) -> Any:
    """Example 5.3 on an L x L floor at ``Scene.fast()`` (applied last)."""
    import pypack.scene.paper
    base = pypack.scene.paper.example_scene("5.3")
    return base.replace(**{"domain.length": floor, "domain.width": floor}).fast()


def one_pack(scene: Any, seed: int, threads: int) -> dict[str, Any]:
    """One whole pack: wall and CPU time, and the time inside its stages (from the
    stage states ``generate`` hands ``on_stage``)."""
    import pypack
    stages: list[tuple[float, float, int]] = []

    def keep(state: Any) -> None:
        stages.append((state.settle_wall_time, state.core_wall_time, state.rebuilds))

    cpu0, t0 = time.process_time(), time.perf_counter()
    pack = pypack.generate(scene, seed, threads=threads, yes=True, on_stage=keep)
    wall, cpu = time.perf_counter() - t0, time.process_time() - cpu0
    return {"threads": threads, "wall_s": wall, "cpu_s": cpu,
            "simulate_s": sum(s[0] for s in stages),
            "core_s": sum(s[1] for s in stages), "stages": len(stages),
            "rebuilds": int(sum(s[2] for s in stages)),
            "n": int(pack.radii.size), "phi": float(pack.phi),
            "steps": int(pack.info["steps"]), "load_average": os.getloadavg()[0]}


def speedup_runs(floor: float, seed: int, repeats: int) -> list[dict[str, Any]]:
    """Packs at 1 and 2 threads, interleaved, the order swapped every repeat."""
    scene = fast_scene(floor)
    runs = []
    for k in range(repeats):
        for threads in ((1, 2) if k % 2 == 0 else (2, 1)):
            run = one_pack(scene, seed, threads) | {"repeat": k}
            print(f"  repeat {k}, threads {threads}: {run['wall_s']:.1f} s (simulate "
                  f"{run['simulate_s']:.1f} s, core {run['core_s']:.1f} s), N = {run['n']}",
                  flush=True)
            runs.append(run)
    return runs


def medians(runs: list[dict[str, Any]], threads: int) -> dict[str, float]:
    mine = [r for r in runs if r["threads"] == threads]
    return {k: statistics.median(r[k] for r in mine)
            for k in ("wall_s", "cpu_s", "simulate_s", "core_s")}


# ---------------------------------------------------------------------------------------
# (b) Profile
# ---------------------------------------------------------------------------------------

def profile_target(floor: float, seed: int) -> dict[str, Any]:
    """What the profiled child does: import pypack, then one pack at threads = 1."""
    t0 = time.perf_counter()
    import pypack
    import pypack.scene.paper
    imported = time.perf_counter() - t0
    scene = fast_scene(floor)
    t0 = time.perf_counter()
    pack = pypack.generate(scene, seed, threads=1, yes=True)
    return {"wall_s": time.perf_counter() - t0, "import_s": imported, "n": int(pack.radii.size),
            "phi": float(pack.phi), "steps": int(pack.info["steps"])}


def py_spy_path(given: str | None) -> str:
    path = given or shutil.which("py-spy", path=str(Path(sys.executable).parent)) \
        or shutil.which("py-spy")
    if path is None:
        raise SystemExit("threads.py: py-spy not found; pip install py-spy or give --py-spy")
    return path


def run_profile(floor: float, seed: int, rate: int, raw: Path,
                py_spy: str) -> tuple[dict[str, Any], float, list[str]]:
    """py-spy record of the child; (the child's result, its process wall time, command)."""
    target = [sys.executable, str(Path(__file__).resolve()), "--profile-target",
              "--floor", repr(floor), "--seed", str(seed)]
    cmd = [py_spy, "record", "--native", "-r", str(rate), "-f", "raw", "-o", str(raw), "--",
           *target]
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, stdout=subprocess.PIPE, text=True, check=True)
    wall = time.perf_counter() - t0
    lines = [ln for ln in proc.stdout.splitlines() if ln.startswith(MARK)]
    if not lines:
        raise RuntimeError(f"the profiled child printed no result:\n{proc.stdout}")
    return json.loads(lines[-1][len(MARK):]), wall, cmd


def read_raw(path: Path) -> list[tuple[list[str], int]]:
    """Collapsed stacks (outermost frame first) and their sample counts."""
    stacks = []
    for line in path.read_text(encoding="utf-8", errors="replace").splitlines():
        stack, _, count = line.rpartition(" ")
        if stack and count.isdigit():
            stacks.append((stack.split(";"), int(count)))
    return stacks


def frame_parts(frame: str) -> tuple[str, str]:
    """(function or symbol, file or library) of a py-spy frame "name (file:line)"."""
    name, _, rest = frame.partition(" (")
    return name, rest.rstrip(")").rsplit(":", 1)[0]


def frame_category(name: str, where: str, in_settle: bool) -> str | None:
    """The category one frame names, or None."""
    if ".so" in where:
        rules = (STAGE_RULES if in_settle else ()) + NATIVE_RULES
        return next((cat for key, cat in rules if key in name), None)
    return next((cat for key, path, cat in PY_RULES
                 if (name == key or name.endswith("." + key)) and where.endswith(path)), None)


def classify(frames: list[str]) -> str:
    """The category of one stack (outermost frame first): its innermost frame that names
    one."""
    parts = [frame_parts(f) for f in frames]
    if any(name == "_find_and_load" for name, _ in parts):
        return "import and startup"
    if not any(name == "generate" and where.endswith("pypack/packing/generate.py")
               for name, where in parts):
        return "outside generate (scene, interpreter start and exit)"
    in_settle = any(name == "f2py_rout__core_settle" for name, _ in parts)
    for name, where in reversed(parts):
        category = frame_category(name, where, in_settle)
        if category is not None:
            return category
    return OTHER


def shares(stacks: list[tuple[list[str], int]]) -> Counter[str]:
    out: Counter[str] = Counter()
    for frames, count in stacks:
        out[classify(frames)] += count
    return out


# ---------------------------------------------------------------------------------------
# Report
# ---------------------------------------------------------------------------------------

def load_note(runs: list[dict[str, Any]]) -> str:
    """A warning when other work shared the cores during the runs."""
    cores = os.cpu_count() or 1
    worst = max(r["load_average"] for r in runs)
    if worst < cores - 0.5:
        return f"Load average at most {worst:.2f} on {cores} CPUs during the runs."
    return (f"**The load average reached {worst:.2f} on {cores} CPUs: other work shared the "
            "cores, and the 2-thread figures are not meaningful** (with fewer idle cores than "
            "threads every step's barrier waits for a descheduled thread; "
            "workflows/benchmarks/README.md).")


def speedup_lines(runs: list[dict[str, Any]]) -> list[str]:
    one, two = medians(runs, 1), medians(runs, 2)
    rest1, rest2 = one["wall_s"] - one["simulate_s"], two["wall_s"] - two["simulate_s"]
    bound = one["wall_s"] / (rest1 + one["simulate_s"] / 2.0)
    out = ["| threads | repeat | wall (s) | CPU (s) | in the stages (s) | in the core call (s) "
           "| outside the stages (s) | N | φ | steps | list rebuilds | load average |",
           "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in runs:
        out.append(f"| {r['threads']} | {r['repeat']} | {r['wall_s']:.2f} | {r['cpu_s']:.2f} "
                   f"| {r['simulate_s']:.2f} | {r['core_s']:.2f} "
                   f"| {r['wall_s'] - r['simulate_s']:.2f} | {r['n']} | {r['phi']:.4f} "
                   f"| {r['steps']} | {r['rebuilds']} | {r['load_average']:.2f} |")
    out += [
        "",
        "| median | 1 thread (s) | 2 threads (s) | 1 / 2 |",
        "|---|---|---|---|",
        *(f"| {label} | {one[k]:.2f} | {two[k]:.2f} | {one[k] / two[k]:.2f} |"
          for label, k in (("whole pack (wall)", "wall_s"),
                           ("inside the settling stages", "simulate_s"),
                           ("inside the core call", "core_s"), ("process CPU", "cpu_s"))),
        f"| outside the stages (RSA, Python between stages) | {rest1:.2f} | {rest2:.2f} "
        f"| {rest1 / rest2:.2f} |",
        "",
        f"Outside the settling stages is {rest1 / one['wall_s']:.1%} of the 1-thread pack: "
        f"even perfect 2-thread stages would make the whole pack at most {bound:.2f}x "
        "faster. "
        + load_note(runs),
    ]
    return out


def profile_lines(counts: Counter[str], rate: int, child: dict[str, Any],
                  process_wall: float, plain: dict[str, float]) -> list[str]:
    """The profile's table; ``plain``: unprofiled import and 1-thread pack times, s."""
    total = sum(counts.values())
    in_pack = sum(v for k, v in counts.items()
                  if not k.startswith(("import", "outside generate")))
    between = sum(v for k, v in counts.items() if k.startswith(BETWEEN))
    slow = [f"import {child['import_s']:.2f} s under py-spy, {plain['import_s']:.2f} s without"]
    if "pack_s" in plain:
        slow.append(f"pack {child['wall_s']:.2f} s under py-spy, {plain['pack_s']:.2f} s "
                    "without (the median 1-thread pack of (a))")
    out = [f"{total} samples at {rate} Hz ({total / rate:.1f} s sampled); the profiled "
           f"process ran {process_wall:.1f} s, its pack (`generate`) {child['wall_s']:.1f} s "
           f"(N = {child['n']}, φ = {child['phi']:.4f}, {child['steps']} steps). py-spy "
           f"--native stops the process for every sample: {'; '.join(slow)}.",
           "",
           "| category | samples | share of all | share of the pack (inside generate) |",
           "|---|---|---|---|"]
    for category, v in counts.most_common():
        pack_share = "" if category.startswith(("import", "outside generate")) \
            else f"{v / in_pack:.1%}"
        out.append(f"| {category} | {v} | {v / total:.1%} | {pack_share} |")
    out += [f"| **Python between stages (sum of the 'between stages' rows)** | {between} "
            f"| {between / total:.1%} | {between / max(in_pack, 1):.1%} |",
            "",
            "Routines the compiler inlined (-O3 with LTO) have no frame of their own: "
            "`advance` and `all_touching` are counted in `settle itself`, the wall loop's "
            "tests in `compute_forces itself` (the wall contacts' law, `wall_contact`, has "
            "its own frame: the walls row); `pair_coefficients` is counted with the list "
            "rebuilds, `kinetic_energy` has its own frame."]
    return out


def plain_import_time() -> float:
    """Seconds to import pypack in a fresh interpreter, without a profiler."""
    code = ("import time; t = time.perf_counter(); import pypack, pypack.scene.paper; "
            "print(time.perf_counter() - t)")
    out = subprocess.run([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True,
                         check=True)
    return float(out.stdout.split()[-1])


def write_leaves(stacks: list[tuple[list[str], int]], path: Path) -> None:
    """Samples per (category, innermost frame without its line), most first."""
    counts: Counter[tuple[str, str]] = Counter()
    for frames, count in stacks:
        name, where = frame_parts(frames[-1]) if frames else ("", "")
        counts[(classify(frames), f"{name} ({where})")] += count
    with open(path, "w", newline="", encoding="utf-8") as fh:
        writer = csv.writer(fh)
        writer.writerow(["category", "innermost_frame", "samples"])
        for (category, frame), count in counts.most_common():
            writer.writerow([category, frame, count])


def parse(argv: list[str] | None) -> argparse.Namespace:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--floor", type=float, default=1.0, help="floor side L, m (default 1.0)")
    ap.add_argument("--repeats", type=int, default=3, help="packs per thread count (default 3)")
    ap.add_argument("--seed", type=int, default=1, help="seed of every pack (default 1)")
    ap.add_argument("--rate", type=int, default=200, help="py-spy samples per second")
    ap.add_argument("--py-spy", default=None, help="py-spy executable (default: next to python)")
    ap.add_argument("--raw", type=Path, default=None,
                    help="keep py-spy's raw collapsed stacks in this file (default: not kept)")
    ap.add_argument("--no-speedup", action="store_true", help="skip (a)")
    ap.add_argument("--no-profile", action="store_true", help="skip (b)")
    ap.add_argument("--out", type=Path, default=HERE / "results", help="output folder")
    ap.add_argument("--profile-target", action="store_true", help=argparse.SUPPRESS)
    return ap.parse_args(argv)


def main(argv: list[str] | None = None) -> int:
    args = parse(argv)
    if args.profile_target:
        print(MARK + json.dumps(profile_target(args.floor, args.seed)), flush=True)
        return 0
    from pypack.bench.machine import format_machine
    args.out.mkdir(parents=True, exist_ok=True)
    lines = ["# Threads: whole-pack speed-up and profile (example 5.3, `Scene.fast()`)", "",
             f"Command: `{command_line(__file__)}`", "", f"Machine: {format_machine()}", "",
             f"Floor {args.floor:g} m x {args.floor:g} m, seed {args.seed}."]
    plain: dict[str, float] = {}
    if not args.no_speedup:
        print(f"(a) speed-up, {args.repeats} repeats", flush=True)
        runs = speedup_runs(args.floor, args.seed, args.repeats)
        write_csv(args.out / "threads.csv", runs, digits=None)
        plain["pack_s"] = medians(runs, 1)["wall_s"]
        lines += ["", "## (a) 2 threads against 1, whole packs interleaved", "",
                  *speedup_lines(runs)]
    if not args.no_profile:
        print("(b) profile at threads = 1", flush=True)
        with tempfile.TemporaryDirectory() as tmp:
            raw = args.raw or Path(tmp) / "profile.txt"
            child, wall, cmd = run_profile(args.floor, args.seed, args.rate, raw,
                                           py_spy_path(args.py_spy))
            stacks = read_raw(raw)
        plain["import_s"] = plain_import_time()
        write_leaves(stacks, args.out / "profile_leaves.csv")
        lines += ["", "## (b) Profile of one whole pack at threads = 1", "",
                  f"`{shown_command(cmd)}` (samples by category and innermost frame: "
                  "`profile_leaves.csv`)", "",
                  *profile_lines(shares(stacks), args.rate, child, wall, plain)]
    text = "\n".join(lines) + "\n"
    (args.out / "threads.md").write_text(text, encoding="utf-8")
    print(text)
    return 0


def shown_command(cmd: list[str]) -> str:
    """The py-spy command as a user types it: tool names bare, paths relative (this
    script from the top of the checkout)."""
    cut = cmd.index("--")
    here = str(Path.cwd())
    shown = ["py-spy", *cmd[1:cut + 1], "python", *cmd[cut + 2:]]
    out = shown.index("-o") + 1
    if not shown[out].startswith(here + os.sep):
        shown[out] = Path(shown[out]).name           # a temporary file
    script = shown.index("python") + 1
    shown[script] = command_line(shown[script], []).split(" ", 1)[1]
    return shlex.join(str(Path(c).relative_to(here)) if c.startswith(here + os.sep) else c
                      for c in shown)


if __name__ == "__main__":
    sys.exit(main())
