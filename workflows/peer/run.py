"""The same pack by a peer: paper example 5.3 built by pypack and by LAMMPS, same law,
same protocol.

For each seed and rotations on/off, interleaved, three whole packs are built:

- pypack exact: ``pypack.generate(scene, seed)`` (the paper's settings, dt = 1e-4 s,
  1 s of settling per layer);
- pypack fast: ``pypack.generate(scene.fast(), seed)``;
- LAMMPS (GRANULAR package, the ``lammps`` Python module of the pip wheel, one MPI rank,
  one thread, in this process): Algorithm 1 driven layer by layer from Python --
  ``create_atoms ... random N seed slab overlap 2r maxtry M`` in the slab [top, top + h0]
  above the bed top (top = max(z + r)), then 1 s of settling (``run`` of
  settle_time / dt steps) of the whole bed with pypack's contact law ("tsuji" mapping of
  ``workflows/benchmarks/lammps_peer.py``), drag (``fix viscous``), gravity and the floor
  and four side walls (``fix wall/gran granular``), until the bed height by pypack's
  rule ``layers.stop`` reaches ``domain.height``. phi by
  :func:`pypack.analysis.density.packing_density` from the final state.

README.md in this folder has the mapping, the choices and the findings.

Usage::

    python workflows/peer/run.py [--quick] [--seeds 1 2 3] [--out DIR] [--keep DIR]
        [--tangential sliding|mindlin] [--rotations both|on|off]
"""

from __future__ import annotations

import argparse
import importlib.util
import re
import statistics
import sys
import time
import warnings
from pathlib import Path
from types import ModuleType
from typing import Any

import numpy as np
from lammps_driver import kinetic_energy, lammps_generate, layer_count, load_lammps

import pypack
from pypack.analysis.density import packing_density
from pypack.bench.beds import Bed
from pypack.bench.machine import format_machine, revision
from pypack.bench.tables import write_csv
from pypack.packing.generate import SETTLED_CONTACTS, SETTLED_ENERGY, settling_state
from pypack.scene.paper import example_scene as paper_scene
from pypack.scene.physics import masses, time_step

HERE = Path(__file__).resolve().parent
PEER_SCRIPT = HERE.parent / "benchmarks" / "lammps_peer.py"
CODES = ("exact", "fast", "lammps")
LABEL = {"exact": "pypack exact", "fast": "pypack fast", "lammps": "LAMMPS"}
#: The quick test: a 0.3 m x 0.3 m floor, 0.2 m high (about 5 layers of 68 spheres).
QUICK = {"domain.length": 0.3, "domain.width": 0.3, "domain.height": 0.2}


# ----------------------------------------------------------------------------- set-up

def load_peer() -> ModuleType:
    """``workflows/benchmarks/lammps_peer.py`` as a module (its contact-law mapping)."""
    spec = importlib.util.spec_from_file_location("lammps_peer", PEER_SCRIPT)
    if spec is None or spec.loader is None:
        raise SystemExit(f"cannot load {PEER_SCRIPT}")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def example_scene(quick: bool) -> pypack.Scene:
    """Paper example 5.3 (rotations on), or its small floor for ``--quick``."""
    scene = paper_scene("5.3")
    return scene.replace(**QUICK) if quick else scene


def probe_bed(scene: pypack.Scene) -> Bed:
    """Two touching spheres on the floor: the least bed ``lammps_peer.contact_laws`` takes.

    The "tsuji" law it returns depends only on the scene's material (its "viscoelastic"
    law, which this workflow does not use, also on the bed's overlaps).
    """
    r = scene.particles.radius
    z = 0.99 * r
    x = np.array([[3 * r, 3 * r, z], [3 * r + 1.98 * r, 3 * r, z]])
    zeros = np.zeros_like(x)
    return Bed("probe", scene, x, zeros, zeros.copy(), np.full(2, r))


def tsuji_law(peer: ModuleType, scene: pypack.Scene) -> dict[str, str]:
    """pair_coeff and wall/gran arguments of pypack's contact law (lammps_peer's mapping);
    with ``material.tangential = "mindlin"`` its tangential part is LAMMPS's ``tangential
    mindlin NULL x_gamma_t mu`` (the same spring, docs/model.md §2)."""
    law = dict(peer.contact_laws(probe_bed(scene))["tsuji"])
    mat = scene.material
    if mat.tangential == "mindlin":
        for key in ("pair", "wall"):
            mu = mat.friction if key == "pair" or mat.wall_friction is None \
                else mat.wall_friction
            law[key] = re.sub(r"tangential linear_nohistory \S+ \S+",
                              f"tangential mindlin NULL {mat.tangential_damping:g} {mu:g}",
                              law[key])
    return law


# ----------------------------------------------------------------------------- packs

def run_pypack(scene: pypack.Scene, seed: int) -> dict[str, Any]:
    """One pypack pack; whole-call wall and CPU time (``yes``: run it whatever its
    estimated time; generate measures nothing)."""
    cpu0, t0 = time.process_time(), time.perf_counter()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", pypack.UnsettledPackWarning)
        pack = pypack.generate(scene, seed, yes=True)
    wall, cpu = time.perf_counter() - t0, time.process_time() - cpu0
    info = pack.info
    return {"phi": pack.phi, "n": info["n_particles"], "layers": info["n_layers"],
            "wall_s": wall, "cpu_s": cpu, "height": info["height"],
            "added_min": int(pack.layers["added"].min()),
            "ke_ratio": info["ke_ratio"], "contacts": info["contacts_per_particle"],
            "settled": info["settled"], "max_spin": float(np.abs(pack.spins).max())
            if pack.spins is not None and pack.spins.size else 0.0,
            "dt": info["dt"], "steps": info["steps"]}


def run_lammps(lammps_cls: type, law: dict[str, str], scene: pypack.Scene, seed: int,
               maxtry: int, keep: Path | None) -> dict[str, Any]:
    """One LAMMPS pack; whole-pack wall and CPU time (set-up included)."""
    cpu0, t0 = time.process_time(), time.perf_counter()
    pack = lammps_generate(lammps_cls, scene, law, seed, maxtry, keep)
    wall, cpu = time.perf_counter() - t0, time.process_time() - cpu0
    expected = masses(pack.radii, scene.particles.density)
    if not np.allclose(pack.masses, expected, rtol=1e-12):
        raise RuntimeError("LAMMPS masses differ from pypack's rho (4/3) pi r^3")
    ratio, contacts = settling_state(pack.positions, pack.radii, kinetic_energy(pack), scene)
    steps = round(scene.dynamics.settle_time / time_step(scene))
    return {"phi": packing_density(pack.positions, pack.radii, scene), "n": pack.radii.size,
            "layers": len(pack.inserted), "wall_s": wall, "cpu_s": cpu,
            "height": pack.heights[-1], "added_min": min(pack.inserted),
            "requested": sum(pack.requested), "inserted": sum(pack.inserted),
            "insert_s": pack.insert_s, "ke_ratio": ratio,
            "contacts": contacts,
            "settled": ratio < SETTLED_ENERGY and contacts >= SETTLED_CONTACTS,
            "max_spin": float(np.abs(pack.spins).max()), "dt": time_step(scene),
            "steps": steps * len(pack.inserted), "version": pack.version}


def run_all(base: pypack.Scene, seeds: list[int], maxtry: int, keep: Path | None,
            spins: tuple[bool, ...] = (True, False)) -> tuple[list[dict[str, Any]], int]:
    """Every pack, interleaved: per seed, rotations on then off (``spins``), exact, fast,
    LAMMPS."""
    peer = load_peer()
    lammps_cls = load_lammps()
    law = tsuji_law(peer, base)
    rows = []
    version = 0
    for seed in seeds:
        for rotations in spins:
            scene = base.replace(**{"dynamics.rotations": rotations})
            row: dict[str, Any] = {"rotations": rotations, "seed": seed}
            results = {"exact": run_pypack(scene, seed), "fast": run_pypack(scene.fast(), seed),
                       "lammps": run_lammps(lammps_cls, law, scene, seed, maxtry, keep)}
            version = results["lammps"].pop("version")
            for code, res in results.items():
                row.update({f"{code}_{k}": v for k, v in res.items()})
            rows.append(row)
            print(f"  seed {seed}, rotations {'on' if rotations else 'off'}: " + ", ".join(
                f"{LABEL[c]} phi {row[c + '_phi']:.4f} N {row[c + '_n']} "
                f"({row[c + '_layers']} layers) {row[c + '_wall_s']:.1f} s" for c in CODES)
                + f"; LAMMPS inserted {row['lammps_inserted']}/{row['lammps_requested']}",
                file=sys.stderr, flush=True)
    return rows, version


# ----------------------------------------------------------------------------- output

def cells(row: dict[str, Any]) -> str:
    """phi | N | layers | time of every code."""
    return " | ".join(f"{row[c + '_phi']:.4f} | {row[c + '_n']:.0f} | {row[c + '_layers']:.3g} "
                      f"| {row[c + '_wall_s']:.1f}" for c in CODES)


def mean_row(rows: list[dict[str, Any]]) -> dict[str, Any]:
    """Means over the packs of every numeric column."""
    keys = [k for k in rows[0] if k.split("_", 1)[0] in CODES
            and isinstance(rows[0][k], int | float) and not isinstance(rows[0][k], bool)]
    return {k: statistics.fmean(float(r[k]) for r in rows) for k in keys}


def ratio(rows: list[dict[str, Any]], code: str, kind: str = "wall_s") -> float:
    """Median over the packs of LAMMPS time / pypack time."""
    return statistics.median(r[f"lammps_{kind}"] / r[f"{code}_{kind}"] for r in rows)


def markdown(rows: list[dict[str, Any]], scene: pypack.Scene, law: dict[str, str],
             version: int, maxtry: int, machine: str, elapsed: float, built: str) -> str:
    """results/peer.md: the table, the means, the speed ratios, the set-up."""
    fast = scene.fast()
    d = scene.domain
    commit = f" (commit {built})" if built else ""
    head = ("| rotations | seed | " + " | ".join(
        f"{LABEL[c]} phi | N | layers | time s" for c in CODES) + " |")
    lines = [
        "# The same pack by a peer: pypack and LAMMPS, example 5.3\n",
        f"Machine: {machine}\n",
        f"pypack {pypack.__version__}{commit}; LAMMPS {version} (pip lammps wheel, "
        f"GRANULAR, one MPI rank, one thread, no accelerator suffix); pypack one thread. "
        f"Scene: paper example 5.3, floor {d.lateral[0]:g} m x {d.lateral[1]:g} m, "
        f"H_d = {d.height:g} m, r = {scene.particles.radius:g} m, "
        f"h0 = {scene.layers.thickness:g} m, phi0 = {scene.layers.density:g}, "
        f"stop rule `{scene.layers.stop}`. pypack exact and LAMMPS: "
        f"dt = {time_step(scene):.4g} s, {scene.dynamics.settle_time:g} s per layer; pypack "
        f"fast: dt = {time_step(fast):.4g} s, {fast.dynamics.settle_time:g} s per layer. "
        f"Packs run one after the other, per seed and rotations: exact, fast, LAMMPS. "
        f"Whole run {elapsed:.0f} s ({elapsed / 60:.1f} min).\n",
        head, "|" + "---|" * (2 + 4 * len(CODES))]
    for row in rows:
        lines.append(f"| {'on' if row['rotations'] else 'off'} | {row['seed']} | {cells(row)} |")
    for rotations in (True, False):
        sub = [r for r in rows if r["rotations"] == rotations]
        if sub:
            lines.append(f"| **{'on' if rotations else 'off'}, mean** | n = {len(sub)} | "
                         f"{cells(mean_row(sub))} |")
    lines.append("")
    lines.append("Time: wall seconds of the whole pack (pypack: the `generate` call; LAMMPS: "
                 "instance, set-up, every create_atoms and run, and the stop rule in Python).\n")
    lines.append("| LAMMPS time / pypack time (median over packs) | all | rotations on | "
                 "rotations off |")
    lines.append("|---|---|---|---|")
    for code in ("exact", "fast"):
        for kind, what in (("wall_s", "wall"), ("cpu_s", "CPU")):
            parts = [ratio(rows, code, kind)] + [
                ratio([r for r in rows if r["rotations"] == rot], code, kind)
                if any(r["rotations"] == rot for r in rows) else float("nan")
                for rot in (True, False)]
            lines.append(f"| vs {LABEL[code]}, {what} time | " + " | ".join(
                f"{p:.2f}" for p in parts) + " |")
    subsets = [rows] + [[r for r in rows if r["rotations"] == rot] for rot in (True, False)]
    settle = [statistics.median((r["lammps_wall_s"] - r["lammps_insert_s"]) / r["exact_wall_s"]
                                for r in sub) if sub else float("nan") for sub in subsets]
    lines.append("| LAMMPS less its create_atoms time vs pypack exact, wall time | "
                 + " | ".join(f"{p:.2f}" for p in settle) + " |")
    lines.append("")
    lines.append(f"LAMMPS insertion ({layer_count(scene)} spheres asked per layer, as pypack's "
                 f"RSA counts them; maxtry {maxtry} per sphere) and CPU seconds per pack:\n")
    lines.append("| rotations | seed | LAMMPS inserted / asked | fewest in a layer | "
                 "create_atoms s | " + " | ".join(f"{LABEL[c]} CPU s" for c in CODES) + " |")
    lines.append("|---|---|---|---|---|" + "---|" * len(CODES))
    for row in rows:
        lines.append(
            f"| {'on' if row['rotations'] else 'off'} | {row['seed']} | "
            f"{row['lammps_inserted']} / {row['lammps_requested']} | {row['lammps_added_min']} | "
            f"{row['lammps_insert_s']:.1f} | "
            + " | ".join(f"{row[c + '_cpu_s']:.1f}" for c in CODES) + " |")
    lines.append("")
    lines.append("Settled state at the end (pypack's criterion: KE < "
                 f"{SETTLED_ENERGY} N m g d and >= {SETTLED_CONTACTS} contact per particle):\n")
    lines.append("| rotations | seed | " + " | ".join(
        f"{LABEL[c]} KE/(N m g d) | contacts | max spin rad/s" for c in CODES) + " |")
    lines.append("|---|---|" + "---|" * (3 * len(CODES)))
    for row in rows:
        lines.append(f"| {'on' if row['rotations'] else 'off'} | {row['seed']} | " + " | ".join(
            f"{row[c + '_ke_ratio']:.2e} | {row[c + '_contacts']:.2f} | "
            f"{row[c + '_max_spin']:.3g}" for c in CODES) + " |")
    lines.append("")
    lines.append(f"LAMMPS pair_coeff: `{law['pair']}` (walls the same); integrator "
                 "`fix nve/sphere` (rotations on) or `fix nve` (rotations off: spins stay 0, "
                 "see the max spin column); `fix viscous "
                 f"{scene.forces.drag:g}`; `fix gravity {scene.forces.gravity:g}`.\n")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true",
                        help="0.3 m x 0.3 m floor, 0.2 m high, one seed (a few minutes); "
                             "writes peer_quick.md/.csv")
    parser.add_argument("--seeds", type=int, nargs="+",
                        help="pack seeds (default 1 2 3; --quick: 1)")
    parser.add_argument("--maxtry", type=int,
                        help="create_atoms tries per sphere (default: the scene's "
                             "layers.max_tries, pypack's consecutive failed tries per sphere)")
    parser.add_argument("--out", type=Path, default=HERE / "results",
                        help="output folder (results/)")
    parser.add_argument("--keep", type=Path,
                        help="keep LAMMPS logs and final dumps here")
    parser.add_argument("--tangential", choices=("sliding", "mindlin"), default="sliding",
                        help="material.tangential of both codes (default: the paper's "
                             "sliding); mindlin writes peer_mindlin.md/.csv")
    parser.add_argument("--rotations", choices=("both", "on", "off"), default="both")
    args = parser.parse_args(argv)
    seeds = args.seeds or ([1] if args.quick else [1, 2, 3])
    scene = example_scene(args.quick).replace(**{"material.tangential": args.tangential})
    spins = {"both": (True, False), "on": (True,), "off": (False,)}[args.rotations]
    maxtry = args.maxtry or scene.layers.max_tries
    if args.keep:
        args.keep.mkdir(parents=True, exist_ok=True)
    args.out.mkdir(parents=True, exist_ok=True)
    machine = format_machine()            # load average at the start
    built = revision(HERE)                # the checkout whose code this run loads
    t0 = time.perf_counter()
    rows, version = run_all(scene, seeds, maxtry, args.keep, spins)
    elapsed = time.perf_counter() - t0
    stem = "peer_quick" if args.quick else "peer"
    if args.tangential == "mindlin":
        stem += "_mindlin"
    write_csv(args.out / f"{stem}.csv", rows)
    text = markdown(rows, scene, tsuji_law(load_peer(), scene), version, maxtry, machine,
                    elapsed, built)
    (args.out / f"{stem}.md").write_text(text)
    print(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
