"""A pure LAMMPS input that runs Algorithm 1 (docs/model.md §1) for clusters without
Python on the nodes: ``mpirun -np N lmp -in in.pack``, then ``pypack import pack.dump``.

The deck holds the scene's box, law and walls (:func:`pypack.peer.law.setup_commands`,
the LAMMPS engine's), and a loop in LAMMPS variables: each layer is inserted by LAMMPS's
own RSA (``create_atoms random ... overlap 2r``) in the slab [top, top + h0] above the
bed top (top = max(z + r)), settled for ``dynamics.settle_time``, and the bed height is
measured by the scene's rule ``layers.stop`` (``surface``: the mean over columns about a
diameter wide of the highest top in each, as :func:`pypack.analysis.density.surface_height`;
``max``: max(z + r)); the loop ends when it reaches ``domain.height``. At the end it
writes the final state as a text dump, the scene beside it (``<dump>.toml``) and one
line per layer (``<dump>.layers``).
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

import numpy as np

from .._version import __version__
from ..errors import ParameterError
from ..native.rsa import layer_target
from ..packing.generate import default_max_layers
from ..packing.layers import LayerPlacer
from ..peer.law import refuse_unsupported, setup_commands
from ..scene.physics import check_run, time_step
from .common import PathLike, write_text

#: Largest seed LAMMPS's random number generators take (a positive 31-bit integer).
MAX_LAMMPS_SEED = 2**31 - 2

#: The columns of the deck's final dump (``pypack import`` reads them).
DUMP_COLUMNS = "id type radius x y z vx vy vz omegax omegay omegaz i_layer"


def layer_count(scene: Any) -> int:
    """Spheres (discs) in one layer, as pypack's RSA counts them for one radius: radii
    are drawn until their volume reaches ``layers.density`` times the slab's, the last
    one passing it (:meth:`pypack.packing.layers.LayerPlacer.draw`)."""
    target = layer_target(scene, 0.0, scene.layers.thickness)
    return int(LayerPlacer(scene, np.random.SeedSequence(0)).draw(target).size)


def _check(scene: Any) -> None:
    refuse_unsupported(scene, "a LAMMPS deck")
    if scene.particles.distribution != "congruent":
        raise ParameterError(
            f'particles.distribution = "{scene.particles.distribution}": a deck inserts '
            "layers with LAMMPS's create_atoms, which places one radius; use "
            '"congruent", or pypack pack --engine lammps (pypack\'s RSA, any size law)')
    if scene.domain.cylinder:
        raise ParameterError('domain.shape = "cylinder": create_atoms inserts into a '
                             "block, so a deck runs a box only; use pypack pack --engine "
                             "lammps for a cylinder")


def _height_commands(scene: Any) -> list[str]:
    """LAMMPS variables of the bed height by ``layers.stop`` (``v_height``) and of the
    bed top max(z + r) (``v_bedtop``, 0 for no particle)."""
    dom = scene.domain
    dim = dom.dimension
    vert = "z" if dim == 3 else "y"
    lines = [f"variable ztop atom {vert}+radius",
             "compute top all reduce max v_ztop",
             "variable bedtop equal c_top*(c_top>0)"]
    if scene.layers.stop == "max":
        return lines + ["variable height equal v_bedtop"]
    width = 2.0 * float(scene.particles.radius)
    counts = [max(1, int(round(float(e) / width))) for e in dom.lateral]
    bins = " ".join(f"{axis} 0.0 {float(e) / n!r}" for axis, e, n
                    in zip("xy", dom.lateral, counts, strict=False))
    bound = " ".join(f"bound {axis} 0.0 {float(e)!r}" for axis, e
                     in zip("xy", dom.lateral, strict=False))
    style = "bin/2d" if dim == 3 else "bin/1d"
    return lines + [
        # columns about one diameter wide; an empty column counts as 0 (docs/model.md §1)
        f"compute columns all chunk/atom {style} {bins} units box {bound} nchunk once",
        "compute column_top all reduce/chunk columns max v_ztop",
        "variable tops vector c_column_top*(c_column_top>0)",
        "variable height equal ave(v_tops)"]


def lammps_deck(scene: Any, seed: int = 0, dump: str = "pack.dump") -> str:
    """The text of the deck of ``scene``.

    Parameters
    ----------
    scene : Scene
        A box (walled or periodic), one radius, and a law LAMMPS has.
    seed : int
        The default of the deck's ``seed`` variable (``-var seed S`` overrides it);
        layer k inserts with seed + k.
    dump : str
        The default of the final dump's name (``-var dump NAME``).

    Raises
    ------
    ParameterError
        For what a deck cannot run: another size law, a cylinder, or a key LAMMPS
        lacks (:func:`pypack.peer.law.refuse_unsupported`); a load too heavy for the
        contact stiffness, or ``dynamics.settle_time`` shorter than the step
        (:func:`pypack.scene.physics.check_run`, as before a pack).
    UnstableStepError
        For a step beyond the stable one (:func:`pypack.scene.physics.check_step`).
    """
    _check(scene)
    dt = time_step(scene)
    check_run(scene, dt)           # the checks a pack run makes (docs/model.md §3, §7)
    largest = MAX_LAMMPS_SEED - default_max_layers(scene)
    if not 0 <= int(seed) <= largest:
        raise ParameterError(f"--seed = {seed}: a deck's seed must be in [0, {largest}] "
                             "(LAMMPS seeds are 31-bit; layer k inserts with seed + k)")
    if not re.fullmatch(r"[A-Za-z0-9._+/-]+", dump):
        raise ParameterError(f"--dump = {dump!r}: the dump's name must be a path of "
                             "letters, digits and . _ + - / (no spaces, quotes or $)")
    dom, lay, dyn = scene.domain, scene.layers, scene.dynamics
    dim = dom.dimension
    r = float(scene.particles.radius)
    steps = round(dyn.settle_time / dt)           # >= 1: check_run has settle_time >= dt
    extra = max(0, round((dyn.final_settle_time - dyn.settle_time) / dt))
    lateral = [float(v) for v in dom.lateral]
    lo, hi = [r] * dim, [v - r for v in lateral]
    if dom.periodic:
        lo, hi = [0.0] * (dim - 1), lateral
    if dim == 3:
        slab = (f"{lo[0]!r} {hi[0]!r} {lo[1]!r} {hi[1]!r} $(v_bedtop+{r!r}) "
                f"$(v_bedtop+{float(lay.thickness) - r!r})")
    else:
        slab = (f"{lo[0]!r} {hi[0]!r} $(v_bedtop+{r!r}) $(v_bedtop+"
                f"{float(lay.thickness) - r!r}) -0.5 0.5")
    toml = scene.to_toml()
    if '"""' in toml or "$" in toml:       # neither appears in a scene's TOML
        raise ParameterError("the scene's TOML cannot be quoted in a LAMMPS print command")
    head = [
        f"# LAMMPS deck written by pypack {__version__}: Algorithm 1 (layers by RSA, each "
        "settled by gravity; docs/model.md §1)",
        "# Run:   mpirun -np N lmp -in <this file> [-var seed S] [-var dump NAME]",
        "# Then:  pypack import NAME -o pack.nc   (reads NAME.toml and NAME.layers beside it)",
        f"# Layers: {layer_count(scene)} particles of r = {r!r} m each, by LAMMPS's RSA "
        f"(create_atoms random ... overlap, at most layers.max_tries = {lay.max_tries} "
        "tries per particle) in [top, top + h0] above the bed top, h0 = "
        f"{float(lay.thickness)!r} m;",
        f"#   settled {dyn.settle_time!r} s ({steps} steps of {dt!r} s) each, until the bed "
        f'height by layers.stop = "{lay.stop}" reaches domain.height = '
        f"{float(dom.height)!r} m.",
        "# Contact law, walls, gravity, drag and step: the scene's, as pypack pack "
        "--engine lammps runs them.",
        "",
        f"variable        seed index {int(seed)}",
        f"variable        dump index {dump}",
    ]
    body = [*setup_commands(scene),
            "fix layer all property/atom i_layer ghost no",
            *_height_commands(scene),
            "compute         spin all erotate/sphere",
            "variable        ke equal ke+c_spin      # J, translation and rotation",
            "variable        start timer",      # the run's start: elapsed times below
            "thermo_style    custom step atoms ke c_spin c_top v_height",
            "run             0 post no",
            'print           "# layer added height height_max kinetic_energy elapsed '
            'steps" file ${dump}.layers screen no',
            f"variable        k loop {default_max_layers(scene)}",
            "label           layer",
            "variable        before equal $(atoms)",
            f"region          slab block {slab} units box",
            f"create_atoms    1 random {layer_count(scene)} $(v_seed+v_k) slab overlap "
            f"{2.0 * r!r} maxtry {int(lay.max_tries)} units box",
            "region          slab delete",
            "group           new id > ${before}",
            f"set             group new diameter {2.0 * r!r}",
            f"set             group new density {float(scene.particles.density)!r}",
            "set             group new i_layer $(v_k-1)",
            "group           new delete",
            f"run             {steps} post no",
            "variable        stop timer",
            f'print           "$(v_k-1) $(atoms-v_before) $(v_height:%.17g) '
            f'$(v_bedtop:%.17g) $(v_ke:%.17g) $(v_stop-v_start:%.6g) {steps}" '
            "append ${dump}.layers screen no",
            f'if              "$(v_height) >= {float(dom.height)!r}" then "jump SELF done"',
            "next            k",
            "jump            SELF layer",
            "label           done",
            f'if              "$(v_height) < {float(dom.height)!r}" then "print \'WARNING: '
            f'the bed did not reach domain.height = {float(dom.height)!r} m in '
            f'{default_max_layers(scene)} layers\'"']
    if extra:
        body.append(f"run             {extra} post no   # dynamics.final_settle_time")
    body += [f"write_dump      all custom ${{dump}} {DUMP_COLUMNS} modify sort id "
             "format float %.17g",
             f'print           """{toml}""" file ${{dump}}.toml screen no']
    return "\n".join(head + [""] + body) + "\n"


def write_deck(scene: Any, path: PathLike, seed: int = 0, dump: str = "pack.dump") -> Path:
    """Write :func:`lammps_deck` to ``path``; returns the path."""
    return write_text(path, lammps_deck(scene, seed=seed, dump=dump))


#: Suffixes ``pypack deck -o`` takes.
DECK_SUFFIXES = (".pack", ".in", ".lmp", ".lammps")


def run_deck(args: Any, wrote: Any) -> int:
    """The ``pypack deck`` command: the deck of ``args.scene`` in ``args.output``."""
    from ..files.durable import check_output, check_suffix
    from ..scene.container import Scene

    check_suffix("pypack deck", "-o", args.output, DECK_SUFFIXES, "a LAMMPS input")
    scene = Scene.from_toml(args.scene)
    text = lammps_deck(scene, seed=args.seed, dump=args.dump)
    check_output(args.output, inputs=[args.scene])
    wrote(write_text(args.output, text), f"run: mpirun -np N lmp -in {Path(args.output).name}"
                                         f"; then: pypack import {args.dump} -o pack.nc")
    return 0
