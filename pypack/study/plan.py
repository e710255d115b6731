"""Parameter studies: the full product of sweeps over scene keys, ``packs`` packs per
cell, run as independent tasks (in this process, local worker processes or a Dask
cluster), each finished pack written at once to its part file, combined into one netCDF
ensemble (its schema is in docs/files.md).

Study TOML (paths relative to the study file)::

    base = "example_5_1.toml"     # the scene every cell starts from
    packs = 10                    # packs per cell
    seed = 2016                   # master seed
    fast = false                  # true: every cell at its Scene.fast() settings,
                                  # except for the keys its sweeps set
    keep_velocities = false       # true: the ensemble keeps each pack's final
                                  # velocities (and spins, rotations on)
    [sweep]
    "dynamics.rotations" = [true, false]             # dimension `rotations`
    [sweep.example]                                  # a named sweep: dimension `example`
    "5.1" = { base = "example_5_1.toml" }
    "5.3" = { base = "example_5_3.toml", "layers.stop" = "max" }

Pack ``k`` of the cell with sweep indices ``(i, j, ...)`` draws its random numbers from
``SeedSequence(seed, spawn_key=(i, j, ..., k))``: its result does not depend on the
order, the worker or the executor it ran on.

This module reads the study and plans its tasks; :mod:`pypack.study.run` runs them.
"""

from __future__ import annotations

import itertools
import os
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import ParameterError
from ..files.cf import LABEL_SUFFIX
from ..formats import load_toml, read_toml
from ..scene.container import Scene
from ..scene.fast import fast_scene
from ..scene.fields import apply_changes
from .coordinates import check_storable
from .executors import Task
from .parts import parts_dir
from .sweeps import Cell, Sweep, _flatten, _refuse_duplicates, _refuse_overlaps


@dataclass(frozen=True)
class Study:
    """A parameter study read from a study TOML."""

    root: Path
    base: str
    packs: int
    seed: int
    sweeps: tuple[Sweep, ...]
    text: str = ""
    source: str = ""       # the study file, when read from one (for messages)
    fast: bool = False     # every cell at its Scene.fast() settings
    keep_velocities: bool = False   # the ensemble keeps the final velocities and spins

    @classmethod
    def from_toml(cls, path: str | os.PathLike[str]) -> Study:
        """Read a study TOML (docs/studies.md); a ParameterError names the file and, for a
        syntax error, its line and column (:func:`pypack.formats.read_toml`)."""
        path = Path(path)
        data, text = read_toml(path, "a study TOML file")
        return cls.from_dict(data, path.parent, text, source=str(path))

    @classmethod
    def from_dict(cls, data: dict[str, Any], root: str | os.PathLike[str] = ".",
                  text: str = "", *, source: str = "") -> Study:
        allowed = {"base", "packs", "seed", "sweep", "fast", "keep_velocities"}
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
        fast, keep = data.get("fast", False), data.get("keep_velocities", False)
        for key, value in (("fast", fast), ("keep_velocities", keep)):
            if not isinstance(value, bool):
                raise ParameterError(f"study key {key!r} must be true or false, got "
                                     f"{value!r}")
        sweeps = []
        for key, value in data.get("sweep", {}).items():
            if isinstance(value, list):
                if not value:
                    raise ParameterError(f"sweep {key!r} has no values")
                _refuse_duplicates(key, value)
                sweeps.append(Sweep(key.split(".")[-1], tuple(value),
                                    tuple({key: v} for v in value), key))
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
                sweeps.append(Sweep(key, tuple(labels), tuple(changes), f"sweep.{key}"))
            else:
                raise ParameterError(f"sweep {key!r} must be a list of values or a table of "
                                     f"named entries, got {value!r}")
        names = [s.name for s in sweeps]
        labels = {n + LABEL_SUFFIX for n in names}
        if (len(set(names)) != len(names) or {"pack", "particle", "layer"} & set(names)
                or labels & set(names)):
            raise ParameterError(f"sweep dimension names must be unique, not 'pack', "
                                 f"'particle' or 'layer', and none another's name + "
                                 f"{LABEL_SUFFIX!r}: {names}")
        _refuse_overlaps(sweeps)
        study = cls(Path(root), data["base"], packs, seed, tuple(sweeps), text, source, fast,
                    keep)
        study.cells()            # validates every cell's scene now, not in a worker
        check_storable(study.sweeps, study.packs)    # and that its coordinates can be written
        return study

    def _scene_data(self, base: str) -> dict[str, Any]:
        path = self.root / base
        if not path.is_file():
            raise ParameterError(f"base scene {str(path)!r} does not exist")
        return load_toml(path, "a base scene TOML file")

    def cells(self) -> list[Cell]:
        """Every cell of the sweep product, with its validated scene (built once per
        study: a study is frozen)."""
        return list(self._cells)

    @cached_property
    def _cells(self) -> tuple[Cell, ...]:
        out = []
        ranges = [range(len(s.labels)) for s in self.sweeps]
        for index in itertools.product(*ranges):
            changes: dict[str, Any] = {}
            for sweep, i in zip(self.sweeps, index, strict=True):
                changes.update(sweep.changes[i])
            data = self._scene_data(changes.pop("base", self.base))
            labels = tuple(s.labels[i] for s, i in zip(self.sweeps, index, strict=True))
            try:
                apply_changes(data, changes)
                scene = Scene.from_dict(data)
                if self.fast:                  # the sweep's own keys win over fast()'s
                    scene = fast_scene(scene, keep=changes)
            except ParameterError as exc:
                raise ParameterError(f"study cell ({self.where(labels)}): {exc}") from exc
            out.append(Cell(tuple(index), labels, scene))
        return tuple(out)

    def where(self, labels: tuple[Any, ...]) -> str:
        """A cell's labels in words, e.g. ``friction=0.1, example='b'``."""
        return ", ".join(f"{s.name}={lab!r}" for s, lab in zip(self.sweeps, labels, strict=True))

    def pack_seed(self, cell: Cell, k: int) -> np.random.SeedSequence:
        return np.random.SeedSequence(self.seed, spawn_key=(*cell.index, k))

    @property
    def shape(self) -> tuple[int, ...]:
        return tuple(len(s.labels) for s in self.sweeps)


def plan(study: Study, out: str | os.PathLike[str], threads: int = 1) -> list[Task]:
    """The tasks of the study written to ``out``: one per pack, in cell order."""
    folder = parts_dir(out)
    tasks = []
    for cell in study.cells():
        toml = cell.scene.to_toml()
        where = study.where(cell.labels)
        for k in range(study.packs):
            part = folder / f"{cell.key}-p{k:04d}.nc"
            tasks.append(Task(cell.index, k, toml, study.seed, str(part), threads, where))
    return tasks


def study_inputs(path: str) -> list[str]:
    """The study TOML and every base scene it names, each checked to be a readable TOML
    file (a syntax error is reported with its file, line and column)."""
    from ..formats import load_toml

    data = load_toml(path, "a study TOML file")
    root = Path(path).parent
    bases = [data["base"]] if isinstance(data.get("base"), str) else []
    for sweep in (data.get("sweep") or {}).values():
        if isinstance(sweep, dict):
            bases += [e["base"] for e in sweep.values()
                      if isinstance(e, dict) and isinstance(e.get("base"), str)]
    inputs = [path]
    for base in dict.fromkeys(bases):
        scene_path = str(root / base)
        if Path(scene_path).is_file():
            load_toml(scene_path, "a scene TOML file")
        inputs.append(scene_path)
    return inputs
