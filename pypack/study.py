"""Parameter studies: the full product of sweeps over scene keys, ``packs`` packs per
cell, run as independent tasks (local processes or a Dask cluster), each finished pack
written durably at once, combined into one netCDF ensemble (its schema is in the README).

Study TOML (paths relative to the study file)::

    base = "example_5_1.toml"     # the scene every cell starts from
    packs = 10                    # packs per cell
    seed = 2016                   # master seed
    [sweep]
    "dynamics.rotations" = [true, false]             # dimension `rotations`
    [sweep.example]                                  # a named sweep: dimension `example`
    "5.1" = { base = "example_5_1.toml" }
    "5.3" = { base = "example_5_3.toml", "layers.stop" = "max" }

Pack ``k`` of the cell with sweep indices ``(i, j, ...)`` draws its random numbers from
``SeedSequence(seed, spawn_key=(i, j, ..., k))``: its result does not depend on the
order, the worker or the executor it ran on.
"""

from __future__ import annotations

import itertools
import json
import math
import os
import sys
import tomllib
from collections.abc import Iterable
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from multiprocessing import get_context
from pathlib import Path
from typing import Any

import numpy as np
import xarray as xr

from ._version import __version__
from .analysis import CONTACT_TOLERANCE, coordination, fabric, hexatic, steinhardt
from .errors import ParameterError, PypackError
from .io import AXES, global_attributes, write_dataset
from .scene import Scene, set_dotted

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


@dataclass(frozen=True)
class Sweep:
    """One dimension of a study: its name, coordinate labels and per-label changes."""

    name: str
    labels: tuple[Any, ...]
    changes: tuple[dict[str, Any], ...]


@dataclass(frozen=True)
class Cell:
    """One point of the sweep product."""

    index: tuple[int, ...]
    labels: tuple[Any, ...]
    scene: Scene

    @property
    def key(self) -> str:
        return "c" + "-".join(str(i) for i in self.index) if self.index else "c"


@dataclass(frozen=True)
class Task:
    """One pack to generate: picklable, self-contained."""

    cell_index: tuple[int, ...]
    pack: int
    scene_toml: str
    seed: int
    part: str
    threads: int


def _flatten(prefix: str, value: Any, out: dict[str, Any]) -> None:
    if isinstance(value, dict) and prefix != "forces.nearfield":
        for k, v in value.items():
            _flatten(f"{prefix}.{k}" if prefix else k, v, out)
    else:
        out[prefix] = value


@dataclass(frozen=True)
class Study:
    """A parameter study read from a study TOML."""

    root: Path
    base: str
    packs: int
    seed: int
    sweeps: tuple[Sweep, ...]
    text: str = ""

    @classmethod
    def from_toml(cls, path: str | os.PathLike[str]) -> Study:
        path = Path(path)
        text = path.read_text()
        return cls.from_dict(tomllib.loads(text), path.parent, text)

    @classmethod
    def from_dict(cls, data: dict[str, Any], root: str | os.PathLike[str] = ".",
                  text: str = "") -> Study:
        allowed = {"base", "packs", "seed", "sweep"}
        unknown = sorted(set(data) - allowed)
        if unknown:
            raise ParameterError(f"unknown study key {unknown[0]!r}; allowed: "
                                 + ", ".join(sorted(allowed)))
        if not isinstance(data.get("base"), str):
            raise ParameterError("study key 'base' (the base scene TOML, a path) is required")
        packs = data.get("packs", 1)
        if isinstance(packs, bool) or not isinstance(packs, int) or packs < 1:
            raise ParameterError(f"study key 'packs' must be an integer >= 1, got {packs!r}")
        seed = data.get("seed", 0)
        if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
            raise ParameterError(f"study key 'seed' must be an integer >= 0, got {seed!r}")
        sweeps = []
        for key, value in data.get("sweep", {}).items():
            if isinstance(value, list):
                if not value:
                    raise ParameterError(f"sweep {key!r} has no values")
                sweeps.append(Sweep(key.split(".")[-1], tuple(value),
                                    tuple({key: v} for v in value)))
            elif isinstance(value, dict):
                labels, changes = [], []
                for label, entry in value.items():
                    if not isinstance(entry, dict):
                        raise ParameterError(
                            f"sweep.{key}.{label} must be a table of scene keys, got {entry!r}")
                    flat: dict[str, Any] = {}
                    for k, v in entry.items():
                        _flatten(k, v, flat)
                    labels.append(label)
                    changes.append(flat)
                sweeps.append(Sweep(key, tuple(labels), tuple(changes)))
            else:
                raise ParameterError(f"sweep {key!r} must be a list of values or a table of "
                                     f"named entries, got {value!r}")
        names = [s.name for s in sweeps]
        if len(set(names)) != len(names) or "pack" in names or "particle" in names:
            raise ParameterError(f"sweep dimension names must be unique and not 'pack' or "
                                 f"'particle': {names}")
        study = cls(Path(root), data["base"], packs, seed, tuple(sweeps), text)
        study.cells()            # validates every cell's scene now, not in a worker
        return study

    def _scene_data(self, base: str) -> dict[str, Any]:
        path = self.root / base
        if not path.is_file():
            raise ParameterError(f"base scene {str(path)!r} does not exist")
        with open(path, "rb") as fh:
            return tomllib.load(fh)

    def cells(self) -> list[Cell]:
        """Every cell of the sweep product, with its validated scene."""
        out = []
        ranges = [range(len(s.labels)) for s in self.sweeps]
        for index in itertools.product(*ranges):
            changes: dict[str, Any] = {}
            for sweep, i in zip(self.sweeps, index, strict=True):
                changes.update(sweep.changes[i])
            data = self._scene_data(changes.pop("base", self.base))
            for key, value in changes.items():
                set_dotted(data, key, value)
            labels = tuple(s.labels[i] for s, i in zip(self.sweeps, index, strict=True))
            try:
                scene = Scene.from_dict(data)
            except ParameterError as exc:
                where = ", ".join(f"{s.name}={lab!r}" for s, lab in
                                  zip(self.sweeps, labels, strict=True))
                raise ParameterError(f"study cell ({where}): {exc}") from exc
            out.append(Cell(tuple(index), labels, scene))
        return out

    def pack_seed(self, cell: Cell, k: int) -> np.random.SeedSequence:
        return np.random.SeedSequence(self.seed, spawn_key=(*cell.index, k))

    @property
    def shape(self) -> tuple[int, ...]:
        return tuple(len(s.labels) for s in self.sweeps)


def _run_task(task: Task) -> dict[str, Any]:
    """Generate one pack and write it durably to its part file (runs in a worker)."""
    from .generate import generate

    scene = Scene.from_toml_text(task.scene_toml)
    seed = np.random.SeedSequence(task.seed, spawn_key=(*task.cell_index, task.pack))
    pack = generate(scene, seed=seed, threads=task.threads)
    ds = pack.to_dataset()
    ds.attrs["measures_json"] = json.dumps(pack_measures(pack))
    ds.attrs["cell_index"] = json.dumps(list(task.cell_index))
    ds.attrs["pack"] = task.pack
    write_dataset(ds, task.part)
    return {"part": task.part, "phi": pack.phi, "wall_time_s": pack.info["wall_time_s"]}


def parts_dir(out: str | os.PathLike[str]) -> Path:
    """Folder of the per-pack part files of the study written to ``out``."""
    out = Path(out)
    return out.with_name(out.name + ".parts")


def plan(study: Study, out: str | os.PathLike[str], threads: int = 1) -> list[Task]:
    folder = parts_dir(out)
    tasks = []
    for cell in study.cells():
        toml = cell.scene.to_toml()
        for k in range(study.packs):
            part = folder / f"{cell.key}-p{k:04d}.nc"
            tasks.append(Task(cell.index, k, toml, study.seed, str(part), threads))
    return tasks


def _progress(total: int, initial: int) -> Any:
    if not sys.stderr.isatty():
        return None
    from tqdm import tqdm
    return tqdm(total=total, initial=initial, unit="pack", desc="study", file=sys.stderr)


def _execute(tasks: list[Task], workers: int, scheduler: Any, bar: Any) -> list[str]:
    """Run the tasks; a failed pack does not stop the others. Returns the failures."""
    failures: list[str] = []

    def done(task: Task, get: Any) -> None:
        try:
            result = get()
        except PypackError as exc:
            failures.append(f"{Path(task.part).stem}: {exc}")
            return
        if bar is not None:
            bar.update(1)
            bar.set_postfix_str(f"last phi = {result['phi']:.4f}")

    if scheduler is not None:
        from dask.distributed import Client
        from dask.distributed import as_completed as dask_completed

        own = not isinstance(scheduler, Client)
        client = Client(scheduler) if own else scheduler
        try:
            futures = {client.submit(_run_task, t, pure=False): t for t in tasks}
            for fut in dask_completed(futures):
                done(futures[fut], fut.result)
        finally:
            if own:
                client.close()
    elif workers <= 1:
        for t in tasks:
            done(t, lambda t=t: _run_task(t))
    else:
        with ProcessPoolExecutor(max_workers=workers, mp_context=get_context("spawn")) as pool:
            futures = {pool.submit(_run_task, t): t for t in tasks}
            for fut in as_completed(futures):
                done(futures[fut], fut.result)
    return failures


def run_study(study: str | os.PathLike[str] | Study, out: str | os.PathLike[str],
              workers: int = 1, scheduler: Any = None, resume: bool = False,
              threads: int = 1) -> xr.Dataset:
    """Run a study and write its ensemble to ``out`` (netCDF).

    Parameters
    ----------
    study : path of a study TOML, or a Study
    out : path of the combined netCDF file; per-pack part files go to ``out.parts/``
    workers : local worker processes (one pack per task)
    scheduler : a Dask scheduler address (or a ``dask.distributed.Client``) to run the
        same tasks on a Dask cluster instead of local processes
    resume : rerun only the packs whose part file is missing
    threads : OpenMP threads per pack

    Returns
    -------
    xarray.Dataset, as :func:`open_study` reads it back.
    """
    if not isinstance(study, Study):
        study = Study.from_toml(study)
    if not isinstance(workers, int) or workers < 1:
        raise ParameterError(f"workers must be an integer >= 1, got {workers!r}")
    tasks = plan(study, out, threads)
    folder = parts_dir(out)
    existing = [t for t in tasks if Path(t.part).exists()]
    if existing and not resume:
        raise ParameterError(
            f"{folder} already holds {len(existing)} finished packs; pass resume=True "
            "(--resume) to keep them and run only the missing ones, or remove the folder")
    folder.mkdir(parents=True, exist_ok=True)
    for stale in folder.glob("*.part"):          # a write cut short by a kill
        stale.unlink()
    todo = [t for t in tasks if not Path(t.part).exists()]
    bar = _progress(len(tasks), len(tasks) - len(todo))
    try:
        failures = _execute(todo, workers, scheduler, bar)
    finally:
        if bar is not None:
            bar.close()
    if failures:
        kept = sum(Path(t.part).exists() for t in tasks)
        raise PypackError(
            f"{len(failures)} of {len(todo)} packs failed ({kept} finished packs are kept in "
            f"{folder}; fix the cause and rerun with --resume). First failure: {failures[0]}")
    ds = combine(study, tasks)
    write_dataset(ds, out)
    return open_study(out)


def _pad(values: Iterable[np.ndarray], length: int, fill: float) -> np.ndarray:
    rows = list(values)
    out = np.full((len(rows), length), fill, dtype=np.float64)
    for i, row in enumerate(rows):
        out[i, : row.size] = row
    return out


def combine(study: Study, tasks: list[Task]) -> xr.Dataset:
    """Combine the part files of every task into the ensemble Dataset."""
    parts = [xr.load_dataset(t.part, engine="netcdf4") for t in tasks]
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
    cells = study.cells()
    scene_text = np.array([c.scene.to_toml() for c in cells], dtype=object)
    sweep_dims = [s.name for s in study.sweeps]
    data["scene_toml"] = (sweep_dims, scene_text.reshape(study.shape),
                          {"long_name": "full scene TOML of the cell", "units": "1"})
    data["dimension"] = (sweep_dims, np.array([c.scene.domain.dimension for c in cells])
                         .reshape(study.shape),
                         {"long_name": "space dimension of the cell", "units": "1"})
    coords: dict[str, Any] = {"pack": ("pack", np.arange(study.packs),
                                       {"long_name": "pack number in the cell", "units": "1"})}
    for s in study.sweeps:
        labels = np.array(s.labels, dtype=object if isinstance(s.labels[0], str) else None)
        coords[s.name] = (s.name, labels, {"long_name": f"swept {s.name}", "units": "1"})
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
    import subprocess
    try:
        out = subprocess.run(["git", "rev-parse", "HEAD"], capture_output=True, text=True,
                             cwd=Path(__file__).parent, timeout=5, check=False)
        return out.stdout.strip() or "unknown"
    except (OSError, subprocess.SubprocessError):
        return "unknown"


def open_study(path: str | os.PathLike[str]) -> xr.Dataset:
    """Read a study ensemble written by :func:`run_study` (loaded into memory)."""
    return xr.load_dataset(path, engine="netcdf4")


def cell_pack(ds: xr.Dataset, **where: Any) -> Any:
    """The :class:`~pypack.Pack` (positions, radii, phi) of one pack of a study dataset,
    e.g. ``cell_pack(ds, rotations=True, pack=0)``."""
    from .results import Pack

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
