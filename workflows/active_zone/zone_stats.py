"""Statistics of the active-zone measurements (measure.py): the raw runs, depth
profiles, D(eps), force changes and the KE-threshold table, as rows of dicts."""

from __future__ import annotations

import json
import math
from collections.abc import Iterable, Sequence
from pathlib import Path

import numpy as np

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

