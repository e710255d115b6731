"""Oblique impacts by pypack and by LAMMPS side by side, same law, same start, same dt:

1. a sphere on the floor, Chung & Ooi (2011) test 4 (alumina, r = 2.5 mm, E = 380 GPa,
   nu = 0.23, rho = 4000 kg/m^3, mu = 0.092, e = 0.98, 3.9 m/s at 5..85 degrees from
   the normal) on a rigid plane, without tangential damping (x_gamma_t = 0, as the
   benchmark) and with x_gamma_t = 1; beside the digitised curves of the paper;
2. two equal alumina spheres, oblique, x_gamma_t = 0 and 1;
3. an alumina sphere rolling on the floor with ``sds`` rolling resistance, v(t) beside
   v0 - (5/7) mu_r g t.

pypack: :func:`pypack.simulate` with ``material.tangential = "mindlin"`` (and
``material.rolling = "sds"``), ``pypack_impacts.py``; LAMMPS: ``pair_style granular`` and
``fix wall/gran granular`` with ``hertz/material ... tangential mindlin ... limit_damping``,
``lammps_impacts.py`` (the mapping is in those modules and in README.md). Writes
``impacts.md`` and ``impacts.csv`` in ``--out``.

Usage::

    python workflows/impacts/run.py [--out DIR] [--angles 5 10 ...] [--pair-angles ...]
"""

from __future__ import annotations

import argparse
import math
import time
from pathlib import Path
from typing import Any

import lammps_impacts as li
import numpy as np
import pypack_impacts as pi

from pypack.bench.machine import format_machine, revision
from pypack.bench.tables import command_line, markdown_table, write_csv

HERE = Path(__file__).resolve().parent
ANGLES = [5, 10, 15, 20, 25, 30, 35, 40, 50, 60, 70, 80, 85]
PAIR_ANGLES = [10, 20, 30, 45, 60]
#: The rolling case: v0 (m/s), k_roll (N/m), gamma_roll (N s/m), mu_r, g (m/s^2), s.
ROLLING = {"v0": 0.1, "k_roll": 1000.0, "gamma_roll": 1.0e-3, "mu_r": 0.05, "g": 9.81,
           "duration": 0.2, "samples": 20}
ACCEPT = 0.02            # |pypack - LAMMPS| / impact speed, for v and r omega

#: Chung & Ooi (2011), test 4, Al. oxide: the paper's curves as digitised in the
#: KratosMultiphysics/Kratos repository, applications/DEMApplication/tests/
#: DEM3D_chung_ooi_tests/test4_data/paper_data/: benchmark4_graph1_ref.dat (e_t),
#: benchmark4_graph2_ref.dat (omega', rad/s, negative in Kratos' axes: its magnitude
#: here) and benchmark4_graph3_ref.dat (contact-point rebound angle, degrees).
CHUNG_OOI = {
    "e_t": [(5.168, 0.9481), (10.158, 0.6870), (14.990, 0.6244), (20.059, 0.6161),
            (25.050, 0.6343), (30.119, 0.6837), (35.030, 0.7372), (40.020, 0.7809),
            (50.0, 0.8451), (59.980, 0.8929), (69.960, 0.9316), (80.020, 0.9662),
            (85.010, 0.9827)],
    "omega": [(4.951, 19.27), (10.079, 213.0), (14.970, 377.8), (19.941, 510.6),
              (24.911, 599.4), (29.961, 616.5), (34.931, 582.3), (39.980, 544.8),
              (50.0, 457.0), (60.020, 357.5), (69.961, 246.2), (80.059, 126.3),
              (85.030, 63.15)],
    "angle": [(4.901, 3.761), (9.959, -1.556), (14.935, -5.544), (19.988, -7.538),
              (24.958, -7.538), (29.922, -3.550), (34.962, 3.429), (39.920, 11.57),
              (49.834, 29.35), (59.987, 47.79), (69.742, 64.58), (79.822, 78.70),
              (84.783, 84.52)],
}


def reference(curve: str, angle: float) -> float:
    """The digitised point of ``curve`` within 0.5 degrees of ``angle``, else nan."""
    near = [v for a, v in CHUNG_OOI[curve] if abs(a - angle) <= 0.5]
    return near[0] if near else math.nan


def fmt(value: float, digits: int = 4) -> str:
    """A table cell: fixed decimals, "–" for nan."""
    return "–" if math.isnan(value) else f"{value:.{digits}f}"


def sci(value: float) -> str:
    """A difference in 2 significant digits."""
    return f"{value:.1e}"


# ----------------------------------------------------------------------------- cases

def wall_rows(mat: dict[str, float], angles: list[float], x_gamma_t: float,
              per_contact: float, clock: dict[str, float]) -> list[dict[str, Any]]:
    """The floor impacts at ``angles``, both codes; one row per angle."""
    r, rho, young, nu = mat["radius"], mat["density"], mat["young"], mat["poisson"]
    e, mu, speed = mat["restitution"], mat["mu"], mat["speed"]
    wall_l = 2.0 * young                                   # LAMMPS's rigid plane
    wall_p = pi.pypack_wall_young(young, wall_l)
    dt = li.hertz_contact_time(r, rho, wall_l, nu, speed) / per_contact
    rows = []
    for angle in angles:
        tc = li.hertz_contact_time(r, rho, wall_l, nu, speed * math.cos(math.radians(angle)))
        t0 = time.perf_counter()
        lam = li.wall_impact(r, rho, young, nu, e, mu, x_gamma_t, speed, angle, dt,
                             wall_young=wall_l)
        t1 = time.perf_counter()
        pyp = pi.wall_impact(r, rho, young, nu, e, mu, x_gamma_t, speed, angle, dt,
                             wall_young=wall_p, contact_time=tc)
        clock["lammps"] += t1 - t0
        clock["pypack"] += time.perf_counter() - t1
        dv = max(abs(pyp[k] - lam[k]) for k in ("vx", "vy", "vz")) / speed
        dw = r * max(abs(pyp[k] - lam[k]) for k in ("omega_x", "omega_y", "omega_z")) / speed
        rb = li.rigid_body_rebound(pyp["vn_in"], pyp["vt_in"], mu, pyp["e_n"], r)
        rows.append({
            "case": "wall", "x_gamma_t": x_gamma_t, "angle_deg": angle, "dt_s": dt,
            "pypack_e_n": pyp["e_n"], "lammps_e_n": lam["e_n"],
            "pypack_e_t": pyp["e_t"], "lammps_e_t": lam["e_t"],
            "rigid_body_e_t": rb["vx"] / pyp["vt_in"], "chung_ooi_e_t": reference("e_t", angle),
            "pypack_omega": pyp["omega_y"], "lammps_omega": lam["omega_y"],
            "rigid_body_omega": rb["omega_y"], "chung_ooi_omega": reference("omega", angle),
            "pypack_vc_over_v": pyp["vt_contact"] / speed,
            "lammps_vc_over_v": lam["vt_contact"] / speed,
            "pypack_angle": pyp["rebound_angle_deg"], "lammps_angle": lam["rebound_angle_deg"],
            "chung_ooi_angle": reference("angle", angle),
            "dv_over_v": dv, "r_domega_over_v": dw})
    return rows


def pair_rows(mat: dict[str, float], angles: list[float], x_gamma_t: float,
              per_contact: float, clock: dict[str, float]) -> list[dict[str, Any]]:
    """The impacts of two equal spheres at ``angles``, both codes."""
    r, rho, young, nu = mat["radius"], mat["density"], mat["young"], mat["poisson"]
    e, mu, speed = mat["restitution"], mat["mu"], mat["speed"]
    dt = li.hertz_contact_time(r, rho, young, nu, speed, pair=True) / per_contact
    rows = []
    for angle in angles:
        tc = li.hertz_contact_time(r, rho, young, nu, speed * math.cos(math.radians(angle)),
                                   pair=True)
        t0 = time.perf_counter()
        lam = li.pair_impact(r, rho, young, nu, e, mu, x_gamma_t, speed, angle, dt)
        t1 = time.perf_counter()
        pyp = pi.pair_impact(r, rho, young, nu, e, mu, x_gamma_t, speed, angle, dt,
                             contact_time=tc)
        clock["lammps"] += t1 - t0
        clock["pypack"] += time.perf_counter() - t1
        dv = max(np.abs(pyp[k] - lam[k]).max() for k in ("v1", "v2")) / speed
        dw = r * max(np.abs(pyp[k] - lam[k]).max() for k in ("omega1", "omega2")) / speed
        vt = pyp["vt_in"]
        rows.append({
            "case": "pair", "x_gamma_t": x_gamma_t, "angle_deg": angle, "dt_s": dt,
            "pypack_e_n": pyp["e_n"], "lammps_e_n": lam["e_n"],
            "pypack_e_t": (pyp["v1"][1] - pyp["v2"][1]) / vt,
            "lammps_e_t": (lam["v1"][1] - lam["v2"][1]) / vt,
            "rigid_body_e_t": max(1.0 - mu * (1.0 + pyp["e_n"]) * pyp["vn_in"] / vt, 5.0 / 7.0),
            "pypack_omega": pyp["omega1"][2], "lammps_omega": lam["omega1"][2],
            "pypack_vc_over_v": pyp["vt_contact"] / speed,
            "lammps_vc_over_v": lam["vt_contact"] / speed,
            "rigid_body_vc_over_v": max(vt - 3.5 * mu * (1.0 + pyp["e_n"]) * pyp["vn_in"],
                                        0.0) / speed,
            "dv_over_v": dv, "r_domega_over_v": dw})
    return rows


def rolling_rows(mat: dict[str, float], clock: dict[str, float]) -> tuple[list[dict], float]:
    """The sphere rolling on the rigid floor, sampled ``ROLLING["samples"]`` times; the
    rows and dt (1/50 of half the period of the resting sphere's normal vibration)."""
    r, rho, young, nu = mat["radius"], mat["density"], mat["young"], mat["poisson"]
    c = ROLLING
    wall_l = 2.0 * young
    delta = li.equilibrium_overlap(r, rho, wall_l, nu, c["g"])
    stiffness = 2.0 * li.contact_modulus(wall_l, nu) * math.sqrt(r * delta)   # dF/d(delta)
    dt = math.pi * math.sqrt(li.sphere_mass(r, rho) / stiffness) / 50.0
    every = max(1, round(c["duration"] / c["samples"] / dt))
    duration = c["samples"] * every * dt
    args = (r, rho, young, nu, mat["restitution"], mat["mu"], c["k_roll"], c["gamma_roll"],
            c["mu_r"], c["v0"], dt, duration)
    t0 = time.perf_counter()
    lam = li.rolling_on_floor(*args, gravity=c["g"], every=every, wall_young=wall_l)
    t1 = time.perf_counter()
    pyp = pi.rolling_on_floor(*args, delta, gravity=c["g"], every=every,
                              wall_young=pi.pypack_wall_young(young, wall_l))
    clock["lammps"] += t1 - t0
    clock["pypack"] += time.perf_counter() - t1
    rows = []
    for k, t in enumerate(pyp["t"]):
        i = int(np.argmin(np.abs(lam["t"] - t)))            # LAMMPS prints step 0 too
        theory = c["v0"] - 5.0 / 7.0 * c["mu_r"] * c["g"] * t
        rows.append({"case": "rolling", "t_s": t, "dt_s": dt,
                     "pypack_v": pyp["vx"][k], "lammps_v": lam["vx"][i], "theory_v": theory,
                     "pypack_slip": pyp["slip"][k], "lammps_slip": lam["slip"][i],
                     "dv_over_v": abs(pyp["vx"][k] - lam["vx"][i]) / c["v0"],
                     "theory_dv_over_v": abs(pyp["vx"][k] - theory) / c["v0"]})
    return rows, dt


# ----------------------------------------------------------------------------- report

def wall_table(rows: list[dict[str, Any]]) -> str:
    head = ["θ (°)", "e_n pypack", "e_n LAMMPS", "e_t pypack", "e_t LAMMPS", "e_t C&O",
            "e_t rigid", "ω' pypack", "ω' LAMMPS", "ω' C&O", "ω' rigid",
            "rebound ° pypack", "LAMMPS", "C&O", "Δv/V", "rΔω/V"]
    return markdown_table(head, [[
        f"{w['angle_deg']:g}", fmt(w["pypack_e_n"]), fmt(w["lammps_e_n"]),
        fmt(w["pypack_e_t"]), fmt(w["lammps_e_t"]), fmt(w["chung_ooi_e_t"], 3),
        fmt(w["rigid_body_e_t"]), fmt(w["pypack_omega"], 1), fmt(w["lammps_omega"], 1),
        fmt(w["chung_ooi_omega"], 0), fmt(w["rigid_body_omega"], 1), fmt(w["pypack_angle"], 2),
        fmt(w["lammps_angle"], 2), fmt(w["chung_ooi_angle"], 1), sci(w["dv_over_v"]),
        sci(w["r_domega_over_v"])] for w in rows])


def pair_table(rows: list[dict[str, Any]]) -> str:
    head = ["θ (°)", "e_n pypack", "e_n LAMMPS", "e_t pypack", "e_t LAMMPS", "e_t rigid",
            "v_c'/V pypack", "v_c'/V LAMMPS", "v_c'/V rigid", "ω_1' pypack", "ω_1' LAMMPS",
            "Δv/V", "rΔω/V"]
    return markdown_table(head, [[
        f"{p['angle_deg']:g}", fmt(p["pypack_e_n"]), fmt(p["lammps_e_n"]),
        fmt(p["pypack_e_t"]), fmt(p["lammps_e_t"]), fmt(p["rigid_body_e_t"]),
        fmt(p["pypack_vc_over_v"]), fmt(p["lammps_vc_over_v"]), fmt(p["rigid_body_vc_over_v"]),
        fmt(p["pypack_omega"], 1), fmt(p["lammps_omega"], 1), sci(p["dv_over_v"]),
        sci(p["r_domega_over_v"])] for p in rows])


def rolling_table(rows: list[dict[str, Any]]) -> str:
    head = ["t (s)", "v pypack (m/s)", "v LAMMPS", "v0 - 5/7 μ_r g t", "Δv/v0 LAMMPS",
            "Δv/v0 theory", "slip pypack (m/s)", "slip LAMMPS"]
    return markdown_table(head, [[
        f"{q['t_s']:.3f}", f"{q['pypack_v']:.6f}", f"{q['lammps_v']:.6f}",
        f"{q['theory_v']:.6f}", sci(q["dv_over_v"]), sci(q["theory_dv_over_v"]),
        sci(q["pypack_slip"]), sci(q["lammps_slip"])] for q in rows[1::2]])


def worst(rows: list[dict[str, Any]], key: str) -> float:
    return max(row[key] for row in rows)


def report(mat: dict[str, float], walls: dict[float, list], pairs: dict[float, list],
           rolls: list[dict], roll_dt: float, clock: dict[str, float], command: str) -> str:
    """The markdown report."""
    wall_all, pair_all = sum(walls.values(), []), sum(pairs.values(), [])
    dv, dw = worst(wall_all + pair_all, "dv_over_v"), worst(wall_all + pair_all, "r_domega_over_v")
    verdict = "pass" if max(dv, dw) <= ACCEPT else "FAIL"
    w0 = next(iter(walls.values()))[0]
    p0 = next(iter(pairs.values()))[0]
    c = ROLLING
    out = [
        "# Oblique impacts: pypack against LAMMPS and Chung & Ooi (2011)", "",
        f"Command: `{command}`  ", f"Machine: {format_machine()}  ",
        f"pypack revision: {revision(HERE) or 'unknown'}; LAMMPS: the `lammps` pip wheel "
        "(22Jul2025), one rank, one thread  ",
        f"Wall time: LAMMPS {clock['lammps']:.1f} s, pypack {clock['pypack']:.1f} s", "",
        f"**Largest difference pypack - LAMMPS over all impacts: |Δv|/V = {dv:.1e}, "
        f"r|Δω|/V = {dw:.1e}** (V the impact speed, the largest component; acceptance "
        f"{ACCEPT:g}: {verdict}); on the floor |Δv|/V = {worst(wall_all, 'dv_over_v'):.1e}, "
        f"r|Δω|/V = {worst(wall_all, 'r_domega_over_v'):.1e}; two spheres "
        f"{worst(pair_all, 'dv_over_v'):.1e} and {worst(pair_all, 'r_domega_over_v'):.1e}. "
        f"Rolling: |Δv|/v0 = {worst(rolls, 'dv_over_v'):.1e} "
        f"against LAMMPS, {worst(rolls, 'theory_dv_over_v'):.1e} against v0 - 5/7 μ_r g t.",
        "",
        f"Material (Chung & Ooi test 4, Al. oxide): r = {mat['radius']:g} m, "
        f"ρ = {mat['density']:g} kg/m³, E = {mat['young']:g} Pa, ν = {mat['poisson']:g}, "
        f"μ = {mat['mu']:g} (particles and walls), e = {mat['restitution']:g} (pypack "
        "`material.damping` = `damping_ratio(e)`), V = "
        f"{mat['speed']:g} m/s; Mindlin k_t = 8 G* a.", "",
        "## 1. Sphere on the floor (rigid plane)", "",
        "Wall: LAMMPS `fix wall/gran` with E = 2E (E* = E/(1-ν²), G* = E/(2(2-ν)(1+ν))), "
        f"pypack `material.wall_young` = {pi.RIGID_WALL:g} Pa (the same E* and G* to "
        f"round-off). dt = t_c/50 = {w0['dt_s']:.4g} s (t_c of the normal impact at V) in "
        "both. e_t = v_x'/v_t, ω' = ω_y' (rad/s; C&O: the magnitude), rebound angle = "
        "atan((v_x' - r ω_y')/v_z') of the contact point; 'rigid': rigid-body Coulomb "
        "theory (sliding above tan θ = 7/2 μ (1 + e), rolling below); C&O: the paper's "
        "digitised curves (KratosMultiphysics/Kratos, applications/DEMApplication/tests/"
        "DEM3D_chung_ooi_tests/test4_data/paper_data/benchmark4_graph{1,2,3}_ref.dat), "
        "at the digitised angle within 0.5°.", ""]
    for xg, rows in walls.items():
        label = " (as the benchmark: no tangential damping)" if xg == 0 else ""
        out += [f"### x_γ,t = {xg:g}{label}", "", wall_table(rows), ""]
    out += ["## 2. Two equal spheres", "",
            f"Line of centres x, relative velocity V at θ from it; dt = {p0['dt_s']:.4g} s. "
            "e_n and e_t are the relative velocity's components along x and y after the "
            "impact over v_n and v_t (the line of centres turns a little during the "
            "contact); v_c' the relative tangential velocity of the contact points "
            "v_1y - v_2y + r (ω_1z + ω_2z); 'rigid': sliding, v_t - 7/2 μ (1 + e) v_n, "
            "or rolling (0, e_t = 5/7). pypack's torque arm is r (paper eq. 15), "
            "LAMMPS's r - δ/2.", ""]
    for xg, rows in pairs.items():
        out += [f"### x_γ,t = {xg:g}", "", pair_table(rows), ""]
    out += ["## 3. Rolling on the floor with sds", "",
            f"The sphere rests on the rigid floor (g = {c['g']:g} m/s², at its Hertz "
            f"overlap) and rolls without slip at v0 = {c['v0']:g} m/s; sds k_roll = "
            f"{c['k_roll']:g} N/m, γ_roll = {c['gamma_roll']:g} N s/m, μ_r = {c['mu_r']:g}, "
            f"x_γ,t = 0; dt = {roll_dt:.4g} s (1/50 of half the period of the normal "
            "vibration at rest). Every second sample:", "", rolling_table(rolls), ""]
    return "\n".join(out)


def main(argv: list[str] | None = None) -> None:
    """Run the three cases with both codes and write the report."""
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    p.add_argument("--out", type=Path, default=HERE / "results")
    p.add_argument("--angles", type=float, nargs="+", default=ANGLES)
    p.add_argument("--pair-angles", type=float, nargs="+", default=PAIR_ANGLES)
    p.add_argument("--x-gamma-t", type=float, nargs="+", default=[0.0, 1.0])
    p.add_argument("--steps-per-contact", type=float, default=li.STEPS_PER_CONTACT)
    args = p.parse_args(argv)
    command = command_line(__file__, argv)
    mat = dict(li.ALUMINA)
    clock = {"lammps": 0.0, "pypack": 0.0}
    walls = {xg: wall_rows(mat, args.angles, xg, args.steps_per_contact, clock)
             for xg in args.x_gamma_t}
    pairs = {xg: pair_rows(mat, args.pair_angles, xg, args.steps_per_contact, clock)
             for xg in args.x_gamma_t}
    rolls, roll_dt = rolling_rows(mat, clock)
    text = report(mat, walls, pairs, rolls, roll_dt, clock, command)
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "impacts.md").write_text(text + "\n", encoding="utf-8")
    rows = [*sum(walls.values(), []), *sum(pairs.values(), []), *rolls]
    fields = list(dict.fromkeys(k for row in rows for k in row))
    write_csv(args.out / "impacts.csv", rows, fields=fields, digits=10)
    print(text)


if __name__ == "__main__":
    main()
