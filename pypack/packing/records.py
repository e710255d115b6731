"""Result types: the :class:`Pack` of Algorithm 1 and the :class:`State` of one settling
stage. Plain data with their netCDF round trip; no algorithm lives here."""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import xarray as xr

from ..files import durable as io
from ..scene.container import Scene


@dataclass
class State:
    """State after a settling stage.

    Attributes
    ----------
    positions : (N, dim) float64, m
    velocities : (N, dim) float64, m/s
    spins : (N,) float64 in 2D, (N, 3) in 3D, rad/s; None with rotations off
    info : dict
        ``steps`` done, ``wall_time_s``, ``max_overlap`` (largest delta / min(r_i, r_j)),
        ``kinetic_energy`` (J) at ``kinetic_energy_steps``, ``rebuilds`` of the
        neighbour list, ``particle_steps``, ``dt`` (s), ``threads``.
    """

    positions: np.ndarray
    velocities: np.ndarray
    spins: np.ndarray | None
    info: dict[str, Any] = field(default_factory=dict)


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
    info : dict
        ``n_particles``, ``n_layers``, ``height`` (bed height by the stop rule, m),
        ``height_max`` (max z + r, m), ``wall_time_s``, ``steps``, ``particle_steps``,
        ``max_overlap`` (largest delta / r), ``kinetic_energy`` (J, end of last stage),
        ``dt`` (s), ``seed``, ``version``, ``stop``.
    layers : dict of (n_layers,) arrays: ``added``, ``height`` (m, stop rule),
        ``height_max`` (m), ``kinetic_energy`` (J), ``wall_time`` (s), ``steps``.
    """

    scene: Scene
    positions: np.ndarray
    radii: np.ndarray
    velocities: np.ndarray
    spins: np.ndarray | None
    layer: np.ndarray
    phi: float
    info: dict[str, Any] = field(default_factory=dict)
    layers: dict[str, np.ndarray] = field(default_factory=dict)

    def to_dataset(self) -> xr.Dataset:
        """The pack as an xarray Dataset (schema in :mod:`pypack.io`)."""
        return io.pack_to_dataset(self)

    def to_netcdf(self, path: str | os.PathLike[str], checksum: bool = True) -> None:
        """Write the pack to a netCDF file, durably and atomically, with Fletcher-32
        checksums unless ``checksum=False`` (:func:`pypack.io.write_dataset`).

        The write goes through a temporary file of this call alone, renamed into place:
        a reader of ``path`` sees the old file or the new one, processes writing the same
        path at once do not disturb each other (the last one wins), and an interrupted
        write leaves the old file as it was.

        Raises
        ------
        OutputError
            Naming the file and the cause if it cannot be written.
        """
        io.write_dataset(self.to_dataset(), path, checksum=checksum)

    @classmethod
    def from_dataset(cls, ds: xr.Dataset) -> Pack:
        """The pack stored in ``ds`` (a dataset written by :meth:`to_dataset`)."""
        return cls(**io.pack_fields(ds))

    @classmethod
    def from_netcdf(cls, path: str | os.PathLike[str]) -> Pack:
        """Read a pack file written by :meth:`to_netcdf`.

        Raises
        ------
        ParameterError
            Naming the file if it is missing, not a netCDF file, not a pypack pack file
            (e.g. a study ensemble) or damaged (:func:`pypack.io.open_pypack_dataset`).
        """
        return cls(**io.read_pack_fields(path))
