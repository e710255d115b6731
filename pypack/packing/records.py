"""Result types: the :class:`Pack` of Algorithm 1 with its :class:`PackInfo`, the
:class:`StageState` that :func:`pypack.generate` hands its ``on_stage`` hook after every
settling stage (the :class:`~pypack.native.state.State` of one settling stage is the
compiled core's result, in :mod:`pypack.native.state`). Plain data with their
netCDF round trip; no algorithm lives here."""

from __future__ import annotations

import dataclasses
import os
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import xarray as xr

from ..files import durable, schema
from ..scene.container import Scene

#: Keys of the pack info in the order a pack file stores them.
_INFO_KEYS = ("n_particles", "n_layers", "height", "height_max", "wall_time_s", "steps",
              "particle_steps", "max_overlap", "kinetic_energy", "dt", "seed", "spawn_key",
              "version", "stop", "threads", "settled", "ke_ratio", "contacts_per_particle",
              "placement", "radii_not_placed", "engine", "ranks")


@dataclass(frozen=True, eq=False)
class PackInfo(Mapping[str, Any]):
    """What :func:`pypack.generate` records about the run of a pack (``Pack.info``).

    A frozen record with one attribute per entry, also readable as the mapping a pack
    file stores (the ``info_json`` attribute): ``info["n_particles"]``, ``info.get(key,
    default)``, ``keys()``, ``items()``, ``in``, ``dict(info)``, :meth:`to_dict` (plain
    JSON types). An entry that a file written by an older pypack lacks is None as an
    attribute and absent from the mapping (``info["settled"]`` raises KeyError there,
    ``info.get("settled")`` is None); entries this version does not know are kept in
    ``extra`` and in the mapping, so that a file reads back as it was written.

    Attributes
    ----------
    n_particles : int
        Particles in the pack.
    n_layers : int
        Layers added (settling stages run).
    height : float
        Bed height by the stop rule ``layers.stop`` at the end, m.
    height_max : float
        max(z + r) at the end, m.
    wall_time_s : float
        Wall-clock time of :func:`pypack.generate`, s, less the time spent in its
        ``on_stage`` hook.
    steps : int
        Time steps of all settling stages.
    particle_steps : int
        Sum over the steps of the particles moved.
    max_overlap : float
        Largest overlap delta / min(r_i, r_j) during the run.
    kinetic_energy : float
        Kinetic energy at the end of the last stage, J.
    dt : float
        The time step, s.
    seed : int
        The seed (the entropy of a SeedSequence).
    spawn_key : tuple of int
        The SeedSequence's spawn key (empty for an integer seed); a list in the mapping.
    version : str
        The pypack version that made the pack.
    stop : str
        The stop rule, ``layers.stop``.
    threads : int
        OpenMP threads of the settling stages.
    settled : bool
        Whether the pack was settled at the end (``ke_ratio`` and
        ``contacts_per_particle`` within :data:`pypack.packing.generate.SETTLED_ENERGY`
        and ``SETTLED_CONTACTS``).
    ke_ratio : float
        Kinetic energy at the end over N m g d (mean mass, mean diameter).
    contacts_per_particle : float
        Contacts per particle at the end, walls included.
    placement : str
        ``layers.placement``.
    radii_not_placed : int
        Radii drawn for the last layer that found no place (``"law"`` placement).
    engine : str
        What settled the stages: ``"fortran"`` (the compiled core) or ``"lammps"``.
    ranks : int
        MPI ranks of the settling engine (1 for the compiled core).
    extra : mapping
        Entries of the stored info that this version does not know.
    """

    n_particles: int | None = None
    n_layers: int | None = None
    height: float | None = None
    height_max: float | None = None
    wall_time_s: float | None = None
    steps: int | None = None
    particle_steps: int | None = None
    max_overlap: float | None = None
    kinetic_energy: float | None = None
    dt: float | None = None
    seed: int | None = None
    spawn_key: tuple[int, ...] | None = None
    version: str | None = None
    stop: str | None = None
    threads: int | None = None
    settled: bool | None = None
    ke_ratio: float | None = None
    contacts_per_particle: float | None = None
    placement: str | None = None
    radii_not_placed: int | None = None
    engine: str | None = None
    ranks: int | None = None
    extra: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.spawn_key is not None and not isinstance(self.spawn_key, tuple):
            object.__setattr__(self, "spawn_key", tuple(int(k) for k in self.spawn_key))
        clash = set(self.extra) & set(_INFO_KEYS)
        if clash:
            raise ValueError(f"extra entries {sorted(clash)} are PackInfo fields")
        object.__setattr__(self, "extra", dict(self.extra))

    @classmethod
    def from_mapping(cls, data: Mapping[str, Any]) -> PackInfo:
        """The record of a stored info mapping (e.g. the JSON of a pack file, of any
        pypack version): its known entries as attributes, the rest in ``extra``."""
        if isinstance(data, PackInfo):
            return data
        known = {k: v for k, v in data.items() if k in _INFO_KEYS}
        return cls(**known, extra={k: v for k, v in data.items() if k not in _INFO_KEYS})

    def to_dict(self) -> dict[str, Any]:
        """The entries as a plain dict of JSON types, in the order a pack file stores
        them: what ``json.dumps`` takes and :meth:`from_mapping` reads back."""
        return {k: self[k] for k in self}

    def replace(self, **changes: Any) -> PackInfo:
        """A copy with some entries changed (:func:`dataclasses.replace`)."""
        return dataclasses.replace(self, **changes)

    def copy(self) -> dict[str, Any]:
        """A plain dict of the entries, as ``dict.copy`` gave when the info was one."""
        return self.to_dict()

    def __or__(self, other: Mapping[str, Any]) -> dict[str, Any]:
        return self.to_dict() | dict(other)

    def __getitem__(self, key: str) -> Any:
        if key in _INFO_KEYS:
            value = getattr(self, key)
            if value is not None:
                return list(value) if key == "spawn_key" else value
        elif key in self.extra:
            return self.extra[key]
        raise KeyError(key)

    def __iter__(self) -> Iterator[str]:
        yield from (k for k in _INFO_KEYS if getattr(self, k) is not None)
        yield from self.extra

    def __len__(self) -> int:
        return sum(1 for _ in self)

    def __contains__(self, key: object) -> bool:
        if key in _INFO_KEYS:
            return getattr(self, key) is not None     # type: ignore[arg-type]
        return key in self.extra

    def __eq__(self, other: object) -> bool:
        if isinstance(other, Mapping):
            return self.to_dict() == dict(other.items())
        return NotImplemented

    __hash__ = None         # type: ignore[assignment]


@dataclass(frozen=True)
class StageState:
    """The bed after one settling stage of :func:`pypack.generate`, as its ``on_stage``
    hook receives it.

    The scalars are those of row ``stage`` of ``Pack.layers`` (``added``, ``height``,
    ``height_max``, ``kinetic_energy``, ``wall_time``, ``steps``, ``tries``) and the
    stage's share of ``Pack.info``. The arrays are read-only views of the bed, not
    copies: no later stage changes them (each layer builds new arrays), but the last
    stage's share their memory with the returned pack's arrays; copy what you keep
    and want to change.

    Attributes
    ----------
    stage : int
        0-based index of the layer and its settling stage.
    added : int
        Particles the layer added by RSA.
    tries : int
        Centres drawn by RSA for the layer.
    top_before : float
        max(z + r) before the layer was added, m: the slab was [top_before,
        top_before + layers.thickness].
    height : float
        Bed height by ``layers.stop`` after the stage, m.
    height_max : float
        max(z + r) after the stage, m.
    kinetic_energy : float
        Kinetic energy at the end of the stage, J.
    steps : int
        Time steps of the stage (the completing layer's longer stage included).
    particle_steps : int
        Sum over the stage's steps of the particles moved.
    max_overlap : float
        Largest overlap delta / min(r_i, r_j) during the stage.
    duration : float
        Simulated time of the stage, s (``settle_time``, or ``final_settle_time`` for
        the layer that completes the bed where that is longer; a stage ended early by
        ``ke_stop`` ran fewer ``steps``).
    wall_time : float
        Wall-clock time of the layer (RSA and settling), s.
    settle_wall_time : float
        Wall-clock time of the settling stage, s: the :func:`pypack.simulate` calls and,
        with an active zone, choosing and copying the zone.
    core_wall_time : float
        Wall-clock time inside the compiled core's time loop, s (``info["wall_time_s"]``
        of the stage's :class:`State`).
    rebuilds : int
        Builds of the neighbour list during the stage.
    final : bool
        Whether the bed reached ``domain.height``: this is the last stage.
    positions : (N, dim) float64 array, m
        Every particle after the stage; the new layer's are the last ``added`` rows.
    velocities : (N, dim) float64 array, m/s
    spins : (N,) (2D) or (N, 3) (3D) float64 array, rad/s, or None with rotations off
    radii : (N,) float64 array, m
    layer : (N,) int64 array
        The layer each particle was added in (the rows of the new layer hold ``stage``).
    placed : (added, dim) float64 array, m
        The new layer's centres as RSA placed them, before the stage (the stage started
        from the previous stage's state with these appended, at rest).
    """

    stage: int
    added: int
    tries: int
    top_before: float
    height: float
    height_max: float
    kinetic_energy: float
    steps: int
    particle_steps: int
    max_overlap: float
    duration: float
    wall_time: float
    settle_wall_time: float
    core_wall_time: float
    rebuilds: int
    final: bool
    positions: np.ndarray
    velocities: np.ndarray
    spins: np.ndarray | None
    radii: np.ndarray
    layer: np.ndarray
    placed: np.ndarray

    @property
    def n_particles(self) -> int:
        """Particles in the bed after the stage."""
        return int(self.radii.size)

    def summary(self) -> str:
        """One line on the stage (what ``pypack pack -v`` prints after each)."""
        return (f"layer {self.stage + 1}: +{self.added} particles ({self.tries} tries), bed "
                f"height {self.height:.4f} m, max(z + r) {self.height_max:.4f} m, kinetic "
                f"energy {self.kinetic_energy:.3g} J, {self.steps} steps, max overlap "
                f"{self.max_overlap:.2e} r, {self.wall_time:.2f} s"
                + (" (last layer)" if self.final else ""))


def read_only(a: np.ndarray | None) -> np.ndarray | None:
    """A read-only view of ``a`` (None stays None); the array itself stays writeable."""
    if a is None:
        return None
    view = a.view()
    view.flags.writeable = False
    return view


@dataclass
class Pack:
    """A generated pack.

    Attributes
    ----------
    scene : Scene
    positions : (N, dim) float64, m
    radii : (N,) float64, m
    velocities : (N, dim) float64, m/s, at the end of the last settling stage
    spins : (N,) (2D) or (N, 3) (3D) float64, rad/s, or None with rotations off
    layer : (N,) int, the layer (0-based) each particle was added in
    phi : float, packing density of the paper's eq. 22 (parts below H_d, docs/model.md)
    info : PackInfo
        The run's record (:class:`PackInfo`), read by attribute (``info.n_particles``)
        or as a mapping (``info["n_particles"]``, ``info.get(...)``); a mapping given
        here (a dict read from an older file, a study's scalars) is turned into one.
    layers : dict of (n_layers,) arrays: ``added``, ``height`` (m, stop rule),
        ``height_max`` (m), ``kinetic_energy`` (J), ``wall_time`` (s), ``steps``,
        ``tries``.
    """

    scene: Scene
    positions: np.ndarray
    radii: np.ndarray
    velocities: np.ndarray
    spins: np.ndarray | None
    layer: np.ndarray
    phi: float
    info: PackInfo = field(default_factory=lambda: PackInfo())
    layers: dict[str, np.ndarray] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if not isinstance(self.info, PackInfo):
            self.info = PackInfo.from_mapping(self.info)

    def to_dataset(self) -> xr.Dataset:
        """The pack as an xarray Dataset (schema in :mod:`pypack.files.schema`)."""
        return schema.pack_to_dataset(self)

    def to_netcdf(self, path: str | os.PathLike[str], checksum: bool = True) -> None:
        """Write the pack to a netCDF file, durably and atomically, with Fletcher-32
        checksums unless ``checksum=False`` (:func:`pypack.files.durable.write_dataset`).

        The write goes through a temporary file of this call alone, renamed into place:
        a reader of ``path`` sees the old file or the new one, processes writing the same
        path at once do not disturb each other (the last one wins), and an interrupted
        write leaves the old file as it was.

        Raises
        ------
        OutputError
            Naming the file and the cause if it cannot be written.
        """
        durable.write_dataset(self.to_dataset(), path, checksum=checksum)

    @classmethod
    def from_dataset(cls, ds: xr.Dataset) -> Pack:
        """The pack stored in ``ds`` (a dataset written by :meth:`to_dataset`)."""
        return cls(**schema.pack_fields(ds))

    @classmethod
    def from_netcdf(cls, path: str | os.PathLike[str]) -> Pack:
        """Read a pack file written by :meth:`to_netcdf`.

        Raises
        ------
        ParameterError
            Naming the file if it is missing, not a netCDF file, not a pypack pack file
            (e.g. a study ensemble) or damaged (:func:`pypack.files.schema.open_pypack_dataset`).
        """
        return cls(**schema.read_pack_fields(path))
