"""The ensemble of a study: the per-pack structure measures, the combination of the part
files into one dataset (its schema is in the README, "Ensembles on disk"), and readers
of that dataset."""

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
from ..analysis import CONTACT_TOLERANCE, coordination, fabric, hexatic, steinhardt
from ..errors import ParameterError, PypackError, RunInterrupted
from ..files.durable import AXES, global_attributes
from ..scene.container import Scene
from .parts import fingerprint, read_part

if TYPE_CHECKING:
    from .executors import Task
    from .plan import Study, Sweep

#: Per-pack scalars of the ensemble: name -> (info key, units, long name).
PACK_SCALARS = {
    "phi": (None, "1", "packing density below H_d (eq. 22 of the paper)"),
    "n_particles": ("n_particles", "1", "number of particles"),
    "n_layers": ("n_layers", "1", "number of layers"),
    "height": ("height", "m", "bed height by the stop rule"),
    "height_max": ("height_max", "m", "max(z + r) of the pack"),
    "wall_time": ("wall_time_s", "s", "wall-clock time to generate the pack"),
    "steps": ("steps", "1", "time steps in all settling stages"),
    "particle_steps": ("particle_steps", "1", "sum over steps of the particles moved"),
    "max_overlap": ("max_overlap", "1", "largest overlap / smaller radius during the run"),
    "kinetic_energy": ("kinetic_energy", "J", "kinetic energy at the end of the last stage"),
}


def pack_measures(pack: Any, *, tolerance: float = CONTACT_TOLERANCE
                  ) -> dict[str, tuple[float, str, str]]:
    """The per-pack structure measures of the ensemble: name -> (value, units, long_name).

    Computed with :mod:`pypack.analysis`; the study writes each as a dataset variable of
    that name (see :func:`combine`).

    ``coordination``, ``coordination_no_rattlers``, ``rattler_fraction``,
    ``fabric_anisotropy``; in 2D ``psi6`` (mean |psi6(i)|, 6 nearest neighbours) and
    ``psi6_global`` (|<psi6>|); in 3D ``q6`` (mean q6(i), 12 nearest neighbours) and
    ``q6_global`` (Steinhardt's global Q6); ``crystalline_fraction`` (|psi6| >= 0.7 in
    2D; ten Wolde's >= 7 solid bonds in 3D). Units follow CF: ``"1"`` is dimensionless.
    """
    dim = int(np.asarray(pack.positions).shape[1])
    c = coordination(pack, tolerance=tolerance)
    f = fabric(pack, tolerance=tolerance)
    tol = f"contacts: gap <= {tolerance:g} min(r_i, r_j)"
    out: dict[str, tuple[float, str, str]] = {
        "coordination": (c.mean, "1", f"mean coordination number, all particles ({tol})"),
        "coordination_no_rattlers": (
            c.mean_no_rattlers, "1",
            "mean coordination number without rattlers (fewer than dim + 1 contacts, "
            "walls counted)"),
        "rattler_fraction": (c.rattler_fraction, "1", "fraction of rattlers"),
        "fabric_anisotropy": (f.anisotropy, "1", "contact-normal fabric anisotropy a"),
    }
    if dim == 2:
        h = hexatic(pack)
        out["psi6"] = (h.mean, "1", "mean local hexatic order |psi6|, 6 nearest neighbours")
        out["psi6_global"] = (h.global_order, "1",
                              "global hexatic order |<psi6>|, 6 nearest neighbours")
        out["crystalline_fraction"] = (h.crystalline_fraction, "1",
                                       "fraction of particles with |psi6| >= 0.7")
    else:
        s = steinhardt(pack, l=6)
        out["q6"] = (s.mean, "1", "mean local Steinhardt order q6, 12 nearest neighbours")
        out["q6_global"] = (s.global_order, "1",
                            "global Steinhardt order Q6, 12 nearest neighbours")
        out["crystalline_fraction"] = (
            s.crystalline_fraction, "1",
            "fraction of crystalline particles (ten Wolde: >= 7 solid q6 bonds of 12)")
    return {k: (float(v), u, n) for k, (v, u, n) in out.items()}


def _pad(values: Iterable[np.ndarray], length: int, fill: float) -> np.ndarray:
    rows = list(values)
    out = np.full((len(rows), length), fill, dtype=np.float64)
    for i, row in enumerate(rows):
        out[i, : row.size] = row
    return out


def sweep_coordinate(sweep: Sweep) -> np.ndarray:
    """The coordinate values of a sweep's dimension (docs: README, "Studies").

    Booleans stay booleans, integers int64, numbers float64 and strings strings; a sweep
    whose values mix kinds (``["auto", 1e-4]``) or are lists (vectors) is labelled by
    text: a string as it is, anything else as JSON (``"0.0001"``, ``"[1.0, 0.0, 0.0]"``).

    Raises
    ------
    ParameterError
        When two values would be stored as the same label, or an integer does not fit
        64 bits.
    """
    values = list(sweep.labels)
    if all(isinstance(v, bool) for v in values):
        out = np.array(values, dtype=bool)
    elif all(isinstance(v, int) and not isinstance(v, bool) for v in values):
        if not all(-(2**63) <= v < 2**63 for v in values):
            raise ParameterError(f"sweep {sweep.source!r}: the values {values} do not fit a "
                                 "64-bit integer coordinate")
        out = np.array(values, dtype=np.int64)
    elif all(isinstance(v, int | float) and not isinstance(v, bool) for v in values):
        out = np.array(values, dtype=np.float64)
    elif all(isinstance(v, str) for v in values):
        out = np.array(values, dtype=object)
    else:
        out = np.array([v if isinstance(v, str) else json.dumps(v) for v in values],
                       dtype=object)
    if len(set(out.tolist())) != len(values):
        raise ParameterError(f"sweep {sweep.source!r}: the values {values} would be stored "
                             f"as the labels {out.tolist()}, which are not all different")
    return out


def _coordinates(study: Study) -> dict[str, Any]:
    coords: dict[str, Any] = {"pack": ("pack", np.arange(study.packs),
                                       {"long_name": "pack number in the cell", "units": "1"})}
    for s in study.sweeps:
        coords[s.name] = (s.name, sweep_coordinate(s),
                          {"long_name": f"swept {s.name}", "units": "1"})
    return coords


def check_storable(study: Study) -> None:
    """Encode the study's coordinates and cell scenes as the ensemble will store them
    (xarray's CF encoding, in memory: no file, no netCDF call), so that a value that
    cannot be stored is refused before the first pack runs (ParameterError naming the
    sweep)."""
    from xarray.conventions import encode_cf_variable

    for name, (dims, values, attrs) in _coordinates(study).items():
        try:
            encoded = encode_cf_variable(xr.Variable(dims, values, attrs), name=name)
        except (TypeError, ValueError, OverflowError) as exc:
            raise ParameterError(f"sweep {name!r}: its values cannot be stored in the "
                                 f"study's netCDF ensemble: {exc}") from None
        if encoded.dtype.kind not in "biufSUO":
            raise ParameterError(f"sweep {name!r}: its values (stored as {encoded.dtype}) "
                                 "cannot be stored in the study's netCDF ensemble")


def combine(study: Study, tasks: list[Task], *,
            should_stop: Callable[[], bool] | None = None) -> xr.Dataset:
    """Combine the part files of every task into the ensemble Dataset.

    Every part is verified first (:func:`pypack.parts.read_part`), so a damaged one is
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
                              "plan the tasks again from the study (pypack.study.plan)")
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
    for a, axis in enumerate(AXES):
        cols = [p[axis].values if axis in p else np.full(p.sizes["particle"], np.nan)
                for p in parts]
        what = "centre coordinate" + (" (2D packs: y is vertical, z missing)" if a else "")
        data[axis] = (dims + ["particle"], _pad(cols, n_max, np.nan).reshape(*shape, n_max),
                      {"units": "m", "long_name": f"{axis} {what}"})
    data["radius"] = (dims + ["particle"],
                      _pad((p["radius"].values for p in parts), n_max, np.nan)
                      .reshape(*shape, n_max), {"units": "m", "long_name": "particle radius"})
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
    coords = _coordinates(study)
    attrs = global_attributes("pypack packing study")
    attrs.update({
        "study_toml": study.text, "master_seed": study.seed, "pypack_version": __version__,
        "git_commit": _git_commit(),
        "particle_layout": "particle data padded with NaN (layer_index -1) beyond "
                           "n_particles of each pack",
        "seeds": "pack k of the cell with sweep indices (i, j, ...) uses "
                 "numpy SeedSequence(master_seed, spawn_key=(i, j, ..., k))",
    })
    return xr.Dataset(data, coords=coords, attrs=attrs)


def _git_commit() -> str:
    try:
        out = subprocess.run(["git", "rev-parse", "HEAD"], capture_output=True, text=True,
                             cwd=Path(__file__).parent, timeout=5, check=False)
        return out.stdout.strip() or "unknown"
    except (OSError, subprocess.SubprocessError):
        return "unknown"


def cell_pack(ds: xr.Dataset, **where: Any) -> Any:
    """The :class:`~pypack.Pack` (positions, radii, phi) of one pack of a study dataset,
    e.g. ``cell_pack(ds, rotations=True, pack=0)``."""
    from ..packing.records import Pack

    sel = ds.sel(**where)
    scene = Scene.from_toml_text(str(sel["scene_toml"].values))
    dim = scene.domain.dimension
    n = int(sel["n_particles"].values)
    positions = np.stack([sel[AXES[a]].values[:n] for a in range(dim)], axis=1)
    info = {k: (sel[name].values.item()) for name, (k, _, _) in PACK_SCALARS.items() if k}
    return Pack(scene, positions, sel["radius"].values[:n], np.zeros_like(positions), None,
                sel["layer_index"].values[:n].astype(np.int64), float(sel["phi"].values),
                info, {})


def summary(ds: xr.Dataset) -> xr.Dataset:
    """Mean, sample standard deviation (ddof=1) and coefficient of variation of phi."""
    mean = ds.phi.mean("pack")
    std = ds.phi.std("pack", ddof=1) if ds.sizes["pack"] > 1 else mean * math.nan
    return xr.Dataset({"mean": mean, "std": std, "cv": std / mean,
                       "wall_time": ds.wall_time.mean("pack")})
