"""Thin wrapper over the compiled core ``pypack._core``: checks, status -> exceptions."""

from __future__ import annotations

import contextlib
import enum
import numbers
import signal
import threading
import time
from collections.abc import Iterator
from typing import Any

import numpy as np

from . import _core
from .errors import ParameterError, RSASaturationError, UnstableStepError
from .packing.records import State
from .scene.container import Scene
from .scene.physics import hertz_step, masses, time_step
from .scene.sizes import law_arguments, particle_volume


class Status(enum.IntEnum):
    """Status codes of the compiled core (fortran/pypack_kinds.f90 holds the same table;
    tests/test_core_api.py checks that the two agree)."""

    OK = 0
    NONFINITE = 1          #: a position or velocity became NaN/Inf
    OVERLAP = 2            #: an overlap passed dynamics.max_overlap: the step is too large
    RSA_SATURATED = 3      #: RSA found no free place in layers.max_tries tries
    INVALID_INPUT = 4      #: sizes, radii or scalars out of range
    UNSUPPORTED = 5        #: a requested scheme is not implemented
    CAPACITY = 6           #: an output buffer is too small: grow it and call again
    INTERRUPTED = 7        #: the progress callback asked to stop (Ctrl-C)


INTEGRATORS = {"algorithm2": 0, "forward-euler": 1}

#: Kinetic-energy samples returned per settling stage.
KE_SAMPLES = 100


def real_array(a: Any, name: str) -> np.ndarray:
    """A fresh C-ordered float64 copy of ``a``; complex, non-numeric or non-finite input
    is refused with a ParameterError naming the array."""
    raw = np.asarray(a)
    if np.iscomplexobj(raw):
        raise ParameterError(f"{name} must be real numbers, got a complex array")
    if raw.dtype == object or raw.dtype.kind not in "biuf":
        raise ParameterError(f"{name} must be an array of real numbers, got dtype {raw.dtype}")
    arr = np.array(raw, dtype=np.float64, order="C", copy=True)
    if not np.all(np.isfinite(arr)):
        raise ParameterError(f"{name} must be finite")
    return arr


def _as_columns(a: Any, n: int, dim: int, name: str) -> np.ndarray:
    """A private (dim, N) Fortran-ordered float64 copy of an (N, dim) array."""
    arr = real_array(a, name)
    if arr.shape != (n, dim):
        raise ParameterError(f"{name} must have shape (N, {dim}) = ({n}, {dim}), got {arr.shape}")
    return arr.T   # (dim, N), Fortran-contiguous view of the fresh copy: f2py copies nothing


def _spin_columns(spins: Any, n: int, dim: int) -> np.ndarray:
    ns = 1 if dim == 2 else 3
    if spins is None:
        return np.zeros((ns, n), dtype=np.float64, order="F")
    arr = real_array(spins, "spins")
    want = (n,) if dim == 2 else (n, 3)
    if arr.shape != want and not (dim == 2 and arr.shape == (n, 1)):
        raise ParameterError(f"spins must have shape {want} in {dim}D (one spin per particle"
                             f"{'' if dim == 2 else ', 3 components'}), got {arr.shape}")
    return np.ascontiguousarray(arr.reshape(n, ns)).T


def _integer(value: Any, name: str, lo: int) -> int:
    """``value`` as a Python int >= lo (NumPy integers accepted, booleans refused)."""
    if isinstance(value, bool) or not isinstance(value, numbers.Integral) or value < lo:
        raise ParameterError(f"{name} must be an integer >= {lo}, got {value!r}")
    return int(value)


def _finite_real(value: Any, name: str, lo: float) -> float:
    """``value`` as a Python float >= lo (NumPy scalars accepted; bool, complex refused)."""
    if (isinstance(value, bool) or not isinstance(value, numbers.Real)
            or not np.isfinite(value) or value < lo):
        raise ParameterError(f"{name} must be a finite number >= {lo:g}, got {value!r}")
    return float(value)


#: The compiled core counts steps and particles in 32-bit integers.
INT32_MAX = 2**31 - 1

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


def cell_order(positions: np.ndarray, cell: float) -> np.ndarray:
    """A permutation that sorts particles by cell of edge ``cell`` (last axis slowest).

    The compiled core walks neighbour rows in particle order; in cell order a row's
    partners sit close in memory. Packs come out of RSA in random order within a layer,
    which costs about twice the time per step at 1e5 particles.
    """
    keys = np.floor((positions - positions.min(axis=0)) / cell).astype(np.int64)
    return np.lexsort(keys.T)      # lexsort: the last key (the vertical) is the primary


def raise_for_status(status: int, scene: Scene, dt: float, steps: int,
                     max_overlap: float) -> None:
    """Turn a core status into an exception a user understands."""
    if status == Status.OK:
        return
    if status == Status.OVERLAP and steps == 0:
        raise ParameterError(
            f"positions: the initial configuration already overlaps (a pair, or a particle "
            f"across a wall) by {max_overlap:.3g} of the smaller radius, beyond "
            f"dynamics.max_overlap = {scene.dynamics.max_overlap:g}")
    if status in (Status.NONFINITE, Status.OVERLAP):
        what = ("the state became non-finite (NaN/Inf)" if status == Status.NONFINITE else
                f"an overlap reached {max_overlap:.3g} of the smaller radius "
                f"(bound dynamics.max_overlap = {scene.dynamics.max_overlap:g})")
        try:
            step = hertz_step(scene)
        except ParameterError:
            step = None
        if step is not None and dt <= step and status == Status.OVERLAP:
            # The step already resolves a collision: the overlap comes from the impacts
            # or the load, and a smaller step would fail the same way.
            raise UnstableStepError(
                f"after {steps} steps at dt = {dt:.3e} s {what}, although dt is within the "
                f"Hertz step t_c/5 = {step:.3e} s of the paper's eq. 23: the impacts or the "
                "load press the contacts deeper than the bound; raise material.young, lower "
                "the drop (layers.thickness) or the load (forces.gravity, particles.density),"
                " or allow more overlap (dynamics.max_overlap)")
        advice = (f"the Hertz step t_c/5 of the paper's eq. 23 is {step:.3e} s" if step
                  else "the Hertz step t_c/5 of the paper's eq. 23 needs gravity and a layer")
        raise UnstableStepError(
            f"unstable time step: after {steps} steps at dt = {dt:.3e} s {what}; {advice}; "
            'use a smaller dynamics.dt or dt = "auto"')
    if status == Status.RSA_SATURATED:
        raise RSASaturationError("random sequential addition saturated")
    if status == Status.UNSUPPORTED:
        raise ParameterError(
            f"dynamics.integrator = {scene.dynamics.integrator!r} is not supported by the "
            "compiled core; use one of " + ", ".join(repr(k) for k in INTEGRATORS))
    name = Status(status).name if status in Status._value2member_map_ else str(status)
    raise ParameterError(f"the compiled core rejected its input (status {name})")


def simulate(positions: Any, velocities: Any, radii: Any, scene: Scene, duration: float,
             spins: Any = None, *, threads: int = 1, held: Any = None) -> State:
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

    Returns
    -------
    State
        ``info["particle_steps"]`` counts the moving particles only.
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
    dt = time_step(scene)
    nsteps = int(round(duration / dt))
    if nsteps > INT32_MAX:
        raise ParameterError(
            f"duration = {duration:g} s at dt = {dt:.3g} s is {nsteps:.3g} steps, more than "
            f"the {INT32_MAX} steps one settling stage can count; shorten the stage")
    if n == 0:
        empty = np.zeros((0, dim))
        return State(empty, empty.copy(), (np.zeros(0) if dim == 2 else np.zeros((0, 3)))
                     if rotations else None,
                     {"steps": 0, "wall_time_s": 0.0, "max_overlap": 0.0,
                      "kinetic_energy": np.zeros(0), "kinetic_energy_steps": np.zeros(0, int),
                      "rebuilds": 0, "particle_steps": 0, "dt": dt, "threads": threads})
    # ke_stop is tested only once a new layer has had time to fall through its slab.
    g = scene.forces.gravity
    fall = np.sqrt(2.0 * scene.layers.thickness / g) if g > 0.0 else 0.0
    ke_stop = stage_end_energy(r[~hold], scene)
    ke_stop_from = int(np.ceil(fall / dt)) if ke_stop > 0.0 else 0
    mat, frc = scene.material, scene.forces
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

    t0 = time.perf_counter()
    interrupts = _Interrupts()
    with interrupts.watching():
        steps, rebuilds, max_overlap, ke, ke_step, status = _core.settle(
            progress=interrupts.progress,
            check_every=max(1, min(nsteps, CHECK_PARTICLE_STEPS // n)),
            x=x, v=v, w=w, r=r, box=box, period=period, cylinder_radius=cylinder_radius,
            density=scene.particles.density,
            young=mat.young, poisson=mat.poisson,
            young_wall=mat.wall_young or mat.young,
            poisson_wall=mat.poisson if mat.wall_poisson is None else mat.wall_poisson,
            damping=mat.damping, friction=mat.friction,
            wall_friction=mat.friction if mat.wall_friction is None else mat.wall_friction,
            gravity=frc.gravity, drag=frc.drag, vfluid=vfluid,
            alpha1=nf.alpha1, beta1=nf.beta1, alpha2=nf.alpha2, beta2=nf.beta2, cutoff=nf.cutoff,
            dt=dt, skin=skin, max_overlap_bound=dyn.max_overlap, ke_stop=ke_stop,
            ke_stop_from=min(ke_stop_from, INT32_MAX),
            integrator=INTEGRATORS[dyn.integrator], n_held=n_held, nthreads=threads,
            nsteps=nsteps, nke=KE_SAMPLES)
    wall = time.perf_counter() - t0
    if interrupts.error is not None:
        raise interrupts.error
    if interrupts.stop or status == Status.INTERRUPTED:
        raise KeyboardInterrupt(f"interrupted in the compiled core after {int(steps)} of "
                                f"{nsteps} steps of a settling stage")
    raise_for_status(int(status), scene, dt, int(steps), float(max_overlap))
    keep = ke_step > 0
    back = np.empty_like(order)
    back[order] = np.arange(n)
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
    return State(np.ascontiguousarray(x.T), np.ascontiguousarray(v.T), spins_out, info)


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


def neighbour_pairs(positions: Any, radii: Any, cutoff: float = 0.0,
                    skin: float = 0.0, period: Any = None) -> np.ndarray:
    """Pairs (i, j), i < j, 0-based, with |x_j - x_i| < max(r_i + r_j, cutoff) + skin.

    Found on the compiled core's linked-cell grid; (M, 2) int array sorted by (i, j).
    ``period`` (one length per axis, 0 for an open axis) makes axes periodic: positions
    are taken modulo the period and distances are minimum images; a period must be at
    least twice max(2 r_max, cutoff) + skin.
    """
    r = real_array(radii, "radii").reshape(-1)
    pos = real_array(positions, "positions")
    if pos.ndim != 2 or pos.shape[1] not in (2, 3):
        raise ParameterError(f"positions must have shape (N, 2) or (N, 3), got {pos.shape}")
    dim = pos.shape[1]
    periods = np.zeros(3)
    if period is not None:
        given = real_array(period, "period").reshape(-1)
        if given.size != dim or np.any(given < 0.0):
            raise ParameterError(f"period must be {dim} lengths >= 0 m (0: open), got {given}")
        periods[:dim] = given
        pos = np.where(given > 0.0, np.mod(pos, np.where(given > 0.0, given, 1.0)), pos)
    x = _as_columns(pos, r.size, dim, "positions")
    capacity = max(16, 8 * r.size)
    eps = max(skin, 1e-300)
    while True:
        pairs, npairs, status = _core.neighbour_pairs(x=x, r=r, cutoff=cutoff, skin=eps,
                                                      period=periods, capacity=capacity)
        if status == Status.OK:
            break
        if status != Status.CAPACITY:
            raise ParameterError(
                "neighbour_pairs: radii must be > 0 m, positions 2D or 3D, and each period "
                "at least twice max(2 r_max, cutoff) + skin")
        capacity = int(npairs)
    out = pairs[:, :npairs].T.astype(np.int64) - 1
    order = np.lexsort((out[:, 1], out[:, 0]))
    return out[order]


#: MRG32k3a moduli: the six RNG state words live in [0, m1) x3 and [0, m2) x3.
_M1, _M2 = 4294967087, 4294944443


def rng_state(seed: int | np.random.SeedSequence) -> np.ndarray:
    """The core's six MRG32k3a state words from a seed or a spawned SeedSequence."""
    ss = seed if isinstance(seed, np.random.SeedSequence) else np.random.SeedSequence(seed)
    words = ss.generate_state(6, dtype=np.uint32).astype(np.int64)
    words[:3] %= _M1
    words[3:] %= _M2
    if not words[:3].any():
        words[0] = 1
    if not words[3:].any():
        words[3] = 1
    return words.astype(np.float64)


def container(scene: Scene) -> tuple[np.ndarray, np.ndarray, float]:
    """The container as the core takes it: (box (3,), period (3,), cylinder radius).

    A box gives its lateral extents, and as periods too when ``domain.periodic``; a
    cylinder gives its radius (box and periods zero).
    """
    d = scene.domain
    box, period = np.zeros(3), np.zeros(3)
    if d.cylinder:
        return box, period, float(d.radius)
    box[: d.dimension - 1] = d.lateral
    if d.periodic:
        period[: d.dimension - 1] = d.lateral
    return box, period, 0.0


def _obstacles(positions: np.ndarray, radii: np.ndarray, scene: Scene,
               z_lo: float) -> tuple[np.ndarray, np.ndarray]:
    """The particles already placed, as the core's RSA takes them: (dim, M) and (M,)."""
    dim = scene.domain.dimension
    r_old = np.ascontiguousarray(radii, dtype=np.float64).reshape(-1)
    x_old = np.asarray(positions, dtype=np.float64).reshape(-1, dim)
    if r_old.size == 0:
        # f2py rejects zero-length arrays here; one far-below particle is never an obstacle
        # (the core only considers particles reaching above z_lo).
        r_old = np.array([scene.particles.r_min])
        x_old = np.zeros((1, dim))
        if not scene.domain.cylinder:
            x_old[0, :-1] = 0.5 * scene.particles.r_min
        x_old[0, -1] = z_lo - 1.0e6
    return _as_columns(x_old, r_old.size, dim, "positions"), r_old


def layer_target(scene: Scene, z_lo: float, z_hi: float) -> float:
    """Particle volume (disc area in 2D) a layer in [z_lo, z_hi] is filled to, m^3 (m^2):
    ``layers.density`` times the slab's volume."""
    return scene.layers.density * scene.domain.floor_area * (z_hi - z_lo)


def rsa_place(positions: np.ndarray, radii: np.ndarray, scene: Scene, z_lo: float,
              z_hi: float, new_radii: np.ndarray, state: np.ndarray
              ) -> tuple[np.ndarray, np.ndarray, int]:
    """Place ``new_radii`` in their order by RSA in the slab [z_lo, z_hi] (docs/model.md §1).

    Each radius gets ``layers.max_tries`` tries; those that find no place are reported
    and not placed. ``state`` (see :func:`rng_state`) is advanced in place.

    Returns
    -------
    (positions (K, dim) of the placed ones, m; placed (M,) bool; tries)
    """
    x_old, r_old = _obstacles(positions, radii, scene, z_lo)
    box, period, cylinder_radius = container(scene)
    new = np.ascontiguousarray(new_radii, dtype=np.float64)
    x_new, placed, n_new, tries, status = _core.rsa_place(
        x_old=x_old, r_old=r_old, box=box, period=period, cylinder_radius=cylinder_radius,
        z_lo=z_lo, z_hi=z_hi, radii=new, state=state, max_tries=scene.layers.max_tries)
    raise_for_status(int(status), scene, 0.0, 0, 0.0)
    ok = placed.astype(bool)
    return np.ascontiguousarray(x_new[:, ok].T), ok, int(tries)


def saturation_message(scene: Scene, z_lo: float, z_hi: float, placed: int) -> str:
    """Why a layer could not be filled, and what to change."""
    sat = "0.547 (2D discs)" if scene.domain.dimension == 2 else "0.38 (3D spheres)"
    return (f"layers.density = {scene.layers.density:g} is not reachable by random sequential "
            f"addition: {scene.layers.max_tries} consecutive tries found no free place after "
            f"{placed} particles; RSA saturates near {sat} in bulk, lower in a slab only "
            f"{(z_hi - z_lo) / (2 * scene.particles.r_max):.1f} largest diameters thick "
            "(layers.thickness) and near walls; use a lower layers.density or a thicker layer")


def rsa_layer(positions: np.ndarray, radii: np.ndarray, scene: Scene, z_lo: float,
              z_hi: float, state: np.ndarray) -> tuple[np.ndarray, np.ndarray, int]:
    """Random sequential addition of one layer in the slab [z_lo, z_hi] (docs/model.md §1).

    Particles are added until their volume (disc area in 2D) reaches
    ``layers.density`` times the slab's; old ``positions``/``radii`` are obstacles.
    ``state`` (6 RNG words, see :func:`rng_state`) is advanced in place.

    Returns
    -------
    (positions (M, dim) m, radii (M,) m, tries)
    """
    dim = scene.domain.dimension
    x_old, r_old = _obstacles(positions, radii, scene, z_lo)
    target = layer_target(scene, z_lo, z_hi)
    p = scene.particles
    capacity = int(target / float(particle_volume(p.r_min, dim))) + 16
    box, period, cylinder_radius = container(scene)
    law, radius, mean, std, lo, hi = law_arguments(p)
    start = state.copy()
    while True:
        x_new, r_new, n_new, tries, status = _core.rsa_layer(
            x_old=x_old, r_old=r_old, box=box, period=period, cylinder_radius=cylinder_radius,
            z_lo=z_lo, z_hi=z_hi, target=target, law=law,
            radius=radius, mean=mean, std=std, r_lo=lo, r_hi=hi,
            keep_radius=int(scene.layers.keep_radius), state=state,
            max_tries=scene.layers.max_tries, capacity=capacity)
        if status != Status.CAPACITY:
            break
        state[:] = start                 # the same draws again, with room for them all
        capacity *= 2
    if status == Status.RSA_SATURATED:
        raise RSASaturationError(saturation_message(scene, z_lo, z_hi, int(n_new)))
    raise_for_status(int(status), scene, 0.0, 0, 0.0)
    return np.ascontiguousarray(x_new[:, :n_new].T), r_new[:n_new].copy(), int(tries)
