"""One settling stage in the compiled core (docs/model.md §3): the parameter arrays of
``_core.settle``, Ctrl-C while it runs, the energy at which a stage ends."""

from __future__ import annotations

import contextlib
import functools
import math
import numbers
import signal
import threading
import time
import types
from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from .. import _core
from ..errors import ParameterError, PypackError
from ..scene.container import Scene
from ..scene.physics import masses, time_step
from .convert import (
    INT32_MAX,
    _as_columns,
    _finite_real,
    _integer,
    _spin_columns,
    cell_order,
    real_array,
)
from .rsa import container
from .state import ContactHistory, State
from .status import INTEGRATORS, Status, raise_for_status

#: Kinetic-energy samples returned per settling stage.
KE_SAMPLES = 100

#: The names of the slots of ``_core.settle``'s real and integer parameter arrays, in the
#: order in which ``_core.settle_slots`` gives their positions (fortran/pypack_core_api.f90);
#: the positions themselves are the core's (fortran/pypack_params.f90, rp_* and ip_*).
REAL_PARAMETERS = (
    "box", "period", "cylinder_radius", "density", "young", "poisson", "young_wall",
    "poisson_wall", "damping", "friction", "wall_friction", "gravity", "drag", "vfluid",
    "alpha1", "beta1", "alpha2", "beta2", "cutoff", "dt", "skin", "max_overlap", "ke_stop",
    "tangential_damping", "rolling_stiffness", "rolling_damping", "rolling_friction",
)
INTEGER_PARAMETERS = ("nsteps", "check_every", "nthreads", "integrator", "n_held",
                      "ke_stop_from", "tangential", "rolling")
#: The core's codes of the tangential and rolling laws (fortran/pypack_contact.f90).
TANGENTIAL_LAWS = {"sliding": 0, "mindlin": 1}
ROLLING_LAWS = {"none": 0, "sds": 1}


@dataclass(frozen=True)
class ParameterSlots:
    """Where each named parameter sits in ``_core.settle``'s arrays (0-based)."""

    real: Mapping[str, slice]         #: name -> its slots (3 for a vector) in rpar
    n_real: int
    integer: Mapping[str, int]        #: name -> its slot in ipar
    n_int: int


@functools.cache
def parameter_slots() -> ParameterSlots:
    """The layout of the parameter arrays, asked of the compiled core once per process."""
    real, integer, n_real, n_int = _core.settle_slots()
    starts = [int(s) - 1 for s in real]
    bounds = sorted(starts) + [int(n_real)]
    stop = dict(zip(bounds, bounds[1:], strict=False))    # a slot runs up to the next one
    return ParameterSlots(
        types.MappingProxyType({name: slice(s, stop[s]) for name, s in
                                zip(REAL_PARAMETERS, starts, strict=True)}), int(n_real),
        types.MappingProxyType({name: int(s) - 1 for name, s in
                                zip(INTEGER_PARAMETERS, integer, strict=True)}), int(n_int))


def parameter_arrays(real: Mapping[str, Any], integer: Mapping[str, int]
                     ) -> tuple[np.ndarray, np.ndarray]:
    """``_core.settle``'s arrays ``rpar`` (float64) and ``ipar`` (C int), filled by name.

    ``real`` must give every name of :data:`REAL_PARAMETERS` (SI units; box, period and
    vfluid three values each), ``integer`` every name of :data:`INTEGER_PARAMETERS`, and
    neither any other name.
    """
    slots = parameter_slots()
    for given, wanted, kind in ((real, slots.real, "real"), (integer, slots.integer, "integer")):
        if set(given) != set(wanted):
            raise ParameterError(f"settle's {kind} parameters: missing "
                             f"{sorted(set(wanted) - set(given))}, unknown "
                             f"{sorted(set(given) - set(wanted))}")
    rpar = np.zeros(slots.n_real)
    for name, value in real.items():
        where = slots.real[name]
        values = np.asarray(value, dtype=np.float64).reshape(-1)
        if values.size != where.stop - where.start:
            raise ParameterError(f"settle's parameter {name} takes {where.stop - where.start} "
                             f"values, got {values.size}")
        rpar[where] = values
    ipar = np.zeros(slots.n_int, dtype=np.intc)
    for name, value in integer.items():
        number = _integer(value, f"settle's parameter {name}", -INT32_MAX)
        if number > INT32_MAX:
            raise ParameterError(f"settle's parameter {name} must be an integer <= "
                                 f"{INT32_MAX}, got {value!r}")
        ipar[slots.integer[name]] = number
    return rpar, ipar


#: Particle-steps between two calls of the core's progress callback (about 0.1 s).
CHECK_PARTICLE_STEPS = 1_000_000


class _Interrupts:
    """Ctrl-C (and SIGTERM, SIGHUP) while the compiled core runs a stage.

    In the main thread, while the stage runs, each of these signals whose handler is a
    Python function only records itself (a handler that cannot raise). The core asks
    :meth:`progress` every few steps; it then acts as the caller's handler would: with
    Python's default SIGINT handler Ctrl-C stops the stage at once; a handler of the
    caller's own (a study's, the command line's) is called right there, inside the
    callback where its exception can be caught, and the stage stops only if it raises.
    An ignored or default signal keeps its disposition, and outside the main thread
    nothing is swapped.
    """

    SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)

    def __init__(self) -> None:
        self.pending: list[int] = []
        self.stop = False
        self.error: BaseException | None = None
        main = threading.current_thread() is threading.main_thread()
        self.previous: dict[int, Any] = {}
        if main:
            for sig in self.SIGNALS:
                handler = signal.getsignal(sig)
                if callable(handler):
                    self.previous[sig] = handler

    def _record(self, signum: int, frame: Any) -> None:
        self.pending.append(signum)

    def progress(self, steps: int) -> int:
        """Asked by the core between steps: 1 stops the stage."""
        while self.pending:
            signum = self.pending.pop(0)
            handler = self.previous[signum]
            if handler is signal.default_int_handler:
                self.stop = True
            else:
                try:
                    handler(signum, None)
                except BaseException as exc:          # noqa: BLE001 - re-raised after
                    self.error, self.stop = exc, True
        return 1 if self.stop else 0

    @contextlib.contextmanager
    def watching(self) -> Iterator[_Interrupts]:
        for sig in self.previous:
            signal.signal(sig, self._record)
        try:
            yield self
        finally:
            for sig, handler in self.previous.items():
                signal.signal(sig, handler)
            self.progress(0)                     # a signal after the last check



def simulate(positions: Any, velocities: Any, radii: Any, scene: Scene, duration: float,
             spins: Any = None, *, threads: int = 1, held: Any = None,
             dt: float | None = None, history: ContactHistory | None = None) -> State:
    """Run one settling stage (no RSA): the whole time loop runs in the compiled core.

    Parameters
    ----------
    positions : (N, dim) array_like, m
        Centres, with a floor at 0: a box is [0, L] (x [0, B] in 3D) laterally (the
        periodic axes of a periodic box are wrapped into it); a cylinder's centres are
        measured from its axis, x = y = 0.
    velocities : (N, dim) array_like, m/s
    radii : (N,) array_like, m
    scene : Scene
        Material, forces and dynamics; ``domain.dimension`` must match ``dim``.
    duration : float, s
        Simulated time; ``round(duration / dt)`` steps are run.
    spins : (N,) (2D) or (N, 3) (3D) array_like, rad/s, optional
        Initial spins; ignored (and returned as None) when rotations are off.
    threads : int
        OpenMP threads for the pair loop (results agree to round-off).
    held : (N,) array_like of bool, optional
        Particles held fixed at rest (the active zone, docs/model.md §3): they are
        contact partners of the moving ones but are not integrated and have no pairs
        among themselves; their velocities and spins are taken and returned as zero.
    dt : float, optional
        The time step, s: a run's one step, as :func:`pypack.generate` passes it; default
        :func:`pypack.scene.physics.time_step` of the scene (docs/model.md §3).
    history : ContactHistory, optional
        The contacts' histories at the start, under a history law (``material.tangential
        = "mindlin"`` or ``material.rolling = "sds"``); default none (fresh contacts).
        Ignored without a history law.

    Returns
    -------
    State
        ``info["particle_steps"]`` counts the moving particles only; ``history`` holds
        the histories at the end under a history law (entries between held particles
        pass through unchanged).
    """
    dim = scene.domain.dimension
    r = real_array(radii, "radii").reshape(-1)
    n = r.size
    if np.any(r <= 0.0):
        raise ParameterError("radii must be > 0 m")
    x = _as_columns(positions, n, dim, "positions")
    v = _as_columns(velocities, n, dim, "velocities")
    duration = _finite_real(duration, "duration (s)", 0.0)
    threads = _integer(threads, "threads", 1)
    dyn = scene.dynamics
    rotations = dyn.rotations
    ns = 1 if dim == 2 else 3
    w = _spin_columns(spins, n, dim) if rotations else np.zeros((ns, 0), order="F")
    hold = np.zeros(n, dtype=bool) if held is None else np.asarray(held)
    if hold.dtype != bool or hold.shape != (n,):
        raise ParameterError(f"held must be a boolean array of shape ({n},), got "
                             f"{hold.dtype} {hold.shape}")
    n_held = int(np.count_nonzero(hold))
    if dt is None:
        dt = time_step(scene)
    elif not (isinstance(dt, numbers.Real) and not isinstance(dt, bool)
              and math.isfinite(dt) and dt > 0.0):
        raise ParameterError(f"dt must be a finite number > 0 s, got {dt!r}")
    nsteps = int(round(duration / dt))
    if nsteps > INT32_MAX:
        raise ParameterError(
            f"duration = {duration:g} s at dt = {dt:.3g} s is {nsteps:.3g} steps, more than "
            f"the {INT32_MAX} steps one settling stage can count; shorten the stage")
    mat = scene.material
    keeps_history = mat.history
    if keeps_history:
        history = (ContactHistory.empty(dim) if history is None else
                   ContactHistory.checked(history.pairs, history.values, n, dim))
    if n == 0:
        empty = np.zeros((0, dim))
        return State(empty, empty.copy(), (np.zeros(0) if dim == 2 else np.zeros((0, 3)))
                     if rotations else None,
                     {"steps": 0, "wall_time_s": 0.0, "max_overlap": 0.0,
                      "kinetic_energy": np.zeros(0), "kinetic_energy_steps": np.zeros(0, int),
                      "rebuilds": 0, "particle_steps": 0, "dt": dt, "threads": threads},
                     ContactHistory.empty(dim) if keeps_history else None)
    # ke_stop is tested only once a new layer has had time to fall through its slab.
    g = scene.forces.gravity
    fall = np.sqrt(2.0 * scene.layers.thickness / g) if g > 0.0 else 0.0
    ke_stop = stage_end_energy(r[~hold], scene)
    ke_stop_from = int(np.ceil(fall / dt)) if ke_stop > 0.0 else 0
    frc = scene.forces
    nf = frc.nearfield
    box, period, cylinder_radius = container(scene)
    vfluid = np.zeros(3)
    vfluid[: len(frc.fluid_velocity)] = frc.fluid_velocity
    skin = dyn.skin * float(r.max()) if n else 1.0
    # Run in cell order, moving particles first, held ones last; return in the caller's order.
    cell = 2.0 * float(r.max())
    if n_held == 0:
        order = cell_order(x.T, cell)
    else:
        moving, fixed = np.flatnonzero(~hold), np.flatnonzero(hold)
        order = np.concatenate([moving[cell_order(x[:, moving].T, cell)],
                                fixed[cell_order(x[:, fixed].T, cell)]])
        v[:, fixed] = 0.0
        if rotations:
            w[:, fixed] = 0.0
    x, v, w, r = (np.asfortranarray(x[:, order]), np.asfortranarray(v[:, order]),
                  np.asfortranarray(w[:, order]) if rotations else w, r[order])

    rpar, ipar = parameter_arrays(
        {"box": box, "period": period, "cylinder_radius": cylinder_radius,
         "density": scene.particles.density, "young": mat.young, "poisson": mat.poisson,
         "young_wall": mat.wall_young or mat.young,
         "poisson_wall": mat.poisson if mat.wall_poisson is None else mat.wall_poisson,
         "damping": mat.damping, "friction": mat.friction,
         "wall_friction": mat.friction if mat.wall_friction is None else mat.wall_friction,
         "gravity": frc.gravity, "drag": frc.drag, "vfluid": vfluid,
         "alpha1": nf.alpha1, "beta1": nf.beta1, "alpha2": nf.alpha2, "beta2": nf.beta2,
         "cutoff": nf.cutoff, "dt": dt, "skin": skin, "max_overlap": dyn.max_overlap,
         "ke_stop": ke_stop, "tangential_damping": mat.tangential_damping,
         "rolling_stiffness": mat.rolling_stiffness, "rolling_damping": mat.rolling_damping,
         "rolling_friction": mat.rolling_friction},
        {"nsteps": nsteps, "check_every": max(1, min(nsteps, CHECK_PARTICLE_STEPS // n)),
         "nthreads": threads, "integrator": INTEGRATORS[dyn.integrator], "n_held": n_held,
         "ke_stop_from": min(ke_stop_from, INT32_MAX),
         "tangential": TANGENTIAL_LAWS[mat.tangential], "rolling": ROLLING_LAWS[mat.rolling]})
    back = np.empty_like(order)
    back[order] = np.arange(n)
    if keeps_history:
        # Entries between held particles have no row in the core: they pass around it.
        assert history is not None
        passed = _held_only(history, hold)
        core_in = history.select(~passed).renumbered(back)
        pairs_in = np.asfortranarray(core_in.pairs.T + np.array([[1], [0]]), dtype=np.intc)
        pairs_in[1] += (core_in.pairs[:, 1] >= 0)             # particles 1-based, walls -kind
        values_in = np.asfortranarray(core_in.values.T)
        capacity = history_capacity(r, dim, dyn.max_overlap, len(core_in))
    else:
        pairs_in = np.zeros((2, 0), dtype=np.intc, order="F")
        values_in = np.zeros((2 * dim, 0), order="F")
        capacity = 0
    nh = pairs_in.shape[1]
    if nh == 0:                       # f2py takes no zero-length dimension here
        pairs_in = np.zeros((2, 1), dtype=np.intc, order="F")
        values_in = np.zeros((2 * dim, 1), order="F")

    t0 = time.perf_counter()
    interrupts = _Interrupts()
    with interrupts.watching():
        (steps, rebuilds, max_overlap, ke, ke_step, pairs_out, values_out, nh_out,
         status) = _core.settle(
            x=x, v=v, w=w, r=r, rpar=rpar, ipar=ipar, progress=interrupts.progress,
            nke=KE_SAMPLES, history_pairs=pairs_in, history_in=values_in, nh=nh,
            capacity=max(1, capacity))
    wall = time.perf_counter() - t0
    if interrupts.error is not None:
        raise interrupts.error
    if interrupts.stop or status == Status.INTERRUPTED:
        raise KeyboardInterrupt(f"interrupted in the compiled core after {int(steps)} of "
                                f"{nsteps} steps of a settling stage")
    if status == Status.CAPACITY and keeps_history:
        raise PypackError(f"{int(nh_out)} contacts hold a history, more than the "
                          f"{capacity} the bound of pypack.native.settle.history_capacity "
                          "allows; please report this scene")
    raise_for_status(int(status), scene, dt, int(steps), float(max_overlap))
    keep = ke_step > 0
    history_out = None
    if keeps_history:
        m = int(nh_out)
        out_pairs = pairs_out[:, :m].T.astype(np.int64)
        out_pairs[:, 0] -= 1
        out_pairs[out_pairs[:, 1] > 0, 1] -= 1
        core_out = ContactHistory(out_pairs, np.ascontiguousarray(values_out[:, :m].T))
        history_out = ContactHistory.concatenate(
            [core_out.renumbered(order), history.select(passed)], dim)
    x, v, r = x[:, back], v[:, back], r[back]
    if rotations:
        w = w[:, back]
    spins_out = None
    if rotations:
        spins_out = w[0].copy() if dim == 2 else np.ascontiguousarray(w.T)
    info = {
        "steps": int(steps), "wall_time_s": wall, "max_overlap": float(max_overlap),
        "kinetic_energy": ke[keep].copy(), "kinetic_energy_steps": ke_step[keep].copy(),
        "rebuilds": int(rebuilds), "particle_steps": int(steps) * (n - n_held), "dt": dt,
        "threads": threads,
    }
    return State(np.ascontiguousarray(x.T), np.ascontiguousarray(v.T), spins_out, info,
                 history_out)


def _held_only(history: ContactHistory, hold: np.ndarray) -> np.ndarray:
    """Entries whose particles are all held (a wall contact: its particle)."""
    i, j = history.pairs[:, 0], history.pairs[:, 1]
    partner_held = np.where(j >= 0, hold[np.maximum(j, 0)], True)
    return hold[i] & partner_held


def history_capacity(radii: np.ndarray, dim: int, max_overlap: float, incoming: int) -> int:
    """A bound on the contacts of a bed that can hold a history: the pairs and the wall
    contacts the core may return (docs/model.md §2).

    Around a particle of radius R, partners of radius >= r_min that overlap each other and
    it by at most ``max_overlap`` r_min hold disjoint balls of radius (1 - max_overlap / 2)
    r_min within R + r_min: seen from the centre, caps of half-angle asin(s), s = that
    radius / (R + r_min). At most 2 / (1 - cos) such caps fit on a sphere, pi / asin(s)
    arcs on a circle; each pair is counted from both ends, and a quarter is added for the
    looser bound on the caps of the partners nearest the centre. A particle touches at
    most ``dim`` walls (the floor and one plane per lateral axis, or the cylinder).
    """
    if radii.size == 0:
        return max(incoming, 16)
    r_min = float(radii.min())
    s = (1.0 - 0.5 * min(max_overlap, 1.0)) * r_min / (radii + r_min)
    if dim == 3:
        per = 2.0 / (1.0 - np.sqrt(1.0 - s * s))
    else:
        per = np.pi / np.arcsin(s)
    bound = int(np.ceil(1.25 * 0.5 * float(np.sum(per)))) + dim * radii.size + 16
    return max(bound, incoming)


def stage_end_energy(moving_radii: np.ndarray, scene: Scene) -> float:
    """Kinetic energy per moving particle, J, below which a stage ends (0: never).

    The larger of ``dynamics.ke_stop`` and ``dynamics.settled_energy`` m g d, with m and d
    the mean mass and diameter of the moving particles (docs/model.md §3).
    """
    dyn = scene.dynamics
    if dyn.settled_energy <= 0.0 or moving_radii.size == 0:
        return dyn.ke_stop
    mass = float(np.mean(masses(moving_radii, scene.particles.density)))
    diameter = 2.0 * float(np.mean(moving_radii))
    return max(dyn.ke_stop, dyn.settled_energy * mass * scene.forces.gravity * diameter)
