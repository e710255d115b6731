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
from ..scene.container import Scene
from ..scene.physics import masses
from .common import PathLike


def read_dump_frame(path: PathLike) -> tuple[int, dict[str, np.ndarray]]:
    """The last frame of a LAMMPS text dump: its timestep and its atom columns by name,
    rows sorted by ``id`` where there is one.

    Raises
    ------
    ParameterError
        If the file is not a text dump or a frame is cut short; the message names the
        file and the line.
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
    try:
        step = int(lines[i + 1].split()[0])
        if not lines[i + 2].startswith("ITEM: NUMBER OF ATOMS"):
            raise ValueError("ITEM: NUMBER OF ATOMS")
        n = int(lines[i + 3].split()[0])
        j = next(k for k in range(i + 4, len(lines)) if lines[k].startswith("ITEM: ATOMS"))
        names = lines[j].split()[2:]
        rows = lines[j + 1:j + 1 + n]
        if len(rows) < n:
            raise ValueError(f"{n} atom lines")
        table = np.loadtxt(rows, ndmin=2) if n else np.zeros((0, len(names)))
        if table.shape[1] != len(names):
            raise ValueError(f"{len(names)} columns")
    except (IndexError, ValueError, StopIteration) as exc:
        raise ParameterError(f"{path}: the frame at line {i + 1} is cut short or malformed "
                             f"({exc})") from exc
    columns = {name: table[:, k] for k, name in enumerate(names)}
    if "id" in columns:
        order = np.argsort(columns["id"], kind="stable")
        columns = {name: values[order] for name, values in columns.items()}
    return step, columns


def _read_layers(path: Path, layer: np.ndarray) -> dict[str, np.ndarray]:
    """The per-layer log: the deck's ``<dump>.layers`` where it exists, else the layer
    sizes from the particles' layer column and NaN (-1 for counts) for the rest."""
    if path.is_file():
        log = np.loadtxt(path, comments="#", ndmin=2)
        elapsed = log[:, 5]
        return {"added": log[:, 1].astype(np.int64), "height": log[:, 2],
                "height_max": log[:, 3], "kinetic_energy": log[:, 4],
                "wall_time": np.diff(np.concatenate([[0.0], elapsed])),
                "steps": log[:, 6].astype(np.int64),
                "tries": np.full(log.shape[0], -1, dtype=np.int64)}
    k = int(layer.max()) + 1 if layer.size else 0
    nan = np.full(k, np.nan)
    return {"added": np.bincount(layer, minlength=k).astype(np.int64), "height": nan,
            "height_max": nan.copy(), "kinetic_energy": nan.copy(),
            "wall_time": nan.copy(), "steps": np.full(k, -1, dtype=np.int64),
            "tries": np.full(k, -1, dtype=np.int64)}


def pack_from_dump(path: PathLike, scene: Scene | PathLike | None = None) -> Pack:
    """The pack in a LAMMPS text dump.

    Parameters
    ----------
    path : the dump; its last frame is read (columns ``id``, ``x y [z]``, ``radius`` or
        ``diameter``; optional ``vx vy vz``, ``omegax omegay omegaz``, ``i_layer`` or
        ``layer``)
    scene : Scene, or a scene TOML file; default ``<dump>.toml`` beside the dump

    Returns
    -------
    Pack
        With phi and the bed height by pypack's rules, ``info.engine = "lammps"`` and
        the dump's timestep in ``info["dump_timestep"]``.

    Raises
    ------
    ParameterError
        If there is no scene, the dump lacks a column, or its particles do not fit the
        scene's dimension.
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
    step, cols = read_dump_frame(path)
    dim = scene.domain.dimension
    axes = "xyz"[:dim]
    missing = [a for a in axes if a not in cols]
    if "radius" not in cols and "diameter" not in cols:
        missing.append("radius")
    if missing:
        raise ParameterError(f"{path} has no column {', '.join(missing)} (columns: "
                             f"{', '.join(cols)})")
    positions = np.column_stack([cols[a] for a in axes])
    radii = cols["radius"] if "radius" in cols else 0.5 * cols["diameter"]
    if dim == 2 and "z" in cols and np.any(np.abs(cols["z"]) > 1e-9 * np.max(radii, initial=1)):
        raise ParameterError(f"{path}: z is not 0, but the scene is 2D (domain.dimension)")
    velocities = np.column_stack([cols.get("v" + a, np.zeros(radii.size)) for a in axes])
    spins = None
    if scene.dynamics.rotations and "omegaz" in cols:
        spins = cols["omegaz"].copy() if dim == 2 else np.column_stack(
            [cols["omega" + a] for a in "xyz"])
    source = cols.get("i_layer", cols.get("layer"))
    layer = (np.zeros(radii.size) if source is None else source).astype(np.int64)
    layers = _read_layers(path.with_name(path.name + ".layers"), layer)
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
