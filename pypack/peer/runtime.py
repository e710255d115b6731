"""The optional LAMMPS engine's run-time: the ``lammps`` module of the PyPI wheel, and the
MPI world it runs in (``mpi4py``), each with a one-line error that says how to install it."""

from __future__ import annotations

import ctypes
import os
import sys
from pathlib import Path
from typing import Any

from ..errors import PypackError

#: How to install the engine's dependencies.
INSTALL = 'pip install "pypack[lammps]" (the lammps wheel, mpich and mpi4py)'

#: Environment variables by which MPI launchers tell a process the size of its world.
_WORLD_SIZE_VARIABLES = ("PMI_SIZE", "OMPI_COMM_WORLD_SIZE", "PMIX_SIZE", "MPI_LOCALNRANKS")


class EngineUnavailable(PypackError):
    """The LAMMPS engine's Python modules are not installed."""


def _preload_mpi() -> None:
    """The wheel's ``liblammps.so`` needs ``libmpi.so.12`` of the ``mpich`` wheel, which
    lies in ``<prefix>/lib``, off the loader's path: it is loaded first, globally."""
    libmpi = Path(sys.prefix) / "lib" / "libmpi.so.12"
    if libmpi.is_file():
        ctypes.CDLL(str(libmpi), mode=ctypes.RTLD_GLOBAL)


def lammps_class() -> type:
    """The ``lammps`` class of the LAMMPS Python module.

    Raises
    ------
    EngineUnavailable
        If the module is not installed, with the command that installs it.
    """
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    _preload_mpi()
    try:
        from lammps import lammps
    except ImportError as exc:
        raise EngineUnavailable(f'engine = "lammps" needs the LAMMPS Python module, which '
                                f"is not installed: {INSTALL}") from exc
    return lammps


def launched_size() -> int:
    """The number of ranks the MPI launcher started (1 when not under a launcher)."""
    for name in _WORLD_SIZE_VARIABLES:
        value = os.environ.get(name, "")
        if value.isdigit() and int(value) > 0:
            return int(value)
    return 1


def world() -> Any:
    """The MPI world communicator (``mpi4py.MPI.COMM_WORLD``), or None for one process
    run without mpi4py.

    Raises
    ------
    EngineUnavailable
        If the process was started by an MPI launcher with more than one rank and
        mpi4py is not installed (each rank would otherwise run its own whole pack).
    """
    _preload_mpi()
    try:
        from mpi4py import MPI
    except ImportError as exc:
        if launched_size() > 1:
            raise EngineUnavailable(f"{launched_size()} MPI ranks need mpi4py, which is not "
                                    f"installed: {INSTALL}") from exc
        return None
    return MPI.COMM_WORLD


def rank_of(comm: Any) -> int:
    """This process's rank in ``comm`` (0 without MPI)."""
    return 0 if comm is None else int(comm.Get_rank())


def size_of(comm: Any) -> int:
    """The number of ranks in ``comm`` (1 without MPI)."""
    return 1 if comm is None else int(comm.Get_size())
