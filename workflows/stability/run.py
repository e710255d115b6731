"""Stability of pypack on stiff and extreme cases, and how it meets wrong input.

One command::

    python workflows/stability/run.py [--quick] [--out DIR]

Every case ends in a *correct pack* (pypack.testing.checks.check_pack finds no problem),
a *clear error* (a pypack exception of the expected type naming the parameter, the RSA
limit or the stable step) or a *finding* (anything else). Sections: stiff contacts; the
largest stable dt / t_c of a head-on collision (pypack.testing.collision.energy_ratio)
and of a settled bed (pypack.testing.checks.total_energy); extreme sizes and parameters;
wrong input. Scenes and case tables: cases.toml; every check: README.md. Outputs
(results/): limits.md, cases.md, wrong_input.md, findings.md, cases.csv, stable_dt.png.
"""

from __future__ import annotations

import argparse
import copy
import math
import subprocess
import sys
import time
import tomllib
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.figure import Figure

import pypack
from pypack.analysis.contacts import contacts_per_particle
from pypack.bench.tables import markdown_table, write_csv
from pypack.scene.container import set_dotted
from pypack.scene.physics import hertz_step, masses, scene_collision_time
from pypack.testing.checks import brute_force_pairs, check_pack, total_energy
from pypack.testing.collision import energy_ratio, hertz_time

HERE = Path(__file__).resolve().parent


@dataclass
class Run:
    """One run: the tables of cases.toml, the mode, and the rows of cases.md (``cases``)
    and wrong_input.md (``wrong``) recorded so far."""

    tables: dict[str, Any]
    quick: bool
    cases: list[dict[str, Any]] = field(default_factory=list)
    wrong: list[dict[str, Any]] = field(default_factory=list)

    def scene(self, name: str, **changes: Any) -> pypack.Scene:
        """The base scene ``name`` of cases.toml with dotted-key changes."""
        scene = pypack.Scene.from_dict(copy.deepcopy(self.tables["scenes"][name]))
        return scene.replace(**changes) if changes else scene

    def record(self, section: str, case: str, expected: str,
               scene: pypack.Scene | Callable[[], pypack.Scene], seed: int = 0,
               hertz: bool = False, note: str = "") -> dict[str, Any]:
        """Generate a pack of the scene (or of the one a callable builds) and classify it.
        expected: 'pack', 'loose', an exception name, or alternatives joined by '|'; hertz:
        an UnstableStepError must name the scene's Hertz step. Returns the row (and pack)."""
        c0, allowed = time.process_time(), expected.split("|")
        row = dict.fromkeys(("phi", "n", "layers", "overlap", "settled", "z", "message"), "")
        row.update(section=section, case=case, expected=expected, note=note)
        try:
            pack = pypack.generate(scene() if callable(scene) else scene, seed, yes=True)
            chk = check_pack(pack)
            row.update(outcome="pack", pack=pack, phi=f"{pack.phi:.3f}",
                       n=pack.info["n_particles"], layers=pack.info["n_layers"],
                       overlap=f"{chk.max_overlap:.2g}", settled=f"{chk.settled:.1e}",
                       z=f"{contacts_per_particle(pack.positions, pack.radii):.2f}",
                       message="; ".join(chk.problems))
            bad = [p for p in chk.problems if not ("loose" in allowed and p.startswith("loose"))]
            if {"pack", "loose"} & set(allowed):
                row["verdict"] = "FINDING: suspect pack" if bad else "correct pack"
            else:
                row["verdict"] = ("FINDING: no error, suspect pack" if bad else
                                  "FINDING: no error (pack passes the checks)")
        except Exception as exc:                                  # noqa: BLE001
            name, msg = type(exc).__name__, " ".join(str(exc).split())
            row.update(outcome=name, message=msg[:300])
            row["verdict"] = "clear error" if name in allowed else f"FINDING: {name}"
            if name == "UnstableStepError" and name in allowed and hertz and (
                    "Hertz step" not in msg or f"{hertz_step(scene):.3e}" not in msg):
                row["verdict"] = "FINDING: error without the Hertz step"
        row["cpu_s"] = time.process_time() - c0
        self.cases.append(row)
        print(f"  [{section}] {case}: {row['verdict']} ({row['outcome']}, {row['cpu_s']:.2f} s)",
              flush=True)
        return row

    def expect_parameter_error(self, label: str, key: str, fn: Callable[[], Any]) -> None:
        """Run fn, expecting a ParameterError whose message names key."""
        try:
            res = fn()
            what = "pack" if isinstance(res, pypack.Pack) else type(res).__name__
            verdict, msg = f"FINDING: accepted (returned a {what})", ""
            if isinstance(res, pypack.Pack):
                msg = (f"phi = {res.phi:.3f}, {res.info['n_layers']} layers, "
                       f"{res.info['steps']} steps")
        except pypack.ParameterError as exc:
            msg = str(exc)
            verdict = ("clear ParameterError" if key.lower() in msg.lower() else
                       "FINDING: ParameterError not naming " + key)
        except Exception as exc:                                  # noqa: BLE001
            msg, verdict = f"{type(exc).__name__}: {exc}", f"FINDING: {type(exc).__name__}"
        self.wrong.append({"input": label, "key": key, "verdict": verdict,
                           "message": " ".join(msg.split())[:200]})


# ---- 1. Stiff contacts (each section returns its rows of the limits table)

def stiff(run: Run) -> list[str]:
    moduli, cpu, rows = run.tables["stiff"], {}, []
    for e in moduli["auto_quick"] if run.quick else moduli["auto"]:
        s = run.scene("small", **{"material.young": e, "dynamics.dt": "auto"})
        cpu[e] = run.record("stiff", f"E = {e:.0e} Pa, dt = auto ({hertz_step(s):.2e} s)",
                            "pack", s, 1)["cpu_s"]
    for e in moduli["fixed_quick"] if run.quick else moduli["fixed"]:
        s = run.scene("small", **{"material.young": e, "dynamics.dt": 1e-4})
        rows.append(run.record(
            "stiff", f"E = {e:.1e} Pa, dt = 1e-4 s (= {1e-4 / scene_collision_time(s):.2f} t_c)",
            "UnstableStepError", s, 1, hertz=True))
    silent = [r["case"].split(",")[0] for r in rows if r["outcome"] == "pack"]
    raised = [r["case"].split(",")[0] for r in rows if r["outcome"] == "UnstableStepError"]
    lo, hi = min(cpu), max(cpu)
    return [f"| stiff contacts, dt = auto | E = {lo:.0e} ... {hi:.0e} Pa, 52 discs | correct "
            f"packs; CPU {cpu[lo]:.2f} s ... {cpu[hi]:.2f} s (dt ~ E^-0.4) | (cost only) |",
            f"| stiff contacts, fixed dt = 1e-4 s | {len(rows)} moduli | UnstableStepError "
            f"naming the Hertz step from {raised[0] if raised else '-'} (before the run when dt "
            f"> t_c/3); silent pack for {', '.join(silent) if silent else 'none'} | "
            "UnstableStepError |"]


# ---- 2. Largest stable dt / t_c

def collision_energy_ratio(run: Run, ratio: float, xi: float, integrator: str,
                           phases: int) -> float:
    """Mean over contact phases of e^2 of the head-on pair of cases.toml at v = 1 m/s with
    dt = ratio t_c (Hertz's exact contact time); inf when the core stops."""
    s = run.scene("collision")
    tc = hertz_time(s, 1.0, exact=True)
    s = s.replace(**{"material.damping": xi, "dynamics.integrator": integrator,
                     "dynamics.dt": ratio * tc})
    return energy_ratio(s, 1.0, phases=phases, after=(2.0 + 4.0 * ratio) * tc)


def bed_stable(bed: pypack.Pack, ratio: float, xi: float, integrator: str,
               conservative: bool) -> bool:
    """Run the settled bed 0.2 s at dt = ratio t_c (the scene's eq. 23 time) in 10 chunks:
    stable without UnstableStepError, non-finite state, or a rise of the total energy by
    more than the work of lifting the bed by 1e-3 diameters."""
    changes = {"material.damping": xi, "dynamics.integrator": integrator}
    if conservative:
        changes.update({"material.friction": 0.0, "forces.drag": 0.0})
    s = bed.scene.replace(**changes)
    s = s.replace(**{"dynamics.dt": ratio * scene_collision_time(s)})
    x, v, w, r = bed.positions, bed.velocities, bed.spins, bed.radii
    tol = 1e-3 * float(np.sum(masses(r, s.particles.density))) * s.forces.gravity * 2.0 \
        * float(np.mean(r))
    e0 = total_energy(x, v, r, s, w)
    for _ in range(10):
        try:
            st = pypack.simulate(x, v, r, s, 0.02, spins=w)
        except pypack.UnstableStepError:
            return False
        x, v, w = st.positions, st.velocities, st.spins
        if not np.all(np.isfinite(x)) or total_energy(x, v, r, s, w) - e0 > tol:
            return False
    return True


def largest_stable(test: Callable[[float], bool], grid: np.ndarray,
                   iterations: int) -> str:
    """Scan the grid upwards to the first failure, then bisect (in log) between the last
    pass and it: the largest stable ratio found and the smallest failing one, as text."""
    last_ok = None
    for g in grid:
        if test(float(g)):
            last_ok = float(g)
            continue
        if last_ok is None:
            return f"< {float(g):.2g} (fails at the smallest tried)"
        lo, hi = last_ok, float(g)
        for _ in range(iterations):
            mid = math.sqrt(lo * hi)
            lo, hi = (mid, hi) if test(mid) else (lo, mid)
        return f"{lo:.3g} (fails at {hi:.3g})"
    return f">= {float(grid[-1]):.3g}"


def stable_steps(run: Run, out: Path) -> list[str]:
    """The largest stable dt / t_c of a collision and of a resting bed; stable_dt.png."""
    quick, rows, curves = run.quick, [], {}
    phases = 8 if quick else 16
    names = {"algorithm2": "Algorithm 2", "forward-euler": "forward Euler"}
    for integ, name in names.items():
        for xi in (0.0, 0.1):
            def ratio(a: float, xi: float = xi, integ: str = integ) -> float:
                return collision_energy_ratio(run, a, xi, integ, phases)
            found = largest_stable(lambda a, ratio=ratio: ratio(a) <= 1.01,
                                   np.geomspace(1e-4, 3.0, 16 if quick else 31), 6 if quick else 10)
            xs = np.geomspace(1e-3, 3.0, 25)
            curves[(integ, xi)] = (xs, [ratio(a) for a in xs])
            print(f"  [stable dt] collision {integ} xi={xi}: {found}", flush=True)
            rows.append(f"| stable dt / t_c, {name}, xi = {xi:g}, collision | head-on pair, "
                        f"16 contact phases, <e^2> <= 1.01 | {found} | energy grows per "
                        "collision |")
    base = run.scene("small")                   # settled 0.5 s more with xi = 0.5
    p = pypack.generate(base, 3, yes=True)
    st = pypack.simulate(p.positions, p.velocities, p.radii,
                         base.replace(**{"material.damping": 0.5}), 0.5, spins=p.spins)
    bed = pypack.Pack(base, st.positions, p.radii, st.velocities, st.spins, p.layer, p.phi)
    for integ, name in names.items():
        for xi, cons, what in ((0.1, False, "xi = 0.1, mu = 0.2, drag"),
                               (0.0, True, "xi = mu = drag = 0")):
            found = largest_stable(
                lambda a, xi=xi, integ=integ, cons=cons: bed_stable(bed, a, xi, integ, cons),
                np.geomspace(0.01, 5.0, 14 if quick else 28), 5 if quick else 8)
            print(f"  [stable dt] bed {integ} xi={xi}: {found}", flush=True)
            rows.append(f"| stable dt / t_c, {name}, {what}, resting bed | 52 settled discs, "
                        f"0.2 s, total energy | {found} | energy grows exponentially / "
                        "UnstableStepError |")
    fig = Figure(figsize=(6.5, 4.2))
    ax = fig.subplots()
    for (integ, xi), (xs, ys) in curves.items():
        ax.loglog(xs, np.minimum(np.array(ys, dtype=float), 1e4), "-o", ms=3,
                  label=f"{integ}, xi = {xi:g}")
    ax.axhline(1.01, color="grey", ls="--", lw=1)
    ax.set(xlabel="dt / t_c", ylabel="energy out / energy in, mean over contact phases")
    ax.set_title("Head-on Hertz collision (v = 1 m/s, r = 0.01 m): energy gain against the "
                 "step\n(plotted at 1e4: the core stopped with UnstableStepError)", fontsize=9)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out / "stable_dt.png", dpi=110)
    return rows


# ---- 3. Extreme sizes

def sizes(run: Run) -> list[str]:
    sec, rows = "sizes", []
    s, mono = run.scene("ratio"), run.scene("ratio", **{"particles": {"radius": 0.008}})
    row = run.record(sec, "Gaussian radii in [0.002, 0.02] m (1:10), phi0 = 0.35, dt = auto",
                     "pack", s)
    row_m = run.record(sec, "same scene, congruent r = 0.008 m (cost baseline)", "pack", mono)
    s2, rsa = run.scene("ratio", **{"dynamics.dt": 1e-4}), "pack|RSASaturationError"
    run.record(sec, "1:10 radii with dt = 1e-4 s (t_c/5 of the smallest is "
               f"{hertz_step(s2):.1e} s)", "UnstableStepError", s2, hertz=True)
    per_try = {"layers.density": 0.4, "layers.placement": "per-try"}
    phi40 = run.record(sec, "1:10 radii, phi0 = 0.40 in h0 = 5 r_max, placement = per-try", rsa,
                       run.scene("ratio", **per_try), note="a new radius on every RSA try")
    keep = run.record(sec, "1:10 radii, phi0 = 0.40, per-try, layers.keep_radius = true", rsa,
                      run.scene("ratio", **per_try, **{"layers.keep_radius": True}),
                      note="a drawn radius is kept: one that finds no room ends the layer")
    run.record(sec, "1:10 radii, phi0 = 0.40, placement = law (default)", rsa, run.scene(
        "ratio", **{"layers.density": 0.4}), note="drawn first, largest first, rest carried")
    if p := row.get("pack"):
        x, r = p.positions, p.radii
        pairs = {tuple(q) for q in brute_force_pairs(x, r, skin=0.2 * r.max()).tolist()}
        grid = {tuple(q) for q in pypack.neighbour_pairs(x, r, skin=0.2 * r.max()).tolist()}
        mono_ns = (1e9 * row_m["cpu_s"] / row_m["pack"].info["particle_steps"]
                   if "pack" in row_m else 0.0)
        rows.append(
            f"| size ratio | Gaussian 1:10 (r {r.min():.4f} ... {r.max():.4f} m), N = "
            f"{p.info['n_particles']}, dt = auto | correct pack; cell grid "
            f"{'equals' if grid == pairs else 'DIFFERS FROM'} brute force ({len(pairs)} pairs); "
            f"{1e9 * row['cpu_s'] / p.info['particle_steps']:.0f} ns per particle-step vs "
            f"{mono_ns:.0f} monodisperse; CPU {row['cpu_s']:.2f} s, dt = auto "
            f"{hertz_step(s):.2e} s (set by r_min) vs {hertz_step(mono):.2e} s monodisperse | "
            f"phi0 = 0.40 in h0 = 5 r_max: {phi40['outcome']}; with layers.keep_radius = true: "
            f"{keep['outcome']} |")
    t0, t1 = run.scene("tiny", **{"forces.drag": 0.0}), run.scene("tiny")
    run.record(sec, f"r = 1e-4 m, drag 0, dt = auto ({hertz_step(t0):.2e} s)", "pack", t0)
    mass = float(masses([1e-4], t1.particles.density)[0])
    limit = 2 * mass / t1.forces.drag
    run.record(sec, f"r = 1e-4 m, paper drag 0.005 N s/m, dt = auto (Hertz step {hertz_step(t1):.2e}"
               f" s > drag limit 2 m/c = {limit:.2e} s)", "pack|ParameterError", t1,
               note="dt = auto takes the drag step m/c: the layers hover as with dt = 1e-6 s")
    run.record(sec, "r = 1e-4 m, paper drag, dt = 1e-6 s (overdamped: terminal speed "
               f"{mass * 2.0 / t1.forces.drag:.1e} m/s)", "pack|ParameterError",
               run.scene("tiny", **{"dynamics.dt": 1e-6}),
               note="each layer hovers where RSA put it (generate warns: UnsettledPackWarning)")
    rows.append(f"| tiny particles | r = 1e-4 m, L = 40 r, dt = auto | correct pack with drag = "
                f"0; with the paper's drag 0.005 N s/m the Hertz step exceeds the drag limit 2 m/c "
                f"= {limit:.2e} s, dt = auto takes the drag step m/c, and the layers hover at "
                "their terminal speed (loose, unsettled packs, as with dt = 1e-6 s) | scale the "
                "drag with the particle (c ~ r) |")
    if not run.quick:
        row = run.record(sec, "tall 2D pack H_d / r = 500 (L = 0.1 m, r = 0.01 m)", "pack",
                         run.scene("tall"))
        if p := row.get("pack"):
            rows.append(f"| tall pack | H_d / r = 500 (L = 0.1 m, H_d = 5 m), N = "
                        f"{p.info['n_particles']}, {p.info['n_layers']} layers | correct pack, "
                        f"phi {p.phi:.3f}, max overlap {p.info['max_overlap']:.3g} r (bottom), "
                        f"CPU {row['cpu_s']:.1f} s | cost ~ layers x N |")
    return rows


# ---- 4. Extreme parameters

def parameters(run: Run) -> list[str]:
    sec = "parameters"
    for c in run.tables["material"]:
        run.record(sec, c["case"], c.get("expected", "pack"),
                   lambda ch=c["changes"]: run.scene("small", **ch), note=c.get("note", ""))
    small = run.scene("small")
    weight = float(masses([0.01], small.particles.density)[0]) * small.forces.gravity
    for beta in (6.0, 12.0):
        for fac in (1.0, 1000.0) if run.quick else (1.0, 10.0, 1000.0):
            nf = {"alpha2": fac * weight * 0.02**beta, "beta2": beta, "cutoff": 0.025}
            run.record(sec, f"near-field repulsion beta = {beta:g}, force at contact {fac:g} "
                       "m g, cut-off 2.5 r", "pack", run.scene("small", **{"forces.nearfield": nf}),
                       note="" if fac <= 1 else "repulsion beyond the weight: nothing jams")
    reached = 0.0
    for phi0 in (0.45, 0.5, 0.52, 0.54, 0.547, 0.56):
        row = run.record(sec, f"phi0 = {phi0:g} (h0 = 7.5 d, L = 15 d)", "pack|RSASaturationError",
                         run.scene("slab", **{"layers.density": phi0}))
        reached = max(reached, phi0) if row["outcome"] == "pack" else reached
    for a1 in (1e-6, 1e-5):
        nf = {"alpha1": a1, "beta1": 2.0, "cutoff": 0.03}
        run.record(sec, f"g = 0, near-field attraction alpha1 = {a1:g} N m^2, beta1 = 2, "
                   "cut-off 3 r, dt = 1e-4 s", "loose",
                   run.scene("small", **{"forces.gravity": 0.0, "forces.nearfield": nf}),
                   note="no force pulls the layers down: clusters, no compaction")
    run.record(sec, "g = 0 with dt = auto", "ParameterError", run.scene("small", **{
        "forces.gravity": 0.0, "dynamics.dt": "auto",
        "forces.nearfield": {"alpha1": 1e-6, "beta1": 2.0, "cutoff": 0.03}}))
    return [f"| phi0 (RSA) | 0.45 ... 0.56, h0 = 7.5 d, L = 15 d | packs up to phi0 = "
            f"{reached:g} | RSASaturationError naming the limit |",
            *run.tables["limits"]["parameters"]]


# ---- 5. Wrong input

def wrong_input(run: Run) -> None:
    table, small = run.tables["wrong"], dict(run.tables["scenes"]["small"],
                                             dynamics={"settle_time": 0.2})

    def gen(key: str, value: Any) -> Callable[[], Any]:
        data = copy.deepcopy(small)
        set_dotted(data, key, value)
        return lambda: pypack.generate(pypack.Scene.from_dict(data), 0, yes=True)

    for group, values, tail in (("non_finite", (math.nan, math.inf), ""),
                                ("non_positive", (0.0, -0.01), " (empty / negative)")):
        for key, value in ((k, v) for k in table[group] for v in values):
            run.expect_parameter_error(f"{key} = {value:g}{tail}", key, gen(key, value))
    for c in table["scene"]:
        run.expect_parameter_error(c["input"], c["key"], gen(c.get("set", c["key"]), c["value"]))
    s = pypack.Scene.from_dict(small)
    for c in table["simulate"]:
        a = {"spins": None, **table["simulate_default"], **c}
        x, v = (a[k] if len(a[k]) else np.zeros((0, 2)) for k in ("positions", "velocities"))
        run.expect_parameter_error(f"simulate: {c['input']}", c["key"], lambda a=a, x=x, v=v:
                                   pypack.simulate(x, v, a["radii"], s, a["duration"],
                                                   spins=a["spins"]))
    # A particle 1e8 m up, in a child process: it may crash the interpreter.
    proc = subprocess.run([sys.executable, "-c", table["far_away"]], capture_output=True,
                          text=True, timeout=300)
    last = (proc.stderr.strip().splitlines() or [""])[-1]
    verdict, msg = (
        ("accepted (returned a State)", proc.stdout.strip()) if proc.returncode == 0 else
        (f"FINDING: crash (signal {-proc.returncode})", "segmentation fault")
        if proc.returncode < 0 else
        ("clear ParameterError" if "ParameterError" in last and "position" in last else
         "FINDING: " + last.split(":")[0], last))
    run.wrong.append({"input": "simulate: a particle at y = 1e8 m (finite, far away)",
                      "key": "positions", "verdict": verdict, "message": msg[:200]})


# ---- Reports

def md_table(rows: list[dict[str, Any]], cols: list[tuple[str, str]]) -> list[str]:
    """Lines of a markdown table of ``rows``: one column per (key, heading), floats .2f."""
    cells = [[f"{v:.2f}" if isinstance(v, float) else v for v in (r.get(k, "") for k, _ in cols)]
             for r in rows]
    return markdown_table([h for _, h in cols], cells).splitlines()


def write_reports(out: Path, run: Run, limits: list[str], elapsed: float) -> None:
    cases, wrong = run.cases, run.wrong
    cols = ["section", "case", "expected", "outcome", "verdict", "phi", "n", "layers",
            "overlap", "settled", "z", "cpu_s", "message", "note"]
    write_csv(out / "cases.csv", cases, fields=cols, digits=3, extra="ignore")
    heads = {"n": "N", "overlap": "max overlap / r", "settled": "KE/(N m g d)", "z": "Z",
             "cpu_s": "CPU s", "message": "message / failed checks"}
    lines = ["# Stability cases", "",
             "Checks of a pack (pypack.testing.checks.check_pack): finite state; no particle "
             "through a wall (5% of r); largest pair overlap (brute force) < 5% of the smaller "
             "radius; settled (KE per particle < 1% of m g d); H_d reached; in 2D "
             "0.70 < phi < 0.92 (jammed). See run.py.", ""]
    lines += md_table(cases, [(k, heads.get(k, k)) for k in cols if k != "layers"])
    (out / "cases.md").write_text("\n".join(lines) + "\n")
    lines = ["# Wrong input", "", "Each must raise ParameterError naming the parameter.", ""]
    lines += md_table(wrong, [("input", "input"), ("verdict", "verdict"), ("message", "message")])
    (out / "wrong_input.md").write_text("\n".join(lines) + "\n")
    findings = [r for r in cases if r["verdict"].startswith("FINDING")]
    wfind = [r for r in wrong if r["verdict"].startswith("FINDING")]
    lines = ["# Findings (what the core should fix)", ""]
    lines += [f"- [{r['section']}] {r['case']}: {r['verdict']} -- {r['outcome']}"
              f"{': ' + r['message'][:160] if r['message'] else ''}"
              f"{' (' + r['note'] + ')' if r['note'] else ''}" for r in findings]
    lines += [f"- [wrong input] {r['input']}: {r['verdict']} -- {r['message'][:160]}"
              for r in wfind]
    (out / "findings.md").write_text("\n".join(lines) + "\n")
    lines = ["# Limits", "",
             f"{len(cases) - len(findings)} of {len(cases)} cases end in a correct pack or a "
             f"clear error; {len(wrong) - len(wfind)} of {len(wrong)} wrong inputs raise a "
             "clear ParameterError. Details: cases.md, wrong_input.md, findings.md.", "",
             "| limit | tested | result | beyond |", "|---|---|---|---|", *limits,
             "", f"Run time of the workflow: {elapsed:.0f} s.", ""]
    (out / "limits.md").write_text("\n".join(lines) + "\n")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer cases, no tall pack")
    ap.add_argument("--out", type=Path, default=HERE / "results")
    args = ap.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    t0, run = time.perf_counter(), Run(tomllib.loads((HERE / "cases.toml").read_text()), args.quick)
    print("stiff contacts ...", flush=True)
    limits_stiff = stiff(run)
    print("largest stable steps ...", flush=True)
    limits = stable_steps(run, args.out) + limits_stiff
    print("extreme sizes ...", flush=True)
    limits += sizes(run)
    print("extreme parameters ...", flush=True)
    limits += parameters(run)
    print("wrong input ...", flush=True)
    wrong_input(run)
    write_reports(args.out, run, limits, time.perf_counter() - t0)
    print((args.out / "limits.md").read_text())
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
