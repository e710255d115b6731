"""Side-by-side throughput of pypack and LAMMPS's GRANULAR package on one core.

Builds the settled 3D bed of example 5.3 (about 8 000 spheres, r = 0.02 m, 1 m x 1 m,
:func:`pypack.bench.beds.build_bed`), writes it as a LAMMPS data file
(:func:`pypack.export.write_lammps_data`), then times the same number of steps from the
same state with both codes, alternately, ``--repeats`` times:

- pypack: :func:`pypack.simulate` with threads = 1, rotations on, friction, drag;
- LAMMPS: ``pair_style granular`` + ``fix wall/gran granular`` (floor and four side
  walls), ``fix nve/sphere``, ``fix gravity``, ``fix viscous``, one MPI rank, one
  OpenMP thread, no accelerator suffix; its "Loop time" gives the speed.

Two LAMMPS contact laws are run (see README.md in this folder for the mapping):

- ``viscoelastic`` (the usual granular choice): ``hertz/material E eta_n0 nu damping viscoelastic
  tangential linear_nohistory 1.0 mu``; its damping eta_n0 m* sqrt(R* delta) grows as
  delta^(1/2), ours as delta^(1/4), so eta_n0 is chosen to give our damping at the mean
  overlap of the bed (separately for pairs and walls);
- ``tsuji`` (the exact match of pypack's contact law, ``docs/model.md`` §2): ``damping
  coeff_restitution`` with the restitution coefficient whose damping prefactor is ours,
  2 xi sqrt(3/2), and ``linear_nohistory`` with a tangential damping multiplier so large
  that the friction is mu F_n whenever the contact slides, as ours.

Not part of CI. Needs ``pip install lammps==2025.7.22.4.0 mpich`` in the environment.

Usage::

    python workflows/benchmarks/lammps_peer.py [--steps 2000] [--repeats 5] [--keep DIR]
        [--tangential sliding|mindlin] [--rolling K GAMMA MU]
"""

from __future__ import annotations

import argparse
import math
import os
import re
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

import pypack
from pypack.analysis.contacts import contacts_per_particle, touching_pairs
from pypack.bench.beds import Bed, build_bed, lattice_gas
from pypack.bench.machine import format_machine
from pypack.export import write_lammps_data
from pypack.scene.physics import effective_modulus, masses

#: Multiplier of the tangential damping in the ``tsuji`` law: friction mu F_n for any
#: sliding speed above mu F_n / (X eta_n), i.e. continuous sliding as in pypack.
TSUJI_TANGENTIAL_MULTIPLIER = 1.0e4


def lammps_executable() -> tuple[Path, dict[str, str]]:
    """The ``lmp`` binary of the pip package and the environment to run it in."""
    try:
        import lammps
    except ImportError as exc:
        raise SystemExit("LAMMPS is not installed: pip install lammps==2025.7.22.4.0 mpich"
                         ) from exc
    exe = Path(lammps.__file__).parent / "lmp"
    if not exe.is_file():
        raise SystemExit(f"no lmp binary at {exe}")
    env = dict(os.environ)
    lib = str(Path(sys.prefix) / "lib")       # libmpi.so.12 of the mpich wheel
    env["LD_LIBRARY_PATH"] = lib + os.pathsep + env.get("LD_LIBRARY_PATH", "")
    env["OMP_NUM_THREADS"] = "1"
    return exe, env


def mean_overlaps(bed: Bed) -> tuple[float, float]:
    """Mean overlap (m) of the bed's particle-particle and particle-wall contacts."""
    x, r = bed.positions, bed.radii
    pairs = touching_pairs(x, r)
    d = np.linalg.norm(x[pairs[:, 1]] - x[pairs[:, 0]], axis=1)
    ov = r[pairs[:, 0]] + r[pairs[:, 1]] - d
    pair = float(ov[ov > 0].mean())
    lateral = bed.scene.domain.lateral
    gaps = [x[:, 0], lateral[0] - x[:, 0], x[:, 1], lateral[1] - x[:, 1], x[:, 2]]
    wall_ov = np.concatenate([r - g for g in gaps])
    wall = float(wall_ov[wall_ov > 0].mean())
    return pair, wall


def contact_laws(bed: Bed) -> dict[str, dict[str, str]]:
    """pair_coeff / wall/gran arguments of each LAMMPS law, and what they mean."""
    scene = bed.scene
    mat = scene.material
    e, nu, xi, mu = mat.young, mat.poisson, mat.damping, mat.friction
    estar = effective_modulus(e, nu, e, nu)            # same material pair and wall
    r = float(bed.radii[0])
    m = float(masses(np.array([r]), scene.particles.density)[0])
    delta_pair, delta_wall = mean_overlaps(bed)

    def eta_n0(mstar: float, rstar: float, delta: float) -> float:
        # ours: 2 xi sqrt(2 sqrt(r*) E* m*) delta^(1/4) = eta_n0 m* sqrt(r* delta)
        return 2.0 * xi * math.sqrt(2.0 * estar / mstar) * rstar**-0.25 * delta**-0.25

    eta_pair = eta_n0(m / 2.0, r / 2.0, delta_pair)
    eta_wall = eta_n0(m, r, delta_wall)
    # coeff_restitution: prefactor damp sqrt(m* F_ne / delta) with
    # damp = sqrt(3/2) 2 sqrt(5/6) (-ln e) / sqrt(pi^2 + ln^2 e); ours is 2 xi sqrt(3/2).
    q = 2.0 * xi / (2.0 * math.sqrt(5.0 / 6.0))       # = -ln e / sqrt(pi^2 + ln^2 e)
    restitution = math.exp(-math.pi * q / math.sqrt(1.0 - q * q))
    x_t = TSUJI_TANGENTIAL_MULTIPLIER
    return {
        "viscoelastic": {
            "pair": f"hertz/material {e:g} {eta_pair:.6g} {nu:g} damping viscoelastic "
                    f"tangential linear_nohistory 1.0 {mu:g} limit_damping",
            "wall": f"hertz/material {e:g} {eta_wall:.6g} {nu:g} damping viscoelastic "
                    f"tangential linear_nohistory 1.0 {mu:g} limit_damping",
            "about": f"eta_n0 = {eta_pair:.4g} (pairs), {eta_wall:.4g} (walls) 1/(s m): our "
                     f"damping at the bed's mean overlaps {delta_pair:.3g} m, "
                     f"{delta_wall:.3g} m; x_gamma,t = 1",
        },
        "tsuji": {
            "pair": f"hertz/material {e:g} {restitution:.8g} {nu:g} damping coeff_restitution "
                    f"tangential linear_nohistory {x_t:g} {mu:g} limit_damping",
            "wall": f"hertz/material {e:g} {restitution:.8g} {nu:g} damping coeff_restitution "
                    f"tangential linear_nohistory {x_t:g} {mu:g} limit_damping",
            "about": f"e = {restitution:.6f}, i.e. damping prefactor 2 xi sqrt(3/2) = "
                     f"{2 * xi * math.sqrt(1.5):.4f}, our law exactly; x_gamma,t = {x_t:g}",
        },
    }


def with_history(bed: Bed, laws: dict[str, dict[str, str]], tangential: str,
                 rolling: tuple[float, float, float] | None
                 ) -> tuple[Bed, dict[str, dict[str, str]]]:
    """The bed's scene and LAMMPS's laws with the tangential law ``tangential`` and, if
    given, sds rolling (k_roll, gamma_roll, mu_roll): pypack's ``material.tangential =
    "mindlin"`` is LAMMPS's ``tangential mindlin NULL x_gamma_t mu``, ``material.rolling =
    "sds"`` its ``rolling sds`` (docs/model.md §2)."""
    changes: dict[str, Any] = {"material.tangential": tangential}
    if rolling is not None:
        changes.update({"material.rolling": "sds", "material.rolling_stiffness": rolling[0],
                        "material.rolling_damping": rolling[1],
                        "material.rolling_friction": rolling[2]})
    scene = bed.scene.replace(**changes)
    mat = scene.material
    out = {}
    for name, law in laws.items():
        law = dict(law)
        for key in ("pair", "wall"):
            if tangential == "mindlin":
                law[key] = re.sub(r"tangential linear_nohistory \S+ (\S+)",
                                  rf"tangential mindlin NULL {mat.tangential_damping:g} \1",
                                  law[key])
            if rolling is not None:
                law[key] = law[key].replace(
                    " limit_damping", f" rolling sds {rolling[0]:g} {rolling[1]:g} "
                    f"{rolling[2]:g} limit_damping")
        if tangential == "mindlin":
            law["about"] = re.sub(r"x_gamma,t = \S+", f"x_gamma,t = {mat.tangential_damping:g}",
                                  law["about"])
        law["about"] += f"; tangential {tangential}" + (
            f", rolling sds {rolling}" if rolling else "")
        out[name] = law
    return Bed(bed.label, scene, bed.positions, bed.velocities, bed.spins, bed.radii), out


def write_input(path: Path, data: Path, law: dict[str, str], bed: Bed, steps: int,
                dump: Path | None) -> None:
    """A LAMMPS input that runs ``steps`` steps of the bed with the given contact law."""
    scene = bed.scene
    lateral = scene.domain.lateral
    skin = scene.dynamics.skin * float(bed.radii.max())
    wall = law["wall"]
    text = f"""# pypack peer benchmark: settled bed of example 5.3, one core
units           si
atom_style      sphere
boundary        f f f
comm_modify     vel yes
read_data       {data}
neighbor        {skin!r} bin
neigh_modify    delay 0 every 1 check yes
pair_style      granular
pair_coeff      * * {law["pair"]}
fix             integrate all nve/sphere
fix             gravity all gravity {scene.forces.gravity!r} vector 0 0 -1
fix             drag all viscous {scene.forces.drag!r}
fix             wallx all wall/gran granular {wall} xplane 0.0 {lateral[0]!r}
fix             wally all wall/gran granular {wall} yplane 0.0 {lateral[1]!r}
fix             floor all wall/gran granular {wall} zplane 0.0 NULL
timestep        {float(scene.dynamics.dt)!r}
thermo_style    custom step atoms ke
thermo          {steps}
run             {steps}
"""
    if dump is not None:
        text += f"write_dump      all custom {dump} id x y z vx vy vz modify sort id\n"
    path.write_text(text)


def run_lammps(exe: Path, env: dict[str, str], infile: Path, workdir: Path) -> dict[str, Any]:
    """Run LAMMPS once; its loop time, steps, atoms, neighbour builds and timing breakdown."""
    log = workdir / "log.lammps"
    proc = subprocess.run([str(exe), "-in", str(infile), "-log", str(log), "-screen", "none"],
                          cwd=workdir, env=env, capture_output=True, text=True, check=False)
    text = log.read_text() if log.exists() else ""
    if proc.returncode != 0 or "Loop time" not in text:
        tail = "\n".join((text or proc.stdout + proc.stderr).splitlines()[-20:])
        raise RuntimeError(f"LAMMPS failed (exit {proc.returncode}):\n{tail}")
    loop = re.search(r"Loop time of ([0-9.eE+-]+) on (\d+) procs for (\d+) steps with (\d+) atoms",
                     text)
    assert loop is not None
    seconds, procs, steps, atoms = (float(loop[1]), int(loop[2]), int(loop[3]), int(loop[4]))
    builds = re.search(r"Neighbor list builds = (\d+)", text)
    cpu_use = re.search(r"([0-9.]+)% CPU use", text)
    cpu_fraction = float(cpu_use[1]) / 100.0 if cpu_use else 1.0
    breakdown = {}
    for name in ("Pair", "Neigh", "Comm", "Output", "Modify", "Other"):
        hit = re.search(rf"^{name}\s*\|.*?\|.*?\|.*?\|.*?\|\s*([0-9.]+)\s*$", text, re.M)
        if hit:
            breakdown[name] = float(hit[1])
    return {"seconds": seconds, "procs": procs, "steps": steps, "atoms": atoms,
            "mps": atoms * steps / seconds / 1e6,
            "cpu_mps": atoms * steps / (seconds * cpu_fraction) / 1e6,
            "rebuilds": int(builds[1]) if builds else None, "breakdown_pct": breakdown}


def run_pypack(bed: Bed, steps: int) -> tuple[dict[str, Any], pypack.State]:
    """pypack on the same bed and steps, one thread."""
    scene = bed.scene
    cpu0 = time.process_time()
    state = pypack.simulate(bed.positions, bed.velocities, bed.radii, scene,
                            steps * float(scene.dynamics.dt), spins=bed.spins, threads=1)
    cpu = time.process_time() - cpu0
    info = state.info
    return {"seconds": info["wall_time_s"], "steps": info["steps"], "atoms": bed.n,
            "mps": info["particle_steps"] / info["wall_time_s"] / 1e6,
            "cpu_mps": info["particle_steps"] / cpu / 1e6,
            "rebuilds": info["rebuilds"]}, state


def compare_states(state: pypack.State, dump: Path, bed: Bed) -> str:
    """How far the two codes' final states are apart, against how far the bed moved."""
    rows = np.loadtxt(dump, skiprows=9)
    rows = rows[np.argsort(rows[:, 0])]
    xl = rows[:, 1:4]
    moved_p = np.linalg.norm(state.positions - bed.positions, axis=1)
    moved_l = np.linalg.norm(xl - bed.positions, axis=1)
    apart = np.linalg.norm(state.positions - xl, axis=1)
    r = float(bed.radii[0])
    ke_p = 0.5 * float(np.sum(masses(bed.radii, bed.scene.particles.density)
                              * np.sum(state.velocities**2, axis=1)))
    ke_l = 0.5 * float(np.sum(masses(bed.radii, bed.scene.particles.density)
                              * np.sum(rows[:, 4:7] ** 2, axis=1)))
    return (f"mean displacement over the run: pypack {moved_p.mean() / r:.2e} r, LAMMPS "
            f"{moved_l.mean() / r:.2e} r; mean distance between the two final states "
            f"{apart.mean() / r:.2e} r (median {np.median(apart) / r:.2e} r); "
            f"translational KE at the end: pypack {ke_p:.3e} J, LAMMPS {ke_l:.3e} J")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--steps", type=int, default=2000, help="steps per run (2000)")
    parser.add_argument("--repeats", type=int, default=5, help="runs per code (5)")
    parser.add_argument("--laws", default="viscoelastic,tsuji",
                        help="LAMMPS contact laws to run (viscoelastic,tsuji)")
    parser.add_argument("--seed", type=int, default=2016, help="seed of the bed (2016)")
    parser.add_argument("--bed", choices=("settled", "falling"), default="settled",
                        help="settled: the dense bed (default); falling: its start, a "
                             "jittered lattice at rest, few contacts")
    parser.add_argument("--keep", type=Path, help="keep the LAMMPS inputs and logs here")
    parser.add_argument("--tangential", choices=("sliding", "mindlin"), default="sliding",
                        help="tangential law of both codes (default: the paper's sliding)")
    parser.add_argument("--rolling", type=float, nargs=3, metavar=("K", "GAMMA", "MU"),
                        help="sds rolling resistance in both codes: k_roll N/m, "
                             "gamma_roll N s/m, mu_roll")
    args = parser.parse_args(argv)
    exe, env = lammps_executable()
    t0 = time.perf_counter()
    print("building the settled bed of example 5.3 ...", file=sys.stderr, flush=True)
    bed = build_bed(3, seed=args.seed)
    laws = contact_laws(bed)                  # damping matched on the settled bed
    if args.tangential != "sliding" or args.rolling:
        bed, laws = with_history(bed, laws, args.tangential,
                                 tuple(args.rolling) if args.rolling else None)
    if args.bed == "falling":
        start = lattice_gas(bed.scene.domain.lateral, bed.n, float(bed.radii[0]),
                            np.random.default_rng(args.seed))
        bed = Bed(f"{bed.n} spheres falling from a lattice", bed.scene, start,
                  np.zeros_like(start), np.zeros_like(start), bed.radii)
    contacts = contacts_per_particle(bed.positions, bed.radii)
    print(f"  {bed.label} in {time.perf_counter() - t0:.1f} s, {contacts:.2f} contacts "
          "per sphere", file=sys.stderr)
    names = [s for s in args.laws.split(",") if s]
    work = args.keep or Path(tempfile.mkdtemp(prefix="pypack-lammps-"))
    work.mkdir(parents=True, exist_ok=True)
    data = work / "bed.data"
    top = float(np.max(bed.positions[:, 2] + bed.radii)) + 0.5
    write_lammps_data(data, bed.positions, bed.radii, bed.scene.domain.lateral,
                      density=bed.scene.particles.density, velocities=bed.velocities,
                      spins=bed.spins, height=top,
                      title=f"pypack settled bed of example 5.3: {bed.label}")
    for name in names:
        write_input(work / f"in.{name}", data, laws[name], bed, args.steps, None)
        write_input(work / f"in.{name}.dump", data, laws[name], bed, args.steps,
                    work / f"final.{name}.txt")

    results: dict[str, list[dict[str, Any]]] = {"pypack": [], **{n: [] for n in names}}
    for rep in range(args.repeats):
        res, _ = run_pypack(bed, args.steps)
        results["pypack"].append(res)
        line = f"  [{rep + 1}/{args.repeats}] pypack {res['mps']:.2f} M/s"
        for name in names:
            out = run_lammps(exe, env, work / f"in.{name}", work)
            results[name].append(out)
            line += f", LAMMPS {name} {out['mps']:.2f} M/s"
        print(line, file=sys.stderr, flush=True)

    # one more run of each, only to compare the final states (not timed)
    _, state = run_pypack(bed, args.steps)
    checks = {}
    for name in names:
        run_lammps(exe, env, work / f"in.{name}.dump", work)
        checks[name] = compare_states(state, work / f"final.{name}.txt", bed)

    med = {k: statistics.median(r["mps"] for r in v) for k, v in results.items()}
    cpu_med = {k: statistics.median(r["cpu_mps"] for r in v) for k, v in results.items()}
    print(f"Machine: {format_machine()}")
    print(f"pypack {pypack.__version__}, LAMMPS 22 Jul 2025 - Update 4 (pip lammps "
          f"2025.7.22.4.0), one core each; {bed.label}, {args.steps} steps, "
          f"median of {args.repeats} alternating runs; {contacts:.2f} contacts per "
          "sphere at the start\n")
    print("| code | contact law | M particle-steps/s (median) | runs | neighbour builds "
          "| pypack / this | per CPU-s (M) | pypack / this, CPU |")
    print("|---|---|---|---|---|---|---|---|")
    for key, runs in results.items():
        mat = bed.scene.material
        law = (f"Hertz + Wellmann-Wriggers, tangential {mat.tangential}, rolling "
               f"{mat.rolling} (docs/model.md §2)") if key == "pypack" else laws[key]["pair"]
        speeds = ", ".join(f"{r['mps']:.2f}" for r in runs)
        print(f"| {'pypack' if key == 'pypack' else 'LAMMPS ' + key} | {law} | {med[key]:.2f} "
              f"| {speeds} | {runs[0]['rebuilds']} | {med['pypack'] / med[key]:.2f} "
              f"| {cpu_med[key]:.2f} | {cpu_med['pypack'] / cpu_med[key]:.2f} |")
    print("\nM particle-steps/s per second of wall time; \"per CPU-s\" per second of CPU time "
          "(LAMMPS: its loop time times its \"% CPU use\"), which other jobs on the machine "
          "disturb less.\n")
    for name in names:
        bd = statistics.median(r["breakdown_pct"].get("Pair", float("nan"))
                               for r in results[name])
        parts = ", ".join(f"{k} {v:.1f} %" for k, v in results[name][0]["breakdown_pct"].items())
        print(f"- LAMMPS {name}: {laws[name]['about']}. Time split (first run): {parts} "
              f"(Pair median {bd:.1f} %).")
        print(f"  Same physics? {checks[name]}")
    print(f"\nLAMMPS inputs and logs: {work}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
