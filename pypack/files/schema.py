"""The netCDF schema of a pack (xarray, netCDF4 engine), and reading pypack files safely.

A pack file has one dimension ``particle`` (N) and one ``layer``; CF-style ``units``
and ``long_name`` on every variable; the scene travels with the data as TOML text in
the ``scene_toml`` attribute. Variables: ``x``, ``y`` (, ``z``) positions (m),
``vx``, ``vy`` (, ``vz``) velocities (m/s), ``radius`` (m), ``layer_index``, and with
rotations ``spin`` (2D, rad/s) or ``spin_x``, ``spin_y``, ``spin_z`` (3D); per layer
``layer_added``, ``layer_height``, ``layer_height_max``, ``layer_kinetic_energy``,
``layer_wall_time``, ``layer_steps``, ``layer_tries``; scalars ``phi`` and the
``info`` entries as attributes. Global attributes describing the scene at a glance
(for ``ncdump -h``; the scene itself is read from ``scene_toml``): ``dimension``
(2 or 3), ``domain_shape`` (``"box"`` or ``"cylinder"``), ``domain_radius`` (R, m; a
cylinder only, absent for a box), ``periodic`` (1 for a periodic box, else 0; in a
periodic box the positions are wrapped into [0, L) (and [0, B))) and ``size_law``
(``particles.distribution``). Files written before these attributes existed read the
same.

:func:`open_pypack_dataset` opens a pack or study file and refuses, naming the file, one
that pypack did not write or of the other kind; :func:`verify_dataset` reads every
variable back to detect damage; :func:`pack_size_bound` bounds a pack file's size.
Writing is :mod:`pypack.files.durable`'s.
"""

from __future__ import annotations

import datetime as _dt
import json
import math
import os
from pathlib import Path
from typing import Any

import numpy as np
import xarray as xr

from .._version import __version__
from ..errors import ParameterError
from ..formats import cause, describe, head, is_netcdf
from ..scene.container import Scene
from .cf import from_cf

AXES = ("x", "y", "z")
REFERENCE = ("A. M. Campello and K. R. Cassares, Rapid generation of particle packs at "
             "high packing ratios for DEM simulations of granular compacts, Lat. Am. J. "
             "Solids Struct. 13 (2016) 23-50")

_LAYER_VARS = {
    "added": ("1", "particles added by RSA in the layer"),
    "height": ("m", "bed height after settling, by the stop rule"),
    "height_max": ("m", "max(z + r) after settling"),
    "kinetic_energy": ("J", "kinetic energy at the end of the settling stage"),
    "wall_time": ("s", "wall-clock time of the layer (RSA and settling)"),
    "steps": ("1", "time steps of the settling stage"),
    "tries": ("1", "centres drawn by RSA"),
}


def global_attributes(title: str) -> dict[str, Any]:
    """CF global attributes (title, source, history, references, Conventions)."""
    stamp = _dt.datetime.now(_dt.UTC).strftime("%Y-%m-%dT%H:%M:%SZ")
    return {"title": title, "source": f"pypack {__version__}",
            "history": f"{stamp} created by pypack {__version__}",
            "references": REFERENCE, "Conventions": "CF-1.10"}


def pack_to_dataset(pack: Any) -> xr.Dataset:
    """The pack as a Dataset with units and long names on every variable."""
    dim = pack.scene.domain.dimension
    data: dict[str, Any] = {}
    for a in range(dim):
        data[AXES[a]] = ("particle", pack.positions[:, a],
                         {"units": "m", "long_name": f"centre {AXES[a]} coordinate"})
        data["v" + AXES[a]] = ("particle", pack.velocities[:, a],
                               {"units": "m s-1", "long_name": f"velocity along {AXES[a]}"})
    data["radius"] = ("particle", pack.radii, {"units": "m", "long_name": "particle radius"})
    data["layer_index"] = ("particle", pack.layer.astype(np.int32),
                           {"units": "1", "long_name": "layer the particle was added in"})
    if pack.spins is not None:
        if dim == 2:
            data["spin"] = ("particle", pack.spins,
                            {"units": "rad s-1", "long_name": "spin normal to the plane"})
        else:
            for a in range(3):
                data["spin_" + AXES[a]] = ("particle", pack.spins[:, a],
                                           {"units": "rad s-1",
                                            "long_name": f"spin about {AXES[a]}"})
    for key, (units, long_name) in _LAYER_VARS.items():
        data["layer_" + key] = ("layer", pack.layers[key], {"units": units,
                                                           "long_name": long_name})
    data["phi"] = ((), pack.phi, {"units": "1",
                                  "long_name": "packing density below H_d (paper eq. 22)"})
    attrs = global_attributes("pypack particle pack")
    attrs["scene_toml"] = pack.scene.to_toml()
    attrs["info_json"] = json.dumps(dict(pack.info))
    attrs["dimension"] = dim
    # What settled the stages ("fortran" or "lammps"; packs older than the choice: fortran).
    attrs["engine"] = str(pack.info.get("engine") or "fortran")
    attrs.update(scene_attributes(pack.scene))
    return xr.Dataset(data, attrs=attrs)


def scene_attributes(scene: Scene) -> dict[str, Any]:
    """The scene at a glance, as global attributes of a pack file.

    Parameters
    ----------
    scene : Scene

    Returns
    -------
    dict with ``domain_shape`` (``"box"`` or ``"cylinder"``), ``domain_radius`` (R, m,
    only for a cylinder: a box has no such attribute), ``periodic`` (0 or 1) and
    ``size_law`` (``particles.distribution``).
    """
    dom = scene.domain
    attrs: dict[str, Any] = {"domain_shape": str(dom.shape)}
    if dom.cylinder:
        attrs["domain_radius"] = float(dom.radius)
    attrs["periodic"] = int(bool(dom.periodic))
    attrs["size_law"] = str(scene.particles.distribution)
    return attrs


def pack_fields(ds: xr.Dataset) -> dict[str, Any]:
    """The fields of the pack stored in ``ds``, as keyword arguments of
    :class:`pypack.Pack`."""
    scene = Scene.from_toml_text(ds.attrs["scene_toml"])
    dim = scene.domain.dimension
    positions = np.stack([ds[AXES[a]].values for a in range(dim)], axis=1)
    velocities = np.stack([ds["v" + AXES[a]].values for a in range(dim)], axis=1)
    spins = None
    if "spin" in ds:
        spins = ds["spin"].values.copy()
    elif "spin_x" in ds:
        spins = np.stack([ds["spin_" + a].values for a in AXES], axis=1)
    layers = {key: ds["layer_" + key].values.copy() for key in _LAYER_VARS}
    return {"scene": scene, "positions": positions, "radii": ds["radius"].values.copy(),
            "velocities": velocities, "spins": spins,
            "layer": ds["layer_index"].values.astype(np.int64),
            "phi": float(ds["phi"].values), "info": json.loads(ds.attrs["info_json"]),
            "layers": layers}


#: What reads each kind of pypack file (for the message on a file of the other kind).
_READERS = {"pack": "`pypack export` (or pypack.Pack.from_netcdf)",
            "study": "`pypack report` (or pypack.open_study)"}
_WRITERS = {"pack": "`pypack pack -o`", "study": "`pypack study`"}
_REQUIRED = {
    "pack": ("x", "y", "vx", "vy", "radius", "layer_index", *("layer_" + k for k in _LAYER_VARS)),
    "study": ("n_particles", "n_layers", "wall_time", "x", "y", "radius", "layer_index",
              "scene_toml", "dimension"),
}


def _kind_of(ds: xr.Dataset) -> str | None:
    """``"pack"``, ``"study"`` or None: which pypack file ``ds`` looks like."""
    if "phi" not in ds.variables:
        return None
    if "pack" in ds["phi"].dims and "scene_toml" in ds.variables:
        return "study"
    if ds["phi"].ndim == 0 and "scene_toml" in ds.attrs:
        return "pack"
    return None


def _missing(ds: xr.Dataset, kind: str) -> str | None:
    """What a dataset lacks to be a pypack file of ``kind`` (None if nothing)."""
    if "phi" not in ds.variables:
        return "no variable phi"
    if kind == "pack":
        if ds["phi"].ndim:
            return f"phi has dimensions {ds['phi'].dims}, a pack's phi is a scalar"
        for attr in ("scene_toml", "info_json"):
            if attr not in ds.attrs:
                return f"no attribute {attr}"
    elif "pack" not in ds["phi"].dims:
        return "phi has no dimension pack"
    need = list(_REQUIRED[kind])
    if kind == "pack" and str(ds.attrs.get("dimension", "")) == "3":
        need += ["z", "vz"]
    for name in need:
        if name not in ds.variables:
            return f"no variable {name}"
    return None


def _check_readable(path: Path, expected: str) -> None:
    """Raise ParameterError unless ``path`` is an existing netCDF file."""
    if not path.exists():
        raise ParameterError(f"{path}: no such file (expected {expected})")
    if path.is_dir():
        raise ParameterError(f"{path}: is a folder, expected {expected}")
    try:
        first = head(path)
    except OSError as exc:
        raise ParameterError(f"{path}: cannot read it: {cause(exc)}") from None
    if not is_netcdf(first):
        raise ParameterError(f"{path}: not a netCDF file (expected {expected}, found "
                             f"{describe(first)})")


def open_pypack_dataset(path: str | os.PathLike[str], kind: str) -> xr.Dataset:
    """Open a pack or study netCDF file written by pypack, loaded into memory.

    Parameters
    ----------
    path : the netCDF file
    kind : ``"pack"`` (written by ``pypack pack -o`` or :meth:`Pack.to_netcdf`; a study's
        part files are packs too) or ``"study"`` (written by ``pypack study``)

    Returns
    -------
    xarray.Dataset, every variable read (and its checksum verified), the file closed; a
    study in the view of :func:`pypack.files.cf.from_cf` (each sweep indexed by its
    values, booleans as bool), whether written in the CF forms or before them.

    Raises
    ------
    ParameterError
        Naming the file: missing, a folder, not a netCDF file (and the kind of file
        found), a netCDF file pypack did not write or that lacks a variable, a pypack
        file of the other kind (and the command that reads it), or damaged.
    """
    if kind not in _READERS:
        raise ParameterError(f"kind must be 'pack' or 'study', got {kind!r}")
    target = Path(path)
    expected = f"a pypack {kind} file written by {_WRITERS[kind]}"
    _check_readable(target, expected)
    try:
        ds = xr.open_dataset(target, engine="netcdf4")
    except (OSError, RuntimeError, ValueError) as exc:
        raise ParameterError(f"{target}: damaged or unreadable netCDF file ({exc})") from None
    with ds:
        found = _kind_of(ds)
        if found is not None and found != kind:
            raise ParameterError(
                f"{target}: this is a pypack {found} file, not a {kind} file; use "
                f"{_READERS[found]} for it")
        lacks = _missing(ds, kind)
        if lacks:
            ours = str(ds.attrs.get("source", "")).startswith("pypack")
            by = "" if ours else "pypack did not write it, "
            title = ds.attrs.get("title")
            titled = f"; its title: {title!r}" if title and not ours else ""
            raise ParameterError(f"{target}: not a pypack {kind} file ({by}{lacks}{titled})")
        try:
            ds = ds.load()
        except (OSError, RuntimeError, ValueError) as exc:
            raise ParameterError(
                f"{target}: damaged netCDF file: its data cannot be read ({exc}); the file "
                "was cut short or changed after it was written") from None
    return from_cf(ds) if kind == "study" else ds


def read_pack_fields(path: str | os.PathLike[str]) -> dict[str, Any]:
    """The fields of the pack in the netCDF file ``path`` (see :func:`pack_fields`);
    a ParameterError naming the file if it is not a pypack pack file."""
    ds = open_pypack_dataset(path, "pack")
    try:
        return pack_fields(ds)
    except (ParameterError, KeyError, ValueError) as exc:
        raise ParameterError(f"{path}: damaged pypack pack file: {exc}") from None


def verify_dataset(path: str | os.PathLike[str]) -> None:
    """Read every variable and attribute of a netCDF file, so that a failed Fletcher-32
    checksum (written by :func:`write_dataset`) or a damaged structure (a file cut
    short, overwritten or random bytes) is found now.

    Raises
    ------
    ParameterError
        Naming the file (and the variable) and the cause.
    """
    import netCDF4

    target = Path(path)
    _check_readable(target, "a netCDF file")
    try:
        nc = netCDF4.Dataset(target, "r")
    except (OSError, RuntimeError, ValueError) as exc:
        raise ParameterError(f"{target}: damaged netCDF file, it cannot be opened ({exc})"
                             ) from None
    try:
        name = "(attributes)"
        for attr in nc.ncattrs():
            nc.getncattr(attr)
        for var in nc.variables.values():
            name = var.name
            var.set_auto_maskandscale(False)
            var[...]
            for attr in var.ncattrs():
                var.getncattr(attr)
    except (OSError, RuntimeError, ValueError, IndexError) as exc:
        raise ParameterError(
            f"{target}: damaged netCDF file: variable {name!r} cannot be read ({exc}; a "
            "checksum or structure error: the file was cut short or changed after it "
            "was written)") from None
    finally:
        nc.close()


def pack_size_bound(scene: Scene) -> int:
    """An upper bound, in bytes, of a pack file of ``scene``: the most particles of the
    smallest radius that fit below H_d plus one layer (at the densest packing of
    discs or spheres), 8 bytes for each of their variables, and the file's overhead."""
    dom = scene.domain
    dim = dom.dimension
    r = scene.particles.r_min
    height = dom.height + scene.layers.thickness
    if dim == 2:
        count = 0.9069 * dom.floor_area * height / (math.pi * r * r)
    else:
        count = 0.7405 * dom.floor_area * height / (4.0 / 3.0 * math.pi * r**3)
    variables = 2 * dim + 2 + (1 if dim == 2 else 3)
    layers = math.ceil(height / scene.layers.thickness) + 1
    return int(8 * math.ceil(count) * variables + 8 * len(_LAYER_VARS) * layers
               + 2048 * (variables + len(_LAYER_VARS)) + 64 * 1024)
