"""Algorithm 1 in LAMMPS (GRANULAR package, the ``lammps`` Python module of the pip
wheel, one MPI rank, one thread, in this process), driven layer by layer from Python as
pypack's ``generate`` runs it: ``create_atoms ... random N seed slab overlap 2r maxtry
M`` in the slab [top, top + h0] above the bed top (top = max(z + r)), then settle_time of
settling of the whole bed, until the bed height by pypack's rule ``layers.stop``
(:func:`pypack.packing.generate.bed_height`) reaches ``domain.height``. Used by run.py.
"""

from __future__ import annotations

import ctypes
import os
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

import pypack
from pypack.analysis.density import max_height
from pypack.export.deck import layer_count as deck_layer_count
from pypack.packing.generate import bed_height, default_max_layers
from pypack.peer.law import box_top
from pypack.scene.physics import time_step


def load_lammps() -> type:
    """The ``lammps`` class of the pip wheel, ready to run on one thread.

    The wheel's ``liblammps.so`` needs ``libmpi.so.12`` of the ``mpich`` wheel, which lies
    in ``$VIRTUAL_ENV/lib``, off the loader's path: it is loaded first (RTLD_GLOBAL), so
    no LD_LIBRARY_PATH is needed (``lammps_peer.lammps_executable`` sets that for ``lmp``).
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



def layer_count(scene: pypack.Scene) -> int:
    """Spheres in one layer, as pypack's RSA counts them for one radius
    (:func:`pypack.export.deck.layer_count`)."""
    if scene.particles.distribution != "congruent":
        raise SystemExit("the LAMMPS driver places one radius only (congruent)")
    return deck_layer_count(scene)


def lammps_seed(seed: int, layer: int) -> int:
    """A positive 31-bit seed for create_atoms from the pack's seed and the layer."""
    word = np.random.SeedSequence([seed, layer]).generate_state(1, dtype=np.uint32)[0]
    return int(word) % 2_000_000_000 + 1


# ----------------------------------------------------------------------------- LAMMPS

@dataclass
class LammpsPack:
    """The final state of one LAMMPS pack and what its run logged."""

    positions: np.ndarray        #: (N, 3) m
    velocities: np.ndarray       #: (N, 3) m/s
    spins: np.ndarray            #: (N, 3) rad/s
    radii: np.ndarray            #: (N,) m
    masses: np.ndarray           #: (N,) kg, LAMMPS's rmass
    requested: list[int]         #: spheres asked of create_atoms, per layer
    inserted: list[int]          #: spheres it inserted, per layer
    heights: list[float]         #: bed height by layers.stop after each layer, m
    insert_s: float              #: wall time inside create_atoms, s
    version: int                 #: LAMMPS version (yyyymmdd)


def setup_commands(scene: pypack.Scene, law: dict[str, str]) -> list[str]:
    """Box, contact law, walls, gravity, drag and integrator of one pack."""
    d, f, dyn = scene.domain, scene.forces, scene.dynamics
    length, width = d.lateral
    r = scene.particles.radius
    integrator = "nve/sphere" if dyn.rotations else "nve"
    return [
        "units si",
        "dimension 3",
        "atom_style sphere",
        "boundary f f f",
        "comm_modify vel yes",
        f"region box block 0 {length!r} 0 {width!r} 0 {box_top(scene)!r} units box",
        "create_box 1 box",
        f"neighbor {dyn.skin * r!r} bin",
        "neigh_modify delay 0 every 1 check yes",
        "pair_style granular",
        f"pair_coeff * * {law['pair']}",
        f"fix integrate all {integrator}",
        f"fix gravity all gravity {f.gravity!r} vector 0 0 -1",
        f"fix drag all viscous {f.drag!r}",
        f"fix wallx all wall/gran granular {law['wall']} xplane 0.0 {length!r}",
        f"fix wally all wall/gran granular {law['wall']} yplane 0.0 {width!r}",
        f"fix floor all wall/gran granular {law['wall']} zplane 0.0 NULL",
        f"timestep {time_step(scene)!r}",
        "thermo_style custom step atoms ke",
        "thermo 0",
    ]


def layer_commands(scene: pypack.Scene, k: int, top: float, n: int, seed: int,
                   maxtry: int) -> list[str]:
    """Place layer k: n spheres by RSA with centres where the sphere lies wholly in the
    slab [top, top + h0] and inside the walls, as pypack's RSA."""
    r = scene.particles.radius
    length, width = scene.domain.lateral
    z_lo, z_hi = top + r, top + scene.layers.thickness - r
    return [
        f"region slab{k} block {r!r} {length - r!r} {r!r} {width - r!r} {z_lo!r} {z_hi!r} "
        "units box",
        f"create_atoms 1 random {n} {seed} slab{k} overlap {2 * r!r} maxtry {maxtry} "
        "units box",
        f"region slab{k} delete",
        # new atoms come with diameter 1 and density 1; congruent: set every atom
        f"set type 1 diameter {2 * r!r}",
        f"set type 1 density {scene.particles.density!r}",
    ]


def lammps_state(lmp: Any) -> dict[str, np.ndarray]:
    """Copies of the per-atom arrays of a one-rank LAMMPS run, ordered by atom id."""
    n = lmp.extract_global("nlocal")
    out = {name: np.array(lmp.numpy.extract_atom(name)[:n], dtype=np.float64)
           for name in ("x", "v", "omega", "radius", "rmass")}
    order = np.argsort(np.array(lmp.numpy.extract_atom("id")[:n]))
    return {k: v[order] for k, v in out.items()}


def lammps_generate(lammps_cls: type, scene: pypack.Scene, law: dict[str, str], seed: int,
                    maxtry: int, keep: Path | None = None) -> LammpsPack:
    """Algorithm 1 in LAMMPS, driven layer by layer; the stop rule is pypack's."""
    if scene.particles.distribution != "congruent":
        raise SystemExit("the LAMMPS driver places one radius only (congruent)")
    if any(v != 0.0 for v in scene.forces.fluid_velocity):
        raise SystemExit("fix viscous drags towards rest: forces.fluid_velocity must be 0")
    tag = f"{'on' if scene.dynamics.rotations else 'off'}_seed{seed}"
    log = str(keep / f"log.{tag}.lammps") if keep else "none"
    lmp = lammps_cls(cmdargs=["-log", log, "-screen", "none", "-nocite"])
    try:
        lmp.commands_list(setup_commands(scene, law))
        hd, h0 = scene.domain.height, scene.layers.thickness
        steps = round(scene.dynamics.settle_time / time_step(scene))
        n_layer = layer_count(scene)
        max_layers = default_max_layers(scene)
        requested: list[int] = []
        inserted: list[int] = []
        heights: list[float] = []
        insert_s = 0.0
        top = height = 0.0
        while height < hd:
            k = len(requested)
            if k >= max_layers or top + h0 > box_top(scene):
                raise RuntimeError(f"LAMMPS pack did not reach {hd:g} m in {k} layers "
                                   f"(bed height {height:.4g} m)")
            before = lmp.get_natoms()
            t0 = time.perf_counter()
            lmp.commands_list(layer_commands(scene, k, top, n_layer, lammps_seed(seed, k),
                                             maxtry))
            insert_s += time.perf_counter() - t0
            requested.append(n_layer)
            inserted.append(lmp.get_natoms() - before)
            lmp.command(f"run {steps}")
            state = lammps_state(lmp)
            top = max_height(state["x"], state["radius"])
            height = bed_height(state["x"], state["radius"], scene)
            heights.append(height)
        if keep:
            lmp.command(f"write_dump all custom {keep / f'final.{tag}.txt'} id x y z radius "
                        "vx vy vz omegax omegay omegaz modify sort id")
        version = lmp.version()
    finally:
        lmp.close()
    return LammpsPack(state["x"], state["v"], state["omega"], state["radius"],
                      state["rmass"], requested, inserted, heights, insert_s, version)


def kinetic_energy(pack: LammpsPack) -> float:
    """Translational plus rotational kinetic energy, J (spheres, j = 2/5 m r^2)."""
    m = pack.masses
    ke = 0.5 * np.sum(m * np.sum(pack.velocities**2, axis=1))
    ke += 0.5 * np.sum(0.4 * m * pack.radii**2 * np.sum(pack.spins**2, axis=1))
    return float(ke)
