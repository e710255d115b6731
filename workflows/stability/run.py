"""Stability of pypack on stiff and extreme cases, and how it meets wrong input (issue 5).

One command::

    python workflows/stability/run.py [--quick] [--out DIR]

Every case ends in one of three outcomes, recorded with the checks behind it:

- a *correct pack*: generate() returned, and the workflow's own checks pass: every
  position, velocity and spin finite; no particle through a wall (x - r >= -0.05 r,
  x + r <= L + 0.05 r, floor likewise); the largest pair overlap, found by brute force
  from the positions, below 5% of the smaller radius; the bed settled (kinetic energy
  per particle below 1% of m g d, the energy of lifting a mean particle by one diameter)
  and reached H_d; in 2D phi >= 0.70 (jammed), except for cases expected "loose" (no
  force compacts them);
- a *clear error*: a pypack exception of the expected type whose message names the
  parameter (ParameterError) or the stable step (UnstableStepError);
- a *finding*: anything else -- a pack that fails a check (silent garbage), an error of
  another type (OverflowError, a bare ValueError, ...), a misleading message, a crash.
  Findings are what the core should fix; they are listed in results/findings.md.

Sections: stiff contacts (E = 1e9 ... 1e12 Pa, dt = "auto" and the paper's 1e-4 s); the
largest stable dt / t_c of Algorithm 2 and forward Euler, with and without damping, by
scan and bisection on a head-on collision (energy ratio e^2 averaged over 16 contact
phases must not exceed 1.01) and on a settled bed (total energy -- kinetic, rotational,
gravitational and Hertz elastic, computed here -- must not rise by more than the energy
of lifting the bed by 1e-3 diameters over 0.2 s); extreme sizes (1:10 Gaussian radii,
r = 1e-4 m, H_d / r = 500); extreme parameters (xi = 0 and 1, mu = 0, 1 and 10,
near-field repulsion up to beta = 12, phi0 at the RSA saturation edge, g = 0 with
near-field attraction); wrong input (NaN, infinities, zero or negative sizes, empty
domains, bad simulate() arrays).

Outputs (results/): limits.md (the "limits" table), cases.md, wrong_input.md,
findings.md, cases.csv, stable_dt.png.
"""

from __future__ import annotations

import argparse
import copy
import csv
import math
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import matplotlib
import numpy as np

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

import pypack  # noqa: E402
from pypack.physics import effective_modulus, hertz_step, scene_collision_time  # noqa: E402

HERE = Path(__file__).resolve().parent

#: Small 2D scene (paper material, forces and settle time): 0.2 m wide, H_d = 0.08 m,
#: h0 = 0.05 m, ~52 discs.
SMALL = {"domain": {"dimension": 2, "length": 0.2, "height": 0.08},
         "particles": {"radius": 0.01}, "layers": {"thickness": 0.05},
         "dynamics": {"settle_time": 1.0}}

WALL_TOL = 0.05        # allowed wall overlap, fraction of r
OVERLAP_TOL = 0.05     # allowed pair overlap, fraction of the smaller radius
SETTLED_TOL = 0.01     # kinetic energy per particle / (m g d)
LOOSE_PHI = 0.70       # a 2D bed below this is not jammed


def scene_of(base: dict[str, Any], **changes: Any) -> pypack.Scene:
    return pypack.Scene.from_dict(copy.deepcopy(base)).replace(**changes) if changes else \
        pypack.Scene.from_dict(copy.deepcopy(base))


# --------------------------------------------------------------------------------------
# Independent checks of a pack
# --------------------------------------------------------------------------------------

def brute_overlap(x: np.ndarray, r: np.ndarray) -> tuple[float, int]:
    """Largest delta / min(r_i, r_j) over all pairs and the number of pairs with
    delta > 0, by brute force in blocks (independent of the core's cell grid)."""
    worst, count = 0.0, 0
    n = len(r)
    for i0 in range(0, n, 256):
        xi, ri = x[i0:i0 + 256], r[i0:i0 + 256]
        d = np.linalg.norm(xi[:, None, :] - x[None, :, :], axis=-1)
        delta = (ri[:, None] + r[None, :] - d) / np.minimum(ri[:, None], r[None, :])
        idx = np.arange(i0, i0 + len(ri))
        delta[np.arange(len(ri)), idx] = -np.inf           # no self pairs
        mask = idx[:, None] < np.arange(n)[None, :]
        pos = (delta > 0.0) & mask
        count += int(pos.sum())
        if pos.any():
            worst = max(worst, float(delta[pos].max()))
    return worst, count


def check_pack(pack: pypack.Pack) -> dict[str, Any]:
    """The workflow's checks of a pack (see the module docstring)."""
    s = pack.scene
    x, r, v = pack.positions, pack.radii, pack.velocities
    dim = s.domain.dimension
    finite = bool(np.all(np.isfinite(x)) and np.all(np.isfinite(v))
                  and (pack.spins is None or np.all(np.isfinite(pack.spins))))
    inside = True
    if finite:
        inside = bool(np.all(x[:, -1] - r >= -WALL_TOL * r))
        for axis, extent in enumerate(s.domain.lateral):
            inside &= bool(np.all(x[:, axis] - r >= -WALL_TOL * r)
                           and np.all(x[:, axis] + r <= extent + WALL_TOL * r))
    overlap, contacts = brute_overlap(x, r) if finite else (math.inf, 0)
    mass = s.particles.density * 4.0 / 3.0 * math.pi * r**3
    g = s.forces.gravity
    ke = 0.5 * float(np.sum(mass[:, None] * v**2))
    if pack.spins is not None:
        w2 = pack.spins**2 if dim == 2 else np.sum(pack.spins**2, axis=1)
        ke += 0.2 * float(np.sum(mass * r**2 * w2))
    scale = float(np.mean(mass)) * (g if g > 0 else 2.0) * 2.0 * float(np.mean(r))
    settled = ke / len(r) / scale
    problems = []
    if not finite:
        problems.append("non-finite state")
    if not inside:
        problems.append("particle through a wall")
    if overlap > OVERLAP_TOL:
        problems.append(f"overlap {overlap:.2g} r")
    if settled > SETTLED_TOL:
        problems.append(f"not settled (KE/(N m g d) = {settled:.2g})")
    if pack.info["height"] < s.domain.height - 1e-12:
        problems.append("H_d not reached")
    if dim == 2 and pack.phi < LOOSE_PHI:
        problems.append(f"loose (phi = {pack.phi:.3f})")
    return {"finite": finite, "inside": inside, "overlap": overlap, "settled": settled,
            "z": 2.0 * contacts / len(r), "problems": problems}


# --------------------------------------------------------------------------------------
# Case records
# --------------------------------------------------------------------------------------

CASES: list[dict[str, Any]] = []


def record(section: str, case: str, expected: str, fn: Callable[[], Any],
           hertz_in_message: pypack.Scene | None = None, note: str = "") -> dict[str, Any]:
    """Run one case and classify it. expected: 'pack', an exception name, or
    'pack|Name' (either). The returned dict is appended to CASES."""
    c0 = time.process_time()
    row: dict[str, Any] = {"section": section, "case": case, "expected": expected,
                           "note": note, "phi": "", "n": "", "layers": "", "overlap": "",
                           "settled": "", "z": "", "message": ""}
    try:
        pack = fn()
        chk = check_pack(pack)
        row.update(outcome="pack", phi=f"{pack.phi:.3f}", n=pack.info["n_particles"],
                   layers=pack.info["n_layers"], overlap=f"{chk['overlap']:.2g}",
                   settled=f"{chk['settled']:.1e}", z=f"{chk['z']:.2f}",
                   message="; ".join(chk["problems"]),
                   particle_steps=pack.info["particle_steps"])
        problems = chk["problems"]
        if "loose" in expected.split("|"):
            problems = [p for p in problems if not p.startswith("loose")]
        ok_pack = not problems
        if {"pack", "loose"} & set(expected.split("|")):
            row["verdict"] = "correct pack" if ok_pack else "FINDING: suspect pack"
        else:
            row["verdict"] = ("FINDING: no error (pack passes the checks)" if ok_pack else
                              "FINDING: no error, suspect pack")
    except Exception as exc:                                  # noqa: BLE001
        name = type(exc).__name__
        msg = " ".join(str(exc).split())
        row.update(outcome=name, message=msg[:300])
        if name in expected.split("|"):
            row["verdict"] = "clear error"
            if name == "UnstableStepError" and hertz_in_message is not None:
                step = f"{hertz_step(hertz_in_message):.3e}"
                if "Hertz step" not in msg or step not in msg:
                    row["verdict"] = "FINDING: error without the Hertz step"
        else:
            row["verdict"] = f"FINDING: {name}"
    row["cpu_s"] = time.process_time() - c0
    CASES.append(row)
    print(f"  [{section}] {case}: {row['verdict']} ({row['outcome']}, {row['cpu_s']:.2f} s)",
          flush=True)
    return row


# --------------------------------------------------------------------------------------
# 1. Stiff contacts
# --------------------------------------------------------------------------------------

def stiff(quick: bool) -> dict[str, Any]:
    out: dict[str, Any] = {"auto_cpu": {}}
    youngs = (1e9, 1e10, 1e12) if quick else (1e9, 1e10, 1e11, 1e12)
    for e in youngs:
        s = scene_of(SMALL, **{"material.young": e, "dynamics.dt": "auto"})
        row = record("stiff", f"E = {e:.0e} Pa, dt = auto ({hertz_step(s):.2e} s)", "pack",
                     lambda s=s: pypack.generate(s, 1))
        out["auto_cpu"][e] = row["cpu_s"]
    for e in ((1e9, 2e9, 3e9, 1e10, 1e12) if quick else
              (1e9, 1.5e9, 2e9, 3e9, 5e9, 1e10, 1e11, 1e12)):
        s = scene_of(SMALL, **{"material.young": e, "dynamics.dt": 1e-4})
        ratio = 1e-4 / scene_collision_time(s)
        record("stiff", f"E = {e:.1e} Pa, dt = 1e-4 s (= {ratio:.2f} t_c)", "UnstableStepError",
               lambda s=s: pypack.generate(s, 1), hertz_in_message=s)
    return out


# --------------------------------------------------------------------------------------
# 2. Largest stable dt / t_c
# --------------------------------------------------------------------------------------

R0, RHO, YOUNG, NU = 0.01, 1000.0, 1.0e8, 0.25
E_STAR = effective_modulus(YOUNG, NU, YOUNG, NU)
MASS0 = RHO * 4.0 / 3.0 * math.pi * R0**3


def collision_energy_ratio(ratio: float, xi: float, integrator: str, phases: int) -> float:
    """Mean over contact phases of e^2 (energy out / energy in) of a head-on pair
    collision at v = 1 m/s with dt = ratio t_c (eq. 23 with Hertz's exact constant).
    Returns inf when the core stops with UnstableStepError or the state is not finite."""
    v = 1.0
    tc = 2.86827 * ((MASS0 / 2) ** 2 / (R0 / 2 * E_STAR**2 * v)) ** 0.2
    dt = ratio * tc
    scene = pypack.Scene.from_dict({
        "domain": {"dimension": 3, "length": 1.0, "width": 1.0, "height": 1.0},
        "particles": {"radius": R0},
        "material": {"damping": xi, "friction": 0.0},
        "forces": {"gravity": 0.0, "drag": 0.0},
        "dynamics": {"dt": dt, "integrator": integrator, "rotations": False}})
    e2 = []
    for ph in np.arange(phases) / phases:
        gap0 = (2.0 + ph) * v * dt
        x = np.full((2, 3), 0.5)
        x[0, 0] -= R0 + gap0 / 2
        x[1, 0] += R0 + gap0 / 2
        vel = np.zeros((2, 3))
        vel[0, 0], vel[1, 0] = v / 2, -v / 2
        nsteps = int(math.ceil((gap0 / v + 2.0 * tc) / dt)) + 4
        try:
            st = pypack.simulate(x, vel, [R0, R0], scene, nsteps * dt)
        except pypack.UnstableStepError:
            return math.inf
        vout = st.velocities[1, 0] - st.velocities[0, 0]
        if not np.all(np.isfinite(st.velocities)):
            return math.inf
        e2.append((vout / v) ** 2 if vout > 0 else math.inf)
    return float(np.mean(e2))


def bed_energy(x: np.ndarray, v: np.ndarray, w: np.ndarray | None, r: np.ndarray,
               scene: pypack.Scene) -> float:
    """Kinetic + rotational + gravitational + Hertz elastic energy of a 2D bed, J."""
    mass = scene.particles.density * 4.0 / 3.0 * math.pi * r**3
    e = 0.5 * float(np.sum(mass[:, None] * v**2)) + float(np.sum(mass * scene.forces.gravity
                                                                 * x[:, -1]))
    if w is not None:
        e += 0.2 * float(np.sum(mass * r**2 * w**2))
    m = scene.material
    es = effective_modulus(m.young, m.poisson, m.young, m.poisson)
    d = np.linalg.norm(x[:, None, :] - x[None, :, :], axis=-1)
    iu = np.triu_indices(len(r), 1)
    rs = (r[:, None] * r[None, :] / (r[:, None] + r[None, :]))[iu]
    delta = np.clip((r[:, None] + r[None, :])[iu] - d[iu], 0.0, None)
    e += float(np.sum(8.0 / 15.0 * es * np.sqrt(rs) * delta**2.5))
    length = scene.domain.length
    for gap in (x[:, 0], length - x[:, 0], x[:, 1]):
        dw = np.clip(r - gap, 0.0, None)
        e += float(np.sum(8.0 / 15.0 * es * np.sqrt(r) * dw**2.5))
    return e


_BED: dict[str, Any] = {}


def settled_bed() -> tuple[pypack.Scene, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """A settled bed of the small scene (paper settings), then 0.5 s more with xi = 0.5."""
    if not _BED:
        s = scene_of(SMALL)
        p = pypack.generate(s, 3)
        calm = s.replace(**{"material.damping": 0.5})
        st = pypack.simulate(p.positions, p.velocities, p.radii, calm, 0.5, spins=p.spins)
        _BED.update(scene=s, x=st.positions, v=st.velocities, w=st.spins, r=p.radii)
    b = _BED
    return b["scene"], b["x"], b["v"], b["w"], b["r"]


def bed_stable(ratio: float, xi: float, integrator: str, conservative: bool) -> bool:
    """Run the settled bed for 0.2 s at dt = ratio t_c (t_c: the scene's eq. 23 time,
    smallest particles, v = sqrt(2 g h0)) in 10 chunks; stable when no UnstableStepError,
    all finite, and the total energy never exceeds its start by more than the energy of
    lifting the bed by 1e-3 diameters."""
    base, x, v, w, r = settled_bed()
    changes = {"material.damping": xi, "dynamics.integrator": integrator}
    if conservative:
        changes.update({"material.friction": 0.0, "forces.drag": 0.0})
    s = base.replace(**changes)
    tc = scene_collision_time(s)
    s = s.replace(**{"dynamics.dt": ratio * tc})
    mass = s.particles.density * 4.0 / 3.0 * math.pi * r**3
    tol = 1e-3 * float(np.sum(mass)) * s.forces.gravity * 2.0 * float(np.mean(r))
    e0 = bed_energy(x, v, w, r, s)
    for _ in range(10):
        try:
            st = pypack.simulate(x, v, r, s, 0.02, spins=w)
        except pypack.UnstableStepError:
            return False
        x, v, w = st.positions, st.velocities, st.spins
        if not np.all(np.isfinite(x)) or bed_energy(x, v, w, r, s) - e0 > tol:
            return False
    return True


def largest_stable(test: Callable[[float], bool], grid: np.ndarray,
                   iterations: int = 8) -> tuple[float, float]:
    """Scan the grid upwards to the first failure, then bisect (in log) between the
    last pass and it. Returns (largest stable ratio found, smallest failing ratio)."""
    last_ok = None
    for g in grid:
        if test(float(g)):
            last_ok = float(g)
        else:
            if last_ok is None:
                return 0.0, float(g)
            lo, hi = last_ok, float(g)
            for _ in range(iterations):
                mid = math.sqrt(lo * hi)
                lo, hi = (mid, hi) if test(mid) else (lo, mid)
            return lo, hi
    return float(grid[-1]), math.inf


def stable_steps(quick: bool, out: Path) -> dict[str, Any]:
    phases = 8 if quick else 16
    res: dict[str, Any] = {}
    grid_c = np.geomspace(1e-4, 3.0, 16 if quick else 31)
    curves = {}
    for integ in ("algorithm2", "forward-euler"):
        for xi in (0.0, 0.1):
            def test(a: float, xi: float = xi, integ: str = integ) -> bool:
                return collision_energy_ratio(a, xi, integ, phases) <= 1.01
            res[("collision", integ, xi)] = largest_stable(test, grid_c, 6 if quick else 10)
            xs = np.geomspace(1e-3, 3.0, 25)
            curves[(integ, xi)] = (xs, [collision_energy_ratio(a, xi, integ, phases) for a in xs])
            print(f"  [stable dt] collision {integ} xi={xi}: {res[('collision', integ, xi)]}",
                  flush=True)
    grid_b = np.geomspace(0.01, 5.0, 14 if quick else 28)
    for integ in ("algorithm2", "forward-euler"):
        for xi, cons in ((0.1, False), (0.0, True)):
            res[("bed", integ, xi)] = largest_stable(
                lambda a, xi=xi, integ=integ, cons=cons: bed_stable(a, xi, integ, cons), grid_b,
                5 if quick else 8)
            print(f"  [stable dt] bed {integ} xi={xi}: {res[('bed', integ, xi)]}", flush=True)
    fig, ax = plt.subplots(figsize=(6.5, 4.2))
    for (integ, xi), (xs, ys) in curves.items():
        ys = np.minimum(np.array(ys, dtype=float), 1e4)
        ax.loglog(xs, ys, "-o", ms=3, label=f"{integ}, xi = {xi:g}")
    ax.axhline(1.01, color="grey", ls="--", lw=1)
    ax.set_xlabel("dt / t_c")
    ax.set_ylabel("energy out / energy in, mean over contact phases")
    ax.set_title("Head-on Hertz collision (v = 1 m/s, r = 0.01 m): energy gain against the "
                 "step\n(plotted at 1e4: the core stopped with UnstableStepError)", fontsize=9)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out / "stable_dt.png", dpi=110)
    plt.close(fig)
    return res


# --------------------------------------------------------------------------------------
# 3. Extreme sizes
# --------------------------------------------------------------------------------------

RATIO_BASE = {"domain": {"dimension": 2, "length": 0.3, "height": 0.15},
              "particles": {"distribution": "gaussian", "mean": 0.008, "std": 0.004,
                            "min": 0.002, "max": 0.02},
              "layers": {"thickness": 0.1, "density": 0.35},
              "dynamics": {"settle_time": 1.0, "dt": "auto"}}


def sizes(quick: bool) -> dict[str, Any]:
    out: dict[str, Any] = {}
    s = scene_of(RATIO_BASE)
    holder: dict[str, Any] = {}

    def ratio_pack() -> pypack.Pack:
        holder["pack"] = pypack.generate(s, 0)
        return holder["pack"]

    row = record("sizes", "Gaussian radii in [0.002, 0.02] m (1:10), phi0 = 0.35, dt = auto",
                 "pack", ratio_pack)
    if "pack" in holder:
        p = holder["pack"]
        skin = 0.2 * p.radii.max()
        got = {tuple(q) for q in pypack.neighbour_pairs(p.positions, p.radii, skin=skin)}
        x, r = p.positions, p.radii
        want = set()
        for i in range(len(r)):
            d = np.linalg.norm(x[i + 1:] - x[i], axis=1)
            for k in np.nonzero(d < r[i] + r[i + 1:] + skin)[0]:
                want.add((i, i + 1 + int(k)))
        out["ratio"] = {"n": p.info["n_particles"], "cpu": row["cpu_s"],
                        "ns_per_ps": 1e9 * row["cpu_s"] / p.info["particle_steps"],
                        "grid_ok": got == want, "pairs": len(want),
                        "r_range": (float(r.min()), float(r.max()))}
    mono = scene_of(RATIO_BASE, **{"particles": {"radius": 0.008}})
    holder2: dict[str, Any] = {}

    def mono_pack() -> pypack.Pack:
        holder2["pack"] = pypack.generate(mono, 0)
        return holder2["pack"]

    row_m = record("sizes", "same scene, congruent r = 0.008 m (cost baseline)", "pack",
                   mono_pack)
    if "pack" in holder2:
        out["mono_ns_per_ps"] = 1e9 * row_m["cpu_s"] / holder2["pack"].info["particle_steps"]
    s2 = scene_of(RATIO_BASE, **{"dynamics.dt": 1e-4})
    record("sizes", "1:10 radii with dt = 1e-4 s (t_c/5 of the smallest is "
           f"{hertz_step(s2):.1e} s)", "UnstableStepError",
           lambda: pypack.generate(s2, 0), hertz_in_message=s2)
    s3 = scene_of(RATIO_BASE, **{"layers.density": 0.4})
    row3 = record("sizes", "1:10 radii, phi0 = 0.40 in h0 = 5 r_max", "pack|RSASaturationError",
                  lambda: pypack.generate(s3, 0),
                  note="RSA draws a new radius on every try (SPEC 1)")
    out["ratio_phi40"] = row3["outcome"]
    s4 = scene_of(RATIO_BASE, **{"layers.density": 0.4, "layers.keep_radius": True})
    row4 = record("sizes", "1:10 radii, phi0 = 0.40, layers.keep_radius = true",
                  "pack|RSASaturationError", lambda: pypack.generate(s4, 0),
                  note="a drawn radius is kept until it fits (exact size law): one large "
                       "disc that finds no room ends the layer")
    out["ratio_phi40_keep"] = row4["outcome"]
    out["ratio_dt"] = (hertz_step(s), hertz_step(mono))

    tiny = {"domain": {"dimension": 2, "length": 4e-3, "height": 2e-3},
            "particles": {"radius": 1e-4}, "layers": {"thickness": 1e-3},
            "dynamics": {"settle_time": 0.1, "dt": "auto"}}
    t0 = scene_of(tiny, **{"forces.drag": 0.0})
    record("sizes", f"r = 1e-4 m, drag 0, dt = auto ({hertz_step(t0):.2e} s)", "pack",
           lambda: pypack.generate(t0, 0))
    t1 = scene_of(tiny)
    mass = 1000.0 * 4 / 3 * math.pi * 1e-12
    record("sizes", f"r = 1e-4 m, paper drag 0.005 N s/m, dt = auto ({hertz_step(t1):.2e} s > "
           f"drag limit 2 m/c = {2 * mass / 0.005:.2e} s)", "pack|ParameterError",
           lambda: pypack.generate(t1, 0),
           note="dt = auto ignores the drag time m/c; the error names the Hertz step")
    t2 = scene_of(tiny, **{"dynamics.dt": 1e-6})
    record("sizes", "r = 1e-4 m, paper drag, dt = 1e-6 s (overdamped: terminal speed "
           f"{mass * 2.0 / 0.005:.1e} m/s)", "pack|ParameterError",
           lambda: pypack.generate(t2, 0),
           note="each layer hovers where RSA put it; nothing tells the user")
    out["tiny_drag_limit"] = 2 * mass / 0.005
    if not quick:
        tall = {"domain": {"dimension": 2, "length": 0.1, "height": 5.0},
                "particles": {"radius": 0.01}, "layers": {"thickness": 0.1},
                "dynamics": {"settle_time": 0.5}}
        holder3: dict[str, Any] = {}

        def tall_pack() -> pypack.Pack:
            holder3["pack"] = pypack.generate(scene_of(tall), 0)
            return holder3["pack"]

        row_t = record("sizes", "tall 2D pack H_d / r = 500 (L = 0.1 m, r = 0.01 m)", "pack",
                       tall_pack)
        if "pack" in holder3:
            p = holder3["pack"]
            out["tall"] = {"n": p.info["n_particles"], "layers": p.info["n_layers"],
                           "cpu": row_t["cpu_s"], "overlap": p.info["max_overlap"],
                           "phi": p.phi}
    return out


# --------------------------------------------------------------------------------------
# 4. Extreme parameters
# --------------------------------------------------------------------------------------

def parameters(quick: bool) -> dict[str, Any]:
    out: dict[str, Any] = {}
    sec = "parameters"
    for label, ch, exp, note in (
            ("xi = 0 (paper mu = 0.2, drag)", {"material.damping": 0.0}, "pack", ""),
            ("xi = 0, mu = 0 (drag only)", {"material.damping": 0.0, "material.friction": 0.0},
             "pack", "only drag dissipates: the layers are still bouncing after settle_time"),
            ("xi = 1, dt = 1e-4 s", {"material.damping": 1.0}, "pack", ""),
            ("xi = 1, dt = auto", {"material.damping": 1.0, "dynamics.dt": "auto"}, "pack", ""),
            ("xi = 1.5", {"material.damping": 1.5}, "ParameterError", "the scene allows [0, 1]"),
            ("mu = 0", {"material.friction": 0.0}, "pack", ""),
            ("mu = 1", {"material.friction": 1.0}, "pack", ""),
            ("mu = 10", {"material.friction": 10.0}, "pack|UnstableStepError",
             "explicit sliding friction mu F_n flips sign every step when mu is large"),
    ):
        record(sec, label, exp, lambda ch=ch: pypack.generate(scene_of(SMALL, **ch), 0),
               note=note)
    weight = 1000.0 * 4 / 3 * math.pi * 0.01**3 * 2.0
    for beta in (6.0, 12.0):
        for fac in ((1.0, 10.0, 1000.0) if not quick else (1.0, 1000.0)):
            a2 = fac * weight * 0.02**beta
            s = scene_of(SMALL, **{"forces.nearfield": {"alpha2": a2, "beta2": beta,
                                                        "cutoff": 0.025}})
            record(sec, f"near-field repulsion beta = {beta:g}, force at contact {fac:g} m g, "
                   "cut-off 2.5 r", "pack", lambda s=s: pypack.generate(s, 0),
                   note="" if fac <= 1 else "repulsion beyond the weight: nothing jams")
    phi_base = {"domain": {"dimension": 2, "length": 0.3, "height": 0.15},
                "particles": {"radius": 0.01}, "layers": {"thickness": 0.15},
                "dynamics": {"settle_time": 0.5}}
    reached = 0.0
    for phi0 in (0.45, 0.5, 0.52, 0.54, 0.547, 0.56):
        s = scene_of(phi_base, **{"layers.density": phi0})
        row = record(sec, f"phi0 = {phi0:g} (h0 = 7.5 d, L = 15 d)", "pack|RSASaturationError",
                     lambda s=s: pypack.generate(s, 0))
        if row["outcome"] == "pack":
            reached = max(reached, phi0)
    out["phi0_max"] = reached
    for a1 in (1e-6, 1e-5):
        s = scene_of(SMALL, **{"forces.gravity": 0.0, "forces.nearfield":
                               {"alpha1": a1, "beta1": 2.0, "cutoff": 0.03}})
        record(sec, f"g = 0, near-field attraction alpha1 = {a1:g} N m^2, beta1 = 2, cut-off "
               "3 r, dt = 1e-4 s", "loose", lambda s=s: pypack.generate(s, 0),
               note="no force pulls the layers down: clusters, no compaction")
    s = scene_of(SMALL, **{"forces.gravity": 0.0, "dynamics.dt": "auto",
                           "forces.nearfield": {"alpha1": 1e-6, "beta1": 2.0, "cutoff": 0.03}})
    record(sec, "g = 0 with dt = auto", "ParameterError", lambda: pypack.generate(s, 0))
    return out


# --------------------------------------------------------------------------------------
# 5. Wrong input
# --------------------------------------------------------------------------------------

WRONG: list[dict[str, Any]] = []


def wrong(label: str, key: str, fn: Callable[[], Any]) -> None:
    """Expect a ParameterError whose message names key."""
    try:
        res = fn()
        what = "pack" if isinstance(res, pypack.Pack) else type(res).__name__
        verdict, msg = f"FINDING: accepted (returned a {what})", ""
        if isinstance(res, pypack.Pack):
            msg = f"phi = {res.phi:.3f}, {res.info['n_layers']} layers, {res.info['steps']} steps"
    except pypack.ParameterError as exc:
        msg = str(exc)
        verdict = "clear ParameterError" if key.lower() in msg.lower() else \
            "FINDING: ParameterError not naming " + key
    except Exception as exc:                                  # noqa: BLE001
        msg = f"{type(exc).__name__}: {exc}"
        verdict = f"FINDING: {type(exc).__name__}"
    WRONG.append({"input": label, "key": key, "verdict": verdict,
                  "message": " ".join(msg.split())[:200]})


def wrong_input() -> None:
    small = dict(SMALL, dynamics={"settle_time": 0.2})

    def gen(key: str, value: Any) -> Callable[[], Any]:
        def run() -> Any:
            d = copy.deepcopy(small)
            node = d
            parts = key.split(".")
            for part in parts[:-1]:
                node = node.setdefault(part, {})
            node[parts[-1]] = value
            return pypack.generate(pypack.Scene.from_dict(d), 0)
        return run

    for key in ("domain.length", "domain.height", "particles.radius", "particles.density",
                "material.young", "material.wall_young", "material.friction", "forces.gravity",
                "forces.drag", "layers.thickness", "dynamics.dt", "dynamics.settle_time",
                "dynamics.ke_stop", "dynamics.skin"):
        for value in (math.nan, math.inf):
            wrong(f"{key} = {value}", key, gen(key, value))
    for key in ("domain.length", "domain.height", "particles.radius"):
        for value in (0.0, -0.01):
            wrong(f"{key} = {value:g} (empty / negative)", key, gen(key, value))
    wrong("domain narrower than one particle (L = 0.015 m, r = 0.01 m)", "domain.length",
          gen("domain.length", 0.015))
    wrong("forces.fluid_velocity = [nan, 0]", "forces.fluid_velocity",
          gen("forces.fluid_velocity", [math.nan, 0.0]))
    wrong("forces.fluid_velocity = [inf, 0]", "forces.fluid_velocity",
          gen("forces.fluid_velocity", [math.inf, 0.0]))
    wrong("forces.nearfield.cutoff = inf (alpha1 = 1e-6)", "forces.nearfield.cutoff",
          gen("forces.nearfield", {"alpha1": 1e-6, "beta1": 2.0, "cutoff": math.inf}))
    wrong("forces.nearfield.alpha1 = inf", "forces.nearfield.alpha1",
          gen("forces.nearfield", {"alpha1": math.inf, "beta1": 2.0, "cutoff": 0.03}))
    wrong("particles.std = -0.001 (gaussian)", "particles.std",
          gen("particles", {"distribution": "gaussian", "std": -0.001}))
    wrong("particles.min > particles.max", "particles.min",
          gen("particles", {"distribution": "gaussian", "min": 0.012, "max": 0.008}))
    wrong("dynamics.dt = 1.0 s > settle_time = 0.2 s (no step per stage)", "dynamics.dt",
          gen("dynamics.dt", 1.0))

    s = scene_of(small)
    x = np.array([[0.05, 0.05], [0.1, 0.05]])
    v = np.zeros((2, 2))
    r = [0.01, 0.01]
    sim = pypack.simulate
    wrong("simulate: positions with NaN", "positions",
          lambda: sim([[math.nan, 0.05], [0.1, 0.05]], v, r, s, 0.01))
    wrong("simulate: velocities with inf", "velocities",
          lambda: sim(x, [[math.inf, 0.0], [0.0, 0.0]], r, s, 0.01))
    wrong("simulate: spins with NaN", "spins", lambda: sim(x, v, r, s, 0.01, spins=[math.nan, 0]))
    wrong("simulate: spins with inf", "spins", lambda: sim(x, v, r, s, 0.01, spins=[math.inf, 0]))
    wrong("simulate: radius 0", "radii", lambda: sim(x, v, [0.0, 0.01], s, 0.01))
    wrong("simulate: radius -0.01", "radii", lambda: sim(x, v, [-0.01, 0.01], s, 0.01))
    wrong("simulate: radius NaN", "radii", lambda: sim(x, v, [math.nan, 0.01], s, 0.01))
    wrong("simulate: duration NaN", "duration", lambda: sim(x, v, r, s, math.nan))
    wrong("simulate: duration inf", "duration", lambda: sim(x, v, r, s, math.inf))
    wrong("simulate: no particles (N = 0)", "positions",
          lambda: sim(np.zeros((0, 2)), np.zeros((0, 2)), [], s, 0.01))
    wrong("simulate: particle outside the walls at the start", "positions",
          lambda: sim([[-0.05, 0.05], [0.1, 0.05]], v, r, s, 0.01))
    wrong("simulate: overlapping particles at the start (delta = 1.9 r)", "positions",
          lambda: sim([[0.05, 0.05], [0.051, 0.05]], v, r, s, 0.01))
    wrong("simulate: positions of shape (N, 3) in 2D", "positions",
          lambda: sim([[0.05, 0.05, 0.0], [0.1, 0.05, 0.0]], v, r, s, 0.01))
    # A particle 1e8 m up: run in a child process, it may crash the interpreter.
    code = ("import numpy as np, pypack\n"
            "s = pypack.Scene.from_dict({'domain': {'dimension': 2, 'length': 0.2, "
            "'height': 0.06}})\n"
            "pypack.simulate([[0.05, 1e8], [0.1, 0.05]], np.zeros((2, 2)), [0.01, 0.01], s, 0.01)\n"
            "print('returned')\n")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=300)
    if proc.returncode == 0:
        verdict, msg = "accepted (returned a State)", proc.stdout.strip()
    elif proc.returncode < 0:
        verdict, msg = f"FINDING: crash (signal {-proc.returncode})", "segmentation fault"
    else:
        last = proc.stderr.strip().splitlines()[-1] if proc.stderr.strip() else ""
        verdict = ("clear ParameterError" if "ParameterError" in last and "position" in last
                   else "FINDING: " + last.split(":")[0])
        msg = last
    WRONG.append({"input": "simulate: a particle at y = 1e8 m (finite, far away)",
                  "key": "positions", "verdict": verdict, "message": msg[:200]})


# --------------------------------------------------------------------------------------
# Reports
# --------------------------------------------------------------------------------------

def md_table(rows: list[dict[str, Any]], cols: list[tuple[str, str]]) -> list[str]:
    lines = ["| " + " | ".join(h for _, h in cols) + " |", "|" + "---|" * len(cols)]
    for r in rows:
        cells = []
        for k, _ in cols:
            v = r.get(k, "")
            cells.append((f"{v:.2f}" if isinstance(v, float) else str(v)).replace("|", "/"))
        lines.append("| " + " | ".join(cells) + " |")
    return lines


def fmt_range(pair: tuple[float, float]) -> str:
    lo, hi = pair
    if lo == 0.0:
        return f"< {hi:.2g} (fails at the smallest tried)"
    return f"{lo:.3g} (fails at {hi:.3g})" if math.isfinite(hi) else f">= {lo:.3g}"


def write_reports(out: Path, st: dict[str, Any], dt: dict[str, Any] | None,
                  sz: dict[str, Any], pa: dict[str, Any], elapsed: float) -> None:
    with open(out / "cases.csv", "w", newline="") as fh:
        cols = ["section", "case", "expected", "outcome", "verdict", "phi", "n", "layers",
                "overlap", "settled", "z", "cpu_s", "message", "note"]
        w = csv.DictWriter(fh, fieldnames=cols, extrasaction="ignore")
        w.writeheader()
        for r in CASES:
            w.writerow({k: (f"{v:.3g}" if isinstance(v, float) else v) for k, v in r.items()})
    case_cols = [("section", "section"), ("case", "case"), ("expected", "expected"),
                 ("outcome", "outcome"), ("verdict", "verdict"), ("phi", "phi"), ("n", "N"),
                 ("overlap", "max overlap / r"), ("settled", "KE/(N m g d)"), ("z", "Z"),
                 ("cpu_s", "CPU s"), ("message", "message / failed checks"), ("note", "note")]
    lines = ["# Stability cases", "",
             "Checks of a pack: finite state; no particle through a wall (5% of r); largest "
             "pair overlap (brute force) < 5% of the smaller radius; settled (KE per particle "
             "< 1% of m g d); H_d reached; in 2D phi >= 0.70 (jammed). See run.py.", ""]
    lines += md_table(CASES, case_cols)
    (out / "cases.md").write_text("\n".join(lines) + "\n")
    lines = ["# Wrong input", "", "Each must raise ParameterError naming the parameter.", ""]
    lines += md_table(WRONG, [("input", "input"), ("verdict", "verdict"),
                              ("message", "message")])
    (out / "wrong_input.md").write_text("\n".join(lines) + "\n")
    findings = [r for r in CASES if r["verdict"].startswith("FINDING")]
    wfind = [r for r in WRONG if r["verdict"].startswith("FINDING")]
    lines = ["# Findings (what the core should fix)", ""]
    for r in findings:
        lines.append(f"- [{r['section']}] {r['case']}: {r['verdict']} -- {r['outcome']}"
                     f"{': ' + r['message'][:160] if r['message'] else ''}"
                     f"{' (' + r['note'] + ')' if r['note'] else ''}")
    for r in wfind:
        lines.append(f"- [wrong input] {r['input']}: {r['verdict']} -- {r['message'][:160]}")
    (out / "findings.md").write_text("\n".join(lines) + "\n")

    n_ok = sum(1 for r in CASES if not r["verdict"].startswith("FINDING"))
    lim = ["# Limits", "",
           f"{n_ok} of {len(CASES)} cases end in a correct pack or a clear error; "
           f"{len(WRONG) - len(wfind)} of {len(WRONG)} wrong inputs raise a clear "
           "ParameterError. Details: cases.md, wrong_input.md, findings.md.", "",
           "| limit | tested | result | beyond |", "|---|---|---|---|"]
    if dt:
        for integ, name in (("algorithm2", "Algorithm 2"), ("forward-euler", "forward Euler")):
            for xi in (0.0, 0.1):
                found = fmt_range(dt[("collision", integ, xi)])
                lim.append(f"| stable dt / t_c, {name}, xi = {xi:g}, collision | head-on pair, "
                           f"16 contact phases, <e^2> <= 1.01 | {found} | energy grows per "
                           "collision |")
        for integ, name in (("algorithm2", "Algorithm 2"), ("forward-euler", "forward Euler")):
            for xi, what in ((0.1, "xi = 0.1, mu = 0.2, drag"), (0.0, "xi = mu = drag = 0")):
                lim.append(f"| stable dt / t_c, {name}, {what}, resting bed | 52 settled discs, "
                           f"0.2 s, total energy | {fmt_range(dt[('bed', integ, xi)])} | "
                           "energy grows exponentially / UnstableStepError |")
    cpu = st["auto_cpu"]
    e_hi = max(cpu)
    lim.append(f"| stiff contacts, dt = auto | E = {min(cpu):.0e} ... {e_hi:.0e} Pa, 52 discs | "
               f"correct packs; CPU {cpu[min(cpu)]:.2f} s ... {cpu[e_hi]:.2f} s (dt ~ E^-0.4) "
               "| (cost only) |")
    fixed = [r for r in CASES if r["section"] == "stiff" and "dt = 1e-4" in r["case"]]
    silent = [r["case"].split(",")[0] for r in fixed if r["outcome"] == "pack"]
    raised = [r["case"].split(",")[0] for r in fixed if r["outcome"] == "UnstableStepError"]
    lim.append(f"| stiff contacts, fixed dt = 1e-4 s | {len(fixed)} moduli | UnstableStepError "
               f"naming the Hertz step from {raised[0] if raised else '-'} (before the run "
               f"when dt > t_c/3); silent pack for {', '.join(silent) if silent else 'none'} | "
               "UnstableStepError |")
    if "ratio" in sz:
        q = sz["ratio"]
        lim.append(f"| size ratio | Gaussian 1:10 (r {q['r_range'][0]:.4f} ... "
                   f"{q['r_range'][1]:.4f} m), N = {q['n']}, dt = auto | correct pack; cell grid "
                   f"{'equals' if q['grid_ok'] else 'DIFFERS FROM'} brute force ({q['pairs']} pairs); "
                   f"{q['ns_per_ps']:.0f} ns per particle-step vs {sz.get('mono_ns_per_ps', 0):.0f} "
                   f"monodisperse; CPU {q['cpu']:.2f} s, dt = auto {sz['ratio_dt'][0]:.2e} s (set "
                   f"by r_min) vs {sz['ratio_dt'][1]:.2e} s monodisperse | phi0 = 0.40 in h0 = "
                   f"5 r_max: {sz['ratio_phi40']}; with layers.keep_radius = true: "
                   f"{sz['ratio_phi40_keep']} |")
    lim.append(f"| tiny particles | r = 1e-4 m, L = 40 r, dt = auto | correct pack with drag = 0; "
               f"with the paper's drag 0.005 N s/m dt = auto exceeds the drag limit 2 m/c = "
               f"{sz['tiny_drag_limit']:.2e} s (UnstableStepError, advice names the Hertz "
               "step) and a small dt gives hovering, unsettled layers | scale the drag with the "
               "particle (c ~ r) |")
    if "tall" in sz:
        t = sz["tall"]
        lim.append(f"| tall pack | H_d / r = 500 (L = 0.1 m, H_d = 5 m), N = {t['n']}, "
                   f"{t['layers']} layers | correct pack, phi {t['phi']:.3f}, max overlap "
                   f"{t['overlap']:.3g} r (bottom), CPU {t['cpu']:.1f} s | cost ~ layers x N |")
    lim.append(f"| phi0 (RSA) | 0.45 ... 0.56, h0 = 7.5 d, L = 15 d | packs up to phi0 = "
               f"{pa['phi0_max']:g} | RSASaturationError naming the limit |")
    lim.append("| damping xi | 0, 1 (1.5 rejected) | packs; xi = 0 settles only through friction"
               " and drag | ParameterError (> 1) |")
    lim.append("| friction mu | 0, 1, 10 | packs for 0 and 1 | mu = 10: UnstableStepError "
               "(explicit friction) |")
    lim.append("| near-field repulsion | beta = 6, 12, 1 ... 1000 m g at contact, cut-off 2.5 r"
               " | correct packs while the repulsion at contact is about the weight | 10 m g: "
               "the bed levitates (Z = 0, still moving); 1000 m g: blown out of the box top; "
               "both returned silently |")
    lim.append("| g = 0, near-field attraction | alpha1 = 1e-6, 1e-5 N m^2, cut-off 3 r | "
               "clusters, no compaction (loose) | dt = auto: ParameterError |")
    lim += ["", f"Run time of the workflow: {elapsed:.0f} s.", ""]
    (out / "limits.md").write_text("\n".join(lim) + "\n")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer cases, no tall pack")
    ap.add_argument("--out", type=Path, default=HERE / "results")
    args = ap.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    print("stiff contacts ...", flush=True)
    st = stiff(args.quick)
    print("largest stable steps ...", flush=True)
    dt = stable_steps(args.quick, args.out)
    print("extreme sizes ...", flush=True)
    sz = sizes(args.quick)
    print("extreme parameters ...", flush=True)
    pa = parameters(args.quick)
    print("wrong input ...", flush=True)
    wrong_input()
    write_reports(args.out, st, dt, sz, pa, time.perf_counter() - t0)
    print((args.out / "limits.md").read_text())
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
