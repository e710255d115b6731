"""netCDF schema of a pack (xarray, netCDF4 engine) and durable writes.

A pack file has one dimension ``particle`` (N) and one ``layer``; CF-style ``units``
and ``long_name`` on every variable; the scene travels with the data as TOML text in
the ``scene_toml`` attribute. Variables: ``x``, ``y`` (, ``z``) positions (m),
``vx``, ``vy`` (, ``vz``) velocities (m/s), ``radius`` (m), ``layer_index``, and with
rotations ``spin`` (2D, rad/s) or ``spin_x``, ``spin_y``, ``spin_z`` (3D); per layer
``layer_added``, ``layer_height``, ``layer_height_max``, ``layer_kinetic_energy``,
``layer_wall_time``, ``layer_steps``, ``layer_tries``; scalars ``phi`` and the
``info`` entries as attributes.
"""

from __future__ import annotations

import datetime as _dt
import json
import os
from pathlib import Path
from typing import Any

import numpy as np
import xarray as xr

from ._version import __version__
from .scene import Scene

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
    attrs["info_json"] = json.dumps(pack.info)
    attrs["dimension"] = dim
    return xr.Dataset(data, attrs=attrs)


def pack_fields(ds: xr.Dataset) -> dict[str, Any]:
    """The fields of the pack stored in ``ds``, as keyword arguments of
    :class:`pypack.results.Pack`."""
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


def read_pack_fields(path: str | os.PathLike[str]) -> dict[str, Any]:
    """The fields of the pack in the netCDF file ``path`` (see :func:`pack_fields`)."""
    with xr.open_dataset(path, engine="netcdf4") as ds:
        return pack_fields(ds.load())


def write_dataset(ds: xr.Dataset, path: str | os.PathLike[str]) -> None:
    """Write ``ds`` durably: to ``path.part``, fsync, then rename into place, so a
    reader never sees a half-written file and an interrupted write loses nothing old."""
    target = Path(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    part = target.with_name(target.name + ".part")
    ds.to_netcdf(part, engine="netcdf4")
    with open(part, "rb") as fh:
        os.fsync(fh.fileno())
    os.replace(part, target)
