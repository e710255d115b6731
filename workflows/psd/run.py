"""A published sieve curve packed in a die, a periodic cell and a walled box.

One command (from the repository root)::

    .venv/bin/python workflows/psd/run.py [--seeds 2] [--out workflows/psd/results]

The ASTM C778 graded sand of scene.toml (a 6 mm cylindrical die) and the same scene in
a periodic box and in a walled box of the same floor area (side sqrt(pi) R). Per pack:
phi, N, wall time, the mass passing each sieve (placed against requested) and the
Kolmogorov-Smirnov distance of the placed radii from the law's number CDF; the radial
wall profile of the die and the wall profile of the box. Writes (to --out) packs.csv,
passing.csv, profiles.csv, tables.md, psd.png, wall_profiles.png, pack_*.png. No pack
file is kept. See README.md.
"""

from __future__ import annotations

import argparse
import math
import os
import platform
import time
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
from scipy import stats

import pypack
import pypack.plot
from pypack.bench.tables import write_csv

HERE = Path(__file__).resolve().parent
#: ASTM C778 graded sand: sieve apertures (m) and the standard's % passing bands.
SIEVES = (150e-6, 300e-6, 425e-6, 600e-6, 1180e-6)
BANDS = ((0, 4), (20, 30), (65, 75), (96, 100), (100, 100))
WIDTH = 25e-6          # bin width of the wall profiles, m (a tenth of the mean diameter)


def cases(base: pypack.Scene) -> dict[str, pypack.Scene]:
    """The die of scene.toml, and boxes of the same floor area, periodic and walled."""
    side = math.sqrt(base.domain.floor_area)
    box = {"domain.shape": "box", "domain.radius": None, "domain.length": side,
           "domain.width": side}
    return {"cylinder": base,
            "periodic": base.replace(**box, **{"domain.periodic": True}),
            "walled box": base.replace(**box, **{"domain.periodic": False})}


def ks_distance(radii: np.ndarray, law) -> tuple[float, float]:
    """KS distance sup |F_N(r) - F(r)| of the radii from the law's number CDF, p-value."""
    res = stats.kstest(radii, law.cdf)
    return float(res.statistic), float(res.pvalue)


def fmt(values: list[float], digits: int = 4) -> str:
    v = np.asarray(values, dtype=float)
    if v.size == 1:
        return f"{v[0]:.{digits}f}"
    return f"{v.mean():.{digits}f} ± {v.std(ddof=1):.{digits}f}"


def run(seeds: int, out: Path) -> None:
    out.mkdir(parents=True, exist_ok=True)
    base = pypack.Scene.from_toml(HERE / "scene.toml")
    fast_dt = base.fast().dynamics.dt
    assert abs(base.dynamics.dt / fast_dt - 1.0) < 1e-3, (base.dynamics.dt, fast_dt)
    law = base.particles.law
    scenes = cases(base)
    t0, load0 = time.perf_counter(), os.getloadavg()
    print(f"dt = {base.dynamics.dt:.4g} s (Scene.fast(): {fast_dt:.4g} s), load {load0}")
    packs: dict[str, list] = {name: [] for name in scenes}
    rows, passing, prof_rows = [], [], []
    profiles: dict[str, list[np.ndarray]] = {"cylinder": [], "walled box": []}
    edges: dict[str, np.ndarray] = {}
    for seed in range(seeds):                       # interleaved: load hits all cases
        for name, scene in scenes.items():
            load_before = os.getloadavg()[0]
            pack = pypack.generate(scene, seed=seed, yes=True)   # a measurement: run it
            r = pack.radii
            d_ks, p_ks = ks_distance(r, law)
            placed = law.mass_passing(r)
            info = pack.info
            row = {"case": name, "seed": seed, "phi": round(pack.phi, 5), "N": r.size,
                   "layers": info["n_layers"], "wall_time_s": round(info["wall_time_s"], 1),
                   "load_1min_before": round(load_before, 2),
                   "load_1min_after": round(os.getloadavg()[0], 2),
                   "ks_D": round(d_ks, 4), "ks_p": round(p_ks, 3),
                   "ks_D_crit_5pct": round(1.358 / math.sqrt(r.size), 4),
                   "settled": info["settled"], "ke_ratio": f"{info['ke_ratio']:.2e}",
                   "contacts_per_particle": round(info["contacts_per_particle"], 3),
                   "max_overlap": f"{info['max_overlap']:.2e}",
                   "radii_not_placed": info["radii_not_placed"],
                   "bed_height_mm": round(1e3 * info["height"], 3)}
            rows.append(row)
            print(row, flush=True)
            for a, q_req, q_got, band in zip(SIEVES, base.particles.passing, placed, BANDS,
                                             strict=True):
                passing.append({"case": name, "seed": seed, "aperture_um": round(a * 1e6),
                                "astm_band_pct": f"{band[0]}-{band[1]}",
                                "astm_midpoint_pct": sum(band) / 2,
                                "requested_pct": round(100 * q_req, 3),
                                "placed_pct": round(100 * q_got, 3)})
            if name in profiles:
                prof = pypack.analysis.wall_profile(pack, width=WIDTH)
                profiles[name].append(prof.phi)
                edges[name] = prof.edges
            packs[name].append(pack)
            if seed == 0:
                ax = pypack.plot.plot_pack(pack, title=(
                    f"{name}: N = {r.size}, $\\phi$ = {pack.phi:.3f}, "
                    f"{info['wall_time_s']:.0f} s wall time (seed 0)"))
                ax.figure.savefig(out / f"pack_{name.replace(' ', '_')}.png", dpi=150)
                plt.close(ax.figure)
    total, load1 = time.perf_counter() - t0, os.getloadavg()
    for name, phis in profiles.items():
        e, a = edges[name], np.array(phis)
        for k in range(a.shape[1]):
            prof_rows.append({"case": name, "s_lo_mm": round(1e3 * e[k], 4),
                              "s_hi_mm": round(1e3 * e[k + 1], 4),
                              "phi_mean": round(float(a[:, k].mean()), 4),
                              "phi_std": round(float(a[:, k].std(ddof=1)), 4)
                              if a.shape[0] > 1 else ""})
    write_csv(out / "packs.csv", rows, digits=None)
    write_csv(out / "passing.csv", passing, digits=None)
    write_csv(out / "profiles.csv", prof_rows, digits=None)
    figures(out, base, law, packs, profiles, edges)
    tables(out, base, rows, passing, profiles, edges, total, load0, load1, seeds)
    print(f"total {total:.0f} s, load {load0} -> {load1}")


def figures(out, base, law, packs, profiles, edges) -> None:
    colours = {"cylinder": "tab:blue", "periodic": "tab:green", "walled box": "tab:red"}
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(11, 4.4), constrained_layout=True)
    d = np.array(SIEVES) * 1e6
    lo, hi = np.array(BANDS).T
    a1.fill_between(d, lo, hi, color="0.85", label="ASTM C778 graded sand band")
    a1.plot(d, [sum(b) / 2 for b in BANDS], "k--", lw=1, label="band midpoints")
    grid = np.geomspace(SIEVES[0], SIEVES[-1], 200)
    sample = law.sample(np.random.default_rng(12345), 400_000)
    a1.plot(grid * 1e6, 100 * _mass_cdf(sample, grid),
            "k-", lw=1.5, label="requested (fines < 150 µm left out)")
    rr = np.geomspace(law.r_min, law.r_max, 400)
    a2.plot(2e6 * rr, law.cdf(rr), "k-", lw=1.5, label="law (number CDF)")
    for name, plist in packs.items():
        r = np.concatenate([p.radii for p in plist])
        a1.plot(d, 100 * law.mass_passing(r), "o", mfc="none", color=colours[name],
                label=f"placed, {name} ({len(plist)} packs)")
        rs = np.sort(r)
        ks = np.mean([ks_distance(p.radii, law)[0] for p in plist])
        a2.step(2e6 * rs, np.arange(1, rs.size + 1) / rs.size, where="post",
                color=colours[name], lw=0.9, label=f"placed, {name}: mean KS D = {ks:.4f}")
    a1.set(xscale="log", xlabel="sieve aperture d (µm)", ylabel="mass passing (%)",
           title="mass passing: placed against requested")
    a2.set(xscale="log", xlabel="diameter d (µm)", ylabel="fraction by number ≤ d",
           title="number CDF of the placed diameters")
    for a in (a1, a2):
        a.legend(fontsize=7)
        a.grid(alpha=0.3, which="both")
    fig.savefig(out / "psd.png", dpi=150)
    plt.close(fig)
    fig, ax = plt.subplots(figsize=(8, 4.4), constrained_layout=True)
    for name, phis in profiles.items():
        e = edges[name]
        a = np.array(phis)
        c = 0.5e3 * (e[1:] + e[:-1])
        ax.plot(c, a.mean(0), color=colours[name], lw=1,
                label=f"{name}: " + ("distance from the curved wall" if name == "cylinder"
                                     else "distance from the side walls")
                + f" (mean of {a.shape[0]})")
    for name, plist in packs.items():
        ax.axhline(np.mean([p.phi for p in plist]), color=colours[name], ls=":", lw=1,
                   label=f"$\\phi$ {name} (below $H_d$, whole floor)")
    ax.axvline(SIEVES[-1] * 1e3, color="0.5", lw=0.6, ls="--", label="d_max = 1.18 mm")
    ax.set(xlabel="distance s from the wall (mm)", ylabel="solid fraction $\\phi(s)$",
           xlim=(0, 2.7), ylim=(0, 0.85),
           title=f"wall profiles, z in [0, H_d], bins {WIDTH * 1e6:.0f} µm")
    ax.legend(fontsize=7, loc="lower right")
    ax.grid(alpha=0.3)
    fig.savefig(out / "wall_profiles.png", dpi=150)
    plt.close(fig)


def _mass_cdf(radii: np.ndarray, apertures: np.ndarray) -> np.ndarray:
    """Mass fraction of the radii with diameter <= each aperture (a sample of the law)."""
    d = np.sort(2.0 * radii)
    m = np.cumsum(d**3)
    k = np.searchsorted(d, apertures, side="right")
    return np.where(k > 0, m[np.maximum(k - 1, 0)], 0.0) / m[-1]


def tables(out, base, rows, passing, profiles, edges, total, load0, load1, seeds) -> None:
    lines = ["# ASTM C778 graded sand: die, periodic cell, walled box", "",
             f"pypack {pypack.__version__}, {platform.node()}, {os.cpu_count()} cores; "
             f"{seeds} seed(s) per case, serial, threads = 1; total {total:.0f} s wall "
             f"time; load average (1, 5, 15 min) {tuple(round(x, 2) for x in load0)} at "
             f"the start, {tuple(round(x, 2) for x in load1)} at the end.", "",
             f"dt = {base.dynamics.dt:.4g} s (t_c/3.2, Scene.fast()), settle time "
             f"{base.dynamics.settle_time:g} s per layer, h0 = "
             f"{base.layers.thickness * 1e3:g} mm, phi0 = {base.layers.density:g}, H_d = "
             f"{base.domain.height * 1e3:g} mm; die R = {base.domain.radius * 1e3:g} mm, "
             f"box side {math.sqrt(base.domain.floor_area) * 1e3:.3f} mm.", "",
             "## Per case (mean ± std over seeds)", "",
             "| case | phi | N | layers | wall time per pack (s) | contacts per particle "
             "| KS D | KS D, 5% critical | KS p |", "|---|---|---|---|---|---|---|---|---|"]
    for name in ("cylinder", "periodic", "walled box"):
        rs = [r for r in rows if r["case"] == name]
        col = lambda k, rs=rs: [float(r[k]) for r in rs]  # noqa: E731
        lines.append(f"| {name} | {fmt(col('phi'))} | {fmt(col('N'), 0)} | "
                     f"{fmt(col('layers'), 1)} | {fmt(col('wall_time_s'), 0)} | "
                     f"{fmt(col('contacts_per_particle'), 2)} | {fmt(col('ks_D'))} | "
                     f"{fmt(col('ks_D_crit_5pct'))} | {fmt(col('ks_p'), 2)} |")
    lines += ["", "## Mass passing each sieve, % (placed: mean ± std over seeds, all "
              "particles of the pack)", "",
              "| aperture (µm) | ASTM C778 band | midpoint | requested (law) | cylinder | "
              "periodic | walled box |", "|---|---|---|---|---|---|---|"]
    for a in SIEVES:
        ps = [p for p in passing if p["aperture_um"] == round(a * 1e6)]
        got = {n: fmt([p["placed_pct"] for p in ps if p["case"] == n], 2)
               for n in ("cylinder", "periodic", "walled box")}
        lines.append(f"| {round(a * 1e6)} | {ps[0]['astm_band_pct']} | "
                     f"{ps[0]['astm_midpoint_pct']:g} | {ps[0]['requested_pct']:.2f} | "
                     f"{got['cylinder']} | {got['periodic']} | {got['walled box']} |")
    lines += ["", "## Wall profiles: solid fraction in bands of distance s from the wall "
              "(mean over seeds)", "", "| s (mm) | cylinder (curved wall) | walled box |",
              "|---|---|---|"]
    for s_lo, s_hi in ((0, 0.075), (0.075, 0.15), (0.15, 0.3), (0.3, 0.6), (0.6, 1.2),
                       (1.2, 2.4)):
        cells = []
        for name in ("cylinder", "walled box"):
            e, a = edges[name] * 1e3, np.array(profiles[name]).mean(0)
            w = np.clip(np.minimum(e[1:], s_hi) - np.maximum(e[:-1], s_lo), 0, None)
            cells.append(f"{np.sum(w * a) / np.sum(w):.3f}")
        lines.append(f"| {s_lo:g}–{s_hi:g} | {cells[0]} | {cells[1]} |")
    same = all(len({r["N"] for r in rows if r["seed"] == k}) == 1 for k in range(seeds))
    lines += ["", "Same N for every case of a seed (same floor area, so the same radii are "
              f"drawn per seed and the comparison of phi is paired): {same}."]
    lines += ["", "Per pack: packs.csv; per sieve: passing.csv; profiles: profiles.csv."]
    (out / "tables.md").write_text("\n".join(lines) + "\n")


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seeds", type=int, default=2, help="packs per case (default 2)")
    ap.add_argument("--out", type=Path, default=HERE / "results")
    args = ap.parse_args()
    run(args.seeds, args.out)
