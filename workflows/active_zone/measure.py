"""Measurements for an "active zone" and an early end of the settling stages.

Each pack is made by :func:`pypack.generate` itself (the paper's example as given, the
seed), with an ``on_stage`` hook that measures every stage from the
:class:`~pypack.packing.records.StageState` it is handed: the stage started from the
previous stage's state with the new layer (``placed``) appended at rest, and ended at
the state handed over. Per stage it records:

(a) for every particle present before the new layer: its depth below the bed top before
    the placement, (top - z) / (2 r_max), its displacement over the stage in units of
    2 r_max, and its speed at the end of the stage;
(b) for every contact (pairs and walls) touching at the start or at the end of the stage:
    the elastic Hertz normal force (4/3) E* sqrt(r*) delta^1.5 at both times, in units of
    the mean particle weight m g, and the depth of the pair's midpoint;
(c) at every chunk time t = settle_time / chunks, 2 settle_time / chunks, ...: KE / (N m g
    d), the max and percentiles of the displacement from t to the end of the stage (units
    of 2 r_max), the contacts per particle and the largest speed. generate() runs a stage
    as one call, so the hook replays the stage from its start state as ``--chunks`` calls
    of :func:`pypack.simulate` (velocities and spins passed on) and takes these from the
    replay, its own end included; the replay is a measurement and does not touch the pack.

After the last stage the finished bed gets one more stage without a new layer (the
"tail"), to measure how much it keeps moving on its own; phi is the pack's.

    python workflows/active_zone/measure.py            # all four examples, both rotations
    python workflows/active_zone/measure.py --quick    # 2D, 3 layers, to a temporary folder

Each run writes ``raw/<example>_<rotations>.npz`` as soon as it is done; then (or with
``--summarize-only``) zone_report.py builds the CSVs, summary.md and figures. README.md.
"""

from __future__ import annotations

import argparse
import json
import math
import platform
import sys
import tempfile
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from zone_report import summarize
from zone_stats import DEEP

import pypack
from pypack.analysis.contacts import contacts_per_particle, touching_pairs
from pypack.analysis.density import packing_density
from pypack.bench.tables import command_line
from pypack.packing.generate import energy_scale
from pypack.packing.records import StageState
from pypack.scene.paper import example_scene
from pypack.scene.physics import effective_moduli, masses, time_step

HERE = Path(__file__).resolve().parent
EXAMPLES = ("5.1", "5.2", "5.3", "5.4")


@dataclass(frozen=True)
class RunSpec:
    """One run: a paper example with rotations on or off."""

    example: str
    rotations: bool
    seed: int
    chunks: int
    max_layers: int | None
    tail: bool = True

    @property
    def key(self) -> str:
        return f"{self.example}_{'on' if self.rotations else 'off'}"


# ---- Contacts and forces

def scene_for(spec: RunSpec) -> pypack.Scene:
    """The paper's example, rotations as the run asks."""
    return example_scene(spec.example).replace(**{"dynamics.rotations": spec.rotations})


def weight(radii: np.ndarray, scene: pypack.Scene) -> float:
    """Mean particle weight m g, N."""
    return float(np.mean(masses(radii, scene.particles.density))) * scene.forces.gravity


def speeds(velocities: np.ndarray) -> np.ndarray:
    return np.linalg.norm(velocities, axis=1)


def wall_overlaps(positions: np.ndarray, radii: np.ndarray,
                  scene: pypack.Scene) -> np.ndarray:
    """(N, n_walls) overlaps with the walls of a box, m: x=0, x=L, (y=0, y=B,) floor."""
    dom = scene.domain
    cols = [positions[:, 0], dom.length - positions[:, 0]]
    if dom.dimension == 3:
        cols += [positions[:, 1], dom.width - positions[:, 1]]
    cols.append(positions[:, -1])
    return radii[:, None] - np.column_stack(cols)


def contact_keys(positions: np.ndarray, radii: np.ndarray, scene: pypack.Scene,
                 base: int) -> np.ndarray:
    """Keys i * base + j of the touching pairs (j < N) and walls (j = N + wall)."""
    n = radii.size
    pairs = touching_pairs(positions, radii)
    keys = [pairs[:, 0].astype(np.int64) * base + pairs[:, 1]]
    wi, ww = np.nonzero(wall_overlaps(positions, radii, scene) >= 0.0)
    keys.append(wi.astype(np.int64) * base + n + ww)
    return np.concatenate(keys)


def hertz_forces(keys: np.ndarray, positions: np.ndarray, radii: np.ndarray,
                 scene: pypack.Scene, base: int) -> np.ndarray:
    """Elastic Hertz normal force (4/3) E* sqrt(r*) delta^1.5 of each contact key, N."""
    e_pp, e_w = effective_moduli(scene)
    n = radii.size
    i, j = keys // base, keys % base
    force = np.zeros(keys.size)
    pp = j < n
    ip, jp = i[pp], j[pp]
    gap = np.linalg.norm(positions[jp] - positions[ip], axis=1)
    delta = np.clip(radii[ip] + radii[jp] - gap, 0.0, None)
    rstar = radii[ip] * radii[jp] / (radii[ip] + radii[jp])
    force[pp] = (4.0 / 3.0) * e_pp * np.sqrt(rstar) * delta**1.5
    iw, ww = i[~pp], j[~pp] - n
    delta_w = np.clip(wall_overlaps(positions[iw], radii[iw], scene)[np.arange(iw.size), ww],
                      0.0, None)
    force[~pp] = (4.0 / 3.0) * e_w * np.sqrt(radii[iw]) * delta_w**1.5
    return force


def contact_depths(keys: np.ndarray, positions: np.ndarray, radii: np.ndarray,
                   top: float, unit: float, base: int) -> np.ndarray:
    """Depth of each contact below ``top`` in units ``unit``: the pair's midpoint, or
    the particle's centre for a wall contact."""
    n = radii.size
    i, j = keys // base, keys % base
    z = positions[:, -1]
    mid = np.where(j < n, 0.5 * (z[i] + z[np.minimum(j, n - 1)]), z[i])
    return (top - mid) / unit


# ---- A stage in chunks (the replay of (c), and the tail)

@dataclass
class Chunked:
    """A stage run as ``chunks`` calls of simulate: the positions at t = 0 and after
    each chunk, the end state, the KE samples of the whole stage, and the KE and the
    largest speed at the end of each chunk."""

    snapshots: list[np.ndarray]
    velocities: np.ndarray
    spins: np.ndarray | None
    ke_samples: np.ndarray
    ke_ends: list[float]
    vmax: list[float]


def run_chunked(positions: np.ndarray, velocities: np.ndarray, spins: np.ndarray | None,
                radii: np.ndarray, scene: pypack.Scene, chunks: int) -> Chunked:
    duration = scene.dynamics.settle_time / chunks
    out = Chunked([positions], velocities, spins, np.zeros(0), [], [])
    samples = []
    for _ in range(chunks):
        state = pypack.simulate(positions, velocities, radii, scene, duration, spins=spins)
        positions, velocities, spins = state.positions, state.velocities, state.spins
        ke = state.info["kinetic_energy"]
        samples.append(ke)
        out.ke_ends.append(float(ke[-1]) if ke.size else 0.0)
        out.snapshots.append(positions)
        out.vmax.append(float(speeds(velocities).max()))
    out.velocities, out.spins, out.ke_samples = velocities, spins, np.concatenate(samples)
    return out


# ---- The hook: (a), (b), (c) of every stage of generate()

SETTLE_KEYS = ("stage", "t", "ke_ratio", "rem_max", "rem_p999", "rem_p99", "rem_median",
               "rem_old_max", "rem_old_p99", "rem_deep_max", "rem_deep_p99", "contacts",
               "max_speed", "n")


class Recorder:
    """``on_stage`` of :func:`pypack.generate`: measures each stage (stages are counted
    from 1 in the records) and keeps the last state; ``enough`` is its ``should_stop``
    (``max_layers`` stages recorded)."""

    def __init__(self, spec: RunSpec, scene: pypack.Scene, log: bool = True) -> None:
        self.spec, self.scene, self.log = spec, scene, log
        self.last: StageState | None = None
        self.prof: dict[str, list[np.ndarray]] = {k: [] for k in
                                                  ("stage", "depth", "disp", "dz", "speed")}
        self.forces: dict[str, list[np.ndarray]] = {
            k: [] for k in ("stage", "depth", "f0", "f1", "wall", "old")}
        self.settle: dict[str, list[float]] = {k: [] for k in SETTLE_KEYS}
        self.stages: dict[str, list[float]] = {k: [] for k in
                                               ("stage", "n", "added", "top_before", "height",
                                                "bed_depth", "ke_ratio_end", "wall_s")}
        self.ke_series: list[np.ndarray] = []
        self.core_s = self.replay_s = 0.0
        self.steps = 0
        self.overlap = 0.0

    def enough(self) -> bool:
        done = self.last.stage + 1 if self.last is not None else 0
        return self.spec.max_layers is not None and done >= self.spec.max_layers

    def start_state(self, s: StageState) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
        """Positions, velocities and spins the stage started from."""
        prev, dim = self.last, s.positions.shape[1]
        x0 = prev.positions if prev is not None else np.zeros((0, dim))
        v0 = prev.velocities if prev is not None else np.zeros((0, dim))
        start = np.vstack([x0, s.placed])
        velocities = np.vstack([v0, np.zeros_like(s.placed)])
        spins = None
        if s.spins is not None:
            w0 = prev.spins if prev is not None else np.zeros((0,) + s.spins.shape[1:])
            spins = np.concatenate([w0, np.zeros((s.added,) + s.spins.shape[1:])])
        return start, velocities, spins

    def __call__(self, s: StageState) -> None:
        scene, stage = self.scene, s.stage + 1
        n_old = s.n_particles - s.added
        radii, end = s.radii, s.positions
        start, v_start, w_start = self.start_state(s)
        unit = 2.0 * float(radii.max())
        top_before = s.top_before
        scale = energy_scale(radii, scene)
        self.core_s += s.core_wall_time
        self.steps += s.steps
        self.overlap = max(self.overlap, s.max_overlap)
        if n_old > 0:
            self.measure_old(stage, start, end, s.velocities, radii, n_old, top_before, unit)
        # (c): the stage replayed in chunks from its start state
        t0 = time.perf_counter()
        rep = run_chunked(start, v_start, w_start, radii, scene, self.spec.chunks)
        self.replay_s += time.perf_counter() - t0
        deep = (top_before - start[:n_old, -1]) / unit > DEEP
        ke_prev = self.last.kinetic_energy if self.last is not None else 0.0
        ke_times = [ke_prev] + rep.ke_ends        # t = 0: the new particles are at rest
        v0 = float(speeds(v_start).max()) if radii.size else 0.0
        vmax_times = [v0] + rep.vmax
        rep_end = rep.snapshots[-1]
        for c, snap in enumerate(rep.snapshots):
            rem = np.linalg.norm(rep_end - snap, axis=1) / unit
            row = {"stage": stage, "t": c * scene.dynamics.settle_time / self.spec.chunks,
                   "ke_ratio": ke_times[c] / scale, "rem_max": float(rem.max()),
                   "rem_p999": float(np.percentile(rem, 99.9)),
                   "rem_p99": float(np.percentile(rem, 99)),
                   "rem_median": float(np.median(rem)),
                   "contacts": contacts_per_particle(snap, radii, scene.domain),
                   "max_speed": vmax_times[c], "n": radii.size}
            for name, sel in (("old", rem[:n_old]), ("deep", rem[:n_old][deep])):
                row[f"rem_{name}_max"] = float(sel.max()) if sel.size else 0.0
                row[f"rem_{name}_p99"] = float(np.percentile(sel, 99)) if sel.size else 0.0
            for k in SETTLE_KEYS:
                self.settle[k].append(row[k])
        self.ke_series.append(rep.ke_samples / scale)
        for k, v in (("stage", stage), ("n", radii.size), ("added", s.added),
                     ("top_before", top_before), ("height", s.height),
                     ("bed_depth", top_before / unit),
                     ("ke_ratio_end", s.kinetic_energy / scale), ("wall_s", s.wall_time)):
            self.stages[k].append(v)
        self.last = s
        if self.log:
            dmax = float(self.prof["disp"][-1].max()) if n_old else float("nan")
            print(f"  {self.spec.key} stage {stage:2d}: N={radii.size:5d} height="
                  f"{s.height:.4f} m KE/NmgD(end)={s.kinetic_energy / scale:.2e} max disp "
                  f"old={dmax:.3g} {s.wall_time:.1f} s (+ replay)", flush=True)

    def measure_old(self, stage: int, start: np.ndarray, end: np.ndarray,
                    velocities: np.ndarray, radii: np.ndarray, n_old: int,
                    top_before: float, unit: float) -> None:
        """(a) and (b) of a stage k >= 2, from generate's own start and end states."""
        scene = self.scene
        mg = weight(radii, scene)
        prof = self.prof
        prof["stage"].append(np.full(n_old, stage))
        prof["depth"].append((top_before - start[:n_old, -1]) / unit)
        prof["disp"].append(np.linalg.norm(end[:n_old] - start[:n_old], axis=1) / unit)
        prof["dz"].append((end[:n_old, -1] - start[:n_old, -1]) / unit)
        prof["speed"].append(speeds(velocities[:n_old]))
        base = radii.size + 8
        keys = np.union1d(contact_keys(start, radii, scene, base),
                          contact_keys(end, radii, scene, base))
        i, j = keys // base, keys % base
        forces = self.forces
        forces["stage"].append(np.full(keys.size, stage))
        forces["depth"].append(contact_depths(keys, start, radii, top_before, unit, base))
        forces["f0"].append(hertz_forces(keys, start, radii, scene, base) / mg)
        forces["f1"].append(hertz_forces(keys, end, radii, scene, base) / mg)
        forces["wall"].append(j >= radii.size)
        forces["old"].append((i < n_old) & ((j < n_old) | (j >= radii.size)))

    def arrays(self) -> dict[str, np.ndarray]:
        """The records as the arrays of a raw file."""
        out: dict[str, np.ndarray] = {}
        for k, v in self.prof.items():
            cat = np.concatenate(v) if v else np.zeros(0)
            out[f"a_{k}"] = cat.astype(np.int16 if k == "stage" else np.float32)
        for k, v in self.forces.items():
            cat = np.concatenate(v) if v else np.zeros(0)
            out[f"b_{k}"] = cat.astype(bool if k in ("wall", "old") else
                                       np.int16 if k == "stage" else np.float32)
        for k, v in self.settle.items():
            out[f"c_{k}"] = np.asarray(v, dtype=np.float64)
        for k, v in self.stages.items():
            out[f"s_{k}"] = np.asarray(v, dtype=np.float64)
        out["ke_series"] = np.stack(self.ke_series).astype(np.float32)
        return out


# ---- One run

def run(spec: RunSpec, log: bool = True) -> dict[str, np.ndarray]:
    """One pack of :func:`pypack.generate` with the measuring hook; all measured arrays."""
    scene = scene_for(spec)
    rec = Recorder(spec, scene, log)
    t0 = time.perf_counter()
    try:
        pack = pypack.generate(scene, seed=spec.seed, yes=True, on_stage=rec,
                               should_stop=rec.enough)
    except pypack.RunInterrupted:            # --max-layers reached: a partial bed
        pack = None
    wall = time.perf_counter() - t0
    last = rec.last
    assert last is not None
    phi = pack.phi if pack is not None else packing_density(last.positions, last.radii, scene)
    out = rec.arrays()
    if spec.tail:
        out.update(settle_tail(last, scene, spec.chunks))
    out.update({"f_positions": np.array(last.positions), "f_velocities":
                np.array(last.velocities), "f_radii": np.array(last.radii)})
    hd = scene.domain.height
    meta = {"example": spec.example, "rotations": spec.rotations, "seed": spec.seed,
            "chunks": spec.chunks, "n_particles": last.n_particles,
            "n_layers": last.stage + 1, "height": last.height, "height_max": last.height_max,
            "phi": phi, "wall_time_s": wall,
            "generate_wall_s": (pack.info.wall_time_s if pack is not None
                                else float(np.sum(rec.stages["wall_s"]))),
            "sim_wall_s": rec.core_s, "replay_wall_s": rec.replay_s, "steps": rec.steps,
            "max_overlap": rec.overlap, "dt": time_step(scene),
            "r_max": float(last.radii.max()), "r_mean": float(last.radii.mean()),
            "settle_time": scene.dynamics.settle_time,
            "fall_time": math.sqrt(2.0 * scene.layers.thickness / scene.forces.gravity),
            "reached_height": bool(last.height >= hd), "pypack": pypack.__version__,
            "python": platform.python_version()}
    out["meta"] = np.array(json.dumps(meta))
    return out


def settle_tail(last: StageState, scene: pypack.Scene, chunks: int) -> dict[str, np.ndarray]:
    """One more stage of settle_time after the last one, without a new layer: how far
    the finished bed still moves (not part of the pack; phi is taken before it)."""
    positions, radii = last.positions, last.radii
    unit = 2.0 * float(radii.max())
    scale = energy_scale(radii, scene)
    tail = run_chunked(positions, last.velocities, last.spins, radii, scene, chunks)
    snaps = tail.snapshots
    t = np.arange(chunks + 1) * scene.dynamics.settle_time / chunks
    since = [np.linalg.norm(x - snaps[0], axis=1) / unit for x in snaps]
    rem = [np.linalg.norm(snaps[-1] - x, axis=1) / unit for x in snaps]
    z0 = positions[:, -1]
    return {"x_t": t, "x_ke_ratio": np.array([last.kinetic_energy] + tail.ke_ends) / scale,
            "x_since_max": np.array([d.max() for d in since]),
            "x_since_p99": np.array([np.percentile(d, 99) for d in since]),
            "x_rem_max": np.array([d.max() for d in rem]),
            "x_max_speed": np.array([float(speeds(last.velocities).max())] + tail.vmax),
            "x_depth": ((last.height_max - z0) / unit).astype(np.float32),
            "x_disp": since[-1].astype(np.float32),
            "x_dz": ((snaps[-1][:, -1] - z0) / unit).astype(np.float32),
            "x_phi": np.array([packing_density(x, radii, scene) for x in snaps]),
            "x_mean_z": np.array([float(np.mean(x[:, -1])) for x in snaps]),
            "x_since_median": np.array([np.median(d) for d in since]),
            "x_ke_series": (tail.ke_samples / scale).astype(np.float32)}


# ---- Command line

def parse(argv: Sequence[str] | None = None) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--examples", nargs="+", choices=EXAMPLES, default=None,
                   help="paper examples (default: all four; --quick: 5.1 5.2)")
    p.add_argument("--rotations", nargs="+", choices=("on", "off"), default=["on", "off"])
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--chunks", type=int, default=10, help="chunks per settling stage")
    p.add_argument("--max-layers", type=int, default=None,
                   help="stop after this many layers (default: until the bed is complete; "
                        "--quick: 3)")
    p.add_argument("--no-tail", action="store_true",
                   help="skip the extra stage without a layer after the last one")
    p.add_argument("--quick", action="store_true",
                   help="a test: 2D examples only, 3 layers, output to a temporary folder")
    p.add_argument("--out", type=Path, default=None,
                   help="output folder (default: results/ here; --quick: "
                        "pypack_active_zone_quick in the temporary folder)")
    p.add_argument("--summarize-only", action="store_true",
                   help="only rebuild the CSVs, summary.md and figures from raw/*.npz")
    args = p.parse_args(argv)
    if args.examples is None:
        args.examples = ["5.1", "5.2"] if args.quick else list(EXAMPLES)
    if args.quick:
        args.examples = [e for e in args.examples if e in ("5.1", "5.2")]
        if args.max_layers is None:
            args.max_layers = 3
    if args.out is None:
        args.out = (Path(tempfile.gettempdir()) / "pypack_active_zone_quick" if args.quick
                    else HERE / "results")
    return args


def main(argv: Sequence[str] | None = None) -> None:
    args = parse(argv)
    print(f"pypack {pypack.__version__} from {Path(pypack.__file__).resolve().parent}",
          flush=True)
    command = command_line(__file__, sys.argv[1:] if argv is None else argv)
    raw = args.out / "raw"
    raw.mkdir(parents=True, exist_ok=True)
    if not args.summarize_only:
        (raw / "command.txt").write_text(command + "\n")
        for ex in args.examples:
            for rot in args.rotations:
                spec = RunSpec(ex, rot == "on", args.seed, args.chunks, args.max_layers,
                               not args.no_tail)
                print(f"run {spec.key} (seed {spec.seed})", flush=True)
                data = run(spec)
                np.savez_compressed(raw / f"{spec.key}.npz", **data)
                m = json.loads(str(data["meta"]))
                print(f"  {spec.key}: phi={m['phi']:.4f} N={m['n_particles']} "
                      f"layers={m['n_layers']} wall={m['wall_time_s']:.1f} s (generate "
                      f"{m['generate_wall_s']:.1f} s)", flush=True)
    summarize(args.out, command)


if __name__ == "__main__":
    main()
