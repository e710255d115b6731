"""Error against run time (work-precision) of pypack, at the collision and the pack level.

One command::

    python workflows/accuracy/run.py [--quick] [--packs N] [--ref-packs N] [--out DIR]

Collision level: head-on pair and wall collisions (pypack.testing.collision.head_on),
r = 0.01 and 0.02 m, xi = 0 and 0.1, v = 0.1, 1 and 10 m/s, Algorithm 2 and forward
Euler, dt / t_c = 1/5 ... 1/1000, each at 8 contact phases, against references not from
our integrator (Hertz's exact time and e = 1 for xi = 0, an ODE integration by scipy for
xi > 0: pypack.testing.collision.reference). Pack level: every setting of the scene of
scene.toml with the same seeds, interleaved; the error of mean phi and Z against a
converged reference with a 95% Welch interval, and the CPU time per pack. README.md has
the method and the findings. Outputs (results/): collision_convergence.png,
collision_work_precision.png, collision_errors.csv, collision_orders.md,
pack_error_vs_time.png, pack_packs.csv, pack_table.md, summary.md.
"""

from __future__ import annotations

import argparse
import csv
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.figure import Figure
from scipy import stats

import pypack
from pypack import analysis
from pypack.bench.tables import write_csv
from pypack.scene.physics import scene_collision_time
from pypack.testing.collision import head_on, hertz_time, reference

HERE = Path(__file__).resolve().parent
LABEL = {"algorithm2": "Algorithm 2", "forward-euler": "forward Euler"}
INTEGRATORS = tuple(LABEL)
#: Orders are fitted for dt <= FIT_MAX t_c (asymptotic range: forward Euler's contact-time
#: error changes sign near t_c/7).
FIT_MAX = 0.05


def collision_scene(xi: float, integrator: str = "algorithm2", dt: float = 1e-6) -> pypack.Scene:
    """The paper's material (E = 1e8 Pa, nu = 0.25), nothing outside the contact; deep
    overlaps at 10 m/s (delta/r ~ 0.14) raise the overlap guard, not the physics."""
    return pypack.Scene.from_dict({
        "domain": {"dimension": 3, "length": 1.0, "width": 1.0, "height": 1.0},
        "particles": {"radius": 0.02, "density": 1000.0},
        "material": {"young": 1.0e8, "poisson": 0.25, "damping": xi, "friction": 0.0},
        "forces": {"gravity": 0.0, "drag": 0.0},
        "dynamics": {"dt": dt, "integrator": integrator, "rotations": False,
                     "max_overlap": 0.6}})


def collision_cases(quick: bool) -> list[tuple[str, float, float, float, float, float, float]]:
    """(kind "pair" or "wall", r m, xi, v m/s, Hertz's exact undamped contact time s -- it
    defines dt / t_c --, reference contact time s, reference restitution) of every case."""
    cases = []
    for kind in ("pair", "wall"):
        for r in (0.01, 0.02):
            for xi in (0.0, 0.1):
                for v in (0.1, 10.0) if quick else (0.1, 1.0, 10.0):
                    scene, where = collision_scene(xi), {"radius": r, "wall": kind == "wall"}
                    th = hertz_time(scene, v, exact=True, **where)
                    t_ref, e_ref = (th, 1.0) if xi == 0.0 else reference(scene, v, **where)
                    cases.append((kind, r, xi, v, th, t_ref, e_ref))
    return cases


def run_collisions(quick: bool, out: Path) -> None:
    ratios = ([1 / 5, 1 / 10, 1 / 20, 1 / 50, 1 / 100, 1 / 300] if quick else
              [1 / 5, 1 / 7, 1 / 10, 1 / 14, 1 / 20, 1 / 30, 1 / 50, 1 / 70, 1 / 100,
               1 / 200, 1 / 500, 1 / 1000])
    phases = np.arange(4) / 4.0 if quick else np.arange(8) / 8.0
    cases = collision_cases(quick)
    # sanity of the ODE reference itself: at xi = 0 it must give Hertz's time and e = 1
    t0, e0 = reference(collision_scene(0.0), 1.0, radius=0.01)
    th0 = hertz_time(collision_scene(0.0), 1.0, radius=0.01, exact=True)
    ode_check = (abs(t0 / th0 - 1.0), abs(e0 - 1.0))
    rows, per = [], {}
    for kind, r, xi, v, t_hertz, t_ref, e_ref in cases:
        for integ in INTEGRATORS:
            for ratio in ratios:
                dt = ratio * t_hertz
                scene = collision_scene(xi, integ, dt)
                runs = [head_on(scene, v, radius=r, wall=None if kind == "pair" else 2,
                                phase=float(ph), after=1.6 * t_ref + 2.0 * dt) for ph in phases]
                if not all(c.separated for c in runs):
                    raise RuntimeError(f"{kind} collision did not end (dt = {dt:.3g} s)")
                et = np.array([c.contact_time / t_ref - 1.0 for c in runs])
                ee = np.array([c.restitution / e_ref - 1.0 for c in runs])
                rows.append({
                    "kind": kind, "r": r, "xi": xi, "v": v, "integrator": integ,
                    "dt_over_tc": ratio, "dt": dt, "t_ref": t_ref, "e_ref": e_ref,
                    "tc_err_rms": float(np.sqrt(np.mean(et**2))), "tc_err_mean": float(np.mean(et)),
                    "e_err_rms": float(np.sqrt(np.mean(ee**2))), "e_err_mean": float(np.mean(ee)),
                    "e_err_max": float(np.max(np.abs(ee))), "steps_per_collision": t_ref / dt,
                    "core_s_per_step": (sum(c.wall_time_s for c in runs)
                                        / sum(c.steps for c in runs))})
                last = rows[-1]
                per.setdefault((kind, xi, integ), []).append([
                    last["tc_err_rms"], last["e_err_rms"],
                    last["steps_per_collision"] * last["core_s_per_step"]])
    write_csv(out / "collision_errors.csv", rows)

    # aggregate over radii and speeds (the law is scale free: errors depend on dt/t_c only)
    agg: dict[tuple[str, float, str], dict[str, np.ndarray]] = {}
    spread = 0.0
    for key, values in per.items():                # (kind, xi, integrator)
        a = np.array(values).reshape(-1, len(ratios), 3)         # (r and v, dt, quantity)
        rms = np.sqrt(np.mean(a[..., :2] ** 2, axis=0))          # (dt, quantity)
        agg[key] = {"ratio": np.array(ratios), "tc_err": rms[:, 0], "e_err": rms[:, 1],
                    "cost_us": 1e6 * a[..., 2].mean(axis=0)}
        big = rms > 1e-9
        if np.any(big):
            spread = max(spread, float(np.max(np.abs(a[..., :2][:, big] / rms[big] - 1.0))))

    def order(x: np.ndarray, y: np.ndarray) -> float:
        keep = (x <= FIT_MAX + 1e-12) & (y > 1e-12)
        return float(np.polyfit(np.log(x[keep]), np.log(y[keep]), 1)[0]) \
            if keep.sum() >= 3 else float("nan")

    plot_collisions(agg, out)
    lines = [
        "# Collision level: observed convergence orders", "",
        "Slope of log(error) against log(dt/t_c) for dt <= t_c/20 (least squares). Errors are",
        "the RMS over 8 contact phases, r = 0.01 and 0.02 m and v = 0.1, 1, 10 m/s of the",
        "relative errors of the contact time and of the restitution coefficient. References:",
        "xi = 0: Hertz's exact t_c (constant 2.86827) and e = 1; xi = 0.1: solve_ivp (DOP853,",
        "rtol 1e-12) of the two-body equation. The law is scale free, so radius and speed",
        f"do not matter: the per-(r, v) errors differ from the pooled RMS by at most "
        f"{100 * spread:.2g}%.",
        f"The ODE reference at xi = 0 reproduces Hertz's time to {ode_check[0]:.1e} and e = 1 "
        f"to {ode_check[1]:.1e}.", "",
        "| collision | xi | integrator | order, contact time | order, restitution "
        "| t_c error at t_c/5 | e error at t_c/5 | t_c error at t_c/20 | e error at t_c/20 |",
        "|---|---|---|---|---|---|---|---|---|"]
    for (kind, xi, integ), d in agg.items():
        i5, i20 = (int(np.argmin(np.abs(d["ratio"] - a))) for a in (0.2, 0.05))
        lines.append(f"| {kind} | {xi:g} | {LABEL[integ]} | {order(d['ratio'], d['tc_err']):.2f} "
                     f"| {order(d['ratio'], d['e_err']):.2f} "
                     f"| {d['tc_err'][i5]:.2e} | {d['e_err'][i5]:.2e} "
                     f"| {d['tc_err'][i20]:.2e} | {d['e_err'][i20]:.2e} |")
    e_refs = [c[6] for c in cases if c[2] > 0.0]
    lines += ["", f"Reference restitution at xi = 0.1 (ODE): {min(e_refs):.6f} ... "
              f"{max(e_refs):.6f} over all cases (one value: the law is scale free).",
              "", "Sign of the errors (phase mean): Algorithm 2 shortens the contact "
              "(t_c error < 0) and its restitution error changes sign with the contact "
              "phase (mean near zero); forward Euler adds energy (e > e_ref) at every dt.", ""]
    (out / "collision_orders.md").write_text("\n".join(lines))


def plot_collisions(agg: dict[tuple[str, float, str], dict[str, np.ndarray]], out: Path) -> None:
    colours = {("algorithm2", 0.0): "C0", ("algorithm2", 0.1): "C2",
               ("forward-euler", 0.0): "C3", ("forward-euler", 0.1): "C1"}
    for xname, fname in (("ratio", "collision_convergence.png"),
                         ("cost_us", "collision_work_precision.png")):
        fig = Figure(figsize=(11, 4.4))
        axes = fig.subplots(1, 2)
        for ax, q, title in zip(axes, ("e_err", "tc_err"),
                                ("restitution coefficient", "contact time"), strict=True):
            for (kind, xi, integ), d in agg.items():
                ax.loglog(d[xname], np.maximum(d[q], 1e-16), "-o" if kind == "pair" else "--s",
                          ms=3.5, color=colours[(integ, xi)], lw=1.2,
                          label=f"{LABEL[integ]}, xi={xi:g}, {kind}")
            if xname == "ratio":
                x = np.array([2e-3, 2e-2])
                ax.loglog(x, 3 * x, ":", color="grey", lw=1)
                ax.loglog(x, 0.5 * x**2, ":", color="grey", lw=1)
                ax.text(2e-2, 6e-2, "order 1", color="grey", fontsize=8)
                ax.text(2e-2, 2e-4, "order 2", color="grey", fontsize=8)
                ax.set_xlabel("dt / t_c (Hertz contact time at the impact speed)")
            else:
                ax.set_xlabel("core CPU time per collision, microseconds (2 particles)")
            ax.set(ylabel=f"relative error of the {title} (RMS)", title=title)
            ax.grid(True, which="both", alpha=0.3)
        axes[0].legend(fontsize=7, ncol=1)
        fig.suptitle("Head-on Hertz collisions, E = 1e8 Pa, r = 0.01-0.02 m, v = 0.1-10 m/s")
        fig.tight_layout()
        fig.savefig(out / fname, dpi=110)


# ---- Pack level

REFERENCE = "reference (t_c/50, 2 s)"
#: Is the reference converged in the settling time? Twice longer settling, t_c/20.
CHECK = "check: t_c/20, 4 s"
PAPER = "paper (1e-4 s, 1 s)"
PACK_FIELDS = ["setting", "seed", "phi", "z", "cpu_s", "wall_s", "steps", "n_particles",
               "n_layers", "max_overlap", "dt", "error"]


def pack_settings(tc: float, quick: bool) -> dict[str, dict[str, Any]]:
    """Setting name -> scene changes. t_c is the scene's Hertz time (eq. 23)."""
    s: dict[str, dict[str, Any]] = {
        PAPER: {}, **{f"dt t_c/{k}": {"dynamics.dt": tc / k} for k in (3, 4)},
        "dt t_c/5 (auto)": {"dynamics.dt": "auto"},
        **{f"dt t_c/{k}": {"dynamics.dt": tc / k} for k in (10, 20, 50)},
        **{f"settle {t:g} s": {"dynamics.settle_time": t} for t in (0.1, 0.2, 0.35, 0.5, 0.7, 2.0)},
        **{f"ke_stop 1e-{k} J": {"dynamics.ke_stop": 10.0**-k} for k in (6, 7, 8, 9)},
        **{f"t_c/3, settle {t:g} s": {"dynamics.dt": tc / 3, "dynamics.settle_time": t}
           for t in (0.5, 0.7)},
        "settle 0.7 s, ke_stop 1e-8 J": {"dynamics.settle_time": 0.7, "dynamics.ke_stop": 1e-8},
        CHECK: {"dynamics.dt": tc / 20, "dynamics.settle_time": 4.0},
        REFERENCE: {"dynamics.dt": tc / 50, "dynamics.settle_time": 2.0}}
    keep = (PAPER, "dt t_c/5 (auto)", "dt t_c/20", "settle 0.5 s", "ke_stop 1e-6 J",
            "ke_stop 1e-8 J", REFERENCE)
    return {k: v for k, v in s.items() if k in keep} if quick else s


def run_packs(scene: pypack.Scene, settings: dict[str, dict[str, Any]],
              counts: dict[str, int]) -> dict[str, list[dict[str, Any]]]:
    """Packs of every setting (counts[name] of them, seeds 0, 1, ...), interleaved. Z is
    the mean particle-particle contacts per particle, 2 M / N, by pypack.analysis (gaps up
    to its CONTACT_TOLERANCE = 1e-3 of the smaller radius count as contacts)."""
    scenes = {name: scene.replace(**ch) if ch else scene for name, ch in settings.items()}
    results: dict[str, list[dict[str, Any]]] = {name: [] for name in settings}
    t_start = time.perf_counter()
    for seed in range(max(counts.values())):
        for name, sc in scenes.items():
            if seed >= counts[name]:
                continue
            c0, w0 = time.process_time(), time.perf_counter()
            try:
                p = pypack.generate(sc, seed, yes=True)
            except pypack.PypackError as exc:
                results[name].append({"seed": seed, "error": type(exc).__name__})
                continue
            cpu, wall = time.process_time() - c0, time.perf_counter() - w0
            results[name].append({
                "seed": seed, "phi": p.phi, "z": float(analysis.coordination(p).mean),
                "cpu_s": cpu, "wall_s": wall, "steps": p.info["steps"],
                "n_particles": p.info["n_particles"], "n_layers": p.info["n_layers"],
                "max_overlap": p.info["max_overlap"], "dt": p.info["dt"], "error": ""})
        print(f"  packs: seed {seed} done, {time.perf_counter() - t_start:.0f} s", flush=True)
    return results


def welch(a: np.ndarray, b: np.ndarray) -> tuple[float, float]:
    """Mean difference a - b and the half-width of its 95% Welch interval."""
    ci = stats.ttest_ind(a, b, equal_var=False).confidence_interval(0.95)
    return float(a.mean() - b.mean()), float((ci.high - ci.low) / 2.0)


def analyse_packs(results: dict[str, list[dict[str, Any]]], tc: float, out: Path,
                  tol: float = 0.005) -> None:
    write_csv(out / "pack_packs.csv", [{"setting": name, **row} for name, rows in results.items()
                                       for row in rows], fields=PACK_FIELDS)
    ok = {n: [r for r in rows if not r["error"]] for n, rows in results.items()}
    ref = {q: np.array([r[q] for r in ok[REFERENCE]]) for q in ("phi", "z")}
    table, paper = [], {}
    for name, rows in ok.items():          # the paper's settings come first
        t: dict[str, Any] = {"name": name, "n": len(rows), "failed": len(results[name]) - len(rows)}
        paper = t if name == PAPER else paper
        table.append(t)
        if len(rows) < 2:
            continue
        col = {q: np.array([r[q] for r in rows], dtype=float)
               for q in ("phi", "z", "cpu_s", "wall_s", "n_layers")}
        (t["d_phi"], t["h_phi"]), (t["d_z"], t["h_z"]) = (
            welch(col[q], ref[q]) if name != REFERENCE else (0.0, 0.0) for q in ("phi", "z"))
        t.update(dt=rows[0]["dt"], phi=col["phi"].mean(), phi_sd=col["phi"].std(ddof=1),
                 z=col["z"].mean(), cpu=float(col["cpu_s"].mean()),
                 wall=float(col["wall_s"].mean()), layers=float(col["n_layers"].mean()))
        t.update(speedup=paper["cpu"] / t["cpu"], significant=abs(t["d_phi"]) > t["h_phi"],
                 consistent=name != REFERENCE and abs(t["d_phi"]) <= tol,
                 proven=name != REFERENCE and abs(t["d_phi"]) + t["h_phi"] <= tol)
    scatter = float(np.median([t["phi_sd"] for t in table if "phi_sd" in t]))
    best, best_proven = (min((t for t in table if t.get(flag)), key=lambda t: t["cpu"],
                             default=None) for flag in ("consistent", "proven"))
    plot_packs(table, scatter, tol, out)

    lines = [
        "# Pack level: error of phi and Z against a converged reference, and cost", "",
        f"Scene: workflows/accuracy/scene.toml (example 5.2 material, forces and radii, "
        f"0.4 m x 0.2 m). t_c = {tc:.3e} s (eq. 23, smallest particles, v = sqrt(2 g h0)); "
        f"the paper's dt = 1e-4 s is t_c/{tc / 1e-4:.2f}. Reference: {REFERENCE}, "
        f"{len(ok[REFERENCE])} packs. Other settings: {paper['n']} packs each ('{CHECK}': "
        f"{len(ok.get(CHECK, []))}, a check that the reference's 2 s of settling are enough), "
        "the same seeds.", "",
        "d phi, d Z: mean of the setting minus mean of the reference, with the half-width of "
        "the 95% Welch confidence interval. Z = mean contacts per particle "
        "(pypack.analysis.coordination, all particles). CPU: mean "
        "CPU seconds per pack (one thread); speed-up = CPU(paper) / CPU(setting).",
        "Verdict: 'ok' = |d phi| <= 0.005; 'ok*' = also the whole 95% CI inside +-0.005; "
        "'off' = |d phi| > 0.005 and significant (CI excludes 0); 'off?' = |d phi| > 0.005 "
        "but not significant.", "",
        "| setting | dt (s) | packs | phi (mean +- sd) | d phi +- 95% CI | Z | d Z +- 95% CI "
        "| layers | CPU s/pack | wall s/pack | speed-up | verdict |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for t in table:
        if "d_phi" not in t:
            lines.append(f"| {t['name']} | | {t['n']} (+{t['failed']} failed) | | | | | | | | | "
                         "failed |")
            continue
        verdict = "reference" if t["name"] == REFERENCE else (
            "ok*" if t["proven"] else "ok" if t["consistent"] else
            "off" if t["significant"] else "off?")
        fail = f" (+{t['failed']} failed)" if t["failed"] else ""
        lines.append(
            f"| {t['name']} | {t['dt']:.3g} | {t['n']}{fail} | {t['phi']:.4f} +- {t['phi_sd']:.4f} "
            f"| {t['d_phi']:+.4f} +- {t['h_phi']:.4f} | {t['z']:.2f} | {t['d_z']:+.2f} +- "
            f"{t['h_z']:.2f} | {t['layers']:.1f} | {t['cpu']:.3f} | {t['wall']:.3f} "
            f"| {t['speedup']:.2f} | {verdict} |")
    resolution = float(np.median([t["h_phi"] for t in table if t.get("h_phi")]))
    lines += ["", f"Pack-to-pack scatter of phi (median sample sd over settings): {scatter:.4f}; "
              f"typical 95% CI half-width of d phi: {resolution:.4f}, so biases smaller than "
              "that are not resolved.", ""]
    if best is not None:
        lines.append(f"Cheapest setting with mean phi within 0.005 of the reference: "
                     f"**{best['name']}**, {best['cpu']:.3f} CPU s per pack, "
                     f"d phi = {best['d_phi']:+.4f} +- {best['h_phi']:.4f}: a speed-up of "
                     f"**{best['speedup']:.2f}x** over the paper's settings "
                     f"({paper['cpu']:.3f} s per pack, d phi = {paper['d_phi']:+.4f} +- "
                     f"{paper['h_phi']:.4f}).")
    if best_proven is not None:
        lines += ["", f"Cheapest setting whose whole 95% CI lies within +-0.005: "
                  f"**{best_proven['name']}**, {best_proven['cpu']:.3f} CPU s per pack, "
                  f"speed-up {best_proven['speedup']:.2f}x."]
    (out / "pack_table.md").write_text("\n".join(lines) + "\n")


def _group_colour(name: str) -> str:
    if name == PAPER:
        return "k"
    if name.startswith("dt"):
        return "C0"
    if name.startswith("settle") and "ke_stop" not in name:
        return "C2"
    return "C3" if name.startswith("ke_stop") else "C1"


def plot_packs(table: list[dict[str, Any]], scatter: float, tol: float, out: Path) -> None:
    """|d phi| and |d Z| against CPU time, log-log; points numbered, names listed."""
    rows = [t for t in table if "d_phi" in t and t["name"] != REFERENCE]
    fig = Figure(figsize=(13, 5.2))
    axes = [fig.add_axes((0.06, 0.11, 0.33, 0.8)), fig.add_axes((0.45, 0.11, 0.33, 0.8))]
    floor = 1e-4
    for ax, key, hkey, label in ((axes[0], "d_phi", "h_phi", "|phi - phi_ref|"),
                                 (axes[1], "d_z", "h_z", "|Z - Z_ref|")):
        for k, t in enumerate(rows, start=1):
            y = max(abs(t[key]), floor)
            lo = max(y - t[hkey], floor)
            ax.errorbar([t["cpu"]], [y], yerr=[[y - lo], [t[hkey]]], fmt="o",
                        color=_group_colour(t["name"]), ms=5, capsize=2, lw=1)
            ax.annotate(str(k), (t["cpu"], y), fontsize=7, xytext=(3, 3),
                        textcoords="offset points")
        ax.set(xscale="log", yscale="log", xlabel="CPU time per pack, s (one thread)",
               ylabel=f"{label}, mean of the packs, with 95% CI")
        ax.grid(True, which="both", alpha=0.3)
    axes[0].axhline(tol, color="grey", ls="--", lw=1)
    axes[0].axhline(scatter, color="C4", ls=":", lw=1)
    x0 = axes[0].get_xlim()[0]
    axes[0].text(x0, tol * 0.8, " 0.005", color="grey", fontsize=8, va="top")
    axes[0].text(x0, scatter * 1.08, " pack scatter (sd of phi)", color="C4", fontsize=8)
    axes[0].set_title("packing density (error bars reaching the floor: CI contains 0)",
                      fontsize=9)
    axes[1].set_title("mean coordination number Z", fontsize=9)
    key_ax = fig.add_axes((0.8, 0.11, 0.19, 0.8))
    key_ax.axis("off")
    for k, t in enumerate(rows, start=1):
        key_ax.text(0.0, 1.0 - 0.043 * (k - 1), f"{k:2d}  {t['name']}", fontsize=7.5,
                    color=_group_colour(t["name"]), va="top", transform=key_ax.transAxes,
                    family="monospace")
    key_ax.text(0.0, 1.0 - 0.043 * (len(rows) + 0.5),
                "blue: dt   green: settle time\nred: ke_stop   orange: combined\n"
                "black: paper; reference:\n" + REFERENCE, fontsize=7.5, va="top",
                transform=key_ax.transAxes)
    fig.savefig(out / "pack_error_vs_time.png", dpi=110)


def read_pack_csv(path: Path) -> dict[str, list[dict[str, Any]]]:
    """The per-pack rows of pack_packs.csv, as run_packs returns them."""
    results: dict[str, list[dict[str, Any]]] = {}
    with open(path, newline="") as fh:
        for row in csv.DictReader(fh):
            rec: dict[str, Any] = {"seed": int(row["seed"]), "error": row["error"]}
            if not row["error"]:
                rec.update({k: float(row[k]) for k in ("phi", "z", "cpu_s", "wall_s",
                                                       "max_overlap", "dt")})
                rec.update({k: int(row[k]) for k in ("steps", "n_particles", "n_layers")})
            results.setdefault(row["setting"], []).append(rec)
    return results


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="a smoke run: fewer cases and packs")
    ap.add_argument("--packs", type=int, default=None, help="packs per setting (default 24)")
    ap.add_argument("--ref-packs", type=int, default=None, help="reference packs (default 24)")
    ap.add_argument("--check-packs", type=int, help="packs of the long-settling check (default 12)")
    ap.add_argument("--out", type=Path, default=HERE / "results")
    ap.add_argument("--skip-collisions", action="store_true")
    ap.add_argument("--skip-packs", action="store_true")
    ap.add_argument("--reanalyse", action="store_true",
                    help="redo the pack tables and figure from OUT/pack_packs.csv")
    args = ap.parse_args(argv)
    packs, ref_packs, check_packs = (args.packs or (4 if args.quick else 24),
                                     args.ref_packs or (4 if args.quick else 24),
                                     args.check_packs or (0 if args.quick else 12))
    args.out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    summary = ["# Accuracy workflow: summary", "",
               f"pypack {pypack.__version__}; {'quick' if args.quick else 'full'} run; "
               f"python {sys.version.split()[0]}.", ""]
    if not args.skip_collisions:
        print("collision level ...", flush=True)
        run_collisions(args.quick, args.out)
        t1 = time.perf_counter()
        summary += ["## Collision level", "",
                    (args.out / "collision_orders.md").read_text().split("\n", 2)[2],
                    f"Run time of the collision part: {t1 - t0:.0f} s.", ""]
        print(f"  done in {t1 - t0:.0f} s", flush=True)
    if not args.skip_packs:
        t1 = time.perf_counter()
        scene = pypack.Scene.from_toml(HERE / "scene.toml")
        tc = scene_collision_time(scene)
        settings = pack_settings(tc, args.quick)
        counts = {name: {REFERENCE: ref_packs, CHECK: check_packs}.get(name, packs)
                  for name in settings}
        print(f"pack level: {len(settings)} settings, {packs} packs "
              f"({ref_packs} reference, {check_packs} check) ...", flush=True)
        results = (read_pack_csv(args.out / "pack_packs.csv") if args.reanalyse else
                   run_packs(scene, settings, counts))
        analyse_packs(results, tc, args.out)
        when = ("re-analysed from pack_packs.csv (CPU times per pack are the original run's)"
                if args.reanalyse else
                f"Run time of the pack part: {time.perf_counter() - t1:.0f} s.")
        summary += ["## Pack level", "", (args.out / "pack_table.md").read_text().split("\n", 2)[2],
                    when, ""]
    summary.append(f"Total run time: {time.perf_counter() - t0:.0f} s.")
    (args.out / "summary.md").write_text("\n".join(summary) + "\n")
    print((args.out / "summary.md").read_text())
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
