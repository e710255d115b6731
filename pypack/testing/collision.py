"""Head-on two-body collisions: two equal spheres, or one sphere and a wall.

One :func:`pypack.simulate` call runs the whole collision in the compiled core. Nothing
acts outside the contact (the scene must have no gravity, drag or near-field force), so
the gap closes at the impact speed and opens at the exit speed exactly, and the final
state alone gives the contact time::

    t_contact = T - gap(T) / v_out - gap0 / v_in

with T the simulated time and gap0 the initial surface gap. The restitution coefficient
is e = v_out / v_in. The contact law is that of docs/model.md §2 (Hertz normal force
with the damping d* of the paper), the step that of §3.

References that do not come from the core's integrator: :func:`hertz_time` (eq. 23 of
the paper, or with ``exact=True`` Hertz's exact constant) and :func:`reference` (the
two-body equation integrated by scipy to rtol 1e-12).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy.integrate import solve_ivp
from scipy.special import gamma

from ..errors import ParameterError, UnstableStepError
from ..native.settle import simulate
from ..native.state import State
from ..scene.container import Scene
from ..scene.physics import collision_time, effective_modulus, masses, time_step

__all__ = ["HERTZ_CONSTANT", "Collision", "effective", "energy_ratio", "head_on",
           "hertz_time", "reference"]

#: Hertz's exact contact-time constant C of t_c = C [(m*)^2 / (r* E*^2 v)]^(1/5):
#: 2 sqrt(pi) Gamma(7/5) / Gamma(9/10) (15/16)^(2/5) = 2.86827; eq. 23 rounds it to 2.87.
HERTZ_CONSTANT = float(2.0 * math.sqrt(math.pi) * gamma(1.4) / gamma(0.9) * (15.0 / 16.0) ** 0.4)


@dataclass(frozen=True)
class Collision:
    """Outcome of one head-on collision (see :func:`head_on`).

    Attributes
    ----------
    contact_time : float, s
        Time from first touch to separation, from the final gap; NaN unless
        ``separated``.
    restitution : float
        e = v_out / v_in, the normal separation speed after over the approach speed
        before (negative while the bodies still approach; NaN for a non-finite state).
    max_overlap : float
        Largest overlap delta / min(r_i, r_j) during the run (the core's record).
    separated : bool
        The bodies had parted at the end: positive gap and positive exit speed.
    steps : int
        Time steps run.
    dt : float, s
        The step.
    gap : float, m
        The initial surface gap.
    wall_time_s : float, s
        Wall time of the core.
    state : State
        The final state, for further checks.
    """

    contact_time: float
    restitution: float
    max_overlap: float
    separated: bool
    steps: int
    dt: float
    gap: float
    wall_time_s: float
    state: State = field(repr=False)


def head_on(scene: Scene, speed: float, *, radius: float | None = None,
            wall: int | None = None, gap: float | None = None, phase: float = 0.0,
            after: float | None = None) -> Collision:
    """Run one head-on collision and measure it.

    Parameters
    ----------
    scene : Scene
        Material (damping, wall material), integrator, step ``dynamics.dt`` (a number or
        ``"auto"``) and dimension. It must have ``forces.gravity = 0``,
        ``forces.drag = 0`` and no near-field force: the measurement needs free flight
        outside the contact.
    speed : float, m/s
        Approach speed v_in > 0: the relative speed of a pair, the normal speed of a
        wall impact.
    radius : float, m, optional
        Sphere radius (both spheres of a pair); ``scene.particles.r_min`` by default.
    wall : int, optional
        None (default): two equal spheres approaching along x at the domain centre (on
        the axis of a cylinder), at +-v_in / 2. An axis: one sphere hitting a wall along
        that axis -- the floor (``wall = dim - 1``, at 0) or, in a box with walls, the
        lateral wall at the far end of a lateral axis (x = L for 0, y = B for 1 in 3D).
    gap : float, m, optional
        Initial surface gap. By default ``(2 + phase) * speed * dt``: the surfaces meet
        ``2 + phase`` steps after the start.
    phase : float
        Fraction of a step at which the surfaces meet, in [0, 1) (with the default gap).
    after : float, s, optional
        Time simulated after the surfaces meet; by default three Hertz collision times
        (eq. 23 of the paper at ``speed``) plus four steps. The run lasts
        ``ceil((gap / speed + after) / dt)`` steps.

    Returns
    -------
    Collision

    Raises
    ------
    ParameterError
        For a scene with forces outside the contact or a wrong argument.
    UnstableStepError
        When the core stops (the step is too large for the contact).
    """
    dim = scene.domain.dimension
    forces = scene.forces
    if forces.gravity != 0.0 or forces.drag != 0.0 or forces.nearfield.active:
        raise ParameterError("head_on needs free flight outside the contact: set "
                             "forces.gravity = 0, forces.drag = 0 and no forces.nearfield")
    if not (math.isfinite(speed) and speed > 0.0):
        raise ParameterError(f"speed must be a finite number > 0 m/s, got {speed!r}")
    if wall is not None and wall not in range(dim):
        raise ParameterError(f"wall must be None or an axis 0 ... {dim - 1}, got {wall!r}")
    r = scene.particles.r_min if radius is None else float(radius)
    dt = time_step(scene)
    gap0 = (2.0 + phase) * speed * dt if gap is None else float(gap)
    if not (math.isfinite(gap0) and gap0 > 0.0):
        raise ParameterError(f"the initial gap must be > 0 m, got {gap0!r}")
    if after is None:
        after = 3.0 * hertz_time(scene, speed, radius=r, wall=wall is not None) + 4.0 * dt
    nsteps = int(math.ceil((gap0 / speed + after) / dt))

    domain = scene.domain
    if getattr(domain, "cylinder", False):           # axis through x = y = 0
        extents, centre = (), np.array([0.0, 0.0, 0.5 * domain.height])
    else:
        extents = (*domain.lateral, domain.height)
        centre = np.array([0.5 * e for e in extents])
    if wall is not None and wall < dim - 1 and (not extents or getattr(domain, "periodic", False)):
        raise ParameterError("head_on: a lateral wall needs a box with walls (not a cylinder "
                             "or a periodic box); the floor is wall = dim - 1")
    if wall is None:
        x = np.tile(centre, (2, 1))
        x[0, 0] = centre[0] - (r + gap0 / 2.0)
        x[1, 0] = centre[0] + (r + gap0 / 2.0)
        v = np.zeros((2, dim))
        v[0, 0], v[1, 0] = speed / 2.0, -speed / 2.0
        radii = [r, r]
    else:
        x = centre[None, :].copy()
        v = np.zeros((1, dim))
        floor = wall == dim - 1
        x[0, wall] = r + gap0 if floor else extents[wall] - r - gap0
        v[0, wall] = -speed if floor else speed
        radii = [r]

    state = simulate(x, v, radii, scene, nsteps * dt)
    p, u = state.positions, state.velocities
    if wall is None:
        v_out = u[1, 0] - u[0, 0]
        gap_end = p[1, 0] - p[0, 0] - 2.0 * r
    elif wall == dim - 1:
        v_out, gap_end = u[0, wall], p[0, wall] - r
    else:
        v_out, gap_end = -u[0, wall], extents[wall] - r - p[0, wall]
    duration = state.info["steps"] * dt
    separated = bool(v_out > 0.0 and gap_end > 0.0)
    t_contact = duration - gap_end / v_out - gap0 / speed if separated else math.nan
    return Collision(contact_time=float(t_contact), restitution=float(v_out / speed),
                     max_overlap=float(state.info["max_overlap"]), separated=separated,
                     steps=int(state.info["steps"]), dt=dt, gap=gap0,
                     wall_time_s=float(state.info["wall_time_s"]), state=state)


def energy_ratio(scene: Scene, speed: float, *, phases: int = 16, radius: float | None = None,
                 wall: int | None = None, after: float | None = None) -> float:
    """Energy out over energy in, e^2, of a head-on collision, averaged over contact
    phases: the mean of ``head_on(...).restitution ** 2`` for ``phase = k / phases``,
    k = 0 ... phases - 1 (the default gap), a measure of the step's stability.

    Returns inf when the core stops with UnstableStepError or a collision ends with
    e <= 0 or a non-finite state. Arguments as in :func:`head_on`.
    """
    ratios = []
    for k in range(phases):
        try:
            e = head_on(scene, speed, radius=radius, wall=wall, phase=k / phases,
                        after=after).restitution
        except UnstableStepError:
            return math.inf
        ratios.append(e * e if e > 0.0 else math.inf)       # NaN (not finite) is not > 0
    return float(np.mean(ratios))


def effective(scene: Scene, *, radius: float | None = None,
              wall: bool = False) -> tuple[float, float, float]:
    """(m* kg, r* m, E* Pa) of a head-on collision: a pair of equal spheres has m/2, r/2
    and the particles' E*; a wall impact m, r and the wall's E* (``material.wall_young``,
    ``wall_poisson``). ``radius`` is ``scene.particles.r_min`` by default."""
    m = scene.material
    r = scene.particles.r_min if radius is None else float(radius)
    mass = float(masses(np.array([r]), scene.particles.density)[0])
    if not wall:
        return mass / 2.0, r / 2.0, effective_modulus(m.young, m.poisson, m.young, m.poisson)
    return mass, r, effective_modulus(m.young, m.poisson, m.wall_young or m.young,
                                      m.poisson if m.wall_poisson is None else m.wall_poisson)


def hertz_time(scene: Scene, speed: float, *, radius: float | None = None,
               wall: bool = False, exact: bool = False) -> float:
    """Undamped Hertz contact time of a head-on collision at ``speed`` (m/s), s: eq. 23 of
    the paper (:func:`pypack.scene.physics.collision_time`, constant 2.87), or with
    ``exact=True`` :data:`HERTZ_CONSTANT`. m*, r*, E* as in :func:`effective`."""
    mstar, rstar, estar = effective(scene, radius=radius, wall=wall)
    if exact:
        return HERTZ_CONSTANT * (mstar**2 / (rstar * estar**2 * speed)) ** 0.2
    return collision_time(mstar, rstar, estar, speed)


def reference(scene: Scene, speed: float, *, radius: float | None = None,
              wall: bool = False) -> tuple[float, float]:
    """(contact time s, restitution) of a head-on collision by a tight ODE integration.

    The two-body equation of docs/model.md §2,
    m* delta'' = -max(0, (4/3) E* sqrt(r*) delta^(3/2) + d* delta'),
    d* = 2 xi sqrt(2 sqrt(r*) E* m*) delta^(1/4), with xi = ``material.damping``, from
    delta = 0, delta' = speed, integrated by scipy's DOP853 (rtol 1e-12) until the overlap
    returns to zero (the force is clamped at >= 0, as in the core): a reference that does
    not use the core's integrator. m*, r*, E* as in :func:`effective`.
    """
    mstar, rstar, estar = effective(scene, radius=radius, wall=wall)
    k = 4.0 / 3.0 * estar * math.sqrt(rstar)
    c = 2.0 * scene.material.damping * math.sqrt(2.0 * math.sqrt(rstar) * estar * mstar)
    dmax = (15.0 * mstar * speed**2 / (16.0 * estar * math.sqrt(rstar))) ** 0.4
    scale = dmax / speed

    def rhs(_t: float, y: np.ndarray) -> list[float]:
        d = max(y[0], 0.0)
        return [y[1], -max(0.0, k * d**1.5 + c * d**0.25 * y[1]) / mstar]

    def leave(_t: float, y: np.ndarray) -> float:
        return y[0]

    leave.terminal = True
    leave.direction = -1
    sol = solve_ivp(rhs, (0.0, 20.0 * scale), [0.0, speed], method="DOP853", events=leave,
                    rtol=1e-12, atol=[1e-15 * dmax, 1e-15 * speed], first_step=1e-9 * scale)
    return float(sol.t_events[0][0]), -float(sol.y_events[0][0][1]) / speed
