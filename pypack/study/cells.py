"""One pack out of a study: the cell a user names (``rotations=True, box="wide"``) and
its :class:`~pypack.Pack` (:func:`cell_pack`, also ``pypack.cell_pack``)."""

from __future__ import annotations

import json
import os
from typing import Any

import numpy as np
import xarray as xr

from ..analysis.measures import PACK_SCALARS
from ..errors import ParameterError
from ..files.schema import AXES, open_pypack_dataset
from ..scene.container import Scene


def _text(value: Any) -> str:
    """A coordinate value as one writes it (``True``, ``0.1``, ``'wide'``)."""
    return repr(value.item() if isinstance(value, np.generic) else value)


def coordinates_text(ds: xr.Dataset) -> str:
    """The study's coordinates and their values, e.g. ``rotations (True, False), box
    ('narrow', 'wide'), pack (0 to 2)``."""
    dims = [d for d in ds["phi"].dims if d != "pack"]
    parts = [f"{d} ({', '.join(_text(v) for v in ds[d].values)})" for d in dims]
    packs = ds.sizes["pack"]
    parts.append(f"pack ({'0' if packs == 1 else f'0 to {packs - 1}'})")
    return ", ".join(parts)


def _same(label: Any, value: Any) -> bool:
    """Whether ``value`` names the coordinate value ``label``: equal, or a text that
    reads as it (``"true"``, ``"on"`` for True; ``"0.1"`` for 0.1; a JSON label)."""
    label = label.item() if isinstance(label, np.generic) else label
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(label, bool) or isinstance(value, bool):
        if isinstance(value, str):
            return value.strip().lower() in (("true", "on", "1") if label else
                                             ("false", "off", "0"))
        return isinstance(label, bool) and isinstance(value, bool) and label == value
    if isinstance(label, int | float) and isinstance(value, str):
        try:
            return float(value) == float(label)
        except ValueError:
            return False
    if isinstance(label, str) and not isinstance(value, str):
        return label == json.dumps(value)
    return bool(label == value)


def cell_index(ds: xr.Dataset, where: dict[str, Any]) -> dict[str, int]:
    """The index on each sweep dimension of the one cell ``where`` names (a dimension of
    a single value may be left out).

    Raises
    ------
    ParameterError
        One line naming the study's coordinates and their values: for a name that is no
        coordinate, a value that is not one of its coordinate's, or a dimension left out.
    """
    dims = [d for d in ds["phi"].dims if d != "pack"]
    known = coordinates_text(ds)
    for name in where:
        if name not in dims:
            raise ParameterError(f"the study has no coordinate {name!r}; its coordinates: "
                                 f"{known}")
    index = {}
    for d in dims:
        if d not in where:
            if ds.sizes[d] == 1:
                index[d] = 0
                continue
            raise ParameterError(f"which {d}? give {d}=VALUE; the study's coordinates: "
                                 f"{known}")
        hits = [i for i, label in enumerate(ds[d].values) if _same(label, where[d])]
        if len(hits) != 1:
            raise ParameterError(f"{d}={where[d]!r} is not a value of the study's coordinate "
                                 f"{d}; its coordinates: {known}")
        index[d] = hits[0]
    return index


def _pack_number(ds: xr.Dataset, pack: Any) -> int:
    packs = ds.sizes["pack"]
    if pack is None:
        if packs == 1:
            return 0
        raise ParameterError(f"which pack? give pack=I, an integer from 0 to {packs - 1}; "
                             f"the study's coordinates: {coordinates_text(ds)}")
    if isinstance(pack, str) and pack.strip().isdigit():
        pack = int(pack)
    k = int(pack) if isinstance(pack, int | np.integer) and not isinstance(pack, bool) else -1
    if not 0 <= k < packs:
        span = "0" if packs == 1 else f"from 0 to {packs - 1}"
        raise ParameterError(f"pack must be an integer {span} (packs of each cell), got "
                             f"{pack!r}; the study's coordinates: {coordinates_text(ds)}")
    return k


def cell_pack(study: xr.Dataset | str | os.PathLike[str], pack: int | None = None,
              **where: Any) -> Any:
    """One pack of a study, as a :class:`pypack.Pack`.

    Parameters
    ----------
    study : a study dataset (:func:`pypack.open_study`) or the path of a study file
    pack : the pack number in its cell, 0 to packs - 1 (may be left out when the study
        has one pack per cell)
    **where : the cell, one value per sweep (``rotations=True, box="wide"``); a sweep of
        a single value may be left out, and a text reads as the value it names
        (``rotations="true"``, ``friction="0.1"``), as on the command line

    Returns
    -------
    Pack
        Positions, radii, layer index, phi and the cell's scene; the final velocities
        and spins when the study kept them (``keep_velocities = true``), else zero
        velocities and no spins; ``info`` from the study's per-pack scalars (with the
        master seed and the pack's spawn key); ``layers`` from the study's per-layer
        heights and wall times (``added`` counted from the layer index, the rest NaN).

    Raises
    ------
    ParameterError
        A path that is not a study file, or a cell or pack the study does not have (one
        line naming the study's coordinates and their values).

    Examples
    --------
    >>> p = pypack.cell_pack("study.nc", pack=0, rotations=True)   # doctest: +SKIP
    """
    from ..packing.records import Pack

    ds = study if isinstance(study, xr.Dataset) else open_pypack_dataset(study, "study")
    index = cell_index(ds, where)
    k = _pack_number(ds, pack)
    sel = ds.isel(index).isel(pack=k)
    scene = Scene.from_toml_text(str(sel["scene_toml"].values))
    dim = scene.domain.dimension
    n = int(sel["n_particles"].values)

    def column(name: str) -> np.ndarray:
        return np.array(sel[name].values[:n], dtype=np.float64)

    positions = np.stack([column(AXES[a]) for a in range(dim)], axis=1)
    kept = all("v" + AXES[a] in sel for a in range(dim))
    velocities = (np.stack([column("v" + AXES[a]) for a in range(dim)], axis=1) if kept
                  else np.zeros_like(positions))
    spins = None
    if kept and scene.dynamics.rotations:
        if dim == 2 and "spin" in sel:
            spins = column("spin")
        elif dim == 3 and all("spin_" + a in sel for a in AXES):
            spins = np.stack([column("spin_" + a) for a in AXES], axis=1)
    layer = np.asarray(sel["layer_index"].values[:n], dtype=np.int64)
    info: dict[str, Any] = {key: sel[name].values.item()
                            for name, (key, _, _) in PACK_SCALARS.items()
                            if key and name in sel}
    info["seed"] = int(ds.attrs.get("master_seed", 0))
    info["spawn_key"] = [*index.values(), k]
    info["version"] = str(ds.attrs.get("pypack_version", ""))
    n_layers = int(sel["n_layers"].values)
    layers = {name: np.full(n_layers, np.nan) for name in
              ("height_max", "kinetic_energy", "steps", "tries")}
    layers["added"] = np.bincount(layer, minlength=n_layers)[:n_layers]
    layers["height"] = np.array(sel["layer_height"].values[:n_layers], dtype=np.float64)
    layers["wall_time"] = np.array(sel["layer_wall_time"].values[:n_layers], dtype=np.float64)
    return Pack(scene, positions, column("radius"), velocities, spins, layer,
                float(sel["phi"].values), info, layers)
