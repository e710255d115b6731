"""The pypack side of the impact tests: the cases of ``lammps_impacts.py`` (a sphere on
the floor, two equal spheres, a sphere rolling on the floor) run by
:func:`pypack.simulate` with the history laws, ``material.tangential = "mindlin"`` and
``material.rolling = "sds"`` (docs/model.md §2).

Mapping of LAMMPS's law (``hertz/material E e nu damping coeff_restitution tangential
mindlin NULL x_gamma_t mu [rolling sds k g mu_r] limit_damping``):

- E, nu -> ``material.young``, ``material.poisson``; e -> ``material.damping`` =
  :func:`pypack.export.contact.damping_ratio` (e), the same normal damping force;
  x_gamma_t -> ``material.tangential_damping``; mu -> ``material.friction`` and
  ``material.wall_friction``; sds k, g, mu_r -> ``material.rolling_stiffness``,
  ``rolling_damping``, ``rolling_friction``; ``limit_damping`` is pypack's clamp F_n >= 0.
- The wall: LAMMPS's ``fix wall/gran`` given E_L has E* = E_L / (2 (1 - nu^2)) and
  G* = E_L / (4 (2 - nu) (1 + nu)); pypack's wall of ``wall_young`` W and the particles'
  nu has E* = E W / ((1 - nu^2) (E + W)) and G* = E W / (2 (2 - nu) (1 + nu) (E + W)).
  Both agree for W = E E_L / (2 E - E_L) (:func:`pypack_wall_young`): W = E for E_L = E,
  and a rigid plane (E_L = 2 E, E* = E / (1 - nu^2)) for W -> infinity, here
  :data:`RIGID_WALL` = 1e30 Pa (E* then equals E / (1 - nu^2) to round-off).

The cases start as in ``lammps_impacts.py`` (same positions and velocities, no spin);
with the same dt the two codes then take the same steps: LAMMPS's velocity Verlet,
written with its half-step velocities, is pypack's symplectic Euler, and the law reads
the velocities of the same instant in both (docs/model.md §3).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

import pypack
from pypack.export.contact import damping_ratio

#: pypack's ``material.wall_young`` (Pa) of a rigid plane.
RIGID_WALL = 1.0e30
#: The side of the (square) box, m; the cases run near its middle, far from its walls.
BOX = 0.1


def pypack_wall_young(young: float, lammps_wall_young: float) -> float:
    """pypack's ``material.wall_young`` whose E* and G* are those of a LAMMPS
    ``fix wall/gran`` given ``lammps_wall_young`` (equal nu): E E_L / (2 E - E_L), Pa;
    :data:`RIGID_WALL` for E_L >= 2 E (a rigid plane)."""
    if lammps_wall_young >= 2.0 * young:
        return RIGID_WALL
    return young * lammps_wall_young / (2.0 * young - lammps_wall_young)


def impact_scene(radius: float, density: float, young: float, poisson: float,
                 restitution: float, mu: float, x_gamma_t: float, dt: float,
                 wall_young: float | None = None,
                 rolling: tuple[float, float, float] | None = None,
                 gravity: float = 0.0) -> pypack.Scene:
    """The scene of these tests: a 3D box of side :data:`BOX`, the Mindlin law with
    rotations, no drag.

    Parameters
    ----------
    radius, density, young, poisson, restitution, mu, x_gamma_t
        As LAMMPS's law (``lammps_impacts.contact_law``); e becomes the damping ratio.
    dt
        Time step, s.
    wall_young
        pypack's ``material.wall_young`` (Pa); default the particles' E.
    rolling
        (k_roll N/m, gamma_roll N s/m, mu_roll) of ``sds``, or None.
    gravity
        m/s^2, along -z.
    """
    material: dict[str, Any] = {
        "young": young, "poisson": poisson, "damping": damping_ratio(restitution),
        "friction": mu, "wall_friction": mu, "tangential": "mindlin",
        "tangential_damping": x_gamma_t,
        "wall_young": young if wall_young is None else wall_young}
    if rolling is not None:
        k, gamma, mu_r = rolling
        material.update(rolling="sds", rolling_stiffness=k, rolling_damping=gamma,
                        rolling_friction=mu_r)
    return pypack.Scene.from_dict({
        "domain": {"dimension": 3, "length": BOX, "width": BOX, "height": BOX},
        "particles": {"density": density, "radius": radius},
        "material": material,
        "forces": {"gravity": gravity, "drag": 0.0},
        "dynamics": {"rotations": True, "dt": dt},
    })


def _run_until(x: np.ndarray, v: np.ndarray, radii: list[float], scene: pypack.Scene,
               dt: float, chunk: int, done: Any, limit: int) -> tuple[Any, int]:
    """Stages of ``chunk`` steps, the history carried on, until ``done(state)``."""
    state, steps = None, 0
    w = np.zeros((len(radii), 3))
    history = None
    while state is None or not done(state):
        if steps >= limit:
            raise RuntimeError(f"the spheres did not separate in {steps} steps")
        state = pypack.simulate(x, v, radii, scene, chunk * dt, spins=w, dt=dt,
                                history=history)
        x, v, w, history = state.positions, state.velocities, state.spins, state.history
        steps += chunk
    return state, steps


def wall_impact(radius: float, density: float, young: float, poisson: float,
                restitution: float, mu: float, x_gamma_t: float, speed: float,
                angle_deg: float, dt: float, wall_young: float | None = None,
                contact_time: float | None = None) -> dict[str, float]:
    """Oblique impact of a sphere on the floor in pypack, as
    ``lammps_impacts.wall_impact`` (same start, same returned keys).

    Parameters
    ----------
    radius, density, young, poisson, restitution, mu, x_gamma_t, speed, angle_deg, dt
        As ``lammps_impacts.wall_impact``.
    wall_young
        pypack's ``material.wall_young`` (:func:`pypack_wall_young`); default E.
    contact_time
        An estimate of the contact's duration (s): the first stage runs 3 of them,
        then one more each until the sphere has left the floor; default 200 dt.

    Returns
    -------
    dict
        ``vn_in``, ``vt_in``, ``vx``, ``vy``, ``vz``, ``omega_x``, ``omega_y``,
        ``omega_z``, ``vt_contact``, ``e_n``, ``e_t``, ``rebound_angle_deg``, ``dt``,
        ``steps`` (as LAMMPS's).
    """
    theta = math.radians(angle_deg)
    vn, vt = speed * math.cos(theta), speed * math.sin(theta)
    scene = impact_scene(radius, density, young, poisson, restitution, mu, x_gamma_t, dt,
                         wall_young)
    x = np.array([[0.5 * BOX, 0.5 * BOX, radius + 0.5 * vn * dt]])
    v = np.array([[vt, 0.0, -vn]])
    chunk = max(1, math.ceil((contact_time or 200.0 * dt) / dt))
    state, steps = _run_until(
        x, v, [radius], scene, dt, chunk,
        lambda s: s.positions[0, 2] > radius and s.velocities[0, 2] > 0.0, 1000 * chunk)
    u, w = state.velocities[0], state.spins[0]
    vc = u[0] - radius * w[1]
    return {"vn_in": vn, "vt_in": vt,
            "vx": float(u[0]), "vy": float(u[1]), "vz": float(u[2]),
            "omega_x": float(w[0]), "omega_y": float(w[1]), "omega_z": float(w[2]),
            "vt_contact": float(vc), "e_n": float(u[2] / vn),
            "e_t": float(u[0] / vt) if vt > 0.0 else math.nan,
            "rebound_angle_deg": math.degrees(math.atan2(vc, u[2])),
            "dt": dt, "steps": float(steps)}


def pair_impact(radius: float, density: float, young: float, poisson: float,
                restitution: float, mu: float, x_gamma_t: float, speed: float,
                angle_deg: float, dt: float, contact_time: float | None = None
                ) -> dict[str, Any]:
    """Oblique impact of two equal spheres in pypack, as ``lammps_impacts.pair_impact``
    (line of centres x, relative velocity (v_n, v_t, 0), the pair centred in the box).

    Parameters
    ----------
    radius, density, young, poisson, restitution, mu, x_gamma_t, speed, angle_deg, dt,
    contact_time
        As :func:`wall_impact`.

    Returns
    -------
    dict
        ``v1``, ``v2``, ``omega1``, ``omega2`` (arrays (3,)), ``vn_in``, ``vt_in``,
        ``e_n``, ``vt_contact``, ``dt``, ``steps`` (as LAMMPS's).
    """
    theta = math.radians(angle_deg)
    vn, vt = speed * math.cos(theta), speed * math.sin(theta)
    half = radius + 0.25 * vn * dt
    c = np.full(3, 0.5 * BOX)
    x = np.array([c - [half, 0.0, 0.0], c + [half, 0.0, 0.0]])
    v = np.array([[0.5 * vn, 0.5 * vt, 0.0], [-0.5 * vn, -0.5 * vt, 0.0]])
    scene = impact_scene(radius, density, young, poisson, restitution, mu, x_gamma_t, dt)

    def apart(s: Any) -> bool:
        d = s.positions[1] - s.positions[0]
        return bool(np.linalg.norm(d) > 2.0 * radius
                    and np.dot(s.velocities[1] - s.velocities[0], d) > 0.0)

    chunk = max(1, math.ceil((contact_time or 200.0 * dt) / dt))
    state, steps = _run_until(x, v, [radius, radius], scene, dt, chunk, apart, 1000 * chunk)
    (v1, v2), (w1, w2) = state.velocities, state.spins
    return {"v1": v1, "v2": v2, "omega1": w1, "omega2": w2, "vn_in": vn, "vt_in": vt,
            "e_n": float((v2[0] - v1[0]) / vn),
            "vt_contact": float(v1[1] - v2[1] + radius * (w1[2] + w2[2])),
            "dt": dt, "steps": float(steps)}


def rolling_on_floor(radius: float, density: float, young: float, poisson: float,
                     restitution: float, mu: float, k_roll: float, gamma_roll: float,
                     mu_roll: float, v0: float, dt: float, duration: float, delta: float,
                     gravity: float = 9.81, x_gamma_t: float = 0.0, every: int = 1000,
                     wall_young: float | None = None) -> dict[str, Any]:
    """A sphere rolling on the floor with ``sds`` resistance in pypack, as
    ``lammps_impacts.rolling_on_floor``: at rest in the normal direction at the overlap
    ``delta`` (m), rolling without slip at v0 (m/s) along +x; stages of ``every`` steps
    (the history carried from one to the next: the same as one stage) give the samples.

    Returns
    -------
    dict
        ``t``, ``vx``, ``omega_y``, ``z``, ``slip`` arrays (after each stage), ``dt``,
        ``steps``.
    """
    scene = impact_scene(radius, density, young, poisson, restitution, mu, x_gamma_t, dt,
                         wall_young, (k_roll, gamma_roll, mu_roll), gravity)
    x = np.array([[0.2 * BOX, 0.5 * BOX, radius - delta]])
    v = np.array([[v0, 0.0, 0.0]])
    w = np.array([[0.0, v0 / radius, 0.0]])
    history = None
    rows = []
    stages = max(1, round(duration / (every * dt)))
    for k in range(1, stages + 1):
        s = pypack.simulate(x, v, [radius], scene, every * dt, spins=w, dt=dt,
                            history=history)
        x, v, w, history = s.positions, s.velocities, s.spins, s.history
        rows.append((k * every * dt, v[0, 0], w[0, 1], x[0, 2]))
    t, vx, wy, z = np.array(rows).T
    return {"t": t, "vx": vx, "omega_y": wy, "z": z, "slip": vx - radius * wy, "dt": dt,
            "steps": stages * every}
