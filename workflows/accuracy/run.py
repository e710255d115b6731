"""Error against run time (work-precision) of pypack, at the collision and the pack level.

One command (issue 5, part 1)::

    python workflows/accuracy/run.py [--quick] [--packs N] [--ref-packs N] [--out DIR]

Collision level
    Head-on particle-particle and particle-wall Hertz collisions with the paper's
    material (E = 1e8 Pa, nu = 0.25, rho = 1000 kg/m^3), r = 0.01 and 0.02 m, xi = 0 and
    0.1, impact speeds 0.1, 1 and 10 m/s, for Algorithm 2 and for plain forward Euler, at
    dt / t_c from 1/5 to 1/1000. Nothing acts outside the contact (no gravity, drag or
    friction), so the contact time and the restitution coefficient follow from the final
    gap and velocities (as in tests/test_physics.py). Each collision is run at 8 contact
    phases (the fraction of a step at which the surfaces meet) and the errors are the
    root mean square over phases, radii and speeds. References that do not come from our
    integrator: for xi = 0, e = 1 and Hertz's contact time
        t_c = 2 sqrt(pi) Gamma(7/5) / Gamma(9/10) (15/16)^(2/5) [(m*)^2 / (r* E*^2 v)]^(1/5)
    (the constant is 2.86827; SPEC eq. 23 rounds it to 2.87); for xi > 0, scipy's
    solve_ivp (DOP853, rtol = 1e-12) of the two-body equation
        m* delta'' = -max(0, (4/3) E* sqrt(r*) delta^(3/2) + d* delta'),
        d* = 2 xi sqrt(2 sqrt(r*) E* m*) delta^(1/4),
    integrated here. The observed order is the slope of a log-log least-squares fit of
    the error against dt / t_c for dt <= t_c / 20.

Pack level
    The scene of scene.toml (example 5.2's material, forces and radius law in a
    0.4 m x 0.2 m box). Every setting is run with the same seeds (interleaved: seed 0 of
    every setting, then seed 1, ..., so that a change of machine load hits all settings
    alike). The converged reference is dt = t_c / 50 with 2 s of settling per layer (24
    packs; 12 packs at t_c / 20 with 4 s check that 2 s are enough). The error of a
    setting is the difference of its mean phi (and of its mean coordination number Z, by
    pypack.analysis.coordination) from the reference's, with a 95% Welch confidence
    interval; the cost is the CPU time per pack (one thread). t_c is the scene's Hertz
    time (eq. 23, smallest particles, pair or wall, v = sqrt(2 g h0)); dt = "auto" is
    t_c / 5.

Outputs (results/): collision_convergence.png, collision_work_precision.png,
collision_errors.csv, collision_orders.md, pack_error_vs_time.png, pack_packs.csv,
pack_table.md, summary.md. Needs scipy (a test dependency of pypack).
"""

from __future__ import annotations

import argparse
import csv
import math
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import matplotlib
import numpy as np

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from scipy import stats  # noqa: E402
from scipy.integrate import solve_ivp  # noqa: E402
from scipy.special import gamma  # noqa: E402

import pypack  # noqa: E402
from pypack import analysis  # noqa: E402
from pypack.physics import effective_modulus, scene_collision_time  # noqa: E402

HERE = Path(__file__).resolve().parent

# --------------------------------------------------------------------------------------
# Collision level
# --------------------------------------------------------------------------------------

RHO, YOUNG, POISSON = 1000.0, 1.0e8, 0.25
E_STAR = effective_modulus(YOUNG, POISSON, YOUNG, POISSON)     # pair and wall alike
#: Exact Hertz constant: t_c = C [(m*)^2 / (r* E*^2 v)]^(1/5) (eq. 23 prints 2.87).
HERTZ_C = 2.0 * math.sqrt(math.pi) * gamma(1.4) / gamma(0.9) * (15.0 / 16.0) ** 0.4
INTEGRATORS = ("algorithm2", "forward-euler")
#: Orders are fitted for dt <= FIT_MAX t_c (asymptotic range: forward Euler's contact-time
#: error changes sign near t_c/7).
FIT_MAX = 0.05
LABEL = {"algorithm2": "Algorithm 2", "forward-euler": "forward Euler"}


def sphere_mass(r: float) -> float:
    return RHO * 4.0 / 3.0 * math.pi * r**3


def hertz_time(mstar: float, rstar: float, estar: float, v: float) -> float:
    """Exact contact time of an undamped Hertz collision, s."""
    return HERTZ_C * (mstar**2 / (rstar * estar**2 * v)) ** 0.2


def ode_reference(mstar: float, rstar: float, estar: float, xi: float,
                  v: float) -> tuple[float, float]:
    """(contact time s, restitution) of the two-body SPEC 2 law by solve_ivp, rtol 1e-12.

    The contact ends when the overlap returns to zero (the force is clamped at >= 0, so
    near the end the bodies may already move apart freely while delta > 0, exactly as
    in the core)."""
    k = 4.0 / 3.0 * estar * math.sqrt(rstar)
    c = 2.0 * xi * math.sqrt(2.0 * math.sqrt(rstar) * estar * mstar)
    dmax = (15.0 * mstar * v**2 / (16.0 * estar * math.sqrt(rstar))) ** 0.4
    scale_t = dmax / v

    def rhs(_t: float, y: np.ndarray) -> list[float]:
        d = max(y[0], 0.0)
        return [y[1], -max(0.0, k * d**1.5 + c * d**0.25 * y[1]) / mstar]

    def leave(_t: float, y: np.ndarray) -> float:
        return y[0]

    leave.terminal = True
    leave.direction = -1
    sol = solve_ivp(rhs, (0.0, 20.0 * scale_t), [0.0, v], method="DOP853", events=leave,
                    rtol=1e-12, atol=[1e-15 * dmax, 1e-15 * v], first_step=1e-9 * scale_t)
    return float(sol.t_events[0][0]), -float(sol.y_events[0][0][1]) / v


_SCENES: dict[tuple[Any, ...], pypack.Scene] = {}


def collision_scene(dt: float, xi: float, integrator: str) -> pypack.Scene:
    key = (dt, xi, integrator)
    if key not in _SCENES:
        _SCENES[key] = pypack.Scene.from_dict({
            "domain": {"dimension": 3, "length": 1.0, "width": 1.0, "height": 1.0},
            "particles": {"radius": 0.02, "density": RHO},
            "material": {"young": YOUNG, "poisson": POISSON, "damping": xi, "friction": 0.0},
            "forces": {"gravity": 0.0, "drag": 0.0},
            # deep overlaps at 10 m/s (delta/r ~ 0.14): raise the guard, not the physics
            "dynamics": {"dt": dt, "integrator": integrator, "rotations": False,
                         "max_overlap": 0.6},
        })
    return _SCENES[key]


def collide(kind: str, r: float, xi: float, v: float, dt: float, integrator: str,
            phase: float, t_ref: float) -> tuple[float, float, float, int]:
    """One head-on collision; returns (contact time s, restitution, core s, steps).

    The surfaces meet (2 + phase) steps after the start. Outside contact nothing acts, so
    t_contact = T - gap(T) / v_out - gap0 / v."""
    scene = collision_scene(dt, xi, integrator)
    gap0 = (2.0 + phase) * v * dt
    nsteps = int(math.ceil((gap0 / v + 1.6 * t_ref) / dt)) + 2
    if kind == "pair":
        x = np.full((2, 3), 0.5)
        x[0, 0] -= r + gap0 / 2.0
        x[1, 0] += r + gap0 / 2.0
        vel = np.zeros((2, 3))
        vel[0, 0], vel[1, 0] = v / 2.0, -v / 2.0
        st = pypack.simulate(x, vel, [r, r], scene, nsteps * dt)
        vout = st.velocities[1, 0] - st.velocities[0, 0]
        gap = st.positions[1, 0] - st.positions[0, 0] - 2.0 * r
    else:
        x = np.array([[0.5, 0.5, r + gap0]])
        vel = np.array([[0.0, 0.0, -v]])
        st = pypack.simulate(x, vel, [r], scene, nsteps * dt)
        vout = st.velocities[0, 2]
        gap = st.positions[0, 2] - r
    if not (vout > 0.0 and gap > 0.0):
        raise RuntimeError(f"{kind} collision did not end (dt = {dt:.3g} s)")
    t_contact = nsteps * dt - gap / vout - gap0 / v
    return t_contact, vout / v, st.info["wall_time_s"], st.info["steps"]


@dataclass
class CollisionCase:
    kind: str
    r: float
    xi: float
    v: float
    t_hertz: float      # exact undamped contact time, s (defines dt / t_c)
    t_ref: float        # reference contact time, s
    e_ref: float        # reference restitution


def collision_cases(quick: bool) -> list[CollisionCase]:
    cases = []
    speeds = (0.1, 10.0) if quick else (0.1, 1.0, 10.0)
    for kind in ("pair", "wall"):
        for r in (0.01, 0.02):
            m = sphere_mass(r)
            mstar, rstar = (m / 2.0, r / 2.0) if kind == "pair" else (m, r)
            for xi in (0.0, 0.1):
                for v in speeds:
                    th = hertz_time(mstar, rstar, E_STAR, v)
                    if xi == 0.0:
                        t_ref, e_ref = th, 1.0
                    else:
                        t_ref, e_ref = ode_reference(mstar, rstar, E_STAR, xi, v)
                    cases.append(CollisionCase(kind, r, xi, v, th, t_ref, e_ref))
    return cases


def run_collisions(quick: bool, out: Path) -> dict[str, Any]:
    ratios = ([1 / 5, 1 / 10, 1 / 20, 1 / 50, 1 / 100, 1 / 300] if quick else
              [1 / 5, 1 / 7, 1 / 10, 1 / 14, 1 / 20, 1 / 30, 1 / 50, 1 / 70, 1 / 100,
               1 / 200, 1 / 500, 1 / 1000])
    phases = np.arange(8) / 8.0 if not quick else np.arange(4) / 4.0
    cases = collision_cases(quick)
    # sanity of the ODE reference itself: at xi = 0 it must give Hertz's time and e = 1
    m = sphere_mass(0.01)
    t0, e0 = ode_reference(m / 2, 0.005, E_STAR, 0.0, 1.0)
    ode_check = (abs(t0 / hertz_time(m / 2, 0.005, E_STAR, 1.0) - 1.0), abs(e0 - 1.0))
    rows = []
    for case in cases:
        for integ in INTEGRATORS:
            for ratio in ratios:
                dt = ratio * case.t_hertz
                et, ee, core, steps = [], [], 0.0, 0
                for ph in phases:
                    tc, e, t_core, n = collide(case.kind, case.r, case.xi, case.v, dt, integ,
                                               float(ph), case.t_ref)
                    et.append(tc / case.t_ref - 1.0)
                    ee.append(e / case.e_ref - 1.0)
                    core += t_core
                    steps += n
                et, ee = np.array(et), np.array(ee)
                rows.append({
                    "kind": case.kind, "r": case.r, "xi": case.xi, "v": case.v,
                    "integrator": integ, "dt_over_tc": ratio, "dt": dt,
                    "t_ref": case.t_ref, "e_ref": case.e_ref,
                    "tc_err_rms": float(np.sqrt(np.mean(et**2))),
                    "tc_err_mean": float(np.mean(et)),
                    "e_err_rms": float(np.sqrt(np.mean(ee**2))),
                    "e_err_mean": float(np.mean(ee)),
                    "e_err_max": float(np.max(np.abs(ee))),
                    "steps_per_collision": case.t_ref / dt,
                    "core_s_per_step": core / steps,
                })
    with open(out / "collision_errors.csv", "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(rows[0]))
        w.writeheader()
        for row in rows:
            w.writerow({k: (f"{v:.6g}" if isinstance(v, float) else v) for k, v in row.items()})

    # aggregate over radii and speeds (the law is scale free: errors depend on dt/t_c only)
    agg: dict[tuple[str, float, str], dict[str, np.ndarray]] = {}
    spread = 0.0
    for kind in ("pair", "wall"):
        for xi in (0.0, 0.1):
            for integ in INTEGRATORS:
                sel = [r for r in rows if r["kind"] == kind and r["xi"] == xi
                       and r["integrator"] == integ]
                d: dict[str, np.ndarray] = {}
                for q in ("tc_err", "e_err"):
                    per = np.array([[r[f"{q}_rms"] for r in sel if r["dt_over_tc"] == a]
                                    for a in ratios])
                    d[q] = np.sqrt(np.mean(per**2, axis=1))
                    big = d[q] > 1e-9
                    if np.any(big):
                        rel = np.abs(per[big] / d[q][big, None] - 1.0)
                        spread = max(spread, float(np.max(rel)))
                d["ratio"] = np.array(ratios)
                d["cost_us"] = np.array([np.mean([r["steps_per_collision"] * r["core_s_per_step"]
                                                  for r in sel if r["dt_over_tc"] == a])
                                         for a in ratios]) * 1e6
                d["steps"] = np.array([a ** -1 for a in ratios])
                agg[(kind, xi, integ)] = d

    def order(x: np.ndarray, y: np.ndarray) -> float:
        keep = (x <= FIT_MAX + 1e-12) & (y > 1e-12)
        if keep.sum() < 3:
            return float("nan")
        return float(np.polyfit(np.log(x[keep]), np.log(y[keep]), 1)[0])

    orders = {key: {q: order(d["ratio"], d[q]) for q in ("tc_err", "e_err")}
              for key, d in agg.items()}
    _plot_collisions(agg, out)
    lines = [
        "# Collision level: observed convergence orders",
        "",
        "Slope of log(error) against log(dt/t_c) for dt <= t_c/20 (least squares). Errors are",
        "the RMS over 8 contact phases, r = 0.01 and 0.02 m and v = 0.1, 1, 10 m/s of the",
        "relative errors of the contact time and of the restitution coefficient. References:",
        "xi = 0: Hertz's exact t_c (constant 2.86827) and e = 1; xi = 0.1: solve_ivp (DOP853,",
        "rtol 1e-12) of the two-body equation. The law is scale free, so radius and speed",
        f"do not matter: the per-(r, v) errors differ from the pooled RMS by at most "
        f"{100 * spread:.2g}%.",
        f"The ODE reference at xi = 0 reproduces Hertz's time to {ode_check[0]:.1e} and e = 1 "
        f"to {ode_check[1]:.1e}.",
        "",
        "| collision | xi | integrator | order, contact time | order, restitution "
        "| t_c error at t_c/5 | e error at t_c/5 | t_c error at t_c/20 | e error at t_c/20 |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for (kind, xi, integ), o in orders.items():
        d = agg[(kind, xi, integ)]
        i5 = int(np.argmin(np.abs(d["ratio"] - 0.2)))
        i20 = int(np.argmin(np.abs(d["ratio"] - 0.05)))
        lines.append(f"| {kind} | {xi:g} | {LABEL[integ]} | {o['tc_err']:.2f} | {o['e_err']:.2f} "
                     f"| {d['tc_err'][i5]:.2e} | {d['e_err'][i5]:.2e} "
                     f"| {d['tc_err'][i20]:.2e} | {d['e_err'][i20]:.2e} |")
    e_refs = [c.e_ref for c in cases if c.xi > 0.0]
    lines += ["", f"Reference restitution at xi = 0.1 (ODE): {min(e_refs):.6f} ... "
              f"{max(e_refs):.6f} over all cases (one value: the law is scale free)."]
    lines += ["", "Sign of the errors (phase mean): Algorithm 2 shortens the contact "
              "(t_c error < 0) and its restitution error changes sign with the contact "
              "phase (mean near zero); forward Euler adds energy (e > e_ref) at every dt.", ""]
    (out / "collision_orders.md").write_text("\n".join(lines))
    return {"orders": orders, "agg": agg, "spread": spread, "ode_check": ode_check}


def _plot_collisions(agg: dict, out: Path) -> None:
    colours = {("algorithm2", 0.0): "C0", ("algorithm2", 0.1): "C2",
               ("forward-euler", 0.0): "C3", ("forward-euler", 0.1): "C1"}
    for xname, fname in (("ratio", "collision_convergence.png"),
                         ("cost_us", "collision_work_precision.png")):
        fig, axes = plt.subplots(1, 2, figsize=(11, 4.4))
        for ax, q, title in zip(axes, ("e_err", "tc_err"),
                                ("restitution coefficient", "contact time"), strict=True):
            for (kind, xi, integ), d in agg.items():
                y = np.maximum(d[q], 1e-16)
                ax.loglog(d[xname], y, "-o" if kind == "pair" else "--s", ms=3.5,
                          color=colours[(integ, xi)], lw=1.2,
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
            ax.set_ylabel(f"relative error of the {title} (RMS)")
            ax.set_title(title)
            ax.grid(True, which="both", alpha=0.3)
        axes[0].legend(fontsize=7, ncol=1)
        fig.suptitle("Head-on Hertz collisions, E = 1e8 Pa, r = 0.01-0.02 m, v = 0.1-10 m/s")
        fig.tight_layout()
        fig.savefig(out / fname, dpi=110)
        plt.close(fig)


# --------------------------------------------------------------------------------------
# Pack level
# --------------------------------------------------------------------------------------

REFERENCE = "reference (t_c/50, 2 s)"
#: Is the reference converged in the settling time? Twice longer settling, t_c/20.
CHECK = "check: t_c/20, 4 s"
PAPER = "paper (1e-4 s, 1 s)"


def pack_settings(tc: float, quick: bool) -> dict[str, dict[str, Any]]:
    """Setting name -> scene changes. t_c is the scene's Hertz time (eq. 23)."""
    s: dict[str, dict[str, Any]] = {PAPER: {}}
    for k in (3, 4):
        s[f"dt t_c/{k}"] = {"dynamics.dt": tc / k}
    s["dt t_c/5 (auto)"] = {"dynamics.dt": "auto"}
    for k in (10, 20, 50):
        s[f"dt t_c/{k}"] = {"dynamics.dt": tc / k}
    for t in (0.1, 0.2, 0.35, 0.5, 0.7, 2.0):
        s[f"settle {t:g} s"] = {"dynamics.settle_time": t}
    for k in (6, 7, 8, 9):
        s[f"ke_stop 1e-{k} J"] = {"dynamics.ke_stop": 10.0**-k}
    s["t_c/3, settle 0.5 s"] = {"dynamics.dt": tc / 3, "dynamics.settle_time": 0.5}
    s["t_c/3, settle 0.7 s"] = {"dynamics.dt": tc / 3, "dynamics.settle_time": 0.7}
    s["settle 0.7 s, ke_stop 1e-8 J"] = {"dynamics.settle_time": 0.7, "dynamics.ke_stop": 1e-8}
    s[CHECK] = {"dynamics.dt": tc / 20, "dynamics.settle_time": 4.0}
    s[REFERENCE] = {"dynamics.dt": tc / 50, "dynamics.settle_time": 2.0}
    if quick:
        keep = (PAPER, "dt t_c/5 (auto)", "dt t_c/20", "settle 0.5 s", "ke_stop 1e-6 J",
                "ke_stop 1e-8 J", REFERENCE)
        s = {k: v for k, v in s.items() if k in keep}
    return s


def coordination(pack: pypack.Pack) -> float:
    """Mean particle-particle contacts per particle, 2 M / N, by pypack.analysis (gaps up
    to its CONTACT_TOLERANCE = 1e-3 of the smaller radius count as contacts)."""
    return float(analysis.coordination(pack).mean)


def run_packs(scene: pypack.Scene, settings: dict[str, dict[str, Any]],
              counts: dict[str, int]) -> dict[str, list[dict[str, Any]]]:
    """Packs of every setting (counts[name] of them, seeds 0, 1, ...), interleaved."""
    scenes = {name: scene.replace(**ch) if ch else scene for name, ch in settings.items()}
    results: dict[str, list[dict[str, Any]]] = {name: [] for name in settings}
    t_start = time.perf_counter()
    for seed in range(max(counts.values())):
        for name, sc in scenes.items():
            if seed >= counts[name]:
                continue
            c0, w0 = time.process_time(), time.perf_counter()
            try:
                p = pypack.generate(sc, seed)
            except pypack.PypackError as exc:
                results[name].append({"seed": seed, "error": type(exc).__name__})
                continue
            cpu, wall = time.process_time() - c0, time.perf_counter() - w0
            results[name].append({
                "seed": seed, "phi": p.phi, "z": coordination(p),
                "cpu_s": cpu, "wall_s": wall, "steps": p.info["steps"],
                "n_particles": p.info["n_particles"], "n_layers": p.info["n_layers"],
                "max_overlap": p.info["max_overlap"], "dt": p.info["dt"], "error": "",
            })
        print(f"  packs: seed {seed} done, {time.perf_counter() - t_start:.0f} s", flush=True)
    return results


def welch(a: np.ndarray, b: np.ndarray) -> tuple[float, float]:
    """Mean difference a - b and the half-width of its 95% Welch interval."""
    va, vb = a.var(ddof=1) / a.size, b.var(ddof=1) / b.size
    df = (va + vb) ** 2 / (va**2 / (a.size - 1) + vb**2 / (b.size - 1))
    return float(a.mean() - b.mean()), float(stats.t.ppf(0.975, df) * math.sqrt(va + vb))


def analyse_packs(results: dict[str, list[dict[str, Any]]], tc: float, out: Path,
                  tol: float = 0.005) -> dict[str, Any]:
    with open(out / "pack_packs.csv", "w", newline="") as fh:
        fields = ["setting", "seed", "phi", "z", "cpu_s", "wall_s", "steps", "n_particles",
                  "n_layers", "max_overlap", "dt", "error"]
        w = csv.DictWriter(fh, fieldnames=fields)
        w.writeheader()
        for name, rows in results.items():
            for row in rows:
                w.writerow({"setting": name, **{k: (f"{v:.6g}" if isinstance(v, float) else v)
                                                for k, v in row.items()}})
    ok = {n: [r for r in rows if not r["error"]] for n, rows in results.items()}
    ref = ok[REFERENCE]
    ref_phi = np.array([r["phi"] for r in ref])
    ref_z = np.array([r["z"] for r in ref])
    table = []
    for name, rows in ok.items():
        if len(rows) < 2:
            table.append({"name": name, "n": len(rows), "failed": len(results[name]) - len(rows)})
            continue
        phi = np.array([r["phi"] for r in rows])
        z = np.array([r["z"] for r in rows])
        d_phi, h_phi = welch(phi, ref_phi) if name != REFERENCE else (0.0, 0.0)
        d_z, h_z = welch(z, ref_z) if name != REFERENCE else (0.0, 0.0)
        table.append({
            "name": name, "n": len(rows), "failed": len(results[name]) - len(rows),
            "dt": rows[0]["dt"], "phi": phi.mean(), "phi_sd": phi.std(ddof=1),
            "d_phi": d_phi, "h_phi": h_phi, "z": z.mean(), "d_z": d_z, "h_z": h_z,
            "cpu": float(np.mean([r["cpu_s"] for r in rows])),
            "wall": float(np.mean([r["wall_s"] for r in rows])),
            "layers": float(np.mean([r["n_layers"] for r in rows])),
            "n_part": float(np.mean([r["n_particles"] for r in rows])),
            "steps": float(np.mean([r["steps"] for r in rows])),
        })
    paper = next(t for t in table if t["name"] == PAPER)
    for t in table:
        if "d_phi" not in t:
            continue
        t["speedup"] = paper["cpu"] / t["cpu"]
        t["consistent"] = t["name"] != REFERENCE and abs(t["d_phi"]) <= tol
        t["proven"] = t["name"] != REFERENCE and abs(t["d_phi"]) + t["h_phi"] <= tol
        t["significant"] = abs(t["d_phi"]) > t["h_phi"]
    scatter = float(np.median([t["phi_sd"] for t in table if "phi_sd" in t]))
    good = [t for t in table if t.get("consistent")]
    best = min(good, key=lambda t: t["cpu"]) if good else None
    proven = [t for t in table if t.get("proven")]
    best_proven = min(proven, key=lambda t: t["cpu"]) if proven else None
    _plot_packs(table, scatter, tol, out)

    lines = [
        "# Pack level: error of phi and Z against a converged reference, and cost",
        "",
        f"Scene: workflows/accuracy/scene.toml (example 5.2 material, forces and radii, "
        f"0.4 m x 0.2 m). t_c = {tc:.3e} s (eq. 23, smallest particles, v = sqrt(2 g h0)); "
        f"the paper's dt = 1e-4 s is t_c/{tc / 1e-4:.2f}. Reference: {REFERENCE}, "
        f"{len(ref)} packs. Other settings: {paper['n']} packs each ('{CHECK}': "
        f"{len(ok.get(CHECK, []))}, a check that the reference's 2 s of settling are enough), "
        "the same seeds.",
        "",
        "d phi, d Z: mean of the setting minus mean of the reference, with the half-width of "
        "the 95% Welch confidence interval. Z = mean contacts per particle "
        "(pypack.analysis.coordination, all particles). CPU: mean "
        "CPU seconds per pack (one thread); speed-up = CPU(paper) / CPU(setting).",
        "Verdict: 'ok' = |d phi| <= 0.005; 'ok*' = also the whole 95% CI inside +-0.005; "
        "'off' = |d phi| > 0.005 and significant (CI excludes 0); 'off?' = |d phi| > 0.005 "
        "but not significant.",
        "",
        "| setting | dt (s) | packs | phi (mean +- sd) | d phi +- 95% CI | Z | d Z +- 95% CI "
        "| layers | CPU s/pack | wall s/pack | speed-up | verdict |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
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
    return {"table": table, "best": best, "paper": paper, "scatter": scatter,
            "resolution": resolution}


def _group_colour(name: str) -> str:
    if name == PAPER:
        return "k"
    if name.startswith("dt"):
        return "C0"
    if name.startswith("settle") and "ke_stop" not in name:
        return "C2"
    if name.startswith("ke_stop"):
        return "C3"
    return "C1"


def _plot_packs(table: list[dict[str, Any]], scatter: float, tol: float, out: Path) -> None:
    """|d phi| and |d Z| against CPU time, log-log; points numbered, names listed."""
    rows = [t for t in table if "d_phi" in t and t["name"] != REFERENCE]
    fig = plt.figure(figsize=(13, 5.2))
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
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("CPU time per pack, s (one thread)")
        ax.set_ylabel(f"{label}, mean of the packs, with 95% CI")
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
    plt.close(fig)


def read_pack_csv(path: Path) -> dict[str, list[dict[str, Any]]]:
    """The per-pack rows of pack_packs.csv, as run_packs returns them."""
    results: dict[str, list[dict[str, Any]]] = {}
    with open(path, newline="") as fh:
        for row in csv.DictReader(fh):
            name = row.pop("setting")
            rec: dict[str, Any] = {"seed": int(row["seed"]), "error": row["error"]}
            if not row["error"]:
                for k in ("phi", "z", "cpu_s", "wall_s", "max_overlap", "dt"):
                    rec[k] = float(row[k])
                for k in ("steps", "n_particles", "n_layers"):
                    rec[k] = int(row[k])
            results.setdefault(name, []).append(rec)
    return results


# --------------------------------------------------------------------------------------

def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="a smoke run: fewer cases and packs")
    ap.add_argument("--packs", type=int, default=None, help="packs per setting (default 24)")
    ap.add_argument("--ref-packs", type=int, default=None, help="reference packs (default 24)")
    ap.add_argument("--check-packs", type=int, default=None,
                    help="packs of the long-settling check (default 12)")
    ap.add_argument("--out", type=Path, default=HERE / "results")
    ap.add_argument("--skip-collisions", action="store_true")
    ap.add_argument("--skip-packs", action="store_true")
    ap.add_argument("--reanalyse", action="store_true",
                    help="redo the pack tables and figure from OUT/pack_packs.csv")
    args = ap.parse_args(argv)
    packs = args.packs or (4 if args.quick else 24)
    ref_packs = args.ref_packs or (4 if args.quick else 24)
    check_packs = args.check_packs or (0 if args.quick else 12)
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
        counts = {name: packs for name in settings}
        counts[REFERENCE] = ref_packs
        if CHECK in counts:
            counts[CHECK] = check_packs
        print(f"pack level: {len(settings)} settings, {packs} packs "
              f"({ref_packs} reference, {check_packs} check) ...", flush=True)
        if args.reanalyse:
            results = read_pack_csv(args.out / "pack_packs.csv")
        else:
            results = run_packs(scene, settings, counts)
        analyse_packs(results, tc, args.out)
        t2 = time.perf_counter()
        when = ("re-analysed from pack_packs.csv (CPU times per pack are the original run's)"
                if args.reanalyse else f"Run time of the pack part: {t2 - t1:.0f} s.")
        summary += ["## Pack level", "", (args.out / "pack_table.md").read_text().split("\n", 2)[2],
                    when, ""]
    summary.append(f"Total run time: {time.perf_counter() - t0:.0f} s.")
    (args.out / "summary.md").write_text("\n".join(summary) + "\n")
    print((args.out / "summary.md").read_text())
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
