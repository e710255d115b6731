"""A LAMMPS text dump read back into a pack (``pypack import``): the final state of a
deck's run (:mod:`pypack.export.deck`), or any custom dump with ids, positions and
radii, with phi and the bed height by pypack's rules (docs/model.md §1, §4).

The scene comes from ``--scene`` or from ``<dump>.toml`` beside the dump (the deck
writes it); the layer log from ``<dump>.layers`` where the deck wrote one.
"""

from __future__ import annotations

import warnings
from pathlib import Path
from typing import Any

import numpy as np

from .._version import __version__
from ..errors import ParameterError, UnsettledPackWarning
from ..formats import cause
from ..packing.generate import SETTLED_CONTACTS, SETTLED_ENERGY, bed_height, settling_state
from ..packing.records import Pack, PackInfo
from ..peer.law import box_bounds
from ..scene.container import Scene
from ..scene.physics import masses
from .common import PathLike, wrap
from .deck import layer_count

#: The columns of a deck's ``<dump>.layers`` (:func:`pypack.export.deck.lammps_deck`).
LAYER_COLUMNS = ("layer", "added", "height", "height_max", "kinetic_energy", "elapsed",
                 "steps")

#: A dump's box matches the scene's when its lateral bounds are the scene's within this
#: fraction of the container's size: LAMMPS prints them with 17 significant digits
#: (``%-1.16e``), pypack's export with Python's repr, so the same box reads back within
#: a few 1e-16 of its size; a box of another scene differs by far more.
BOX_ROUNDOFF = 1e-9

#: Under-filled layers named in full in the import's warning; more are counted.
NAMED_LAYERS = 8


def read_dump_frame(path: PathLike) -> tuple[int, dict[str, np.ndarray], np.ndarray]:
    """The last frame of a LAMMPS text dump: its timestep, its atom columns by name
    (rows sorted by ``id`` where there is one) and its box.

    Returns
    -------
    step : int
    columns : dict of (N,) float64 arrays
    box : (3, 2) float64 array, m
        ``ITEM: BOX BOUNDS``: lo and hi of x, y and z.

    Raises
    ------
    ParameterError
        If the file is not a text dump, a frame is cut short, lacks its box or its atoms,
        has a triclinic box, or repeats an id; the message names the file and the line.
    """
    try:
        text = Path(path).read_text(encoding="utf-8")
    except OSError as exc:
        raise ParameterError(f"cannot read the dump {path}: {cause(exc)}") from exc
    except UnicodeDecodeError as exc:
        raise ParameterError(f"{path} is not a LAMMPS text dump: not a text file") from exc
    lines = text.splitlines()
    starts = [i for i, line in enumerate(lines) if line.startswith("ITEM: TIMESTEP")]
    if not starts:
        raise ParameterError(f"{path} is not a LAMMPS text dump: no 'ITEM: TIMESTEP' line")
    i = starts[-1]
    where = f"{path}: the frame at line {i + 1}"
    j = next((k for k in range(i + 1, len(lines)) if lines[k].startswith("ITEM: ATOMS")),
             None)
    if j is None:
        raise ParameterError(f"{where} has no 'ITEM: ATOMS' line (the atoms' columns and "
                             "rows)")
    b = next((k for k in range(i + 1, j) if lines[k].startswith("ITEM: BOX BOUNDS")), None)
    if b is None:
        raise ParameterError(f"{where} has no 'ITEM: BOX BOUNDS' line (the box)")
    if {"xy", "abc"} & set(lines[b].split()):
        raise ParameterError(f"{where} has a triclinic box ({lines[b].strip()}); a pack's "
                             "container is an orthogonal box")
    names = lines[j].split()[2:]
    if not names:
        raise ParameterError(f"{where}: its 'ITEM: ATOMS' line (line {j + 1}) names no "
                             "column")
    try:
        step = int(lines[i + 1].split()[0])
        if not lines[i + 2].startswith("ITEM: NUMBER OF ATOMS"):
            raise ValueError("ITEM: NUMBER OF ATOMS")
        n = int(lines[i + 3].split()[0])
        if b + 3 >= j:
            raise ValueError("3 lines of box bounds lo hi")
        box = np.array([[float(v) for v in lines[b + 1 + a].split()[:2]] for a in range(3)])
        if box.shape != (3, 2):
            raise ValueError("3 lines of box bounds lo hi")
        rows = lines[j + 1:j + 1 + n]
        if len(rows) < n:
            raise ValueError(f"{n} atom lines")
        table = np.loadtxt(rows, ndmin=2) if n else np.zeros((0, len(names)))
        if table.shape[1] != len(names):
            raise ValueError(f"{len(names)} columns")
    except (IndexError, ValueError) as exc:
        raise ParameterError(f"{where} is cut short or malformed ({exc})") from exc
    columns = {name: table[:, k] for k, name in enumerate(names)}
    if "id" in columns:
        order = np.argsort(columns["id"], kind="stable")
        columns = {name: values[order] for name, values in columns.items()}
        twice = columns["id"][1:][np.diff(columns["id"]) == 0]
        if twice.size:
            raise ParameterError(f"{where} repeats atom ids (id {twice[0]:.0f} twice): "
                                 "it is not one frame of one run")
    return step, columns, box


def _check_box(path: Path, box: np.ndarray, scene: Scene) -> None:
    """Refuse a dump whose box is not the scene's across the floor: [0, L] x [0, B] of
    a box ([0, L] in 2D), [-R, R]^2 of a cylinder, as a deck and pypack's LAMMPS engine
    set it (:func:`pypack.peer.law.box_bounds`) and pypack's dump export writes it."""
    dom = scene.domain
    lat = dom.dimension - 1                 # x (, y): the floor's axes
    want = np.reshape(box_bounds(scene), (3, 2))[:lat]
    scale = float(np.max(np.abs(want)))
    if np.all(np.abs(box[:lat] - want) <= BOX_ROUNDOFF * scale):
        return

    def words(bounds: np.ndarray) -> str:
        return " x ".join(f"{axis} in [{lo:.12g}, {hi:.12g}]" for axis, (lo, hi)
                          in zip("xy", bounds, strict=False)) + " m"

    if dom.cylinder:
        keys = f"domain.radius = {float(dom.radius):g} m"
    else:
        keys = ", ".join(f"domain.{key} = {float(v):g} m" for key, v
                         in zip(("length", "width"), dom.lateral, strict=False))
    raise ParameterError(f"{path}: its box (ITEM: BOX BOUNDS) is {words(box[:lat])}, not "
                         f"the scene's {words(want)} ({keys}): the dump is of another "
                         "scene; give its scene with --scene")


def _read_layer_log(path: Path) -> np.ndarray:
    """The rows of a deck's ``<dump>.layers`` (:data:`LAYER_COLUMNS`), (k, 7)."""
    try:
        lines = path.read_text(encoding="utf-8").splitlines()
    except OSError as exc:
        raise ParameterError(f"cannot read the layer log {path}: {cause(exc)}") from exc
    except UnicodeDecodeError as exc:
        raise ParameterError(f"{path} is not a deck's layer log: not a text file") from exc
    rows = []
    for number, line in enumerate(lines, start=1):
        text = line.strip()
        if not text:
            continue
        if text.startswith("#"):
            names = tuple(text.lstrip("#").split())
            if number == 1 and names != LAYER_COLUMNS:
                raise ParameterError(
                    f"{path}, line 1: the columns {' '.join(names) or '(none)'}, not a "
                    f"deck's layer log ({' '.join(LAYER_COLUMNS)})")
            continue
        fields = text.split("#", 1)[0].split()       # a comment may end a line
        try:
            if len(fields) != len(LAYER_COLUMNS):
                raise ValueError(f"{len(fields)} columns, not the {len(LAYER_COLUMNS)} "
                                 f"of a deck ({' '.join(LAYER_COLUMNS)})")
            row = [float(v) for v in fields]
            counts = [row[0], row[1], row[6]]          # layer, added, steps
            if not all(c >= 0 and float(c).is_integer() for c in counts):
                raise ValueError("layer, added and steps must be whole numbers >= 0")
            if row[0] != len(rows):
                raise ValueError(f"layer {row[0]:g} where layer {len(rows)} comes next")
        except ValueError as exc:
            raise ParameterError(f"{path}, line {number} is malformed: {exc}") from exc
        rows.append(row)
    if not rows:
        raise ParameterError(f"{path} has no layer line (only its header): the run that "
                             "wrote it ended before its first layer settled, or it is "
                             "from another run; remove it to import the dump")
    return np.array(rows)


def _shortfall(name: str, added: np.ndarray, scene: Scene) -> None:
    """Warn of layers a deck's LAMMPS under-filled (``added``: their counts, from its
    layer log ``name``): ``create_atoms ... maxtry`` only warns when it runs out of tries
    (pypack's own RSA raises RSASaturationError)."""
    if scene.particles.distribution != "congruent" or scene.domain.cylinder:
        return                             # not a deck's scene: no count to hold it to
    full = layer_count(scene)
    short = np.flatnonzero(added < full)
    if not short.size:
        return
    named = ", ".join(f"{k} (+{added[k]})" for k in short[:NAMED_LAYERS])
    if short.size > NAMED_LAYERS:
        named += f" and {short.size - NAMED_LAYERS} more"
    warnings.warn(
        f"{name}: {short.size} of {added.size} layers are under-filled, layer "
        f"{named} of the {full} particles a layer holds at layers.density = "
        f"{scene.layers.density:g}: LAMMPS's create_atoms ran out of layers.max_tries = "
        f"{scene.layers.max_tries} tries per particle; raise layers.max_tries or lower "
        "layers.density", UserWarning, stacklevel=4)


def _read_layers(path: Path, layer: np.ndarray, column: str | None, ids: np.ndarray,
                 scene: Scene) -> tuple[dict[str, np.ndarray], np.ndarray]:
    """The per-layer log and each particle's layer. The log is the deck's
    ``<dump>.layers`` where it exists and holds the dump's particles (layer by layer
    where the dump has a layer column, named ``column``; else in the order of their ids
    1..N, the order a deck adds them, which then gives each particle's layer), else the
    layer sizes from ``layer`` and NaN (-1 for counts) for the rest. Warns of
    under-filled layers, and of a log whose layers do not hold the dump's particles."""
    if path.is_file():
        log = _read_layer_log(path)
        added = log[:, 1].astype(np.int64)
        total = int(added.sum())
        why = f"its {added.size} layers add {total}, the dump has {layer.size}"
        if total == layer.size and column is not None:
            holds = np.array_equal(np.bincount(layer, minlength=added.size), added)
            why += f" but not layer by layer (its {column} column)"
        elif total == layer.size:
            holds = np.array_equal(ids, np.arange(1, layer.size + 1))
            why += (" but no layer column, and its ids are not 1..N (the order a deck "
                    "adds the particles in)")
        else:
            holds = False
        if holds:
            if column is None:
                layer = np.repeat(np.arange(added.size), added)
            _shortfall(path.name, added, scene)
            elapsed = log[:, 5]
            return {"added": added, "height": log[:, 2], "height_max": log[:, 3],
                    "kinetic_energy": log[:, 4],
                    "wall_time": np.diff(np.concatenate([[0.0], elapsed])),
                    "steps": log[:, 6].astype(np.int64),
                    "tries": np.full(added.size, -1, dtype=np.int64)}, layer
        warnings.warn(f"{path.name} does not hold the dump's particles: {why}; it is from "
                      "another run and is left out (the layers are counted from the dump)",
                      UserWarning, stacklevel=3)
    k = int(layer.max()) + 1 if layer.size else 0
    counts = np.bincount(layer, minlength=k).astype(np.int64)
    # no shortfall test here: pypack's own RSA carries a radius it could not place to
    # the next layer, so its packs' layers need not hold one count each
    nan = np.full(k, np.nan)
    return {"added": counts, "height": nan, "height_max": nan.copy(),
            "kinetic_energy": nan.copy(), "wall_time": nan.copy(),
            "steps": np.full(k, -1, dtype=np.int64),
            "tries": np.full(k, -1, dtype=np.int64)}, layer


def pack_from_dump(path: PathLike, scene: Scene | PathLike | None = None) -> Pack:
    """The pack in a LAMMPS text dump.

    Parameters
    ----------
    path : the dump; its last frame is read (columns ``id``, ``x y [z]``, ``radius`` or
        ``diameter``; optional ``vx vy vz``, ``omegax omegay omegaz`` (all three in 3D),
        ``i_layer`` or ``layer``); its box must be the scene's across the floor. On the
        periodic axes of a periodic box the positions are wrapped into [0, L) (LAMMPS
        wraps them only when it rebuilds its neighbour lists).
    scene : Scene, or a scene TOML file; default ``<dump>.toml`` beside the dump

    Returns
    -------
    Pack
        With phi and the bed height by pypack's rules, ``info.engine = "lammps"`` and
        the dump's timestep in ``info["dump_timestep"]``.

    Raises
    ------
    ParameterError
        If there is no scene, the dump lacks a column or has another box, its particles
        do not fit the scene's dimension, or ``<dump>.layers`` is malformed.

    Warns
    -----
    UnsettledPackWarning
        If the bed is below ``domain.height`` (the run stopped before it was finished).
    UserWarning
        If layers of ``<dump>.layers`` hold fewer particles than pypack's RSA counts
        for one (``create_atoms`` ran out of ``layers.max_tries``), or ``<dump>.layers``
        does not hold the dump's particles (it is then left out). Without a layer
        column, a log that holds them gives each particle its layer in id order.
    """
    path = Path(path)
    if scene is None:
        beside = path.with_name(path.name + ".toml")
        if not beside.is_file():
            raise ParameterError(f"no scene for {path}: give --scene SCENE.toml (a deck's "
                                 f"run writes it beside the dump as {beside.name})")
        scene = beside
    if not isinstance(scene, Scene):
        scene = Scene.from_toml(scene)
    step, cols, box = read_dump_frame(path)
    dim = scene.domain.dimension
    axes = "xyz"[:dim]
    missing = [a for a in ("id", *axes) if a not in cols]
    if "radius" not in cols and "diameter" not in cols:
        missing.append("radius")
    if missing:
        raise ParameterError(f"{path} has no column {', '.join(missing)} (columns: "
                             f"{', '.join(cols)})")
    spin_names = [f"omega{a}" for a in "xyz"]
    present = [name for name in spin_names if name in cols]
    if dim == 3 and 0 < len(present) < 3:
        raise ParameterError(f"{path} has {', '.join(present)} but no "
                             f"{', '.join(sorted(set(spin_names) - set(present)))}: a 3D "
                             "dump's spins are omegax, omegay and omegaz")
    _check_box(path, box, scene)
    positions = np.column_stack([cols[a] for a in axes])
    if scene.domain.periodic:           # into [0, L), the pack file's (docs/model.md §1)
        for a, length in enumerate(scene.domain.lateral):
            positions[:, a] = wrap(positions[:, a], float(length))[0]
    radii = cols["radius"] if "radius" in cols else 0.5 * cols["diameter"]
    if dim == 2 and "z" in cols and np.any(np.abs(cols["z"]) > 1e-9 * np.max(radii, initial=1)):
        raise ParameterError(f"{path}: z is not 0, but the scene is 2D (domain.dimension)")
    velocities = np.column_stack([cols.get("v" + a, np.zeros(radii.size)) for a in axes])
    spins = None
    if scene.dynamics.rotations and "omegaz" in cols:
        spins = cols["omegaz"].copy() if dim == 2 else np.column_stack(
            [cols["omega" + a] for a in "xyz"])
    column = next((name for name in ("i_layer", "layer") if name in cols), None)
    source = None if column is None else cols[column]
    if source is not None and not np.all((source >= 0) & (source == np.round(source))):
        raise ParameterError(f"{path}: its column {column} must hold whole numbers >= 0 "
                             "(the 0-based layer of each particle)")
    layer = (np.zeros(radii.size) if source is None else source).astype(np.int64)
    layers, layer = _read_layers(path.with_name(path.name + ".layers"), layer, column,
                                 cols["id"], scene)
    from ..analysis.density import max_height, packing_density

    m = masses(radii, scene.particles.density)
    energy = 0.5 * float(np.sum(m * np.sum(velocities**2, axis=1)))
    if spins is not None:        # j = (2/5) m r^2 (docs/model.md §2)
        omega2 = np.sum(np.reshape(spins, (radii.size, -1)) ** 2, axis=1)
        energy += 0.5 * float(np.sum(0.4 * m * radii**2 * omega2))
    ke_ratio, contacts = settling_state(positions, radii, energy, scene)
    height = bed_height(positions, radii, scene)
    if height < scene.domain.height:
        warnings.warn(f"{path.name}: the bed height {height:.4g} m is below domain.height = "
                      f"{scene.domain.height:g} m: the run stopped before the pack was "
                      "finished", UnsettledPackWarning, stacklevel=2)
    info = PackInfo(
        n_particles=int(radii.size), n_layers=int(layers["added"].size),
        height=height, height_max=max_height(positions, radii),
        kinetic_energy=energy, version=__version__, stop=scene.layers.stop,
        settled=bool(ke_ratio < SETTLED_ENERGY and contacts >= SETTLED_CONTACTS),
        ke_ratio=ke_ratio, contacts_per_particle=contacts, engine="lammps",
        extra={"dump_timestep": step, "imported_from": path.name})
    return Pack(scene, positions, radii, velocities, spins, layer,
                packing_density(positions, radii, scene), info, layers)


def run_import(args: Any, wrote: Any, say: Any) -> int:
    """The ``pypack import`` command: ``args.dump`` into the pack file ``args.output``."""
    from ..files.durable import NETCDF_SUFFIXES, check_output, check_suffix

    check_suffix("pypack import", "-o", args.output, NETCDF_SUFFIXES, "a netCDF pack file")
    inputs = [args.dump] + ([args.scene] if args.scene else [])
    check_output(args.output, inputs=inputs)
    pack = pack_from_dump(args.dump, args.scene)
    say(args, f"phi = {pack.phi:.4f}   (packing density below H_d = "
              f"{pack.scene.domain.height:g} m), N = {pack.info['n_particles']}, "
              f"{pack.info['n_layers']} layers, bed height {pack.info['height']:.4f} m "
              f"({pack.scene.layers.stop} rule)")
    pack.to_netcdf(args.output)
    wrote(args.output, "")
    return 0
