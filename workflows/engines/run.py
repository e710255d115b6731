"""The LAMMPS engine side by side with the compiled core, through the command line.

Two measurements, each in real processes (``python -m pypack pack``, and ``mpiexec -n N
python -m pypack pack ... --engine lammps`` for N ranks):

- ``phi``: paper example 5.3 (rotations on), seeds 1-3, interleaved by seed: the
  Fortran engine, then the LAMMPS engine on each rank count of ``--ranks``. phi, N,
  layers and wall time of every pack, and the mean and standard deviation per engine.
- ``deck``: the deck (``pypack deck``, run by the wheel's ``lmp`` on one rank, read back
  by ``pypack import``) against the engine (``--engine lammps``, one rank) on a small
  scene, 5.3 on a 0.4 m x 0.4 m floor, 0.3 m high, ``--seeds`` each: phi per seed and
  the mean and standard deviation of each (the deck places layers with LAMMPS's own
  RSA, so the packs differ seed by seed; the question is whether their phi does).
- ``ranks``: the speed-up of 2 ranks against 1 on a 4 m x 4 m floor (5.3's law and
  spheres, ``--layers`` layers of ``--settle`` s each), ``--repeats`` interleaved runs;
  ``--busy`` adds a row with one busy process (a spinning Python loop) beside the runs.

Needs ``pip install "pypack[lammps]"``. Not part of CI.

Usage::

    python workflows/engines/run.py phi [--seeds 1 2 3] [--ranks 1 2] [--out DIR]
    python workflows/engines/run.py deck [--seeds 1 2 3 4 5] [--out DIR]
    python workflows/engines/run.py ranks [--repeats 2] [--layers 2] [--settle 0.5]
        [--busy] [--out DIR]
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import xarray as xr

from pypack.bench.machine import format_machine, revision
from pypack.bench.tables import command_line, markdown_table, write_csv, write_report
from pypack.scene.paper import example_scene

HERE = Path(__file__).resolve().parent
MPIEXEC = shutil.which("mpiexec", path=str(Path(sys.executable).parent)) or "mpiexec"


def run_pack(scene_path: Path, seed: int, out: Path, engine: str, ranks: int) -> dict[str, Any]:
    """One pack by the command line; its phi, N, layers and the process's wall time."""
    command = [sys.executable, "-m", "pypack", "pack", str(scene_path), "--seed", str(seed),
               "-o", str(out), "-q", "--yes"]
    if engine == "lammps":
        command = [MPIEXEC, "-n", str(ranks), *command, "--engine", "lammps"]
    t0 = time.perf_counter()
    subprocess.run(command, check=True, env={**os.environ, "OMP_NUM_THREADS": "1"})
    wall = time.perf_counter() - t0
    with xr.open_dataset(out) as ds:
        info = json.loads(ds.attrs["info_json"])
        phi, recorded = float(ds["phi"]), ds.attrs["engine"]
    return {"engine": recorded, "ranks": info.get("ranks", 1), "seed": seed, "phi": phi,
            "n": info["n_particles"], "layers": info["n_layers"], "wall_s": wall,
            "core_s": info["wall_time_s"]}


def measure_phi(args: argparse.Namespace, folder: Path) -> list[str]:
    scene_path = folder / "example_5_3.toml"
    scene_path.write_text(example_scene("5.3").to_toml())
    rows = []
    for seed in args.seeds:
        for engine, ranks in [("fortran", 1)] + [("lammps", r) for r in args.ranks]:
            row = run_pack(scene_path, seed, folder / f"{engine}{ranks}_{seed}.nc", engine,
                           ranks)
            print(f"seed {seed}: {engine} on {ranks}: phi {row['phi']:.4f}, "
                  f"{row['wall_s']:.0f} s", file=sys.stderr, flush=True)
            rows.append(row)
    write_csv(args.out / "phi.csv", rows)
    table = []
    for engine, ranks in [("fortran", 1)] + [("lammps", r) for r in args.ranks]:
        mine = [r for r in rows if r["engine"] == engine and r["ranks"] == ranks]
        phis = [r["phi"] for r in mine]
        table.append([engine, ranks, " / ".join(f"{p:.4f}" for p in phis),
                      f"{statistics.mean(phis):.4f}",
                      f"{statistics.stdev(phis):.4f}" if len(phis) > 1 else "–",
                      " / ".join(str(r["n"]) for r in mine),
                      " / ".join(str(r["layers"]) for r in mine),
                      f"{statistics.mean(r['wall_s'] for r in mine):.0f}"])
    return [f"# Example 5.3 by both engines (seeds {', '.join(map(str, args.seeds))})", "",
            markdown_table(["engine", "ranks", "phi per seed", "mean", "sd", "N", "layers",
                            "wall s (mean)"], table)]


def run_deck(scene_path: Path, seed: int, folder: Path) -> dict[str, Any]:
    """One pack by the deck: ``pypack deck``, the wheel's ``lmp``, ``pypack import``."""
    import lammps

    work = folder / f"deck{seed}"
    work.mkdir()
    pypack = [sys.executable, "-m", "pypack"]
    subprocess.run([*pypack, "deck", str(scene_path), "-o", str(work / "in.pack"), "--seed",
                    str(seed), "-q"], check=True)
    lmp = Path(lammps.__file__).parent / "lmp"
    env = {**os.environ, "OMP_NUM_THREADS": "1",
           "LD_LIBRARY_PATH": str(Path(sys.prefix) / "lib")}     # the mpich wheel's libmpi
    t0 = time.perf_counter()
    subprocess.run([str(lmp), "-in", "in.pack", "-log", "none", "-screen", "none"],
                   cwd=work, env=env, check=True)
    wall = time.perf_counter() - t0
    subprocess.run([*pypack, "import", str(work / "pack.dump"), "-o", str(work / "pack.nc"),
                    "-q"], check=True)
    with xr.open_dataset(work / "pack.nc") as ds:
        info = json.loads(ds.attrs["info_json"])
        phi = float(ds["phi"])
    return {"engine": "deck", "ranks": 1, "seed": seed, "phi": phi,
            "n": info["n_particles"], "layers": info["n_layers"], "wall_s": wall,
            "core_s": wall}


def measure_deck(args: argparse.Namespace, folder: Path) -> list[str]:
    scene = example_scene("5.3").replace(**{"domain.length": 0.4, "domain.width": 0.4,
                                            "domain.height": 0.3})
    scene_path = folder / "small.toml"
    scene_path.write_text(scene.to_toml())
    rows = []
    for seed in args.seeds:
        rows.append(run_deck(scene_path, seed, folder))
        rows.append(run_pack(scene_path, seed, folder / f"engine{seed}.nc", "lammps", 1))
        print(f"seed {seed}: deck {rows[-2]['phi']:.4f}, engine {rows[-1]['phi']:.4f}",
              file=sys.stderr, flush=True)
    write_csv(args.out / "deck.csv", rows)
    table = []
    for engine, label in (("deck", "deck (create_atoms RSA)"),
                          ("lammps", "--engine lammps (pypack's RSA)")):
        mine = [r for r in rows if r["engine"] == engine]
        phis = [r["phi"] for r in mine]
        table.append([label, " / ".join(f"{p:.4f}" for p in phis),
                      f"{statistics.mean(phis):.4f}", f"{statistics.stdev(phis):.4f}",
                      " / ".join(str(r["n"]) for r in mine),
                      f"{statistics.mean(r['wall_s'] for r in mine):.1f}"])
    return ["# The deck against the engine: 5.3 on a 0.4 m x 0.4 m floor, 0.3 m high, "
            f"one rank (seeds {', '.join(map(str, args.seeds))})", "",
            markdown_table(["run", "phi per seed", "mean", "sd", "N", "wall s (mean)"],
                           table)]


def floor_scene(args: argparse.Namespace) -> Any:
    """5.3 on a 4 m x 4 m floor, ``args.layers`` layers of ``args.settle`` s (the bed
    height is set so that the stop rule ends it after about that many layers)."""
    scene = example_scene("5.3")
    return scene.replace(**{"domain.length": 4.0, "domain.width": 4.0,
                            "domain.height": 0.045 * args.layers,
                            "dynamics.settle_time": args.settle})


def measure_ranks(args: argparse.Namespace, folder: Path) -> list[str]:
    scene_path = folder / "floor.toml"
    scene_path.write_text(floor_scene(args).to_toml())
    rows = []
    busy = None
    for load in (["quiet", "busy"] if args.busy else ["quiet"]):
        if load == "busy":
            busy = subprocess.Popen([sys.executable, "-c", "while True: pass"])
        try:
            for repeat in range(args.repeats):
                for ranks in (1, 2):
                    row = run_pack(scene_path, 1, folder / f"floor{ranks}.nc", "lammps", ranks)
                    row.update(load=load, repeat=repeat)
                    print(f"{load} {repeat}: {ranks} ranks {row['core_s']:.1f} s in "
                          f"generate, N = {row['n']}", file=sys.stderr, flush=True)
                    rows.append(row)
        finally:
            if busy is not None:
                busy.kill()
                busy.wait()
    write_csv(args.out / "ranks.csv", rows)
    table = []
    for load in dict.fromkeys(r["load"] for r in rows):
        one = statistics.median(r["core_s"] for r in rows if r["load"] == load
                                and r["ranks"] == 1)
        two = statistics.median(r["core_s"] for r in rows if r["load"] == load
                                and r["ranks"] == 2)
        n = next(r["n"] for r in rows if r["load"] == load)
        table.append([load, n, f"{one:.1f}", f"{two:.1f}", f"{one / two:.2f}"])
    layers = rows[0]["layers"]
    return [f"# Two ranks against one, 4 m x 4 m floor (H_d = {0.045 * args.layers:g} m: "
            f"{layers} layers of {args.settle:g} s; median of {args.repeats})", "",
            markdown_table(["load", "N", "1 rank s", "2 ranks s", "speed-up"], table)]


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("what", choices=("phi", "deck", "ranks"))
    parser.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 3])
    parser.add_argument("--ranks", type=int, nargs="+", default=[1, 2])
    parser.add_argument("--repeats", type=int, default=2)
    parser.add_argument("--layers", type=int, default=2)
    parser.add_argument("--settle", type=float, default=0.5)
    parser.add_argument("--busy", action="store_true")
    parser.add_argument("--out", type=Path, default=HERE / "results")
    args = parser.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="pypack-engines-") as tmp:
        measure = {"phi": measure_phi, "deck": measure_deck, "ranks": measure_ranks}
        lines = measure[args.what](args, Path(tmp))
    lines += ["", f"Command: `{command_line(__file__)}`", "",
              f"Machine: {format_machine()}; revision {revision(HERE)}."]
    write_report(args.out / f"{args.what}.md", lines)


if __name__ == "__main__":
    main()
