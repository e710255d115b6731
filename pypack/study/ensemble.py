"""The ensemble of a study: the combination of the part files into one dataset (its
schema is in docs/files.md), and readers of that dataset."""

from __future__ import annotations

import json
import math
import subprocess
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import xarray as xr

from .._version import __version__
from ..analysis.measures import PACK_SCALARS
from ..errors import PypackError, RunInterrupted
from ..files.schema import AXES, global_attributes
from .coordinates import coordinates
from .parts import fingerprint, read_part

if TYPE_CHECKING:
    from .executors import Task
    from .plan import Study

def _pad(values: Iterable[np.ndarray], length: int, fill: float) -> np.ndarray:
    rows = list(values)
    out = np.full((len(rows), length), fill, dtype=np.float64)
    for i, row in enumerate(rows):
        out[i, : row.size] = row
    return out


def combine(study: Study, tasks: list[Task], *,
            should_stop: Callable[[], bool] | None = None) -> xr.Dataset:
    """Combine the part files of every task into the ensemble Dataset.

    Every part is verified first (:func:`pypack.study.parts.read_part`), so a damaged one is
    never used, and the scene it records must be its cell's scene. ``should_stop`` is
    asked between two parts; when it returns True the combine ends with
    :class:`~pypack.errors.RunInterrupted` (no netCDF call is ever interrupted)."""
    by_index = {c.index: c for c in study.cells()}
    parts = []
    for t in tasks:
        if should_stop is not None and should_stop():
            raise RunInterrupted("the combine was stopped on request")
        part = read_part(t.part, fingerprint(t.scene_toml, t.seed, t.spawn_key))
        cell = by_index.get(tuple(t.cell_index))
        expected = None if cell is None else cell.scene.to_toml()
        if expected is None:
            raise PypackError(f"part {t.part}: its task names the cell index "
                              f"{list(t.cell_index)}, which the study does not have")
        if t.scene_toml != expected:
            raise PypackError(f"the task of part {t.part} is not of the scene of its cell "
                              f"({study.where(cell.labels)}) as the study now builds it; "
                              "plan the tasks again from the study (pypack.study.plan.plan)")
        if part.attrs.get("scene_toml") != expected:
            raise PypackError(f"part {t.part} does not hold a pack of the scene of its cell "
                              f"({study.where(cell.labels)}); it cannot be combined: "
                              "remove it and rerun with --resume")
        parts.append(part)
    shape = (*study.shape, study.packs)
    dims = [s.name for s in study.sweeps] + ["pack"]
    n_max = max(p.sizes["particle"] for p in parts)
    l_max = max(p.sizes["layer"] for p in parts)
    data: dict[str, Any] = {}
    infos = [json.loads(p.attrs["info_json"]) for p in parts]
    for name, (key, units, long_name) in PACK_SCALARS.items():
        values = [float(p["phi"].values) if key is None else info[key]
                  for p, info in zip(parts, infos, strict=True)]
        arr = np.asarray(values)
        if name in ("n_particles", "n_layers", "steps", "particle_steps"):
            arr = arr.astype(np.int64)
        data[name] = (dims, arr.reshape(shape), {"units": units, "long_name": long_name})
    # Structure measures (pack_measures); keys differ between 2D and 3D,
    # so a cell without one gets NaN.
    measures = [json.loads(p.attrs.get("measures_json", "{}")) for p in parts]
    names = list(dict.fromkeys(k for m in measures for k in m))
    for name in names:
        _, units, long_name = next(m[name] for m in measures if name in m)
        values = np.array([m[name][0] if name in m else np.nan for m in measures], dtype=float)
        data[name] = (dims, values.reshape(shape), {"units": units, "long_name": long_name})
    per_particle = dims + ["particle"]
    for name, (units, long_name) in _particle_variables(parts, study.keep_velocities).items():
        cols = [p[name].values if name in p else np.full(p.sizes["particle"], np.nan)
                for p in parts]
        data[name] = (per_particle, _pad(cols, n_max, np.nan).reshape(*shape, n_max),
                      {"units": units, "long_name": long_name})
    data["layer_index"] = (dims + ["particle"],
                           _pad((p["layer_index"].values.astype(float) for p in parts), n_max,
                                -1).astype(np.int32).reshape(*shape, n_max),
                           {"units": "1", "long_name": "layer the particle was added in "
                                                       "(-1: padding)"})
    data["layer_height"] = (dims + ["layer"],
                            _pad((p["layer_height"].values for p in parts), l_max, np.nan)
                            .reshape(*shape, l_max),
                            {"units": "m", "long_name": "bed height after each layer"})
    data["layer_wall_time"] = (dims + ["layer"],
                               _pad((p["layer_wall_time"].values for p in parts), l_max,
                                    np.nan).reshape(*shape, l_max),
                               {"units": "s", "long_name": "wall-clock time of each layer"})
    cells = list(by_index.values())
    scene_text = np.array([c.scene.to_toml() for c in cells], dtype=object)
    sweep_dims = [s.name for s in study.sweeps]
    data["scene_toml"] = (sweep_dims, scene_text.reshape(study.shape),
                          {"long_name": "full scene TOML of the cell", "units": "1"})
    data["dimension"] = (sweep_dims, np.array([c.scene.domain.dimension for c in cells])
                         .reshape(study.shape),
                         {"long_name": "space dimension of the cell", "units": "1"})
    coords = coordinates(study.sweeps, study.packs)
    attrs = global_attributes("pypack packing study")
    attrs.update({
        "study_toml": study.text, "master_seed": study.seed, "pypack_version": __version__,
        "git_commit": _git_commit(),
        "particle_layout": "particle data padded with NaN (layer_index -1, its "
                           "_FillValue) beyond n_particles of each pack",
        "seeds": "pack k of the cell with sweep indices (i, j, ...) uses "
                 "numpy SeedSequence(master_seed, spawn_key=(i, j, ..., k))",
    })
    return xr.Dataset(data, coords=coords, attrs=attrs)


def _particle_variables(parts: list[xr.Dataset], velocities: bool
                        ) -> dict[str, tuple[str, str]]:
    """The per-particle variables of the ensemble, name -> (units, long_name): the centre
    coordinates (``z`` only when some pack is 3D), the radius and, with ``velocities``,
    the final velocities and (when some pack has rotations) spins of the parts."""
    out = {}
    for a, axis in enumerate(AXES):
        if any(axis in p for p in parts):
            what = " (2D packs: y is vertical, z missing)" if a == 1 else ""
            out[axis] = ("m", f"{axis} centre coordinate{what}")
    out["radius"] = ("m", "particle radius")
    if velocities:
        for axis in AXES:
            if any("v" + axis in p for p in parts):
                out["v" + axis] = ("m s-1", f"velocity along {axis} at the end of the run")
        if any("spin" in p for p in parts):
            out["spin"] = ("rad s-1", "spin normal to the plane (2D packs) at the end of "
                                      "the run")
        for axis in AXES:
            if any("spin_" + axis in p for p in parts):
                out["spin_" + axis] = ("rad s-1", f"spin about {axis} (3D packs) at the end "
                                                  "of the run")
    return out


def _git_commit() -> str:
    try:
        out = subprocess.run(["git", "rev-parse", "HEAD"], capture_output=True, text=True,
                             cwd=Path(__file__).parent, timeout=5, check=False)
        return out.stdout.strip() or "unknown"
    except (OSError, subprocess.SubprocessError):
        return "unknown"


def summary(ds: xr.Dataset) -> xr.Dataset:
    """Mean, sample standard deviation (ddof=1) and coefficient of variation of phi."""
    mean = ds.phi.mean("pack")
    std = ds.phi.std("pack", ddof=1) if ds.sizes["pack"] > 1 else mean * math.nan
    return xr.Dataset({"mean": mean, "std": std, "cv": std / mean,
                       "wall_time": ds.wall_time.mean("pack")})
