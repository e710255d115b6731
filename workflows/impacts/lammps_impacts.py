"""The LAMMPS side of the impact tests: one sphere on a flat wall, two spheres, and a
sphere rolling on the floor, with LAMMPS's Hertz law, tangential ``mindlin`` friction
with history and ``sds`` rolling resistance (GRANULAR package; the ``lammps`` Python
module of the pip wheel, one MPI rank, one thread, in this process).

The contact law is, for the pairs (``pair_style granular``) and the floor
(``fix wall/gran granular ... zplane 0.0 NULL``) alike::

    hertz/material E e nu damping coeff_restitution tangential mindlin NULL x_gamma_t mu
    [rolling sds k_roll gamma_roll mu_roll] limit_damping

with ``units si``, ``atom_style sphere`` and ``fix nve/sphere``, no gravity unless asked.

Contact moduli. ``hertz/material`` takes E* = E / (2 (1 - nu^2)) for a pair of equal
spheres and, for a wall, the same E* = E / (2 (1 - nu^2)) of the E given to the fix
(LAMMPS, ``GranSubMod::mix_stiffnessE_wall``): a wall given the particles' own E is a
half-space of the particles' material, not a rigid plane. A rigid plane,
E* = E / (1 - nu^2) as in Chung & Ooi (2011), needs the wall E = 2 E
(:func:`wall_young_for`, the same rule as ``pypack.export.contact.lammps_wall_young``).
``mindlin NULL`` takes k_t = 8 G* with G* = E / (4 (2 - nu) (1 + nu)) of the same E
(``mix_stiffnessG`` and ``mix_stiffnessG_wall``), so k_t / k_n = 2 (1 - nu) / (2 - nu)
whichever wall E is given. The tangential damping is x_gamma_t times the normal one.

Rebound quantities of an oblique impact on the floor (normal +z, sphere moving towards
+x and -z, spin about +y): e_n = v_z' / v_n, e_t = v_x' / v_t, the tangential velocity
of the contact point v_c' = v_x' - r omega_y', and the rebound angle of the contact
point atan(v_c' / v_z'). Rigid-body theory with Coulomb friction (Maw et al. 1976, the
limits of their elastic theory) gives, for tan(theta) > 7/2 mu (1 + e) (sliding all
through the contact), v_x' = v_t - mu (1 + e) v_n and omega_y' r = 5/2 mu (1 + e) v_n;
for smaller angles the sphere leaves rolling, v_x' = 5/7 v_t (:func:`rigid_body_rebound`).

A module: ``run.py`` in this folder runs these cases beside pypack's and writes the tables.
"""

from __future__ import annotations

import ctypes
import math
import os
import sys
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

#: The aluminium-oxide (alumina) sphere of Chung & Ooi (2011), test 4 (after Kharaz et
#: al. 2001): radius (m), density (kg/m^3), E (Pa), nu, restitution, friction, speed (m/s).
ALUMINA: dict[str, float] = {
    "radius": 2.5e-3,
    "density": 4000.0,
    "young": 3.8e11,
    "poisson": 0.23,
    "restitution": 0.98,
    "mu": 0.092,
    "speed": 3.9,
}

#: Time steps per Hertz contact time of the default time step.
STEPS_PER_CONTACT = 50


# ----------------------------------------------------------------------------- LAMMPS

def load_lammps() -> type:
    """The ``lammps`` class of the pip wheel, ready to run on one thread.

    The wheel's ``liblammps.so`` needs ``libmpi.so.12`` of the ``mpich`` wheel, which lies
    in the virtual environment's ``lib``, off the loader's path: it is loaded first
    (RTLD_GLOBAL), as ``workflows/peer/lammps_driver.py`` does.
    """
    os.environ["OMP_NUM_THREADS"] = "1"
    libmpi = Path(sys.prefix) / "lib" / "libmpi.so.12"
    if libmpi.is_file():
        ctypes.CDLL(str(libmpi), mode=ctypes.RTLD_GLOBAL)
    try:
        from lammps import lammps
    except ImportError as exc:
        raise SystemExit("LAMMPS is not installed: pip install lammps==2025.7.22.4.0 mpich"
                         ) from exc
    return lammps


def new_lammps() -> Any:
    """A fresh LAMMPS instance, quiet (no log, no screen output)."""
    return load_lammps()(cmdargs=["-log", "none", "-screen", "none", "-nocite"])


# ----------------------------------------------------------------------------- physics

def sphere_mass(radius: float, density: float) -> float:
    """Mass of a sphere, kg."""
    return density * 4.0 / 3.0 * math.pi * radius**3


def contact_modulus(young: float, poisson: float) -> float:
    """E* that LAMMPS's ``hertz/material E e nu`` takes, for a pair of equal spheres and
    for a wall given the same E alike: E / (2 (1 - nu^2)), Pa."""
    return young / (2.0 * (1.0 - poisson * poisson))


def wall_young_for(e_star: float, poisson: float) -> float:
    """The E a ``fix wall/gran granular hertz/material E e nu`` takes so that its contact
    modulus, E / (2 (1 - nu^2)), is ``e_star`` (2 E for a rigid plane, E* = E / (1 - nu^2))."""
    return 2.0 * (1.0 - poisson * poisson) * e_star


def hertz_contact_time(radius: float, density: float, young: float, poisson: float,
                       speed: float, pair: bool = False) -> float:
    """Duration of an elastic Hertz impact at normal speed ``speed``, s.

    t_c = 2.868 (m*^2 / (R* E*^2 v))^(1/5) (Johnson 1985, eq. 11.24), with E* of
    :func:`contact_modulus` (``young`` is the E given to LAMMPS: the wall's for a wall
    impact), m* = m, R* = r on a wall and m* = m/2, R* = r/2 for two equal spheres.
    """
    m, r = sphere_mass(radius, density), radius
    if pair:
        m, r = m / 2.0, r / 2.0
    e_star = contact_modulus(young, poisson)
    return 2.868 * (m * m / (r * e_star * e_star * speed)) ** 0.2


def contact_law(young: float, restitution: float, poisson: float, mu: float,
                x_gamma_t: float, rolling: tuple[float, float, float] | None = None) -> str:
    """The ``pair_coeff`` / ``fix wall/gran granular`` law of these tests.

    Parameters
    ----------
    young, restitution, poisson
        E (Pa), e and nu of ``hertz/material`` with ``damping coeff_restitution``.
    mu, x_gamma_t
        Friction coefficient and tangential damping (times the normal damping) of
        ``tangential mindlin NULL`` (k_t from E and nu).
    rolling
        (k_roll N/m, gamma_roll N s/m, mu_roll) of ``rolling sds``, or None.
    """
    law = (f"hertz/material {young!r} {restitution!r} {poisson!r} damping coeff_restitution "
           f"tangential mindlin NULL {x_gamma_t!r} {mu!r}")
    if rolling is not None:
        k, gamma, mu_r = rolling
        law += f" rolling sds {k!r} {gamma!r} {mu_r!r}"
    return law + " limit_damping"


def rigid_body_rebound(vn: float, vt: float, mu: float, restitution: float,
                       radius: float) -> dict[str, float]:
    """Rebound of a non-spinning sphere on a rigid plane by rigid-body theory with Coulomb
    friction (the stiff limit of Maw et al. 1976), signs as in :func:`wall_impact`.

    vn, vt are the incident normal (towards the plane, > 0) and tangential speeds (m/s).
    Returns ``vx`` (the centre's tangential velocity), ``omega_y`` (rad/s) and
    ``vt_contact`` (the contact point's) after the impact, and ``sliding`` (1.0 if the
    sphere slides all through the contact, else 0.0).
    """
    impulse = mu * (1.0 + restitution) * vn            # per unit mass, if sliding
    if vt > 3.5 * impulse:
        vx, omega = vt - impulse, 2.5 * impulse / radius
        return {"vx": vx, "omega_y": omega, "vt_contact": vx - radius * omega, "sliding": 1.0}
    vx = 5.0 / 7.0 * vt
    return {"vx": vx, "omega_y": vx / radius, "vt_contact": 0.0, "sliding": 0.0}


# ----------------------------------------------------------------------------- set-up

def _setup(lmp: Any, law_pair: str, law_wall: str | None, dt: float,
           gravity: float, skin: float) -> None:
    """Box (shrink-wrapped, so nothing is lost), law, integrator, optional floor."""
    cmds = [
        "units si",
        "dimension 3",
        "atom_style sphere",
        "atom_modify map array",
        "boundary m m m",
        "comm_modify vel yes",
        "region box block -1 1 -1 1 -1 1 units box",
        "create_box 1 box",
        f"neighbor {skin!r} bin",
        "neigh_modify delay 0 every 1 check yes",
        "pair_style granular",
        f"pair_coeff * * {law_pair}",
        "fix integrate all nve/sphere",
        f"timestep {dt!r}",
        "thermo 0",
    ]
    if law_wall is not None:
        cmds.append(f"fix floor all wall/gran granular {law_wall} zplane 0.0 NULL")
    if gravity:
        cmds.append(f"fix gravity all gravity {gravity!r} vector 0 0 -1")
    lmp.commands_list(cmds)


def _add_sphere(lmp: Any, k: int, x: tuple[float, float, float], radius: float,
                density: float, v: tuple[float, float, float],
                omega: tuple[float, float, float] = (0.0, 0.0, 0.0)) -> None:
    """Atom k (1-based) at x with velocity v and spin omega."""
    lmp.commands_list([
        f"create_atoms 1 single {x[0]!r} {x[1]!r} {x[2]!r} units box",
        f"set atom {k} diameter {2.0 * radius!r} density {density!r}",
        f"set atom {k} vx {v[0]!r} vy {v[1]!r} vz {v[2]!r}",
        f"set atom {k} omega {omega[0]!r} {omega[1]!r} {omega[2]!r}",
    ])


def _state(lmp: Any) -> dict[str, np.ndarray]:
    """Copies of x, v and omega, ordered by atom id."""
    n = lmp.extract_global("nlocal")
    order = np.argsort(np.array(lmp.numpy.extract_atom("id")[:n]))
    return {name: np.array(lmp.numpy.extract_atom(name)[:n], dtype=np.float64)[order]
            for name in ("x", "v", "omega")}


def _run_until(lmp: Any, first: int, chunk: int, done: Any, limit: int) -> int:
    """Run ``first`` steps, then chunks of ``chunk`` steps until ``done(state)``; steps."""
    lmp.command(f"run {first}")
    steps = first
    while not done(_state(lmp)):
        if steps >= limit:
            raise RuntimeError(f"the spheres did not separate in {steps} steps")
        lmp.command(f"run {chunk}")
        steps += chunk
    return steps


# ----------------------------------------------------------------------------- tests

def wall_impact(radius: float, density: float, young: float, poisson: float,
                restitution: float, mu: float, x_gamma_t: float, speed: float,
                angle_deg: float, dt: float, rolling: tuple[float, float, float] | None = None,
                duration: float | None = None, wall_young: float | None = None
                ) -> dict[str, float]:
    """Oblique impact of a sphere, without spin, on the floor (``zplane 0``) in LAMMPS.

    The sphere starts half a step's travel above the floor, moving at ``speed`` towards +x
    and -z at ``angle_deg`` from the floor's normal, and is run until it has left the
    floor (centre above r, moving up), or for ``duration``.

    Parameters
    ----------
    radius, density
        Sphere radius (m) and density (kg/m^3).
    young, poisson, restitution, mu, x_gamma_t
        The law of :func:`contact_law` (E of the particles, Pa).
    speed, angle_deg
        Impact speed (m/s) and incidence from the normal (0 normal, < 90).
    dt
        Time step, s (:data:`STEPS_PER_CONTACT` per :func:`hertz_contact_time`).
    rolling
        (k_roll, gamma_roll, mu_roll) of ``rolling sds``, or None.
    duration
        Simulated time, s; None: until the sphere has left the floor.
    wall_young
        E given to the wall fix (default ``young``: wall E* = E / (2 (1 - nu^2)));
        :func:`wall_young_for` gives the one of a chosen E* (2 E for a rigid plane).

    Returns
    -------
    dict
        ``vn_in``, ``vt_in`` (incident normal and tangential speeds), ``vx``, ``vy``,
        ``vz``, ``omega_x``, ``omega_y``, ``omega_z`` after the impact, ``vt_contact``
        (v_x - r omega_y, the contact point's tangential velocity), ``e_n`` (v_z / v_n),
        ``e_t`` (v_x / v_t, nan at normal impact), ``rebound_angle_deg`` (of the contact
        point, atan(vt_contact / v_z)), ``wall_e_star`` (Pa), ``contact_time`` (Hertz
        estimate, s), ``dt`` and ``steps``.
    """
    if not 0.0 <= angle_deg < 90.0:
        raise ValueError(f"the incidence must be in [0, 90) degrees, got {angle_deg!r}")
    theta = math.radians(angle_deg)
    vn, vt = speed * math.cos(theta), speed * math.sin(theta)
    e_wall = young if wall_young is None else wall_young
    gap = 0.5 * vn * dt
    lmp = new_lammps()
    try:
        _setup(lmp, contact_law(young, restitution, poisson, mu, x_gamma_t, rolling),
               contact_law(e_wall, restitution, poisson, mu, x_gamma_t, rolling), dt,
               0.0, radius)
        _add_sphere(lmp, 1, (0.0, 0.0, radius + gap), radius, density, (vt, 0.0, -vn))
        tc = hertz_contact_time(radius, density, e_wall, poisson, vn)
        chunk = max(1, math.ceil(tc / dt))
        if duration is not None:
            steps = max(1, round(duration / dt))
            lmp.command(f"run {steps}")
        else:
            steps = _run_until(lmp, 3 * chunk, chunk,
                               lambda s: s["x"][0, 2] > radius and s["v"][0, 2] > 0.0,
                               1000 * chunk)
        s = _state(lmp)
    finally:
        lmp.close()
    v, w = s["v"][0], s["omega"][0]
    vc = v[0] - radius * w[1]
    return {
        "vn_in": vn, "vt_in": vt,
        "vx": float(v[0]), "vy": float(v[1]), "vz": float(v[2]),
        "omega_x": float(w[0]), "omega_y": float(w[1]), "omega_z": float(w[2]),
        "vt_contact": float(vc),
        "e_n": float(v[2] / vn),
        "e_t": float(v[0] / vt) if vt > 0.0 else math.nan,
        "rebound_angle_deg": math.degrees(math.atan2(vc, v[2])),
        "wall_e_star": contact_modulus(e_wall, poisson),
        "contact_time": tc, "dt": dt, "steps": float(steps),
    }


def pair_impact(radius: float, density: float, young: float, poisson: float,
                restitution: float, mu: float, x_gamma_t: float, speed: float,
                angle_deg: float, dt: float, rolling: tuple[float, float, float] | None = None,
                duration: float | None = None) -> dict[str, Any]:
    """Oblique impact of two equal spheres, without spin, in LAMMPS.

    The line of centres is x: sphere 1 at -(r + g/2), sphere 2 at +(r + g/2), g half a
    step's approach; velocities +-(v_n, v_t, 0) / 2, so the relative velocity
    v_1 - v_2 = (v_n, v_t, 0) has ``speed`` at ``angle_deg`` from the line of centres.
    Run until they have separated, or for ``duration``.

    Parameters
    ----------
    radius, density, young, poisson, restitution, mu, x_gamma_t, speed, angle_deg, dt,
    rolling, duration
        As for :func:`wall_impact`.

    Returns
    -------
    dict
        ``x1``, ``x2``, ``v1``, ``v2``, ``omega1``, ``omega2`` (arrays (3,), at the end),
        ``vn_in``, ``vt_in``, ``e_n`` ((v_2x - v_1x) / v_n), ``vt_contact`` (relative
        tangential velocity of the contact points, v_1y - v_2y + r (omega_1z + omega_2z),
        whose incident value is v_t), ``contact_time``, ``dt`` and ``steps``.

    Notes
    -----
    ``e_n`` and ``vt_contact`` are taken along the line of centres at first contact (x)
    and its tangent (y). The line of centres turns during the contact by about
    v_t t_c / (2 r), which mixes the two at grazing incidence: for alumina at 3.9 m/s,
    e_n falls from 0.98 to 0.88 at 85 degrees although the law's restitution is the same.
    """
    if not 0.0 <= angle_deg < 90.0:
        raise ValueError(f"the incidence must be in [0, 90) degrees, got {angle_deg!r}")
    theta = math.radians(angle_deg)
    vn, vt = speed * math.cos(theta), speed * math.sin(theta)
    gap = 0.5 * vn * dt
    half = radius + 0.5 * gap
    lmp = new_lammps()
    try:
        _setup(lmp, contact_law(young, restitution, poisson, mu, x_gamma_t, rolling), None,
               dt, 0.0, radius)
        _add_sphere(lmp, 1, (-half, 0.0, 0.0), radius, density, (0.5 * vn, 0.5 * vt, 0.0))
        _add_sphere(lmp, 2, (half, 0.0, 0.0), radius, density, (-0.5 * vn, -0.5 * vt, 0.0))
        tc = hertz_contact_time(radius, density, young, poisson, vn, pair=True)
        chunk = max(1, math.ceil(tc / dt))

        def apart(s: dict[str, np.ndarray]) -> bool:
            d = s["x"][1] - s["x"][0]
            return bool(np.linalg.norm(d) > 2.0 * radius and np.dot(s["v"][1] - s["v"][0], d) > 0)

        if duration is not None:
            steps = max(1, round(duration / dt))
            lmp.command(f"run {steps}")
        else:
            steps = _run_until(lmp, 3 * chunk, chunk, apart, 1000 * chunk)
        s = _state(lmp)
    finally:
        lmp.close()
    x1, x2 = s["x"]
    v1, v2 = s["v"]
    w1, w2 = s["omega"]
    return {
        "x1": x1, "x2": x2, "v1": v1, "v2": v2, "omega1": w1, "omega2": w2, "vn_in": vn, "vt_in": vt,
        "e_n": float((v2[0] - v1[0]) / vn),
        "vt_contact": float(v1[1] - v2[1] + radius * (w1[2] + w2[2])),
        "contact_time": tc, "dt": dt, "steps": float(steps),
    }


def equilibrium_overlap(radius: float, density: float, young: float, poisson: float,
                        gravity: float) -> float:
    """Overlap of a sphere resting on the floor under its weight, Hertz with the E* of
    :func:`contact_modulus`: m g = 4/3 E* sqrt(r) delta^(3/2), m."""
    weight = sphere_mass(radius, density) * gravity
    return (0.75 * weight / (contact_modulus(young, poisson) * math.sqrt(radius))) ** (2.0 / 3.0)


def rolling_on_floor(radius: float, density: float, young: float, poisson: float,
                     restitution: float, mu: float, k_roll: float, gamma_roll: float,
                     mu_roll: float, v0: float, dt: float, duration: float,
                     gravity: float = 9.81, x_gamma_t: float = 0.0, every: int | None = None,
                     wall_young: float | None = None) -> dict[str, Any]:
    """A sphere rolling on the floor with ``rolling sds`` resistance, in LAMMPS.

    The sphere rests on the floor at its equilibrium overlap
    (:func:`equilibrium_overlap`, at rest in the normal direction) and starts rolling
    without slip: v_x = v0, omega_y = v0 / r. One run of ``duration``; the samples come
    from ``fix print`` every ``every`` steps within that run (a loop of ``run`` commands
    would recompute the forces at each run's set-up, with half-step velocities replaced
    by full-step ones, and rescale a sliding tangential history there).

    Parameters
    ----------
    radius, density, young, poisson, restitution, mu, x_gamma_t
        As for :func:`wall_impact` (x_gamma_t defaults to 0).
    k_roll, gamma_roll, mu_roll
        ``rolling sds`` stiffness (N/m), damping (N s/m) and rolling friction coefficient.
    v0
        Initial velocity of the centre along +x, m/s.
    dt, duration
        Time step and simulated time, s.
    gravity
        Gravitational acceleration along -z, m/s^2.
    every
        Steps between samples; default: about 200 samples.
    wall_young
        E given to the floor, as in :func:`wall_impact`.

    Returns
    -------
    dict
        ``t``, ``vx``, ``omega_y``, ``z`` and ``slip`` (v_x - r omega_y) arrays, and
        ``delta_eq`` (m), ``dt``, ``steps``.
    """
    e_wall = young if wall_young is None else wall_young
    steps = max(1, round(duration / dt))
    every = every or max(1, steps // 200)
    delta = equilibrium_overlap(radius, density, e_wall, poisson, gravity)
    rolling = (k_roll, gamma_roll, mu_roll)
    lmp = new_lammps()
    try:
        with tempfile.TemporaryDirectory() as tmp:
            out = Path(tmp) / "samples.txt"
            _setup(lmp, contact_law(young, restitution, poisson, mu, x_gamma_t, rolling),
                   contact_law(e_wall, restitution, poisson, mu, x_gamma_t, rolling), dt,
                   gravity, radius)
            _add_sphere(lmp, 1, (0.0, 0.0, radius - delta), radius, density, (v0, 0.0, 0.0),
                        (0.0, v0 / radius, 0.0))
            lmp.commands_list([
                "compute spin all property/atom omegay",
                "compute wy all reduce sum c_spin",
                "variable t equal time",
                "variable vx equal vx[1]",
                "variable z equal z[1]",
                "variable wy equal c_wy",
                f"fix samples all print {every} \"${{t}} ${{vx}} ${{wy}} ${{z}}\" "
                f"file {out} screen no",
                f"run {steps}",
                "unfix samples",
            ])
            data = np.loadtxt(out, comments="#", ndmin=2)
    finally:
        lmp.close()
    t, vx, wy, z = data.T
    return {"t": t, "vx": vx, "omega_y": wy, "z": z, "slip": vx - radius * wy,
            "delta_eq": delta, "dt": dt, "steps": steps}
