"""Part files of a study: one durable netCDF file per finished pack, which knows what it
is, and the lock that keeps a second study out of the same output.

A part is the pack's dataset (:func:`pypack.files.schema.pack_to_dataset`) plus

- ``part_fingerprint``: JSON of the task that made it: the cell's full scene TOML, the
  master seed and the pack's spawn key, and the pypack version. A part whose fingerprint
  differs from the current study's task is *stale* and is run again on resume.
- a netCDF4/HDF5 ``fletcher32`` checksum on every array variable (HDF5 checks it on
  every read), so flipped or lost bytes make the read fail;
- ``part_sha256``: a digest of every variable's stored values and of the attributes the
  ensemble uses, so a value rewritten through the netCDF library (which recomputes the
  checksums) is still found out.

A part that cannot be opened, lacks a checksum or a fingerprint, or does not match its
digest is *damaged*; it is named, run again and never combined.

The lock that keeps a second study out of the same output is :class:`StudyLock` (a
:class:`pypack.files.locks.OutputLock`).
"""

from __future__ import annotations

import hashlib
import json
import os
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import netCDF4
import numpy as np
import xarray as xr

from .. import _version
from ..errors import PypackError
from ..files.durable import OutputError, write_dataset
from ..files.locks import OutputLock, lock_path

__all__ = ["DIGEST_ATTRS", "TMP_SUFFIX", "DamagedPartError", "OutputError", "PartCheck",
           "StudyLock", "check_part", "fingerprint", "lock_path", "parts_dir", "read_part",
           "write_part"]

#: Suffix of the temporary file of a part being written, ``.NAME.PID.RANDOM.new`` (one
#: left behind by a killed writer is removed at the next start of the study).
TMP_SUFFIX = ".new"
#: Global attributes covered by the digest (the ones the ensemble reads).
DIGEST_ATTRS = ("part_fingerprint", "scene_toml", "info_json", "measures_json",
                "cell_index", "pack")


class DamagedPartError(PypackError):
    """A part file is unreadable, incomplete or altered since it was written."""


@dataclass(frozen=True)
class PartCheck:
    """The verdict on one part file: ``state`` is "ok", "missing", "stale" or "damaged";
    ``reason`` says why (for stale: "scene", "seed" or "version")."""

    state: str
    reason: str = ""


def parts_dir(out: str | os.PathLike[str]) -> Path:
    """Folder of the per-pack part files of the study written to ``out``."""
    out = Path(out)
    return out.with_name(out.name + ".parts")


def fingerprint(scene_toml: str, master_seed: int, spawn_key: tuple[int, ...]
                ) -> dict[str, Any]:
    """What a part must record to count as the result of its task."""
    return {"scene_toml": scene_toml, "master_seed": int(master_seed),
            "spawn_key": [int(k) for k in spawn_key],
            "pypack_version": _version.__version__}


def _digest(nc: netCDF4.Dataset) -> str:
    """sha256 of every variable's stored values (raw, in name order) and of DIGEST_ATTRS."""
    h = hashlib.sha256()
    for name in sorted(nc.variables):
        var = nc.variables[name]
        var.set_auto_maskandscale(False)
        values = np.ascontiguousarray(var[...])
        h.update(f"{name}:{values.dtype.str}:{values.shape}:".encode())
        h.update(values.tobytes())
    attrs = set(nc.ncattrs())
    for key in DIGEST_ATTRS:
        h.update(f"{key}=".encode())
        if key in attrs:
            h.update(str(nc.getncattr(key)).encode())
        h.update(b"\0")
    return h.hexdigest()


def write_part(ds: xr.Dataset, path: str | os.PathLike[str], print_: dict[str, Any]) -> None:
    """Write the pack dataset ``ds`` as the part file ``path`` with fingerprint ``print_``,
    checksums and digest, through a temporary file of its own (``.NAME.PID.RANDOM.new``,
    see :func:`pypack.files.durable.write_dataset`), fsynced and renamed into place: a part is there
    whole or not at all. An OutputError names the file and the cause."""
    ds = ds.copy()
    ds.attrs["part_fingerprint"] = json.dumps(print_, sort_keys=True)
    write_dataset(ds, path, checksum=True, finish=_add_digest, suffix=TMP_SUFFIX)


def _add_digest(tmp: Path) -> None:
    """Store the digest of the written part ``tmp`` in its ``part_sha256`` attribute."""
    with netCDF4.Dataset(tmp, "a") as nc:
        nc.setncattr("part_sha256", _digest(nc))


def _first_line(exc: BaseException) -> str:
    text = str(exc).strip().splitlines()
    return f"{type(exc).__name__}: {text[0] if text else ''}".rstrip(": ")


def check_part(path: str | os.PathLike[str], expected: dict[str, Any]) -> PartCheck:
    """Read every variable of the part ``path`` (HDF5 verifies the checksums), check its
    digest and compare its fingerprint with ``expected`` (see :func:`fingerprint`)."""
    path = Path(path)
    if not path.exists():
        return PartCheck("missing")
    if path.stat().st_size == 0:
        return PartCheck("damaged", "empty file")
    try:
        with netCDF4.Dataset(path, "r") as nc:
            attrs = set(nc.ncattrs())
            if "part_fingerprint" not in attrs or "part_sha256" not in attrs:
                return PartCheck("damaged", "no task fingerprint (not a part of a study, "
                                            "or written before parts recorded one)")
            for name, var in nc.variables.items():
                if var.ndim and not var.filters().get("fletcher32"):
                    return PartCheck("damaged", f"variable {name!r} has no checksum")
            if _digest(nc) != nc.getncattr("part_sha256"):     # reads all data
                return PartCheck("damaged", "its values do not match its digest (altered "
                                            "after it was written)")
            found = json.loads(nc.getncattr("part_fingerprint"))
    except Exception as exc:      # any failure to read is damage
        return PartCheck("damaged", f"unreadable ({_first_line(exc)})")
    if found.get("pypack_version") != expected["pypack_version"]:
        return PartCheck("stale", "version")
    if (found.get("master_seed"), found.get("spawn_key")) != (expected["master_seed"],
                                                              expected["spawn_key"]):
        return PartCheck("stale", "seed")
    if found.get("scene_toml") != expected["scene_toml"]:
        return PartCheck("stale", "scene")
    return PartCheck("ok")


def read_part(path: str | os.PathLike[str], expected: dict[str, Any]) -> xr.Dataset:
    """The part ``path`` loaded into memory, after :func:`check_part` found it sound and
    made by the task ``expected``; otherwise :class:`DamagedPartError` naming the file."""
    verdict = check_part(path, expected)
    if verdict.state != "ok":
        what = f"stale ({verdict.reason} changed)" if verdict.state == "stale" else \
            (verdict.reason or verdict.state)
        raise DamagedPartError(f"part {path} cannot be combined: {what}; rerun with --resume")
    return xr.load_dataset(path, engine="netcdf4")


class StudyLock(OutputLock):
    """``OUT.lock``, held while a study writes to ``OUT``: :class:`pypack.files.locks.OutputLock`
    with the command ``pypack study``. A second study (or ``pypack pack -o OUT``) is
    refused; a lock left by a process that died on this host is taken over, with a
    message to ``log``."""

    def __init__(self, out: str | os.PathLike[str], log: Callable[[str], None]) -> None:
        super().__init__(out, log, command="pypack study")


def part_summary(task: Any, part: xr.Dataset) -> str:
    """One line on a finished pack: its name, cell, phi, N, layers and wall time."""
    info = json.loads(part.attrs["info_json"])
    cell = f" ({task.where})" if task.where else ""
    return (f"pack {task.name}{cell}: phi = {float(part['phi'].values):.4f}, "
            f"N = {info['n_particles']}, {info['n_layers']} layers, "
            f"{info['wall_time_s']:.2f} s")
