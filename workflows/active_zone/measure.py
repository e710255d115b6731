"""Measurements for an "active zone" and an early end of the settling stages.

Reproduces the loop of :func:`pypack.generate` (RSA layer by ``LayerPlacer.place``, then
the whole bed settled for ``dynamics.settle_time``, the same random streams), but runs
every stage as ``--chunks`` calls of :func:`pypack.simulate` of settle_time / chunks each
(velocities and spins passed on), so that the state is known at t = 0.1, 0.2, ..., 1.0 s
of every stage. pypack itself is not changed. Per stage it records:

(a) for every particle present before the new layer: its depth below the bed top before
    the placement, (top - z) / (2 r_max), its displacement over the stage in units of
    2 r_max, and its speed at the end of the stage;
(b) for every contact (pairs and walls) touching at the start or at the end of the stage:
    the elastic Hertz normal force (4/3) E* sqrt(r*) delta^1.5 at both times, in units of
    the mean particle weight m g, and the depth of the pair's midpoint;
(c) at every chunk time t: KE / (N m g d), the max and 99th-percentile displacement of
    the particles from t to the end of the stage (units of 2 r_max), the contacts per
    particle and the largest speed.

Run it with the stable install of pypack, from a directory outside the checkout::

    cd /tmp && /work/exact/.venv/bin/python /work/main/workflows/active_zone/measure.py
    cd /tmp && /work/exact/.venv/bin/python /work/main/workflows/active_zone/measure.py --quick

Each run writes ``raw/<example>_<rotations>.npz`` (float32 arrays) as soon as it is
done; at the end (or with ``--summarize-only``) the CSV files, summary.md and the
figures are built from all raw files in ``--out``. See README.md.
"""

from __future__ import annotations

import argparse
import csv
import importlib
import json
import math
import platform
import sys
import time
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

import pypack
import pypack.scene.paper
from pypack.analysis.contacts import contacts_per_particle, touching_pairs
from pypack.analysis.density import max_height, packing_density
from pypack.core import rng_state, simulate
from pypack.packing.layers import LayerPlacer
from pypack.scene.physics import effective_modulus, masses, time_step

HERE = Path(__file__).resolve().parent
REPO = HERE.parents[1]
EXAMPLES = ("5.1", "5.2", "5.3", "5.4")
NAMES = {"5.1": "2D congruent", "5.2": "2D Gaussian", "5.3": "3D congruent",
         "5.4": "3D Gaussian"}
EPSILONS = (1e-2, 1e-3, 1e-4)                       # displacement levels, 2 r_max
THRESHOLDS = (1e-1, 3e-2, 1e-2, 3e-3, 1e-3, 3e-4, 1e-4, 3e-5, 1e-5, 3e-6, 1e-6)
BIN = 0.5                                           # depth bin width, 2 r_max
#: Coarser depth bins (edges, 2 r_max) for the tables of summary.md; the CSVs use BIN.
COARSE = (-10.0, 0.0, 0.5, 1.0, 1.5, 2.0, 2.5, 3.0, 4.0, 5.0, 6.0, 8.0, 10.0, 15.0, 20.0, 30.0)
TARGET_REMAINING = 1e-2                             # remaining motion wanted, 2 r_max
DEEP = 5.0                                          # 'deep' old particles, 2 r_max
MIN_COUNT = 20                  # depth bins with fewer samples are left out of tables/figures


@dataclass(frozen=True)
class RunSpec:
    example: str
    rotations: bool
    seed: int
    chunks: int
    max_layers: int | None
    tail: bool = True

    @property
    def key(self) -> str:
        return f"{self.example}_{'on' if self.rotations else 'off'}"


# ---------------------------------------------------------------------------------------
# Physics helpers
# ---------------------------------------------------------------------------------------

def scene_for(spec: RunSpec) -> pypack.Scene:
    scene = pypack.scene.paper.example_scene(spec.example)
    if scene.dynamics.rotations != spec.rotations:
        scene = scene.replace(**{"dynamics.rotations": spec.rotations})
    return scene


def weight(radii: np.ndarray, scene: pypack.Scene) -> float:
    """Mean particle weight m g, N."""
    return float(np.mean(masses(radii, scene.particles.density))) * scene.forces.gravity


def ke_scale(radii: np.ndarray, scene: pypack.Scene) -> float:
    """N m g d, J: the scale of pypack.generate's settled test (mean m, mean d)."""
    return weight(radii, scene) * 2.0 * float(np.mean(radii)) * radii.size


def wall_overlaps(positions: np.ndarray, radii: np.ndarray,
                  scene: pypack.Scene) -> np.ndarray:
    """(N, n_walls) overlaps with the walls of a box, m: x=0, x=L, (y=0, y=B,) floor."""
    dom = scene.domain
    dim = dom.dimension
    cols = [positions[:, 0], dom.length - positions[:, 0]]
    if dim == 3:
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
    mat = scene.material
    n = radii.size
    e_pp = effective_modulus(mat.young, mat.poisson, mat.young, mat.poisson)
    e_w = effective_modulus(mat.young, mat.poisson, mat.wall_young or mat.young,
                            mat.poisson if mat.wall_poisson is None else mat.wall_poisson)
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


# ---------------------------------------------------------------------------------------
# One run: generate()'s loop, each stage in chunks
# ---------------------------------------------------------------------------------------

def run_stage(positions: np.ndarray, velocities: np.ndarray, spins: np.ndarray | None,
              radii: np.ndarray, scene: pypack.Scene, chunks: int
              ) -> tuple[list[np.ndarray], np.ndarray, np.ndarray | None, np.ndarray,
                         list[float], list[float], dict[str, float]]:
    """One settling stage as ``chunks`` calls of simulate.

    Returns the positions at t = 0 and after each chunk, the final velocities and spins,
    the kinetic-energy samples of the whole stage, the KE and the largest speed at the
    end of each chunk and totals (steps, max overlap, simulate wall time).
    """
    duration = scene.dynamics.settle_time / chunks
    snapshots = [positions]
    ke_samples: list[np.ndarray] = []
    ke_ends: list[float] = []
    vmax: list[float] = []
    totals = {"steps": 0, "max_overlap": 0.0, "sim_wall_s": 0.0}
    for _ in range(chunks):
        out = simulate(positions, velocities, radii, scene, duration, spins=spins)
        positions, velocities, spins = out.positions, out.velocities, out.spins
        ke = out.info["kinetic_energy"]
        ke_samples.append(ke)
        ke_ends.append(float(ke[-1]) if ke.size else 0.0)
        snapshots.append(positions)
        vmax.append(float(speeds(velocities).max()))
        totals["steps"] += out.info["steps"]
        totals["max_overlap"] = max(totals["max_overlap"], out.info["max_overlap"])
        totals["sim_wall_s"] += out.info["wall_time_s"]
    return snapshots, velocities, spins, np.concatenate(ke_samples), ke_ends, vmax, totals


def speeds(velocities: np.ndarray) -> np.ndarray:
    return np.linalg.norm(velocities, axis=1)


def run(spec: RunSpec, log: bool = True) -> dict[str, np.ndarray]:
    """One pack by generate()'s loop with chunked stages; all measured arrays."""
    bed_height = importlib.import_module("pypack.packing.generate").bed_height
    scene = scene_for(spec)
    dim = scene.domain.dimension
    h0, hd = scene.layers.thickness, scene.domain.height
    max_layers = spec.max_layers
    if max_layers is None:                       # generate()'s default bound
        max_layers = 4 * math.ceil(hd / (h0 * scene.layers.density)) + 10
    state = rng_state(spec.seed)
    placer = LayerPlacer(scene, np.random.SeedSequence(spec.seed))
    dt = time_step(scene)
    positions = np.zeros((0, dim))
    velocities = np.zeros((0, dim))
    radii = np.zeros(0)
    spins: np.ndarray | None = None
    if scene.dynamics.rotations:
        spins = np.zeros(0) if dim == 2 else np.zeros((0, 3))
    prof: dict[str, list[np.ndarray]] = {k: [] for k in
                                         ("stage", "depth", "disp", "dz", "speed")}
    forces: dict[str, list[np.ndarray]] = {k: [] for k in
                                           ("stage", "depth", "f0", "f1", "wall", "old")}
    settle: dict[str, list[float]] = {k: [] for k in
                                      ("stage", "t", "ke_ratio", "rem_max", "rem_p999",
                                       "rem_p99", "rem_median", "rem_old_max",
                                       "rem_old_p99", "rem_deep_max", "rem_deep_p99",
                                       "contacts", "max_speed", "n")}
    ke_series: list[np.ndarray] = []
    stage_info: dict[str, list[float]] = {k: [] for k in
                                          ("stage", "n", "added", "top_before", "height",
                                           "bed_depth", "ke_ratio_end", "wall_s")}
    top = height = 0.0
    steps = 0
    overlap = sim_wall = 0.0
    ke_prev = 0.0
    t_start = time.perf_counter()
    stage = 0
    while height < hd:
        if stage >= max_layers:
            break
        stage += 1
        t_stage = time.perf_counter()
        new_x, new_r, _ = placer.place(positions, radii, top, top + h0, state)
        n_old = radii.size
        positions = np.vstack([positions, new_x])
        velocities = np.vstack([velocities, np.zeros_like(new_x)])
        radii = np.concatenate([radii, new_r])
        if spins is not None:
            spins = np.concatenate([spins, np.zeros((new_r.size,) + spins.shape[1:])])
        top_before = top
        unit = 2.0 * float(radii.max())
        v_start = float(speeds(velocities).max()) if radii.size else 0.0
        snaps, velocities, spins, ke_all, ke_ends, vmax, totals = run_stage(
            positions, velocities, spins, radii, scene, spec.chunks)
        start, end = snaps[0], snaps[-1]
        positions = end
        steps += totals["steps"]
        overlap = max(overlap, totals["max_overlap"])
        sim_wall += totals["sim_wall_s"]
        scale = ke_scale(radii, scene)
        mg = weight(radii, scene)
        # (a) old particles: depth before placement, displacement, end speed
        if n_old > 0:
            depth = (top_before - start[:n_old, -1]) / unit
            prof["stage"].append(np.full(n_old, stage))
            prof["depth"].append(depth)
            prof["disp"].append(np.linalg.norm(end[:n_old] - start[:n_old], axis=1) / unit)
            prof["dz"].append((end[:n_old, -1] - start[:n_old, -1]) / unit)
            prof["speed"].append(speeds(velocities[:n_old]))
            # (b) contacts at the start or the end of the stage
            base = radii.size + 8
            keys = np.union1d(contact_keys(start, radii, scene, base),
                              contact_keys(end, radii, scene, base))
            f0 = hertz_forces(keys, start, radii, scene, base) / mg
            f1 = hertz_forces(keys, end, radii, scene, base) / mg
            i, j = keys // base, keys % base
            forces["stage"].append(np.full(keys.size, stage))
            forces["depth"].append(contact_depths(keys, start, radii, top_before, unit, base))
            forces["f0"].append(f0)
            forces["f1"].append(f1)
            forces["wall"].append(j >= radii.size)
            forces["old"].append((i < n_old) & ((j < n_old) | (j >= radii.size)))
        # (c) settling within the stage; 'deep': old particles > DEEP below the old top
        deep = (top_before - start[:n_old, -1]) / unit > DEEP
        # t = 0: the state the previous stage ended with (the new particles are at rest)
        ke_times = [ke_prev] + ke_ends
        vmax_times = [v_start] + vmax
        for c, snap in enumerate(snaps):
            rem = np.linalg.norm(end - snap, axis=1) / unit
            settle["stage"].append(stage)
            settle["t"].append(c * scene.dynamics.settle_time / spec.chunks)
            settle["ke_ratio"].append(ke_times[c] / scale)
            settle["rem_max"].append(float(rem.max()))
            settle["rem_p999"].append(float(np.percentile(rem, 99.9)))
            settle["rem_p99"].append(float(np.percentile(rem, 99)))
            settle["rem_median"].append(float(np.median(rem)))
            for name, sel in (("old", rem[:n_old]), ("deep", rem[:n_old][deep])):
                settle[f"rem_{name}_max"].append(float(sel.max()) if sel.size else 0.0)
                settle[f"rem_{name}_p99"].append(float(np.percentile(sel, 99))
                                                 if sel.size else 0.0)
            settle["contacts"].append(contacts_per_particle(snap, radii, scene.domain))
            settle["max_speed"].append(vmax_times[c])
            settle["n"].append(radii.size)
        ke_prev = ke_ends[-1]
        ke_series.append(ke_all / scale)
        top = max_height(positions, radii)
        height = bed_height(positions, radii, scene)
        wall_s = time.perf_counter() - t_stage
        for k, v in (("stage", stage), ("n", radii.size), ("added", new_r.size),
                     ("top_before", top_before), ("height", height),
                     ("bed_depth", top_before / unit), ("ke_ratio_end", ke_ends[-1] / scale),
                     ("wall_s", wall_s)):
            stage_info[k].append(v)
        if log:
            dmax = float(prof["disp"][-1].max()) if n_old else float("nan")
            print(f"  {spec.key} stage {stage:2d}: N={radii.size:5d} height={height:.4f} m "
                  f"KE/NmgD(end)={ke_ends[-1] / scale:.2e} max disp old={dmax:.3g} "
                  f"{wall_s:.1f} s", flush=True)
    wall = time.perf_counter() - t_start
    phi = packing_density(positions, radii, scene)
    tail = settle_tail(positions, velocities, spins, radii, scene, spec.chunks, top, ke_prev) \
        if spec.tail else {}
    final = {"f_positions": positions, "f_velocities": velocities, "f_radii": radii}
    cat = {k: np.concatenate(v) if v else np.zeros(0) for k, v in prof.items()}
    fcat = {k: np.concatenate(v) if v else np.zeros(0) for k, v in forces.items()}
    out: dict[str, np.ndarray] = {}
    for k, v in cat.items():
        out[f"a_{k}"] = v.astype(np.int16 if k == "stage" else np.float32)
    for k, v in fcat.items():
        out[f"b_{k}"] = v.astype(bool if k in ("wall", "old") else
                                 np.int16 if k == "stage" else np.float32)
    for k, v in settle.items():
        out[f"c_{k}"] = np.asarray(v, dtype=np.float64)
    for k, v in stage_info.items():
        out[f"s_{k}"] = np.asarray(v, dtype=np.float64)
    out["ke_series"] = np.stack(ke_series).astype(np.float32)
    out.update(tail)
    out.update(final)
    fall = math.sqrt(2.0 * h0 / scene.forces.gravity)
    meta = {"example": spec.example, "rotations": spec.rotations, "seed": spec.seed,
            "chunks": spec.chunks, "n_particles": int(radii.size), "n_layers": stage,
            "height": height, "height_max": top, "phi": phi, "wall_time_s": wall,
            "sim_wall_s": sim_wall, "steps": steps, "max_overlap": overlap, "dt": dt,
            "r_max": float(radii.max()), "r_mean": float(radii.mean()),
            "settle_time": scene.dynamics.settle_time, "fall_time": fall,
            "reached_height": bool(height >= hd), "pypack": pypack.__version__,
            "pypack_file": pypack.__file__, "python": platform.python_version()}
    out["meta"] = np.array(json.dumps(meta))
    return out


def settle_tail(positions: np.ndarray, velocities: np.ndarray, spins: np.ndarray | None,
                radii: np.ndarray, scene: pypack.Scene, chunks: int,
                top: float, ke0: float) -> dict[str, np.ndarray]:
    """One more stage of settle_time after the last one, without a new layer: how far
    the finished bed still moves (not part of the pack; phi is taken before it)."""
    unit = 2.0 * float(radii.max())
    scale = ke_scale(radii, scene)
    snaps, vel, _, ke_all, ke_ends, vmax, _ = run_stage(positions, velocities, spins,
                                                         radii, scene, chunks)
    t = np.arange(chunks + 1) * scene.dynamics.settle_time / chunks
    since = [np.linalg.norm(x - snaps[0], axis=1) / unit for x in snaps]
    rem = [np.linalg.norm(snaps[-1] - x, axis=1) / unit for x in snaps]
    z0 = positions[:, -1]
    return {"x_t": t, "x_ke_ratio": np.array([ke0] + ke_ends) / scale,
            "x_since_max": np.array([d.max() for d in since]),
            "x_since_p99": np.array([np.percentile(d, 99) for d in since]),
            "x_rem_max": np.array([d.max() for d in rem]),
            "x_max_speed": np.array([float(speeds(velocities).max())] + vmax),
            "x_depth": ((top - positions[:, -1]) / unit).astype(np.float32),
            "x_disp": since[-1].astype(np.float32),
            "x_dz": ((snaps[-1][:, -1] - z0) / unit).astype(np.float32),
            "x_phi": np.array([packing_density(x, radii, scene) for x in snaps]),
            "x_mean_z": np.array([float(np.mean(x[:, -1])) for x in snaps]),
            "x_since_median": np.array([np.median(d) for d in since]),
            "x_ke_series": (ke_all / scale).astype(np.float32)}


def compare_generate(spec: RunSpec) -> dict[str, float]:
    """pypack.generate of the same scene and seed (one call per stage): phi, N, time."""
    scene = scene_for(spec)
    t0 = time.perf_counter()
    pack = pypack.generate(scene, seed=spec.seed, yes=True)
    return {"generate_phi": float(pack.phi), "generate_n": int(pack.info["n_particles"]),
            "generate_layers": int(pack.info["n_layers"]),
            "generate_wall_s": time.perf_counter() - t0}


# ---------------------------------------------------------------------------------------
# Statistics
# ---------------------------------------------------------------------------------------

def load_runs(out: Path) -> dict[str, dict[str, np.ndarray]]:
    runs: dict[str, dict[str, np.ndarray]] = {}
    for path in sorted((out / "raw").glob("*.npz")):
        with np.load(path) as f:
            data = {k: f[k] for k in f.files}
        data["meta_dict"] = json.loads(str(data["meta"]))   # type: ignore[assignment]
        runs[path.stem] = data
    return runs


def meta(data: dict[str, np.ndarray]) -> dict:
    return data["meta_dict"]  # type: ignore[return-value]


def label(key: str) -> str:
    ex, rot = key.split("_")
    return f"{ex} rot {rot}"


def bin_edges(values: np.ndarray, width: float = BIN) -> np.ndarray:
    lo = math.floor(float(values.min()) / width) * width if values.size else 0.0
    hi = math.ceil(float(values.max()) / width + 1e-9) * width if values.size else width
    return np.arange(lo, hi + 0.5 * width, width)


def binned(depth: np.ndarray, edges: Sequence[float]) -> Iterable[tuple[float, float,
                                                                          np.ndarray]]:
    """(lo, hi, boolean mask) of each non-empty bin [lo, hi)."""
    for lo, hi in zip(edges[:-1], edges[1:], strict=True):
        mask = (depth >= lo) & (depth < hi)
        if mask.any():
            yield float(lo), float(hi), mask


def profile(depth: np.ndarray, disp: np.ndarray, dz: np.ndarray, speed: np.ndarray | None,
            edges: Sequence[float]) -> list[dict]:
    """Per depth bin: displacement statistics, signed vertical displacement, max speed."""
    rows = []
    for lo, hi, m in binned(depth, edges):
        d = disp[m].astype(np.float64)
        row = {"depth_lo": lo, "depth_hi": hi, "n": int(m.sum()),
               "disp_max": d.max(), "disp_p999": np.percentile(d, 99.9),
               "disp_p99": np.percentile(d, 99), "disp_median": np.median(d),
               "dz_median": float(np.median(dz[m])), "dz_mean": float(np.mean(dz[m]))}
        if speed is not None:
            row["speed_max"] = float(speed[m].max())
        rows.append(row)
    return rows


def depth_profile(data: dict[str, np.ndarray], edges: Sequence[float]) -> list[dict]:
    """(a): old particles over their stage, all stages k >= 2 pooled."""
    return profile(data["a_depth"], data["a_disp"], data["a_dz"], data["a_speed"], edges)


def tail_profile(data: dict[str, np.ndarray], edges: Sequence[float]) -> list[dict]:
    """The extra stage without a layer: all particles, depth below the final top."""
    return profile(data["x_depth"], data["x_disp"], data["x_dz"], None, edges)


def depth_stat_beyond(data: dict[str, np.ndarray], column: str, eps: float) -> float:
    """Upper edge of the deepest 0.5-bin whose ``column`` is >= eps (0: none is)."""
    rows = depth_profile(data, bin_edges(data["a_depth"]))
    above = [r["depth_hi"] for r in rows if r[column] >= eps]
    return max(above) if above else 0.0


def depth_beyond(depth: np.ndarray, disp: np.ndarray, eps: float) -> float:
    """Largest depth of a particle that moved by >= eps (0 when none did)."""
    moved = disp >= eps
    return float(depth[moved].max()) if moved.any() else 0.0


def depth_eps(data: dict[str, np.ndarray]) -> list[dict]:
    depth, disp, stage = data["a_depth"], data["a_disp"], data["a_stage"]
    rows = []
    for eps in EPSILONS:
        d_all = depth_beyond(depth, disp, eps)
        # the stage that sets it, and the bed depth (top before placement) of that stage
        moved = disp >= eps
        if moved.any():
            at = int(np.argmax(np.where(moved, depth, -np.inf)))
            st = int(stage[at])
        else:
            st = 0
        bed = data["s_bed_depth"][st - 1] if st > 0 else float("nan")
        per_stage = [depth_beyond(depth[stage == s], disp[stage == s], eps)
                     for s in np.unique(stage)]
        full = [float(depth[stage == s].max()) for s in np.unique(stage)]
        whole = sum(1 for a, b in zip(per_stage, full, strict=True) if a >= b - 1e-6)
        rows.append({"eps": eps, "D": d_all, "D_p99": depth_stat_beyond(data, "disp_p99", eps),
                     "D_median": depth_stat_beyond(data, "disp_median", eps),
                     "deepest": float(depth.max()),
                     "stage_of_D": st, "bed_depth_of_stage": bed,
                     "D_median_over_stages": float(np.median(per_stage)),
                     "stages_whole_bed_moves": whole, "stages": len(per_stage)})
    return rows


def depth_eps_by_stage(data: dict[str, np.ndarray]) -> list[dict]:
    depth, disp, stage = data["a_depth"], data["a_disp"], data["a_stage"]
    rows = []
    for s in np.unique(stage):
        m = stage == s
        row = {"stage": int(s), "deepest": float(depth[m].max()),
               "max_disp": float(disp[m].max()),
               "max_disp_deepest_2": float(disp[m & (depth > depth[m].max() - 2)].max())}
        for eps in EPSILONS:
            row[f"D_{eps:g}"] = depth_beyond(depth[m], disp[m], eps)
        rows.append(row)
    return rows


def excess_depth(data: dict[str, np.ndarray], factor: float, column: str) -> float:
    """Upper edge of the deepest 0.5-bin where ``column`` of the stage displacement (a) is
    above ``factor`` times the same statistic of the extra stage without a layer at the
    same depth (its depth measured from the final top): below it, the new layer adds
    little to the bed's own creep. NaN without the extra stage."""
    if "x_t" not in data:
        return float("nan")
    a = {(r["depth_lo"], r["depth_hi"]): r for r in depth_profile(data, bin_edges(data["a_depth"]))
         if r["n"] >= MIN_COUNT}
    x = {(r["depth_lo"], r["depth_hi"]): r for r in tail_profile(data, bin_edges(data["x_depth"]))
         if r["n"] >= MIN_COUNT}
    above = [b[1] for b in a if b in x and a[b][column] > factor * x[b][column]]
    return max(above) if above else 0.0


def force_change(data: dict[str, np.ndarray], edges: Sequence[float]) -> list[dict]:
    depth = data["b_depth"].astype(np.float64)
    f0, f1 = data["b_f0"].astype(np.float64), data["b_f1"].astype(np.float64)
    df = np.abs(f1 - f0)
    rows = []
    for lo, hi, m in binned(depth, edges):
        rel = df[m] / np.maximum(f0[m], 1e-300)
        both = m & (f0 > 0) & (f1 > 0)
        rows.append({"depth_lo": lo, "depth_hi": hi, "n": int(m.sum()),
                     "n_wall": int(data["b_wall"][m].sum()),
                     "dF_max": df[m].max(), "dF_p99": np.percentile(df[m], 99),
                     "dF_median": np.median(df[m]), "F0_median": np.median(f0[m]),
                     "F1_max": f1[m].max(),
                     "rel_median": float(np.median(rel[f0[m] > 0])) if (f0[m] > 0).any()
                     else float("nan"),
                     "made": int(((f0 == 0) & (f1 > 0) & m).sum()),
                     "broken": int(((f0 > 0) & (f1 == 0) & m).sum()),
                     "kept": int(both.sum())})
        rows[-1]["churn"] = (rows[-1]["made"] + rows[-1]["broken"]) / rows[-1]["n"]
    return rows


def thresholds(data: dict[str, np.ndarray], after: float) -> list[dict]:
    """For each KE threshold: the earliest chunk time t >= ``after`` of each stage with
    KE/(N m g d) < threshold, and the displacement left from then to the stage end."""
    stage, t = data["c_stage"], data["c_t"]
    ke, rem, rem99 = data["c_ke_ratio"], data["c_rem_max"], data["c_rem_p99"]
    deep, deep99 = data["c_rem_deep_max"], data["c_rem_deep_p99"]
    settle_time = meta(data)["settle_time"]
    stages = np.unique(stage)
    rows = []
    for thr in THRESHOLDS:
        times, rems, rems99, deeps, deeps99, missed = [], [], [], [], [], 0
        for s in stages:
            m = (stage == s) & (t >= after - 1e-9) & (t > 0)
            hit = np.nonzero(m & (ke < thr))[0]
            if hit.size == 0:
                missed += 1
                times.append(settle_time)
                rems.append(0.0)
                rems99.append(0.0)
                deeps.append(0.0)
                deeps99.append(0.0)
                continue
            k = hit[0]
            times.append(float(t[k]))
            rems.append(float(rem[k]))
            rems99.append(float(rem99[k]))
            deeps.append(float(deep[k]))
            deeps99.append(float(deep99[k]))
        rows.append({"threshold": thr, "after_s": after, "t_max": max(times),
                     "t_mean": float(np.mean(times)), "t_min": min(times),
                     "rem_max": max(rems), "rem_p99_max": max(rems99),
                     "rem_deep_max": max(deeps), "rem_deep_p99_max": max(deeps99),
                     "stages_not_reached": missed, "stages": len(stages),
                     "time_fraction": float(np.sum(times)) / (len(stages) * settle_time)})
    return rows


# ---------------------------------------------------------------------------------------
# Output
# ---------------------------------------------------------------------------------------

def write_csv(path: Path, rows: list[dict], lead: dict | None = None) -> None:
    if not rows:
        return
    rows = [{**(lead or {}), **r} for r in rows]
    with path.open("w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        for r in rows:
            w.writerow({k: (f"{v:.6g}" if isinstance(v, float) else v) for k, v in r.items()})


def run_rows(runs: dict[str, dict[str, np.ndarray]], extra: dict[str, dict]) -> list[dict]:
    rows = []
    for key, data in runs.items():
        m = meta(data)
        rows.append({"example": m["example"], "rotations": "on" if m["rotations"] else "off",
                     "seed": m["seed"], "n_particles": m["n_particles"],
                     "n_layers": m["n_layers"], "height": m["height"],
                     "reached_height": m["reached_height"], "phi": m["phi"],
                     "wall_time_s": m["wall_time_s"], "sim_wall_s": m["sim_wall_s"],
                     "max_overlap": m["max_overlap"],
                     "ke_ratio_end": float(data["s_ke_ratio_end"][-1]),
                     **extra.get(key, {})})
    return rows


def all_rows(runs: dict[str, dict[str, np.ndarray]], fn, *args) -> list[dict]:
    rows = []
    for data in runs.values():
        m = meta(data)
        lead = {"example": m["example"], "rotations": "on" if m["rotations"] else "off"}
        rows += [{**lead, **r} for r in fn(data, *args)]
    return rows


def fmt(v: float, digits: int = 2) -> str:
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return "–"
    if v == 0:
        return "0"
    return f"{v:.{digits}g}" if abs(v) >= 1e-3 and abs(v) < 1e4 else f"{v:.{digits - 1}e}"


def md_table(header: Sequence[str], rows: Iterable[Sequence[str]]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    return "\n".join(lines)


def wide_table(runs: dict[str, dict[str, np.ndarray]], fn, column: str,
               digits: int = 2) -> str:
    """Rows: the coarse depth bins; columns: the runs; cells: ``column`` of fn's rows."""
    per_run = {key: {(r["depth_lo"], r["depth_hi"]): r for r in fn(data, COARSE)}
               for key, data in runs.items()}
    bins = list(zip(COARSE[:-1], COARSE[1:], strict=True))
    rows = []
    for lo, hi in bins:
        cells = [per_run[k].get((lo, hi)) for k in runs]
        cells = [c if c is not None and c["n"] >= MIN_COUNT else None for c in cells]
        if all(c is None for c in cells):
            continue
        name = "< 0 (new layer)" if hi <= 0 else f"{lo:g}–{hi:g}"
        rows.append([name] + [fmt(c[column], digits) if c else "" for c in cells])
    return md_table(["depth (2 r_max)"] + [label(k) for k in runs], rows) + (
        f"\n\n(bins with fewer than {MIN_COUNT} samples left blank)")


def summary_md(runs: dict[str, dict[str, np.ndarray]], extra: dict[str, dict],
               command: str) -> str:
    parts = ["# Active zone and early stage end: measurements", "",
             f"Command: `{command}`", "",
             "Generated by measure.py from raw/*.npz. Lengths in units of the largest "
             "diameter 2 r_max (0.02 m in 5.1, 0.026 m in 5.2, 0.04 m in 5.3, 0.052 m in "
             "5.4); depth = (top before the new layer - z) / (2 r_max); forces in units of "
             "the mean particle weight m g; KE ratio = KE / (N m g d), N all particles of "
             "the bed, m mean mass, d mean diameter.", ""]
    parts += ["## Runs", ""]
    rr = run_rows(runs, extra)
    parts.append(md_table(
        ["run", "N", "layers", "height (m)", "phi", "wall (s)", "of which simulate (s)",
         "KE ratio end", "generate(): phi, N, wall (s)"],
        [[label(f"{r['example']}_{r['rotations']}"), str(r["n_particles"]),
          str(r["n_layers"]), f"{r['height']:.4f}", f"{r['phi']:.4f}",
          f"{r['wall_time_s']:.0f}", f"{r['sim_wall_s']:.0f}", fmt(r["ke_ratio_end"]),
          (f"{r['generate_phi']:.4f}, {r['generate_n']}, {r['generate_wall_s']:.0f}"
           if "generate_phi" in r else "–")] for r in rr]))
    parts += ["", "## (a) Displacement over a stage against depth", "",
              "D(eps): the largest depth (before placement) of any particle, over all "
              "stages k >= 2, that moved by at least eps over its stage. 'whole bed' "
              "counts the stages where even the deepest particle moved by >= eps.", ""]
    rows = []
    for key, data in runs.items():
        for r in depth_eps(data):
            rows.append([label(key), f"{r['eps']:g}", f"{r['D']:.1f}",
                         f"{r['stage_of_D']} (bed depth {r['bed_depth_of_stage']:.1f})",
                         f"{r['D_median_over_stages']:.1f}",
                         f"{r['stages_whole_bed_moves']}/{r['stages']}",
                         f"{r['D_p99']:.1f}", f"{r['D_median']:.1f}", f"{r['deepest']:.1f}"])
    parts.append(md_table(["run", "eps (2 r_max)", "D(eps) (2 r_max)", "set in stage",
                           "median over stages", "stages: whole bed moves",
                           "D by bin p99", "D by bin median", "deepest particle"], rows))
    parts += ["", "'D by bin p99' ('median'): upper edge of the deepest 0.5-wide depth bin "
              "whose 99th percentile (median) displacement is >= eps; 'deepest particle': "
              "the largest depth of any old particle in any stage."]
    rows = [[label(k)] + [f"{excess_depth(d, f, c):.1f}" for c in ("disp_median", "disp_p99")
                          for f in (2.0, 1.25)] for k, d in runs.items()]
    parts += ["", "Excess over the bed's own creep: the deepest depth at which the stage "
              "displacement (median, p99) of the old particles is still above 2x (1.25x) "
              "that of the extra stage without a layer at the same depth (section 'After "
              "the last stage'; 0.5-wide bins with >= 20 samples):", "",
              md_table(["run", "median > 2x", "median > 1.25x", "p99 > 2x", "p99 > 1.25x"],
                       rows)]
    for title, col in (("Max displacement over a stage", "disp_max"),
                       ("99.9th percentile", "disp_p999"),
                       ("99th percentile", "disp_p99"),
                       ("Median", "disp_median"),
                       ("Median signed vertical displacement (negative: down)",
                        "dz_median")):
        parts += ["", f"### {title} (2 r_max), by depth", "",
                  wide_table(runs, depth_profile, col)]
    parts += ["", "### Max speed at the end of the stage (m/s), by depth", "",
              wide_table(runs, depth_profile, "speed_max")]
    parts += ["", "## (b) Change of the elastic contact force over a stage", "",
              "|F_end - F_start| / (m g), F = (4/3) E* sqrt(r*) delta^1.5, over the pairs "
              "and wall contacts touching at the start or at the end of a stage k >= 2, "
              "by the depth of the pair's midpoint at the start (negative: above the old "
              "top, i.e. the new layer).", ""]
    for title, col in (("max", "dF_max"), ("99th percentile", "dF_p99"),
                       ("median", "dF_median"), ("median F_start / (m g)", "F0_median"),
                       ("median relative change |dF| / F_start", "rel_median"),
                       ("contacts made", "made"), ("contacts broken", "broken"),
                       ("churn: (made + broken) / contacts in the bin", "churn")):
        parts += ["", f"### {title}", "", wide_table(runs, force_change, col)]
    fall = meta(next(iter(runs.values())))["fall_time"]
    parts += ["", "## (c) Settling within a stage: KE threshold for an early end", "",
              "For each threshold, per stage the first chunk time t (grid settle_time / "
              f"chunks, t >= the fall time sqrt(2 h0 / g) = {fall:.3f} s, as the core's "
              "ke_stop) with KE ratio < threshold; cells: the latest such t over the "
              "stages (s) / the largest displacement of any particle from t to the stage "
              "end (2 r_max). 'full' = some stage never got below it (then t = 1 s).", ""]
    per = {key: thresholds(data, meta(data)["fall_time"]) for key, data in runs.items()}
    parts.append(threshold_table(runs, per, "rem_max"))
    parts += ["", "The same, cells: latest t / the largest (over stages) 99th percentile of "
              "the displacement left:", "", threshold_table(runs, per, "rem_p99_max")]
    parts += ["", f"The same, cells: latest t / the largest displacement left of the old "
              f"particles deeper than {DEEP:g} (2 r_max) below the old top:", "",
              threshold_table(runs, per, "rem_deep_max")]
    parts += ["", "Fraction of the simulated time kept (sum over stages of t / full "
              "stages):", ""]
    rows = [[f"{thr:g}"] + [f"{per[k][i]['time_fraction']:.2f}" for k in runs]
            for i, thr in enumerate(THRESHOLDS)]
    parts.append(md_table(["KE ratio <"] + [label(k) for k in runs], rows))
    for col, what in (("rem_max", "max"), ("rem_p99_max", "99th percentile"),
                      ("rem_deep_max", f"max of the old particles deeper than {DEEP:g}")):
        best = []
        for key in runs:
            ok = [r for r in per[key] if r[col] < TARGET_REMAINING]
            r = ok[0] if ok else None
            best.append([label(key), f"{r['threshold']:g}" if r else "none",
                         f"{r['t_max']:.1f}" if r else "–", fmt(r[col]) if r else "–",
                         f"{r['time_fraction']:.2f}" if r else "–"])
        parts += ["", f"Largest threshold with the remaining displacement ({what}) < "
                  f"{TARGET_REMAINING:g} (2 r_max) in every stage:", "",
                  md_table(["run", "threshold", "latest t (s)", "remaining", "time kept"],
                           best)]
    parts += ["", "### KE ratio and remaining motion at each chunk time (median over "
              "stages; max over stages of the remaining max displacement)", ""]
    times = np.unique(next(iter(runs.values()))["c_t"])
    rows = []
    for t in times:
        cells = []
        for data in runs.values():
            m = np.isclose(data["c_t"], t)
            cells.append(f"{fmt(float(np.median(data['c_ke_ratio'][m])))} / "
                         f"{fmt(float(data['c_rem_max'][m].max()))} / "
                         f"{fmt(float(data['c_rem_p99'][m].max()))} / "
                         f"{float(np.median(data['c_contacts'][m])):.2f}")
        rows.append([f"{t:.1f}"] + cells)
    parts.append("cells: KE ratio (median over stages) / remaining displacement: max, and "
                 "99th percentile (both max over stages) / contacts per particle (median)")
    parts.append("")
    parts.append(md_table(["t (s)"] + [label(k) for k in runs], rows))
    parts += tail_md(runs)
    parts += ["", "Figures: displacement_vs_depth.png, force_change_vs_depth.png, "
              "remaining_vs_ke.png.", ""]
    return "\n".join(parts)


def threshold_table(runs: dict[str, dict[str, np.ndarray]], per: dict[str, list[dict]],
                    column: str) -> str:
    rows = []
    for i, thr in enumerate(THRESHOLDS):
        cells = []
        for key in runs:
            r = per[key][i]
            t_txt = f"{r['t_max']:.1f}" + (" full" if r["stages_not_reached"] else "")
            cells.append(f"{t_txt} / {fmt(r[column])}")
        rows.append([f"{thr:g}"] + cells)
    return md_table(["KE ratio <"] + [label(k) for k in runs], rows)


def tail_rows(runs: dict[str, dict[str, np.ndarray]]) -> list[dict]:
    rows = []
    for d in runs.values():
        if "x_t" not in d:
            continue
        m = meta(d)
        for i, t in enumerate(d["x_t"]):
            rows.append({"example": m["example"],
                         "rotations": "on" if m["rotations"] else "off", "t": float(t),
                         "ke_ratio": float(d["x_ke_ratio"][i]),
                         "since_max": float(d["x_since_max"][i]),
                         "since_p99": float(d["x_since_p99"][i]),
                         "rem_max": float(d["x_rem_max"][i]),
                         "max_speed": float(d["x_max_speed"][i])})
    return rows


def tail_md(runs: dict[str, dict[str, np.ndarray]]) -> list[str]:
    """The extra stage without a layer after the last one."""
    have = {k: d for k, d in runs.items() if "x_t" in d}
    if not have:
        return []
    parts = ["", "## After the last stage: one more stage without a new layer", "",
             "How far the finished bed still moves (phi is taken before this stage): KE "
             "ratio at its start and end, the max (p99) displacement of any particle from "
             "the start to t (2 r_max), and D(eps) of this stage (depth below the final "
             "top of the deepest particle that moved >= eps).", ""]
    rows = []
    for key, d in have.items():
        t = d["x_t"]
        pick = [int(np.argmin(np.abs(t - v))) for v in (0.1, 0.5, 1.0)]
        rows.append([label(key), fmt(float(d["x_ke_ratio"][0])),
                     fmt(float(d["x_ke_ratio"][-1]))]
                    + [f"{fmt(float(d['x_since_max'][i]))} ({fmt(float(d['x_since_p99'][i]))})"
                       for i in pick]
                    + [f"{depth_beyond(d['x_depth'], d['x_disp'], e):.1f}" for e in EPSILONS]
                    + [f"{float(d['x_depth'].max()):.1f}"])
    parts.append(md_table(["run", "KE ratio start", "KE ratio end", "disp to 0.1 s",
                           "to 0.5 s", "to 1 s"] + [f"D({e:g})" for e in EPSILONS]
                          + ["bed depth"], rows))
    rows = []
    for key, d in have.items():
        unit = 2.0 * meta(d)["r_max"]
        rows.append([label(key), f"{d['x_phi'][0]:.4f}", f"{d['x_phi'][-1]:.4f}",
                     fmt(float(d["x_mean_z"][-1] - d["x_mean_z"][0]) / unit),
                     fmt(float(np.median(d["x_disp"]))), fmt(float(np.median(d["x_dz"])))])
    parts += ["", "Compaction during it:", "",
              md_table(["run", "phi before", "phi after", "mean z change (2 r_max)",
                        "median displacement", "median dz"], rows)]
    for title, col in (("median", "disp_median"), ("99th percentile", "disp_p99"),
                       ("max", "disp_max"), ("median signed dz", "dz_median")):
        parts += ["", f"### Extra stage: {title} displacement (2 r_max) by depth below the "
                  "final top", "", wide_table(have, tail_profile, col)]
    return parts


def figures(runs: dict[str, dict[str, np.ndarray]], out: Path) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    examples = sorted({meta(d)["example"] for d in runs.values()})
    styles = {True: "-", False: "--"}
    # displacement vs depth
    fig, axes = plt.subplots(1, len(examples), figsize=(4.2 * len(examples), 3.8),
                             squeeze=False, sharey=True)
    for ax, ex in zip(axes[0], examples, strict=True):
        for data in runs.values():
            m = meta(data)
            if m["example"] != ex:
                continue
            rows = [r for r in depth_profile(data, bin_edges(data["a_depth"]))
                    if r["n"] >= MIN_COUNT]
            mid = [0.5 * (r["depth_lo"] + r["depth_hi"]) for r in rows]
            rot = "on" if m["rotations"] else "off"
            for col, colour in (("disp_max", "C0"), ("disp_p99", "C1"),
                                ("disp_median", "C2")):
                ax.semilogy(mid, [max(r[col], 1e-12) for r in rows],
                            styles[m["rotations"]], color=colour,
                            label=f"{col[5:]} rot {rot}")
            if "x_t" in data:
                tail = [r for r in tail_profile(data, bin_edges(data["x_depth"]))
                        if r["n"] >= MIN_COUNT]
                ax.semilogy([0.5 * (r["depth_lo"] + r["depth_hi"]) for r in tail],
                            [max(r["disp_median"], 1e-12) for r in tail],
                            styles[m["rotations"]], color="0.45", lw=0.9,
                            label=f"median, extra stage without a layer, rot {rot}")
        for eps in EPSILONS:
            ax.axhline(eps, color="0.7", lw=0.6)
        ax.set_title(f"{ex} {NAMES[ex]}")
        ax.set_xlabel("depth below top before placement (2 r_max)")
    axes[0][0].set_ylabel("displacement over the stage (2 r_max)")
    axes[0][-1].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(out / "displacement_vs_depth.png", dpi=130)
    plt.close(fig)
    # force change vs depth
    fig, axes = plt.subplots(1, len(examples), figsize=(4.2 * len(examples), 3.8),
                             squeeze=False, sharey=True)
    for ax, ex in zip(axes[0], examples, strict=True):
        for data in runs.values():
            m = meta(data)
            if m["example"] != ex:
                continue
            rows = [r for r in force_change(data, bin_edges(data["b_depth"]))
                    if r["n"] >= MIN_COUNT]
            mid = np.array([0.5 * (r["depth_lo"] + r["depth_hi"]) for r in rows])
            rot = "on" if m["rotations"] else "off"
            for col, colour in (("dF_max", "C0"), ("dF_p99", "C1"), ("dF_median", "C2"),
                                ("F0_median", "C3")):
                y = np.array([r[col] for r in rows])
                ax.semilogy(mid[y > 0], y[y > 0], styles[m["rotations"]], color=colour,
                            label=f"{col} rot {rot}")
        ax.set_ylim(0.1, 200)
        ax.set_title(f"{ex} {NAMES[ex]}")
        ax.set_xlabel("depth of the contact (2 r_max)")
    axes[0][0].set_ylabel("|F_end - F_start| / (m g); F0_median: F_start / (m g)")
    axes[0][-1].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(out / "force_change_vs_depth.png", dpi=130)
    plt.close(fig)
    # remaining displacement vs KE ratio
    fig, axes = plt.subplots(1, 2, figsize=(12, 4.8), sharey=True)
    markers = {True: "o", False: "x"}
    panels = (("c_rem_max", "max"), ("c_rem_p99", "99th percentile"))
    for ax, (col, what) in zip(axes, panels, strict=True):
        for n, ex in enumerate(examples):
            for data in runs.values():
                m = meta(data)
                if m["example"] != ex:
                    continue
                sel = (data["c_t"] >= m["fall_time"] - 1e-9) & (data[col] > 0)
                ax.loglog(data["c_ke_ratio"][sel], data[col][sel], markers[m["rotations"]],
                          color=f"C{n}", ms=3.5, alpha=0.7, mfc="none",
                          label=f"{ex} rot {'on' if m['rotations'] else 'off'}")
        ax.axhline(TARGET_REMAINING, color="0.5", lw=0.8)
        ax.set_xlabel("KE / (N m g d) at chunk time t of a stage (t >= fall time)")
        ax.set_title(f"{what} displacement from t to the stage end")
    axes[0].set_ylabel("displacement left in the stage (2 r_max)")
    axes[0].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(out / "remaining_vs_ke.png", dpi=130)
    plt.close(fig)


def summarize(out: Path, command: str) -> None:
    runs = load_runs(out)
    if not runs:
        print(f"no raw/*.npz in {out}", file=sys.stderr)
        return
    order = sorted(runs, key=lambda k: (k.split("_")[0], k.split("_")[1] != "on"))
    runs = {k: runs[k] for k in order}
    extra_path = out / "raw" / "generate.json"
    extra = json.loads(extra_path.read_text()) if extra_path.exists() else {}
    write_csv(out / "runs.csv", run_rows(runs, extra))
    write_csv(out / "depth_profile.csv",
              [r for k, d in runs.items() for r in
               [{"example": meta(d)["example"],
                 "rotations": "on" if meta(d)["rotations"] else "off", **row}
                for row in depth_profile(d, bin_edges(d["a_depth"]))]])
    write_csv(out / "depth_eps.csv", all_rows(runs, depth_eps))
    write_csv(out / "depth_eps_by_stage.csv", all_rows(runs, depth_eps_by_stage))
    write_csv(out / "force_change.csv",
              [r for k, d in runs.items() for r in
               [{"example": meta(d)["example"],
                 "rotations": "on" if meta(d)["rotations"] else "off", **row}
                for row in force_change(d, bin_edges(d["b_depth"]))]])
    settle_rows = []
    for d in runs.values():
        m = meta(d)
        for i in range(d["c_t"].size):
            settle_rows.append({"example": m["example"],
                                "rotations": "on" if m["rotations"] else "off",
                                **{k[2:]: (int(d[k][i]) if k in ("c_stage", "c_n")
                                           else float(d[k][i]))
                                   for k in d if k.startswith("c_")}})
    write_csv(out / "settling.csv", settle_rows)
    thr_rows = []
    for d in runs.values():
        m = meta(d)
        for after in (0.0, m["fall_time"]):
            thr_rows += [{"example": m["example"],
                          "rotations": "on" if m["rotations"] else "off", **r}
                         for r in thresholds(d, after)]
    write_csv(out / "ke_threshold.csv", thr_rows)
    write_csv(out / "tail.csv", tail_rows(runs))
    write_csv(out / "tail_profile.csv",
              [r for k, d in runs.items() if "x_t" in d for r in
               [{"example": meta(d)["example"],
                 "rotations": "on" if meta(d)["rotations"] else "off", **row}
                for row in tail_profile(d, bin_edges(d["x_depth"]))]])
    saved = out / "raw" / "command.txt"       # the command that ran the packs
    if saved.exists():
        command = saved.read_text().strip()
    (out / "summary.md").write_text(summary_md(runs, extra, command))
    figures(runs, out)
    print(f"wrote {out}/summary.md, CSVs and figures for {len(runs)} runs", flush=True)


# ---------------------------------------------------------------------------------------
# Command line
# ---------------------------------------------------------------------------------------

def parse(argv: Sequence[str] | None = None) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--examples", nargs="+", choices=EXAMPLES, default=None,
                   help="paper examples (default: all four; --quick: 5.1 5.2)")
    p.add_argument("--rotations", nargs="+", choices=("on", "off"), default=["on", "off"])
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--chunks", type=int, default=10, help="chunks per settling stage")
    p.add_argument("--max-layers", type=int, default=None,
                   help="stop after this many layers (default: generate()'s bound; "
                        "--quick: 3)")
    p.add_argument("--no-tail", action="store_true",
                   help="skip the extra stage without a layer after the last one")
    p.add_argument("--quick", action="store_true",
                   help="a test: 2D examples only, 3 layers, output to /tmp")
    p.add_argument("--compare-generate", choices=("none", "2d", "all"), default="2d",
                   help="also run pypack.generate (same scene, seed) for its phi and time "
                        "(not with --max-layers / --quick)")
    p.add_argument("--out", type=Path, default=None,
                   help="output folder (default: results/ here; --quick: "
                        "/tmp/pypack_active_zone_quick)")
    p.add_argument("--summarize-only", action="store_true",
                   help="only rebuild the CSVs, summary.md and figures from raw/*.npz")
    p.add_argument("--allow-checkout", action="store_true",
                   help="allow importing pypack from this checkout (normally refused)")
    args = p.parse_args(argv)
    if args.examples is None:
        args.examples = ["5.1", "5.2"] if args.quick else list(EXAMPLES)
    if args.quick:
        args.examples = [e for e in args.examples if e in ("5.1", "5.2")]
        if args.max_layers is None:
            args.max_layers = 3
    if args.out is None:
        args.out = Path("/tmp/pypack_active_zone_quick") if args.quick else HERE / "results"
    return args


def check_install(allow_checkout: bool) -> None:
    where = Path(pypack.__file__).resolve()
    if REPO in where.parents and not allow_checkout:
        sys.exit(f"measure.py: pypack is imported from the checkout ({where}); run the "
                 "installed one (e.g. /work/exact/.venv/bin/python from /tmp)")
    print(f"pypack {pypack.__version__} from {where.parent}", flush=True)


def main(argv: Sequence[str] | None = None) -> None:
    args = parse(argv)
    check_install(args.allow_checkout)
    command = f"cd {Path.cwd()} && {sys.executable} " + " ".join(
        [str(Path(sys.argv[0]).resolve())] + sys.argv[1:])
    raw = args.out / "raw"
    raw.mkdir(parents=True, exist_ok=True)
    if not args.summarize_only:
        (raw / "command.txt").write_text(command + "\n")
        extra_path = raw / "generate.json"
        extra = json.loads(extra_path.read_text()) if extra_path.exists() else {}
        for ex in args.examples:
            for rot in args.rotations:
                spec = RunSpec(ex, rot == "on", args.seed, args.chunks, args.max_layers,
                               not args.no_tail)
                print(f"run {spec.key} (seed {spec.seed})", flush=True)
                data = run(spec)
                np.savez_compressed(raw / f"{spec.key}.npz", **data)
                m = json.loads(str(data["meta"]))
                print(f"  {spec.key}: phi={m['phi']:.4f} N={m['n_particles']} "
                      f"layers={m['n_layers']} wall={m['wall_time_s']:.1f} s", flush=True)
                dim = pypack.scene.paper.example_scene(ex).domain.dimension
                if args.max_layers is None and (args.compare_generate == "all" or (
                        args.compare_generate == "2d" and dim == 2)):
                    extra[spec.key] = compare_generate(spec)
                    print(f"  generate(): {extra[spec.key]}", flush=True)
                    extra_path.write_text(json.dumps(extra, indent=1))
    summarize(args.out, command)


if __name__ == "__main__":
    main()
