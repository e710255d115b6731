"""Throughput of the compiled core: particle-steps per second on settled dense beds.

``pypack bench`` (and ``python -m pypack.bench.benchmark``) builds, in memory and without RSA
(:func:`pypack.bench.beds.build_bed`),

- the 3D bed of the paper's example 5.3: about 8 000 spheres, r = 0.02 m, in a
  1 m x 1 m box, about 0.45 m deep;
- the 2D bed of example 5.1: about 1 300 discs, r = 0.01 m, in L = 1 m;

and times fixed numbers of steps of :func:`pypack.simulate` on them: 1 and 2 threads
with rotations on and off, the cost of each physics term on the 3D bed, and the cost
per particle-step of 3D beds of 1e3, 8e3 and 1e5 spheres (the floor grows, the depth
and the recipe stay, so the bed structure is the same; the cost must stay flat, O(N)).
The beds have 4.6 to 5.2 contacts per sphere, a few surface spheres still rolling.
Nothing is cached on disk.

Every figure is the median of ``repeats`` runs, and the runs of all cases are
interleaved (case A, B, C, A, B, C, ...), so that a machine that slows down or speeds up
during the benchmark shifts all cases alike. Ratios are taken against a baseline
measured in the same run, because absolute speeds of a shared machine are noisy. Each
run also gives its speed per second of process CPU time, which other processes on the
machine disturb much less (with 2 threads it is the speed per core); whether omitting a
physics term makes a run faster is judged on it. With more threads than idle cores,
OpenMP waits at every step for a descheduled thread: quote 2-thread figures only from an
idle machine (the table's first line gives the load average).
"""

from __future__ import annotations

import argparse
import math
import statistics
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from ..analysis.contacts import contacts_per_particle
from ..native.settle import simulate
from ..scene.container import Scene
from .beds import AREAL_COUNT_3D, Bed, build_bed
from .machine import format_machine, machine_info

__all__ = ["format_machine", "format_table", "machine_info", "main", "run_bench",
           "scaling_sizes", "time_run"]

#: Near-field term of the cost table: a weak attraction alpha1 / d^2 (about 1e-3 of the
#: weight at contact) with a cut-off of 2.5 radii.
NEARFIELD_ALPHA1 = 1.0e-7
NEARFIELD_BETA1 = 2.0
NEARFIELD_CUTOFF_RADII = 2.5


def time_run(bed: Bed, scene: Scene, steps: int, threads: int = 1) -> dict[str, Any]:
    """Time ``steps`` steps of :func:`pypack.simulate` from the bed's state (one run).

    Returns
    -------
    dict
        ``wall_time_s`` (the compiled call only), ``cpu_time_s`` (CPU time of the process
        over the whole call, all threads), ``particle_steps``, ``rebuilds``, ``mps``
        (million particle-steps per second of wall time) and ``cpu_mps`` (per second of
        CPU time: insensitive to other processes taking the cores away, and with several
        threads the throughput per core).
    """
    dt = float(scene.dynamics.dt)
    cpu0 = time.process_time()
    state = simulate(bed.positions, bed.velocities, bed.radii, scene, steps * dt,
                     spins=bed.spins, threads=threads)
    cpu = time.process_time() - cpu0
    info = state.info
    return {"wall_time_s": info["wall_time_s"], "cpu_time_s": cpu,
            "particle_steps": info["particle_steps"], "rebuilds": info["rebuilds"],
            "mps": info["particle_steps"] / info["wall_time_s"] / 1e6,
            "cpu_mps": info["particle_steps"] / cpu / 1e6}


@dataclass(frozen=True)
class _Case:
    """One timed configuration."""

    key: str
    bed: Bed
    scene: Scene
    steps: int
    threads: int


def _median_runs(cases: Sequence[_Case], repeats: int,
                 progress: bool) -> dict[str, list[dict[str, Any]]]:
    """Run all cases ``repeats`` times, interleaved; the runs of each case by key."""
    runs: dict[str, list[dict[str, Any]]] = {c.key: [] for c in cases}
    for rep in range(repeats):
        for case in cases:
            runs[case.key].append(time_run(case.bed, case.scene, case.steps, case.threads))
            if progress:
                last = runs[case.key][-1]
                print(f"  [{rep + 1}/{repeats}] {case.key:<24} {last['mps']:7.2f} M/s",
                      file=sys.stderr, flush=True)
    return runs


def _row(group: str, case: str, c: _Case, runs: list[dict[str, Any]],
         base: float | None, contacts: dict[int, float], note: str = "") -> dict[str, Any]:
    speeds = [r["mps"] for r in runs]
    mps = statistics.median(speeds)
    return {
        "group": group, "case": case, "dim": c.bed.dim, "n": c.bed.n, "steps": c.steps,
        "threads": c.threads, "mps": mps, "ns_per_particle_step": 1e3 / mps,
        "ratio": mps / base if base else 1.0, "runs_mps": speeds,
        "cpu_mps": statistics.median(r["cpu_mps"] for r in runs),
        "rebuilds": int(statistics.median(r["rebuilds"] for r in runs)),
        "contacts": contacts[id(c.bed)], "note": note,
    }


def scaling_sizes(quick: bool) -> tuple[int, ...]:
    """Particles of the scaling beds (the 8 000-sphere bed of example 5.3 is one)."""
    return (1000, 3000, 8000) if quick else (1000, 8000, 100_000)


def run_bench(quick: bool = False, repeats: int = 3, progress: bool = False) -> list[dict]:
    """Measure the core's throughput on settled beds (see the module docstring).

    Parameters
    ----------
    quick : bool
        Fewer steps and smaller scaling beds (about 30 s instead of a few minutes).
    repeats : int
        Runs per case; each figure is their median.
    progress : bool
        Print what is being built and each run to stderr.

    Returns
    -------
    list of dict
        One row per figure: ``group`` ("3D bed", "2D bed", "physics", "scaling"),
        ``case``, ``dim``, ``n``, ``steps``, ``threads``, ``mps`` (million
        particle-steps per second of wall time, median), ``cpu_mps`` (the same per second
        of process CPU time, median), ``ns_per_particle_step``, ``ratio`` (wall speed
        against the group's baseline, its first row; in "scaling" the cost per
        particle-step against the smallest bed's, 1 = flat), ``runs_mps`` (every run),
        ``rebuilds`` (neighbour-list builds per run, median), ``contacts`` (contacts per
        particle of the bed) and ``note``.
    """
    if repeats < 1:
        raise ValueError(f"repeats must be >= 1, got {repeats}")
    t0 = time.perf_counter()

    def say(msg: str) -> None:
        if progress:
            print(msg, file=sys.stderr, flush=True)

    load = machine_info()["load_average"]
    if load is not None and load > 0.5:
        say(f"note: the 1-minute load average is {load:.2f} before the benchmark; other "
            "processes compete for the cores and the figures (2 threads most) will suffer")
    steps3, steps2 = (300, 1000) if quick else (2000, 5000)
    say("building the 3D bed of example 5.3 ...")
    bed3 = build_bed(3)
    say(f"  {bed3.label}, {time.perf_counter() - t0:.1f} s")
    say("building the 2D bed of example 5.1 ...")
    bed2 = build_bed(2)
    say(f"  {bed2.label}, {time.perf_counter() - t0:.1f} s")
    scaling: list[Bed] = []
    for n in scaling_sizes(quick):
        if n == bed3.n:
            scaling.append(bed3)
            continue
        say(f"building a 3D bed of {n} spheres ...")
        scaling.append(build_bed(3, lateral=math.sqrt(n / AREAL_COUNT_3D), n=n))
        say(f"  {time.perf_counter() - t0:.1f} s")
    contacts = {id(b): contacts_per_particle(b.positions, b.radii)
                for b in (bed3, bed2, *scaling)}

    s3, s2 = bed3.scene, bed2.scene
    r3 = bed3.scene.particles.radius
    norot3 = s3.replace(**{"dynamics.rotations": False})
    norot2 = s2.replace(**{"dynamics.rotations": False})
    cases = [
        _Case("3d-rot-1", bed3, s3, steps3, 1), _Case("3d-norot-1", bed3, norot3, steps3, 1),
        _Case("3d-rot-2", bed3, s3, steps3, 2), _Case("3d-norot-2", bed3, norot3, steps3, 2),
        _Case("3d-mu0-1", bed3, s3.replace(**{"material.friction": 0.0}), steps3, 1),
        _Case("3d-nodrag-1", bed3, s3.replace(**{"forces.drag": 0.0}), steps3, 1),
        _Case("3d-near-1", bed3, s3.replace(**{
            "forces.nearfield": {"alpha1": NEARFIELD_ALPHA1, "beta1": NEARFIELD_BETA1,
                                 "cutoff": NEARFIELD_CUTOFF_RADII * r3}}), steps3, 1),
        _Case("2d-rot-1", bed2, s2, steps2, 1), _Case("2d-norot-1", bed2, norot2, steps2, 1),
        _Case("2d-rot-2", bed2, s2, steps2, 2), _Case("2d-norot-2", bed2, norot2, steps2, 2),
    ]
    budget = 2.4e6 if quick else 5.0e7      # particle-steps per run of a scaling bed
    scale_keys = []
    for b in scaling:
        if b is bed3:
            scale_keys.append("3d-rot-1")
            continue
        steps = int(min(2000 if quick else 5000, max(300 if quick else 500, budget / b.n)))
        cases.append(_Case(f"scale-{b.n}", b, b.scene, steps, 1))
        scale_keys.append(f"scale-{b.n}")
    say(f"timing {len(cases)} cases x {repeats} runs ...")
    runs = _median_runs(cases, repeats, progress)
    by_key = {c.key: c for c in cases}

    def speed(key: str) -> float:
        return statistics.median(r["mps"] for r in runs[key])

    rows: list[dict[str, Any]] = []
    for dim in (3, 2):
        group = f"{dim}D bed"
        base = speed(f"{dim}d-rot-1")
        for key, case in ((f"{dim}d-rot-1", "rotations on, 1 thread"),
                          (f"{dim}d-norot-1", "rotations off, 1 thread"),
                          (f"{dim}d-rot-2", "rotations on, 2 threads"),
                          (f"{dim}d-norot-2", "rotations off, 2 threads")):
            rows.append(_row(group, case, by_key[key], runs[key], base, contacts))
    base = speed("3d-rot-1")
    base_cpu = statistics.median(r["cpu_mps"] for r in runs["3d-rot-1"])
    near = (f"alpha1 = {NEARFIELD_ALPHA1:g}, beta1 = {NEARFIELD_BETA1:g}, "
            f"cutoff = {NEARFIELD_CUTOFF_RADII:g} r")
    for key, case, omits in (("3d-rot-1", "all on (rotations, friction, drag)", None),
                             ("3d-mu0-1", "friction off (mu = 0)", True),
                             ("3d-nodrag-1", "drag off", True),
                             ("3d-norot-1", "rotations off", True),
                             ("3d-near-1", "near-field on", False)):
        row = _row("physics", case, by_key[key], runs[key], base, contacts)
        cpu_ratio = row["cpu_mps"] / base_cpu
        if omits is True:       # judged on CPU time, which other processes disturb less
            verdict = "faster" if cpu_ratio > 1.0 else "NOT faster"
            row["note"] = f"{verdict}: x{cpu_ratio:.2f} per CPU-s"
        elif omits is False:
            row["note"] = f"{near}; costs {1.0 / cpu_ratio - 1.0:+.0%} per CPU-s"
        rows.append(row)
    base_ns = None
    for b, key in zip(scaling, scale_keys, strict=True):
        row = _row("scaling", "3D bed, rotations on, 1 thread", by_key[key], runs[key], None,
                   contacts,
                   note=f"{b.scene.domain.length:.2f} m x {b.scene.domain.width:.2f} m")
        base_ns = base_ns or row["ns_per_particle_step"]
        row["ratio"] = row["ns_per_particle_step"] / base_ns
        rows.append(row)
    say(f"benchmark done in {time.perf_counter() - t0:.1f} s")
    return rows


def format_table(rows: Sequence[dict[str, Any]], machine: dict[str, Any] | None = None,
                 *, with_machine: bool = True) -> str:
    """The rows of :func:`run_bench` as a markdown table, under a line naming the machine.

    The speeds are per second of wall time (median of the runs, every run listed); the
    ratio column is the speed against the first row of each group, in the scaling group
    the cost per particle-step against the smallest bed's (flat = 1.00); "per CPU-s" is
    the median speed per second of process CPU time (all threads), which other processes
    on the machine disturb much less.

    Parameters
    ----------
    rows : sequence of dict
        From :func:`run_bench`.
    machine : dict, optional
        From :func:`machine_info`; this machine's by default.
    with_machine : bool
        Start with the line ``Machine: ...``.
    """
    lines = [f"Machine: {format_machine(machine)}", ""] if with_machine else []
    head = ("| group | case | N | steps | threads | M particle-steps/s | ns / particle-step "
            "| ratio | runs (M/s) | per CPU-s (M) | rebuilds | contacts / particle | note |")
    lines += [head, "|" + "---|" * 13]
    for r in rows:
        runs = ", ".join(f"{s:.2f}" for s in r["runs_mps"])
        lines.append(
            f"| {r['group']} | {r['case']} | {r['n']} | {r['steps']} | {r['threads']} "
            f"| {r['mps']:.2f} | {r['ns_per_particle_step']:.0f} | {r['ratio']:.2f} "
            f"| {runs} | {r['cpu_mps']:.2f} | {r['rebuilds']} | {r['contacts']:.2f} "
            f"| {r['note']} |")
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> int:
    """Command line: ``python -m pypack.bench.benchmark [--quick] [--repeats N]``."""
    parser = argparse.ArgumentParser(
        prog="pypack bench", description="Throughput of the compiled core, particle-steps/s.")
    parser.add_argument("--quick", action="store_true",
                        help="fewer steps and smaller scaling beds (about 30 s)")
    parser.add_argument("--repeats", type=int, default=3, help="runs per case (median)")
    parser.add_argument("--quiet", action="store_true", help="no progress on stderr")
    args = parser.parse_args(argv)
    t0 = time.perf_counter()
    rows = run_bench(quick=args.quick, repeats=args.repeats, progress=not args.quiet)
    print(f"pypack bench{' --quick' if args.quick else ''}, median of {args.repeats} runs, "
          f"{time.perf_counter() - t0:.0f} s in all\n")
    print(format_table(rows))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
